//! What the tests that bake or render in-process share: a fabric with its geometry and a real
//! Embree backend, and the coarse bake parameters that keep a whole bake of the paper's weave to
//! a second or two.

use weavelight::bake::BakeParams;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::rays::{RayBackend, select};
use weavelight::weave::Fabric;

/// A fabric, its geometry (default options) and an `embree-curve` backend over its tubes.
pub struct Scene {
    pub fabric: Fabric,
    pub geometry: FabricGeometry,
    pub backend: Box<dyn RayBackend>,
}

impl Scene {
    /// Builds `fabric`'s geometry and its Embree round-curve backend.
    pub fn new(fabric: Fabric) -> Self {
        let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
        let backend = select::backends(geometry.tubes(), &["embree-curve"])
            .unwrap()
            .remove(0);
        Self {
            fabric,
            geometry,
            backend,
        }
    }
}

/// A coarse bake: 0.05 mm cells, 64 photons per direction, 2 L3 rays (seed 3), obvhs segments;
/// the default sky.
pub fn coarse_bake_params() -> BakeParams {
    BakeParams {
        uv_spacing_mm: 0.05,
        photons_per_direction: 64,
        interreflection: InterreflectionParams {
            rays_per_cell: 2,
            seed: 3,
            ..InterreflectionParams::default()
        },
        backend: "obvhs-segments".into(),
        ..BakeParams::default()
    }
}
