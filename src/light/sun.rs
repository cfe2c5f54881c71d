//! The sun as a directional light: where it is, how strong and what colour.
//!
//! **Position.** NREL's Solar Position Algorithm (Reda & Andreas, "Solar position algorithm for
//! solar radiation applications", Solar Energy 76(5), 2004; ±0.0003° for years −2000…6000),
//! through the `solar-positioning` crate, which implements it in full (all periodic terms and
//! the 63-term nutation series) and is checked against NREL's published test case in
//! `tests/sun.rs`. Azimuth is measured clockwise from north; the *geometric* elevation is the
//! topocentric one before refraction, the *apparent* one adds SPA's refraction for the given
//! pressure and temperature (applied while the geometric sun is above −0.833°, as in SPA).
//!
//! **Strength.** Kasten–Young air mass of the apparent zenith angle, then Meinel & Meinel's
//! clear-sky transmittance with Laue's height correction ([`atmosphere`]), for the sun's
//! actual distance. The result, `irradiance_w_m2`, is the broadband direct *normal* irradiance.
//! Meinel's fit is one typical clear atmosphere: turbidity changes the colour (and the sky),
//! not this number.
//!
//! **Colour.** The extraterrestrial spectrum ([`spectrum`]) times a spectral Beer–Lambert
//! transmittance (Rayleigh + Ångström aerosol of the chosen turbidity) along the same air mass,
//! converted to linear-light sRGB (D65 white, no chromatic adaptation: a low sun is orange).
//!
//! **Convention for `rgb`.** Linear sRGB scaled so that its luminance
//! `Y = 0.2127 R + 0.7152 G + 0.0722 B` equals `irradiance_w_m2`: a renderer multiplies a
//! surface's linear-sRGB reflectance by `rgb · cos θ` and gets reflected flux in W/m² weighted
//! the way the eye weights it. The sky ([`super::sky`]) uses the same scale.
//!
//! **Scene frame.** x east, y north, z up; the fabric lies in z = 0.
//! [`Sun::direction`] is the unit vector from the scene towards the (apparent) sun.

pub mod atmosphere;
pub mod spectrum;

use glam::DVec3;
use serde::{Deserialize, Deserializer, Serialize, Serializer};
use solar_positioning::{Location, RefractionCorrection, SolarPositions, time::JulianDate};
use std::fmt;
use std::str::FromStr;
use thiserror::Error;

/// Why a sun could not be computed, or cannot light a scene.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SunError {
    /// A date is not `YYYY-MM-DD`.
    #[error("date {input:?} is not a valid YYYY-MM-DD date: {reason}")]
    Date {
        /// The date as given.
        input: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A time is not `HH:MM[:SS]`.
    #[error("time {input:?} is not a valid HH:MM[:SS] time: {reason}")]
    Time {
        /// The time as given.
        input: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A parameter is out of range.
    #[error("{name} = {value} is out of range: {reason}")]
    OutOfRange {
        /// The parameter's name.
        name: &'static str,
        /// Its value.
        value: f64,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The solar position algorithm refused its input (its message).
    #[error("solar position: {0}")]
    Position(String),
    /// The sun is below the horizon at this place and time, so it cannot light the scene.
    #[error(
        "the sun is {depth_deg:.2}° below the horizon at {latitude_deg}°, {longitude_deg}° on \
         {date} {time} UTC{utc_offset_h:+}: it cannot light the scene (choose a time between \
         sunrise and sunset; polar night has none)"
    )]
    BelowHorizon {
        /// Depth of the sun below the horizon, degrees.
        depth_deg: f64,
        /// Latitude, degrees north.
        latitude_deg: f64,
        /// Longitude, degrees east.
        longitude_deg: f64,
        /// The local date.
        date: CivilDate,
        /// The local time.
        time: LocalTime,
        /// The local time's offset from UTC, hours.
        utc_offset_h: f64,
    },
}

