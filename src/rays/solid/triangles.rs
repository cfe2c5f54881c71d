//! The N-gon triangle tubes of [`geometry::tube::mesh`](crate::geometry::tube::mesh) as one
//! triangle list ([`YarnTriangles`]) with exact `f64` crossings, and the length inside the
//! tubes from a line's [`Crossing`]s: shared by `analytic-mesh` and `obvhs-mesh`.

use super::cylinder::SegmentCylinder;
use super::validate::TubeError;
use crate::geometry::{YarnTube, tube};
use glam::{DVec3, Vec3};

/// All triangles of a set of N-gon tubes, each with its yarn, and the exact `f64` queries on
/// them shared by `analytic-mesh` and `obvhs-mesh`.
#[derive(Clone, Debug)]
pub struct YarnTriangles {
    /// Vertices, counter-clockwise seen from outside.
    pub triangles: Vec<[Vec3; 3]>,
    /// Yarn of each triangle.
    pub yarn: Vec<u32>,
    /// Index of each triangle within its yarn's mesh.
    pub local_index: Vec<u32>,
}

/// A ray's crossing of one triangle: where, and whether it enters the tube there.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// Distance along the line (in units of its `|dir|`).
    pub t: f64,
    /// Yarn of the triangle crossed.
    pub yarn: u32,
    /// True if the line enters the tube here (travels against the outward normal).
    pub entering: bool,
}

impl YarnTriangles {
    /// The `sides`-gon tubes of `tubes` (validated as for the mitred cylinders of
    /// [`SegmentCylinder::pieces`]).
    pub fn new(tubes: &[YarnTube], sides: usize) -> Result<Self, TubeError> {
        if sides < 3 {
            return Err(TubeError::Sides(sides));
        }
        let mut soup = Self {
            triangles: Vec::new(),
            yarn: Vec::new(),
            local_index: Vec::new(),
        };
        for (y, t) in tubes.iter().enumerate() {
            SegmentCylinder::pieces(t, y)?; // same validity rules as the mitred cylinders
            let m = tube::mesh(t, sides);
            for (k, tri) in m.triangles.iter().enumerate() {
                soup.triangles.push(tri.map(|i| m.positions[i as usize]));
                soup.yarn.push(y as u32);
                soup.local_index.push(k as u32);
            }
        }
        Ok(soup)
    }

    /// Distance along the line `origin + t dir` (any `t`, also negative) to triangle `k`, and
    /// whether the line enters the tube there, by Möller–Trumbore in `f64`.
    #[inline]
    pub fn crossing(&self, k: usize, origin: DVec3, dir: DVec3) -> Option<(f64, bool)> {
        let [a, b, c] = self.triangles[k].map(Vec3::as_dvec3);
        let (e1, e2) = (b - a, c - a);
        let p = dir.cross(e2);
        let det = e1.dot(p);
        if det == 0.0 {
            return None; // the line lies in the triangle's plane: it crosses no interior
        }
        let inv = 1.0 / det;
        let s = origin - a;
        let u = s.dot(p) * inv;
        if !(0.0..=1.0).contains(&u) {
            return None;
        }
        let q = s.cross(e1);
        let v = dir.dot(q) * inv;
        if v < 0.0 || u + v > 1.0 {
            return None;
        }
        // det = (e1 × e2)·(−dir)… sign: det > 0 ⇔ dir · normal < 0 ⇔ entering.
        Some((e2.dot(q) * inv, det > 0.0))
    }

    /// Outward unit normal of triangle `k`.
    pub fn normal(&self, k: usize) -> Vec3 {
        let [a, b, c] = self.triangles[k];
        (b - a).cross(c - a).normalize_or_zero()
    }

    /// Length of `[t_min, t_max]` inside the tubes (skipping `skip_yarn`), from the crossings of
    /// the *whole line* in any order. Each yarn's tube is closed, so walking its crossings in
    /// order toggles inside/outside, starting outside at `t = −∞`; a second entry while inside
    /// (or exit while outside) is the same surface met again on a shared edge or vertex, and is
    /// ignored — this is what makes duplicates harmless. The crossings may stop at `t_max`: a
    /// yarn still entered after its last crossing is counted up to a finite `t_max` (the ray
    /// ends inside it).
    pub fn inside_length(
        crossings: &mut [Crossing],
        t_min: f64,
        t_max: f64,
        skip_yarn: Option<u32>,
    ) -> f64 {
        crossings.sort_unstable_by(|a, b| a.yarn.cmp(&b.yarn).then(a.t.total_cmp(&b.t)));
        let mut total = 0.0;
        let mut inside_since: Option<f64> = None;
        let mut current = u32::MAX;
        let open_to_end = |inside_since: Option<f64>| match inside_since {
            Some(t_in) if t_max.is_finite() => (t_max - t_in.max(t_min)).max(0.0),
            _ => 0.0,
        };
        for c in crossings.iter().filter(|c| Some(c.yarn) != skip_yarn) {
            if c.yarn != current {
                total += open_to_end(inside_since);
                current = c.yarn;
                inside_since = None;
            }
            match (inside_since, c.entering) {
                (None, true) => inside_since = Some(c.t),
                (Some(t_in), false) => {
                    total += (c.t.min(t_max) - t_in.max(t_min)).max(0.0);
                    inside_since = None;
                }
                _ => {}
            }
        }
        total + open_to_end(inside_since)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicate_crossings_on_shared_edges_count_once() {
        let mut c = [
            Crossing {
                t: 1.0,
                yarn: 0,
                entering: true,
            },
            Crossing {
                t: 1.0,
                yarn: 0,
                entering: true,
            },
            Crossing {
                t: 3.0,
                yarn: 0,
                entering: false,
            },
            Crossing {
                t: 3.0,
                yarn: 0,
                entering: false,
            },
        ];
        assert_eq!(YarnTriangles::inside_length(&mut c, 0.0, 10.0, None), 2.0);
        assert_eq!(YarnTriangles::inside_length(&mut c, 2.0, 10.0, None), 1.0);
        assert_eq!(
            YarnTriangles::inside_length(&mut c, 0.0, 10.0, Some(0)),
            0.0
        );
    }
}
