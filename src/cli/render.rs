//! `weavelight render`: the fabric in sunlight, as linear EXR (with L1, L2, L3, yarn id,
//! depth and normal layers) and an sRGB PNG preview, for one or more times of day and views.
//!
//! Until the bake lands, light is [`DirectSunLight`]: the paper's L1 per hit, L2 = L3 = 0.
//! Rendering a BAKE file (the full L1 + L2 + L3 from `light`) is wired in at
//! [`Input::Bake`] when it exists.
//!
//! Preview exposure (unless `--exposure` is given): the gain that maps the 99th percentile of
//! the brightest channel over the pixels that see a yarn to 1, so that all but the brightest
//! highlights are unclipped; in whole EXR terms, `exposure = −log2(p99)` stops.

use super::GlobalArgs;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{CivilDate, DEFAULT_YEAR, LocalTime, Sun, SunParams};
use weavelight::rays::{RayBackend, select};
use weavelight::render::camera::{Camera, View};
use weavelight::render::direct::DirectSunLight;
use weavelight::render::image::{LinearImage, write_exr, write_png_preview};
use weavelight::render::integrator::{self, RenderSettings};
use weavelight::weave::{self, Fabric};

/// Defaults: Moscow (55.7558 N, 37.6173 E, UTC+3) on 21 June 2026 at 12:00, oblique view,
/// 1024 × 1024, one sample per pixel.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Weave file (`.toml` or `.wif`) to render; a BAKE file once the bake exists.
    #[arg(value_name = "WEAVE|BAKE")]
    pub input: PathBuf,
    /// Local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Local wall-clock time, HH:MM or HH:MM:SS (ignored when --times is given).
    #[arg(long, value_name = "HH:MM[:SS]", default_value = "12:00")]
    pub time: LocalTime,
    /// Several local times, comma-separated, e.g. 12:00,17:00: one image per time and view.
    #[arg(long, value_delimiter = ',', value_name = "HH:MM,…")]
    pub times: Option<Vec<LocalTime>>,
    /// Latitude in degrees, north positive, −90 to 90.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 55.7558,
        allow_negative_numbers = true
    )]
    pub lat: f64,
    /// Longitude in degrees, east positive, −180 to 180.
    #[arg(
        long,
        value_name = "DEG",
        default_value_t = 37.6173,
        allow_negative_numbers = true
    )]
    pub lon: f64,
    /// Local time minus UTC in hours, −14 to 14.
    #[arg(
        long,
        value_name = "H",
        default_value_t = 3.0,
        allow_negative_numbers = true
    )]
    pub utc_offset: f64,
    /// Viewpoints, comma-separated: `top` (straight down) and/or `oblique` (45° from the south).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "oblique")]
    pub view: Vec<ViewArg>,
    /// Parallel projection instead of the 30° pinhole.
    #[arg(long)]
    pub orthographic: bool,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub width: usize,
    /// Image height in pixels.
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub height: usize,
    /// Samples per pixel: 1 traces pixel centres; more are stratified with a fixed seed.
    #[arg(long, default_value_t = 1, value_name = "N")]
    pub spp: usize,
    /// Seed of the sub-pixel sample pattern.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Ray backend for camera and shadow rays [default: embree-curve when built in, else
    /// obvhs-segments].
    #[arg(long, value_name = "NAME")]
    pub backend: Option<String>,
    /// PNG preview exposure in stops [default: automatic: the 99th percentile of the
    /// brightest channel over pixels that see a yarn maps to 1]. The EXR is never scaled.
    #[arg(long, value_name = "STOPS", allow_negative_numbers = true)]
    pub exposure: Option<f32>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Print one JSON object (files written, suns, timings) instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ViewArg {
    /// Straight down, north up.
    Top,
    /// From the south, 45° above the fabric.
    Oblique,
}

impl From<ViewArg> for View {
    fn from(v: ViewArg) -> Self {
        match v {
            ViewArg::Top => View::Top,
            ViewArg::Oblique => View::Oblique,
        }
    }
}

/// What the command renders from.
enum Input {
    /// A weave: geometry built here, direct light only.
    Weave(Fabric),
    // Bake(bake::Bake): a baked fabric — geometry and the `light` stage's full L1 + L2 + L3.
}

