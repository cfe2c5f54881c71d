//! The sun's single scattering in a yarn's own geometry, the part of L2 that F from a straight
//! cylinder gets most wrong on a bent yarn (`docs/METHOD.md`, "Single scattering in the yarn's
//! own shape"; `docs/bench/bias.md` measures it).
//!
//! # What it computes, and why
//!
//! Light that scatters once inside a yarn leaves along a straight line from one scattering
//! point, so its radiance is a one-dimensional integral along the line of sight into the yarn:
//!
//! `L_ss(ω) = ∫₀^ℓ α τ e^{−τ t} p(−ω_sun · ω) E e^{−τ ℓ_sun(x_t)} S(x_t) dt`,
//!
//! `x_t` the point `t` along the chord of length `ℓ` behind the exit point, `ℓ_sun(x)` the path
//! from `x` towards the sun inside the yarn, `S` the shadow mask where that path leaves it (the
//! other yarns' attenuation) and `p` the phase function. At the paper's optical thickness (τ d
//! = 2) this is over half of what leaves the yarn even at albedo 0.9, and it is what a bend
//! changes most: over a crown the line of sight stays longer in the sunlit top of the arch,
//! and a cell on the outside of a bend is larger than F's straight cell, so F's gather, which
//! spreads light in the straight cylinder's cells, makes a crown too bright from above and too
//! dark seen along the yarn.
//!
//! Here the integral is taken in the yarn's local shape: at each L2 cell the **torus** of the
//! axis's curvature there (a straight cylinder where the axis is straight), which holds the
//! bend to second order over the few tenths of a millimetre the light travels (`e^{−τ t}`).
//! The chord and the sun's path are found by marching the torus and bisecting its surface;
//! the integral is 4-point Gauss–Legendre in `1 − e^{−τ t}`, where the attenuation is uniform.
//! Each cell's radiance is evaluated at the projected-solid-angle centre of each of F's exit
//! bins and projected on the L2 grid's exit basis exactly as F's bins are
//! ([`ExitBasis::projection`]), so the result adds to a gather of F that leaves single
//! scattering out ([`BssrdfParams::multiple_only`](crate::optics::grid::BssrdfParams)).
//!
//! It applies to round, index-matched yarns ([`applies`]): a flattened section is not a torus
//! and a refractive boundary bends both lines; those keep F's single scattering.

use super::exit_basis::ExitBasis;
use super::radiance::RadianceGrid;
use super::shadow::ShadowMask;
use crate::geometry::YarnGeometry;
use crate::geometry::frame::AxisFrame;
use crate::geometry::spline::{CubicSpline, EndCondition};
use crate::geometry::uv::YarnSurface;
use crate::optics::grid::Axes;
use crate::optics::medium::Medium;
use crate::optics::phase::Phase;
use glam::DVec3;
use rayon::prelude::*;
use std::cell::Cell;

/// Optical depth beyond which the line of sight and the sun's path are not followed:
/// `e^{−7} < 10⁻³` of the light is left there.
const DEPTH_CUTOFF: f64 = 7.0;

/// Gauss–Legendre nodes and weights on [0, 1], 4 points (exact for polynomials of degree 7).
const GAUSS: [(f64, f64); 4] = [
    (0.069_431_844_202_973_71, 0.173_927_422_568_726_93),
    (0.330_009_478_207_571_87, 0.326_072_577_431_273_07),
    (0.669_990_521_792_428_1, 0.326_072_577_431_273_07),
    (0.930_568_155_797_026_3, 0.173_927_422_568_726_93),
];

/// Marching step as a fraction of the radius: no part of a torus of bend radius above the
/// yarn's radius is thinner along a line than a quarter of it, so no exit is stepped over.
const MARCH_STEP: f64 = 0.25;

/// Newton steps to the surface before falling back to bisection: from the straight chord's
/// exit it converges in two or three.
const NEWTON_STEPS: u32 = 8;

/// How close to the surface an exit is taken as found, in radii: 10⁻⁶ of one, far below the
/// shadow mask's 20 µm cells.
const SURFACE_TOLERANCE: f64 = 1e-6;

