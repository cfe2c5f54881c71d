//! The exact references every fast backend is checked against, in double precision and without
//! acceleration structure (brute force over all primitives of every yarn a ray can meet):
//!
//! - [`Analytic`] (`analytic`): each yarn is its axis polyline, each segment a round cylinder
//!   clipped by the bisector ("mitre") planes at its joints and by flat caps at the yarn's two
//!   ends ([`SegmentCylinder`]). These pieces tile the tube with no gaps or overlaps, so the
//!   length of a ray inside a yarn is the plain sum of the pieces' exact chords: no entry/exit
//!   pairing is needed.
//! - [`AnalyticMesh`] (`analytic-mesh`): the N-gon triangle tube of
//!   [`geometry::tube::mesh`](crate::geometry::tube::mesh), intersected exactly; the length inside
//!   follows from the ordered entries and exits ([`YarnTriangles::inside_length`]). It is the
//!   reference for mesh backends, whose chords are the polygon's, not the circle's.
//! - [`AnalyticCapsules`] (`analytic-capsules`): each yarn the union of the capsules around
//!   its axis segments ([`CapsuleChain`]) — ball joints, round ends: the solid of Embree's
//!   round linear curves, and their reference.
//!
//! All are slow by design (every ray meets every primitive of every yarn whose box it
//! crosses); use them on small scenes or a few thousand rays.

use super::{Hit, Ray, RayBackend};
use crate::geometry::{YarnTube, tube};
use glam::{DVec3, Vec3};
use thiserror::Error;

/// Why a set of tubes cannot be cut into [`SegmentCylinder`]s.
#[derive(Debug, Error, PartialEq)]
pub enum TubeError {
    #[error("yarn {yarn}: radius {radius} mm is not a positive finite number")]
    Radius { yarn: usize, radius: f32 },
    #[error("a triangle tube needs at least 3 sides, got {0}")]
    Sides(usize),
    #[error("yarn {yarn}: an axis needs at least 2 samples, got {samples}")]
    TooFewSamples { yarn: usize, samples: usize },
    #[error("yarn {yarn}: axis sample {sample} is not finite")]
    NonFinite { yarn: usize, sample: usize },
    #[error("yarn {yarn}: axis samples {sample} and {} coincide", sample + 1)]
    RepeatedSample { yarn: usize, sample: usize },
    #[error(
        "yarn {yarn}: the axis bends too sharply around segment {segment} for radius {radius} mm \
         (the mitre planes at its two ends meet inside the tube; sample the axis more densely \
         or use a smaller radius)"
    )]
    JointTooSharp {
        yarn: usize,
        segment: usize,
        radius: f32,
    },
}

/// What bounds one end of a [`Chord`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    /// The round wall of the cylinder: a surface.
    Wall,
    /// The flat cap closing the yarn at its first sample: a surface.
    StartCap,
    /// The flat cap closing the yarn at its last sample: a surface.
    EndCap,
    /// A mitre plane shared with the neighbouring segment: inside the tube, not a surface.
    Joint,
    /// The ray's own `t_min` or `t_max`.
    RayLimit,
}

impl Boundary {
    /// True for the tube's real surfaces (wall and end caps).
    pub fn is_surface(self) -> bool {
        matches!(self, Self::Wall | Self::StartCap | Self::EndCap)
    }
}

/// The part `[t_in, t_out]` of a ray's interval that lies inside one [`SegmentCylinder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chord {
    pub t_in: f64,
    pub t_out: f64,
    pub enter: Boundary,
    pub exit: Boundary,
}

impl Chord {
    pub fn length(&self) -> f64 {
        self.t_out - self.t_in
    }

    /// The nearest real surface on this chord (the entry, or else the exit), if any.
    pub fn first_surface(&self) -> Option<(f64, Boundary)> {
        if self.enter.is_surface() {
            Some((self.t_in, self.enter))
        } else if self.exit.is_surface() {
            Some((self.t_out, self.exit))
        } else {
            None
        }
    }
}

