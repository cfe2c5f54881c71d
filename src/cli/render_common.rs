//! What `render`'s two methods (`super::render` baked, `super::render_reference`) share: the
//! flags, the scene set-up, the row progress bar, the output files of one image and its line
//! in the `--json` report. Neither method imports the other; both import this.
//!
//! Preview exposure (unless `--exposure` is given): the gain that maps the 99th percentile of
//! the brightest channel over the pixels that see a yarn to 1, so that all but the brightest
//! highlights are unclipped; in whole EXR terms, `exposure = −log2(p99)` stops.

use anyhow::Context;
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use weavelight::bake::{self, BakeParams, SunPosition};
use weavelight::geometry::GeometryOptions;
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::{CivilDate, LocalTime, SunParams};
use weavelight::pipeline::{ImageMetadata, Shot};
use weavelight::render::camera::{LookAt, Region, View, Viewpoint};
use weavelight::render::image::{LinearImage, write_exr, write_png_preview};
use weavelight::scene::{Scene, SceneError};
use weavelight::weave::Fabric;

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
    pub day: super::day::DayArgs,
    #[command(flatten)]
    pub place: super::PlaceArgs,
    /// Viewpoints, comma-separated: `top` (straight down) and/or `oblique` (45° from the south).
    #[arg(long, value_enum, value_delimiter = ',', default_value = "oblique")]
    pub view: Vec<ViewArg>,
    /// A camera placed by hand instead of --view: eye and target in mm, and the vertical
    /// field of view in degrees [default: 30], e.g. `0,-12,8:0,0,0:25`; or a TOML camera file
    /// (`eye = [x, y, z]`, `target = [x, y, z]`, optional `fov_deg`). Images are named
    /// `…-camera`.
    #[arg(long, value_name = "EYE:TARGET[:FOV]|FILE", value_parser = parse_camera, conflicts_with = "view")]
    pub camera: Option<LookAt>,
    /// Frame only this rectangle of the fabric, mm: west, south, east and north edges, e.g.
    /// `0,0,20,20` [default: the whole fabric]. For a large cloth whose yarns would be smaller
    /// than a pixel (which --spp then averages, at its cost).
    #[arg(
        long,
        value_name = "X0,Y0,X1,Y1",
        allow_hyphen_values = true,
        conflicts_with = "camera"
    )]
    pub region: Option<Region>,
    /// Parallel projection instead of the 30° pinhole.
    #[arg(long)]
    pub orthographic: bool,
    /// Width the orthographic image spans, mm [default: the view's framing; for --camera, what
    /// its pinhole would show at the target].
    #[arg(long, value_name = "MM", requires = "orthographic", value_parser = parse_positive_mm)]
    pub ortho_width: Option<f64>,
    /// Image width in pixels.
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub width: usize,
    /// Image height in pixels.
    #[arg(long, default_value_t = 1024, value_name = "PX")]
    pub height: usize,
    /// Samples per pixel, stratified over the pixel (box filter) with a fixed seed; 1 traces
    /// pixel centres [default: 16, where the chart's error stops falling at 1024 × 1024 sizes;
    /// with --method reference: camera paths per pixel, default 16, at least 2 for a standard
    /// error].
    #[arg(long, value_name = "N")]
    pub spp: Option<usize>,
    /// Which pixels the baked renderer integrates with --spp samples: those on a yarn's
    /// silhouette (their neighbours' centres see another yarn or the background; the others
    /// are sampled at their centre), or every pixel.
    #[arg(long, value_enum, default_value = "silhouettes", value_name = "PIXELS")]
    pub antialias: weavelight::render::integrator::PixelIntegration,
    /// What a camera ray does at the yarn it meets (baked and direct-sun light): go on through
    /// it and add, times exp(−τL), what lies behind (the yarns are translucent), or stop
    /// there (opaque tubes, the paper's renderer). The reference renderer always sees through.
    #[arg(long, value_enum, default_value = "see-through", value_name = "YARNS")]
    pub translucency: weavelight::render::integrator::Translucency,
    /// Leave out the other yarns mirrored in each hit's glossy lobe (one ray a sample in the
    /// mirror direction; the sky's and the sun's reflections are L1's and stay).
    #[arg(long)]
    pub no_mirrored_yarns: bool,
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
    /// Bake: cell size of the shadow mask, mm, and along the yarn of L2/L3 where it spans at
    /// least two rows of F (WEAVE input).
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
    /// Bake: bounces of L3 between yarns, 1 for the paper's one bounce (WEAVE input).
    #[arg(long, value_name = "N", default_value_t = InterreflectionParams::default().bounces,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub l3_bounces: u32,
    /// The sky, the second light besides the sun (of the bake, for a WEAVE input, and of the
    /// reference).
    #[command(flatten)]
    pub sky: super::SkyArgs,
    /// Bake (WEAVE input): sharing tables along the weave's repeat.
    #[command(flatten)]
    pub repeat: super::bake::RepeatArgs,
    /// Bake (WEAVE input): how L2 is gathered.
    #[command(flatten)]
    pub subsurface: super::bake::SubsurfaceArgs,
    #[command(flatten)]
    pub cache: super::bake::CacheArgs,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR", default_value = "out")]
    pub out: PathBuf,
    /// Print one JSON object (files written, suns, timings) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Which of [`BAKE_TIME_FLAGS`] were given on the command line (clap ids), to refuse them
    /// for a BAKE input (`main` fills it in: clap's derive cannot tell a default from a flag).
    #[arg(skip)]
    pub given: Vec<String>,
}

