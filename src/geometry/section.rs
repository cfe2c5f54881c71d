//! A yarn's cross-section as the closed curve its tube is swept along, parameterised by arc
//! length: `u ∈ [0, 1)` is the fraction of the perimeter from the top (the axis frame's normal,
//! `u = 0`) towards the binormal. A cell of `Δu` is then the same length of surface wherever it
//! lies around a flattened yarn, as it is around a round one, and F's `Δu` (a fraction of the
//! perimeter) means the same on both.
//!
//! Section coordinates are 2-D, `(h, w)`: `h` along the axis frame's normal (the height), `w`
//! along its binormal (the width). The shapes are those of [`weave::Section`](Section):
//! - circle: `u` is the angle over 2π, computed exactly as before sections existed (bit for bit);
//! - ellipse `(b cos θ, a sin θ)`: the arc length of θ has no closed form, so a quarter's is
//!   tabulated (128 steps, 5-point Gauss–Legendre each: exact to rounding) and inverted by
//!   Newton's method;
//! - lens: four quarter arcs of one circle radius, so `u` is linear in each arc's angle.

use super::frame::AxisFrame;
use crate::weave::Section;
use crate::weave::section::lens_arc;
use glam::{DVec2, DVec3};
use std::f64::consts::{FRAC_PI_2, TAU};
use std::sync::Arc;

/// A cross-section with its arc-length parameterisation (see the module docs).
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    section: Section,
    /// Half-width `a` and half-height `b`, mm.
    a: f64,
    b: f64,
    perimeter: f64,
    curve: Curve,
}

#[derive(Clone, Debug, PartialEq)]
enum Curve {
    Circle,
    /// Arc length of the first quarter `θ ∈ [0, π/2]` at `QUARTER_STEPS + 1` equal steps of θ.
    Ellipse {
        quarter: Arc<[f64]>,
    },
    /// Arc radius and half angle (see [`lens_arc`]).
    Lens {
        r: f64,
        half_angle: f64,
    },
}

/// Steps of θ over an ellipse's quarter in its arc-length table.
const QUARTER_STEPS: usize = 128;

/// 5-point Gauss–Legendre nodes and weights on [−1, 1].
const GAUSS: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_08),
    (0.906_179_845_938_664, 0.236_926_885_056_189_08),
];

impl Profile {
    /// The parameterised curve of `section` (assumed valid: [`Section::validate`]).
    pub fn new(section: &Section) -> Self {
        let (a, b) = (section.half_width(), section.half_height());
        let (curve, perimeter) = match section {
            Section::Circle { radius_mm } => (Curve::Circle, TAU * radius_mm),
            Section::Ellipse { .. } => {
                let h = FRAC_PI_2 / QUARTER_STEPS as f64;
                let mut quarter = Vec::with_capacity(QUARTER_STEPS + 1);
                let mut s = 0.0;
                quarter.push(s);
                for k in 0..QUARTER_STEPS {
                    s += ellipse_arc(a, b, k as f64 * h, (k + 1) as f64 * h);
                    quarter.push(s);
                }
                (
                    Curve::Ellipse {
                        quarter: quarter.into(),
                    },
                    4.0 * s,
                )
            }
            Section::Lens { .. } => {
                let (r, half_angle) = lens_arc(a, b);
                (Curve::Lens { r, half_angle }, 4.0 * r * half_angle)
            }
        };
        Self {
            section: *section,
            a,
            b,
            perimeter,
            curve,
        }
    }

    /// The section this curve is of.
    pub fn section(&self) -> &Section {
        &self.section
    }
    /// Length of the curve, mm: `2πr` for a circle.
    pub fn perimeter(&self) -> f64 {
        self.perimeter
    }
    /// The radius, for a circle.
    pub fn round_radius(&self) -> Option<f64> {
        self.section.round_radius()
    }

