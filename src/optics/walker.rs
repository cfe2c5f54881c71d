//! The photon random walk and its tallies.
//!
//! One walk serves all three colour channels: with the same extinction τ the path geometry does
//! not depend on the albedo, so a photon carries a weight α_c^k per channel after k scattering
//! events, and the fraction (1 − α_c) of its weight is tallied as absorbed at every event. This
//! is exact (no Russian roulette), so exits + absorbed = 1 holds photon by photon; a photon is
//! stopped only once every channel's weight is below [`WEIGHT_CUTOFF`], and that remainder is
//! tallied as absorbed too.
//!
//! Determinism: photons are split into chunks of [`CHUNK_PHOTONS`], each with its own random
//! stream seeded from (seed, stream index); chunk tallies are summed in chunk order, so a result
//! is bit-identical for any number of threads.

use super::fresnel;
use super::medium::Medium;
use super::phase::Phase;
use super::shape::{Entry, Shape, Side};
use glam::DVec3;
use rand::Rng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use serde::Serialize;
use std::f64::consts::{FRAC_PI_2, TAU};
use thiserror::Error;

/// Photons per random stream.
pub const CHUNK_PHOTONS: u64 = 1 << 13;

/// A photon whose weight in every channel has fallen below this is stopped (its weight counted
/// as absorbed): it changes any tally by less than this.
pub const WEIGHT_CUTOFF: f64 = 1e-10;

/// Where photons come from, as outward directions ω (toward the light) in the entry frame;
/// a photon travels along −ω.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Launch {
    /// One direction, unit, with ω_z > 0.
    Direction(DVec3),
    /// Cosine-weighted (constant radiance) over a cell of the hemisphere: sin²θ ∈ `sin_sq_theta`,
    /// φ ∈ `phi` (radians). Built by [`Launch::cosine_cell`]; the whole hemisphere is
    /// [`Launch::lambertian`].
    CosineCell {
        /// Range of sin²θ of the cell, θ from the normal.
        sin_sq_theta: [f64; 2],
        /// Range of φ of the cell, radians.
        phi: [f64; 2],
    },
}

/// Why a launch was refused.
#[derive(Debug, Error, PartialEq)]
pub enum LaunchError {
    /// The incident polar angle (held, degrees) is outside [0°, 90°).
    #[error("incident polar angle must lie in [0°, 90°) from the normal, got {0}°")]
    Theta(f64),
    /// The incident azimuth (held, degrees) is not finite.
    #[error("incident azimuth must be a finite angle, got {0}°")]
    Phi(f64),
}

impl Launch {
    /// From polar angle θ (from the outward normal) and azimuth φ (from x toward y), degrees.
    pub fn from_degrees(theta_deg: f64, phi_deg: f64) -> Result<Self, LaunchError> {
        if !(0.0..90.0).contains(&theta_deg) {
            return Err(LaunchError::Theta(theta_deg));
        }
        if !phi_deg.is_finite() {
            return Err(LaunchError::Phi(phi_deg));
        }
        let (t, p) = (theta_deg.to_radians(), phi_deg.to_radians());
        Ok(Launch::Direction(direction(t, p)))
    }

    /// Lambertian incidence over the whole hemisphere.
    pub fn lambertian() -> Self {
        Self::cosine_cell([0.0, FRAC_PI_2], [0.0, TAU])
    }

    /// Cosine-weighted incidence over θ ∈ [θ0, θ1], φ ∈ [φ0, φ1], radians.
    pub fn cosine_cell(theta: [f64; 2], phi: [f64; 2]) -> Self {
        Launch::CosineCell {
            sin_sq_theta: theta.map(|t| t.sin().powi(2)),
            phi,
        }
    }

