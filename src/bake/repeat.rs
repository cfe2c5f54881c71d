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
        let partners = translates(fabric);
        let mut wanted = vec![false; yarns.len()];
        for (k, earlier) in partners.iter().enumerate() {
            for &(j, _) in earlier {
                (wanted[j], wanted[k]) = (true, true);
            }
        }
        let points = control_points(fabric);
        let pools = surroundings(fabric, &points, reach_mm, &wanted);
        // A yarn's representative is the first earlier translate that is a representative and
        // whose surroundings match. Whether two yarns' surroundings match does not depend on
        // the classes, so each yarn's first match among all its earlier translates is found in
        // parallel; only when that one turns out not to be a representative does the search go
        // on, in yarn order, past it (the same answer as trying representatives alone).
        let matches = |k: usize, from: usize| {
            partners[k][from..]
                .iter()
                .position(|&(j, t)| covered_both_ways(&points, &pools[j], &pools[k], t))
                .map(|p| from + p)
        };
        let first_match: Vec<Option<usize>> = {
            use rayon::prelude::*;
            (0..yarns.len())
                .into_par_iter()
                .map(|k| matches(k, 0))
                .collect()
        };
        let mut representative: Vec<usize> = Vec::with_capacity(yarns.len());
        for (k, first) in first_match.into_iter().enumerate() {
            let mut at = first;
            while let Some(m) = at {
                let j = partners[k][m].0;
                if representative[j] == j {
                    break;
                }
                at = matches(k, m + 1);
            }
            representative.push(at.map_or(k, |m| partners[k][m].0));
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
    /// Its yarn's material and radius, as an index into the fabric's distinct pairs of them
    /// (32 bytes a point: a 641 × 641 draft has 8 M).
    kind: u32,
}

/// For each yarn, the earlier yarns it is a translate of, with the translation taking each onto
/// it, in yarn order: only these can share, so the other yarns' neighbourhoods (most of the
/// memory of a large draft's detection) are never made.
///
/// Being a translate is an equivalence (to [`SAME_POINT_MM`], thirteen orders of magnitude above
/// the rounding of a translated weave), so each yarn is compared with one member of each group
/// found so far, not with every earlier yarn: a 641 × 641 draft's ~400 000 pairs of parallel
/// yarns, most of them the same shape, took a minute to compare point by point.
fn translates(fabric: &Fabric) -> Vec<Vec<(usize, DVec3)>> {
    // Each group's members in yarn order; the first is the one compared with.
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut partners = Vec::with_capacity(fabric.yarns.len());
    for k in 0..fabric.yarns.len() {
        let group = groups
            .iter()
            .position(|members| translation(fabric, members[0], k).is_some());
        let Some(g) = group else {
            groups.push(vec![k]);
            partners.push(Vec::new());
            continue;
        };
        let start = |m: usize| fabric.yarns[m].control_points[0];
        partners.push(
            groups[g]
                .iter()
                .map(|&j| (j, start(k) - start(j)))
                .collect(),
        );
        groups[g].push(k);
    }
    partners
}

/// The translation taking yarn `j` onto yarn `k`, if `k` is `j` moved.
fn translation(fabric: &Fabric, j: usize, k: usize) -> Option<DVec3> {
    let (a, b) = (&fabric.yarns[j], &fabric.yarns[k]);
    let same_kind = a.material == b.material
        && a.section.key() == b.section.key()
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
    let mut kinds: Vec<(usize, (u8, u64, u64))> = Vec::new();
    let total = fabric.yarns.iter().map(|y| y.control_points.len()).sum();
    let mut points = Vec::with_capacity(total);
    for y in &fabric.yarns {
        let of = (y.material, y.section.key());
        let kind = kinds.iter().position(|&k| k == of).unwrap_or_else(|| {
            kinds.push(of);
            kinds.len() - 1
        }) as u32;
        points.extend(
            y.control_points
                .iter()
                .map(|&point| Neighbour { point, kind }),
        );
    }
    points
}

