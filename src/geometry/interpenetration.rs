//! Yarns that pass through each other. Attenuation (`exp(−τ L)` over chords through other
//! yarns) and shadow masks assume tubes never overlap, so a weave whose crossings are too low
//! for its radii must be reported, with which yarns and where.
//!
//! Method: the sampled axis of every yarn is cut into chunks of up to `CHUNK_SEGMENTS`
//! consecutive segments (at most `CHUNK_LENGTH_MM` long), each under a box grown by half the
//! largest overlap distance. The chunks go into a uniform grid (a sorted array of (cell, chunk)
//! entries, cells about a chunk's size); chunk pairs of different yarns whose boxes overlap are
//! compared once, in the cell holding the low corner of their boxes' overlap, cells in
//! parallel. Within a pair only the segments whose own boxes meet the other chunk's box are
//! compared, so a crossing costs a few segment pairs, and yarns that are not neighbours never
//! meet. (The first version put every segment in a hash map of cells: 6.5 minutes on a
//! 641 × 641 draft; see docs/weave-files.md for the figures.)
//! Pairs whose polyline distance is within the overlap distance plus both sampling chord
//! tolerances are refined by Newton's method on the two splines, so the decision is made on the
//! exact axes: `|A(t_a) − B(t_b)| < r_a + r_b − tolerance`. For flattened sections `r_a` and
//! `r_b` are the sections' reach towards each other along the line between the two axis points
//! (their support functions, in each yarn's section plane): exact for round yarns, for crossing
//! straight yarns (the overlap of the sections' extents along their common normal is what
//! decides) and for parallel ones side by side, and otherwise an overlap of the extents, which
//! can report a contact the tubes do not have but never misses one. Overlapping segment pairs of one yarn
//! pair are grouped into contiguous regions, and each region is reported once at its deepest
//! point.
//!
//! A yarn's overlap with itself (a loop tighter than its diameter) is not checked.

use super::FabricGeometry;
use super::spline::CubicSpline;
use super::uv::AxisSample;
use glam::DVec3;
use serde::Serialize;

/// Two yarns whose tubes overlap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Interpenetration {
    /// Yarn indices (into `Fabric::yarns`), `yarn_a < yarn_b`.
    pub yarn_a: usize,
    /// See `yarn_a`.
    pub yarn_b: usize,
    /// Midpoint between the two axes at the deepest point, mm.
    pub position_mm: [f64; 3],
    /// `r_a + r_b` minus the axis distance there, mm (how far the tubes overlap; `r` a round
    /// yarn's radius, a flattened one's reach towards the other).
    pub depth_mm: f64,
    /// Arc length along each yarn of the deepest point, mm.
    pub v_a_mm: f64,
    /// See `v_a_mm`.
    pub v_b_mm: f64,
}

/// Longest run of consecutive axis segments of one yarn grouped under one box, and the longest
/// such run's extent along the yarn, mm: short enough that a chunk near a crossing holds few
/// segments far from it, long enough that the grid holds few chunks.
const CHUNK_SEGMENTS: usize = 16;
const CHUNK_LENGTH_MM: f64 = 0.5;

