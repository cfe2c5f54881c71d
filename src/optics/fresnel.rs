//! Fresnel reflection and Snell refraction at a smooth dielectric boundary, for unpolarised
//! light.

use glam::DVec3;

/// What happens to light meeting a boundary at `cos_i` (cosine to the normal, > 0), going from
/// index `n1` into index `n2`: its reflectance and, unless totally reflected, the cosine of the
/// refracted ray.
pub fn reflectance(cos_i: f64, n1: f64, n2: f64) -> (f64, Option<f64>) {
    let cos_i = cos_i.clamp(0.0, 1.0);
    let eta = n1 / n2;
    let sin_t_sq = eta * eta * (1.0 - cos_i * cos_i);
    if sin_t_sq >= 1.0 {
        return (1.0, None);
    }
    let cos_t = (1.0 - sin_t_sq).sqrt();
    let rs = (n1 * cos_i - n2 * cos_t) / (n1 * cos_i + n2 * cos_t);
    let rp = (n2 * cos_i - n1 * cos_t) / (n2 * cos_i + n1 * cos_t);
    (0.5 * (rs * rs + rp * rp), Some(cos_t))
}

/// Refracts unit `dir` through a boundary whose unit normal `normal` points to the side `dir`
/// goes into (`dir · normal = cos_i > 0`), with `eta = n1 / n2` and the refracted cosine
/// `cos_t` from [`reflectance`].
pub fn refract(dir: DVec3, normal: DVec3, eta: f64, cos_i: f64, cos_t: f64) -> DVec3 {
    (eta * dir + (cos_t - eta * cos_i) * normal).normalize()
}

/// Mirrors unit `dir` about the plane with unit normal `normal`.
pub fn reflect(dir: DVec3, normal: DVec3) -> DVec3 {
    dir - 2.0 * dir.dot(normal) * normal
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_incidence_and_total_internal_reflection() {
        // ((n − 1) / (n + 1))² at normal incidence, either way.
        let (r, t) = reflectance(1.0, 1.0, 1.5);
        assert!((r - 0.04).abs() < 1e-12 && t == Some(1.0));
        assert!((reflectance(1.0, 1.5, 1.0).0 - 0.04).abs() < 1e-12);
        // Beyond the critical angle asin(1/1.5) ≈ 41.8° light inside is totally reflected.
        let cos_50 = 50f64.to_radians().cos();
        assert_eq!(reflectance(cos_50, 1.5, 1.0), (1.0, None));
        // Grazing incidence from outside reflects everything.
        assert!((reflectance(1e-9, 1.0, 1.5).0 - 1.0).abs() < 1e-6);
    }

    #[test]
    fn refraction_obeys_snell() {
        let theta = 30f64.to_radians();
        let dir = DVec3::new(theta.sin(), 0.0, theta.cos());
        let normal = DVec3::Z;
        let (_, cos_t) = reflectance(theta.cos(), 1.0, 1.5);
        let out = refract(dir, normal, 1.0 / 1.5, theta.cos(), cos_t.unwrap());
        assert!((out.x * 1.5 - theta.sin()).abs() < 1e-12);
        assert!((out.length() - 1.0).abs() < 1e-12 && out.z > 0.0);
    }
}
