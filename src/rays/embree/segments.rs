//! Exact straight pieces of a tube for Embree user geometry (`embree-segments`).
//!
//! A yarn's tube is cut at every axis sample by the plane bisecting the two segment directions
//! there. The pieces — cylinders clipped by those planes — tile the tube with neither gaps nor
//! overlaps, so the length of a ray inside the tube is the plain sum of each piece's exact
//! chord: no entry/exit pairing, no de-duplication, nothing for a joint to break. The yarn's
//! two ends are flat caps. Computed in f64.

use crate::geometry::YarnTube;
use glam::Vec3;

/// One piece: the cylinder of `radius` around `a → b`, between the plane through `a` with
/// outward normal `start_normal` and the plane through `b` with outward normal `end_normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClippedCylinder {
    pub a: Vec3,
    pub b: Vec3,
    pub radius: f32,
    pub start_normal: Vec3,
    pub end_normal: Vec3,
    /// The start (end) plane is the yarn's end: a surface, not an internal cut.
    pub start_is_cap: bool,
    pub end_is_cap: bool,
}

/// What bounds a piece's interval on a ray.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Face {
    Mantle,
    Start,
    End,
    /// `t_min` or `t_max`: not a surface.
    RayLimit,
}

/// A surface point of a piece: distance and outward normal.
pub(crate) struct SurfaceHit {
    pub t: f32,
    pub normal: Vec3,
}

impl ClippedCylinder {
    /// The pieces of `tube`, or the index of a joint turning by more than 120°, which the
    /// bisector planes cannot cut cleanly.
    pub fn pieces(tube: &YarnTube) -> Result<Vec<Self>, usize> {
        let a = &tube.axis;
        let dirs: Vec<Vec3> = a.windows(2).map(|w| (w[1] - w[0]).normalize()).collect();
        let n = dirs.len();
        let mut out = Vec::with_capacity(n);
        for k in 0..n {
            let start_normal = if k == 0 {
                -dirs[0]
            } else {
                -(dirs[k - 1] + dirs[k]).normalize_or_zero()
            };
            let end_normal = if k + 1 == n {
                dirs[k]
            } else {
                (dirs[k] + dirs[k + 1]).normalize_or_zero()
            };
            if start_normal.dot(-dirs[k]) < 0.5 {
                return Err(k);
            }
            if end_normal.dot(dirs[k]) < 0.5 {
                return Err(k + 1);
            }
            out.push(Self {
                a: a[k],
                b: a[k + 1],
                radius: tube.radius,
                start_normal,
                end_normal,
                start_is_cap: k == 0,
                end_is_cap: k + 1 == n,
            });
        }
        Ok(out)
    }