/// How far along the yarn from its cell, in radii, a line may leave the cell's torus before it
/// is followed in the yarn's own tube instead: the torus is the bend to second order, and the
/// paper's crimp changes its curvature over a few radii.
const TORUS_REACH: f64 = 1.0;

/// Newton steps to the axis point nearest a point of the tube (from the last one's, two or
/// three).
const NEAREST_STEPS: u32 = 8;

/// The step that ends them, as a fraction of the spline's parameter range: far below the
/// surface tolerance along the yarn.
const NEAREST_TOLERANCE: f64 = 1e-10;

/// Bisections of a bracket of the surface: 2⁻²⁴ of a quarter radius, below 10⁻⁸ mm.
const BISECTIONS: u32 = 24;

/// Whether the sun's single scattering of a yarn of `medium` on `yarn` is computed here: a
/// round section and an index-matched boundary.
pub fn applies(yarn: &YarnGeometry, medium: &Medium) -> bool {
    yarn.profile().round_radius().is_some() && medium.ior().is_none()
}

/// The exit directions the single scattering is evaluated at and their projection on an exit
/// basis: one direction per exit bin of F.
#[derive(Clone, Debug)]
pub struct ExitDirections {
    /// Unit directions in a surface frame (x along the yarn, z the outward normal).
    local: Vec<DVec3>,
    /// `projection[k][bin]`, [`ExitBasis::projection`] on F's exit bins.
    projection: Vec<Vec<f64>>,
    basis: ExitBasis,
}

impl ExitDirections {
    /// The centres of F's exit bins (`axes`' θ_v, φ_v edges), projected on `basis`.
    pub fn new(axes: &Axes, basis: ExitBasis) -> Self {
        let (theta, phi) = (&axes.theta_v, &axes.phi_v);
        let mut local = Vec::with_capacity((theta.len() - 1) * (phi.len() - 1));
        for a in theta.windows(2) {
            // The projected-solid-angle centre: sin²θ halfway between the edges'.
            let sin = (0.5 * (a[0].sin().powi(2) + a[1].sin().powi(2))).sqrt();
            let cos = (1.0 - sin * sin).max(0.0).sqrt();
            for b in phi.windows(2) {
                let (sp, cp) = (0.5 * (b[0] + b[1])).sin_cos();
                local.push(DVec3::new(sin * cp, sin * sp, cos));
            }
        }
        let projection = basis
            .projection(theta, phi)
            .expect("the L2 kernel's basis projects from these bins");
        Self {
            local,
            projection,
            basis,
        }
    }
}

/// The sun as it reaches one yarn: the unit direction towards it, its normal irradiance per
/// channel (W/m²) and the yarn's shadow mask under it.
#[derive(Clone, Copy)]
pub struct YarnSunlight<'a> {
    /// Unit direction towards the sun, scene frame.
    pub to_sun: DVec3,
    /// Normal irradiance per channel, W/m².
    pub irradiance: [f64; 3],
    /// The yarn's shadow mask under this sun.
    pub mask: &'a ShadowMask,
}

/// The sun's once-scattered light leaving every cell of `yarn`'s L2 grid of `nu × nv` cells,
/// on `directions`' basis: W/(m² sr), to be added to a gather of F without single scattering.
/// Rows run in parallel; the result does not depend on the thread count.
pub fn sun_single_scatter(
    yarn: &YarnGeometry,
    medium: &Medium,
    (nu, nv): (usize, usize),
    directions: &ExitDirections,
    sun: YarnSunlight<'_>,
) -> RadianceGrid {
    let r = yarn
        .profile()
        .round_radius()
        .expect("single scattering is computed on round yarns");
    let tau = medium.tau_per_mm();
    let albedo = medium.albedo();
    let length = yarn.length();
    let surface = yarn.surface();
    let line = LineOfSight {
        tau,
        max_t: DEPTH_CUTOFF / tau.max(f64::MIN_POSITIVE),
        phase: Phase::from_g(medium.g()),
        sun,
        length,
    };
    let nk = directions.basis.len();
    let coefficients: Vec<[f32; 3]> = (0..nv)
        .into_par_iter()
        .flat_map_iter(|iv| {
            let v = (iv as f64 + 0.5) * length / nv as f64;
            let body = YarnBody::at(surface, r, surface.parameter_at_v(v));
            let (centre, frame) = (body.local.centre, body.local.frame);
            let mut row = vec![[0.0f32; 3]; nu * nk];
            for iu in 0..nu {
                let u = (iu as f64 + 0.5) / nu as f64;
                let normal = frame.radial(u);
                let (x, y) = (frame.tangent, normal.cross(frame.tangent));
                let point = centre + r * normal;
                let cell = &mut row[iu * nk..][..nk];
                for (bin, local) in directions.local.iter().enumerate() {
                    let omega = local.x * x + local.y * y + local.z * normal;
                    let l = line.radiance(&body, point, omega, v);
                    if l == 0.0 {
                        continue;
                    }
                    for (k, w) in directions.projection.iter().enumerate() {
                        for c in 0..3 {
                            cell[k][c] += (w[bin] * l * albedo[c] * sun.irradiance[c]) as f32;
                        }
                    }
                }
            }
            row.into_iter()
        })
        .collect();
    RadianceGrid::with_basis(nu, nv, directions.basis, coefficients)
        .expect("one coefficient set per cell")
}

