//! A yarn's axis: the interpolating cubic spline through its control points, its arc length,
//! and its adaptive sampling into the polyline every ray backend sees.
//!
//! The spline is parametrised by cumulative chord length (`t_i = Σ |P_k+1 − P_k|`), which keeps
//! the parameter close to arc length and, unlike a uniform parametrisation, does not loop or
//! overshoot where control points are unevenly spaced. Each coordinate is a C² piecewise cubic
//! stored by its knot values `P_i` and second derivatives `M_i`.
//!
//! End conditions:
//! - **natural** (open yarns): `S''(t_0) = S''(t_end) = 0`;
//! - **periodic continuation** ([`YarnPath::periodic`](crate::weave::YarnPath)): the path continues
//!   past each end as a copy translated by `D = P_last − P_first`, so the spline is the one through
//!   the infinite sequence `P_{k+m} = P_k + D` (`m = n − 1`). Its second derivatives are periodic
//!   (`M_{k+m} = M_k`; the linear drift `D t / T` has none), so they solve a *cyclic* tridiagonal
//!   system, and the spline is C² across the repeat: `S(t + T) = S(t) + D`.
//!
//! Coincident or near-coincident control points (closer than the merge distance) are merged
//! before solving, since a zero knot interval would divide by zero; endpoints are always kept.

use glam::DVec3;
use thiserror::Error;

/// How the spline behaves at its two ends.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EndCondition {
    /// Zero second derivative at both ends.
    Natural,
    /// The path continues past each end as a copy of itself translated by `last − first`.
    PeriodicContinuation,
}

/// Why control points do not make a spline.
#[derive(Debug, Error, PartialEq)]
pub enum SplineError {
    /// A control point is NaN or infinite.
    #[error("control point {index} is not finite: {point}")]
    NonFinite {
        /// Its index among the control points.
        index: usize,
        /// Its value, mm.
        point: DVec3,
    },
    /// Fewer than two control points remain after merging near-duplicates.
    #[error(
        "needs at least 2 distinct control points, got {distinct} after merging points closer \
         than {merge_distance_mm} mm"
    )]
    TooFewPoints {
        /// Distinct points left after merging.
        distinct: usize,
        /// The merge distance used, mm.
        merge_distance_mm: f64,
    },
    /// The merge distance (held) is negative or not finite, mm.
    #[error("merge distance must be finite and non-negative, got {0}")]
    MergeDistance(f64),
}

/// Gauss–Legendre nodes and weights on [-1, 1], 5 points: exact for polynomials of degree 9;
/// `|S'|` is smooth on each knot interval, so a few sub-intervals give ~1e-12 relative error.
const GAUSS_X: [f64; 5] = [
    -0.906_179_845_938_664,
    -0.538_469_310_105_683,
    0.0,
    0.538_469_310_105_683,
    0.906_179_845_938_664,
];
const GAUSS_W: [f64; 5] = [
    0.236_926_885_056_189,
    0.478_628_670_499_366,
    0.568_888_888_888_889,
    0.478_628_670_499_366,
    0.236_926_885_056_189,
];
/// Sub-intervals per knot interval for the arc-length quadrature.
const ARC_SUBDIVISIONS: usize = 4;

/// A C² interpolating cubic spline through 3-D points, with an arc-length table.
#[derive(Clone, Debug, PartialEq)]
pub struct CubicSpline {
    /// Knot parameters (cumulative chord length, mm), strictly increasing, `knots[0] = 0`.
    knots: Vec<f64>,
    /// The (merged) control points the spline interpolates, one per knot.
    points: Vec<DVec3>,
    /// Second derivatives at the knots.
    second: Vec<DVec3>,
    /// Arc length from the start to each knot, mm.
    arc_at_knot: Vec<f64>,
    end: EndCondition,
}

/// Position and first two derivatives of the spline at a parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SplinePoint {
    /// S(t), mm.
    pub position: DVec3,
    /// dS/dt.
    pub d1: DVec3,
    /// d²S/dt².
    pub d2: DVec3,
}

impl SplinePoint {
    /// The curvature vector `d²C/ds²` (1/mm, across the tangent, towards the centre of
    /// curvature) at this point of the curve.
    pub fn curvature(&self) -> DVec3 {
        let speed2 = self.d1.length_squared();
        let tangent = self.d1 / speed2.sqrt();
        (self.d2 - tangent * tangent.dot(self.d2)) / speed2
    }
}

