//! `weavelight sun`: where the sun stands, how strong and what colour, for a date, time and place.

use super::GlobalArgs;
use clap::Args;
use serde::Serialize;
use weavelight::light::sky::{Sky, SkyParams};
use weavelight::light::sun::{
    CivilDate, DEFAULT_YEAR, LocalTime, Sun, SunError, SunParams, spectrum,
};

/// Defaults: Moscow (55.7558 N, 37.6173 E, UTC+3), 21 June 2026 (a fixed year, so a default run
/// is reproducible), 12:00, sea level, standard air, a clear sky.
#[derive(Args, Debug)]
pub struct SunArgs {
    /// Local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Local wall-clock time, HH:MM or HH:MM:SS (seconds may have a fraction).
    #[arg(long, value_name = "HH:MM[:SS]", default_value = "12:00")]
    pub time: LocalTime,
    #[command(flatten)]
    pub place: super::PlaceArgs,
    /// Observer's height above sea level, metres.
    #[arg(
        long,
        value_name = "M",
        default_value_t = 0.0,
        allow_negative_numbers = true
    )]
    pub height: f64,
    /// Air pressure at the observer, hPa (refraction and Rayleigh scattering).
    #[arg(long, value_name = "HPA", default_value_t = 1013.25)]
    pub pressure: f64,
    /// Air temperature at the observer, °C (refraction).
    #[arg(
        long,
        value_name = "C",
        default_value_t = 15.0,
        allow_negative_numbers = true
    )]
    pub temperature: f64,
    /// ΔT = TT − UT1 in seconds [default: estimated from the date].
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub delta_t: Option<f64>,
    /// Also describe the clear sky over this sun (an error when the sun is down).
    #[arg(long)]
    pub sky: bool,
    #[command(flatten)]
    pub sky_model: super::SkyModelArgs,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

impl SunArgs {
    fn params(&self) -> SunParams {
        let date = self.date.unwrap_or(CivilDate {
            year: DEFAULT_YEAR,
            month: 6,
            day: 21,
        });
        SunParams {
            date,
            time: self.time,
            utc_offset_h: self.place.utc_offset_h(date, self.time),
            latitude_deg: self.place.lat,
            longitude_deg: self.place.lon,
            height_m: self.height,
            pressure_hpa: self.pressure,
            temperature_c: self.temperature,
            delta_t_s: self.delta_t,
            turbidity: self.place.turbidity,
        }
    }
}

/// The JSON object: the sun's fields at top level, then the inputs that produced it.
#[derive(Serialize)]
struct Report {
    #[serde(flatten)]
    sun: Sun,
    direction: [f64; 3],
    horizontal_irradiance_w_m2: f64,
    delta_t_s: f64,
    #[serde(skip_serializing_if = "Option::is_none")]
    sky: Option<SkyReport>,
    params: SunParams,
}

/// The sky's summary, on the sun's scale (linear sRGB, W/m² and W/m²/sr).
#[derive(Serialize)]
struct SkyReport {
    model: &'static str,
    ground_albedo: f64,
    zenith_luminance_cd_m2: f64,
    zenith_rgb: [f64; 3],
    horizontal_irradiance_rgb: [f64; 3],
    horizontal_illuminance_lux: f64,
    ambient_rgb: [f64; 3],
}

impl SkyReport {
    fn new(sun: &Sun, turbidity: f64, params: &SkyParams) -> anyhow::Result<Self> {
        let sky = Sky::new(sun, turbidity, params)?;
        let up = glam::DVec3::Z;
        let horizontal = sky.horizontal_irradiance();
        Ok(Self {
            model: params.model.name(),
            ground_albedo: params.ground_albedo,
            zenith_luminance_cd_m2: sky.yxy(up).map_or(0.0, |[y, _, _]| y),
            zenith_rgb: sky.radiance(up),
            horizontal_irradiance_rgb: horizontal,
            horizontal_illuminance_lux: spectrum::luminance(horizontal) * sun.illuminance_lux
                / sun.irradiance_w_m2,
            ambient_rgb: sky.ambient_radiance(),
        })
    }
}

/// The flag that sets a `SunParams` field, to name it in errors.
fn flag_of(field: &str) -> &'static str {
    match field {
        "utc_offset_h" => "--utc-offset",
        "latitude_deg" => "--lat",
        "longitude_deg" => "--lon",
        "height_m" => "--height",
        "pressure_hpa" => "--pressure",
        "temperature_c" => "--temperature",
        "delta_t_s" => "--delta-t",
        "turbidity" => "--turbidity",
        _ => "input",
    }
}

pub fn run(args: SunArgs, _global: &GlobalArgs) -> anyhow::Result<()> {
    let params = args.params();
    let sun = Sun::compute(&params).map_err(|err| match &err {
        SunError::OutOfRange { name, .. } => {
            anyhow::Error::new(err.clone()).context(format!("{} is refused", flag_of(name)))
        }
        _ => anyhow::Error::new(err),
    })?;
    let report = Report {
        sun,
        direction: sun.direction().to_array(),
        horizontal_irradiance_w_m2: sun.horizontal_irradiance_w_m2(),
        delta_t_s: params.delta_t()?,
        sky: if args.sky {
            Some(SkyReport::new(
                &sun,
                params.turbidity,
                &args.sky_model.params(),
            )?)
        } else {
            None
        },
        params,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    print_text(&report);
    Ok(())
}

/// The text report: where the sun stands, how strong and what colour (and the sky's light).
fn print_text(report: &Report) {
    let (p, sun) = (&report.params, &report.sun);
    println!(
        "sun at {}° {}, {}° {} on {} {} UTC{:+} (ΔT {:.1} s)",
        p.latitude_deg.abs(),
        if p.latitude_deg >= 0.0 { "N" } else { "S" },
        p.longitude_deg.abs(),
        if p.longitude_deg >= 0.0 { "E" } else { "W" },
        p.date,
        p.time,
        p.utc_offset_h,
        report.delta_t_s
    );
    println!("  elevation           {:9.4}° geometric", sun.elevation_deg);
    println!(
        "                      {:9.4}° apparent (refracted)",
        sun.apparent_elevation_deg
    );
    println!(
        "  azimuth             {:9.4}° clockwise from north",
        sun.azimuth_deg
    );
    println!("  zenith              {:9.4}° apparent", sun.zenith_deg);
    if !sun.above_horizon {
        println!("  the sun is below the horizon: no direct light");
        return;
    }
    let [x, y, z] = report.direction;
    println!("  direction           ({x:.4}, {y:.4}, {z:.4})  x east, y north, z up");
    println!(
        "  air mass            {:9.3}",
        sun.air_mass.unwrap_or(f64::NAN)
    );
    println!(
        "  direct normal       {:9.1} W/m²  ({:.0} lx)",
        sun.irradiance_w_m2, sun.illuminance_lux
    );
    println!(
        "  on the fabric plane {:9.1} W/m²",
        report.horizontal_irradiance_w_m2
    );
    let [r, g, b] = sun.rgb;
    println!("  colour (linear sRGB, luminance = W/m²)  ({r:.1}, {g:.1}, {b:.1})");
    if let Some(sky) = &report.sky {
        let [r, g, b] = sky.horizontal_irradiance_rgb;
        println!(
            "  sky ({})  zenith {:.0} cd/m², {:.0} lx on the fabric plane",
            sky.model, sky.zenith_luminance_cd_m2, sky.horizontal_illuminance_lux
        );
        println!("                      irradiance (linear sRGB, W/m²)  ({r:.1}, {g:.1}, {b:.1})");
    }
}