/// The first and the last whole minute of the day at which the sun stands above the horizon
/// and can light the scene ([`Sun::lighting`]), with `params_at` giving the sun's parameters
/// at each local time (so a time zone's offset may change within the day); `None` on a day
/// with no such minute (polar night). The minutes are scanned one by one: 1440 positions,
/// a few milliseconds, and no assumption that the day has one sunrise and one sunset.
pub fn daylight(params_at: impl Fn(LocalTime) -> SunParams) -> Option<(LocalTime, LocalTime)> {
    let lit: Vec<LocalTime> = (0..24 * 60)
        .map(|m| LocalTime {
            hour: m / 60,
            minute: m % 60,
            second: 0.0,
        })
        .filter(|&t| Sun::lighting(&params_at(t)).is_ok())
        .collect();
    Some((*lit.first()?, *lit.last()?))
}

/// A date of the (proleptic) Gregorian calendar.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub struct CivilDate {
    /// Year (Gregorian, astronomical numbering).
    pub year: i32,
    /// Month, 1–12.
    pub month: u32,
    /// Day of the month, from 1.
    pub day: u32,
}

/// Years accepted: from the Gregorian calendar's first full year to the last one the ΔT
/// estimate (Espenak & Meeus, valid to 3000.0) covers.
pub const YEARS: std::ops::RangeInclusive<i32> = 1583..=2999;

impl CivilDate {
    /// A checked date: month 1–12, day within that month (leap years by the Gregorian rule).
    pub fn new(year: i32, month: u32, day: u32) -> Result<Self, String> {
        if !YEARS.contains(&year) {
            return Err(format!(
                "year {year} is outside {}–{} (Gregorian calendar, ΔT model)",
                YEARS.start(),
                YEARS.end()
            ));
        }
        if !(1..=12).contains(&month) {
            return Err(format!("month {month} is not 1–12"));
        }
        let days = days_in_month(year, month);
        if !(1..=days).contains(&day) {
            return Err(format!("day {day} is not 1–{days} in {year}-{month:02}"));
        }
        Ok(Self { year, month, day })
    }

    /// Julian day number at 0 h of this date (Meeus, "Astronomical Algorithms", ch. 7).
    pub fn julian_day_at_midnight(self) -> f64 {
        let (mut y, mut m) = (f64::from(self.year), f64::from(self.month));
        if self.month <= 2 {
            y -= 1.0;
            m += 12.0;
        }
        let a = (y / 100.0).floor();
        let b = 2.0 - a + (a / 4.0).floor();
        (365.25 * (y + 4716.0)).floor() + (30.6001 * (m + 1.0)).floor() + f64::from(self.day) + b
            - 1524.5
    }
}

fn days_in_month(year: i32, month: u32) -> u32 {
    let leap = (year % 4 == 0 && year % 100 != 0) || year % 400 == 0;
    match month {
        2 if leap => 29,
        2 => 28,
        4 | 6 | 9 | 11 => 30,
        _ => 31,
    }
}

impl FromStr for CivilDate {
    type Err = SunError;
    fn from_str(s: &str) -> Result<Self, SunError> {
        let fail = |reason: String| SunError::Date {
            input: s.to_owned(),
            reason,
        };
        let parts: Vec<&str> = s.trim().split('-').collect();
        let [y, m, d] = parts[..] else {
            return Err(fail("expected three fields, year-month-day".into()));
        };
        let field = |text: &str, what: &str| {
            text.parse::<u32>()
                .map_err(|_| fail(format!("{what} {text:?} is not a number")))
        };
        let year = i32::try_from(field(y, "year")?).map_err(|_| fail("year too large".into()))?;
        Self::new(year, field(m, "month")?, field(d, "day")?).map_err(fail)
    }
}

impl fmt::Display for CivilDate {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:04}-{:02}-{:02}", self.year, self.month, self.day)
    }
}