impl CubicSpline {
    /// The spline through `points` (merging points closer than `merge_distance_mm`).
    pub fn new(
        points: &[DVec3],
        end: EndCondition,
        merge_distance_mm: f64,
    ) -> Result<Self, SplineError> {
        if !(merge_distance_mm.is_finite() && merge_distance_mm >= 0.0) {
            return Err(SplineError::MergeDistance(merge_distance_mm));
        }
        if let Some((index, &point)) = points.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(SplineError::NonFinite { index, point });
        }
        let points = merge_close_points(points, merge_distance_mm);
        if points.len() < 2 {
            return Err(SplineError::TooFewPoints {
                distinct: points.len(),
                merge_distance_mm,
            });
        }
        let mut knots = Vec::with_capacity(points.len());
        knots.push(0.0);
        for w in points.windows(2) {
            knots.push(knots.last().unwrap() + w[0].distance(w[1]));
        }
        let second = match end {
            EndCondition::Natural => natural_second_derivatives(&knots, &points),
            EndCondition::PeriodicContinuation => periodic_second_derivatives(&knots, &points),
        };
        let mut spline = Self {
            knots,
            points,
            second,
            arc_at_knot: Vec::new(),
            end,
        };
        let mut arc = vec![0.0; spline.knots.len()];
        for i in 0..spline.segment_count() {
            arc[i + 1] =
                arc[i] + spline.arc_length_between(i, spline.knots[i], spline.knots[i + 1]);
        }
        spline.arc_at_knot = arc;
        Ok(spline)
    }

    /// How the spline continues past its ends (natural or periodic continuation).
    pub fn end_condition(&self) -> EndCondition {
        self.end
    }
    /// The control points after merging, which the spline passes through exactly.
    pub fn points(&self) -> &[DVec3] {
        &self.points
    }
    /// Parameter at each merged control point, increasing from 0 (one more than the segments).
    pub fn knots(&self) -> &[f64] {
        &self.knots
    }
    /// Cubic segments: one fewer than the knots.
    pub fn segment_count(&self) -> usize {
        self.knots.len() - 1
    }
    /// Parameter range `[0, t_end]`.
    pub fn parameter_end(&self) -> f64 {
        *self.knots.last().unwrap()
    }
    /// Total arc length, mm.
    pub fn length(&self) -> f64 {
        *self.arc_at_knot.last().unwrap()
    }
    /// The translation from one repeat to the next (`last − first`); meaningful for periodic
    /// splines.
    pub fn repeat_offset(&self) -> DVec3 {
        self.points[self.points.len() - 1] - self.points[0]
    }

    /// Index of the knot interval containing `t` (clamped to the spline's range).
    pub fn segment_of(&self, t: f64) -> usize {
        let i = self.knots.partition_point(|&k| k <= t);
        i.saturating_sub(1).min(self.segment_count() - 1)
    }

    /// [`Self::segment_of`] by a walk from interval `near`: for increasing parameters (a
    /// yarn's samples), each a step or two from the last, instead of a binary search each.
    pub fn segment_near(&self, t: f64, near: usize) -> usize {
        interval_near(|i| self.knots[i], self.segment_count() - 1, t, near)
    }

    /// Position and derivatives at `t`. Outside `[0, t_end]` the end cubic is extended, which
    /// for a periodic spline is *not* the continuation: use [`Self::eval_continued`] there.
    pub fn eval(&self, t: f64) -> SplinePoint {
        self.eval_in(self.segment_of(t), t)
    }

    /// Evaluation on the periodic continuation: `S(t + k T) = S(t) + k D` for any integer `k`.
    /// For natural splines this is [`Self::eval`].
    pub fn eval_continued(&self, t: f64) -> SplinePoint {
        if self.end == EndCondition::Natural {
            return self.eval(t);
        }
        let period = self.parameter_end();
        let k = (t / period).floor();
        let mut p = self.eval(t - k * period);
        p.position += k * self.repeat_offset();
        p
    }

    /// The whole periods `t` lies beyond the spline's start and its parameter within the
    /// first period, `(k, t − k T)`, on the periodic continuation; `(0, t)` for a natural
    /// spline and for a `t` in `[0, T]` (the end itself included).
    pub fn period_of(&self, t: f64) -> (f64, f64) {
        let end = self.parameter_end();
        if self.end == EndCondition::Natural || (0.0..=end).contains(&t) {
            return (0.0, t);
        }
        let k = (t / end).floor();
        (k, t - k * end)
    }

    /// [`Self::eval_continued`] with the knot interval found by a walk from `near`, which is
    /// left at the interval evaluated: for a run of nearby parameters (a point followed along
    /// a line) instead of a binary search each.
    pub fn eval_continued_near(&self, t: f64, near: &mut usize) -> SplinePoint {
        let (k, local) = self.period_of(t);
        *near = self.segment_near(local, *near);
        let mut s = self.eval_in(*near, local);
        s.position += k * self.repeat_offset();
        s
    }

    /// The parameter in `range` of the curve's point nearest `p`, by Newton's method on
    /// `(S(t) − p) · S'(t)` from `t0` (clamped to `range`), at most `steps` steps, stopping
    /// once a step is below `tolerance` of the parameter range; with the curve's position and
    /// derivatives there. Evaluated on the periodic continuation
    /// ([`Self::eval_continued_near`]), so an unbounded `range` follows a periodic yarn past
    /// its ends; `near` is the knot interval to walk from, and is left at the result's.
    pub fn nearest_parameter(
        &self,
        p: DVec3,
        t0: f64,
        (lo, hi): (f64, f64),
        near: &mut usize,
        (steps, tolerance): (u32, f64),
    ) -> (f64, SplinePoint) {
        let mut t = t0.clamp(lo, hi);
        for _ in 0..steps {
            let s = self.eval_continued_near(t, near);
            let d = s.position - p;
            let grad = d.dot(s.d1);
            let hess = s.d1.dot(s.d1) + d.dot(s.d2);
            // Far from the axis (beyond the radius of curvature) the Hessian can vanish: fall
            // back to a gradient step scaled by the speed.
            let step = if hess > 1e-3 * s.d1.dot(s.d1) {
                grad / hess
            } else {
                grad / s.d1.dot(s.d1)
            };
            let next = (t - step).clamp(lo, hi);
            let done = (next - t).abs() < tolerance * self.parameter_end().max(1.0);
            t = next;
            if done {
                break;
            }
        }
        (t, self.eval_continued_near(t, near))
    }

    /// Evaluation on knot interval `i`.
    pub fn eval_in(&self, i: usize, t: f64) -> SplinePoint {
        let (t0, t1) = (self.knots[i], self.knots[i + 1]);
        let h = t1 - t0;
        let a = (t1 - t) / h;
        let b = (t - t0) / h;
        let (p0, p1) = (self.points[i], self.points[i + 1]);
        let (m0, m1) = (self.second[i], self.second[i + 1]);
        SplinePoint {
            position: a * p0
                + b * p1
                + ((a * a * a - a) * m0 + (b * b * b - b) * m1) * (h * h / 6.0),
            d1: (p1 - p0) / h + (-(3.0 * a * a - 1.0) * m0 + (3.0 * b * b - 1.0) * m1) * (h / 6.0),
            d2: a * m0 + b * m1,
        }
    }

    /// S(t), mm (the position of [`Self::eval`]).
    pub fn position(&self, t: f64) -> DVec3 {
        self.eval(t).position
    }

    /// Unit tangent at `t`.
    pub fn tangent(&self, t: f64) -> DVec3 {
        self.eval(t).d1.normalize()
    }

    /// Arc length from the start to parameter `t`, mm.
    pub fn arc_length_at(&self, t: f64) -> f64 {
        let t = t.clamp(0.0, self.parameter_end());
        self.arc_length_in(self.segment_of(t), t)
    }

    /// [`Self::arc_length_at`] of a `t` in `[0, t_end]` on knot interval `i`
    /// ([`Self::segment_of`]).
    pub fn arc_length_in(&self, i: usize, t: f64) -> f64 {
        self.arc_at_knot[i] + self.arc_length_between(i, self.knots[i], t)
    }

    /// The parameter at arc length `s` from the start (clamped to `[0, length]`): Newton's
    /// method on the knot interval holding `s`, safeguarded by bisection.
    pub fn parameter_at_arc_length(&self, s: f64) -> f64 {
        let s = s.clamp(0.0, self.length());
        let i = self
            .arc_at_knot
            .partition_point(|&a| a <= s)
            .saturating_sub(1)
            .min(self.segment_count() - 1);
        self.parameter_at_arc_length_within(
            s,
            (self.knots[i], self.arc_at_knot[i]),
            (self.knots[i + 1], self.arc_at_knot[i + 1]),
        )
    }

    /// [`Self::parameter_at_arc_length`] when `s` is known to lie between two points
    /// `(t, arc length)` of one knot interval, e.g. neighbouring axis samples: a tighter start
    /// and a shorter quadrature.
    pub fn parameter_at_arc_length_within(&self, s: f64, lo: (f64, f64), hi: (f64, f64)) -> f64 {
        let i = self.segment_of(0.5 * (lo.0 + hi.0));
        let (t_start, s_start) = lo;
        let (mut lo, mut hi) = (lo.0, hi.0);
        let target = s - s_start;
        let span = hi - lo;
        let arc_span = self.arc_length_between(i, lo, hi);
        let mut t = lo + span * (target / arc_span).clamp(0.0, 1.0);
        for _ in 0..50 {
            let f = self.arc_length_between(i, t_start, t) - target;
            if f.abs() < 1e-13 * self.length().max(1.0) {
                break;
            }
            if f > 0.0 {
                hi = t;
            } else {
                lo = t;
            }
            let speed = self.eval_in(i, t).d1.length();
            let newton = t - f / speed;
            t = if newton > lo && newton < hi && speed > 0.0 {
                newton
            } else {
                0.5 * (lo + hi)
            };
        }
        t
    }

    /// [`Self::arc_length_at`] for a `t` between two points `(t, arc length)` of one knot
    /// interval, e.g. neighbouring axis samples: one short quadrature from `lo` instead of one
    /// from the knot, and the exact inverse of [`Self::parameter_at_arc_length_within`] on that
    /// stretch.
    pub fn arc_length_at_within(&self, t: f64, lo: (f64, f64), hi: (f64, f64)) -> f64 {
        let i = self.segment_of(0.5 * (lo.0 + hi.0));
        lo.1 + self.arc_length_between(i, lo.0, t)
    }

    /// `∫ |S'(t)| dt` from `a` to `b`, both on knot interval `i`.
    /// Pieces are at most a quarter of the knot interval long, so a short stretch (between
    /// two axis samples, say) costs one 5-point rule at the same accuracy.
    fn arc_length_between(&self, i: usize, a: f64, b: f64) -> f64 {
        let knot_span = self.knots[i + 1] - self.knots[i];
        let pieces = ((ARC_SUBDIVISIONS as f64 * (b - a).abs() / knot_span).ceil() as usize)
            .clamp(1, ARC_SUBDIVISIONS);
        let step = (b - a) / pieces as f64;
        let mut sum = 0.0;
        for k in 0..pieces {
            let mid = a + (k as f64 + 0.5) * step;
            for (x, w) in GAUSS_X.iter().zip(GAUSS_W) {
                sum += w * self.eval_in(i, mid + 0.5 * step * x).d1.length();
            }
        }
        sum * 0.5 * step
    }

    /// Adaptive samples of the axis: every control point, plus points inserted until every
    /// chord is within `chord_tolerance_mm` of the curve and no longer than `max_segment_mm`.
    /// The chord error of a short arc is `κ ℓ² / 8`, so the spacing follows the curvature:
    /// `ℓ ≈ sqrt(8 tol / κ)`.
    pub fn sample(&self, chord_tolerance_mm: f64, max_segment_mm: f64) -> Vec<f64> {
        let mut params = vec![0.0];
        for i in 0..self.segment_count() {
            self.subdivide(
                i,
                self.knots[i],
                self.knots[i + 1],
                chord_tolerance_mm,
                max_segment_mm,
                0,
                &mut params,
            );
        }
        params
    }

    #[allow(clippy::too_many_arguments)]
    fn subdivide(
        &self,
        i: usize,
        a: f64,
        b: f64,
        tol: f64,
        max_len: f64,
        depth: u32,
        out: &mut Vec<f64>,
    ) {
        const MAX_DEPTH: u32 = 30;
        let pa = self.eval_in(i, a).position;
        let pb = self.eval_in(i, b).position;
        // Probing three interior points catches the S-shaped arcs a midpoint alone would miss.
        let deviation = [0.25, 0.5, 0.75]
            .iter()
            .map(|f| point_segment_distance(self.eval_in(i, a + f * (b - a)).position, pa, pb))
            .fold(0.0, f64::max);
        if depth < MAX_DEPTH && (deviation > tol || pa.distance(pb) > max_len) {
            let mid = 0.5 * (a + b);
            self.subdivide(i, a, mid, tol, max_len, depth + 1, out);
            self.subdivide(i, mid, b, tol, max_len, depth + 1, out);
        } else {
            out.push(b);
        }
    }
}

