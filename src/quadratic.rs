//! The real roots of a quadratic, computed without cancellation: every chord of a round or
//! elliptic solid (the ray backends', the weave's 2-D section tests) is the difference of two
//! such roots, and a grazing chord is the difference of two nearly equal ones.

/// The real roots `t₀ ≤ t₁` of `a t² + 2 half_b t + c` (`a > 0`), computed stably: never by
/// subtracting nearly equal numbers, which would lose half the digits of a grazing chord.
#[inline]
pub fn roots(a: f64, half_b: f64, c: f64) -> Option<(f64, f64)> {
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