impl Serialize for CivilDate {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Reads the `YYYY-MM-DD` text [`Serialize`] writes (a bake file's sun positions).
impl<'de> Deserialize<'de> for CivilDate {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// A wall-clock time of day, `00:00:00` to `23:59:59.999…`.
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd)]
pub struct LocalTime {
    /// Hour, 0–23.
    pub hour: u32,
    /// Minute, 0–59.
    pub minute: u32,
    /// Second, `[0, 60)`.
    pub second: f64,
}

impl LocalTime {
    /// A checked time: hour 0–23, minute 0–59, second in [0, 60).
    pub fn new(hour: u32, minute: u32, second: f64) -> Result<Self, String> {
        if hour > 23 {
            return Err(format!("hour {hour} is not 0–23"));
        }
        if minute > 59 {
            return Err(format!("minute {minute} is not 0–59"));
        }
        if !(0.0..60.0).contains(&second) {
            return Err(format!("second {second} is not in [0, 60)"));
        }
        Ok(Self {
            hour,
            minute,
            second,
        })
    }

    /// Fraction of the day since midnight.
    pub fn day_fraction(self) -> f64 {
        (f64::from(self.hour) * 3600.0 + f64::from(self.minute) * 60.0 + self.second) / 86_400.0
    }
}

impl FromStr for LocalTime {
    type Err = SunError;
    fn from_str(s: &str) -> Result<Self, SunError> {
        let fail = |reason: String| SunError::Time {
            input: s.to_owned(),
            reason,
        };
        let parts: Vec<&str> = s.trim().split(':').collect();
        let (h, m, sec) = match parts[..] {
            [h, m] => (h, m, "0"),
            [h, m, sec] => (h, m, sec),
            _ => return Err(fail("expected HH:MM or HH:MM:SS".into())),
        };
        let int = |text: &str, what: &str| {
            if text.is_empty() || !text.bytes().all(|b| b.is_ascii_digit()) {
                return Err(fail(format!("{what} {text:?} is not a whole number")));
            }
            text.parse::<u32>()
                .map_err(|_| fail(format!("{what} {text:?} is too large")))
        };
        let (hour, minute) = (int(h, "hour")?, int(m, "minute")?);
        // Digits with at most one decimal point: refuses "nan", "inf", "1e1" and signs,
        // which `f64::from_str` would take.
        let decimal = !sec.is_empty()
            && sec.bytes().all(|b| b.is_ascii_digit() || b == b'.')
            && sec.bytes().filter(|&b| b == b'.').count() <= 1;
        let second = match sec.parse::<f64>() {
            Ok(v) if decimal => v,
            _ => return Err(fail(format!("second {sec:?} is not a number"))),
        };
        Self::new(hour, minute, second).map_err(fail)
    }
}

impl fmt::Display for LocalTime {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:02}:{:02}", self.hour, self.minute)?;
        if self.second.fract() == 0.0 {
            write!(f, ":{:02}", self.second as u32)
        } else {
            write!(f, ":{:06.3}", self.second)
        }
    }
}

impl Serialize for LocalTime {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(self)
    }
}

/// Reads the `HH:MM:SS[.sss]` text [`Serialize`] writes (a bake file's sun positions).
impl<'de> Deserialize<'de> for LocalTime {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        String::deserialize(d)?
            .parse()
            .map_err(serde::de::Error::custom)
    }
}

/// Everything that fixes the sun: when, where, and the air it shines through.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SunParams {
    /// Local civil date.
    pub date: CivilDate,
    /// Local wall-clock time.
    pub time: LocalTime,
    /// Local time minus UTC, hours (e.g. 3 for Moscow, −7 for Colorado in winter, 5.5 for India).
    pub utc_offset_h: f64,
    /// Geodetic latitude, degrees north.
    pub latitude_deg: f64,
    /// Longitude, degrees east.
    pub longitude_deg: f64,
    /// Observer's height above sea level, m.
    pub height_m: f64,
    /// Air pressure at the observer, hPa (refraction, Rayleigh depth).
    pub pressure_hpa: f64,
    /// Air temperature at the observer, °C (refraction).
    pub temperature_c: f64,
    /// ΔT = TT − UT1, s; `None` estimates it from the date (Espenak & Meeus polynomials).
    pub delta_t_s: Option<f64>,
    /// Atmospheric turbidity in Preetham's sense, 2 (very clear) to 10 (hazy).
    pub turbidity: f64,
}

