//! How L2 depends on the exit direction: a small basis of functions on the exit hemisphere,
//! fitted by projection from F's exit-direction bins.
//!
//! # The projected disk, and why Zernike
//!
//! A direction ω on the hemisphere (local frame, `z` the outward normal) maps to the point
//! `(ω_x, ω_y)` of the unit disk, and the disk's area element *is* the projected solid angle:
//! `dx dy = cos θ dω`. Functions orthogonal under `cos θ dω` are therefore polynomials
//! orthogonal on the unit disk: Zernike's. With radiance `L(ω) = Σ_k c_k Z_k(ω_x, ω_y)`:
//!
//! - `Z_0 = 1`, and every other `Z_k` integrates to zero against `cos θ dω`, so the exitance
//!   `∫ L cos θ dω = π c_0` is carried by `c_0` alone: `c_0` is the Lambertian-equivalent
//!   radiance `M / π` this crate stored before, and higher orders redistribute light over exit
//!   directions without adding or removing any;
//! - the coefficients are plain projections, `c_k = ∫ L Z_k dx dy / ∫ Z_k² dx dy`, and F is
//!   piecewise constant on its exit bins, so each is an exact finite sum over the bins with
//!   analytic bin integrals of `Z_k` (no fitting, no quadrature error);
//! - a truncation at radial order `n` is the best approximation of that order in the
//!   `cos θ`-weighted L² norm.
//!
//! [`ExitBasis::Bins`] is the other end: F's own exit bins (or coarser unions of them) stored
//! as they are, the reference the Zernike orders are measured against.
//!
//! Real Zernike functions, in the order `n = 0, 1, 2, …` and within an order `m = −n, −n + 2,
//! …, n`: `Z_n^m = R_n^|m|(ρ) cos(mφ)` for `m ≥ 0`, `R_n^|m|(ρ) sin(|m|φ)` for `m < 0`, with
//! `ρ = sin θ`, `φ` the azimuth from the frame's `x` (along the yarn) towards `y`. Their norm
//! is `∫ Z_n^m² dx dy = π / (n + 1)` for `m = 0` and `π / (2(n + 1))` otherwise.

use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};
use thiserror::Error;

/// The representation of L2's exit-direction dependence.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExitBasis {
    /// Real Zernike functions on the projected disk up to radial order `order`
    /// (`(order + 1)(order + 2) / 2` coefficients); order 0 is Lambertian.
    Zernike {
        /// Highest radial order, at most [`MAX_ORDER`].
        order: u8,
    },
    /// Piecewise constant on `theta × phi` equal cells of (θ_v, φ_v), each a union of F's
    /// exit bins: F's own resolution when the counts are F's.
    Bins {
        /// Cells in θ_v; must divide F's θ_v bins.
        theta: u8,
        /// Cells in φ_v; must divide F's φ_v bins.
        phi: u8,
    },
}

/// Why an exit basis does not fit F or is not supported.
#[derive(Debug, Error, PartialEq)]
pub enum ExitBasisError {
    /// The exit cells do not divide F's exit bins evenly.
    #[error("exit bins {theta} × {phi} do not divide F's {f_theta} × {f_phi} exit bins evenly")]
    Bins {
        /// Cells in θ_v asked for.
        theta: usize,
        /// Cells in φ_v asked for.
        phi: usize,
        /// F's θ_v bins.
        f_theta: usize,
        /// F's φ_v bins.
        f_phi: usize,
    },
    /// The Zernike order (held) is above [`MAX_ORDER`].
    #[error("Zernike order {0} is above the supported {MAX_ORDER}")]
    Order(u8),
}

/// Highest Zernike order supported (55 coefficients; far beyond F's 4 × 8 exit bins).
pub const MAX_ORDER: u8 = 9;

impl ExitBasis {
    /// Lambertian exit: one coefficient, the hemispherical mean radiance.
    pub const LAMBERTIAN: Self = ExitBasis::Zernike { order: 0 };

    /// Number of coefficients per cell and channel.
    pub fn len(&self) -> usize {
        match *self {
            ExitBasis::Zernike { order } => {
                let n = usize::from(order);
                (n + 1) * (n + 2) / 2
            }
            ExitBasis::Bins { theta, phi } => usize::from(theta) * usize::from(phi),
        }
    }

