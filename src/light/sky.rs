//! The clear sky as a second, ambient light: Preetham, Shirley & Smits, "A practical analytic
//! model for daylight", SIGGRAPH 1999.
//!
//! Their model gives the sky's luminance and chromaticity in every direction as Perez et al.'s
//! five-parameter distribution, with the parameters and the zenith values fitted as functions
//! of turbidity and the sun's zenith angle. It holds for a sun above the horizon and
//! turbidity 2–10, and is refused outside that. It runs bright compared with measured skies
//! (Zotti, Wilkie & Purgathofer, WSCG 2007): under a 57° Moscow sun at turbidity 3 the sky
//! gives 31 klx on the ground against 71 klx from the sun. Hosek–Wilkie (2012) would be closer,
//! at the price of a large coefficient table.
//!
//! **Units.** The sky is expressed on the sun's scale (see [`super::sun`]): linear sRGB whose
//! luminance, for the sun, equals its direct normal irradiance in W/m². The sky's luminance in
//! cd/m² is multiplied by the sun's `irradiance_w_m2 / illuminance_lux`, so the ratio of sky to
//! sun light is the photometric one of the model. `radiance` is then per steradian.

use super::sun::{Sun, TURBIDITY, spectrum};
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, PI};
use thiserror::Error;

/// Why a sky could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SkyError {
    /// The sun is below the horizon by the angle held, degrees: there is no daylight sky.
    #[error(
        "the sun is {0:.2}° below the horizon: Preetham's daylight sky needs the sun up (there \
         is no sky-only render at night)"
    )]
    SunBelowHorizon(f64),
    /// The turbidity (held) is outside 2–10, where Preetham's fits hold.
    #[error("turbidity {0} is outside 2–10, where Preetham's fits hold")]
    Turbidity(f64),
}

/// Perez et al.'s distribution `F(θ, γ) = (1 + A e^{B / cos θ}) (1 + C e^{D γ} + E cos² γ)`,
/// θ the view's zenith angle and γ its angle to the sun.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Perez {
    a: f64,
    b: f64,
    c: f64,
    d: f64,
    e: f64,
}

impl Perez {
    /// Preetham's linear fits in turbidity `t`: `[A, B, C, D, E] = slope · t + intercept`.
    fn fit(t: f64, rows: [[f64; 2]; 5]) -> Self {
        let [a, b, c, d, e] = rows.map(|[slope, intercept]| slope * t + intercept);
        Self { a, b, c, d, e }
    }

    fn eval(&self, cos_theta: f64, gamma: f64) -> f64 {
        // A view exactly on the horizon has cos θ = 0: e^{B/0} with B < 0 is the limit 0.
        let horizon = if cos_theta > 0.0 {
            (self.b / cos_theta).exp()
        } else {
            0.0
        };
        let cos_gamma = gamma.cos();
        (1.0 + self.a * horizon)
            * (1.0 + self.c * (self.d * gamma).exp() + self.e * cos_gamma * cos_gamma)
    }
}

/// Preetham's clear sky for one sun.
#[derive(Debug, Clone, PartialEq)]
pub struct Sky {
    sun_direction: DVec3,
    /// Perez distributions of luminance Y and chromaticities x, y.
    perez: [Perez; 3],
    /// Y (cd/m²), x, y at the zenith divided by their distribution's zenith value, so that
    /// `value(ω) = zenith_over_f0 · F(ω)`.
    zenith_over_f0: [f64; 3],
    /// Converts cd/m² into the sun's scale (W/m² per lux of the sun's beam).
    sun_scale: f64,
}

impl Sky {
    /// The sky under `sun` (its apparent position) at `turbidity`.
    pub fn preetham(sun: &Sun, turbidity: f64) -> Result<Sky, SkyError> {
        if !sun.above_horizon || sun.illuminance_lux <= 0.0 {
            return Err(SkyError::SunBelowHorizon(-sun.apparent_elevation_deg));
        }
        if !TURBIDITY.contains(&turbidity) {
            return Err(SkyError::Turbidity(turbidity));
        }
        let t = turbidity;
        let theta_s = sun.zenith_deg.to_radians().min(FRAC_PI_2);
        let perez = [
            Perez::fit(
                t,
                [
                    [0.1787, -1.4630],
                    [-0.3554, 0.4275],
                    [-0.0227, 5.3251],
                    [0.1206, -2.5771],
                    [-0.0670, 0.3703],
                ],
            ),
            Perez::fit(
                t,
                [
                    [-0.0193, -0.2592],
                    [-0.0665, 0.0008],
                    [-0.0004, 0.2125],
                    [-0.0641, -0.8989],
                    [-0.0033, 0.0452],
                ],
            ),
            Perez::fit(
                t,
                [
                    [-0.0167, -0.2608],
                    [-0.0950, 0.0092],
                    [-0.0079, 0.2102],
                    [-0.0441, -1.6537],
                    [-0.0109, 0.0529],
                ],
            ),
        ];
        let zenith = [
            zenith_luminance_cd_m2(t, theta_s),
            zenith_chromaticity(t, theta_s, ZENITH_X),
            zenith_chromaticity(t, theta_s, ZENITH_Y),
        ];
        let zenith_over_f0 = std::array::from_fn(|i| zenith[i] / perez[i].eval(1.0, theta_s));
        Ok(Sky {
            sun_direction: sun.direction(),
            perez,
            zenith_over_f0,
            sun_scale: sun.irradiance_w_m2 / sun.illuminance_lux,
        })
    }