/// The default place: Red Square, Moscow.
pub const MOSCOW: (f64, f64) = (55.7558, 37.6173);
/// The default date's year: fixed, so that a default run gives the same sun every year.
pub const DEFAULT_YEAR: i32 = 2026;
/// Turbidity range over which Preetham's fits hold.
pub const TURBIDITY: std::ops::RangeInclusive<f64> = 2.0..=10.0;

impl Default for SunParams {
    /// Moscow (55.7558 N, 37.6173 E, UTC+3), 21 June 2026, 12:00, sea level, standard air,
    /// turbidity 3 (a clear day).
    fn default() -> Self {
        Self {
            date: CivilDate {
                year: DEFAULT_YEAR,
                month: 6,
                day: 21,
            },
            time: LocalTime {
                hour: 12,
                minute: 0,
                second: 0.0,
            },
            utc_offset_h: 3.0,
            latitude_deg: MOSCOW.0,
            longitude_deg: MOSCOW.1,
            height_m: 0.0,
            pressure_hpa: atmosphere::STANDARD_PRESSURE_HPA,
            temperature_c: 15.0,
            delta_t_s: None,
            turbidity: 3.0,
        }
    }
}

fn check(name: &'static str, value: f64, ok: bool, reason: &'static str) -> Result<(), SunError> {
    if value.is_finite() && ok {
        Ok(())
    } else {
        Err(SunError::OutOfRange {
            name,
            value,
            reason,
        })
    }
}

impl SunParams {
    /// Refuses impossible values, naming the parameter and the allowed range.
    pub fn validate(&self) -> Result<(), SunError> {
        let p = self;
        check(
            "utc_offset_h",
            p.utc_offset_h,
            p.utc_offset_h.abs() <= 14.0,
            "time zones span UTC−14 to UTC+14 hours",
        )?;
        check(
            "latitude_deg",
            p.latitude_deg,
            p.latitude_deg.abs() <= 90.0,
            "latitude is −90 to 90 degrees",
        )?;
        check(
            "longitude_deg",
            p.longitude_deg,
            p.longitude_deg.abs() <= 180.0,
            "longitude is −180 to 180 degrees",
        )?;
        check(
            "height_m",
            p.height_m,
            (-500.0..=9000.0).contains(&p.height_m),
            "height is −500 to 9000 m (Dead Sea to Everest)",
        )?;
        check(
            "pressure_hpa",
            p.pressure_hpa,
            p.pressure_hpa > 0.0 && p.pressure_hpa <= 1100.0,
            "air pressure is above 0 and at most 1100 hPa",
        )?;
        check(
            "temperature_c",
            p.temperature_c,
            (-90.0..=60.0).contains(&p.temperature_c),
            "air temperature is −90 to 60 °C",
        )?;
        if let Some(dt) = p.delta_t_s {
            check(
                "delta_t_s",
                dt,
                dt.abs() <= 10_000.0,
                "ΔT is within ±10 000 s for the supported years",
            )?;
        }
        check(
            "turbidity",
            p.turbidity,
            TURBIDITY.contains(&p.turbidity),
            "turbidity is 2 (very clear) to 10 (hazy)",
        )?;
        // The constructors check these; a struct literal may not have used them.
        CivilDate::new(p.date.year, p.date.month, p.date.day).map_err(|reason| SunError::Date {
            input: p.date.to_string(),
            reason,
        })?;
        LocalTime::new(p.time.hour, p.time.minute, p.time.second).map_err(|reason| {
            SunError::Time {
                input: p.time.to_string(),
                reason,
            }
        })?;
        Ok(())
    }

