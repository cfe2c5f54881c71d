//! The analytic backends: exact, in `f64` (from the `f32` ray), without acceleration structure
//! — brute force over every primitive of every yarn whose box a ray meets. They are what the
//! fast backends are cross-checked against, one per solid of [`solid`](super::solid):
//!
//! - [`Analytic`] (`analytic`, `mitred.rs`): the mitred cylinder pieces;
//! - [`AnalyticCapsules`] (`analytic-capsules`, `capsules.rs`): the union of capsules, the
//!   solid of Embree's round linear curves;
//! - [`AnalyticMesh`] (`analytic-mesh`, `mesh.rs`): the N-gon triangle tubes, the solid of the
//!   mesh backends.
//!
//! All are slow by design; use them on small scenes or a few thousand rays.

mod capsules;
mod mesh;
mod mitred;

pub use capsules::AnalyticCapsules;
pub use mesh::AnalyticMesh;
pub use mitred::Analytic;

/// A straight 2 mm yarn along x, sampled every mm, for the backends' unit tests.
#[cfg(test)]
fn straight(radius: f32) -> crate::geometry::YarnTube {
    use glam::Vec3;
    crate::geometry::YarnTube::round(
        vec![
            Vec3::ZERO,
            Vec3::new(1.0, 0.0, 0.0),
            Vec3::new(2.0, 0.0, 0.0),
        ],
        radius,
    )
}