#[derive(Serialize)]
struct Report {
    input: PathBuf,
    weave: String,
    backend: &'static str,
    light: &'static str,
    width: usize,
    height: usize,
    samples_per_pixel: usize,
    threads: usize,
    load_s: f64,
    geometry_s: f64,
    backend_build_s: f64,
    images: Vec<ImageReport>,
    total_s: f64,
}

#[derive(Serialize)]
struct ImageReport {
    exr: PathBuf,
    png: PathBuf,
    date: String,
    time: String,
    view: &'static str,
    sun_elevation_deg: f64,
    sun_azimuth_deg: f64,
    exposure_stops: f32,
    render_s: f64,
    write_s: f64,
}

/// The default backend: Embree's round curves when this build has them, else the pure-Rust BVH.
fn default_backend() -> &'static str {
    ["embree-curve", "obvhs-segments"]
        .into_iter()
        .find(|name| select::info(name).is_ok())
        .expect("obvhs-segments is always built")
}

fn load_input(path: &Path) -> anyhow::Result<Input> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("toml" | "wif") => Ok(Input::Weave(weave::load(path)?)),
        Some("safetensors" | "bake") => bail!(
            "{}: rendering a bake is not available yet (the bake stage has not landed); \
             render the weave file instead",
            path.display()
        ),
        _ => bail!(
            "{}: expected a weave file (.toml, .wif) or a bake",
            path.display()
        ),
    }
}

/// The preview's exposure in stops by the rule in the module docs; 0 for an empty image.
pub fn auto_exposure_stops(image: &LinearImage) -> f32 {
    let ids = image.channel("yarn_id.Y");
    let mut brightest: Vec<f32> = image
        .rgb()
        .iter()
        .enumerate()
        .filter(|(i, _)| ids.is_none_or(|ids| ids[*i] >= 0.0))
        .map(|(_, p)| p[0].max(p[1]).max(p[2]))
        .filter(|v| v.is_finite() && *v > 0.0)
        .collect();
    if brightest.is_empty() {
        return 0.0;
    }
    let k = ((brightest.len() - 1) as f64 * 0.99).round() as usize;
    let (_, p99, _) = brightest.select_nth_unstable_by(k, f32::total_cmp);
    -p99.log2()
}

fn seconds(since: Instant) -> f64 {
    since.elapsed().as_secs_f64()
}