/// One segment of a yarn's axis polyline as a solid: the infinite cylinder of radius `r` around
/// the segment's line, cut by a plane at each end. At a joint between two segments the plane is
/// the bisector of their directions (normal `normalize(u_prev + u_next)`), shared bit for bit
/// by both neighbours, so the two pieces meet exactly; at a yarn's ends it is perpendicular to
/// the segment (a flat cap).
///
/// Kept in `f64`: the chord is a difference of two roots of a quadratic, which loses half its
/// digits for grazing rays in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentCylinder {
    start: DVec3,
    end: DVec3,
    /// Unit direction from `start` to `end`.
    axis: DVec3,
    radius: f64,
    /// The piece keeps `start_normal · (x − start) ≥ 0`.
    start_normal: DVec3,
    /// The piece keeps `end_normal · (x − end) ≤ 0`.
    end_normal: DVec3,
    start_is_cap: bool,
    end_is_cap: bool,
}

impl SegmentCylinder {
    /// Cuts a tube into its segment pieces, in order along the axis.
    ///
    /// Refuses tubes on which the pieces would not tile the tube: the two planes of a segment
    /// must not meet inside its cylinder, which holds when `r (tan α₀ + tan α₁) < length`
    /// (`α` the half bend angle at each end) — for a smooth axis, when the radius is below the
    /// radius of curvature, the same condition Embree's round curves need.
    pub fn pieces(tube: &YarnTube, yarn: usize) -> Result<Vec<Self>, TubeError> {
        let radius = tube.radius;
        let points = checked_axis(tube, yarn)?;
        let n = points.len();
        let dirs: Vec<DVec3> = points
            .windows(2)
            .map(|w| (w[1] - w[0]).normalize())
            .collect();
        // Plane normals at every sample: caps at the ends, bisectors between.
        let mut planes = Vec::with_capacity(n);
        planes.push(dirs[0]);
        for w in dirs.windows(2) {
            let m = w[0] + w[1];
            if m.length_squared() < 1e-12 {
                return Err(TubeError::JointTooSharp {
                    yarn,
                    segment: planes.len() - 1,
                    radius,
                });
            }
            planes.push(m.normalize());
        }
        planes.push(dirs[n - 2]);
        let r = f64::from(radius);
        let mut pieces = Vec::with_capacity(n - 1);
        for (segment, &axis) in dirs.iter().enumerate() {
            let (start, end) = (points[segment], points[segment + 1]);
            let (n0, n1) = (planes[segment], planes[segment + 1]);
            let tan_half = |m: DVec3| {
                let c = m.dot(axis).clamp(-1.0, 1.0);
                (1.0 - c * c).max(0.0).sqrt() / c
            };
            let overhang = r * (tan_half(n0) + tan_half(n1));
            if overhang.is_nan() || overhang >= (end - start).length() {
                return Err(TubeError::JointTooSharp {
                    yarn,
                    segment,
                    radius,
                });
            }
            pieces.push(Self {
                start,
                end,
                axis,
                radius: r,
                start_normal: n0,
                end_normal: n1,
                start_is_cap: segment == 0,
                end_is_cap: segment == n - 2,
            });
        }
        Ok(pieces)
    }

    /// The cylinder of `radius` around `start → end` cut flat at both ends (both ends caps):
    /// the middle of a capsule.
    fn flat(start: DVec3, end: DVec3, radius: f64) -> Self {
        let axis = (end - start).normalize();
        Self {
            start,
            end,
            axis,
            radius,
            start_normal: axis,
            end_normal: axis,
            start_is_cap: true,
            end_is_cap: true,
        }
    }

