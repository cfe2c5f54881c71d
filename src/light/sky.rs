//! The clear sky as a second light: Hosek & Wilkie, "An analytic model for full spectral
//! sky-dome radiance", SIGGRAPH 2012, by default, and Preetham, Shirley & Smits, "A practical
//! analytic model for daylight", SIGGRAPH 1999, as the older option.
//!
//! Both give the sky's radiance in every direction of the upper hemisphere as a function of the
//! view's zenith angle θ and its angle γ to the sun, fitted to the sun's elevation and the
//! atmosphere's turbidity (Hosek–Wilkie also to the ground's albedo, which brightens the sky by
//! the light the ground sends back up). Hosek–Wilkie is fitted to simulations of the atmosphere
//! with multiple scattering and holds down to the horizon; Preetham runs bright compared with
//! measured skies (Zotti, Wilkie & Purgathofer, WSCG 2007). Under a 57° Moscow sun at
//! turbidity 3 the sky lights the ground with 15 klx (Hosek–Wilkie, ground albedo 0.2: see the
//! tests) or 31 klx (Preetham), against 71 klx from the sun.
//!
//! Hosek–Wilkie comes from the `hw-skymodel` crate: the authors' RGB dataset and evaluation,
//! in f32, ported to Rust. Its RGB radiances are linear sRGB whose luminance times
//! 683 lm/W is cd/m² (the dataset's convention, the same as the CIE XYZ one's).
//!
//! **Units.** The sky is expressed on the sun's scale (see [`super::sun`]): linear sRGB whose
//! luminance, for the sun, equals its direct normal irradiance in W/m². The sky's luminance in
//! cd/m² is multiplied by the sun's `irradiance_w_m2 / illuminance_lux`, so the ratio of sky to
//! sun light is the photometric one of the model. `radiance` is then per steradian.
//!
//! Below the horizon the sky is black: there is no ground in the scene.

use super::sun::{Sun, TURBIDITY, spectrum};
use glam::DVec3;
use hw_skymodel::rgb::{Channel, SkyParams as HwParams, SkyState};
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, PI};
use thiserror::Error;

/// Which analytic sky.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum SkyModel {
    /// Hosek & Wilkie (2012), RGB dataset.
    HosekWilkie,
    /// Preetham, Shirley & Smits (1999).
    Preetham,
}

impl SkyModel {
    /// The model's name as flags and metadata write it.
    pub fn name(self) -> &'static str {
        match self {
            Self::HosekWilkie => "hosek-wilkie",
            Self::Preetham => "preetham",
        }
    }
}

/// Ground albedo the sky is computed with by default: grass, soil and paving reflect 0.1–0.3
/// of daylight; 0.2 is the usual middle value of daylighting tools.
pub const DEFAULT_GROUND_ALBEDO: f64 = 0.2;

/// What determines the sky besides the sun (whose turbidity the sky shares: one atmosphere).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkyParams {
    /// The analytic model.
    pub model: SkyModel,
    /// Albedo of the ground under the sky, 0–1 (Hosek–Wilkie; Preetham has none).
    pub ground_albedo: f64,
}

impl Default for SkyParams {
    fn default() -> Self {
        Self {
            model: SkyModel::HosekWilkie,
            ground_albedo: DEFAULT_GROUND_ALBEDO,
        }
    }
}

/// Why a sky could not be made.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SkyError {
    /// The sun is below the horizon by the angle held, degrees: there is no daylight sky.
    #[error(
        "the sun is {0:.2}° below the horizon: Preetham's daylight sky needs the sun up (there \
         is no sky-only render at night)"
    )]
    SunBelowHorizon(f64),
    /// The turbidity (held) is outside 2–10, where the sun's and Preetham's fits hold.
    #[error("turbidity {0} is outside 2–10, where the sun's and the sky's fits hold")]
    Turbidity(f64),
    /// The ground albedo (held) is not a number in 0–1.
    #[error("ground albedo {0} is not a reflectance between 0 and 1")]
    GroundAlbedo(f64),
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