    /// Always at least one coefficient.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Short name for tables and file metadata, e.g. `zernike2`, `bins4x8`.
    pub fn name(&self) -> String {
        match *self {
            ExitBasis::Zernike { order } => format!("zernike{order}"),
            ExitBasis::Bins { theta, phi } => format!("bins{theta}x{phi}"),
        }
    }

    /// The basis of `len` coefficients that [`ExitBasis::name`] calls `name`.
    pub fn from_name(name: &str) -> Option<Self> {
        if let Some(order) = name.strip_prefix("zernike") {
            let order = order.parse().ok()?;
            return (order <= MAX_ORDER).then_some(ExitBasis::Zernike { order });
        }
        let (theta, phi) = name.strip_prefix("bins")?.split_once('x')?;
        Some(ExitBasis::Bins {
            theta: theta.parse().ok().filter(|&t| t > 0)?,
            phi: phi.parse().ok().filter(|&p| p > 0)?,
        })
    }

    /// Projection of F's exit bins onto this basis: `W[k][a · φ_bins + b]` such that the
    /// coefficients of a radiance equal to `F_ab` on F's exit bin `(a, b)` are
    /// `c_k = Σ_ab W[k][ab] F_ab`. `theta_edges`, `phi_edges` are F's exit-bin edges (radians).
    pub fn projection(
        &self,
        theta_edges: &[f64],
        phi_edges: &[f64],
    ) -> Result<Vec<Vec<f64>>, ExitBasisError> {
        let (nt, np) = (theta_edges.len() - 1, phi_edges.len() - 1);
        let bins = (0..nt).flat_map(|a| (0..np).map(move |b| (a, b)));
        match *self {
            ExitBasis::Zernike { order } => {
                if order > MAX_ORDER {
                    return Err(ExitBasisError::Order(order));
                }
                Ok(zernike_terms(order)
                    .map(|(n, m)| {
                        let norm = zernike_norm(n, m);
                        bins.clone()
                            .map(|(a, b)| {
                                zernike_bin_integral(
                                    n,
                                    m,
                                    [theta_edges[a].sin(), theta_edges[a + 1].sin()],
                                    [phi_edges[b], phi_edges[b + 1]],
                                ) / norm
                            })
                            .collect()
                    })
                    .collect())
            }
            ExitBasis::Bins { theta, phi } => {
                let (t, p) = (usize::from(theta), usize::from(phi));
                if t == 0 || p == 0 || nt % t != 0 || np % p != 0 {
                    return Err(ExitBasisError::Bins {
                        theta: t,
                        phi: p,
                        f_theta: nt,
                        f_phi: np,
                    });
                }
                let proj = |a: usize, b: usize| {
                    0.5 * (phi_edges[b + 1] - phi_edges[b])
                        * (theta_edges[a + 1].sin().powi(2) - theta_edges[a].sin().powi(2))
                };
                // A coarse cell's radiance is the projected-solid-angle mean of its F bins.
                Ok((0..t * p)
                    .map(|k| {
                        let (kt, kp) = (k / p, k % p);
                        let inside = |a: usize, b: usize| a / (nt / t) == kt && b / (np / p) == kp;
                        let total: f64 = bins
                            .clone()
                            .filter(|&(a, b)| inside(a, b))
                            .map(|(a, b)| proj(a, b))
                            .sum();
                        bins.clone()
                            .map(|(a, b)| {
                                if inside(a, b) {
                                    proj(a, b) / total
                                } else {
                                    0.0
                                }
                            })
                            .collect()
                    })
                    .collect())
            }
        }
    }

    /// The basis functions' values at unit exit direction `omega` (local frame), into `out`
    /// (`len()` values). Directions below the surface (`ω_z < 0`, possible with shading
    /// normals) are taken at the horizon.
    pub fn evaluate(&self, omega: [f64; 3], out: &mut [f64]) {
        debug_assert_eq!(out.len(), self.len());
        let (x, y) = (omega[0], omega[1]);
        let rho = x.hypot(y).min(1.0);
        let phi = y.atan2(x);
        match *self {
            ExitBasis::Zernike { order } => {
                for (k, (n, m)) in zernike_terms(order).enumerate() {
                    out[k] = zernike(n, m, rho, phi);
                }
            }
            ExitBasis::Bins { theta, phi: nphi } => {
                out.fill(0.0);
                let theta_v = rho.asin();
                let (t, p) = (usize::from(theta), usize::from(nphi));
                let a = ((theta_v / (0.5 * PI) * t as f64) as usize).min(t - 1);
                let b = ((phi.rem_euclid(TAU) / TAU * p as f64) as usize).min(p - 1);
                out[a * p + b] = 1.0;
            }
        }
    }