    /// The curve's point at `u` in section coordinates `(h, w)`, mm.
    pub fn point(&self, u: f64) -> DVec2 {
        let u = u.rem_euclid(1.0);
        match &self.curve {
            Curve::Circle => {
                let (sin, cos) = (TAU * u).sin_cos();
                DVec2::new(self.a * cos, self.a * sin)
            }
            Curve::Ellipse { .. } => {
                let (sin, cos) = self.ellipse_theta(u).sin_cos();
                DVec2::new(self.b * cos, self.a * sin)
            }
            &Curve::Lens { r, half_angle } => {
                let (centre, phi, sign) = self.lens_arc_of(u, half_angle);
                let (sin, cos) = phi.sin_cos();
                DVec2::new(centre + sign * r * cos, sign * r * sin)
            }
        }
    }

    /// The unit outward normal of the curve at `u`, in section coordinates. At a lens's tips
    /// (`u = ¼, ¾`) the curve has a corner; there the normal of the arc `u` belongs to
    /// (the upper one at `¼`, the lower at `¾`: the arcs are half-open) is returned.
    pub fn normal(&self, u: f64) -> DVec2 {
        let u = u.rem_euclid(1.0);
        match &self.curve {
            Curve::Circle => {
                let (sin, cos) = (TAU * u).sin_cos();
                DVec2::new(cos, sin)
            }
            Curve::Ellipse { .. } => {
                let (sin, cos) = self.ellipse_theta(u).sin_cos();
                // Gradient of (h/b)² + (w/a)²: (h/b², w/a²) at (b cos θ, a sin θ).
                DVec2::new(cos / self.b, sin / self.a).normalize()
            }
            &Curve::Lens { half_angle, .. } => {
                let (_, phi, sign) = self.lens_arc_of(u, half_angle);
                let (sin, cos) = phi.sin_cos();
                DVec2::new(sign * cos, sign * sin)
            }
        }
    }

    /// `u ∈ [0, 1)` of a point in section coordinates, on or near the curve: the curve point
    /// met by the ray from the centre through it for a circle or an ellipse; the nearest point of
    /// the arc on its side of the width (`h ≥ 0`: the upper) for a lens.
    pub fn u_of(&self, p: DVec2) -> f64 {
        let u = match &self.curve {
            Curve::Circle => p.y.atan2(p.x) / TAU,
            Curve::Ellipse { quarter } => {
                let theta = (p.y / self.a).atan2(p.x / self.b).rem_euclid(TAU);
                self.ellipse_arc_length(quarter, theta) / self.perimeter
            }
            &Curve::Lens { r, half_angle } => {
                let off = r - self.b;
                if p.x >= 0.0 {
                    p.y.atan2(p.x + off).clamp(-half_angle, half_angle) / (4.0 * half_angle)
                } else {
                    0.5 + (-p.y).atan2(off - p.x).clamp(-half_angle, half_angle)
                        / (4.0 * half_angle)
                }
            }
        };
        let u = if u < 0.0 { u + 1.0 } else { u };
        // Rounding can give exactly 1.
        if u >= 1.0 { 0.0 } else { u }
    }

    /// The support function: the largest `p · dir` over the section's points (`dir` in section
    /// coordinates, any length: the value scales with it).
    pub fn support(&self, dir: DVec2) -> f64 {
        match &self.curve {
            Curve::Circle => self.a * dir.length(),
            Curve::Ellipse { .. } => DVec2::new(self.b * dir.x, self.a * dir.y).length(),
            &Curve::Lens { r, half_angle } => {
                // The arc facing `dir` if its direction lies within the arc's span, else a tip.
                let off = r - self.b;
                let (centre, along) = if dir.x >= 0.0 {
                    (-off, dir)
                } else {
                    (off, -dir)
                };
                let angle = along.y.atan2(along.x).abs();
                if angle <= half_angle {
                    centre * dir.x + r * dir.length()
                } else {
                    self.a * dir.y.abs()
                }
            }
        }
    }

