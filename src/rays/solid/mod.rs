//! The exact solids of a yarn tube, in `f64`, that every backend intersects: the analytic
//! backends by brute force, obvhs inside its BVH, Embree as user geometry or to recompute a
//! yarn whose crossings it lost.
//!
//! - `cylinder.rs`: [`SegmentCylinder`], one axis segment cut by mitre planes or flat caps,
//!   and its [`Chord`] through a ray; the mitred tube is the tiling of these pieces;
//! - `capsule.rs`: [`CapsuleChain`], the union of capsules (Embree's round linear curves);
//! - `triangles.rs`: [`YarnTriangles`], the N-gon triangle tubes, and their [`Crossing`]s;
//! - `validate.rs`: the checks every tube passes first, failing with a [`TubeError`].
//!
//! They stand for the paper's tube around the yarn's axis (`docs/METHOD.md`, "What the paper
//! builds", item 2); which backend traces which of them is listed in
//! [`select`](super::select).

mod capsule;
mod cylinder;
mod interval;
mod triangles;
mod validate;
mod yarn_box;

pub use capsule::{CapsuleChain, Span};
pub(crate) use cylinder::hit_on_piece;
pub use cylinder::{Boundary, Chord, SegmentCylinder, YarnPieces};
pub use triangles::{Crossing, YarnTriangles};
pub use validate::TubeError;
pub(crate) use yarn_box::YarnBox;

use super::Ray;
use glam::DVec3;

/// Ray `(origin, dir, t_min, t_max)` in `f64`.
#[inline]
pub(crate) fn ray_f64(ray: &Ray) -> (DVec3, DVec3, f64, f64) {
    (
        ray.origin().as_dvec3(),
        ray.dir().as_dvec3(),
        f64::from(ray.t_min()),
        f64::from(ray.t_max()),
    )
}