/// The surroundings of every yarn that is `wanted` (empty for the others), as indices into the
/// fabric's control points ([`control_points`]): the [`Pool`] of the points of every other yarn
/// within `reach + 2 SAME_POINT_MM` of its control polygon, where a translated neighbour is
/// looked for, those within `reach` marked near (the pool is a hair wider, so that a point at
/// exactly `reach` is never in one neighbourhood and missing from the other by rounding alone).
/// Indices, not copies: a 641 × 641 draft's neighbourhoods hold ~10⁸ points.
///
/// The points are bucketed in columns of side `reach / 2` over the fabric's plane (cloth is
/// thin: a column holds its whole thickness), and each yarn's polygon is walked in runs of
/// about `reach`. A run looks at the columns its reach overlaps, and tests each point there
/// first against the run's chord: the run's vertices lie within `δ` of the chord, so a point
/// whose distance to the chord is below `reach − δ` is within reach of the run, and one above
/// `reach + δ` is not. Only the thin band between is measured segment by segment. Testing
/// every point against each of the polygon's short segments (0.1 mm on a dense draft) instead
/// measured each point some twenty times and took a minute on a 641 × 641 draft.
fn surroundings(
    fabric: &Fabric,
    points: &[Neighbour],
    reach_mm: f64,
    wanted: &[bool],
) -> Vec<Pool> {
    use rayon::prelude::*;
    let pool_reach = reach_mm + 2.0 * SAME_POINT_MM;
    let cell = (0.5 * reach_mm).max(1e-3);
    let run_length = 2.0 * cell;
    let key = |p: DVec3| {
        let k = (p / cell).floor().as_i64vec3();
        [k.x, k.y]
    };
    // Every point with its position and yarn beside its index, column by column: a run's scan
    // then reads memory in order, and so do its marks (below), which are kept by position in
    // this list rather than by point index (8 M scattered reads on a 641 × 641 draft).
    struct Entry {
        point: DVec3,
        index: u32,
        yarn: u32,
    }
    let mut keyed: Vec<([i64; 2], u32, u32)> = Vec::with_capacity(points.len());
    for (m, yarn) in fabric.yarns.iter().enumerate() {
        for &point in &yarn.control_points {
            keyed.push((key(point), keyed.len() as u32, m as u32));
        }
    }
    keyed.sort_unstable();
    let mut columns: HashMap<[i64; 2], std::ops::Range<usize>> = HashMap::new();
    let mut entries: Vec<Entry> = Vec::with_capacity(keyed.len());
    for (position, &(k, index, yarn)) in keyed.iter().enumerate() {
        columns.entry(k).or_insert(position..position).end = position + 1;
        entries.push(Entry {
            point: points[index as usize].point,
            index,
            yarn,
        });
    }
    drop(keyed);
    // Far above the rounding of the distances (~1e-15 mm), far below any length that matters.
    const MARGIN_MM: f64 = 1e-9;
    // Per thread, what each point is to the yarn being examined: `2(j + 1)` in its pool,
    // `2(j + 1) + 1` near it too (anything else: not found yet).
    // Made once per rayon job, and the jobs are kept to at most 16 (each a whole fabric's
    // worth of zeroed memory: 33 MB for a 641 × 641 draft).
    let marks = || vec![0u32; points.len()];
    fabric
        .yarns
        .par_iter()
        .enumerate()
        .with_min_len(fabric.yarns.len().div_ceil(16).max(1))
        .map_init(marks, |marks, (j, yarn)| {
            if !wanted[j] {
                return Pool::new(points, std::iter::empty());
            }
            let (in_pool, in_near) = (2 * (j as u32 + 1), 2 * (j as u32 + 1) + 1);
            let own = &yarn.control_points;
            let mut found: Vec<u32> = Vec::new();
            let mut first = 0;
            while first < own.len() {
                // The run: vertices first..=last, at least one segment (or the lone point).
                let mut last = (first + 1).min(own.len() - 1);
                let mut length = own[first].distance(own[last]);
                while last + 1 < own.len()
                    && length + own[last].distance(own[last + 1]) <= run_length
                {
                    length += own[last].distance(own[last + 1]);
                    last += 1;
                }
                let run = &own[first..=last];
                let (a, b) = (run[0], run[run.len() - 1]);
                let deviation = run
                    .iter()
                    .map(|&v| point_segment_distance(v, a, b))
                    .fold(0.0, f64::max);
                let (lo, hi) = run
                    .iter()
                    .fold((a, a), |(lo, hi), &v| (lo.min(v), hi.max(v)));
                let (lo, hi) = (key(lo - pool_reach), key(hi + pool_reach));
                for x in lo[0]..=hi[0] {
                    for y in lo[1]..=hi[1] {
                        let Some(range) = columns.get(&[x, y]) else {
                            continue;
                        };
                        for (position, e) in entries[range.clone()].iter().enumerate() {
                            let position = range.start + position;
                            if e.yarn as usize == j {
                                continue;
                            }
                            let p = e.point;
                            let to_chord = point_segment_distance(p, a, b);
                            if to_chord - deviation > pool_reach + MARGIN_MM {
                                continue;
                            }
                            // Only now the mark (a scattered read): most points are far.
                            let mark = &mut marks[position];
                            if *mark == in_near {
                                continue;
                            }
                            let distance = || {
                                run.windows(2)
                                    .map(|s| point_segment_distance(p, s[0], s[1]))
                                    .fold(point_segment_distance(p, a, a), f64::min)
                            };
                            let within = |r: f64| {
                                to_chord + deviation < r - MARGIN_MM
                                    || (to_chord - deviation <= r + MARGIN_MM && distance() <= r)
                            };
                            if *mark != in_pool {
                                if !within(pool_reach) {
                                    continue;
                                }
                                found.push(position as u32);
                                *mark = in_pool;
                            }
                            if within(reach_mm) {
                                *mark = in_near;
                            }
                        }
                    }
                }
                if last + 1 >= own.len() {
                    break;
                }
                first = last;
            }
            Pool::new(
                points,
                found.iter().map(|&position| {
                    let near = marks[position as usize] == in_near;
                    (entries[position as usize].index, near)
                }),
            )
        })
        .collect()
}