    /// For Zernike bases, the bound `b_k` with `|c_k| ≤ b_k c_0` for every non-negative
    /// radiance: `c_k = ∫ L Z_k dx dy / ‖Z_k‖²`, `|Z_k| ≤ 1` on the disk and
    /// `∫ L dx dy = π c_0`, so `b_k = π / ‖Z_k‖²` (`n + 1` for `m = 0`, `2(n + 1)` else;
    /// `b_0 = 1`). Lets a file store `c_k / c_0` in a fixed range. `None` for bins, which
    /// have no distinguished first coefficient.
    pub fn ratio_bounds(&self) -> Option<Vec<f64>> {
        match *self {
            ExitBasis::Zernike { order } => Some(
                zernike_terms(order)
                    .map(|(n, m)| PI / zernike_norm(n, m))
                    .collect(),
            ),
            ExitBasis::Bins { .. } => None,
        }
    }

    /// How a lobe's coefficients change when it is mirrored across its frame's x–z plane
    /// (`φ → −φ`, the mirror image of an exit on a flattened yarn's other side): coefficient `k`
    /// of the mirrored lobe is `sign · c[source]`, as `(source, sign)` per `k`. A Zernike
    /// function's `cos mφ` is even and its `sin |m|φ` odd; bin `(a, b)` becomes `(a, φ − 1 − b)`.
    pub fn mirror(&self) -> Vec<(usize, f32)> {
        match *self {
            ExitBasis::Zernike { order } => zernike_terms(order)
                .enumerate()
                .map(|(k, (_, m))| (k, if m < 0 { -1.0 } else { 1.0 }))
                .collect(),
            ExitBasis::Bins { theta, phi } => {
                let (t, p) = (usize::from(theta), usize::from(phi));
                (0..t * p)
                    .map(|k| ((k / p) * p + (p - 1 - k % p), 1.0))
                    .collect()
            }
        }
    }

    /// `∫ B_k cos θ dω` over the hemisphere for each basis function: the exitance `π c_0` per
    /// unit coefficient (π for `k = 0` and 0 else for Zernike; each bin's projected solid angle
    /// for bins).
    pub fn hemispherical_integrals(&self) -> Vec<f64> {
        match *self {
            ExitBasis::Zernike { .. } => (0..self.len())
                .map(|k| if k == 0 { PI } else { 0.0 })
                .collect(),
            ExitBasis::Bins { theta, phi } => {
                let (t, p) = (usize::from(theta), usize::from(phi));
                (0..t * p)
                    .map(|k| {
                        let (a, _) = (k / p, k % p);
                        let s = |i: usize| (0.5 * PI * i as f64 / t as f64).sin().powi(2);
                        0.5 * (TAU / p as f64) * (s(a + 1) - s(a))
                    })
                    .collect()
            }
        }
    }
}

/// `∫ Z_n^m² dx dy` over the unit disk: `∫ R_n^m² ρ dρ = 1 / (2(n + 1))` times
/// `∫ cos²(mφ) dφ` = 2π for `m = 0`, π otherwise.
fn zernike_norm(n: u32, m: i32) -> f64 {
    let angular = if m == 0 { TAU } else { PI };
    angular / (2.0 * (f64::from(n) + 1.0))
}

/// `(n, m)` of the real Zernike functions up to radial order `order`, in storage order.
fn zernike_terms(order: u8) -> impl Iterator<Item = (u32, i32)> + Clone {
    (0..=u32::from(order)).flat_map(|n| (0..=n).map(move |j| (n, 2 * j as i32 - n as i32)))
}

/// Coefficients of `R_n^m(ρ) = Σ_s a_s ρ^(n − 2s)`, as `(power, a_s)`.
fn radial_terms(n: u32, m: u32) -> impl Iterator<Item = (u32, f64)> {
    let fact = |k: u32| (1..=k).map(f64::from).product::<f64>();
    (0..=(n - m) / 2).map(move |s| {
        let sign = if s % 2 == 0 { 1.0 } else { -1.0 };
        let a = sign * fact(n - s) / (fact(s) * fact((n + m) / 2 - s) * fact((n - m) / 2 - s));
        (n - 2 * s, a)
    })
}

