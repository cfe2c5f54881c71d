//! The weave's repeat: yarns whose neighbourhoods are the same up to a translation see the same
//! light, so one representative per class is baked and the others share its tables.
//!
//! Two yarns `j` and `k` are in one class when, for one translation `t`,
//! - `k`'s control points are `j`'s plus `t` (same count, same radius, material and end
//!   condition): the same spline, hence the same `(u, v)` grid;
//! - every control point of another yarn within `reach` of `j`'s control polygon reappears,
//!   translated by `t`, as a control point of a yarn of the same material and radius near `k`,
//!   and the other way round.
//!
//! `reach` is how far the tables look: shadow rays cross the fabric's thickness `T` over a
//! horizontal distance `T / tan(elevation)`, and L3's hemisphere rays mostly land within a few
//! `T` ([`default_reach_mm`]). Beyond it the test is blind, which is what sharing costs: light
//! that comes from further away (a grazing L3 ray reaching the patch's edge) is taken from the
//! representative's surroundings. Yarns near the edge see no neighbour on one side and stay
//! alone in their class, so they are always baked exactly.

use crate::geometry::spline::point_segment_distance;
use crate::weave::Fabric;
use glam::DVec3;
use std::collections::HashMap;

/// Control points closer than this (mm) are the same point: far below any length that changes
/// the light (0.1 µm), far above the rounding of a translated weave (~1e-13 mm).
const SAME_POINT_MM: f64 = 1e-4;

/// Which yarn's tables every yarn uses.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RepeatClasses {
    /// `representative[k]` ≤ `k`; a representative is its own.
    representative: Vec<usize>,
}

impl RepeatClasses {
    /// Every yarn its own class: nothing shared.
    pub fn unshared(yarns: usize) -> Self {
        Self {
            representative: (0..yarns).collect(),
        }
    }

    /// Classes from a stored table (`representative[k]` for each yarn); `None` unless every
    /// entry points at an earlier-or-same yarn that is its own representative.
    pub fn from_table(representative: Vec<usize>) -> Option<Self> {
        let valid = representative
            .iter()
            .enumerate()
            .all(|(k, &r)| r <= k && representative[r] == r);
        valid.then_some(Self { representative })
    }

    /// The classes of `fabric`'s yarns under neighbourhoods of `reach_mm` (see the module docs).
    pub fn detect(fabric: &Fabric, reach_mm: f64) -> Self {
        let yarns = &fabric.yarns;
        // The earlier yarns each yarn is a translate of, with the translation, in yarn order:
        // only these can share, so the other yarns' neighbourhoods (most of the memory of a
        // large draft's detection) are never made.
        let partners: Vec<Vec<(usize, DVec3)>> = (0..yarns.len())
            .map(|k| {
                (0..k)
                    .filter_map(|j| translation(fabric, j, k).map(|t| (j, t)))
                    .collect()
            })
            .collect();
        let mut wanted = vec![false; yarns.len()];
        for (k, earlier) in partners.iter().enumerate() {
            for &(j, _) in earlier {
                (wanted[j], wanted[k]) = (true, true);
            }
        }
        let points = control_points(fabric);
        let near = neighbourhoods(fabric, &points, reach_mm, &wanted);
        // The matching pool is a hair wider, so a point at exactly `reach` is never in one
        // neighbourhood and missing from the other by rounding alone.
        let pools: Vec<Pool> =
            neighbourhoods(fabric, &points, reach_mm + 2.0 * SAME_POINT_MM, &wanted)
                .into_iter()
                .map(|indices| Pool::new(&points, indices))
                .collect();
        let mut representative: Vec<usize> = Vec::with_capacity(yarns.len());
        for (k, earlier) in partners.iter().enumerate() {
            let rep = earlier
                .iter()
                .find(|&&(j, t)| {
                    representative[j] == j
                        && covered(&points, &near[j], t, &pools[k])
                        && covered(&points, &near[k], -t, &pools[j])
                })
                .map_or(k, |&(j, _)| j);
            representative.push(rep);
        }
        Self { representative }
    }

    /// The yarn whose tables `yarn` uses.
    pub fn representative(&self, yarn: usize) -> usize {
        self.representative[yarn]
    }