    /// Where `u` of a mesh's polygon starts: the circle's vertices start at the top (as the
    /// paper's hexagons do); other sections start at a tip (`u = ¼`), so every polygon with an
    /// even number of sides has both ends of the width, and the mesh is as wide as the yarn.
    pub fn polygon_start(&self) -> f64 {
        match self.curve {
            Curve::Circle => 0.0,
            _ => 0.25,
        }
    }

    /// The section's point and outward normal at `u`, in section coordinates: one inversion of
    /// the ellipse's arc length for both.
    pub fn point_and_normal(&self, u: f64) -> (DVec2, DVec2) {
        match &self.curve {
            Curve::Ellipse { .. } => {
                let (sin, cos) = self.ellipse_theta(u.rem_euclid(1.0)).sin_cos();
                (
                    DVec2::new(self.b * cos, self.a * sin),
                    DVec2::new(cos / self.b, sin / self.a).normalize(),
                )
            }
            _ => (self.point(u), self.normal(u)),
        }
    }

    /// The offset from the axis and the unit outward normal at `u`, placed around an axis
    /// point's frame: [`offset`](Self::offset) and [`outward`](Self::outward) in one.
    pub fn placed(&self, frame: &AxisFrame, u: f64) -> (DVec3, DVec3) {
        match self.curve {
            Curve::Circle => (self.offset(frame, u), self.outward(frame, u)),
            _ => {
                let (p, n) = self.point_and_normal(u);
                let binormal = frame.binormal();
                (
                    frame.normal * p.x + binormal * p.y,
                    frame.normal * n.x + binormal * n.y,
                )
            }
        }
    }

    /// The section point at `u` placed around an axis point's frame: its offset from the axis,
    /// mm. For a circle `r · radial(u)`, exactly as the round tubes always were.
    pub fn offset(&self, frame: &AxisFrame, u: f64) -> DVec3 {
        match self.curve {
            Curve::Circle => self.a * frame.radial(u),
            _ => {
                let p = self.point(u);
                frame.normal * p.x + frame.binormal() * p.y
            }
        }
    }

    /// The unit outward normal at `u` placed around an axis point's frame.
    pub fn outward(&self, frame: &AxisFrame, u: f64) -> DVec3 {
        match self.curve {
            Curve::Circle => frame.radial(u),
            _ => {
                let n = self.normal(u);
                frame.normal * n.x + frame.binormal() * n.y
            }
        }
    }

    /// `u` of a direction or point across the axis (its component along the tangent ignored),
    /// placed around `frame`.
    pub fn u_across(&self, frame: &AxisFrame, across: DVec3) -> f64 {
        match self.curve {
            Curve::Circle => frame.u_of(across),
            _ => self.u_of(DVec2::new(
                across.dot(frame.normal),
                across.dot(frame.binormal()),
            )),
        }
    }

    /// θ of an ellipse at `u`: the inverse of the arc length, by the quarter's symmetry
    /// (`|dP/dθ|` has period π and is even about π/2) and Newton's method in a table step.
    fn ellipse_theta(&self, u: f64) -> f64 {
        let Curve::Ellipse { quarter } = &self.curve else {
            unreachable!("only ellipses have a θ");
        };
        let q_len = quarter[QUARTER_STEPS];
        let s = u * self.perimeter;
        let q = ((s / q_len) as usize).min(3);
        let within = s - q as f64 * q_len;
        let (target, mirrored) = if q % 2 == 1 {
            (q_len - within, true)
        } else {
            (within, false)
        };
        let x = self.quarter_inverse(quarter, target.clamp(0.0, q_len));
        let x = if mirrored { FRAC_PI_2 - x } else { x };
        q as f64 * FRAC_PI_2 + x
    }