    /// One outward direction ω from this launch.
    pub fn sample(&self, rng: &mut impl Rng) -> DVec3 {
        match *self {
            Launch::Direction(d) => d,
            Launch::CosineCell { sin_sq_theta, phi }
                if sin_sq_theta == [0.0, 1.0] && phi == [0.0, TAU] =>
            {
                // The whole hemisphere (Malley): a uniform point of the unit disk lifted onto
                // the hemisphere is cosine-distributed, without trigonometry.
                let (x, y, s) = crate::optics::phase::disk_point(rng);
                DVec3::new(x, y, (1.0 - s).max(0.0).sqrt())
            }
            Launch::CosineCell {
                sin_sq_theta: [s0, s1],
                phi,
            } => {
                // cos θ dω = ½ d(sin²θ) dφ: sin²θ uniform gives the cosine weighting exactly.
                let sin_sq = s0 + (s1 - s0) * rng.random::<f64>();
                let p = phi[0] + (phi[1] - phi[0]) * rng.random::<f64>();
                let (sin_p, cos_p) = p.sin_cos();
                let sin_t = sin_sq.sqrt();
                DVec3::new(sin_t * cos_p, sin_t * sin_p, (1.0 - sin_sq).max(0.0).sqrt())
            }
        }
    }
}

/// Unit direction from polar angle θ (from z) and azimuth φ (from x toward y), radians.
pub fn direction(theta: f64, phi: f64) -> DVec3 {
    let (st, ct) = theta.sin_cos();
    let (sp, cp) = phi.sin_cos();
    DVec3::new(st * cp, st * sp, ct)
}

/// A photon leaving the medium.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Exit {
    /// Which face the photon leaves by.
    pub side: Side,
    /// Exit point relative to the entry point (see [`Shape`]'s module docs for the units).
    pub delta: [f64; 2],
    /// Outward direction in the exit point's local frame (z > 0).
    pub dir_local: DVec3,
    /// Weight per RGB channel: albedo^k times any entry Fresnel transmittance.
    pub weight: [f64; 3],
    /// Scattering events before leaving.
    pub events: u32,
}

/// What one photon did apart from its exit, per channel; all are expectations of the analog
/// photon (one absorbed with probability 1 − α at each event), so their means are unbiased.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PhotonFate {
    /// Fraction reflected specularly at the entry point (refractive boundary only).
    pub specular: f64,
    /// Fraction absorbed inside the medium, per RGB channel.
    pub absorbed: [f64; 3],
    /// Path length inside the medium, mm.
    pub path_mm: [f64; 3],
    /// Scattering events weighted by the photon's surviving weight, per RGB channel (Σ α^j over its
    /// events).
    pub scattering_events: [f64; 3],
    /// Scattering events of the simulated path (cost, not physics).
    pub simulated_events: u32,
}

/// A medium in a shape, ready to walk photons.
#[derive(Clone, Debug)]
pub struct Walker {
    shape: Shape,
    medium: Medium,
    phase: Phase,
    /// `α / (1 − α)` per channel, `None` within 10⁻⁶ of α = 1 (where the difference
    /// `1 − α^k` loses precision and [`weighted_events`] is used).
    event_ratio: [Option<f64>; 3],
}

impl Walker {
    /// A walker of photons through `medium` filling `shape`.
    pub fn new(shape: Shape, medium: Medium) -> Self {
        let event_ratio = medium
            .albedo()
            .map(|a| (a < 1.0 - 1e-6).then(|| a / (1.0 - a)));
        Self {
            shape,
            medium,
            phase: Phase::from_g(medium.g()),
            event_ratio,
        }
    }

    /// The shape the photons walk in.
    pub fn shape(&self) -> &Shape {
        &self.shape
    }

    /// The medium the photons walk in.
    pub fn medium(&self) -> Medium {
        self.medium
    }

    /// Walks one photon entering at the shape's [`entry_point`](Shape::entry_point) along
    /// −`omega` (unit, entry frame, ω_z > 0); calls `on_exit` if it leaves.
    pub fn walk(&self, omega: DVec3, rng: &mut impl Rng, on_exit: impl FnMut(&Exit)) -> PhotonFate {
        self.walk_from(&self.shape.entry_at(0.0), omega, rng, on_exit)
    }

