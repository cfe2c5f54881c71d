//! The intervals of a line inside the convex quadrics the solids are made of (infinite
//! cylinder, ball), from roots computed without cancellation: a grazing chord is a difference
//! of two nearly equal roots, and must keep its digits.

use crate::quadratic::roots as quadratic_roots;
use glam::DVec3;

/// The interval of `t` in which `origin + t dir` lies inside the infinite cylinder of `radius`
/// around the line through `point` along unit `axis`; `(−∞, ∞)` for a line parallel to the
/// axis inside it. `dir` need not be unit length.
#[inline]
pub(super) fn infinite_cylinder_interval(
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

/// The interval of `t` in which `origin + t dir` lies inside the infinite elliptic cylinder
/// around the line through `point` whose section has semi-axis `b` along unit `e_h` and `a`
/// along unit `e_w` (both across the axis); `(−∞, ∞)` for a line parallel to the axis inside
/// it. The ellipse is the unit circle in `(h / b, w / a)`, so this is the round cylinder's
/// quadratic in those coordinates, with the same stable roots.
#[inline]
pub(super) fn elliptic_cylinder_interval(
    point: DVec3,
    (e_h, b): (DVec3, f64),
    (e_w, a): (DVec3, f64),
    origin: DVec3,
    dir: DVec3,
) -> Option<(f64, f64)> {
    let w = origin - point;
    let (wh, ww) = (w.dot(e_h) / b, w.dot(e_w) / a);
    let (dh, dw) = (dir.dot(e_h) / b, dir.dot(e_w) / a);
    let quad = dh * dh + dw * dw;
    let c = wh * wh + ww * ww - 1.0;
    let scale = dir.length_squared() / (a.min(b) * a.min(b));
    if quad <= 1e-18 * scale {
        return (c <= 0.0).then_some((f64::NEG_INFINITY, f64::INFINITY));
    }
    quadratic_roots(quad, wh * dh + ww * dw, c)
}

/// The interval of `t` in which `origin + t dir` lies inside the ball (`centre`, `radius`).
#[inline]
pub(super) fn ball_interval(
    centre: DVec3,
    radius: f64,
    origin: DVec3,
    dir: DVec3,
) -> Option<(f64, f64)> {
    let w = origin - centre;
    quadratic_roots(
        dir.length_squared(),
        w.dot(dir),
        w.length_squared() - radius * radius,
    )
}