    /// Arc length from θ = 0 to `theta ∈ [0, 2π)`.
    fn ellipse_arc_length(&self, quarter: &[f64], theta: f64) -> f64 {
        let q_len = quarter[QUARTER_STEPS];
        let q = ((theta / FRAC_PI_2) as usize).min(3);
        let x = (theta - q as f64 * FRAC_PI_2).clamp(0.0, FRAC_PI_2);
        let within = if q % 2 == 1 {
            q_len - self.quarter_length(quarter, FRAC_PI_2 - x)
        } else {
            self.quarter_length(quarter, x)
        };
        q as f64 * q_len + within
    }

    /// Arc length of the first quarter from 0 to `x ∈ [0, π/2]`.
    fn quarter_length(&self, quarter: &[f64], x: f64) -> f64 {
        let h = FRAC_PI_2 / QUARTER_STEPS as f64;
        let k = ((x / h) as usize).min(QUARTER_STEPS - 1);
        quarter[k] + ellipse_arc(self.a, self.b, k as f64 * h, x)
    }

    /// The `x ∈ [0, π/2]` whose first-quarter arc length is `s`.
    fn quarter_inverse(&self, quarter: &[f64], s: f64) -> f64 {
        let h = FRAC_PI_2 / QUARTER_STEPS as f64;
        let k = quarter
            .partition_point(|&q| q <= s)
            .saturating_sub(1)
            .min(QUARTER_STEPS - 1);
        let (lo, hi) = (k as f64 * h, (k + 1) as f64 * h);
        let (s0, s1) = (quarter[k], quarter[k + 1]);
        let mut x = lo + h * ((s - s0) / (s1 - s0)).clamp(0.0, 1.0);
        for _ in 0..8 {
            let f = quarter[k] + ellipse_arc(self.a, self.b, lo, x) - s;
            let step = f / ellipse_speed(self.a, self.b, x);
            x = (x - step).clamp(lo, hi);
            if step.abs() < 1e-15 {
                break;
            }
        }
        x
    }

    /// For a lens: the arc holding `u` (its centre's `h`, the angle along it, and `+1` for the
    /// upper arc or `−1` for the lower).
    fn lens_arc_of(&self, u: f64, half_angle: f64) -> (f64, f64, f64) {
        let Curve::Lens { r, .. } = self.curve else {
            unreachable!("only lenses have arcs");
        };
        let off = r - self.b;
        if !(0.25..0.75).contains(&u) {
            let centred = if u >= 0.75 { u - 1.0 } else { u };
            (-off, 4.0 * half_angle * centred, 1.0)
        } else {
            (off, 4.0 * half_angle * (u - 0.5), -1.0)
        }
    }
}

/// `|dP/dθ|` of the ellipse `(b cos θ, a sin θ)`.
fn ellipse_speed(a: f64, b: f64, theta: f64) -> f64 {
    let (sin, cos) = theta.sin_cos();
    (b * b * sin * sin + a * a * cos * cos).sqrt()
}