/// The integral of the module docs along one line of sight into a yarn, for one medium and
/// one sun.
struct LineOfSight<'a> {
    /// Extinction, 1/mm.
    tau: f64,
    /// How far the line and the sun's paths are followed, mm ([`DEPTH_CUTOFF`]).
    max_t: f64,
    phase: Phase,
    sun: YarnSunlight<'a>,
    /// The yarn's arc length, mm (the shadow mask's `v` range).
    length: f64,
}

impl LineOfSight<'_> {
    /// `L_ss / (α E)` leaving `point` (on `tube`, at arc length `v`) along `omega` (unit,
    /// outward): the integral without the albedo and the irradiance, the only per-channel
    /// factors.
    fn radiance(&self, body: &YarnBody, point: DVec3, omega: DVec3, v: f64) -> f64 {
        let (tau, to_sun) = (self.tau, self.sun.to_sun);
        let into = -omega;
        let chord = body.exit(point, into, self.max_t).distance;
        // ∫₀^ℓ τ e^{−τt} g(t) dt = ∫₀^{s_max} g(t(s)) ds with s = 1 − e^{−τt}.
        let s_max = -(-tau * chord).exp_m1();
        if s_max <= 0.0 {
            return 0.0;
        }
        let p = self.phase.density(-to_sun.dot(omega));
        let mut sum = 0.0;
        for (node, weight) in GAUSS {
            let t = -(-node * s_max).ln_1p() / tau;
            let x = point + t * into;
            let exit = body.exit(x, to_sun, self.max_t);
            if exit.distance >= self.max_t {
                continue;
            }
            let (u_out, v_out) = body.uv_of(x + exit.distance * to_sun, v, exit.axis);
            let v_out = v_out.clamp(0.0, self.length);
            let lit = f64::from(self.sun.mask.at(u_out, v_out, self.length));
            sum += weight * lit * (-tau * exit.distance).exp();
        }
        p * s_max * sum
    }
}

/// Where a line leaves a yarn: how far along it, and the spline parameter of the axis point
/// nearest the exit where it was found on the swept tube.
struct Exit {
    distance: f64,
    axis: Option<f64>,
}

/// A yarn about one L2 cell: the torus of the axis's curvature there, which holds the bend to
/// second order, and the yarn's own tube about its spline axis for the lines that leave the
/// torus further along the yarn than [`TORUS_REACH`] radii from the cell. A low sun nearly
/// along a crimped yarn lights its lee slope through the crest ahead, where the curvature is
/// not the cell's: the torus of an inflection point is a straight cylinder, whose path towards
/// the sun runs on along the axis out of the light's reach.
struct YarnBody<'a> {
    local: LocalTube,
    swept: SweptTube<'a>,
    /// The cell's axis parameter, its spline segment and `|dS/dt|` there.
    t: f64,
    segment: usize,
    speed: f64,
}

impl<'a> YarnBody<'a> {
    /// The yarn of `surface` (round, of `radius`) about its axis point at parameter `t`.
    fn at(surface: &'a YarnSurface, radius: f64, t: f64) -> Self {
        let spline = surface.spline();
        let s = spline.eval(t);
        Self {
            local: LocalTube::new(s.position, surface.axis_frame_at(t), radius, s.curvature()),
            swept: SweptTube {
                surface,
                spline,
                radius,
            },
            t,
            segment: spline.segment_of(t),
            speed: s.d1.length(),
        }
    }

