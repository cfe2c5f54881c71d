//! Phase functions: isotropic (the paper's) and Henyey–Greenstein, sampled exactly by
//! inverting their cumulative distributions.

use glam::DVec3;
use std::f64::consts::TAU;

/// How a photon's direction changes at a scattering event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    Isotropic,
    /// Henyey–Greenstein with asymmetry g, −1 < g < 1, g ≠ 0.
    HenyeyGreenstein(f64),
}

impl Phase {
    /// Isotropic for |g| below 1e-6 (where the HG inversion loses precision and differs from
    /// isotropic by less than that in mean cosine), Henyey–Greenstein otherwise.
    pub fn from_g(g: f64) -> Self {
        if g.abs() < 1e-6 {
            Phase::Isotropic
        } else {
            Phase::HenyeyGreenstein(g)
        }
    }

    /// Cosine of the scattering angle from a uniform `xi` in [0, 1).
    pub fn sample_cos(&self, xi: f64) -> f64 {
        match *self {
            Phase::Isotropic => 1.0 - 2.0 * xi,
            Phase::HenyeyGreenstein(g) => {
                let s = (1.0 - g * g) / (1.0 - g + 2.0 * g * xi);
                ((1.0 + g * g - s * s) / (2.0 * g)).clamp(-1.0, 1.0)
            }
        }
    }

    /// New unit direction after scattering a photon travelling along unit `dir`, from two
    /// uniforms in [0, 1).
    pub fn sample(&self, dir: DVec3, xi_cos: f64, xi_phi: f64) -> DVec3 {
        let cos_t = self.sample_cos(xi_cos);
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        let (sin_p, cos_p) = (TAU * xi_phi).sin_cos();
        match self {
            // The isotropic direction does not depend on `dir`: skip building a basis.
            Phase::Isotropic => DVec3::new(sin_t * cos_p, sin_t * sin_p, cos_t),
            Phase::HenyeyGreenstein(_) => {
                let (a, b) = dir.any_orthonormal_pair();
                (a * (sin_t * cos_p) + b * (sin_t * sin_p) + dir * cos_t).normalize()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_pcg::Pcg64Mcg;

    /// The mean scattering cosine of HG is g; of isotropic, 0 — checked within 4 standard errors.
    #[test]
    fn mean_cosine_is_g() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let n = 200_000;
        for g in [0.0, 0.3, 0.75, -0.5, 0.95] {
            let phase = Phase::from_g(g);
            let dir = DVec3::new(0.3, -0.4, 0.5).normalize();
            let (mut sum, mut sum_sq) = (0.0, 0.0);
            for _ in 0..n {
                let d = phase.sample(dir, rng.random(), rng.random());
                assert!((d.length() - 1.0).abs() < 1e-12);
                let c = d.dot(dir);
                sum += c;
                sum_sq += c * c;
            }
            let mean = sum / n as f64;
            let se = ((sum_sq / n as f64 - mean * mean) / (n - 1) as f64).sqrt();
            assert!(
                (mean - g).abs() < 4.0 * se,
                "g = {g}: mean cosine {mean} ± {se}"
            );
        }
    }
}