/// Arc length of the ellipse from `t0` to `t1`, by 5-point Gauss–Legendre.
fn ellipse_arc(a: f64, b: f64, t0: f64, t1: f64) -> f64 {
    let (mid, half) = (0.5 * (t0 + t1), 0.5 * (t1 - t0));
    GAUSS
        .iter()
        .map(|&(x, w)| w * ellipse_speed(a, b, mid + half * x))
        .sum::<f64>()
        * half
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ellipse() -> Profile {
        Profile::new(&Section::Ellipse {
            width_mm: 0.6,
            height_mm: 0.2,
        })
    }
    fn lens() -> Profile {
        Profile::new(&Section::Lens {
            width_mm: 0.6,
            height_mm: 0.2,
        })
    }

    /// The length of the curve by a fine polygon through `point(u)`.
    fn polygon_length(p: &Profile, n: usize) -> f64 {
        (0..n)
            .map(|k| {
                p.point(k as f64 / n as f64)
                    .distance(p.point((k + 1) as f64 / n as f64))
            })
            .sum()
    }

    #[test]
    fn perimeters_match_closed_forms_and_polygons() {
        let c = Profile::new(&Section::circle(0.2));
        assert_eq!(c.perimeter(), TAU * 0.2);
        // Ramanujan's second approximation is good to ~3·10⁻⁸ here (a = 3b); the exact
        // perimeter of the 3 : 1 ellipse is 13.364 893 220 555 3 × b (4a E(e), e² = 8/9).
        let e = ellipse();
        assert!((e.perimeter() - 1.336_489_322_055_53).abs() < 1e-13);
        let (a, b) = (0.3f64, 0.1f64);
        let h = ((a - b) / (a + b)).powi(2);
        let ramanujan =
            std::f64::consts::PI * (a + b) * (1.0 + 3.0 * h / (10.0 + (4.0 - 3.0 * h).sqrt()));
        assert!(
            (e.perimeter() - ramanujan).abs() < 5e-8 * ramanujan,
            "{} vs {ramanujan}",
            e.perimeter()
        );
        for p in [e, lens()] {
            let poly = polygon_length(&p, 200_000);
            assert!(
                (p.perimeter() - poly).abs() < 1e-9,
                "{}: {} vs polygon {poly}",
                p.section(),
                p.perimeter()
            );
        }
    }

    #[test]
    fn u_is_arc_length_and_round_trips() {
        for p in [ellipse(), lens(), Profile::new(&Section::circle(0.2))] {
            let n = 1000;
            for k in 0..n {
                let u = k as f64 / n as f64;
                // Equal steps of u are equal lengths of curve (each measured by a fine polygon).
                let step: f64 = (0..50)
                    .map(|j| {
                        let at = |i: f64| p.point(u + i / (50.0 * n as f64));
                        at(j as f64).distance(at(j as f64 + 1.0))
                    })
                    .sum();
                assert!(
                    (step - p.perimeter() / n as f64).abs() < 1e-6 * p.perimeter() / n as f64,
                    "{} at u {u}: step {step}",
                    p.section()
                );
                let back = p.u_of(p.point(u));
                let du = (back - u).abs().min(1.0 - (back - u).abs());
                assert!(du < 1e-12, "{} u {u} -> {back}", p.section());
            }
            // u = 0 is the top, ¼ the end of the width towards the binormal.
            let (a, b) = (p.section().half_width(), p.section().half_height());
            assert!(p.point(0.0).distance(DVec2::new(b, 0.0)) < 1e-12);
            assert!(p.point(0.25).distance(DVec2::new(0.0, a)) < 1e-12);
            assert!(p.point(0.5).distance(DVec2::new(-b, 0.0)) < 1e-12);
        }
    }

    #[test]
    fn normals_are_perpendicular_to_the_curve_and_outward() {
        for p in [ellipse(), lens()] {
            for k in 0..400 {
                let u = (k as f64 + 0.5) / 400.0;
                let e = 1e-7;
                let tangent = (p.point(u + e) - p.point(u - e)).normalize();
                let n = p.normal(u);
                assert!((n.length() - 1.0).abs() < 1e-12);
                assert!(n.dot(tangent).abs() < 1e-6, "{} at {u}", p.section());
                assert!(n.dot(p.point(u)) > 0.0);
            }
        }
    }

    #[test]
    fn support_is_the_largest_projection() {
        for p in [ellipse(), lens(), Profile::new(&Section::circle(0.2))] {
            for k in 0..64 {
                let phi = TAU * k as f64 / 64.0;
                let dir = 0.7 * DVec2::new(phi.cos(), phi.sin());
                let sampled = (0..20_000)
                    .map(|j| p.point(j as f64 / 20_000.0).dot(dir))
                    .fold(f64::NEG_INFINITY, f64::max);
                let exact = p.support(dir);
                assert!(
                    exact >= sampled - 1e-12 && exact - sampled < 1e-6,
                    "{} dir {dir}: {exact} vs {sampled}",
                    p.section()
                );
            }
        }
    }
}
