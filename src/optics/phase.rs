//! Phase functions: isotropic (the paper's) and Henyey–Greenstein, sampled exactly by
//! inverting their cumulative distributions.

use glam::DVec3;
use rand::Rng;

/// How a photon's direction changes at a scattering event.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Phase {
    /// Every direction equally likely (g = 0).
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
                // Multiplying by 1/(2g), which the compiler hoists out of the walk's loop, saves
                // one of the two divisions per event.
                ((1.0 + g * g - s * s) * (0.5 / g)).clamp(-1.0, 1.0)
            }
        }
    }

    /// Probability density per steradian of scattering by an angle whose cosine is `cos`
    /// (between the directions of travel before and after); it integrates to 1 over the sphere.
    /// Next-event estimation weighs a connection to a light by it.
    pub fn density(&self, cos: f64) -> f64 {
        const INV_4PI: f64 = 0.25 * std::f64::consts::FRAC_1_PI;
        match *self {
            Phase::Isotropic => INV_4PI,
            Phase::HenyeyGreenstein(g) => {
                let denom = (1.0 + g * g - 2.0 * g * cos.clamp(-1.0, 1.0)).max(f64::MIN_POSITIVE);
                INV_4PI * (1.0 - g * g) / (denom * denom.sqrt())
            }
        }
    }

    /// New unit direction after scattering a photon travelling along unit `dir`.
    #[inline(always)]
    pub fn sample(&self, dir: DVec3, rng: &mut impl Rng) -> DVec3 {
        match *self {
            // Marsaglia (1972): a point uniform in the unit disk maps to a point uniform on the
            // sphere with one square root and no trigonometry; the direction does not depend on
            // `dir`, so no basis is built either.
            Phase::Isotropic => {
                let (x, y, s) = disk_point(rng);
                let k = 2.0 * (1.0 - s).sqrt();
                DVec3::new(x * k, y * k, 1.0 - 2.0 * s)
            }
            Phase::HenyeyGreenstein(_) => {
                let cos_t = self.sample_cos(rng.random());
                let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
                // A uniform point (x, y) of the unit disk has a uniform angle φ, with
                // cos φ = (x² − y²)/s and sin φ = 2xy/s: no trigonometry, and sin θ / s
                // folds both divisions into one.
                let (x, y, s) = disk_point(rng);
                let k = sin_t / s;
                let (a, b) = dir.any_orthonormal_pair();
                // (a, b, dir) is orthonormal, so this is unit to rounding; no normalisation,
                // whose square root and division cost a fifth of an event.
                a * (k * (x * x - y * y)) + b * (k * 2.0 * x * y) + dir * cos_t
            }
        }
    }
}

/// A uniform point `(x, y)` of the unit disk (by rejection from the square) and `s = x² + y²`,
/// away from the centre so that its angle is defined. Both coordinates come from one 64-bit
/// draw, 32 bits each: a direction resolved to 2⁻³¹ needs no more, and it halves the random
/// numbers of the most frequent draw of the walk.
#[inline(always)]
pub(crate) fn disk_point(rng: &mut impl Rng) -> (f64, f64, f64) {
    const SCALE: f64 = 1.0 / (1u64 << 31) as f64;
    loop {
        let bits = rng.next_u64();
        let x = (bits >> 32) as f64 * SCALE - 1.0;
        let y = (bits & 0xffff_ffff) as f64 * SCALE - 1.0;
        let s = x * x + y * y;
        if s < 1.0 && s > 1e-300 {
            return (x, y, s);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_pcg::Pcg64Mcg;

    /// The density integrates to 1 over the sphere and its mean cosine is g (midpoint rule in
    /// cos θ, fine enough that the rule's error is far below the tolerance), and it agrees with
    /// the sampler: the fraction of samples with cos θ > ½ matches the density's integral there.
    #[test]
    fn density_is_normalised_and_matches_sampling() {
        let mut rng = Pcg64Mcg::seed_from_u64(11);
        for g in [0.0, 0.3, -0.5, 0.9] {
            let phase = Phase::from_g(g);
            let n = 200_000;
            let (mut total, mut mean, mut forward) = (0.0, 0.0, 0.0);
            for i in 0..n {
                let c = -1.0 + 2.0 * (i as f64 + 0.5) / n as f64;
                // dω = 2π d(cos θ).
                let w = phase.density(c) * std::f64::consts::TAU * 2.0 / n as f64;
                total += w;
                mean += w * c;
                if c > 0.5 {
                    forward += w;
                }
            }
            assert!((total - 1.0).abs() < 1e-4, "g = {g}: ∫p = {total}");
            assert!((mean - g).abs() < 1e-3, "g = {g}: mean cosine {mean}");
            let dir = DVec3::Z;
            let m = 100_000;
            let hits = (0..m)
                .filter(|_| phase.sample(dir, &mut rng).z > 0.5)
                .count() as f64
                / m as f64;
            let se = (forward * (1.0 - forward) / m as f64).sqrt();
            assert!(
                (hits - forward).abs() < 4.0 * se,
                "g = {g}: sampled {hits}, density {forward} ± {se}"
            );
        }
    }

    /// The mean scattering cosine of HG is g; of isotropic, 0 — checked within 4 standard errors;
    /// and the azimuth about `dir` is uniform (its mean cosine and sine vanish).
    #[test]
    fn mean_cosine_is_g() {
        let mut rng = Pcg64Mcg::seed_from_u64(7);
        let n = 200_000;
        for g in [0.0, 0.3, 0.75, -0.5, 0.95] {
            let phase = Phase::from_g(g);
            let dir = DVec3::new(0.3, -0.4, 0.5).normalize();
            let (a, b) = dir.any_orthonormal_pair();
            let (mut sum, mut sum_sq, mut azimuth) = (0.0, 0.0, [0.0f64; 2]);
            for _ in 0..n {
                let d = phase.sample(dir, &mut rng);
                assert!((d.length() - 1.0).abs() < 1e-12);
                let c = d.dot(dir);
                sum += c;
                sum_sq += c * c;
                azimuth[0] += d.dot(a);
                azimuth[1] += d.dot(b);
            }
            // Each of d·a, d·b has variance ≤ ½: 4 standard errors is 4 √(½ / n).
            for m in azimuth {
                assert!(
                    (m / n as f64).abs() < 4.0 * (0.5 / n as f64).sqrt(),
                    "g = {g}: {m}"
                );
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