    /// Walks one photon entering at `entry` along −`omega` (unit, in the entry's frame,
    /// ω_z > 0); calls `on_exit` if it leaves, with Δu measured from the entry's `u`.
    pub fn walk_from(
        &self,
        entry: &Entry,
        omega: DVec3,
        rng: &mut impl Rng,
        mut on_exit: impl FnMut(&Exit),
    ) -> PhotonFate {
        let mut fate = PhotonFate::default();
        let mut weight = [1.0; 3];
        let mut dir = -entry.to_world(omega);
        if let Some(n) = self.medium.ior() {
            // Split the weight at entry instead of choosing: the specular part is exact.
            let (r, cos_t) = fresnel::reflectance(omega.z, 1.0, n);
            fate.specular = r;
            match cos_t {
                Some(cos_t) => {
                    dir = fresnel::refract(dir, -entry.normal(), 1.0 / n, omega.z, cos_t)
                }
                None => return fate,
            }
            weight = [1.0 - r; 3];
        }
        // Mean free path: multiplying by it is a cycle, dividing by τ a dozen, on every event.
        let tau = self.medium.tau_per_mm();
        let mean_free_path = 1.0 / tau;
        let albedo = self.medium.albedo();
        // Weights fall as α^k, so the most albedo's channel is the last to reach the cutoff:
        // one comparison per event instead of three.
        let brightest = (0..3)
            .max_by(|&a, &b| albedo[a].total_cmp(&albedo[b]))
            .expect("three channels");
        let entered = weight;
        let mut pos = entry.point;
        let mut events = 0u32;
        // Only the weights and the weighted path length change per event; what was absorbed and
        // how many events each channel saw follow from the event count in closed form below
        // (fewer live values in the loop, so fewer register spills).
        let mut exited = true;
        loop {
            let free_path = if tau > 0.0 {
                -(1.0 - rng.random::<f64>()).ln() * mean_free_path
            } else {
                f64::INFINITY
            };
            let next = pos + dir * free_path;
            // Convexity: if the collision point is inside, so is the segment to it.
            if free_path.is_finite() && self.shape.contains(next) {
                for c in 0..3 {
                    fate.path_mm[c] += weight[c] * free_path;
                    weight[c] *= albedo[c];
                }
                pos = next;
                events += 1;
                if weight[brightest] < WEIGHT_CUTOFF {
                    exited = false;
                    break;
                }
                dir = self.phase.sample(dir, rng);
                continue;
            }
            let t = self.shape.distance_to_exit(pos, dir);
            add_scaled(&mut fate.path_mm, &weight, t);
            pos += dir * t;
            let surface = self.shape.surface_point(pos);
            if let Some(n) = self.medium.ior() {
                let cos_i = dir.dot(surface.normal);
                match fresnel::reflectance(cos_i, n, 1.0) {
                    (r, Some(cos_t)) if rng.random::<f64>() >= r => {
                        dir = fresnel::refract(dir, surface.normal, n, cos_i, cos_t);
                    }
                    _ => {
                        dir = fresnel::reflect(dir, surface.normal);
                        continue;
                    }
                }
            }
            let mut delta = surface.delta;
            if entry.u != 0.0 {
                // Δu from the entry, folded into [−½, ½) (the surface's is from u = 0).
                delta[0] -= entry.u;
                if delta[0] < -0.5 {
                    delta[0] += 1.0;
                } else if delta[0] >= 0.5 {
                    delta[0] -= 1.0;
                }
            }
            on_exit(&Exit {
                side: surface.side,
                delta,
                dir_local: surface.to_local(dir),
                weight,
                events,
            });
            break;
        }
        for c in 0..3 {
            // A photon stopped at the cutoff has all its remaining weight counted as absorbed.
            fate.absorbed[c] = if exited {
                entered[c] - weight[c]
            } else {
                entered[c]
            };
            fate.scattering_events[c] = match self.event_ratio[c] {
                // Σ_{j=1..k} α^j = α/(1 − α) · (1 − α^k), and α^k is the weight's own ratio.
                Some(ratio) if entered[c] > 0.0 => ratio * (entered[c] - weight[c]),
                _ => entered[c] * weighted_events(albedo[c], events),
            };
        }
        fate.simulated_events = events;
        fate
    }

    /// Walks `photons` photons from `launch` with `seed` and sums what they did. Chunks run in
    /// parallel on the current rayon pool; the sum is in chunk order, so thread count does not
    /// change a bit.
    pub fn run(&self, launch: Launch, photons: u64, seed: u64) -> WalkSummary {
        self.run_with_progress(launch, photons, seed, |_| {})
    }