fn zernike(n: u32, m: i32, rho: f64, phi: f64) -> f64 {
    let radial: f64 = radial_terms(n, m.unsigned_abs())
        .map(|(p, a)| a * rho.powi(p as i32))
        .sum();
    let angular = if m >= 0 {
        (f64::from(m) * phi).cos()
    } else {
        (f64::from(-m) * phi).sin()
    };
    radial * angular
}

/// `∫ Z_n^m dx dy` over the annular sector `ρ ∈ rho`, `φ ∈ phi`: exact, `dx dy = ρ dρ dφ`.
fn zernike_bin_integral(n: u32, m: i32, rho: [f64; 2], phi: [f64; 2]) -> f64 {
    let radial: f64 = radial_terms(n, m.unsigned_abs())
        .map(|(p, a)| {
            let e = p as i32 + 2;
            a * (rho[1].powi(e) - rho[0].powi(e)) / f64::from(e)
        })
        .sum();
    let k = f64::from(m.unsigned_abs());
    let angular = match m.cmp(&0) {
        std::cmp::Ordering::Equal => phi[1] - phi[0],
        std::cmp::Ordering::Greater => ((k * phi[1]).sin() - (k * phi[0]).sin()) / k,
        std::cmp::Ordering::Less => -((k * phi[1]).cos() - (k * phi[0]).cos()) / k,
    };
    radial * angular
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f_edges() -> (Vec<f64>, Vec<f64>) {
        let t = (0..=4).map(|i| 0.5 * PI * i as f64 / 4.0).collect();
        let p = (0..=8).map(|i| TAU * i as f64 / 8.0).collect();
        (t, p)
    }

    /// Midpoint quadrature of `f(ρ, φ) ρ dρ dφ` over the disk.
    fn disk_integral(f: impl Fn(f64, f64) -> f64) -> f64 {
        let (nr, np) = (400, 400);
        let mut s = 0.0;
        for i in 0..nr {
            let rho = (i as f64 + 0.5) / nr as f64;
            for j in 0..np {
                let phi = TAU * (j as f64 + 0.5) / np as f64;
                s += f(rho, phi) * rho;
            }
        }
        s / nr as f64 * TAU / np as f64
    }

    #[test]
    fn a_mirrored_lobe_is_the_lobe_at_mirrored_directions() {
        for basis in [
            ExitBasis::Zernike { order: 4 },
            ExitBasis::Bins { theta: 4, phi: 8 },
        ] {
            let n = basis.len();
            let c: Vec<f64> = (0..n).map(|k| ((k * 7 + 3) % 11) as f64 - 5.0).collect();
            let mirror = basis.mirror();
            let (mut at, mut at_mirrored) = (vec![0.0; n], vec![0.0; n]);
            for (x, y) in [(0.3, 0.41), (-0.52, 0.13), (0.07, -0.66), (-0.2, -0.3)] {
                let z = (1.0f64 - x * x - y * y).sqrt();
                basis.evaluate([x, -y, z], &mut at_mirrored);
                basis.evaluate([x, y, z], &mut at);
                let lobe: f64 = c.iter().zip(&at_mirrored).map(|(c, b)| c * b).sum();
                let mirrored: f64 = mirror
                    .iter()
                    .zip(&at)
                    .map(|(&(source, sign), b)| f64::from(sign) * c[source] * b)
                    .sum();
                assert!(
                    (lobe - mirrored).abs() < 1e-12,
                    "{basis:?}: {lobe} vs {mirrored}"
                );
            }
        }
    }

    #[test]
    fn zernike_functions_are_orthogonal_with_their_norms() {
        let terms: Vec<_> = zernike_terms(3).collect();
        assert_eq!(terms.len(), ExitBasis::Zernike { order: 3 }.len());
        for &(n1, m1) in &terms {
            for &(n2, m2) in &terms {
                let ip = disk_integral(|r, p| zernike(n1, m1, r, p) * zernike(n2, m2, r, p));
                let expected = if (n1, m1) == (n2, m2) {
                    zernike_norm(n1, m1)
                } else {
                    0.0
                };
                assert!(
                    (ip - expected).abs() < 1e-3,
                    "({n1},{m1})·({n2},{m2}) = {ip}"
                );
            }
        }
    }

    #[test]
    fn bin_integrals_are_exact() {
        for (n, m) in zernike_terms(4) {
            let (rho, phi) = ([0.3, 0.8], [0.4, 1.9]);
            let exact = zernike_bin_integral(n, m, rho, phi);
            let steps = 2000;
            let mut s = 0.0;
            for i in 0..steps {
                let r = rho[0] + (rho[1] - rho[0]) * (i as f64 + 0.5) / steps as f64;
                for j in 0..200 {
                    let p = phi[0] + (phi[1] - phi[0]) * (j as f64 + 0.5) / 200.0;
                    s += zernike(n, m, r, p) * r;
                }
            }
            s *= (rho[1] - rho[0]) / steps as f64 * (phi[1] - phi[0]) / 200.0;
            assert!((s - exact).abs() < 1e-6, "({n},{m}): {s} vs {exact}");
        }
    }

    /// The coefficient of `Z_0` is the Lambertian-equivalent radiance `Σ F · proj / π`, and a
    /// constant radiance projects onto `Z_0` alone.
    #[test]
    fn order_zero_is_the_lambertian_value_and_a_constant_has_no_lobes() {
        let (t, p) = f_edges();
        let w = ExitBasis::Zernike { order: 3 }.projection(&t, &p).unwrap();
        let bins: Vec<(usize, usize)> = (0..4).flat_map(|a| (0..8).map(move |b| (a, b))).collect();
        let proj = |a: usize, b: usize| {
            0.5 * (p[b + 1] - p[b]) * (t[a + 1].sin().powi(2) - t[a].sin().powi(2))
        };
        for (ab, &(a, b)) in bins.iter().enumerate() {
            assert!((w[0][ab] - proj(a, b) / PI).abs() < 1e-14);
        }
        for row in &w[1..] {
            assert!(row.iter().sum::<f64>().abs() < 1e-12);
        }
    }

    /// F's own bins reproduce a bin-wise radiance exactly, and coarse bins take the
    /// projected-solid-angle mean; both keep the exitance.
    #[test]
    fn bins_reproduce_and_coarsen_keeping_the_exitance() {
        let (t, p) = f_edges();
        let radiance: Vec<f64> = (0..32).map(|k| 1.0 + (k * 7 % 11) as f64).collect();
        let proj: Vec<f64> = (0..32)
            .map(|k| {
                let (a, b) = (k / 8, k % 8);
                0.5 * (p[b + 1] - p[b]) * (t[a + 1].sin().powi(2) - t[a].sin().powi(2))
            })
            .collect();
        let exitance: f64 = radiance.iter().zip(&proj).map(|(l, w)| l * w).sum();
        for basis in [
            ExitBasis::Bins { theta: 4, phi: 8 },
            ExitBasis::Bins { theta: 2, phi: 4 },
            ExitBasis::Zernike { order: 2 },
        ] {
            let w = basis.projection(&t, &p).unwrap();
            let c: Vec<f64> = w
                .iter()
                .map(|row| row.iter().zip(&radiance).map(|(w, l)| w * l).sum())
                .collect();
            let kept: f64 = c
                .iter()
                .zip(basis.hemispherical_integrals())
                .map(|(c, i)| c * i)
                .sum();
            assert!((kept - exitance).abs() < 1e-12 * exitance, "{basis:?}");
            if basis == (ExitBasis::Bins { theta: 4, phi: 8 }) {
                assert!(c.iter().zip(&radiance).all(|(a, b)| (a - b).abs() < 1e-12));
            }
        }
        assert!(
            ExitBasis::Bins { theta: 3, phi: 8 }
                .projection(&t, &p)
                .is_err()
        );
    }

    #[test]
    fn evaluation_matches_the_basis_and_names_round_trip() {
        let basis = ExitBasis::Zernike { order: 2 };
        let mut v = vec![0.0; basis.len()];
        let (x, y) = (0.3, -0.5);
        basis.evaluate([x, y, (1.0f64 - x * x - y * y).sqrt()], &mut v);
        // Z_0 = 1, Z_1^-1 = y, Z_1^1 = x, Z_2^-2 = 2xy, Z_2^0 = 2ρ² − 1, Z_2^2 = x² − y².
        let expected = [
            1.0,
            y,
            x,
            2.0 * x * y,
            2.0 * (x * x + y * y) - 1.0,
            x * x - y * y,
        ];
        for (a, b) in v.iter().zip(expected) {
            assert!((a - b).abs() < 1e-12, "{v:?}");
        }
        for b in [basis, ExitBasis::Bins { theta: 2, phi: 4 }] {
            assert_eq!(ExitBasis::from_name(&b.name()), Some(b));
        }
        assert_eq!(ExitBasis::from_name("zernike99"), None);
    }
}