    /// The part of `origin + t dir, t ∈ [t_min, t_max]` inside this piece, if any. `dir` need
    /// not be unit length (`t` is then in units of `|dir|`).
    #[inline]
    pub fn chord(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<Chord> {
        // Infinite cylinder: |(w + t d)⊥|² = r², ⊥ = component across the axis.
        let (mut lo, mut hi) =
            infinite_cylinder_interval(self.start, self.axis, self.radius, origin, dir)?;
        let (mut enter, mut exit) = (Boundary::Wall, Boundary::Wall);
        let start_kind = if self.start_is_cap {
            Boundary::StartCap
        } else {
            Boundary::Joint
        };
        let end_kind = if self.end_is_cap {
            Boundary::EndCap
        } else {
            Boundary::Joint
        };
        // Half-space s·(x − p) ≥ 0 in t: f0 + t f1 ≥ 0. A ray lying exactly in a joint's
        // plane belongs to the piece after the joint only (else both neighbours would count
        // it); a ray in a cap's plane grazes the cap and is kept, like a tangent ray.
        for (f0, f1, kind, exclusive) in [
            (
                self.start_normal.dot(origin - self.start),
                self.start_normal.dot(dir),
                start_kind,
                false,
            ),
            (
                -self.end_normal.dot(origin - self.end),
                -self.end_normal.dot(dir),
                end_kind,
                !self.end_is_cap,
            ),
        ] {
            if f1 > 0.0 {
                let t = -f0 / f1;
                if t > lo {
                    (lo, enter) = (t, kind);
                }
            } else if f1 < 0.0 {
                let t = -f0 / f1;
                if t < hi {
                    (hi, exit) = (t, kind);
                }
            } else if f0 < 0.0 || (f0 == 0.0 && exclusive) {
                return None;
            }
        }
        if t_min > lo {
            (lo, enter) = (t_min, Boundary::RayLimit);
        }
        if t_max < hi {
            (hi, exit) = (t_max, Boundary::RayLimit);
        }
        (lo <= hi).then_some(Chord {
            t_in: lo,
            t_out: hi,
            enter,
            exit,
        })
    }

    /// Unit outward normal of the surface `boundary` at `point` (on that surface).
    pub fn outward_normal(&self, point: DVec3, boundary: Boundary) -> DVec3 {
        match boundary {
            Boundary::StartCap => -self.start_normal,
            Boundary::EndCap => self.end_normal,
            _ => {
                let w = point - self.start;
                (w - w.dot(self.axis) * self.axis).normalize_or_zero()
            }
        }
    }

    /// Axis-aligned box holding the piece. The piece is the convex hull of its two end
    /// ellipses, each of semi-axes `r` and `r / cos α` (`α` the plane's tilt), so the segment's
    /// box grown by the larger `r / cos α` holds it.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let grow = |m: DVec3| self.radius / m.dot(self.axis).abs();
        let g = grow(self.start_normal).max(grow(self.end_normal));
        (
            self.start.min(self.end) - DVec3::splat(g),
            self.start.max(self.end) + DVec3::splat(g),
        )
    }
}

