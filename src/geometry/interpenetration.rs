//! Yarns that pass through each other. Attenuation (`exp(−τ L)` over chords through other
//! yarns) and shadow masks assume tubes never overlap, so a weave whose crossings are too low
//! for its radii must be reported, with which yarns and where.
//!
//! Method: the sampled axis segments of all yarns go into a uniform grid of cells at least as
//! large as the largest overlap distance; only segment pairs of different yarns sharing a cell
//! are compared (each pair once: in the cell holding the low corner of their boxes' overlap).
//! Pairs whose polyline distance is within the overlap distance plus both sampling chord
//! tolerances are refined by Newton's method on the two splines, so the decision is made on the
//! exact axes: `|A(t_a) − B(t_b)| < r_a + r_b − tolerance`. Overlapping segment pairs of one yarn
//! pair are grouped into contiguous regions, and each region is reported once at its deepest
//! point.
//!
//! A yarn's overlap with itself (a loop tighter than its diameter) is not checked.

use super::FabricGeometry;
use super::spline::CubicSpline;
use glam::DVec3;
use serde::Serialize;
use std::collections::HashMap;

/// Two yarns whose tubes overlap.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Interpenetration {
    /// Yarn indices (into `Fabric::yarns`), `yarn_a < yarn_b`.
    pub yarn_a: usize,
    pub yarn_b: usize,
    /// Midpoint between the two axes at the deepest point, mm.
    pub position_mm: [f64; 3],
    /// `r_a + r_b` minus the axis distance there, mm (how far the tubes overlap).
    pub depth_mm: f64,
    /// Arc length along each yarn of the deepest point, mm.
    pub v_a_mm: f64,
    pub v_b_mm: f64,
}

/// Every overlap deeper than `tolerance_mm` between tubes of different yarns.
pub fn find(geometry: &FabricGeometry, tolerance_mm: f64) -> Vec<Interpenetration> {
    let yarns = geometry.yarns();
    let max_radius = yarns.iter().map(|y| y.radius()).fold(0.0, f64::max);
    let max_chord_error = geometry.options().chord_tolerance_mm;
    // Two segments can matter only when closer than this.
    let reach = 2.0 * max_radius + 2.0 * max_chord_error;
    // Segment boxes (grown by half the reach each side) overlap iff their segments may be within
    // `reach`; a cell size of about a segment's length keeps each box in few cells.
    let segments: Vec<Segment> = yarns
        .iter()
        .enumerate()
        .flat_map(|(yarn, y)| {
            y.surface().samples().windows(2).map(move |w| Segment {
                yarn: yarn as u32,
                a: w[0].position,
                b: w[1].position,
                t: (w[0].t, w[1].t),
            })
        })
        .collect();
    if segments.is_empty() {
        return Vec::new();
    }
    let mean_len = segments.iter().map(|s| s.a.distance(s.b)).sum::<f64>() / segments.len() as f64;
    let cell = mean_len.max(reach).max(1e-9);
    let grow = DVec3::splat(0.5 * reach);
    let cell_range = |s: &Segment| {
        let lo = ((s.a.min(s.b) - grow) / cell).floor().as_ivec3();
        let hi = ((s.a.max(s.b) + grow) / cell).floor().as_ivec3();
        (lo, hi)
    };
    let ranges: Vec<_> = segments.iter().map(cell_range).collect();
    let mut cells: HashMap<[i32; 3], Vec<u32>> = HashMap::new();
    for (id, &(lo, hi)) in ranges.iter().enumerate() {
        for x in lo.x..=hi.x {
            for y in lo.y..=hi.y {
                for z in lo.z..=hi.z {
                    cells.entry([x, y, z]).or_default().push(id as u32);
                }
            }
        }
    }
    let mut contacts: Vec<Contact> = Vec::new();
    for (key, ids) in &cells {
        for (i, &ia) in ids.iter().enumerate() {
            for &ib in &ids[i + 1..] {
                let (sa, sb) = (&segments[ia as usize], &segments[ib as usize]);
                if sa.yarn == sb.yarn {
                    continue;
                }
                // Visit each pair once: in the cell of the low corner of the boxes' overlap.
                let (la, lb) = (ranges[ia as usize].0, ranges[ib as usize].0);
                if la.max(lb).to_array() != *key {
                    continue;
                }
                let (ya, yb) = (&yarns[sa.yarn as usize], &yarns[sb.yarn as usize]);
                let limit = ya.radius() + yb.radius();
                let (d, fa, fb) = segment_distance(sa.a, sa.b, sb.a, sb.b);
                if d >= limit + 2.0 * max_chord_error {
                    continue;
                }
                let ta = sa.t.0 + fa * (sa.t.1 - sa.t.0);
                let tb = sb.t.0 + fb * (sb.t.1 - sb.t.0);
                let (ta, tb, d) =
                    closest_on_splines(ya.surface().spline(), yb.surface().spline(), ta, tb);
                if d < limit - tolerance_mm {
                    let (sa, sb, ta, tb) = if sa.yarn < sb.yarn {
                        (sa, sb, ta, tb)
                    } else {
                        (sb, sa, tb, ta)
                    };
                    let (ya, yb) = (&yarns[sa.yarn as usize], &yarns[sb.yarn as usize]);
                    let (pa, pb) = (
                        ya.surface().spline().position(ta),
                        yb.surface().spline().position(tb),
                    );
                    contacts.push(Contact {
                        yarn_a: sa.yarn,
                        yarn_b: sb.yarn,
                        v_a: ya.surface().spline().arc_length_at(ta),
                        v_b: yb.surface().spline().arc_length_at(tb),
                        position: 0.5 * (pa + pb),
                        depth: limit - d,
                    });
                }
            }
        }
    }
    group_into_regions(contacts, |a, b| yarns[a].radius() + yarns[b].radius())
}

struct Segment {
    yarn: u32,
    a: DVec3,
    b: DVec3,
    t: (f64, f64),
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
