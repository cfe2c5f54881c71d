//! A fabric ready to be traced: the loaded fabric, its built geometry and the ray backend over
//! its tubes, made in one call. The bake, the renderers and the CLI all start from a
//! [`Scene`], so that "load, build the tubes, pick a backend by name" is written once.

use crate::geometry::{FabricGeometry, GeometryError, GeometryOptions};
use crate::rays::RayBackend;
use crate::rays::select::{self, SelectError};
use crate::timing::seconds_since;
use crate::weave::Fabric;
use glam::DVec3;
use std::time::Instant;
use thiserror::Error;

/// A fabric, its geometry and the ray backend built on that geometry's tubes.
pub struct Scene {
    /// The fabric as loaded from its weave file.
    pub fabric: Fabric,
    /// The options the geometry was built with (the bake's grid for a baked render).
    pub options: GeometryOptions,
    /// Built from `fabric` with `options`.
    pub geometry: FabricGeometry,
    /// Built on `geometry.tubes()`: camera, shadow and inter-reflection rays.
    pub backend: Box<dyn RayBackend>,
    /// How long building took.
    pub build_seconds: BuildSeconds,
}

/// Wall-clock seconds of [`Scene::build`]'s two stages.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct BuildSeconds {
    /// Spline axes, tubes and `(u, v)` grids.
    pub geometry_s: f64,
    /// The ray backend's acceleration structure.
    pub backend_s: f64,
}

/// Why a [`Scene`] could not be built: its geometry, or its backend.
#[derive(Debug, Error)]
pub enum SceneError {
    /// The fabric's tubes could not be built with these options.
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    /// The backend name is unknown or the backend refused the tubes.
    #[error(transparent)]
    Backend(#[from] SelectError),
}

impl Scene {
    /// Builds `fabric`'s geometry with `options` and the backend called `backend` on it
    /// (a name of [`select::KNOWN`] or [`select::MESH_VARIANTS`]).
    pub fn build(
        fabric: Fabric,
        options: GeometryOptions,
        backend: &str,
    ) -> Result<Self, SceneError> {
        let t = Instant::now();
        let geometry = FabricGeometry::build(&fabric, &options)?;
        let geometry_s = seconds_since(t);
        let t = Instant::now();
        let backend = select::backend(geometry.tubes(), backend)?;
        Ok(Self {
            fabric,
            options,
            geometry,
            backend,
            build_seconds: BuildSeconds {
                geometry_s,
                backend_s: seconds_since(t),
            },
        })
    }

    /// The geometry's bounding box in `f64`, mm: what cameras are framed on.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let (lo, hi) = self.geometry.bounds();
        (lo.as_dvec3(), hi.as_dvec3())
    }
}