    /// [`Walker::run`], calling `progress` with the photon count of every finished chunk.
    pub fn run_with_progress(
        &self,
        launch: Launch,
        photons: u64,
        seed: u64,
        progress: impl Fn(u64) + Sync,
    ) -> WalkSummary {
        let chunks = photons.div_ceil(CHUNK_PHOTONS);
        let tallies: Vec<Tally> = (0..chunks)
            .into_par_iter()
            .map(|chunk| {
                let n = CHUNK_PHOTONS.min(photons - chunk * CHUNK_PHOTONS);
                let mut rng = stream_rng(seed, chunk);
                let mut tally = Tally::default();
                for _ in 0..n {
                    let omega = launch.sample(&mut rng);
                    let (mut front, mut back) = ([0.0; 3], [0.0; 3]);
                    let fate = self.walk(omega, &mut rng, |exit| match exit.side {
                        Side::Front => front = exit.weight,
                        Side::Back => back = exit.weight,
                    });
                    front.iter_mut().for_each(|w| *w += fate.specular);
                    tally.add(&[
                        front,
                        back,
                        fate.absorbed,
                        fate.path_mm,
                        fate.scattering_events,
                    ]);
                    tally.simulated_events += u64::from(fate.simulated_events);
                }
                progress(n);
                tally
            })
            .collect();
        let mut total = Tally::default();
        for t in &tallies {
            total.merge(t);
        }
        total.summary()
    }
}

/// `Σ_{j=1..k} α^j`: the expected number of scattering events of an analog photon that the
/// weighted one stands for after `k` events, `α (1 − α^k) / (1 − α)`, written with `expm1` and
/// `ln_1p` so it stays accurate for α near 1.
#[inline]
fn weighted_events(albedo: f64, k: u32) -> f64 {
    if k == 0 || albedo == 0.0 {
        0.0
    } else if albedo >= 1.0 {
        f64::from(k)
    } else {
        albedo * -(f64::from(k) * (albedo - 1.0).ln_1p()).exp_m1() / (1.0 - albedo)
    }
}

/// `acc += weight · scale`, per channel.
#[inline]
pub(crate) fn add_scaled(acc: &mut [f64; 3], weight: &[f64; 3], scale: f64) {
    for (a, w) in acc.iter_mut().zip(weight) {
        *a += w * scale;
    }
}

/// The random stream `stream` of a run seeded with `seed`: Pcg64Mcg keyed by a SplitMix64
/// mix of both, so neighbouring seeds and streams give unrelated sequences.
pub fn stream_rng(seed: u64, stream: u64) -> Pcg64Mcg {
    let a = splitmix64(seed ^ splitmix64(stream));
    let b = splitmix64(a ^ 0x9e37_79b9_7f4a_7c15);
    Pcg64Mcg::new((u128::from(a) << 64) | u128::from(b) | 1)
}

fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

const QUANTITIES: usize = 5;

/// Sums and sums of squares of the per-photon quantities, per channel.
#[derive(Clone, Debug, Default)]
struct Tally {
    photons: u64,
    sum: [[f64; 3]; QUANTITIES],
    sum_sq: [[f64; 3]; QUANTITIES],
    simulated_events: u64,
}

impl Tally {
    fn add(&mut self, values: &[[f64; 3]; QUANTITIES]) {
        self.photons += 1;
        for (q, v) in values.iter().enumerate() {
            for (c, &x) in v.iter().enumerate() {
                self.sum[q][c] += x;
                self.sum_sq[q][c] += x * x;
            }
        }
    }

    fn merge(&mut self, other: &Tally) {
        self.photons += other.photons;
        self.simulated_events += other.simulated_events;
        for q in 0..QUANTITIES {
            for c in 0..3 {
                self.sum[q][c] += other.sum[q][c];
                self.sum_sq[q][c] += other.sum_sq[q][c];
            }
        }
    }