/// The interval of `t` in which `origin + t dir` lies inside the infinite cylinder of `radius`
/// around the line through `point` along unit `axis`; `(−∞, ∞)` for a line parallel to the
/// axis inside it. `dir` need not be unit length.
#[inline]
fn infinite_cylinder_interval(
    point: DVec3,
    axis: DVec3,
    radius: f64,
    origin: DVec3,
    dir: DVec3,
) -> Option<(f64, f64)> {
    // |(w + t d)⊥|² = r², ⊥ = component across the axis.
    let w = origin - point;
    let w_perp = w - w.dot(axis) * axis;
    let d_perp = dir - dir.dot(axis) * axis;
    let a = d_perp.length_squared();
    let c = w_perp.length_squared() - radius * radius;
    // Parallel to within 1e-9 rad: the wall is never crossed (the error is the tilt times
    // the segment's length, far below f32 resolution).
    if a <= 1e-18 * dir.length_squared() {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    quadratic_roots(a, w_perp.dot(d_perp), c)
}

/// The interval of `t` in which `origin + t dir` lies inside the ball (`centre`, `radius`).
#[inline]
fn ball_interval(centre: DVec3, radius: f64, origin: DVec3, dir: DVec3) -> Option<(f64, f64)> {
    let w = origin - centre;
    quadratic_roots(
        dir.length_squared(),
        w.dot(dir),
        w.length_squared() - radius * radius,
    )
}

/// The real roots `t₀ ≤ t₁` of `a t² + 2 half_b t + c` (`a > 0`), computed stably: never by
/// subtracting nearly equal numbers, which would lose half the digits of a grazing chord.
#[inline]
fn quadratic_roots(a: f64, half_b: f64, c: f64) -> Option<(f64, f64)> {
    let disc = half_b * half_b - a * c;
    if disc < 0.0 {
        return None;
    }
    let q = if half_b >= 0.0 {
        -(half_b + disc.sqrt())
    } else {
        -half_b + disc.sqrt()
    };
    let (t0, t1) = if q == 0.0 { (0.0, 0.0) } else { (q / a, c / q) };
    Some((t0.min(t1), t0.max(t1)))
}

/// The [`Hit`] of `ray` at distance `t` on surface `boundary` of `piece`.
pub(crate) fn hit_on_piece(
    piece: &SegmentCylinder,
    ray: &Ray,
    t: f64,
    boundary: Boundary,
    yarn: u32,
    primitive: u32,
) -> Hit {
    let (o, d) = (ray.origin().as_dvec3(), ray.dir().as_dvec3());
    let point = o + t * d;
    Hit {
        yarn,
        primitive,
        t: t as f32,
        point: point.as_vec3(),
        normal: piece.outward_normal(point, boundary).as_vec3(),
    }
}

/// Ray `(origin, dir, t_min, t_max)` in `f64`.
#[inline]
pub(crate) fn ray_f64(ray: &Ray) -> (DVec3, DVec3, f64, f64) {
    (
        ray.origin().as_dvec3(),
        ray.dir().as_dvec3(),
        f64::from(ray.t_min()),
        f64::from(ray.t_max()),
    )
}

/// The axis samples of `tube` in `f64`, once its radius and samples are checked: a positive
/// finite radius, at least two finite samples, no two consecutive ones equal.
fn checked_axis(tube: &YarnTube, yarn: usize) -> Result<Vec<DVec3>, TubeError> {
    let radius = tube.radius;
    if !(radius.is_finite() && radius > 0.0) {
        return Err(TubeError::Radius { yarn, radius });
    }
    let n = tube.axis.len();
    if n < 2 {
        return Err(TubeError::TooFewSamples { yarn, samples: n });
    }
    if let Some(sample) = tube.axis.iter().position(|p| !p.is_finite()) {
        return Err(TubeError::NonFinite { yarn, sample });
    }
    if let Some(sample) = tube.axis.windows(2).position(|w| w[0] == w[1]) {
        return Err(TubeError::RepeatedSample { yarn, sample });
    }
    Ok(tube.axis.iter().map(|p| p.as_dvec3()).collect())
}

/// An axis-aligned box around a whole yarn: the references stay brute force over the pieces
/// of every yarn a ray can meet, but skip the yarns it cannot (exactly: the box holds every
/// piece, so culling changes no answer, only the time).
#[derive(Clone, Copy, Debug, PartialEq)]
struct YarnBox {
    lo: DVec3,
    hi: DVec3,
}

impl YarnBox {
    fn hull(boxes: impl IntoIterator<Item = (DVec3, DVec3)>) -> Self {
        let (lo, hi) = boxes.into_iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
        );
        // A margin far above the slab test's f64 rounding, far below any geometry.
        let margin = DVec3::splat(1e-9 * (1.0 + lo.abs().max(hi.abs()).max_element()));
        Self {
            lo: lo - margin,
            hi: hi + margin,
        }
    }

    /// Whether `origin + t dir, t ∈ [t_min, t_max]` can meet the box (slab test).
    #[inline]
    fn meets(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> bool {
        let (mut lo, mut hi) = (t_min, t_max);
        for k in 0..3 {
            let (o, d) = (origin[k], dir[k]);
            if d == 0.0 {
                if o < self.lo[k] || o > self.hi[k] {
                    return false;
                }
                continue;
            }
            let (a, b) = ((self.lo[k] - o) / d, (self.hi[k] - o) / d);
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
            if lo > hi {
                return false;
            }
        }
        true
    }
}

/// The exact segmented-cylinder reference (`analytic`): brute force over every segment piece.
#[derive(Clone, Debug)]
pub struct Analytic {
    yarns: Vec<Vec<SegmentCylinder>>,
    boxes: Vec<YarnBox>,
}

impl Analytic {
    pub fn new(tubes: &[YarnTube]) -> Result<Self, TubeError> {
        let yarns: Vec<Vec<SegmentCylinder>> = tubes
            .iter()
            .enumerate()
            .map(|(yarn, tube)| SegmentCylinder::pieces(tube, yarn))
            .collect::<Result<_, _>>()?;
        let boxes = yarns
            .iter()
            .map(|pieces| YarnBox::hull(pieces.iter().map(SegmentCylinder::bounds)))
            .collect();
        Ok(Self { yarns, boxes })
    }

    fn chords<'a>(&'a self, ray: &Ray) -> impl Iterator<Item = (u32, u32, Chord)> + 'a {
        let (o, d, t0, t1) = ray_f64(ray);
        self.yarns
            .iter()
            .zip(&self.boxes)
            .enumerate()
            .filter(move |(_, (_, b))| b.meets(o, d, t0, t1))
            .flat_map(move |(y, (pieces, _))| {
                pieces.iter().enumerate().filter_map(move |(s, p)| {
                    p.chord(o, d, t0, t1).map(|c| (y as u32, s as u32, c))
                })
            })
    }
}