    /// How far a line from `p` (inside or on the surface) along unit `dir` runs inside before
    /// it leaves, at most `max`.
    fn exit(&self, p: DVec3, dir: DVec3, max: f64) -> Exit {
        let distance = self.local.exit_distance(p, dir, max);
        let along = (p + distance * dir - self.local.centre).dot(self.local.frame.tangent);
        if along.abs() <= TORUS_REACH * self.local.radius {
            return Exit {
                distance,
                axis: None,
            };
        }
        let hint = Cell::new((self.t + along / self.speed, self.segment));
        let distance = self.swept.exit_distance(p, dir, distance, max, &hint);
        Exit {
            distance,
            axis: Some(hint.get().0),
        }
    }

    /// `(u, v)` of surface point `s` where a line from the cell at arc length `v` left, found
    /// on the swept tube at axis parameter `axis` or on the torus.
    fn uv_of(&self, s: DVec3, v: f64, axis: Option<f64>) -> (f64, f64) {
        match axis {
            None => self.local.uv_of(s, v),
            Some(t) => self.swept.uv_of(s, t),
        }
    }
}

/// A yarn's own tube: the points within its radius of its spline axis.
struct SweptTube<'a> {
    surface: &'a YarnSurface,
    spline: &'a CubicSpline,
    radius: f64,
}

impl SweptTube<'_> {
    /// The axis point nearest `q`, from `t` and its knot interval (a point within the tube
    /// has one nearest axis point where the bend radius exceeds the yarn's): its parameter and
    /// knot interval, and the offset `q − S(t)`. A periodic yarn's axis runs on past its ends.
    fn nearest(&self, q: DVec3, (t, mut segment): (f64, usize)) -> ((f64, usize), DVec3) {
        let range = if self.spline.end_condition() == EndCondition::Natural {
            (0.0, self.spline.parameter_end())
        } else {
            (f64::NEG_INFINITY, f64::INFINITY)
        };
        let (t, at) = self.spline.nearest_parameter(
            q,
            t,
            range,
            &mut segment,
            (NEAREST_STEPS, NEAREST_TOLERANCE),
        );
        ((t, segment), q - at.position)
    }

    /// How far a line from `p` along unit `dir` runs inside before it leaves, at most `max`,
    /// from `guess` (the torus's answer). `hint` holds an axis parameter near the line's
    /// points on entry, and the exit's on return.
    fn exit_distance(
        &self,
        p: DVec3,
        dir: DVec3,
        guess: f64,
        max: f64,
        hint: &Cell<(f64, usize)>,
    ) -> f64 {
        let g = |t: f64| {
            let (axis, offset) = self.nearest(p + t * dir, hint.get());
            hint.set(axis);
            let distance = offset.length();
            let slope = if distance > 0.0 {
                offset.dot(dir) / distance
            } else {
                0.0
            };
            (distance - self.radius, slope)
        };
        // Every way out of the search returns the point it evaluated last (or one within the
        // surface tolerance of it), so the hint is left at the exit's axis point.
        exit_from_guess(&g, guess, max, self.radius)
    }

    /// `(u, v)` of surface point `s` whose nearest axis point has parameter `t` (on the
    /// periodic continuation, `v` past the yarn's length).
    fn uv_of(&self, s: DVec3, t: f64) -> (f64, f64) {
        let (turns, t) = self.spline.period_of(t);
        let frame = self.surface.axis_frame_at(t);
        let offset = s - turns * self.spline.repeat_offset() - self.spline.eval(t).position;
        let across = offset - frame.tangent * frame.tangent.dot(offset);
        (
            frame.u_of(across),
            self.spline.arc_length_at(t) + turns * self.spline.length(),
        )
    }
}

/// A yarn about one axis point, to second order: the torus of the axis's curvature there, or
/// the straight cylinder where the axis is straight.
struct LocalTube {
    centre: DVec3,
    frame: AxisFrame,
    radius: f64,
    bend: Option<Bend>,
}