/// Every overlap deeper than `tolerance_mm` between tubes of different yarns.
pub fn find(geometry: &FabricGeometry, tolerance_mm: f64) -> Vec<Interpenetration> {
    use rayon::prelude::*;
    let yarns = geometry.yarns();
    let max_radius = yarns.iter().map(reach_of).fold(0.0, f64::max);
    let max_chord_error = geometry.options().chord_tolerance_mm;
    // Two segments can matter only when closer than this.
    let reach = 2.0 * max_radius + 2.0 * max_chord_error;
    let grow = DVec3::splat(0.5 * reach);
    // Chunks of consecutive segments with their boxes grown by half the reach: two segments
    // closer than `reach` lie in chunks whose boxes overlap.
    let chunks: Vec<Chunk> = yarns
        .par_iter()
        .enumerate()
        .flat_map_iter(|(yarn, y)| chunks_of(yarn as u32, y.surface().samples(), grow))
        .collect();
    if chunks.is_empty() {
        return Vec::new();
    }
    let mean_extent = chunks
        .iter()
        .map(|c| (c.hi - c.lo).max_element())
        .sum::<f64>()
        / chunks.len() as f64;
    let cell = mean_extent.max(1e-9);
    let cell_range = |c: &Chunk| {
        (
            (c.lo / cell).floor().as_ivec3(),
            (c.hi / cell).floor().as_ivec3(),
        )
    };
    // (cell, chunk) for every cell a chunk's box touches, sorted by cell: a flat array instead
    // of a hash map of vectors (one allocation, cache-friendly runs, parallel sort).
    let mut entries: Vec<(u64, u32)> = chunks
        .par_iter()
        .enumerate()
        .flat_map_iter(|(id, c)| {
            let (lo, hi) = cell_range(c);
            (lo.x..=hi.x).flat_map(move |x| {
                (lo.y..=hi.y)
                    .flat_map(move |y| (lo.z..=hi.z).map(move |z| (cell_key(x, y, z), id as u32)))
            })
        })
        .collect();
    entries.par_sort_unstable();
    let runs: Vec<&[(u64, u32)]> = entries.chunk_by(|a, b| a.0 == b.0).collect();
    let contacts: Vec<Contact> = runs
        .par_iter()
        .flat_map_iter(|run| {
            let key = run[0].0;
            let mut found = Vec::new();
            for (i, &(_, ia)) in run.iter().enumerate() {
                for &(_, ib) in &run[i + 1..] {
                    let (ca, cb) = (&chunks[ia as usize], &chunks[ib as usize]);
                    if ca.yarn == cb.yarn || !ca.overlaps(cb) {
                        continue;
                    }
                    // Visit each pair once: in the cell of the low corner of the boxes' overlap.
                    let corner = ca.lo.max(cb.lo);
                    let c = (corner / cell).floor().as_ivec3();
                    if cell_key(c.x, c.y, c.z) != key {
                        continue;
                    }
                    chunk_contacts(geometry, ca, cb, reach, tolerance_mm, &mut found);
                }
            }
            found
        })
        .collect();
    group_into_regions(contacts, |a, b| reach_of(&yarns[a]) + reach_of(&yarns[b]))
}

/// The farthest a yarn's surface lies from its axis, mm.
fn reach_of(y: &super::YarnGeometry) -> f64 {
    y.section().bounding_radius()
}

/// How far the sections of `ya` at `ta` and `yb` at `tb` reach towards each other along the
/// line between their axis points `pa`, `pb`: `r_a + r_b` for round yarns.
fn reach_between(
    ya: &super::YarnGeometry,
    ta: f64,
    yb: &super::YarnGeometry,
    tb: f64,
    pa: DVec3,
    pb: DVec3,
) -> f64 {
    if let (Some(ra), Some(rb)) = (ya.section().round_radius(), yb.section().round_radius()) {
        return ra + rb;
    }
    let n = pb - pa;
    if n.length_squared() < 1e-24 {
        // The axes meet: every direction is as good; the larger of the sums of the reaches.
        let h = ya.section().half_height() + yb.section().half_height();
        let w = ya.section().half_width() + yb.section().half_width();
        return h.max(w);
    }
    let n = n.normalize();
    let across = |y: &super::YarnGeometry, t: f64, dir: DVec3| {
        let f = y.surface().axis_frame_at(t);
        y.profile()
            .support(glam::DVec2::new(dir.dot(f.normal), dir.dot(f.binormal())))
    };
    across(ya, ta, n) + across(yb, tb, -n)
}

/// A cell's coordinates packed in one sortable key (21 bits each, offset to be non-negative:
/// ±10⁶ cells of ≥ 0.1 mm, far beyond any cloth).
fn cell_key(x: i32, y: i32, z: i32) -> u64 {
    const OFFSET: i64 = 1 << 20;
    const MASK: u64 = (1 << 21) - 1;
    let f = |v: i32| ((v as i64 + OFFSET) as u64) & MASK;
    (f(x) << 42) | (f(y) << 21) | f(z)
}

/// Consecutive axis segments of one yarn under one box (grown by `grow`).
struct Chunk {
    yarn: u32,
    /// Index of the first sample; the chunk holds segments `first .. first + count`.
    first: u32,
    count: u32,
    lo: DVec3,
    hi: DVec3,
}