/// The clear sky for one sun.
#[derive(Debug, Clone, PartialEq)]
pub struct Sky {
    sun_direction: DVec3,
    distribution: Distribution,
    /// Converts cd/m² into the sun's scale (W/m² per lux of the sun's beam).
    sun_scale: f64,
}

/// A model's radiance distribution for one sun.
#[derive(Debug, Clone, PartialEq)]
enum Distribution {
    Preetham {
        /// Perez distributions of luminance Y and chromaticities x, y.
        perez: [Perez; 3],
        /// Y (cd/m²), x, y at the zenith divided by their distribution's zenith value, so
        /// that `value(ω) = zenith_over_f0 · F(ω)`.
        zenith_over_f0: [f64; 3],
    },
    HosekWilkie(SkyState),
}

impl Sky {
    /// The sky of `params` under `sun` (its apparent position) at the atmosphere's
    /// `turbidity` (the sun's).
    pub fn new(sun: &Sun, turbidity: f64, params: &SkyParams) -> Result<Sky, SkyError> {
        match params.model {
            SkyModel::Preetham => Self::preetham(sun, turbidity),
            SkyModel::HosekWilkie => Self::hosek_wilkie(sun, turbidity, params.ground_albedo),
        }
    }

    /// Hosek–Wilkie's sky under `sun` at `turbidity` over a ground of albedo `ground_albedo`.
    pub fn hosek_wilkie(sun: &Sun, turbidity: f64, ground_albedo: f64) -> Result<Sky, SkyError> {
        check_sun(sun, turbidity)?;
        if !(0.0..=1.0).contains(&ground_albedo) {
            return Err(SkyError::GroundAlbedo(ground_albedo));
        }
        // The model's fits run from the horizon to the zenith; a sun refracted just above the
        // horizon has an apparent elevation a little over 0.
        let elevation = sun
            .apparent_elevation_deg
            .to_radians()
            .clamp(0.0, FRAC_PI_2);
        let state = SkyState::new(&HwParams {
            elevation: elevation as f32,
            turbidity: turbidity as f32,
            albedo: [ground_albedo as f32; 3],
        })
        .map_err(|_| SkyError::Turbidity(turbidity))?;
        Ok(Sky {
            sun_direction: sun.direction(),
            distribution: Distribution::HosekWilkie(state),
            sun_scale: sun.irradiance_w_m2 / sun.illuminance_lux,
        })
    }