    /// The instant as a Julian day of Universal Time: local date and time less the offset, so
    /// any two (local time, offset) pairs naming the same instant give the same number.
    pub fn julian_day_ut(&self) -> f64 {
        self.date.julian_day_at_midnight() + self.time.day_fraction() - self.utc_offset_h / 24.0
    }

    /// ΔT used: the given one, or the estimate for the date.
    pub fn delta_t(&self) -> Result<f64, SunError> {
        match self.delta_t_s {
            Some(dt) => Ok(dt),
            None => {
                let decimal_year =
                    f64::from(self.date.year) + (f64::from(self.date.month) - 0.5) / 12.0;
                solar_positioning::delta_t::estimate(decimal_year)
                    .map_err(|e| SunError::Position(e.to_string()))
            }
        }
    }
}

/// The sun for one place and instant. Serialises to the JSON object of `weavelight sun`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sun {
    /// Topocentric elevation without refraction, degrees.
    pub elevation_deg: f64,
    /// Elevation as seen, with atmospheric refraction, degrees.
    pub apparent_elevation_deg: f64,
    /// Azimuth clockwise from north, degrees in [0, 360).
    pub azimuth_deg: f64,
    /// Apparent (refracted) topocentric zenith angle, `90° − apparent_elevation_deg`: SPA's
    /// "topocentric zenith angle" output.
    pub zenith_deg: f64,
    /// Kasten–Young relative air mass; `None` (null) when the sun is below the horizon.
    pub air_mass: Option<f64>,
    /// The sun's apparent geocentric declination, degrees.
    pub declination_deg: f64,
    /// Sun–Earth distance, AU.
    pub distance_au: f64,
    /// Broadband direct normal irradiance, W/m²; 0 below the horizon.
    pub irradiance_w_m2: f64,
    /// Direct normal illuminance of the visible beam, lux (683 lm/W · ∫ E ȳ dλ).
    pub illuminance_lux: f64,
    /// Linear-sRGB colour whose luminance equals `irradiance_w_m2`; 0 below the horizon.
    pub rgb: [f64; 3],
    /// Whether the centre of the apparent sun is above the horizon.
    pub above_horizon: bool,
}

impl Sun {
    /// The sun for `params`, whether above the horizon or not (below it, it gives no light).
    pub fn compute(params: &SunParams) -> Result<Sun, SunError> {
        params.validate()?;
        let position_error = |e: solar_positioning::Error| SunError::Position(e.to_string());
        let delta_t = params.delta_t()?;
        let instant = JulianDate::new(params.julian_day_ut(), delta_t).map_err(position_error)?;
        let prepared = SolarPositions::new()
            .for_time_from_julian(instant)
            .map_err(position_error)?;
        let location = Location {
            latitude: params.latitude_deg,
            longitude: params.longitude_deg,
        };
        let refraction = RefractionCorrection::new(params.pressure_hpa, params.temperature_c)
            .map_err(position_error)?;
        let geometric = prepared
            .at(location, params.height_m, None)
            .map_err(position_error)?;
        let apparent = prepared
            .at(location, params.height_m, Some(refraction))
            .map_err(position_error)?;

        let distance_au = earth_sun_distance_au(instant.julian_ephemeris_day());
        let zenith_deg = apparent.zenith_angle();
        let above_horizon = zenith_deg < 90.0;
        let air_mass = above_horizon
            .then(|| atmosphere::kasten_young_air_mass(zenith_deg))
            .flatten();
        let (irradiance_w_m2, illuminance_lux, rgb) = match air_mass {
            Some(m) => beam(params, m, distance_au),
            None => (0.0, 0.0, [0.0; 3]),
        };
        Ok(Sun {
            elevation_deg: geometric.elevation_angle(),
            apparent_elevation_deg: apparent.elevation_angle(),
            azimuth_deg: apparent.azimuth(),
            zenith_deg,
            air_mass,
            declination_deg: prepared.declination(),
            distance_au,
            irradiance_w_m2,
            illuminance_lux,
            rgb,
            above_horizon,
        })
    }