/// Distance from `p` to the segment `a`–`b`.
pub fn point_segment_distance(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let s = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    p.distance(a + s * ab)
}

/// Drops every point closer than `min_distance` to the previous kept one. The last point is
/// always kept (a periodic path's last point is its first translated by one repeat): a kept
/// interior point too close to it is dropped instead.
/// The last `i` in `0..=last` with `start(i) ≤ t` (0 if none) for increasing `start`: what
/// a binary search of the starts gives, by a walk from `near`, for a `t` a step or two from it.
pub(crate) fn interval_near(
    start: impl Fn(usize) -> f64,
    last: usize,
    t: f64,
    near: usize,
) -> usize {
    let mut i = near.min(last);
    while i > 0 && start(i) > t {
        i -= 1;
    }
    while i < last && start(i + 1) <= t {
        i += 1;
    }
    i
}

fn merge_close_points(points: &[DVec3], min_distance: f64) -> Vec<DVec3> {
    let mut kept: Vec<DVec3> = Vec::with_capacity(points.len());
    for (k, &p) in points.iter().enumerate() {
        let is_last = k + 1 == points.len();
        match kept.last() {
            None => kept.push(p),
            Some(&prev) if prev.distance(p) > min_distance && prev != p => kept.push(p),
            Some(_) if is_last && kept.len() > 1 => {
                *kept.last_mut().unwrap() = p;
            }
            Some(_) => {}
        }
    }
    kept
}

