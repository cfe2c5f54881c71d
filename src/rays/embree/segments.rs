//! Exact straight pieces of a tube as Embree user geometry (`embree-segments`).
//!
//! The pieces are the `analytic` backend's own [`SegmentCylinder`]s — cylinders cut by the
//! bisector planes at the joints and by flat caps at the yarn's ends, which tile the tube with
//! neither gaps nor overlaps, so the length inside a yarn is the plain sum of the pieces' exact
//! f64 chords. One implementation serves `analytic`, `obvhs-segments` and `embree-segments`;
//! this module only adapts it to the `f32` rays and boxes of Embree's callbacks.

use crate::rays::solid::SegmentCylinder;
use glam::Vec3;

/// A surface point of a piece: distance and outward normal.
pub(crate) struct SurfaceHit {
    pub t: f32,
    pub normal: Vec3,
}

/// The piece's box in `f32`, rounded outwards (by far more than the conversion's half ulp), so
/// that Embree's traversal never culls a piece the exact chord would meet.
pub(crate) fn bounds(piece: &SegmentCylinder) -> (Vec3, Vec3) {
    let (lo, hi) = piece.bounds();
    let (lo, hi) = (lo.as_vec3(), hi.as_vec3());
    let pad = Vec3::splat(4.0 * f32::EPSILON * lo.abs().max(hi.abs()).max_element().max(1.0));
    (lo - pad, hi + pad)
}

/// Length of `o + t d, t ∈ [t_min, t_max]` inside the piece.
pub(crate) fn chord_length(
    piece: &SegmentCylinder,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> f64 {
    piece
        .chord(
            o.as_dvec3(),
            d.as_dvec3(),
            f64::from(t_min),
            f64::from(t_max),
        )
        .map_or(0.0, |c| c.length())
}

/// The piece's real surface points on the ray (the wall and the yarn's end caps; not the
/// internal mitre planes), nearest first.
pub(crate) fn surface_hits(
    piece: &SegmentCylinder,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> impl Iterator<Item = SurfaceHit> + '_ {
    let (od, dd) = (o.as_dvec3(), d.as_dvec3());
    piece
        .chord(od, dd, f64::from(t_min), f64::from(t_max))
        .into_iter()
        .flat_map(|c| [(c.t_in, c.enter), (c.t_out, c.exit)])
        .filter(|(_, boundary)| boundary.is_surface())
        .map(move |(t, boundary)| SurfaceHit {
            t: t as f32,
            normal: piece.outward_normal(od + t * dd, boundary).as_vec3(),
        })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::YarnTube;

    #[test]
    fn pieces_of_a_straight_yarn_sum_to_the_cylinder_chord() {
        let tube = YarnTube::round(
            (0..=10)
                .map(|k| Vec3::new(k as f32 * 0.3, 0.0, 0.0))
                .collect(),
            0.2,
        );
        let pieces = SegmentCylinder::pieces(&tube, 0).unwrap();
        let (o, d) = (
            Vec3::new(1.05, 0.1, 1.0),
            Vec3::new(0.3, 0.0, -1.0).normalize(),
        );
        let sum: f64 = pieces
            .iter()
            .map(|p| chord_length(p, o, d, 0.0, f32::INFINITY))
            .sum();
        let dz = f64::from(d.z);
        let exact = 2.0 * (0.04f64 - 0.01).sqrt() / dz.abs();
        assert!((sum - exact).abs() < 1e-6, "{sum} vs {exact}");
        // Entry and exit on the wall, the mitre planes between pieces are not surfaces.
        let hits: Vec<SurfaceHit> = pieces
            .iter()
            .flat_map(|p| surface_hits(p, o, d, 0.0, f32::INFINITY))
            .collect();
        assert_eq!(hits.len(), 2);
        assert!(hits.iter().any(|h| h.normal.dot(d) < 0.0));
        assert!(hits.iter().any(|h| h.normal.dot(d) > 0.0));
        let (lo, hi) = bounds(&pieces[0]);
        assert!(
            lo.cmple(Vec3::new(0.0, -0.2, -0.2)).all() && hi.cmpge(Vec3::new(0.3, 0.2, 0.2)).all()
        );
    }
}