    /// The sun for `params`, refused when it is below the horizon: a sun-lit render needs one.
    pub fn lighting(params: &SunParams) -> Result<Sun, SunError> {
        let sun = Self::compute(params)?;
        if sun.above_horizon {
            Ok(sun)
        } else {
            Err(SunError::BelowHorizon {
                depth_deg: -sun.apparent_elevation_deg,
                latitude_deg: params.latitude_deg,
                longitude_deg: params.longitude_deg,
                date: params.date,
                time: params.time,
                utc_offset_h: params.utc_offset_h,
            })
        }
    }

    /// Unit vector from the scene towards the apparent sun, scene frame x east, y north, z up.
    pub fn direction(&self) -> DVec3 {
        let (sin_az, cos_az) = self.azimuth_deg.to_radians().sin_cos();
        let (sin_el, cos_el) = self.apparent_elevation_deg.to_radians().sin_cos();
        DVec3::new(sin_az * cos_el, cos_az * cos_el, sin_el)
    }

    /// Irradiance on the horizontal fabric plane, W/m²: `irradiance_w_m2 · sin(elevation)`.
    pub fn horizontal_irradiance_w_m2(&self) -> f64 {
        self.irradiance_w_m2 * self.direction().z.max(0.0)
    }
}

/// Broadband irradiance, illuminance and colour of the beam after `air_mass` atmospheres.
fn beam(params: &SunParams, air_mass: f64, distance_au: f64) -> (f64, f64, [f64; 3]) {
    let inverse_square = distance_au.powi(-2);
    let irradiance = atmosphere::meinel_direct_normal(
        spectrum::SOLAR_CONSTANT_W_M2 * inverse_square,
        air_mass,
        params.height_m / 1000.0,
    );
    let transmitted: [f64; spectrum::SAMPLES] = std::array::from_fn(|i| {
        let lambda = spectrum::wavelength_nm(i);
        spectrum::extraterrestrial_w_m2_nm(lambda)
            * inverse_square
            * atmosphere::spectral_transmittance(
                lambda,
                air_mass,
                params.pressure_hpa,
                params.turbidity,
            )
    });
    let illuminance = spectrum::KM_LM_PER_W * spectrum::tristimulus(&transmitted)[1];
    let rgb = spectrum::srgb_with_luminance(&transmitted, irradiance);
    (irradiance, illuminance, rgb)
}