    /// Luminance Y (cd/m²) and chromaticity (x, y) of the sky seen in unit direction
    /// `direction` (scene frame, z up); `None` for directions at or below the horizon.
    pub fn yxy(&self, direction: DVec3) -> Option<[f64; 3]> {
        let cos_theta = direction.z;
        if cos_theta <= 0.0 {
            return None;
        }
        let gamma = direction.dot(self.sun_direction).clamp(-1.0, 1.0).acos();
        Some(std::array::from_fn(|i| {
            self.zenith_over_f0[i] * self.perez[i].eval(cos_theta, gamma)
        }))
    }

    /// Sky radiance towards the scene from `direction`, linear sRGB per steradian on the sun's
    /// scale; black below the horizon (the ground is not part of the sky).
    pub fn radiance(&self, direction: DVec3) -> [f64; 3] {
        let Some([lum, x, y]) = self.yxy(direction) else {
            return [0.0; 3];
        };
        let lum = lum.max(0.0) * self.sun_scale;
        let xyz = [x / y * lum, lum, (1.0 - x - y) / y * lum];
        spectrum::xyz_to_linear_srgb(xyz).map(|c| c.max(0.0))
    }

    /// Irradiance the sky delivers to the horizontal fabric plane, `∫ L cos θ dω` over the
    /// upper hemisphere, linear sRGB on the sun's scale (midpoint rule, 64 × 128 cells; the
    /// integrand is smooth, so this is good to well under 1 %).
    pub fn horizontal_irradiance(&self) -> [f64; 3] {
        let (n_theta, n_phi) = (64, 128);
        let (d_theta, d_phi) = (FRAC_PI_2 / n_theta as f64, 2.0 * PI / n_phi as f64);
        let mut sum = [0.0; 3];
        for i in 0..n_theta {
            let theta = (i as f64 + 0.5) * d_theta;
            let (sin_t, cos_t) = theta.sin_cos();
            let weight = cos_t * sin_t * d_theta * d_phi;
            for j in 0..n_phi {
                let (sin_p, cos_p) = ((j as f64 + 0.5) * d_phi).sin_cos();
                let l = self.radiance(DVec3::new(sin_t * sin_p, sin_t * cos_p, cos_t));
                for (s, c) in sum.iter_mut().zip(l) {
                    *s += weight * c;
                }
            }
        }
        sum
    }

    /// The uniform radiance that gives a horizontal surface the same irradiance as this sky
    /// (`horizontal_irradiance / π`): the sky as a constant ambient light.
    pub fn ambient_radiance(&self) -> [f64; 3] {
        self.horizontal_irradiance().map(|e| e / PI)
    }
}

/// Preetham's zenith luminance, converted from kcd/m² to cd/m²:
/// `Y_z = (4.0453 T − 4.9710) tan χ − 0.2155 T + 2.4192`, `χ = (4/9 − T/120)(π − 2 θ_s)`.
fn zenith_luminance_cd_m2(t: f64, theta_s: f64) -> f64 {
    let chi = (4.0 / 9.0 - t / 120.0) * (PI - 2.0 * theta_s);
    1000.0 * ((4.0453 * t - 4.9710) * chi.tan() - 0.2155 * t + 2.4192)
}

/// Preetham's zenith chromaticity matrices: `x_z = [T² T 1] M [θ_s³ θ_s² θ_s 1]ᵀ`.
const ZENITH_X: [[f64; 4]; 3] = [
    [0.00166, -0.00375, 0.00209, 0.0],
    [-0.02903, 0.06377, -0.03202, 0.00394],
    [0.11693, -0.21196, 0.06052, 0.25886],
];
const ZENITH_Y: [[f64; 4]; 3] = [
    [0.00275, -0.00610, 0.00317, 0.0],
    [-0.04214, 0.08970, -0.04153, 0.00516],
    [0.15346, -0.26756, 0.06670, 0.26688],
];

