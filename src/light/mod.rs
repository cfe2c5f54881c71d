//! Light: the sun, attenuation through yarns, shadow masks, radiance L1, L2, L3.

pub mod exit_basis;
pub mod interreflection;
mod kept;
pub mod radiance;
pub mod shadow;
pub mod single_scatter;
pub mod sky;
pub mod sky_exposure;
pub mod subsurface;
pub mod sun;

use glam::{DVec3, Vec3};

/// A point on a yarn's surface where radiance is asked for, as the renderer finds it from a
/// camera-ray hit (through `FabricGeometry::uv_of`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Yarn index in the fabric's geometry.
    pub yarn: u32,
    /// Around the yarn, `[0, 1)`.
    pub u: f64,
    /// Arc length along the yarn, mm.
    pub v: f64,
    /// World position, mm.
    pub position: DVec3,
    /// Local frame: `x` along the yarn, `z` the outward (shading) normal.
    pub frame: crate::geometry::uv::SurfaceFrame,
}

/// Outgoing radiance of a surface point split by the paper's three components, linear RGB in
/// W/(m² sr) (the sun's irradiance units per steradian).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RadianceComponents {
    /// Direct surface reflection (Phong), shadowed.
    pub l1: Vec3,
    /// Subsurface scattering within the same yarn (the BSSRDF gather).
    pub l2: Vec3,
    /// Light inter-reflected from other yarns.
    pub l3: Vec3,
}

impl RadianceComponents {
    /// L1 + L2 + L3.
    pub fn total(&self) -> Vec3 {
        self.l1 + self.l2 + self.l3
    }
}

/// What a renderer asks of the light stage: the radiance leaving `point` towards the viewer.
pub trait SurfaceRadiance: Sync {
    /// `to_viewer` is the unit world direction from the point towards the eye.
    fn radiance(&self, point: &SurfacePoint, to_viewer: DVec3) -> RadianceComponents;

    /// The surface of yarn `yarn` when its glossy lobe mirrors the other yarns towards the
    /// eye (`render::integrator`, "Mirrored yarns"); `None`, the default, for light that holds
    /// nothing between yarns (the direct sun alone), or a surface without a glossy lobe.
    fn glossy_surface(&self, yarn: u32) -> Option<radiance::Phong> {
        let _ = yarn;
        None
    }
}