/// Flags that make the sun positions or the tables of a bake: a BAKE input has them fixed.
pub const BAKE_TIME_FLAGS: [&str; 17] = [
    "date",
    "lat",
    "lon",
    "utc_offset",
    "tz",
    "turbidity",
    "no_sky",
    "sky_model",
    "ground_albedo",
    "sky_rays",
    "uv_spacing",
    "photons",
    "l3_rays",
    "l3_seed",
    "l3_bounces",
    "no_share_repeat",
    "repeat_reach",
];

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

/// The local time a WEAVE is rendered at by default.
const NOON: LocalTime = LocalTime {
    hour: 12,
    minute: 0,
    second: 0.0,
};

impl RenderArgs {
    /// Samples per pixel: `--spp`, else the method's default.
    pub fn samples_per_pixel(&self) -> usize {
        self.spp.unwrap_or(match self.method {
            Method::Baked => weavelight::render::integrator::DEFAULT_SAMPLES_PER_PIXEL,
            Method::Reference => weavelight::render::reference::DEFAULT_SAMPLES_PER_PIXEL,
        })
    }

    /// Refuses a `--times` or `--view` list that names one image twice: the second would
    /// overwrite the first's files.
    pub fn check_distinct_outputs(&self) -> anyhow::Result<()> {
        if let Some(times) = &self.times {
            for (k, t) in times.iter().enumerate() {
                if times[..k].iter().any(|u| image_time(u) == image_time(t)) {
                    anyhow::bail!("--times lists {t} twice: its images would overwrite each other");
                }
            }
        }
        for (k, v) in self.view.iter().enumerate() {
            if self.view[..k].contains(v) {
                anyhow::bail!(
                    "--view lists {} twice: its images would overwrite each other",
                    Into::<View>::into(*v).name()
                );
            }
        }
        Ok(())
    }

    /// The sun positions a WEAVE is rendered under, refused below the horizon before any work.
    pub fn weave_suns(&self) -> anyhow::Result<Vec<SunPosition>> {
        let day = self
            .day
            .times(|time| self.place.sun_params(self.date, time))?;
        let times = day
            .or_else(|| self.times.clone())
            .unwrap_or_else(|| vec![self.time.unwrap_or(NOON)]);
        let suns: Vec<SunParams> = times
            .iter()
            .map(|&time| self.place.sun_params(self.date, time))
            .collect();
        bake::sun_positions(&suns).context("cannot render")
    }

    /// The ray backend asked for, else `fallback`, else the build's default.
    pub fn backend_name(&self, fallback: Option<&str>) -> String {
        self.backend
            .clone()
            .or_else(|| fallback.map(str::to_owned))
            .unwrap_or_else(|| bake::default_backend().to_owned())
    }

    /// Every shot asked for: the hand-placed camera, else each of `--view` in order.
    pub fn shots(&self) -> Vec<Shot> {
        let views: Vec<Viewpoint> = match self.camera {
            Some(look_at) => vec![Viewpoint::LookAt(look_at)],
            None => self
                .view
                .iter()
                .map(|&v| Viewpoint::Preset(v.into()))
                .collect(),
        };
        views
            .into_iter()
            .map(|view| Shot {
                view,
                orthographic: self.orthographic,
                ortho_width_mm: self.ortho_width,
                width: self.width,
                height: self.height,
                region: self.region,
            })
            .collect()
    }

    /// The file name (without extension) of `weave_path`'s images.
    pub fn weave_name(weave_path: &Path) -> String {
        weave_path
            .file_stem()
            .map_or_else(|| "fabric".to_owned(), |s| s.to_string_lossy().into_owned())
    }
}

/// Builds the scene of `fabric` (from `weave_path`), with the CLI's messages: a geometry error
/// names the weave file.
pub fn build_scene(
    fabric: Fabric,
    options: GeometryOptions,
    backend: &str,
    weave_path: &Path,
) -> anyhow::Result<Scene> {
    Scene::build(fabric, options, backend).map_err(|e| match e {
        SceneError::Geometry(e) => anyhow::Error::new(e)
            .context(format!("building the geometry of {}", weave_path.display())),
        SceneError::Backend(e) => e.into(),
    })
}

/// A progress bar over an image's rows (hidden when `hidden`), labelled `message`.
pub fn row_progress(hidden: bool, height: usize, template: &str, message: String) -> ProgressBar {
    let bar = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(height as u64)
            .with_style(ProgressStyle::with_template(template).expect("valid template"))
    };
    bar.set_message(message);
    bar
}

