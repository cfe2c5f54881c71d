//! `weavelight render`: the fabric in sunlight, as linear EXR (with L1, L2, L3, yarn id,
//! depth and normal layers) and an sRGB PNG preview, for one or more times of day and views.
//!
//! Light is the bake's [`BakedLighting`](weavelight::light::radiance::BakedLighting): L1
//! (Phong, shadowed), L2 (subsurface) and L3 (one bounce between yarns). A WEAVE is baked in
//! memory first (one `bake::bake` for all times, the same defaults as `weavelight bake`); a
//! BAKE file is loaded and checked against its weave file, and a stale one is refused.
//! `--direct-only` skips the bake and shades L1 alone ([`DirectSunLight`]), for quick looks.
//! `--method reference` path-traces the same scene without tables instead
//! (`super::render_reference`).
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
use weavelight::bake::{self, BakeParams, SunPosition, store};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::SurfaceRadiance;
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::radiance::BakedLighting;
use weavelight::light::sun::{CivilDate, LocalTime, SunParams};
use weavelight::rays::{RayBackend, select};
use weavelight::render::camera::{Camera, View};
use weavelight::render::direct::DirectSunLight;
use weavelight::render::image::{LinearImage, write_exr, write_png_preview};
use weavelight::render::integrator::{self, RenderSettings};
use weavelight::weave;

/// Defaults: Moscow (55.7558 N, 37.6173 E, UTC+3) on 21 June 2026 at 12:00, oblique view,
/// 1024 × 1024, one sample per pixel.
#[derive(Args, Debug)]
pub struct RenderArgs {
    /// Weave file (`.toml` or `.wif`), baked in memory first, or a bake file
    /// (`.safetensors`/`.bake`, from `weavelight bake`) whose weave file is unchanged.
    #[arg(value_name = "WEAVE|BAKE")]
    pub input: PathBuf,
    /// Local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Local wall-clock time, HH:MM or HH:MM:SS [default: 12:00 for a WEAVE, every baked
    /// time for a BAKE] (ignored when --times is given).
    #[arg(long, value_name = "HH:MM[:SS]")]
    pub time: Option<LocalTime>,
    /// Several local times, comma-separated, e.g. 12:00,17:00: one image per time and view.
    #[arg(long, value_delimiter = ',', value_name = "HH:MM,…")]
    pub times: Option<Vec<LocalTime>>,
    #[command(flatten)]
    pub place: super::PlaceArgs,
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
    /// Samples per pixel: 1 traces pixel centres; more are stratified with a fixed seed (with
    /// --method reference: camera paths per pixel, at least 2 for a standard error).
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
    /// Shade L1 only (direct sun, shadowed; L2 = L3 = 0) without baking: quick, for a WEAVE.
    #[arg(long)]
    pub direct_only: bool,
    /// How light is computed: `baked` (the paper's method: L1 + L2 + L3 from the bake's
    /// tables) or `reference` (volumetric path tracing of the same scene with no tables, the
    /// truth the bake approximates, with a standard-error layer; WEAVE input only).
    #[arg(long, value_enum, default_value = "baked")]
    pub method: Method,
    /// Reference: air hops a path may make between yarns (1 is what the bake's L3 models).
    #[arg(long, value_name = "N", default_value_t = weavelight::render::reference::DEFAULT_MAX_BOUNCES)]
    pub max_bounces: u32,
    /// Bake: shadow-mask and L2/L3 grid cell size, mm (WEAVE input).
    #[arg(long, value_name = "MM", default_value_t = BakeParams::default().uv_spacing_mm)]
    pub uv_spacing: f64,
    /// Bake: photons per incident direction of each material's BSSRDF F (WEAVE input).
    #[arg(long, value_name = "N", default_value_t = bake::DEFAULT_BAKE_PHOTONS)]
    pub photons: u64,
    /// Bake: stratified hemisphere rays per L2-grid cell for L3, 0 for none (WEAVE input).
    #[arg(long, value_name = "N", default_value_t = InterreflectionParams::default().rays_per_cell)]
    pub l3_rays: u32,
    /// Bake: seed of L3's random streams (WEAVE input).
    #[arg(long, value_name = "N", default_value_t = 1)]
    pub l3_seed: u64,
    /// Bake (WEAVE input): sharing tables along the weave's repeat.
    #[command(flatten)]
    pub repeat: super::bake::RepeatArgs,
    /// Bake: directory caching each material's F between runs (WEAVE input).
    #[arg(
        long,
        value_name = "DIR",
        env = "WEAVELIGHT_CACHE_DIR",
        default_value = ".weavelight-cache"
    )]
    pub cache_dir: PathBuf,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Print one JSON object (files written, suns, timings) instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Method {
    /// Bake the lighting tables (or read a bake), then look them up per camera hit.
    Baked,
    /// Brute-force volumetric path tracing, no tables (`render::reference`).
    Reference,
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
    bake_s: f64,
    bake_params: Option<BakeParams>,
    geometry_s: f64,
    backend_build_s: f64,
    images: Vec<ImageReport>,
    total_s: f64,
}

