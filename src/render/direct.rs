//! Direct sunlight only: the paper's L1 (shadowed Phong) evaluated per camera hit, with
//! `L2 = L3 = 0`.
//!
//! This is the renderer's own, complete-as-far-as-it-goes [`SurfaceRadiance`]: it lets the
//! render loop, the CLI and their tests run on real light before the full method lands. The
//! full method — shadow masks on the `(u,v)` grids, the BSSRDF gather L2 and the inter-yarn
//! bounce L3 — comes from `light` (the bake's `BakedLighting`), behind the same trait.
//!
//! `L1 = E_sun · G · f_Phong(l, v) (n·l)`, `G = exp(−τ L)` with `L` the length of the shadow
//! ray inside *other* yarns (`RayBackend::attenuation_length`), and `f_Phong` the bake's
//! energy-normalised Phong BRDF ([`Phong::reflect`]: `K_d/π + K_s (c+2)/2π · (r·v)^c`), so
//! that `--direct-only` is exactly the bake's L1 and `K_d`, `K_s` are reflectances (the paper
//! prints the lobes without the normalisation, which would make `K_d = 1` reflect π times the
//! light it receives). With the sun's irradiance `E_sun` in W/m² the result is a radiance in
//! W/(m² sr). Points facing away from the sun get no L1.

use crate::geometry::FabricGeometry;
use crate::light::radiance::Phong;
use crate::light::sun::Sun;
use crate::light::{RadianceComponents, SurfacePoint, SurfaceRadiance};
use crate::rays::{Ray, RayBackend};
use crate::weave::{Fabric, Material};
use glam::{DVec3, Vec3};
use thiserror::Error;

/// Why a scene cannot be lit by the sun: refused alike by the direct light and the reference
/// renderer ([`sunlit_yarn_materials`]).
#[derive(Debug, Error, PartialEq)]
pub enum DirectError {
    /// The sun is below the horizon: there is no direct light.
    #[error("the sun is below the horizon: there is no direct light")]
    SunDown,
    /// The geometry and the fabric have different numbers of yarns.
    #[error("geometry has {geometry} yarns but the fabric {fabric}")]
    YarnCount {
        /// Yarns in the geometry.
        geometry: usize,
        /// Yarns in the fabric.
        fabric: usize,
    },
    /// A yarn names a material the fabric does not have.
    #[error("yarn {yarn} names material {material}, but the fabric has {count}")]
    Material {
        /// The yarn's index.
        yarn: usize,
        /// The material index it names.
        material: usize,
        /// Materials in the fabric.
        count: usize,
    },
}

/// The checks of a scene both renderers make before lighting it: the sun is above the
/// horizon, `geometry` has one yarn per yarn of `fabric`, and every yarn names one of the
/// fabric's materials. Returns each geometry yarn's material, in order.
pub fn sunlit_yarn_materials<'f>(
    fabric: &'f Fabric,
    geometry: &FabricGeometry,
    sun: &Sun,
) -> Result<Vec<&'f Material>, DirectError> {
    if !sun.above_horizon {
        return Err(DirectError::SunDown);
    }
    if geometry.yarns().len() != fabric.yarns.len() {
        return Err(DirectError::YarnCount {
            geometry: geometry.yarns().len(),
            fabric: fabric.yarns.len(),
        });
    }
    geometry
        .yarns()
        .iter()
        .enumerate()
        .map(|(yarn, y)| {
            fabric
                .materials
                .get(y.material())
                .ok_or(DirectError::Material {
                    yarn,
                    material: y.material(),
                    count: fabric.materials.len(),
                })
        })
        .collect()
}

/// Shadow rays start this far out along the normal, mm: well above f32 rounding at the scale
/// of a fabric sample (1e-5 mm at 20 mm), well below a yarn's radius.
const SHADOW_OFFSET_MM: f64 = 1e-3;

/// `G = exp(−τ L)` of the ray towards the sun (`to_sun`) from `position` on yarn `yarn`'s
/// surface, normal `normal`: `L` the length inside the other yarns, by `backend`. Shared by
/// both renderers, so that their L1 is the same.
pub fn sun_transmittance(
    backend: &dyn RayBackend,
    position: DVec3,
    normal: DVec3,
    yarn: u32,
    to_sun: DVec3,
    tau: f64,
) -> f64 {
    let origin = position + normal * SHADOW_OFFSET_MM;
    let Ok(ray) = Ray::infinite(origin.as_vec3(), to_sun.as_vec3()) else {
        return 0.0;
    };
    let length = backend.attenuation_length(&ray, Some(yarn));
    (-tau * f64::from(length)).exp()
}

/// Direct sun on every yarn, shadowed through the others (see the module docs).
pub struct DirectSunLight<'a> {
    backend: &'a dyn RayBackend,
    /// Each yarn's surface reflection.
    surfaces: Vec<Phong>,
    /// Unit direction towards the sun.
    to_sun: DVec3,
    /// Direct normal irradiance per linear-sRGB channel, W/m².
    sun_rgb: DVec3,
    /// Extinction used for `exp(−τ L)`, 1/mm.
    shadow_tau: f64,
}

impl<'a> DirectSunLight<'a> {
    /// Direct light of `sun` on `geometry` (built from `fabric`), shadow rays through
    /// `backend` (built from `geometry.tubes()`).
    ///
    /// The backend reports one total length inside yarns per shadow ray, not one per yarn, so
    /// `τ` is one number: the fabric's, when all its materials share it (as in the paper);
    /// otherwise the largest, which errs towards darker shadows.
    pub fn new(
        fabric: &Fabric,
        geometry: &FabricGeometry,
        backend: &'a dyn RayBackend,
        sun: &Sun,
    ) -> Result<Self, DirectError> {
        let surfaces = sunlit_yarn_materials(fabric, geometry, sun)?
            .into_iter()
            .map(Phong::from_material)
            .collect();
        let shadow_tau = fabric.largest_tau_per_mm();
        Ok(Self {
            backend,
            surfaces,
            to_sun: sun.direction(),
            sun_rgb: DVec3::from_array(sun.rgb),
            shadow_tau,
        })
    }

    /// `G = exp(−τ L)` of the ray from `point` towards the sun, through yarns other than its own.
    pub fn transmittance(&self, point: &SurfacePoint) -> f64 {
        sun_transmittance(
            self.backend,
            point.position,
            point.frame.z,
            point.yarn,
            self.to_sun,
            self.shadow_tau,
        )
    }
}

impl SurfaceRadiance for DirectSunLight<'_> {
    fn radiance(&self, point: &SurfacePoint, to_viewer: DVec3) -> RadianceComponents {
        let n = point.frame.z;
        let l = self.to_sun;
        let cos_l = n.dot(l);
        let Some(surface) = self.surfaces.get(point.yarn as usize) else {
            return RadianceComponents::default();
        };
        if cos_l <= 0.0 || n.dot(to_viewer) <= 0.0 {
            return RadianceComponents::default();
        }
        let g = self.transmittance(point);
        if g == 0.0 {
            return RadianceComponents::default();
        }
        let reflected = DVec3::from_array(surface.reflect(n, l, to_viewer));
        let l1 = self.sun_rgb * g * reflected;
        RadianceComponents {
            l1: l1.as_vec3(),
            l2: Vec3::ZERO,
            l3: Vec3::ZERO,
        }
    }
}