/// The torus of a bent axis: its centre of curvature, the unit vector towards it from the
/// axis point, the torus's axis (the binormal of the bend) and the bend's radius.
struct Bend {
    centre: DVec3,
    inward: DVec3,
    axis: DVec3,
    radius: f64,
}

impl LocalTube {
    /// The tube of `radius` about `centre`, the axis's frame `frame` and curvature vector
    /// `curvature` (1/mm, towards the centre of curvature) there.
    fn new(centre: DVec3, frame: AxisFrame, radius: f64, curvature: DVec3) -> Self {
        let kappa = curvature.length();
        // A bend radius 10⁶ times the yarn's moves the surface by 10⁻⁶ of a radius over the
        // light's reach: the straight cylinder's closed form is as good.
        let bend = (kappa * radius > 1e-6).then(|| {
            let inward = curvature / kappa;
            Bend {
                centre: centre + inward / kappa,
                inward,
                axis: frame.tangent.cross(inward),
                radius: 1.0 / kappa,
            }
        });
        Self {
            centre,
            frame,
            radius,
            bend,
        }
    }

    /// The signed distance of `p + t dir` from the surface of the torus of `bend` (negative
    /// inside), and its derivative in `t`.
    fn signed_distance(&self, bend: &Bend, p: DVec3, dir: DVec3, t: f64) -> (f64, f64) {
        let q = p + t * dir - bend.centre;
        let height = q.dot(bend.axis);
        let in_plane = q - bend.axis * height;
        let rho = in_plane.length();
        let across = rho - bend.radius;
        let distance = (across * across + height * height).sqrt();
        let slope = if distance > 0.0 && rho > 0.0 {
            (across * in_plane.dot(dir) / rho + height * bend.axis.dot(dir)) / distance
        } else {
            0.0
        };
        (distance - self.radius, slope)
    }

    /// How far a line from `p` (inside or on the surface) along unit `dir` runs inside the
    /// straight cylinder of the axis point's tangent before it leaves, at most `max`.
    fn straight_exit(&self, p: DVec3, dir: DVec3, max: f64) -> f64 {
        let t = self.frame.tangent;
        let q = p - self.centre;
        let (q, d) = (q - t * t.dot(q), dir - t * t.dot(dir));
        let a = d.length_squared();
        if a < 1e-24 {
            return max;
        }
        let (b, c) = (q.dot(d), q.length_squared() - self.radius * self.radius);
        let root = (b * b - a * c).max(0.0).sqrt();
        ((-b + root) / a).clamp(0.0, max)
    }

    /// How far a line from `p` (inside or on the surface) along unit `dir` runs inside before it
    /// leaves, at most `max`.
    ///
    /// On a torus: Newton's method on the signed distance from the straight cylinder's exit,
    /// which the bend moves by a fraction of the chord; the steps are kept in a bracket of the
    /// surface (half the straight chord inside, then the points found on either side), and
    /// where a step leaves it, or the line leaves before half the straight chord (the inner
    /// side of a tight bend), the bracket is found by stepping a quarter radius, which no exit
    /// is thinner than, and closed by bisection.
    fn exit_distance(&self, p: DVec3, dir: DVec3, max: f64) -> f64 {
        let Some(bend) = &self.bend else {
            return self.straight_exit(p, dir, max);
        };
        let g = |t: f64| self.signed_distance(bend, p, dir, t);
        exit_from_guess(&g, self.straight_exit(p, dir, max), max, self.radius)
    }

    /// `(u, v)` of surface point `s` of the tube whose axis point has arc length `v`.
    fn uv_of(&self, s: DVec3, v: f64) -> (f64, f64) {
        match &self.bend {
            None => {
                let q = s - self.centre;
                let along = self.frame.tangent.dot(q);
                (self.frame.u_of(q - self.frame.tangent * along), v + along)
            }
            Some(b) => {
                let q = s - b.centre;
                let height = q.dot(b.axis);
                let in_plane = q - b.axis * height;
                let rho = in_plane.length();
                let radial = in_plane / rho.max(f64::MIN_POSITIVE);
                // The angle round the bend from the axis point (radial −inward there), positive
                // along the tangent.
                let angle = radial.dot(self.frame.tangent).atan2(-radial.dot(b.inward));
                // The offset from the axis, carried back to the axis point's frame.
                let across = -(rho - b.radius) * b.inward + height * b.axis;
                (self.frame.u_of(across), v + b.radius * angle)
            }
        }
    }
}