/// Right-hand side of the second-derivative system at interior knot `i`.
fn curvature_rhs(h_prev: f64, h_next: f64, p_prev: DVec3, p: DVec3, p_next: DVec3) -> DVec3 {
    6.0 * ((p_next - p) / h_next - (p - p_prev) / h_prev)
}

fn natural_second_derivatives(knots: &[f64], points: &[DVec3]) -> Vec<DVec3> {
    let n = points.len();
    let mut second = vec![DVec3::ZERO; n];
    if n < 3 {
        return second;
    }
    let h: Vec<f64> = knots.windows(2).map(|w| w[1] - w[0]).collect();
    // Unknowns M_1 … M_{n−2}; M_0 = M_{n−1} = 0. Thomas algorithm (diagonally dominant).
    let m = n - 2;
    let mut diag = vec![0.0; m];
    let mut rhs = vec![DVec3::ZERO; m];
    let mut upper = vec![0.0; m];
    for k in 0..m {
        let i = k + 1;
        diag[k] = 2.0 * (h[i - 1] + h[i]);
        upper[k] = h[i];
        rhs[k] = curvature_rhs(h[i - 1], h[i], points[i - 1], points[i], points[i + 1]);
    }
    for k in 1..m {
        let w = h[k] / diag[k - 1]; // lower[k] = h[k] (= h[i−1] for i = k + 1)
        diag[k] -= w * upper[k - 1];
        rhs[k] = rhs[k] - w * rhs[k - 1];
    }
    let mut x = vec![DVec3::ZERO; m];
    x[m - 1] = rhs[m - 1] / diag[m - 1];
    for k in (0..m - 1).rev() {
        x[k] = (rhs[k] - upper[k] * x[k + 1]) / diag[k];
    }
    second[1..n - 1].copy_from_slice(&x);
    second
}