pub fn run(args: RenderArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    anyhow::ensure!(args.spp >= 1, "--spp must be at least 1");
    let Input::Weave(fabric) = load_input(&args.input)?;
    let load_s = seconds(start);
    let weave_name = args
        .input
        .file_stem()
        .map_or_else(|| "fabric".to_owned(), |s| s.to_string_lossy().into_owned());

    let times = args.times.clone().unwrap_or_else(|| vec![args.time]);
    let date = args.date.unwrap_or(CivilDate {
        year: DEFAULT_YEAR,
        month: 6,
        day: 21,
    });
    // Every sun first: a time with the sun down is refused before any work is done.
    let suns = times
        .iter()
        .map(|&time| {
            let params = SunParams {
                date,
                time,
                utc_offset_h: args.utc_offset,
                latitude_deg: args.lat,
                longitude_deg: args.lon,
                ..SunParams::default()
            };
            Sun::lighting(&params)
                .map(|sun| (params, sun))
                .with_context(|| format!("cannot render {time}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;

    let t = Instant::now();
    let options = GeometryOptions::default();
    let geometry = FabricGeometry::build(&fabric, &options)
        .with_context(|| format!("building the geometry of {}", args.input.display()))?;
    let geometry_s = seconds(t);
    let t = Instant::now();
    let backend_name = args.backend.as_deref().unwrap_or(default_backend());
    let backend: Box<dyn RayBackend> = select::backends(geometry.tubes(), &[backend_name])?
        .pop()
        .expect("one backend asked for");
    let backend_build_s = seconds(t);

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (lo, hi) = geometry.bounds();
    let bounds = (lo.as_dvec3(), hi.as_dvec3());
    let settings = RenderSettings {
        samples_per_pixel: args.spp,
        seed: args.seed,
    };
    let mut images = Vec::new();
    for (params, sun) in &suns {
        let light = DirectSunLight::new(&fabric, &geometry, backend.as_ref(), sun)?;
        for &view in &args.view {
            let view = View::from(view);
            let camera = Camera::framing(view, bounds, args.orthographic, args.width, args.height)?;
            let progress = if global.quiet || args.json {
                ProgressBar::hidden()
            } else {
                ProgressBar::new(args.height as u64).with_style(
                    ProgressStyle::with_template("{msg:>14} {bar:30} {pos}/{len} rows {elapsed}")
                        .expect("valid template"),
                )
            };
            progress.set_message(format!("{} {}", params.time, view.name()));
            let t = Instant::now();
            let mut image = integrator::render(
                &camera,
                &geometry,
                backend.as_ref(),
                &light,
                &settings,
                &|| progress.inc(1),
            )?;
            let render_s = seconds(t);
            progress.finish_and_clear();

            let t = Instant::now();
            let metadata = [
                ("weavelight/weave", fabric.name.clone()),
                ("weavelight/weave_file", args.input.display().to_string()),
                ("weavelight/date", params.date.to_string()),
                ("weavelight/time", params.time.to_string()),
                ("weavelight/utc_offset_h", params.utc_offset_h.to_string()),
                ("weavelight/latitude_deg", params.latitude_deg.to_string()),
                ("weavelight/longitude_deg", params.longitude_deg.to_string()),
                (
                    "weavelight/sun_elevation_deg",
                    sun.apparent_elevation_deg.to_string(),
                ),
                ("weavelight/sun_azimuth_deg", sun.azimuth_deg.to_string()),
                (
                    "weavelight/sun_irradiance_w_m2",
                    sun.irradiance_w_m2.to_string(),
                ),
                ("weavelight/view", view.name().to_owned()),
                (
                    "weavelight/light",
                    "direct sun (L1 only; L2 = L3 = 0)".to_owned(),
                ),
                ("weavelight/backend", backend.name().to_owned()),
                ("weavelight/samples_per_pixel", args.spp.to_string()),
                ("weavelight/seed", args.seed.to_string()),
                ("weavelight/geometry", format!("{options:?}")),
                (
                    "weavelight/units",
                    "W/(m² sr), linear sRGB (Rec. 709, D65)".to_owned(),
                ),
            ];
            for (key, value) in &metadata {
                image.set_metadata(key, value)?;
            }
            let stem = format!(
                "{weave_name}-{:02}{:02}-{}",
                params.time.hour,
                params.time.minute,
                view.name()
            );
            let exr = args.out.join(format!("{stem}.exr"));
            let png = args.out.join(format!("{stem}.png"));
            write_exr(&exr, &image)?;
            let exposure_stops = args.exposure.unwrap_or_else(|| auto_exposure_stops(&image));
            write_png_preview(&png, &image, exposure_stops)?;
            let write_s = seconds(t);
            if !args.json && !global.quiet {
                println!(
                    "{}  sun {:.1}° up, azimuth {:.1}°  {:.2} s  (preview {:+.2} stops)",
                    exr.display(),
                    sun.apparent_elevation_deg,
                    sun.azimuth_deg,
                    render_s,
                    exposure_stops
                );
            }
            images.push(ImageReport {
                exr,
                png,
                date: params.date.to_string(),
                time: params.time.to_string(),
                view: view.name(),
                sun_elevation_deg: sun.apparent_elevation_deg,
                sun_azimuth_deg: sun.azimuth_deg,
                exposure_stops,
                render_s,
                write_s,
            });
        }
    }
    if args.json {
        let report = Report {
            input: args.input.clone(),
            weave: fabric.name.clone(),
            backend: backend.name(),
            light: "direct-sun",
            width: args.width,
            height: args.height,
            samples_per_pixel: args.spp,
            threads: rayon::current_num_threads(),
            load_s,
            geometry_s,
            backend_build_s,
            images,
            total_s: seconds(start),
        };
        println!(
            "{}",
            serde_json::to_string(&report).context("writing JSON")?
        );
    }
    Ok(())
}