/// One written image in `--json` (the reference's report adds its own fields to it).
#[derive(Serialize)]
pub struct ImageReport {
    pub exr: PathBuf,
    pub png: PathBuf,
    pub date: String,
    pub time: String,
    pub view: &'static str,
    pub sun_elevation_deg: f64,
    pub sun_azimuth_deg: f64,
    pub exposure_stops: f32,
    pub render_s: f64,
    pub write_s: f64,
}

/// What both methods' `--json` reports say of the run, whatever the method: input, scene,
/// image size, threads and the scene's build times (`total_s` from `start`).
#[derive(Serialize)]
pub struct RunReport {
    input: PathBuf,
    weave: String,
    backend: &'static str,
    width: usize,
    height: usize,
    samples_per_pixel: usize,
    threads: usize,
    geometry_s: f64,
    backend_build_s: f64,
    total_s: f64,
}

impl RunReport {
    /// The run of `args` on `scene`, started at `start`.
    pub fn new(args: &RenderArgs, scene: &Scene, start: std::time::Instant) -> Self {
        Self {
            input: args.input.clone(),
            weave: scene.fabric.name.clone(),
            backend: scene.backend.name(),
            width: args.width,
            height: args.height,
            samples_per_pixel: args.samples_per_pixel(),
            threads: rayon::current_num_threads(),
            geometry_s: scene.build_seconds.geometry_s,
            backend_build_s: scene.build_seconds.backend_s,
            total_s: weavelight::timing::seconds_since(start),
        }
    }
}

/// Prints `report` as the one JSON object on stdout.
pub fn print_json(report: &impl Serialize) -> anyhow::Result<()> {
    println!("{}", serde_json::to_string(report).context("writing JSON")?);
    Ok(())
}

/// Writes `image` as `out/<stem>.exr` and its preview `out/<stem>.png` (at `exposure` stops,
/// else [`auto_exposure_stops`]); the report of the image, with `render_s` and the write
/// time since `start` (the start of writing).
pub fn write_image(
    image: &LinearImage,
    metadata: &ImageMetadata,
    (out, stem): (&Path, &str),
    exposure: Option<f32>,
    render_s: f64,
    start: std::time::Instant,
) -> anyhow::Result<ImageReport> {
    let exr = out.join(format!("{stem}.exr"));
    let png = out.join(format!("{stem}.png"));
    write_exr(&exr, image)?;
    let exposure_stops = exposure.unwrap_or_else(|| auto_exposure_stops(image));
    write_png_preview(&png, image, exposure_stops)?;
    Ok(ImageReport {
        exr,
        png,
        date: metadata.sun.params.date.to_string(),
        time: metadata.time.to_string(),
        view: metadata.view.name(),
        sun_elevation_deg: metadata.sun.sun.apparent_elevation_deg,
        sun_azimuth_deg: metadata.sun.sun.azimuth_deg,
        exposure_stops,
        render_s,
        write_s: weavelight::timing::seconds_since(start),
    })
}

/// The stem of an image's files: `<weave>-HHMM-<view>` and `suffix` (`HHMMSS` for a time with
/// seconds, so that two times in one minute do not share a name).
pub fn image_stem(weave_name: &str, metadata: &ImageMetadata, suffix: &str) -> String {
    format!(
        "{weave_name}-{}-{}{suffix}",
        image_time(&metadata.time),
        metadata.view.name()
    )
}

/// `HHMM`, or `HHMMSS` when the time has (whole) seconds.
fn image_time(t: &LocalTime) -> String {
    let second = t.second.floor() as u32;
    if second == 0 {
        format!("{:02}{:02}", t.hour, t.minute)
    } else {
        format!("{:02}{:02}{second:02}", t.hour, t.minute)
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

/// `--camera`: `EYE:TARGET[:FOV]`, or the path of a TOML camera file.
pub fn parse_camera(value: &str) -> Result<LookAt, String> {
    let path = Path::new(value);
    if !path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    {
        return value.parse();
    }
    #[derive(serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    struct CameraFile {
        eye: [f64; 3],
        target: [f64; 3],
        fov_deg: Option<f64>,
    }
    let bytes = weavelight::io::read_bounded(path, 64 << 10, "camera file")
        .map_err(|e| format!("{value}: {e}"))?;
    let text = String::from_utf8(bytes).map_err(|e| format!("{value}: {e}"))?;
    let file: CameraFile = toml::from_str(&text).map_err(|e| format!("{value}: {e}"))?;
    let [e, t] = [file.eye, file.target].map(|p| p.map(|x| x.to_string()).join(","));
    let fov = file
        .fov_deg
        .unwrap_or(weavelight::render::camera::DEFAULT_FOV_DEG);
    format!("{e}:{t}:{fov}")
        .parse()
        .map_err(|e| format!("{value}: {e}"))
}

/// A length in mm that is a finite number > 0.
pub fn parse_positive_mm(value: &str) -> Result<f64, String> {
    match value.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("{x} mm: must be a finite length > 0")),
        Err(e) => Err(e.to_string()),
    }
}