    /// Conservative bounds: the cut planes tilt the end discs, stretching them by up to
    /// 1 / cos of the tilt (≤ 2, as joints turn by ≤ 120°).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let axis = (self.b - self.a).normalize();
        let tilt = self
            .start_normal
            .dot(-axis)
            .min(self.end_normal.dot(axis))
            .max(0.5);
        let grow = Vec3::splat(self.radius / tilt * (1.0 + 1e-5));
        (self.a.min(self.b) - grow, self.a.max(self.b) + grow)
    }

    /// The part of `o + t d, t ∈ [t_min, t_max]` inside the piece, and what bounds it.
    fn interval(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> Option<((f64, Face), (f64, Face))> {
        let (o, d) = (o.as_dvec3(), d.as_dvec3());
        let (a, b) = (self.a.as_dvec3(), self.b.as_dvec3());
        let axis = (b - a).normalize();
        let r = f64::from(self.radius);
        let w = o - a;
        let (wp, dp) = (w - axis * w.dot(axis), d - axis * d.dot(axis));
        let (qa, qb, qc) = (dp.length_squared(), wp.dot(dp), wp.length_squared() - r * r);
        let (mut lo, mut hi) = if qa < 1e-24 {
            if qc >= 0.0 {
                return None; // parallel to the axis, outside
            }
            (
                (f64::NEG_INFINITY, Face::Mantle),
                (f64::INFINITY, Face::Mantle),
            )
        } else {
            let disc = qb * qb - qa * qc;
            if disc <= 0.0 {
                return None;
            }
            let s = disc.sqrt();
            // The numerically stable pair of roots of qa t² + 2 qb t + qc.
            let q = -(qb + s.copysign(qb));
            let (t0, t1) = if q == 0.0 {
                (0.0, 0.0)
            } else {
                (q / qa, qc / q)
            };
            ((t0.min(t1), Face::Mantle), (t0.max(t1), Face::Mantle))
        };
        for (n, c, face) in [
            (self.start_normal.as_dvec3(), a, Face::Start),
            (self.end_normal.as_dvec3(), b, Face::End),
        ] {
            // Inside where n · (o + t d − c) ≤ 0.
            let (s, v) = (n.dot(d), n.dot(c - o));
            if s > 0.0 {
                if v / s < hi.0 {
                    hi = (v / s, face);
                }
            } else if s < 0.0 {
                if v / s > lo.0 {
                    lo = (v / s, face);
                }
            } else if v < 0.0 || (v == 0.0 && face == Face::Start) {
                // Parallel to the plane: outside, or lying in it. A ray lying in a cut plane
                // belongs to the piece the plane ends, not to the one it starts, so that it
                // is counted once.
                return None;
            }
        }
        if f64::from(t_min) > lo.0 {
            lo = (f64::from(t_min), Face::RayLimit);
        }
        if f64::from(t_max) < hi.0 {
            hi = (f64::from(t_max), Face::RayLimit);
        }
        (hi.0 > lo.0).then_some((lo, hi))
    }

    /// Length of `o + t d, t ∈ [t_min, t_max]` (d unit) inside the piece.
    pub fn chord(&self, o: Vec3, d: Vec3, t_min: f32, t_max: f32) -> f64 {
        self.interval(o, d, t_min, t_max)
            .map_or(0.0, |(lo, hi)| hi.0 - lo.0)
    }

    /// The piece's real surface points on the ray (the mantle and the yarn's end caps; not the
    /// internal cuts), nearest first.
    pub(crate) fn surface_hits(
        &self,
        o: Vec3,
        d: Vec3,
        t_min: f32,
        t_max: f32,
    ) -> impl Iterator<Item = SurfaceHit> {
        let found = self.interval(o, d, t_min, t_max);
        let (od, dd) = (o.as_dvec3(), d.as_dvec3());
        let axis = (self.b - self.a).as_dvec3().normalize();
        let a = self.a.as_dvec3();
        let normal = move |t: f64, face: Face| -> Option<Vec3> {
            match face {
                Face::Mantle => {
                    let p = od + t * dd - a;
                    Some((p - axis * p.dot(axis)).normalize_or_zero().as_vec3())
                }
                Face::Start if self.start_is_cap => Some(self.start_normal),
                Face::End if self.end_is_cap => Some(self.end_normal),
                _ => None,
            }
        };
        found
            .into_iter()
            .flat_map(|(lo, hi)| [lo, hi])
            .filter_map(move |(t, face)| {
                normal(t, face).map(|normal| SurfaceHit {
                    t: t as f32,
                    normal,
                })
            })
    }
}

/// Length of `o + t d, t ∈ [t_min, t_max]` (d unit) inside the half of the sphere
/// (`centre`, `radius`) beyond the plane through `centre` with normal `outward`: the round end
/// a capsule (or an Embree round linear curve) has past a flat-capped piece.
pub fn end_sphere_chord(
    centre: Vec3,
    outward: Vec3,
    radius: f32,
    o: Vec3,
    d: Vec3,
    t_min: f32,
    t_max: f32,
) -> f64 {
    let (c, n, o, d) = (
        centre.as_dvec3(),
        outward.as_dvec3(),
        o.as_dvec3(),
        d.as_dvec3(),
    );
    let r = f64::from(radius);
    let oc = o - c;
    let (hb, cc) = (oc.dot(d), oc.length_squared() - r * r);
    let disc = hb * hb - cc;
    if disc <= 0.0 {
        return 0.0;
    }
    let (mut lo, mut hi) = (-hb - disc.sqrt(), -hb + disc.sqrt());
    // Beyond the plane: n · (o + t d − c) ≥ 0.
    let (s, v) = (n.dot(d), n.dot(oc));
    if s > 0.0 {
        lo = lo.max(-v / s);
    } else if s < 0.0 {
        hi = hi.min(-v / s);
    } else if v < 0.0 {
        return 0.0;
    }
    (hi.min(f64::from(t_max)) - lo.max(f64::from(t_min))).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_of_a_straight_yarn_sum_to_the_cylinder_chord() {
        let tube = YarnTube {
            axis: (0..=10)
                .map(|k| Vec3::new(k as f32 * 0.3, 0.0, 0.0))
                .collect(),
            radius: 0.2,
        };
        let pieces = ClippedCylinder::pieces(&tube).unwrap();
        let (o, d) = (
            Vec3::new(1.05, 0.1, 1.0),
            Vec3::new(0.3, 0.0, -1.0).normalize(),
        );
        let sum: f64 = pieces
            .iter()
            .map(|p| p.chord(o, d, 0.0, f32::INFINITY))
            .sum();
        let dz = f64::from(d.z);
        let exact = 2.0 * (0.04f64 - 0.01).sqrt() / dz.abs();
        assert!((sum - exact).abs() < 1e-6, "{sum} vs {exact}");
    }
}