/// Sun–Earth distance in AU at Julian ephemeris day `jde`, from the sun's equation of centre
/// (Meeus, "Astronomical Algorithms", ch. 25, low-accuracy method: within 1e-4 AU of VSOP87,
/// i.e. 0.02 % in irradiance).
pub fn earth_sun_distance_au(jde: f64) -> f64 {
    let t = (jde - 2_451_545.0) / 36_525.0;
    let m = (357.529_11 + t * (35_999.050_29 - 0.000_153_7 * t)).to_radians();
    let e = 0.016_708_634 - t * (0.000_042_037 + 0.000_000_126_7 * t);
    let c = ((1.914_602 - t * (0.004_817 + 0.000_014 * t)) * m.sin()
        + (0.019_993 - 0.000_101 * t) * (2.0 * m).sin()
        + 0.000_289 * (3.0 * m).sin())
    .to_radians();
    1.000_001_018 * (1.0 - e * e) / (1.0 + e * (m + c).cos())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn julian_day_matches_meeus_and_nrel() {
        // J2000.0 is JD 2451545.0; Meeus example 7.a: 1957 October 4.81 = JD 2436116.31.
        let j2000 = CivilDate::new(2000, 1, 1).unwrap().julian_day_at_midnight() + 0.5;
        assert_eq!(j2000, 2_451_545.0);
        let sputnik = CivilDate::new(1957, 10, 4)
            .unwrap()
            .julian_day_at_midnight()
            + 0.81;
        assert!((sputnik - 2_436_116.31).abs() < 1e-9);
        // NREL's SPA test case: 2003-10-17 12:30:30 at UTC−7 is JD 2452930.312847.
        let p = SunParams {
            date: CivilDate::new(2003, 10, 17).unwrap(),
            time: LocalTime::new(12, 30, 30.0).unwrap(),
            utc_offset_h: -7.0,
            ..SunParams::default()
        };
        assert!((p.julian_day_ut() - 2_452_930.312_847).abs() < 1e-6);
    }

    #[test]
    fn dates_and_times_parse_and_refuse_with_reasons() {
        assert_eq!(
            "2024-02-29".parse::<CivilDate>().unwrap(),
            CivilDate::new(2024, 2, 29).unwrap()
        );
        for (bad, why) in [
            ("2023-02-29", "day 29 is not 1–28"),
            ("2023-13-01", "month 13"),
            ("2023-6", "three fields"),
            ("20x3-06-01", "not a number"),
            ("1200-06-01", "outside 1583–2999"),
        ] {
            let err = bad.parse::<CivilDate>().unwrap_err().to_string();
            assert!(err.contains(why), "{bad}: {err}");
        }
        assert_eq!(
            "17:05".parse::<LocalTime>().unwrap(),
            LocalTime::new(17, 5, 0.0).unwrap()
        );
        assert_eq!("07:05:09.5".parse::<LocalTime>().unwrap().second, 9.5);
        for bad in [
            "24:00",
            "12:60",
            "12:00:60",
            "12",
            "1:2:3:4",
            "-1:00",
            "12:00:nan",
            "+1:00",
        ] {
            assert!(bad.parse::<LocalTime>().is_err(), "{bad}");
        }
        assert_eq!(LocalTime::new(7, 5, 9.0).unwrap().to_string(), "07:05:09");
    }

    #[test]
    fn impossible_parameters_are_refused_by_name() {
        let bad = [
            SunParams {
                latitude_deg: 91.0,
                ..SunParams::default()
            },
            SunParams {
                longitude_deg: f64::NAN,
                ..SunParams::default()
            },
            SunParams {
                utc_offset_h: 14.5,
                ..SunParams::default()
            },
            SunParams {
                turbidity: 1.0,
                ..SunParams::default()
            },
            SunParams {
                pressure_hpa: 0.0,
                ..SunParams::default()
            },
        ];
        let names = [
            "latitude_deg",
            "longitude_deg",
            "utc_offset_h",
            "turbidity",
            "pressure_hpa",
        ];
        for (p, name) in bad.iter().zip(names) {
            let err = Sun::compute(p).unwrap_err().to_string();
            assert!(err.starts_with(name), "{err}");
        }
    }

    #[test]
    fn direction_is_a_unit_vector_with_azimuth_from_north() {
        let mut sun = Sun::compute(&SunParams::default()).unwrap();
        assert!((sun.direction().length() - 1.0).abs() < 1e-12);
        sun.azimuth_deg = 90.0;
        sun.apparent_elevation_deg = 30.0;
        let d = sun.direction();
        assert!(
            (d - DVec3::new(0.75f64.sqrt(), 0.0, 0.5)).length() < 1e-12,
            "{d}"
        );
    }

    #[test]
    fn earth_is_nearest_the_sun_in_january() {
        let jd = |m, d| CivilDate::new(2026, m, d).unwrap().julian_day_at_midnight();
        let (perihelion, aphelion) = (
            earth_sun_distance_au(jd(1, 3)),
            earth_sun_distance_au(jd(7, 4)),
        );
        assert!((perihelion - 0.98329).abs() < 2e-4, "{perihelion}");
        assert!((aphelion - 1.01670).abs() < 2e-4, "{aphelion}");
    }
}