impl Chunk {
    fn overlaps(&self, other: &Chunk) -> bool {
        self.lo.cmple(other.hi).all() && other.lo.cmple(self.hi).all()
    }
}

fn chunks_of(yarn: u32, samples: &[AxisSample], grow: DVec3) -> Vec<Chunk> {
    let mut out = Vec::new();
    let segments = samples.len().saturating_sub(1);
    let mut first = 0;
    while first < segments {
        let mut end = first + 1;
        while end < segments
            && end - first < CHUNK_SEGMENTS
            && samples[first].position.distance(samples[end + 1].position) <= CHUNK_LENGTH_MM
        {
            end += 1;
        }
        let (lo, hi) = samples[first..=end].iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), s| (lo.min(s.position), hi.max(s.position)),
        );
        out.push(Chunk {
            yarn,
            first: first as u32,
            count: (end - first) as u32,
            lo: lo - grow,
            hi: hi + grow,
        });
        first = end;
    }
    out
}

/// The segments of `a` and `b` closer than the overlap distance, refined on the splines; those
/// deeper than `tolerance_mm` are pushed to `out`.
fn chunk_contacts(
    geometry: &FabricGeometry,
    a: &Chunk,
    b: &Chunk,
    reach: f64,
    tolerance_mm: f64,
    out: &mut Vec<Contact>,
) {
    let yarns = geometry.yarns();
    let max_chord_error = geometry.options().chord_tolerance_mm;
    let (a, b) = if a.yarn < b.yarn { (a, b) } else { (b, a) };
    let (ya, yb) = (&yarns[a.yarn as usize], &yarns[b.yarn as usize]);
    let limit = reach_of(ya) + reach_of(yb);
    let half = DVec3::splat(0.5 * reach);
    // Segments of one chunk whose own grown box meets the other chunk's box.
    let near = |c: &Chunk, other: &Chunk, samples: &[AxisSample]| -> Vec<usize> {
        (c.first as usize..(c.first + c.count) as usize)
            .filter(|&k| {
                let (p, q) = (samples[k].position, samples[k + 1].position);
                let (lo, hi) = (p.min(q) - half, p.max(q) + half);
                lo.cmple(other.hi).all() && other.lo.cmple(hi).all()
            })
            .collect()
    };
    let (sa, sb) = (ya.surface().samples(), yb.surface().samples());
    let (na, nb) = (near(a, b, sa), near(b, a, sb));
    // Per segment of `a`, only its closest segment of `b` is refined on the splines: the
    // deepest contact near a point of `a` is there, and regions are grouped along `a`. Refining
    // every close pair cost (overlap / segment length)² spline refinements where thick yarns
    // lie against each other along their whole length (a 16 × 16 weave took 12 s).
    for &i in &na {
        let closest = nb
            .iter()
            .map(|&j| {
                let (d, fa, fb) = segment_distance(
                    sa[i].position,
                    sa[i + 1].position,
                    sb[j].position,
                    sb[j + 1].position,
                );
                (j, d, fa, fb)
            })
            .filter(|&(_, d, _, _)| d < limit + 2.0 * max_chord_error)
            .min_by(|x, y| x.1.total_cmp(&y.1));
        if let Some((j, _, fa, fb)) = closest {
            let ta = sa[i].t + fa * (sa[i + 1].t - sa[i].t);
            let tb = sb[j].t + fb * (sb[j + 1].t - sb[j].t);
            let (spline_a, spline_b) = (ya.surface().spline(), yb.surface().spline());
            let (ta, tb, d) = closest_on_splines(spline_a, spline_b, ta, tb);
            let (pa, pb) = (spline_a.position(ta), spline_b.position(tb));
            let limit = reach_between(ya, ta, yb, tb, pa, pb);
            if d < limit - tolerance_mm {
                out.push(Contact {
                    yarn_a: a.yarn,
                    yarn_b: b.yarn,
                    v_a: spline_a.arc_length_at(ta),
                    v_b: spline_b.arc_length_at(tb),
                    position: 0.5 * (pa + pb),
                    depth: limit - d,
                });
            }
        }
    }
}