    /// Preetham's sky under `sun` at `turbidity`.
    pub fn preetham(sun: &Sun, turbidity: f64) -> Result<Sky, SkyError> {
        check_sun(sun, turbidity)?;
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
            distribution: Distribution::Preetham {
                perez,
                zenith_over_f0,
            },
            sun_scale: sun.irradiance_w_m2 / sun.illuminance_lux,
        })
    }

    /// Which model this sky is.
    pub fn model(&self) -> SkyModel {
        match self.distribution {
            Distribution::Preetham { .. } => SkyModel::Preetham,
            Distribution::HosekWilkie(_) => SkyModel::HosekWilkie,
        }
    }

    /// Luminance Y (cd/m²) and chromaticity (x, y) of the sky seen in unit direction
    /// `direction` (scene frame, z up); `None` for directions at or below the horizon.
    pub fn yxy(&self, direction: DVec3) -> Option<[f64; 3]> {
        let cos_theta = direction.z;
        if cos_theta <= 0.0 {
            return None;
        }
        let gamma = direction.dot(self.sun_direction).clamp(-1.0, 1.0).acos();
        match &self.distribution {
            Distribution::Preetham {
                perez,
                zenith_over_f0,
            } => Some(std::array::from_fn(|i| {
                zenith_over_f0[i] * perez[i].eval(cos_theta, gamma)
            })),
            Distribution::HosekWilkie(_) => {
                let rgb = self.hosek_wilkie_rgb(cos_theta, gamma)?;
                let [x, y, z] = spectrum::linear_srgb_to_xyz(rgb);
                let sum = x + y + z;
                (sum > 0.0).then(|| [y * spectrum::KM_LM_PER_W, x / sum, y / sum])
            }
        }
    }

    /// Hosek–Wilkie's RGB radiance in the dataset's units, clamped at 0.
    fn hosek_wilkie_rgb(&self, cos_theta: f64, gamma: f64) -> Option<[f64; 3]> {
        let Distribution::HosekWilkie(state) = &self.distribution else {
            return None;
        };
        let theta = cos_theta.clamp(-1.0, 1.0).acos() as f32;
        let channel = |c| f64::from(state.radiance(theta, gamma as f32, c)).max(0.0);
        Some([
            channel(Channel::R),
            channel(Channel::G),
            channel(Channel::B),
        ])
    }

    /// Sky radiance towards the scene from `direction`, linear sRGB per steradian on the sun's
    /// scale; black below the horizon (the ground is not part of the sky).
    pub fn radiance(&self, direction: DVec3) -> [f64; 3] {
        if let Distribution::HosekWilkie(_) = self.distribution {
            if direction.z <= 0.0 {
                return [0.0; 3];
            }
            let gamma = direction.dot(self.sun_direction).clamp(-1.0, 1.0).acos();
            let scale = spectrum::KM_LM_PER_W * self.sun_scale;
            return self
                .hosek_wilkie_rgb(direction.z, gamma)
                .map_or([0.0; 3], |rgb| rgb.map(|c| c * scale));
        }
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

/// A sky needs the sun up and a turbidity the fits hold for.
fn check_sun(sun: &Sun, turbidity: f64) -> Result<(), SkyError> {
    if !sun.above_horizon || sun.illuminance_lux <= 0.0 {
        return Err(SkyError::SunBelowHorizon(-sun.apparent_elevation_deg));
    }
    if !TURBIDITY.contains(&turbidity) {
        return Err(SkyError::Turbidity(turbidity));
    }
    Ok(())
}

/// Preetham's zenith luminance, converted from kcd/m² to cd/m²: `Y_z = (4.0453 T − 4.9710) tan χ −
/// 0.2155 T + 2.4192`, `χ = (4/9 − T/120)(π − 2 θ_s)`.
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

    fn hosek_wilkie_at(time: &str, date: &str) -> (Sun, Sky) {
        let sun = Sun::lighting(&SunParams {
            time: time.parse().unwrap(),
            date: date.parse().unwrap(),
            ..SunParams::default()
        })
        .unwrap();
        let sky = Sky::new(&sun, 3.0, &SkyParams::default()).unwrap();
        assert_eq!(sky.model(), SkyModel::HosekWilkie);
        (sun, sky)
    }

    #[test]
    fn hosek_wilkie_lights_the_ground_as_measured_clear_skies_do() {
        // The CIE's fit to measured clear skies (Kittler; Gillette & Kusuda 1983) gives the
        // diffuse illuminance on the ground as 0.8 + 15.5 √(sin h) klx at solar elevation h,
        // with a scatter of measured skies about it of tens of per cent. Hosek–Wilkie at
        // turbidity 3 keeps within 30 % of it from a high sun to a low one (measured: +17 % at
        // 57°, +26 % at 32°, +22 % at 5°), where Preetham is twice as bright at noon.
        for (time, date) in [
            ("12:00", "2026-06-21"),
            ("17:00", "2026-06-21"),
            ("15:00", "2026-12-21"),
        ] {
            let (sun, sky) = hosek_wilkie_at(time, date);
            let lux = spectrum::luminance(sky.horizontal_irradiance()) / sky.sun_scale;
            let h = sun.apparent_elevation_deg.to_radians();
            let cie = 1000.0 * (0.8 + 15.5 * h.sin().sqrt());
            println!(
                "{time} {date}: elevation {:.1}°, {lux:.0} lx against {cie:.0} lx ({:+.0} %)",
                sun.apparent_elevation_deg,
                100.0 * (lux / cie - 1.0)
            );
            assert!(
                (lux / cie - 1.0).abs() < 0.3,
                "{time} {date}: elevation {:.1}°, {lux:.0} lx against {cie:.0} lx",
                sun.apparent_elevation_deg
            );
        }
        let (sun, hw) = hosek_wilkie_at("12:00", "2026-06-21");
        let preetham = Sky::preetham(&sun, 3.0).unwrap();
        let ratio = spectrum::luminance(preetham.horizontal_irradiance())
            / spectrum::luminance(hw.horizontal_irradiance());
        assert!((1.5..2.5).contains(&ratio), "{ratio}");
    }

    #[test]
    fn hosek_wilkie_is_blue_overhead_bright_round_the_sun_and_black_below() {
        let (sun, sky) = hosek_wilkie_at("12:00", "2026-06-21");
        let [lum, x, y] = sky.yxy(DVec3::Z).unwrap();
        assert!(x < 0.3127 && y < 0.3290, "{x} {y}");
        // yxy's luminance is the radiance's, in cd/m².
        let rgb = sky.radiance(DVec3::Z);
        assert!((spectrum::luminance(rgb) / sky.sun_scale - lum).abs() < 1e-6 * lum);
        let d = sun.direction();
        let up = d.z.asin() + 5f64.to_radians();
        let near =
            (DVec3::new(d.x, d.y, 0.0).normalize() * up.cos() + DVec3::Z * up.sin()).normalize();
        let away = (DVec3::new(-d.y, d.x, 0.0).normalize() * d.z.asin().cos() + DVec3::Z * d.z)
            .normalize();
        let l = |v: DVec3| spectrum::luminance(sky.radiance(v));
        assert!(l(near) > 2.0 * l(away), "{} {}", l(near), l(away));
        assert_eq!(sky.radiance(-DVec3::Z), [0.0; 3]);
        assert_eq!(
            sky.radiance(DVec3::new(1.0, 0.0, -1e-9).normalize()),
            [0.0; 3]
        );
        // A brighter ground brightens the sky.
        let bright = Sky::hosek_wilkie(&sun, 3.0, 0.8).unwrap();
        assert!(l(DVec3::Z) < spectrum::luminance(bright.radiance(DVec3::Z)));
    }

    #[test]
    fn hosek_wilkie_refuses_what_its_fits_do_not_cover() {
        let (sun, _) = hosek_wilkie_at("12:00", "2026-06-21");
        for albedo in [-0.1, 1.5, f64::NAN] {
            assert!(matches!(
                Sky::hosek_wilkie(&sun, 3.0, albedo),
                Err(SkyError::GroundAlbedo(_))
            ));
        }
        assert_eq!(
            Sky::hosek_wilkie(&sun, 12.0, 0.2),
            Err(SkyError::Turbidity(12.0))
        );
    }

    #[test]
    fn sky_is_symmetric_about_the_sun_vertical() {
        // Both models depend only on the view's zenith angle and its angle to the sun, so
        // mirroring a view in the sun's vertical plane leaves its radiance unchanged.
        let (sun, preetham) = sky_at("16:00");
        let hw = Sky::new(&sun, 3.0, &SkyParams::default()).unwrap();
        for sky in [preetham, hw] {
            let s = DVec3::new(sun.direction().x, sun.direction().y, 0.0).normalize();
            for (along, across, up) in [(0.3, 0.5, 0.4), (-0.7, 0.2, 0.1), (0.1, -0.9, 0.8)] {
                let a = (s * along + s.cross(DVec3::Z) * across + DVec3::Z * up).normalize();
                let b = (s * along - s.cross(DVec3::Z) * across + DVec3::Z * up).normalize();
                let (la, lb) = (sky.radiance(a), sky.radiance(b));
                for c in 0..3 {
                    assert!(
                        (la[c] - lb[c]).abs() < 1e-5 * la[c].abs().max(1.0),
                        "{la:?} {lb:?}"
                    );
                }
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
