//! One yarn as the union of the capsules around its axis segments ([`CapsuleChain`]): the
//! solid of Embree's round linear curves, traced exactly by `analytic-capsules` and by
//! `embree-linear` for the yarns Embree gets wrong.

use super::cylinder::SegmentCylinder;
use super::interval::ball_interval;
use super::validate::{TubeError, checked_axis};
use super::yarn_box::YarnBox;
use crate::geometry::YarnTube;
use glam::DVec3;

/// One yarn as Embree's round linear curves build it: the union of the capsules (balls swept
/// along each axis segment), i.e. cylinders joined by balls at the joints and closed by
/// half-balls at the two ends.
///
/// The union is taken per ray: the parts of the line inside each flat-cut cylinder and each
/// ball (all convex) are merged into disjoint intervals, whose ends are the surface crossings.
/// Unlike [`SegmentCylinder`]s these pieces overlap, so their chords cannot simply be summed.
#[derive(Clone, Debug)]
pub struct CapsuleChain {
    /// Axis samples: the balls' centres.
    points: Vec<DVec3>,
    /// The cylinder of each segment, cut flat at both ends.
    cylinders: Vec<SegmentCylinder>,
    radius: f64,
    bounds: YarnBox,
    /// Boxes of runs of [`CHAIN_RUN`] segments, to skip the capsules a ray passes far from.
    runs: Vec<YarnBox>,
}

/// Segments per culling box of a [`CapsuleChain`].
const CHAIN_RUN: usize = 8;

/// One part of a ray inside a [`CapsuleChain`]: `[t_in, t_out]`, and whether each end is a
/// surface crossing (`false`: the ray's own `t_min` or `t_max`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Where the part starts.
    pub t_in: f64,
    /// Where the part ends.
    pub t_out: f64,
    /// True if `t_in` is a surface crossing (the ray enters the chain there).
    pub enters: bool,
    /// True if `t_out` is a surface crossing (the ray leaves the chain there).
    pub exits: bool,
}

impl CapsuleChain {
    /// The capsule chain of `tube` (yarn number `yarn`, for errors). Any bend is allowed:
    /// a union of capsules needs no cut planes.
    pub fn new(tube: &YarnTube, yarn: usize) -> Result<Self, TubeError> {
        let points = checked_axis(tube, yarn)?;
        let radius = f64::from(super::validate::round_radius(tube, yarn, "capsules")?);
        let cylinders = points
            .windows(2)
            .map(|w| SegmentCylinder::flat(w[0], w[1], radius))
            .collect();
        let ball_box = |p: &DVec3| (*p - radius, *p + radius);
        let bounds = YarnBox::hull(points.iter().map(ball_box));
        // Run k holds segments k·RUN .. (k+1)·RUN and the balls at both ends of each.
        let runs = (0..points.len() - 1)
            .step_by(CHAIN_RUN)
            .map(|first| {
                let last = (first + CHAIN_RUN).min(points.len() - 1);
                YarnBox::hull(points[first..=last].iter().map(ball_box))
            })
            .collect();
        Ok(Self {
            points,
            cylinders,
            radius,
            bounds,
            runs,
        })
    }

    /// The parts of `origin + t dir, t ∈ [t_min, t_max]` inside the chain, in order, replacing
    /// the contents of `out`. `dir` need not be unit length.
    pub fn spans(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64, out: &mut Vec<Span>) {
        out.clear();
        if !self.bounds.meets(origin, dir, t_min, t_max) {
            return;
        }
        let clip = |(lo, hi): (f64, f64)| {
            (lo.max(t_min) <= hi.min(t_max)).then_some(Span {
                t_in: lo.max(t_min),
                t_out: hi.min(t_max),
                enters: lo >= t_min,
                exits: hi <= t_max,
            })
        };
        for (run, b) in self.runs.iter().enumerate() {
            if !b.meets(origin, dir, t_min, t_max) {
                continue;
            }
            let first = run * CHAIN_RUN;
            let last = (first + CHAIN_RUN).min(self.cylinders.len());
            // A ball shared by two runs may be listed twice: harmless in a union.
            let balls = self.points[first..=last]
                .iter()
                .filter_map(|&c| ball_interval(c, self.radius, origin, dir));
            let cylinders = self.cylinders[first..last].iter().filter_map(|c| {
                c.chord(origin, dir, f64::NEG_INFINITY, f64::INFINITY)
                    .map(|c| (c.t_in, c.t_out))
            });
            out.extend(balls.chain(cylinders).filter_map(clip));
        }
        out.sort_unstable_by(|a, b| a.t_in.total_cmp(&b.t_in));
        // Merge overlapping parts in place.
        let mut merged = 0;
        for k in 0..out.len() {
            let s = out[k];
            if merged > 0 && s.t_in <= out[merged - 1].t_out {
                let m = &mut out[merged - 1];
                if s.t_out > m.t_out {
                    (m.t_out, m.exits) = (s.t_out, s.exits);
                }
            } else {
                out[merged] = s;
                merged += 1;
            }
        }
        out.truncate(merged);
    }

    /// The first surface crossing of `origin + t dir` in `[t_min, t_max]`, if any.
    pub fn first_surface(
        &self,
        origin: DVec3,
        dir: DVec3,
        t_min: f64,
        t_max: f64,
        spans: &mut Vec<Span>,
    ) -> Option<f64> {
        self.spans(origin, dir, t_min, t_max, spans);
        spans.iter().find_map(|s| {
            if s.enters {
                Some(s.t_in)
            } else {
                s.exits.then_some(s.t_out)
            }
        })
    }

    /// Length of `origin + t dir, t ∈ [t_min, t_max]` inside the chain.
    pub fn length(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> f64 {
        let mut spans = Vec::new();
        self.spans(origin, dir, t_min, t_max, &mut spans);
        spans.iter().map(|s| s.t_out - s.t_in).sum()
    }

    /// The segment nearest to `point` and the outward unit normal there (for a point on the
    /// surface: away from the nearest axis point).
    pub fn normal_at(&self, point: DVec3) -> (u32, DVec3) {
        let (segment, nearest) = self
            .points
            .windows(2)
            .enumerate()
            .map(|(k, w)| {
                let ab = w[1] - w[0];
                let s = ((point - w[0]).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (k, w[0] + s * ab)
            })
            .min_by(|a, b| {
                a.1.distance_squared(point)
                    .total_cmp(&b.1.distance_squared(point))
            })
            .expect("at least one segment");
        (segment as u32, (point - nearest).normalize_or_zero())
    }
}