impl RayBackend for Analytic {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (y, s, t, boundary) = self
            .chords(ray)
            .filter_map(|(y, s, c)| c.first_surface().map(|(t, b)| (y, s, t, b)))
            .min_by(|a, b| a.2.total_cmp(&b.2))?;
        let piece = &self.yarns[y as usize][s as usize];
        Some(hit_on_piece(piece, ray, t, boundary, y, s))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.chords(ray)
            .any(|(_, _, c)| c.first_surface().is_some())
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        self.chords(ray)
            .filter(|&(y, _, _)| Some(y) != skip_yarn)
            .map(|(_, _, c)| c.length())
            .sum::<f64>() as f32
    }
}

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
    pub t_in: f64,
    pub t_out: f64,
    pub enters: bool,
    pub exits: bool,
}

impl CapsuleChain {
    /// The capsule chain of `tube` (yarn number `yarn`, for errors). Any bend is allowed:
    /// a union of capsules needs no cut planes.
    pub fn new(tube: &YarnTube, yarn: usize) -> Result<Self, TubeError> {
        let points = checked_axis(tube, yarn)?;
        let radius = f64::from(tube.radius);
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

/// The exact union-of-capsules reference (`analytic-capsules`): the solid of Embree's round
/// linear curves (`embree-linear`), ball joints and round ends, brute force over every yarn
/// whose box the ray meets.
#[derive(Clone, Debug)]
pub struct AnalyticCapsules {
    yarns: Vec<CapsuleChain>,
}

impl AnalyticCapsules {
    pub fn new(tubes: &[YarnTube]) -> Result<Self, TubeError> {
        let yarns = tubes
            .iter()
            .enumerate()
            .map(|(yarn, tube)| CapsuleChain::new(tube, yarn))
            .collect::<Result<_, _>>()?;
        Ok(Self { yarns })
    }

    /// The first surface crossing in `[t_min, t_max]`: distance and yarn.
    fn first_surface(&self, ray: &Ray) -> Option<(f64, u32)> {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut spans = Vec::new();
        let mut best: Option<(f64, u32)> = None;
        for (y, chain) in self.yarns.iter().enumerate() {
            let t_max = t1.min(best.map_or(t1, |b| b.0));
            if let Some(t) = chain.first_surface(o, d, t0, t_max, &mut spans)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, y as u32));
            }
        }
        best
    }
}