struct Contact {
    yarn_a: u32,
    yarn_b: u32,
    v_a: f64,
    v_b: f64,
    position: DVec3,
    depth: f64,
}

/// One report per contiguous overlap region of a yarn pair (contacts closer along yarn a than
/// the overlap distance belong together), at its deepest contact.
fn group_into_regions(
    mut contacts: Vec<Contact>,
    reach: impl Fn(usize, usize) -> f64,
) -> Vec<Interpenetration> {
    contacts.sort_by(|a, b| {
        (a.yarn_a, a.yarn_b)
            .cmp(&(b.yarn_a, b.yarn_b))
            .then(a.v_a.total_cmp(&b.v_a))
    });
    let mut out: Vec<Interpenetration> = Vec::new();
    let mut last_v_a = f64::NEG_INFINITY;
    for c in contacts {
        let (a, b) = (c.yarn_a as usize, c.yarn_b as usize);
        let report = Interpenetration {
            yarn_a: a,
            yarn_b: b,
            position_mm: c.position.to_array(),
            depth_mm: c.depth,
            v_a_mm: c.v_a,
            v_b_mm: c.v_b,
        };
        match out.last_mut() {
            Some(r) if r.yarn_a == a && r.yarn_b == b && c.v_a - last_v_a <= reach(a, b) => {
                if c.depth > r.depth_mm {
                    *r = report;
                }
            }
            _ => out.push(report),
        }
        last_v_a = c.v_a;
    }
    out
}

