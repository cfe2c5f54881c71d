//! Embree behind a safe API: the only module of the crate with `unsafe`.
//!
//! - [`device`]: the Embree device, its error callback turned into [`EmbreeError`]s, the
//!   start-up check of the properties the queries rely on, and FTZ/DAZ on querying threads;
//! - [`scene`]: geometry upload (round curves, round linear curves, oriented discs, triangles,
//!   user geometry) and the queries (nearest hit, occlusion, every crossing, summed chords);
//! - [`segments`]: the exact clipped-cylinder pieces of a tube (the `analytic` backend's
//!   [`SegmentCylinder`](crate::rays::solid::SegmentCylinder)) as user geometry;
//! - [`backend`]: the [`RayBackend`](crate::rays::RayBackend)s `embree-curve`, `embree-linear`
//!   `embree-mesh` and `embree-segments` built on them.
//!
//! The same code runs on Embree 3.13 (Debian 12) and Embree 4: `build.rs` picks the version,
//! and nothing outside this module can tell which it is.

pub mod backend;
pub mod device;
pub mod scene;
pub mod segments;
mod sys;

pub use backend::{EmbreeBackend, PairingStats, TubeShape};
pub use device::{Device, EmbreeError};
pub use scene::{Crossing, CurveBasis, Scene, SceneBuilder};