    /// `representative(k)` for every yarn, in yarn order.
    pub fn table(&self) -> &[usize] {
        &self.representative
    }

    /// True when `yarn` is baked (it is its own representative).
    pub fn is_representative(&self, yarn: usize) -> bool {
        self.representative[yarn] == yarn
    }

    /// Number of classes: the yarns actually baked.
    pub fn class_count(&self) -> usize {
        (0..self.representative.len())
            .filter(|&k| self.is_representative(k))
            .count()
    }

    /// Number of yarns.
    pub fn len(&self) -> usize {
        self.representative.len()
    }

    /// No yarns (and so no classes).
    pub fn is_empty(&self) -> bool {
        self.representative.is_empty()
    }
}

/// The neighbourhood reach for a fabric of thickness `thickness_mm` (z extent of its tubes)
/// lit by suns whose lowest apparent elevation is `min_elevation_deg`: the horizontal run of a
/// shadow ray through the fabric, plus two thicknesses for L3's rays between yarns.
pub fn default_reach_mm(thickness_mm: f64, min_elevation_deg: f64) -> f64 {
    // A sun at the horizon would make every yarn see the whole patch: the floor of 1° keeps
    // the reach finite (sharing then simply finds no class at such a patch size).
    let elevation = min_elevation_deg.max(1.0).to_radians();
    thickness_mm / elevation.tan() + 2.0 * thickness_mm
}

/// A control point of another yarn near the one examined.
#[derive(Clone, Copy, Debug)]
struct Neighbour {
    point: DVec3,
    material: usize,
    radius_bits: u64,
}

/// The translation taking yarn `j` onto yarn `k`, if `k` is `j` moved.
fn translation(fabric: &Fabric, j: usize, k: usize) -> Option<DVec3> {
    let (a, b) = (&fabric.yarns[j], &fabric.yarns[k]);
    let same_kind = a.material == b.material
        && a.radius_mm.to_bits() == b.radius_mm.to_bits()
        && a.periodic == b.periodic
        && a.control_points.len() == b.control_points.len()
        && !a.control_points.is_empty();
    if !same_kind {
        return None;
    }
    let t = b.control_points[0] - a.control_points[0];
    a.control_points
        .iter()
        .zip(&b.control_points)
        .all(|(p, q)| (*p + t).distance(*q) <= SAME_POINT_MM)
        .then_some(t)
}

/// Every control point of the fabric with its kind, in yarn order: what neighbourhoods index.
fn control_points(fabric: &Fabric) -> Vec<Neighbour> {
    fabric
        .yarns
        .iter()
        .flat_map(|y| {
            y.control_points.iter().map(move |&point| Neighbour {
                point,
                material: y.material,
                radius_bits: y.radius_mm.to_bits(),
            })
        })
        .collect()
}

/// Control points of every other yarn within `reach_mm` of each yarn's control polygon, as
/// indices into `points` ([`control_points`]), for every yarn that is `wanted` (none for the
/// others). Indices, not copies: a 641 × 641 draft's neighbourhoods hold ~10⁸ points. The
/// points are bucketed in cubes of side `reach_mm`, so each polygon segment looks only at the
/// few cubes its reach overlaps: linear in the fabric's size, not quadratic.
fn neighbourhoods(
    fabric: &Fabric,
    points: &[Neighbour],
    reach_mm: f64,
    wanted: &[bool],
) -> Vec<Vec<u32>> {
    let cell = reach_mm.max(1e-3);
    let key = |p: DVec3| (p / cell).floor().as_i64vec3().to_array();
    let owner: Vec<usize> = fabric
        .yarns
        .iter()
        .enumerate()
        .flat_map(|(m, y)| std::iter::repeat_n(m, y.control_points.len()))
        .collect();
    let mut cubes: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
    for (i, n) in points.iter().enumerate() {
        cubes.entry(key(n.point)).or_default().push(i as u32);
    }
    // `taken[i] == j + 1`: point i is already in yarn j's neighbourhood.
    let mut taken = vec![0usize; points.len()];
    fabric
        .yarns
        .iter()
        .enumerate()
        .map(|(j, yarn)| {
            if !wanted[j] {
                return Vec::new();
            }
            let own = &yarn.control_points;
            let segments: Vec<(DVec3, DVec3)> = if own.len() == 1 {
                vec![(own[0], own[0])]
            } else {
                own.windows(2).map(|s| (s[0], s[1])).collect()
            };
            let mut found = Vec::new();
            for (a, b) in segments {
                let (lo, hi) = (key(a.min(b) - reach_mm), key(a.max(b) + reach_mm));
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        for z in lo[2]..=hi[2] {
                            for &i in cubes.get(&[x, y, z]).into_iter().flatten() {
                                let iu = i as usize;
                                if owner[iu] != j
                                    && taken[iu] != j + 1
                                    && point_segment_distance(points[iu].point, a, b) <= reach_mm
                                {
                                    taken[iu] = j + 1;
                                    found.push(i);
                                }
                            }
                        }
                    }
                }
            }
            found
        })
        .collect()
}