fn periodic_second_derivatives(knots: &[f64], points: &[DVec3]) -> Vec<DVec3> {
    let n = points.len();
    let m = n - 1; // distinct knots in one period
    let offset = points[n - 1] - points[0];
    let h: Vec<f64> = knots.windows(2).map(|w| w[1] - w[0]).collect();
    // Point k of the infinite continued sequence.
    let point = |k: isize| -> DVec3 {
        let q = k.div_euclid(m as isize);
        let r = k.rem_euclid(m as isize) as usize;
        points[r] + q as f64 * offset
    };
    let hc = |k: isize| h[k.rem_euclid(m as isize) as usize];
    // Row i: h_{i−1} M_{i−1} + 2(h_{i−1} + h_i) M_i + h_i M_{i+1} = rhs_i, indices mod m.
    let lower: Vec<f64> = (0..m as isize).map(|i| hc(i - 1)).collect();
    let diag: Vec<f64> = (0..m as isize).map(|i| 2.0 * (hc(i - 1) + hc(i))).collect();
    let upper: Vec<f64> = (0..m as isize).map(hc).collect();
    let rhs: Vec<DVec3> = (0..m as isize)
        .map(|i| curvature_rhs(hc(i - 1), hc(i), point(i - 1), point(i), point(i + 1)))
        .collect();
    let mut second = solve_cyclic_tridiagonal(&lower, &diag, &upper, &rhs);
    // One more, exactly: a plain push would double the capacity the spline then keeps.
    second.reserve_exact(1);
    second.push(second[0]);
    second
}

/// Solves the cyclic tridiagonal system `lower[i] x[i−1] + diag[i] x[i] + upper[i] x[i+1] = rhs[i]`
/// (indices mod m) by Sherman–Morrison on top of the Thomas algorithm; tiny systems densely.
pub(crate) fn solve_cyclic_tridiagonal(
    lower: &[f64],
    diag: &[f64],
    upper: &[f64],
    rhs: &[DVec3],
) -> Vec<DVec3> {
    let m = diag.len();
    if m < 3 {
        // Wrap-around coefficients land on the same entries: assemble and solve densely.
        let mut a = vec![vec![0.0; m]; m];
        for i in 0..m {
            a[i][i] += diag[i];
            a[i][(i + m - 1) % m] += lower[i];
            a[i][(i + 1) % m] += upper[i];
        }
        return solve_dense(a, rhs.to_vec());
    }
    // A = T + u vᵀ with u = (γ, 0, …, 0, upper[m−1]), v = (1, 0, …, 0, lower[0]/γ).
    let gamma = -diag[0];
    let mut d = diag.to_vec();
    d[0] -= gamma;
    d[m - 1] -= lower[0] * upper[m - 1] / gamma;
    let x = solve_tridiagonal(lower, &d, upper, rhs);
    let mut u = vec![DVec3::ZERO; m];
    u[0] = DVec3::splat(gamma);
    u[m - 1] = DVec3::splat(upper[m - 1]);
    let z = solve_tridiagonal(lower, &d, upper, &u);
    let fact_num = x[0] + lower[0] / gamma * x[m - 1];
    let fact_den = DVec3::ONE + z[0] + lower[0] / gamma * z[m - 1];
    let fact = fact_num / fact_den;
    x.iter().zip(&z).map(|(&xi, &zi)| xi - fact * zi).collect()
}