/// One written image in `--json` (the reference's report adds its own fields to it).
#[derive(Serialize)]
pub(super) struct ImageReport {
    pub(super) exr: PathBuf,
    pub(super) png: PathBuf,
    pub(super) date: String,
    pub(super) time: String,
    pub(super) view: &'static str,
    pub(super) sun_elevation_deg: f64,
    pub(super) sun_azimuth_deg: f64,
    pub(super) exposure_stops: f32,
    pub(super) render_s: f64,
    pub(super) write_s: f64,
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

/// What the command renders from, by the file's extension.
enum InputKind {
    Weave,
    Bake,
}

fn input_kind(path: &Path) -> anyhow::Result<InputKind> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("toml" | "wif") => Ok(InputKind::Weave),
        Some("safetensors" | "bake") => Ok(InputKind::Bake),
        _ => bail!(
            "{}: expected a weave file (.toml, .wif) or a bake (.safetensors, .bake)",
            path.display()
        ),
    }
}

pub(crate) const NOON: LocalTime = LocalTime {
    hour: 12,
    minute: 0,
    second: 0.0,
};

/// The sun positions a WEAVE is rendered under, refused below the horizon before any work.
pub(super) fn weave_suns(args: &RenderArgs) -> anyhow::Result<Vec<SunPosition>> {
    let times = args
        .times
        .clone()
        .unwrap_or_else(|| vec![args.time.unwrap_or(NOON)]);
    let suns: Vec<SunParams> = times
        .iter()
        .map(|&time| args.place.sun_params(args.date, time))
        .collect();
    bake::sun_positions(&suns).context("cannot render")
}

/// The baked times of `bake` that `args` asks for (all by default); a time not baked is
/// refused with the list of those that are.
fn chosen_times<'b>(
    args: &RenderArgs,
    bake: &'b store::Bake,
) -> anyhow::Result<Vec<&'b store::BakedTime>> {
    let wanted = match (&args.times, args.time) {
        (Some(times), _) => times.clone(),
        (None, Some(time)) => vec![time],
        (None, None) => return Ok(bake.times.iter().collect()),
    };
    let baked_time = |t: &store::BakedTime| t.label.trim().parse::<LocalTime>().ok();
    wanted
        .iter()
        .map(|w| {
            bake.times
                .iter()
                .find(|t| baked_time(t) == Some(*w))
                .with_context(|| {
                    let labels: Vec<&str> = bake.times.iter().map(|t| t.label.as_str()).collect();
                    format!(
                        "time {w} is not in the bake (baked: {}); bake it with --times",
                        labels.join(", ")
                    )
                })
        })
        .collect()
}

/// One image's light and the facts about its sun for metadata and reports.
struct Frame<'a> {
    time: LocalTime,
    /// The sun position as JSON (label, parameters, sun): what `bake` stored.
    sun_position: serde_json::Value,
    light: FrameLight<'a>,
}

enum FrameLight<'a> {
    Baked(&'a BakedLighting),
    Direct(DirectSunLight<'a>),
}

impl FrameLight<'_> {
    fn as_dyn(&self) -> &dyn SurfaceRadiance {
        match self {
            Self::Baked(light) => *light,
            Self::Direct(light) => light,
        }
    }
}

impl Frame<'_> {
    fn sun_f64(&self, field: &str) -> f64 {
        self.sun_position
            .pointer(&format!("/sun/{field}"))
            .and_then(serde_json::Value::as_f64)
            .unwrap_or(f64::NAN)
    }

    fn param(&self, field: &str) -> String {
        match self.sun_position.pointer(&format!("/params/{field}")) {
            Some(serde_json::Value::String(s)) => s.clone(),
            Some(v) => v.to_string(),
            None => String::new(),
        }
    }
}