impl RayBackend for AnalyticCapsules {
    fn name(&self) -> &'static str {
        "analytic-capsules"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (t, yarn) = self.first_surface(ray)?;
        let point = ray.origin().as_dvec3() + t * ray.dir().as_dvec3();
        let (primitive, normal) = self.yarns[yarn as usize].normal_at(point);
        Some(Hit {
            yarn,
            primitive,
            t: t as f32,
            point: point.as_vec3(),
            normal: normal.as_vec3(),
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.first_surface(ray).is_some()
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut spans = Vec::new();
        let mut total = 0.0;
        for (y, chain) in self.yarns.iter().enumerate() {
            if Some(y as u32) != skip_yarn {
                chain.spans(o, d, t0, t1, &mut spans);
                total += spans.iter().map(|s| s.t_out - s.t_in).sum::<f64>();
            }
        }
        total as f32
    }
}

/// All triangles of a set of N-gon tubes, each with its yarn, and the exact `f64` queries on
/// them shared by [`AnalyticMesh`] and the obvhs mesh backend.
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
    pub t: f64,
    pub yarn: u32,
    pub entering: bool,
}

impl YarnTriangles {
    /// The `sides`-gon tubes of `tubes` (validated as for [`Analytic`]).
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
            SegmentCylinder::pieces(t, y)?; // same validity rules as the round reference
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

/// The exact N-gon mesh reference (`analytic-mesh`): brute force over every triangle of
/// [`geometry::tube::mesh`](crate::geometry::tube::mesh).
#[derive(Clone, Debug)]
pub struct AnalyticMesh {
    soup: YarnTriangles,
}

impl AnalyticMesh {
    pub fn new(tubes: &[YarnTube], sides: usize) -> Result<Self, TubeError> {
        Ok(Self {
            soup: YarnTriangles::new(tubes, sides)?,
        })
    }
}

impl RayBackend for AnalyticMesh {
    fn name(&self) -> &'static str {
        "analytic-mesh"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (o, d, t0, t1) = ray_f64(ray);
        let (k, t) = (0..self.soup.triangles.len())
            .filter_map(|k| {
                let (t, _) = self.soup.crossing(k, o, d)?;
                (t0..=t1).contains(&t).then_some((k, t))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        Some(Hit {
            yarn: self.soup.yarn[k],
            primitive: self.soup.local_index[k],
            t: t as f32,
            point: (o + t * d).as_vec3(),
            normal: self.soup.normal(k),
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_hit(ray).is_some()
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut crossings: Vec<Crossing> = (0..self.soup.triangles.len())
            .filter_map(|k| {
                let (t, entering) = self.soup.crossing(k, o, d)?;
                Some(Crossing {
                    t,
                    yarn: self.soup.yarn[k],
                    entering,
                })
            })
            .collect();
        YarnTriangles::inside_length(&mut crossings, t0, t1, skip_yarn) as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn straight(radius: f32) -> YarnTube {
        YarnTube {
            axis: vec![
                Vec3::ZERO,
                Vec3::new(1.0, 0.0, 0.0),
                Vec3::new(2.0, 0.0, 0.0),
            ],
            radius,
        }
    }

    #[test]
    fn perpendicular_chord_is_two_root_r2_minus_d2() {
        let a = Analytic::new(&[straight(0.5)]).unwrap();
        for d in [0.0f32, 0.1, 0.3, 0.49] {
            let ray = Ray::infinite(Vec3::new(0.7, d, -3.0), Vec3::Z).unwrap();
            let want = 2.0 * (0.25f64 - f64::from(d).powi(2)).sqrt();
            let got = f64::from(a.attenuation_length(&ray, None));
            assert!((got - want).abs() < 1e-6, "d {d}: {got} vs {want}");
        }
    }

    #[test]
    fn piece_bounds_hold_the_rims_of_both_mitre_ellipses() {
        // The BVH backends cull with these boxes: a box too small would lose chords unseen.
        let tubes = crate::geometry::patch::plain_weave(&Default::default());
        for (y, tube) in tubes.iter().enumerate().step_by(7) {
            for p in SegmentCylinder::pieces(tube, y).unwrap() {
                let (lo, hi) = p.bounds();
                let e1 = p.axis.any_orthonormal_vector();
                let e2 = p.axis.cross(e1);
                for (centre, normal) in [(p.start, p.start_normal), (p.end, p.end_normal)] {
                    for k in 0..64 {
                        let phi = std::f64::consts::TAU * f64::from(k) / 64.0;
                        let e = phi.cos() * e1 + phi.sin() * e2;
                        let s = -p.radius * normal.dot(e) / normal.dot(p.axis);
                        let x = centre + p.radius * e + s * p.axis;
                        assert!(
                            x.cmpge(lo).all() && x.cmple(hi).all(),
                            "{x} outside {lo}..{hi}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn capsule_chains_have_round_ends_and_count_overlaps_once() {
        let caps = AnalyticCapsules::new(&[straight(0.5)]).unwrap();
        // Across the middle: the cylinder's chord, though the two capsules overlap there.
        for d in [0.0f32, 0.3, 0.49] {
            let ray = Ray::infinite(Vec3::new(1.0, d, -3.0), Vec3::Z).unwrap();
            let want = 2.0 * (0.25f64 - f64::from(d).powi(2)).sqrt();
            let got = f64::from(caps.attenuation_length(&ray, None));
            assert!((got - want).abs() < 1e-6, "d {d}: {got} vs {want}");
        }
        // Along the axis: the 2 mm axis plus a radius at each end.
        let along = Ray::infinite(Vec3::new(-5.0, 0.0, 0.0), Vec3::X).unwrap();
        assert!((caps.attenuation_length(&along, None) - 3.0).abs() < 1e-6);
        let hit = caps.closest_hit(&along).unwrap();
        assert!((hit.t - 4.5).abs() < 1e-6 && hit.normal.abs_diff_eq(-Vec3::X, 1e-6));
        // Through the end ball only, beyond a flat cap's plane.
        let past_end = Ray::infinite(Vec3::new(2.3, 0.0, -3.0), Vec3::Z).unwrap();
        let want = 2.0 * (0.25f64 - 0.09).sqrt();
        assert!((f64::from(caps.attenuation_length(&past_end, None)) - want).abs() < 1e-6);
        assert_eq!(caps.attenuation_length(&past_end, Some(0)), 0.0);
        // From inside: the first surface is the exit.
        let inside = Ray::infinite(Vec3::new(1.0, 0.0, 0.0), Vec3::Z).unwrap();
        let exit = caps.closest_hit(&inside).unwrap();
        assert!((exit.t - 0.5).abs() < 1e-6 && !exit.is_entry(&inside));
    }

    #[test]
    fn bad_tubes_are_refused() {
        assert!(matches!(
            Analytic::new(&[straight(-1.0)]),
            Err(TubeError::Radius { .. })
        ));
        let sharp = YarnTube {
            axis: vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)],
            radius: 1.2, // a 90° bend: the mitre reaches 1.2 mm back along a 1 mm segment
        };
        assert!(matches!(
            Analytic::new(&[sharp]),
            Err(TubeError::JointTooSharp { .. })
        ));
    }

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