fn zenith_chromaticity(t: f64, theta_s: f64, m: [[f64; 4]; 3]) -> f64 {
    let powers_t = [t * t, t, 1.0];
    let powers_s = [theta_s.powi(3), theta_s.powi(2), theta_s, 1.0];
    m.iter()
        .zip(powers_t)
        .map(|(row, pt)| pt * row.iter().zip(powers_s).map(|(c, ps)| c * ps).sum::<f64>())
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::sun::SunParams;

    fn sky_at(time: &str) -> (Sun, Sky) {
        let sun = Sun::lighting(&SunParams {
            time: time.parse().unwrap(),
            ..SunParams::default()
        })
        .unwrap();
        (sun, Sky::preetham(&sun, 3.0).unwrap())
    }

    #[test]
    fn zenith_value_is_preethams_zenith_formula() {
        let (sun, sky) = sky_at("12:00");
        let [y, x, yy] = sky.yxy(DVec3::Z).unwrap();
        let theta_s = sun.zenith_deg.to_radians();
        assert!((y - zenith_luminance_cd_m2(3.0, theta_s)).abs() < 1e-9 * y);
        assert!((x - zenith_chromaticity(3.0, theta_s, ZENITH_X)).abs() < 1e-12);
        assert!((yy - zenith_chromaticity(3.0, theta_s, ZENITH_Y)).abs() < 1e-12);
        // A clear daytime zenith is blue: chromaticity well left of and below D65's.
        assert!(x < 0.3127 && yy < 0.3290, "{x} {yy}");
    }

    #[test]
    fn sky_is_brightest_round_the_sun_and_blue_away_from_it() {
        let (sun, sky) = sky_at("12:00");
        let d = sun.direction();
        // 5° from the sun versus 90° from it, at the same height in the sky.
        let near = DVec3::new(d.x, d.y, 0.0).normalize();
        let up = d.z.asin() - 5f64.to_radians();
        let near = (near * up.cos() + DVec3::Z * up.sin()).normalize();
        let away = DVec3::new(-d.y, d.x, 0.0).normalize() * d.z.asin().cos() + DVec3::Z * d.z;
        let lum = |v: DVec3| sky.yxy(v.normalize()).unwrap()[0];
        assert!(lum(near) > 2.0 * lum(away), "{} {}", lum(near), lum(away));
        let rgb = sky.radiance(away.normalize());
        assert!(rgb[2] > rgb[0], "{rgb:?}");
        assert_eq!(sky.radiance(-DVec3::Z), [0.0; 3]);
    }

    #[test]
    fn diffuse_light_is_a_realistic_share_of_daylight() {
        // On clear days the sky gives 10–25 % of the global horizontal illuminance at high sun;
        // Preetham's model is known to run bright (Zotti, Wilkie & Purgathofer, "A critical
        // review of the Preetham skylight model", WSCG 2007): here about 30 % at 57°.
        let (sun, sky) = sky_at("12:00");
        let diffuse = spectrum::luminance(sky.horizontal_irradiance());
        let share = diffuse / (diffuse + sun.horizontal_irradiance_w_m2());
        assert!((0.10..0.35).contains(&share), "{share}");
        let ambient = sky.ambient_radiance();
        assert!((spectrum::luminance(ambient) * PI - diffuse).abs() < 1e-9 * diffuse);
    }

    #[test]
    fn sky_is_symmetric_about_the_sun_vertical() {
        // Perez's distribution depends only on the view's zenith angle and its angle to the
        // sun, so mirroring a view in the sun's vertical plane leaves its radiance unchanged.
        let (sun, sky) = sky_at("16:00");
        let s = DVec3::new(sun.direction().x, sun.direction().y, 0.0).normalize();
        for (along, across, up) in [(0.3, 0.5, 0.4), (-0.7, 0.2, 0.1), (0.1, -0.9, 0.8)] {
            let a = (s * along + s.cross(DVec3::Z) * across + DVec3::Z * up).normalize();
            let b = (s * along - s.cross(DVec3::Z) * across + DVec3::Z * up).normalize();
            let (la, lb) = (sky.radiance(a), sky.radiance(b));
            for c in 0..3 {
                assert!(
                    (la[c] - lb[c]).abs() < 1e-9 * la[c].abs().max(1.0),
                    "{la:?} {lb:?}"
                );
            }
        }
    }

    #[test]
    fn night_and_bad_turbidity_are_refused() {
        let night = Sun::compute(&SunParams {
            time: "01:30".parse().unwrap(),
            date: "2026-12-21".parse().unwrap(),
            ..SunParams::default()
        })
        .unwrap();
        assert!(matches!(
            Sky::preetham(&night, 3.0),
            Err(SkyError::SunBelowHorizon(_))
        ));
        let (sun, _) = sky_at("12:00");
        assert_eq!(Sky::preetham(&sun, 1.5), Err(SkyError::Turbidity(1.5)));
        assert!(Sky::preetham(&sun, f64::NAN).is_err());
    }
}