/// A neighbourhood to look points up in: its indices into the control points sorted along the
/// coordinate axis in which it is longest, so a lookup scans the few points level with the one
/// sought (along a warp yarn, sorting by x would put a whole parallel neighbour in the window).
struct Pool {
    axis: usize,
    sorted: Vec<u32>,
}

impl Pool {
    fn new(points: &[Neighbour], mut sorted: Vec<u32>) -> Self {
        let (lo, hi) = sorted.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &i| {
                (
                    lo.min(points[i as usize].point),
                    hi.max(points[i as usize].point),
                )
            },
        );
        let extent = (hi - lo).to_array();
        let axis = (0..3).fold(0, |best, a| if extent[a] > extent[best] { a } else { best });
        sorted.sort_by(|&a, &b| {
            points[a as usize].point[axis].total_cmp(&points[b as usize].point[axis])
        });
        Self { axis, sorted }
    }
}

/// True when every neighbour moved by `t` is a point of `pool` of the same kind; both index
/// `points`.
fn covered(points: &[Neighbour], neighbours: &[u32], t: DVec3, pool: &Pool) -> bool {
    let at = |i: u32| &points[i as usize];
    let axis = pool.axis;
    neighbours.iter().all(|&i| {
        let n = at(i);
        let p = n.point + t;
        let start = pool
            .sorted
            .partition_point(|&q| at(q).point[axis] < p[axis] - SAME_POINT_MM);
        pool.sorted[start..]
            .iter()
            .map(|&q| at(q))
            .take_while(|q| q.point[axis] <= p[axis] + SAME_POINT_MM)
            .any(|q| {
                q.material == n.material
                    && q.radius_bits == n.radius_bits
                    && q.point.distance(p) <= SAME_POINT_MM
            })
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn paper() -> Fabric {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");
        crate::weave::load(std::path::Path::new(path)).expect("the shipped weave loads")
    }

    #[test]
    fn a_plain_weave_has_two_interior_classes_per_set_and_lone_edge_yarns() {
        let fabric = paper();
        let classes = RepeatClasses::detect(&fabric, 1.2);
        let n = fabric.yarns.len();
        assert_eq!(classes.len(), n);
        // Every yarn shares only with a yarn of its own set and material, moved by whole repeats.
        for k in 0..n {
            let r = classes.representative(k);
            assert!(classes.is_representative(r));
            let (a, b) = (&fabric.yarns[r], &fabric.yarns[k]);
            assert_eq!(a.set, b.set);
            assert_eq!(a.material, b.material);
            assert_eq!(
                (b.index - a.index) % 2,
                0,
                "plain weave repeats every 2 yarns"
            );
        }
        // The first yarn of each set sees no neighbour on one side: alone in its class.
        for (k, y) in fabric.yarns.iter().enumerate() {
            if y.index == 0 {
                assert!(classes.is_representative(k));
                assert!((k + 1..n).all(|m| classes.representative(m) != k));
            }
        }
        assert!(classes.class_count() < n / 2, "{:?}", classes.table());
        assert_eq!(
            RepeatClasses::from_table(classes.table().to_vec()),
            Some(classes.clone())
        );
        assert_eq!(RepeatClasses::from_table(vec![1, 1]), None);
    }

    #[test]
    fn a_reach_wider_than_the_patch_shares_nothing() {
        let fabric = paper();
        let classes = RepeatClasses::detect(&fabric, 1e3);
        assert_eq!(classes, RepeatClasses::unshared(fabric.yarns.len()));
    }
}