/// A yarn's surroundings to look points up in: the points within reach of it and those a hair
/// further, each marked whether it is near ([`surroundings`]), sorted along the coordinate axis
/// in which they spread furthest, so a lookup scans the few points level with the one sought
/// (along a warp yarn, sorting by x would put a whole parallel neighbour in the window). Each
/// entry holds its coordinate on that axis as an `f32` beside the index, so sorting and
/// searching read the pool in order instead of the scattered points: rounding to `f32` keeps
/// the order, so the window of a lookup rounded the same way holds every point it must.
struct Pool {
    axis: usize,
    /// `(coordinate, index | NEAR)`: [`NEAR`] set for the points within `reach`.
    sorted: Vec<(f32, u32)>,
}

/// The bit of a pool entry's index that marks a point within `reach` (indices stay below it:
/// the weave limits keep a fabric to a few tens of millions of control points).
const NEAR: u32 = 1 << 31;

impl Pool {
    /// The pool of `entries`, `(index, near)` pairs into `points`.
    fn new(points: &[Neighbour], entries: impl Iterator<Item = (u32, bool)>) -> Self {
        let entries: Vec<(u32, bool)> = entries.collect();
        let (lo, hi) = entries.iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), &(i, _)| {
                (
                    lo.min(points[i as usize].point),
                    hi.max(points[i as usize].point),
                )
            },
        );
        let extent = (hi - lo).to_array();
        let axis = (0..3).fold(0, |best, a| if extent[a] > extent[best] { a } else { best });
        let mut sorted: Vec<(f32, u32)> = entries
            .into_iter()
            .map(|(i, near)| {
                assert!(i < NEAR, "control point index {i} past the pool's range");
                (
                    points[i as usize].point[axis] as f32,
                    i | if near { NEAR } else { 0 },
                )
            })
            .collect();
        sorted.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        Self { axis, sorted }
    }

    /// The points within `reach`, as indices, in the pool's order.
    fn near(&self) -> impl Iterator<Item = u32> + '_ {
        self.sorted
            .iter()
            .filter(|e| e.1 & NEAR != 0)
            .map(|e| e.1 & !NEAR)
    }
}

/// True when `j`'s near points moved by `t` are all points of `k`'s pool, and `k`'s moved
/// back are all points of `j`'s (all index `points`).
///
/// The two directions are checked in alternate chunks: when `j` lies at the fabric's edge, all
/// of its neighbours are found around `k` and only `k`'s other side is missing, so checking one
/// direction to the end first would cost a whole neighbourhood for every such pair.
fn covered_both_ways(points: &[Neighbour], pool_j: &Pool, pool_k: &Pool, t: DVec3) -> bool {
    const CHUNK: usize = 256;
    let mut forward = (pool_j.near(), Lookup::new(pool_k), t);
    let mut back = (pool_k.near(), Lookup::new(pool_j), -t);
    loop {
        let mut done = true;
        for (near, lookup, t) in [&mut forward, &mut back] {
            for i in near.by_ref().take(CHUNK) {
                done = false;
                if !lookup.contains(points, points[i as usize], *t) {
                    return false;
                }
            }
        }
        if done {
            return true;
        }
    }
}