/// Thomas algorithm; `lower[0]` and `upper[m−1]` are ignored.
pub(crate) fn solve_tridiagonal(
    lower: &[f64],
    diag: &[f64],
    upper: &[f64],
    rhs: &[DVec3],
) -> Vec<DVec3> {
    let m = diag.len();
    let mut c = vec![0.0; m];
    let mut d = vec![DVec3::ZERO; m];
    c[0] = upper[0] / diag[0];
    d[0] = rhs[0] / diag[0];
    for i in 1..m {
        let denom = diag[i] - lower[i] * c[i - 1];
        c[i] = upper[i] / denom;
        d[i] = (rhs[i] - lower[i] * d[i - 1]) / denom;
    }
    let mut x = vec![DVec3::ZERO; m];
    x[m - 1] = d[m - 1];
    for i in (0..m - 1).rev() {
        x[i] = d[i] - c[i] * x[i + 1];
    }
    x
}

/// Gaussian elimination with partial pivoting for the 1×1 and 2×2 cyclic cases.
fn solve_dense(mut a: Vec<Vec<f64>>, mut b: Vec<DVec3>) -> Vec<DVec3> {
    let m = b.len();
    for col in 0..m {
        let pivot = (col..m)
            .max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))
            .unwrap();
        a.swap(col, pivot);
        b.swap(col, pivot);
        let pivot_row = a[col].clone();
        for row in col + 1..m {
            let f = a[row][col] / pivot_row[col];
            for (x, p) in a[row].iter_mut().zip(&pivot_row).skip(col) {
                *x -= f * p;
            }
            b[row] = b[row] - f * b[col];
        }
    }
    let mut x = vec![DVec3::ZERO; m];
    for row in (0..m).rev() {
        let mut acc = b[row];
        for k in row + 1..m {
            acc -= a[row][k] * x[k];
        }
        x[row] = acc / a[row][row];
    }
    x
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wavy(n: usize) -> Vec<DVec3> {
        (0..n)
            .map(|k| {
                let x = k as f64 * 0.5;
                DVec3::new(
                    x,
                    0.1 * (k as f64 * 0.7).sin(),
                    0.2 * if k % 2 == 0 { 1.0 } else { -1.0 },
                )
            })
            .collect()
    }

    #[test]
    fn interpolates_control_points_exactly() {
        for end in [EndCondition::Natural, EndCondition::PeriodicContinuation] {
            let pts = wavy(9);
            let s = CubicSpline::new(&pts, end, 1e-9).unwrap();
            for (k, p) in pts.iter().enumerate() {
                let at = s.position(s.knots()[k]);
                assert!(at.distance(*p) < 1e-12, "{end:?} point {k}: {at} vs {p}");
                // The left-hand cubic reaches the knot too (continuity).
                if k > 0 {
                    let left = s.eval_in(k - 1, s.knots()[k]).position;
                    assert!(left.distance(*p) < 1e-12);
                }
            }
        }
    }

    #[test]
    fn natural_ends_have_zero_second_derivative() {
        let s = CubicSpline::new(&wavy(7), EndCondition::Natural, 0.0).unwrap();
        assert!(s.eval(0.0).d2.length() < 1e-12);
        assert!(s.eval(s.parameter_end()).d2.length() < 1e-12);
        // …and is C² at interior knots: both neighbouring cubics agree in S' and S''.
        for k in 1..s.segment_count() {
            let t = s.knots()[k];
            let (l, r) = (s.eval_in(k - 1, t), s.eval_in(k, t));
            assert!((l.d1 - r.d1).length() < 1e-9 && (l.d2 - r.d2).length() < 1e-9);
        }
    }

    #[test]
    fn periodic_continuation_is_c2_across_the_repeat() {
        // A plain-weave yarn over two repeats, drifting in y as well, so the offset is not
        // along one axis.
        let pts: Vec<DVec3> = (0..=8)
            .map(|k| {
                DVec3::new(
                    0.5 * k as f64,
                    0.05 * k as f64,
                    if k % 2 == 0 { 0.2 } else { -0.2 } + if k % 4 == 1 { 0.03 } else { 0.0 },
                )
            })
            .collect();
        let s = CubicSpline::new(&pts, EndCondition::PeriodicContinuation, 0.0).unwrap();
        let end = s.parameter_end();
        let (before, after) = (s.eval_in(s.segment_count() - 1, end), s.eval_in(0, 0.0));
        let d = s.repeat_offset();
        assert!((before.position - (after.position + d)).length() < 1e-12);
        assert!(
            (before.d1 - after.d1).length() < 1e-9,
            "{} vs {}",
            before.d1,
            after.d1
        );
        assert!(
            (before.d2 - after.d2).length() < 1e-9,
            "{} vs {}",
            before.d2,
            after.d2
        );
        // Evaluating on the continuation matches the translated copy.
        let p = s.eval_continued(end + 0.3).position;
        assert!((p - (s.position(0.3) + d)).length() < 1e-12);
        // The natural spline through the same points is not C²-periodic: the test has teeth.
        let nat = CubicSpline::new(&pts, EndCondition::Natural, 0.0).unwrap();
        let gap = (nat.eval(end).d1 - nat.eval(0.0).d1).length();
        assert!(gap > 1e-3, "natural would also pass: {gap}");
    }

    #[test]
    fn periodic_with_two_or_three_points_is_well_defined() {
        // Two points: the straight line through one repeat.
        let s = CubicSpline::new(
            &[DVec3::ZERO, DVec3::new(1.0, 0.0, 0.0)],
            EndCondition::PeriodicContinuation,
            0.0,
        )
        .unwrap();
        assert!(s.eval(0.5).d2.length() < 1e-12);
        assert!((s.length() - 1.0).abs() < 1e-12);
        // Three points: a zigzag repeat; the solver takes the dense path.
        let pts = [
            DVec3::ZERO,
            DVec3::new(0.5, 0.0, 0.2),
            DVec3::new(1.0, 0.0, 0.0),
        ];
        let s = CubicSpline::new(&pts, EndCondition::PeriodicContinuation, 0.0).unwrap();
        let (a, b) = (s.eval(0.0), s.eval_in(1, s.parameter_end()));
        assert!((a.d1 - b.d1).length() < 1e-9 && (a.d2 - b.d2).length() < 1e-9);
        assert!(s.position(s.knots()[1]).distance(pts[1]) < 1e-12);
    }

    #[test]
    fn cyclic_solver_matches_dense_solution() {
        let m = 7;
        let lower: Vec<f64> = (0..m).map(|i| 0.3 + 0.1 * i as f64).collect();
        let upper: Vec<f64> = (0..m).map(|i| 0.5 - 0.03 * i as f64).collect();
        let diag: Vec<f64> = (0..m).map(|i| 2.0 + 0.2 * i as f64).collect();
        let rhs: Vec<DVec3> = (0..m)
            .map(|i| DVec3::new(i as f64, 1.0, -(i as f64).sqrt()))
            .collect();
        let x = solve_cyclic_tridiagonal(&lower, &diag, &upper, &rhs);
        for i in 0..m {
            let ax = lower[i] * x[(i + m - 1) % m] + diag[i] * x[i] + upper[i] * x[(i + 1) % m];
            assert!((ax - rhs[i]).length() < 1e-12, "row {i}");
        }
    }

    #[test]
    fn near_duplicate_points_are_merged_without_nan() {
        let pts = [
            DVec3::ZERO,
            DVec3::new(1e-9, 0.0, 0.0), // near-duplicate of the first
            DVec3::new(0.5, 0.0, 0.1),
            DVec3::new(0.5, 0.0, 0.1), // exact duplicate
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(1.0 - 1e-9, 0.0, 0.0), // near-duplicate just before the last
            DVec3::new(1.0, 0.0, 0.0),
        ];
        let s = CubicSpline::new(&pts, EndCondition::Natural, 1e-6).unwrap();
        assert_eq!(s.points().len(), 3);
        assert_eq!(*s.points().last().unwrap(), DVec3::new(1.0, 0.0, 0.0));
        for k in 0..=1000 {
            let p = s.eval(s.parameter_end() * k as f64 / 1000.0);
            assert!(p.position.is_finite() && p.d1.is_finite() && p.d2.is_finite());
        }
        // Without merging the zero-length knot interval is still refused, never a NaN.
        let s = CubicSpline::new(&pts, EndCondition::Natural, 0.0).unwrap();
        assert!(s.knots().windows(2).all(|w| w[1] > w[0]));
        // All points within the merge distance: refused with the reason.
        let err = CubicSpline::new(
            &[DVec3::ZERO, DVec3::splat(1e-8)],
            EndCondition::Natural,
            1e-6,
        )
        .unwrap_err();
        assert!(
            matches!(err, SplineError::TooFewPoints { distinct: 1, .. }),
            "{err}"
        );
        let err = CubicSpline::new(
            &[DVec3::ZERO, DVec3::splat(f64::NAN)],
            EndCondition::Natural,
            0.0,
        )
        .unwrap_err();
        assert!(matches!(err, SplineError::NonFinite { index: 1, .. }));
    }

    /// Overshoot on a step: a yarn floating at +h over three crossings, then dropping to −h for
    /// three, control points 0.5 mm apart, h = 0.2 mm. The spline leaves [−h, h] by a bounded
    /// fraction of the step height 2h. The bound we state: below 10 % of the step (measured
    /// 7.7 %, for both end conditions).
    #[test]
    fn overshoot_on_a_step_is_bounded() {
        let h = 0.2;
        let z = [h, h, h, -h, -h, -h];
        let pts: Vec<DVec3> = z
            .iter()
            .enumerate()
            .map(|(k, &z)| DVec3::new(0.5 * k as f64, 0.0, z))
            .collect();
        for end in [EndCondition::Natural, EndCondition::PeriodicContinuation] {
            let s = CubicSpline::new(&pts, end, 0.0).unwrap();
            let max_excess = (0..=6000)
                .map(|k| s.position(s.parameter_end() * k as f64 / 6000.0).z.abs() - h)
                .fold(0.0, f64::max);
            let fraction = max_excess / (2.0 * h);
            eprintln!("{end:?}: overshoot {:.2} % of the step", 100.0 * fraction);
            assert!(
                fraction < 0.10,
                "{end:?}: overshoot {fraction:.4} of the step"
            );
            assert!(
                fraction > 0.0,
                "a cubic spline does overshoot a step; check the measure"
            );
        }
        // The weave convention (`weave::pattern`): a control point on every cell boundary at
        // the mean of its neighbours' heights, so a side change passes through 0. The bound we
        // state there: below 5 % of the step.
        let z = [h, h, h, h, h, 0.0, -h, -h, -h, -h, -h];
        let pts: Vec<DVec3> = z
            .iter()
            .enumerate()
            .map(|(k, &z)| DVec3::new(0.25 * k as f64, 0.0, z))
            .collect();
        let s = CubicSpline::new(&pts, EndCondition::Natural, 0.0).unwrap();
        let max_excess = (0..=6000)
            .map(|k| s.position(s.parameter_end() * k as f64 / 6000.0).z.abs() - h)
            .fold(0.0, f64::max);
        let fraction = max_excess / (2.0 * h);
        eprintln!(
            "with a mid-plane point at the side change: overshoot {:.2} %",
            100.0 * fraction
        );
        assert!(fraction < 0.05, "overshoot {fraction:.4} of the step");
    }

    #[test]
    fn arc_length_matches_a_fine_polyline_and_inverts() {
        let s = CubicSpline::new(&wavy(9), EndCondition::Natural, 0.0).unwrap();
        let n = 200_000;
        let fine: f64 = (0..n)
            .map(|k| {
                let t0 = s.parameter_end() * k as f64 / n as f64;
                let t1 = s.parameter_end() * (k + 1) as f64 / n as f64;
                s.position(t0).distance(s.position(t1))
            })
            .sum();
        assert!(
            (s.length() - fine).abs() < 1e-8 * fine,
            "{} vs {fine}",
            s.length()
        );
        for k in 0..=50 {
            let arc = s.length() * k as f64 / 50.0;
            let t = s.parameter_at_arc_length(arc);
            assert!((s.arc_length_at(t) - arc).abs() < 1e-10, "at {arc}");
        }
        // A straight two-point spline has its chord as length.
        let line = CubicSpline::new(
            &[DVec3::ZERO, DVec3::new(3.0, 4.0, 0.0)],
            EndCondition::Natural,
            0.0,
        )
        .unwrap();
        assert!((line.length() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn adaptive_samples_keep_chord_error_below_tolerance_and_follow_curvature() {
        let s = CubicSpline::new(&wavy(9), EndCondition::Natural, 0.0).unwrap();
        let tol = 1e-3;
        let params = s.sample(tol, 1.0);
        // Every control point is a sample.
        for &k in s.knots() {
            assert!(params.contains(&k), "knot {k} not sampled");
        }
        let mut worst: f64 = 0.0;
        for w in params.windows(2) {
            let (a, b) = (s.position(w[0]), s.position(w[1]));
            for j in 1..64 {
                let p = s.position(w[0] + (w[1] - w[0]) * j as f64 / 64.0);
                worst = worst.max(point_segment_distance(p, a, b));
            }
        }
        eprintln!("max chord error {worst:.3e} mm at tolerance {tol:e}");
        assert!(worst < tol, "max chord error {worst}");
        assert!(
            worst > 0.2 * tol,
            "sampling much denser than needed: {worst}"
        );
        // Tighter tolerance → about √(tol ratio) more samples (ℓ ∝ √tol).
        let dense = s.sample(tol / 16.0, 1.0).len() as f64;
        let ratio = (dense - 1.0) / (params.len() as f64 - 1.0);
        assert!((3.0..5.5).contains(&ratio), "ratio {ratio}");
    }
}