/// Where a line leaves a tube of `radius`, given `g(t)`: its signed distance from the surface
/// `t` along the line (negative inside) and that distance's derivative; from a `guess` near
/// the exit, at most `max`.
///
/// Newton's method on the signed distance from the guess; the steps are kept in a bracket of
/// the surface (half the guess inside, then the points found on either side), and where a
/// step leaves it, or the line leaves before half the guess (the inner side of a tight bend),
/// the bracket is found by stepping a quarter radius, which no exit is thinner than, and
/// closed by bisection.
fn exit_from_guess(g: &impl Fn(f64) -> (f64, f64), guess: f64, max: f64, radius: f64) -> f64 {
    let tolerance = SURFACE_TOLERANCE * radius;
    let guess = guess.max(tolerance);
    let mut lo = 0.5 * guess;
    if g(lo).0 >= 0.0 {
        return march(g, 0.0, 0.5 * guess, radius);
    }
    let mut hi = max;
    let mut t = guess;
    for _ in 0..NEWTON_STEPS {
        let (distance, slope) = g(t);
        if distance.abs() <= tolerance {
            return t;
        }
        if distance < 0.0 {
            lo = t;
        } else {
            hi = t;
        }
        let next = t - distance / slope;
        if !(slope > 0.0 && next > lo && next < hi) {
            break;
        }
        // Newton's error squares at each step: once a step is below the tolerance, the next
        // point is within it of the surface.
        if (next - t).abs() <= tolerance {
            return next;
        }
        t = next;
    }
    if hi >= max && g(max).0 < 0.0 {
        return max;
    }
    march(g, lo, hi, radius)
}

/// The first surface between `inside` (a distance along the line still inside) and `limit`:
/// steps to the first point outside, then Newton's method kept in that bracket, bisecting
/// where a step would leave it. Each step is the larger of a quarter radius and the point's
/// depth below the surface: the distance from the axis changes no faster than along the line,
/// so the ball of that depth about the point is inside.
fn march(g: &impl Fn(f64) -> (f64, f64), mut inside: f64, limit: f64, radius: f64) -> f64 {
    let step = MARCH_STEP * radius;
    let mut depth = -g(inside).0;
    let mut outside = inside;
    while outside < limit {
        outside = (inside + step.max(depth)).min(limit);
        let distance = g(outside).0;
        if distance >= 0.0 {
            break;
        }
        (inside, depth) = (outside, -distance);
    }
    let tolerance = SURFACE_TOLERANCE * radius;
    let mut t = 0.5 * (inside + outside);
    for _ in 0..BISECTIONS {
        let (distance, slope) = g(t);
        if distance.abs() <= tolerance {
            return t;
        }
        if distance < 0.0 {
            inside = t;
        } else {
            outside = t;
        }
        let next = t - distance / slope;
        t = if slope > 0.0 && next > inside && next < outside {
            next
        } else {
            0.5 * (inside + outside)
        };
    }
    t
}

#[cfg(test)]
mod tests {
    use super::*;

    fn frame() -> AxisFrame {
        AxisFrame {
            tangent: DVec3::X,
            normal: DVec3::Z,
        }
    }