/// Point lookups in one [`Pool`], each starting its search where the last one ended: the points
/// looked up come in another pool's order, along the same axis (a translate's pool spreads the
/// same way), so the next one is usually level with the last one found.
struct Lookup<'a> {
    pool: &'a Pool,
    cursor: usize,
}

impl<'a> Lookup<'a> {
    fn new(pool: &'a Pool) -> Self {
        Self { pool, cursor: 0 }
    }

    /// True when `n` moved by `t` is a point of the pool of the same kind.
    fn contains(&mut self, points: &[Neighbour], n: Neighbour, t: DVec3) -> bool {
        let axis = self.pool.axis;
        let sorted = &self.pool.sorted;
        let p = n.point + t;
        // A point at least `p − SAME_POINT_MM` along the axis has a key at least `low`, and
        // one at most `p + SAME_POINT_MM` a key at most `high` (rounding is monotonic).
        let (low, high) = (
            (p[axis] - SAME_POINT_MM) as f32,
            (p[axis] + SAME_POINT_MM) as f32,
        );
        let below = |q: (f32, u32)| q.0 < low;
        // The first pool point not below the window (the index `partition_point` gives over the
        // whole pool), by galloping from the cursor to a bracket `lo..=hi`, then a binary search.
        let len = sorted.len();
        let c = self.cursor.min(len);
        let (mut lo, mut hi);
        let mut step = 1;
        if c < len && below(sorted[c]) {
            // Every index up to c is below: look further on.
            lo = c + 1;
            hi = lo.min(len);
            while hi < len && below(sorted[hi]) {
                lo = hi + 1;
                hi = (lo + step).min(len);
                step *= 2;
            }
        } else {
            // sorted[c] is not below (or c is the end): look back.
            hi = c;
            loop {
                let probe = hi.saturating_sub(step);
                if probe == 0 {
                    lo = 0;
                    break;
                }
                if below(sorted[probe]) {
                    lo = probe + 1;
                    break;
                }
                hi = probe;
                step *= 2;
            }
        }
        let start = lo + sorted[lo..hi].partition_point(|&q| below(q));
        self.cursor = start;
        sorted[start..]
            .iter()
            .take_while(|q| q.0 <= high)
            .map(|&(_, q)| &points[(q & !NEAR) as usize])
            .any(|q| q.kind == n.kind && q.point.distance(p) <= SAME_POINT_MM)
    }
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
    fn a_lookup_from_its_cursor_finds_what_a_search_of_the_whole_pool_finds() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(7);
        // Points on a coarse lattice (so that many queries hit one exactly), two materials.
        let points: Vec<Neighbour> = (0..400)
            .map(|_| Neighbour {
                point: DVec3::new(
                    rng.random_range(0..20) as f64 * 0.1,
                    rng.random_range(0..5) as f64 * 0.1,
                    0.0,
                ),
                kind: rng.random_range(0..2),
            })
            .collect();
        let pool = Pool::new(&points, (0..200).map(|i| (i, i % 3 == 0)));
        assert_eq!(pool.near().count(), 67);
        let mut lookup = Lookup::new(&pool);
        let mut hits = 0;
        for _ in 0..2000 {
            let n = points[rng.random_range(0..points.len())];
            let t = DVec3::new(rng.random_range(-3..4) as f64 * 0.1, 0.0, 0.0);
            let p = n.point + t;
            let expected = pool.sorted.iter().any(|&(_, q)| {
                let q = &points[(q & !NEAR) as usize];
                q.kind == n.kind && q.point.distance(p) <= SAME_POINT_MM
            });
            assert_eq!(lookup.contains(&points, n, t), expected, "{p}");
            hits += usize::from(expected);
        }
        assert!(hits > 200 && hits < 1800, "{hits} of 2000 found");
    }

    #[test]
    fn a_reach_wider_than_the_patch_shares_nothing() {
        let fabric = paper();
        let classes = RepeatClasses::detect(&fabric, 1e3);
        assert_eq!(classes, RepeatClasses::unshared(fabric.yarns.len()));
    }
}