/// Closest points of segments `p0–p1` and `q0–q1`: distance and the two segment fractions.
fn segment_distance(p0: DVec3, p1: DVec3, q0: DVec3, q1: DVec3) -> (f64, f64, f64) {
    let (d1, d2, r) = (p1 - p0, q1 - q0, p0 - q0);
    let (a, e, f) = (d1.dot(d1), d2.dot(d2), d2.dot(r));
    let (s, t);
    if a <= 1e-30 && e <= 1e-30 {
        return (p0.distance(q0), 0.0, 0.0);
    }
    if a <= 1e-30 {
        s = 0.0;
        t = (f / e).clamp(0.0, 1.0);
    } else {
        let c = d1.dot(r);
        if e <= 1e-30 {
            t = 0.0;
            s = (-c / a).clamp(0.0, 1.0);
        } else {
            let b = d1.dot(d2);
            let denom = a * e - b * b;
            let s0 = if denom > 1e-30 * a * e {
                ((b * f - c * e) / denom).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let t0 = (b * s0 + f) / e;
            if t0 < 0.0 {
                t = 0.0;
                s = (-c / a).clamp(0.0, 1.0);
            } else if t0 > 1.0 {
                t = 1.0;
                s = ((b - c) / a).clamp(0.0, 1.0);
            } else {
                t = t0;
                s = s0;
            }
        }
    }
    ((p0 + s * d1).distance(q0 + t * d2), s, t)
}

/// Newton's method on `|A(s) − B(t)|²` from the polyline's closest parameters; returns the
/// refined parameters and distance (or the start, if the iteration does not improve on it).
fn closest_on_splines(a: &CubicSpline, b: &CubicSpline, s0: f64, t0: f64) -> (f64, f64, f64) {
    let dist = |s: f64, t: f64| a.position(s).distance(b.position(t));
    let (mut s, mut t) = (s0, t0);
    for _ in 0..20 {
        let (pa, pb) = (a.eval(s), b.eval(t));
        let d = pa.position - pb.position;
        let g = [d.dot(pa.d1), -d.dot(pb.d1)];
        let h = [
            [pa.d1.dot(pa.d1) + d.dot(pa.d2), -pa.d1.dot(pb.d1)],
            [-pa.d1.dot(pb.d1), pb.d1.dot(pb.d1) - d.dot(pb.d2)],
        ];
        let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
        if det.abs() <= 1e-18 || !det.is_finite() {
            break;
        }
        let ds = (h[1][1] * g[0] - h[0][1] * g[1]) / det;
        let dt = (h[0][0] * g[1] - h[1][0] * g[0]) / det;
        s = (s - ds).clamp(0.0, a.parameter_end());
        t = (t - dt).clamp(0.0, b.parameter_end());
        if ds.abs().max(dt.abs()) < 1e-13 {
            break;
        }
    }
    let (d_new, d_old) = (dist(s, t), dist(s0, t0));
    if d_new.is_finite() && d_new <= d_old {
        (s, t, d_new)
    } else {
        (s0, t0, d_old)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weave::Fabric;
    use crate::weave::pattern::{Pattern, ThreadSet, yarn_paths};

    /// Every segment pair of every yarn pair, no grid, no chunk boxes: what [`find`] must equal.
    fn find_brute_force(geometry: &FabricGeometry, tolerance_mm: f64) -> Vec<Interpenetration> {
        let yarns = geometry.yarns();
        let max_radius = yarns.iter().map(reach_of).fold(0.0, f64::max);
        let reach = 2.0 * max_radius + 2.0 * geometry.options().chord_tolerance_mm;
        let whole = |k: usize| Chunk {
            yarn: k as u32,
            first: 0,
            count: (yarns[k].surface().samples().len() - 1) as u32,
            lo: DVec3::splat(f64::NEG_INFINITY),
            hi: DVec3::splat(f64::INFINITY),
        };
        let mut contacts = Vec::new();
        for a in 0..yarns.len() {
            for b in a + 1..yarns.len() {
                chunk_contacts(
                    geometry,
                    &whole(a),
                    &whole(b),
                    reach,
                    tolerance_mm,
                    &mut contacts,
                );
            }
        }
        group_into_regions(contacts, |a, b| reach_of(&yarns[a]) + reach_of(&yarns[b]))
    }

    #[test]
    fn chunked_grid_search_finds_what_brute_force_finds() {
        // A 2/1 twill with radii too large for its pitch: overlaps at side changes, and the
        // crossings touching everywhere (found at tolerance 0).
        let tile = Pattern::Twill { over: 2, under: 1 }
            .repeat_tile()
            .unwrap()
            .tiled(6, 6);
        let warp = ThreadSet::uniform(6, 0.9, crate::weave::Section::circle(0.22), 0);
        let weft = ThreadSet::uniform(6, 0.8, crate::weave::Section::circle(0.18), 0);
        let fabric = Fabric {
            name: "tight twill".into(),
            materials: Vec::new(),
            yarns: yarn_paths(&tile, &warp, &weft, true, true),
            repeat: None,
        };
        let geometry =
            FabricGeometry::build(&fabric, &super::super::GeometryOptions::default()).unwrap();
        for tolerance in [0.0, 1e-3] {
            // The same pairs; the depths equal to rounding: each segment's closest partner is
            // refined, and which one that is depends on where the chunks end.
            let key = |v: Vec<Interpenetration>| {
                let mut k: Vec<_> = v.iter().map(|p| (p.yarn_a, p.yarn_b, p.depth_mm)).collect();
                k.sort_by(|a, b| (a.0, a.1, a.2).partial_cmp(&(b.0, b.1, b.2)).unwrap());
                k
            };
            let fast = key(find(&geometry, tolerance));
            let slow = key(find_brute_force(&geometry, tolerance));
            assert!(!slow.is_empty(), "the case has overlaps");
            assert_eq!(fast.len(), slow.len(), "tolerance {tolerance}");
            for (f, s) in fast.iter().zip(&slow) {
                assert_eq!((f.0, f.1), (s.0, s.1), "tolerance {tolerance}");
                assert!(
                    (f.2 - s.2).abs() < 1e-12,
                    "tolerance {tolerance}: {f:?} {s:?}"
                );
            }
        }
    }

    #[test]
    fn segment_distance_cases() {
        let (d, s, t) = segment_distance(
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, -1.0, 0.5),
            DVec3::new(0.0, 1.0, 0.5),
        );
        assert!((d - 0.5).abs() < 1e-15 && (s - 0.5).abs() < 1e-15 && (t - 0.5).abs() < 1e-15);
        // Parallel segments, end to end apart.
        let (d, ..) = segment_distance(
            DVec3::ZERO,
            DVec3::X,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(3.0, 0.0, 0.0),
        );
        assert!((d - 1.0).abs() < 1e-15);
    }
}