    /// The torus's chords agree with the straight cylinder's as the bend straightens, and on a
    /// tight bend a line along the axis's tangent from the top stays inside longer over a
    /// crown (the bend away beneath it) and leaves sooner in a trough.
    #[test]
    fn chords_follow_the_bend() {
        let r = 0.2;
        let top = DVec3::new(0.0, 0.0, r);
        let down_along = DVec3::new(1.0, 0.0, -1.0).normalize();
        let straight = LocalTube::new(DVec3::ZERO, frame(), r, DVec3::ZERO);
        // 2r (−n·d)/|d⊥|²: the 45° line from the top of a straight cylinder.
        let exact = 2.0 * r * (0.5f64.sqrt()) / 0.5;
        assert!((straight.exit_distance(top, down_along, 10.0) - exact).abs() < 1e-12);
        let nearly = LocalTube::new(DVec3::ZERO, frame(), r, DVec3::new(0.0, 0.0, -1e-4));
        assert!((nearly.exit_distance(top, down_along, 10.0) - exact).abs() < 1e-4);
        // Crown: curvature towards −z (the centre of curvature below).
        let crown = LocalTube::new(DVec3::ZERO, frame(), r, DVec3::new(0.0, 0.0, -2.0));
        let trough = LocalTube::new(DVec3::ZERO, frame(), r, DVec3::new(0.0, 0.0, 2.0));
        let (c, t) = (
            crown.exit_distance(top, down_along, 10.0),
            trough.exit_distance(top, down_along, 10.0),
        );
        assert!(
            c > 1.2 * exact && t < 0.9 * exact,
            "crown {c}, trough {t}, {exact}"
        );
        // Straight down through the crown's top is a diameter either way.
        assert!((crown.exit_distance(top, -DVec3::Z, 10.0) - 2.0 * r).abs() < 1e-6);
        // Where the line leaves is on the surface: u half a turn round and v back at 0 for the
        // diameter; and a point found from the torus maps back to its own (u, v).
        let (u, v) = crown.uv_of(DVec3::new(0.0, 0.0, -r), 3.0);
        assert!((u - 0.5).abs() < 1e-9 && (v - 3.0).abs() < 1e-9);
        let angle = 0.3f64;
        let on = DVec3::new(0.5 * angle.sin(), 0.0, 0.5 * angle.cos() - 0.5) + 0.2 * DVec3::Y;
        let (u, v) = crown.uv_of(on, 1.0);
        // frame: u = 0 along +z, growing towards tangent × normal = −y; +y is u = ¾.
        assert!(
            (u - 0.75).abs() < 1e-9 && (v - (1.0 + 0.5 * angle)).abs() < 1e-9,
            "{u} {v}"
        );
    }
    /// A line from the inflection of a crimped yarn up its slope, along the axis's tangent,
    /// never leaves the cell's torus (a straight cylinder there); in the yarn it leaves below
    /// the crest, where a brute-force march against the axis polyline finds the surface too.
    #[test]
    fn the_swept_tube_follows_the_crimp_the_torus_does_not() {
        use crate::geometry::spline::point_segment_distance;
        use crate::weave::section::Section;
        let r = 0.2;
        let points: Vec<DVec3> = (0..=80)
            .map(|i| {
                let x = i as f64 * 0.025;
                DVec3::new(x, 0.0, 0.2 * (std::f64::consts::PI * x).sin())
            })
            .collect();
        let spline = CubicSpline::new(&points, EndCondition::Natural, 1e-9).unwrap();
        let surface = YarnSurface::new(spline, &Section::circle(r), 1e-5, 0.01);
        // The sine is point-symmetric about its inflection at x = 1: half the arc length.
        let t = surface.parameter_at_v(0.5 * surface.length());
        let body = YarnBody::at(&surface, r, t);
        let s = body.local.centre;
        assert!((s - DVec3::X).length() < 1e-6, "{s:?}");
        let up_slope = -body.local.frame.tangent;
        let max = 1.4;
        assert_eq!(body.local.exit_distance(s, up_slope, max), max);
        let exit = body.exit(s, up_slope, max);
        assert!(
            exit.distance < 1.0 && exit.axis.is_some(),
            "{}",
            exit.distance
        );
        // The first point of the line farther than r from the axis polyline, by 1 µm steps.
        let from_axis = |q: DVec3| {
            surface
                .samples()
                .windows(2)
                .map(|w| point_segment_distance(q, w[0].position, w[1].position))
                .fold(f64::INFINITY, f64::min)
        };
        let brute = (0..)
            .map(|i| i as f64 * 1e-3)
            .find(|&d| from_axis(s + d * up_slope) > r)
            .unwrap();
        assert!(
            (exit.distance - brute).abs() < 2e-3,
            "{} {brute}",
            exit.distance
        );
        // Its (u, v) is the surface point's own: the tube's point there is the exit.
        let q = s + exit.distance * up_slope;
        let (u, v) = body.uv_of(q, 0.5 * surface.length(), exit.axis);
        assert!((surface.point(u, v) - q).length() < 1e-5, "{u} {v}");
    }
}
