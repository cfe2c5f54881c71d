//! Yarn geometry: from a [`Fabric`](crate::weave::Fabric)'s control points to the tubes every
//! ray backend and every lighting stage works on.
//!
//! A yarn is a smooth tube of constant radius around its axis. The axis is kept as a densely
//! sampled polyline ([`YarnTube::axis`]); ray backends turn it into Embree curves, exact
//! cylinder segments, or an N-gon triangle mesh ([`tube::TubeMesh`]).

pub mod patch;
pub mod tube;

use glam::Vec3;

/// One yarn's tube as every ray backend sees it: the sampled axis and the radius.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnTube {
    /// Axis samples in mm, in order along the yarn; consecutive samples are distinct.
    pub axis: Vec<Vec3>,
    pub radius: f32,
}

impl YarnTube {
    /// Segments of the axis polyline as (start, end) pairs.
    pub fn segments(&self) -> impl Iterator<Item = (Vec3, Vec3)> + '_ {
        self.axis.windows(2).map(|w| (w[0], w[1]))
    }

    /// Axis-aligned bounds of the tube (axis bounds grown by the radius).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let (lo, hi) = self.axis.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        (lo - Vec3::splat(self.radius), hi + Vec3::splat(self.radius))
    }
}

/// Axis-aligned bounds of a set of tubes.
pub fn bounds(tubes: &[YarnTube]) -> (Vec3, Vec3) {
    tubes.iter().map(YarnTube::bounds).fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
    )
}