    fn summary(&self) -> WalkSummary {
        let n = self.photons as f64;
        let estimate = |q: usize| {
            let mut e = Estimate::default();
            for c in 0..3 {
                let mean = self.sum[q][c] / n;
                let var = (self.sum_sq[q][c] / n - mean * mean).max(0.0);
                e.mean[c] = mean;
                e.se[c] = if self.photons > 1 {
                    (var / (n - 1.0)).sqrt()
                } else {
                    f64::NAN
                };
            }
            e
        };
        WalkSummary {
            photons: self.photons,
            reflectance: estimate(0),
            transmittance: estimate(1),
            absorbed: estimate(2),
            path_length_mm: estimate(3),
            scattering_events: estimate(4),
            simulated_events: self.simulated_events,
        }
    }
}

/// A Monte Carlo mean and its standard error, per RGB channel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Estimate {
    /// Mean, per channel.
    pub mean: [f64; 3],
    /// Standard error of the mean, per channel.
    pub se: [f64; 3],
}

/// Totals of a walk, per incident photon.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WalkSummary {
    /// Photons launched.
    pub photons: u64,
    /// Light leaving by the entry side (for a cylinder: all light leaving), specular included.
    pub reflectance: Estimate,
    /// Light leaving by the far side of a slab, the unscattered beam included.
    pub transmittance: Estimate,
    /// Light absorbed inside the medium.
    pub absorbed: Estimate,
    /// Path length inside the medium, mm.
    pub path_length_mm: Estimate,
    /// Scattering events per photon.
    pub scattering_events: Estimate,
    /// Scattering events simulated in all (the cost of the walk).
    pub simulated_events: u64,
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grey(tau: f64, albedo: f64, g: f64) -> Medium {
        Medium::new(tau, [albedo; 3], g, None).unwrap()
    }

    #[test]
    fn every_photon_conserves_energy() {
        let walker = Walker::new(
            Shape::cylinder(0.2).unwrap(),
            Medium::new(5.0, [0.9, 0.5, 0.0], 0.3, Some(1.5)).unwrap(),
        );
        let mut rng = stream_rng(3, 0);
        for _ in 0..10_000 {
            let omega = Launch::lambertian().sample(&mut rng);
            let mut out = [0.0; 3];
            let fate = walker.walk(omega, &mut rng, |e| out = e.weight);
            for (c, w) in out.iter().enumerate() {
                let total = fate.specular + w + fate.absorbed[c];
                assert!((total - 1.0).abs() < 1e-12, "channel {c}: {total}");
            }
        }
    }

    #[test]
    fn weighted_events_is_the_geometric_sum() {
        for albedo in [0.0, 0.3, 0.9, 0.999_999, 1.0 - 1e-12, 1.0] {
            for k in [0, 1, 2, 7, 300] {
                let mut w = 1.0;
                let sum: f64 = (0..k)
                    .map(|_| {
                        w *= albedo;
                        w
                    })
                    .sum();
                let got = weighted_events(albedo, k);
                assert!(
                    (got - sum).abs() <= 1e-12 * sum.max(1.0),
                    "α {albedo}, k {k}: {got} vs {sum}"
                );
            }
        }
    }

    #[test]
    fn launch_refuses_grazing_and_nan() {
        assert_eq!(
            Launch::from_degrees(90.0, 0.0),
            Err(LaunchError::Theta(90.0))
        );
        assert!(Launch::from_degrees(f64::NAN, 0.0).is_err());
        assert!(Launch::from_degrees(10.0, f64::INFINITY).is_err());
        assert!(Launch::from_degrees(89.9, 0.0).is_ok());
    }

    #[test]
    fn index_matched_unscattered_slab_beam() {
        // Albedo 0: what leaves is the unscattered beam, e^{−τ d / cos θ}.
        let walker = Walker::new(Shape::slab(1.0).unwrap(), grey(1.0, 0.0, 0.0));
        let launch = Launch::from_degrees(60.0, 0.0).unwrap();
        let s = walker.run(launch, 100_000, 1);
        let expected = (-2.0f64).exp();
        let (t, se) = (s.transmittance.mean[0], s.transmittance.se[0]);
        assert!((t - expected).abs() < 4.0 * se, "{t} ± {se} vs {expected}");
        assert_eq!(s.reflectance.mean[0], 0.0);
    }
}