pub fn run(args: RenderArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    anyhow::ensure!(args.spp >= 1, "--spp must be at least 1");
    let kind = input_kind(&args.input)?;
    if args.method == Method::Reference {
        anyhow::ensure!(
            matches!(kind, InputKind::Weave),
            "--method reference path-traces a WEAVE file (.toml, .wif) without tables; {} is a \
             bake, whose tables are the baked method's",
            args.input.display()
        );
        return super::render_reference::run(&args, global);
    }
    let hidden = global.quiet || args.json;

    // The bake: loaded (and checked against its weave file), or made here in memory.
    let mut suns = Vec::new();
    let (bake, weave_path, load_s, bake_s) = match kind {
        InputKind::Bake => {
            anyhow::ensure!(
                !args.direct_only,
                "--direct-only renders a WEAVE without baking; {} is a bake",
                args.input.display()
            );
            let t = Instant::now();
            let stored = store::load(&args.input)?;
            let weave_path = PathBuf::from(&stored.weave);
            let bake = store::load_for_weave(&args.input, &weave_path)
                .with_context(|| format!("refusing {}", args.input.display()))?;
            (Some(bake), weave_path, seconds(t), 0.0)
        }
        InputKind::Weave => {
            suns = weave_suns(&args)?;
            if args.direct_only {
                (None, args.input.clone(), 0.0, 0.0)
            } else {
                let params = BakeParams {
                    uv_spacing_mm: args.uv_spacing,
                    photons_per_direction: args.photons,
                    interreflection: InterreflectionParams {
                        rays_per_cell: args.l3_rays,
                        seed: args.l3_seed,
                    },
                    backend: args
                        .backend
                        .clone()
                        .unwrap_or_else(|| bake::default_backend().to_owned()),
                    share_repeat: !args.repeat.no_share_repeat,
                    repeat_reach_mm: args.repeat.repeat_reach,
                    incident_cells: None,
                };
                let bar = if hidden {
                    ProgressBar::hidden()
                } else {
                    ProgressBar::new(suns.len() as u64).with_style(
                        ProgressStyle::with_template(
                            "{msg:>14} {bar:30} {pos}/{len} sun positions {elapsed}",
                        )
                        .expect("valid template"),
                    )
                };
                bar.set_message("bake: F");
                let progress = |stage: bake::Stage| match stage {
                    bake::Stage::Bssrdf { .. } => bar.set_message("bake: lighting"),
                    bake::Stage::SunPosition => bar.inc(1),
                };
                let t = Instant::now();
                let baked = bake::bake(
                    &args.input,
                    &suns,
                    &params,
                    Some(&args.cache_dir),
                    &progress,
                )
                .with_context(|| format!("baking {}", args.input.display()))?;
                bar.finish_and_clear();
                (Some(baked.bake), args.input.clone(), 0.0, seconds(t))
            }
        }
    };
    let t = Instant::now();
    let fabric = weave::load(&weave_path)?;
    let load_s = load_s + seconds(t);
    let weave_name = weave_path
        .file_stem()
        .map_or_else(|| "fabric".to_owned(), |s| s.to_string_lossy().into_owned());

    // The render's geometry is the bake's: the same grid the lighting tables were made on.
    let t = Instant::now();
    let options = GeometryOptions {
        uv_spacing_mm: bake
            .as_ref()
            .map_or(GeometryOptions::default().uv_spacing_mm, |b| {
                b.params.uv_spacing_mm
            }),
        ..GeometryOptions::default()
    };
    let geometry = FabricGeometry::build(&fabric, &options)
        .with_context(|| format!("building the geometry of {}", weave_path.display()))?;
    let geometry_s = seconds(t);
    let t = Instant::now();
    let backend_name = args
        .backend
        .clone()
        .or_else(|| bake.as_ref().map(|b| b.params.backend.clone()))
        .unwrap_or_else(|| bake::default_backend().to_owned());
    let backend: Box<dyn RayBackend> = select::backends(geometry.tubes(), &[&backend_name])?
        .pop()
        .expect("one backend asked for");
    let backend_build_s = seconds(t);

    let frames: Vec<Frame<'_>> = match &bake {
        Some(bake) => chosen_times(&args, bake)?
            .into_iter()
            .map(|t| {
                Ok(Frame {
                    time: t
                        .label
                        .trim()
                        .parse()
                        .with_context(|| format!("baked time {:?}", t.label))?,
                    sun_position: serde_json::to_value(&t.sun).context("sun position")?,
                    light: FrameLight::Baked(&t.lighting),
                })
            })
            .collect::<anyhow::Result<_>>()?,
        None => suns
            .iter()
            .map(|s| {
                Ok(Frame {
                    time: s.params.time,
                    sun_position: serde_json::to_value(s).context("sun position")?,
                    light: FrameLight::Direct(DirectSunLight::new(
                        &fabric,
                        &geometry,
                        backend.as_ref(),
                        &s.sun,
                    )?),
                })
            })
            .collect::<anyhow::Result<_>>()?,
    };
    let light_name = if bake.is_some() {
        "L1 + L2 + L3 (bake)"
    } else {
        "direct sun (L1 only; L2 = L3 = 0)"
    };
    let bake_metadata = bake.as_ref().map(|b| {
        (
            serde_json::to_string(&b.params).expect("bake parameters serialise"),
            b.fingerprint.clone(),
        )
    });

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (lo, hi) = geometry.bounds();
    let bounds = (lo.as_dvec3(), hi.as_dvec3());
    let settings = RenderSettings {
        samples_per_pixel: args.spp,
        seed: args.seed,
    };
    let mut images = Vec::new();
    for frame in &frames {
        let elevation = frame.sun_f64("apparent_elevation_deg");
        let azimuth = frame.sun_f64("azimuth_deg");
        for &view in &args.view {
            let view = View::from(view);
            let camera = Camera::framing(view, bounds, args.orthographic, args.width, args.height)?;
            let progress = if hidden {
                ProgressBar::hidden()
            } else {
                ProgressBar::new(args.height as u64).with_style(
                    ProgressStyle::with_template("{msg:>14} {bar:30} {pos}/{len} rows {elapsed}")
                        .expect("valid template"),
                )
            };
            progress.set_message(format!("{} {}", frame.time, view.name()));
            let t = Instant::now();
            let mut image = integrator::render(
                &camera,
                &geometry,
                backend.as_ref(),
                frame.light.as_dyn(),
                &settings,
                &|| progress.inc(1),
            )?;
            let render_s = seconds(t);
            progress.finish_and_clear();

            let t = Instant::now();
            let mut metadata = vec![
                ("weavelight/weave", fabric.name.clone()),
                ("weavelight/weave_file", weave_path.display().to_string()),
                ("weavelight/input", args.input.display().to_string()),
                ("weavelight/date", frame.param("date")),
                ("weavelight/time", frame.time.to_string()),
                ("weavelight/utc_offset_h", frame.param("utc_offset_h")),
                ("weavelight/latitude_deg", frame.param("latitude_deg")),
                ("weavelight/longitude_deg", frame.param("longitude_deg")),
                ("weavelight/sun_elevation_deg", elevation.to_string()),
                ("weavelight/sun_azimuth_deg", azimuth.to_string()),
                (
                    "weavelight/sun_irradiance_w_m2",
                    frame.sun_f64("irradiance_w_m2").to_string(),
                ),
                ("weavelight/view", view.name().to_owned()),
                ("weavelight/light", light_name.to_owned()),
                ("weavelight/backend", backend.name().to_owned()),
                ("weavelight/samples_per_pixel", args.spp.to_string()),
                ("weavelight/seed", args.seed.to_string()),
                ("weavelight/geometry", format!("{options:?}")),
                (
                    "weavelight/units",
                    "W/(m² sr), linear sRGB (Rec. 709, D65)".to_owned(),
                ),
            ];
            if let Some((params, fingerprint)) = &bake_metadata {
                metadata.push(("weavelight/bake_params", params.clone()));
                metadata.push(("weavelight/bake_fingerprint", fingerprint.clone()));
            }
            for (key, value) in &metadata {
                image.set_metadata(key, value)?;
            }
            let stem = format!(
                "{weave_name}-{:02}{:02}-{}",
                frame.time.hour,
                frame.time.minute,
                view.name()
            );
            let exr = args.out.join(format!("{stem}.exr"));
            let png = args.out.join(format!("{stem}.png"));
            write_exr(&exr, &image)?;
            let exposure_stops = args.exposure.unwrap_or_else(|| auto_exposure_stops(&image));
            write_png_preview(&png, &image, exposure_stops)?;
            let write_s = seconds(t);
            if !hidden {
                println!(
                    "{}  sun {elevation:.1}° up, azimuth {azimuth:.1}°  {render_s:.2} s  \
                     (preview {exposure_stops:+.2} stops)",
                    exr.display(),
                );
            }
            images.push(ImageReport {
                exr,
                png,
                date: frame.param("date"),
                time: frame.time.to_string(),
                view: view.name(),
                sun_elevation_deg: elevation,
                sun_azimuth_deg: azimuth,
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
            light: if bake.is_some() {
                "baked"
            } else {
                "direct-sun"
            },
            width: args.width,
            height: args.height,
            samples_per_pixel: args.spp,
            threads: rayon::current_num_threads(),
            load_s,
            bake_s,
            bake_params: bake.as_ref().map(|b| b.params.clone()),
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
