//! Subcommands, one module each; shared flags and start-up here.

pub mod bake;
pub mod bake_bssrdf;
pub mod bake_plan;
pub mod chart;
pub mod check;
pub mod compare;
pub mod day;
pub mod export;
pub mod render;
pub mod render_common;
pub mod render_reference;
pub mod sun;
pub mod walk;
pub mod weave;

use anyhow::Context;
use clap::Args;

/// Flags every subcommand takes.
#[derive(Args, Debug, Clone)]
pub struct GlobalArgs {
    /// Worker threads (default: all cores).
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bars or informational messages.
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// Sets up the global thread pool.
pub fn init(global: &GlobalArgs) -> anyhow::Result<()> {
    if let Some(n) = global.threads {
        anyhow::ensure!(n > 0, "--threads must be at least 1");
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the thread pool")?;
    }
    Ok(())
}

/// The name that stands for the built-in 20 × 20 plain-weave patch wherever a weave file is
/// expected.
pub const BUILTIN_PATCH: &str = "builtin:patch";

/// Loads a weave file (TOML or WIF, by extension), or the built-in patch for
/// [`BUILTIN_PATCH`]; weave-level warnings go to stderr unless `quiet`.
pub fn load_fabric(path: &str, quiet: bool) -> anyhow::Result<weavelight::weave::Fabric> {
    let loaded = load_fabric_with_warnings(path)?;
    if !quiet {
        for w in &loaded.warnings {
            eprintln!("warning: {path}: {w}");
        }
    }
    Ok(loaded.fabric)
}

/// [`load_fabric`] for commands that report the weave-level warnings themselves.
pub fn load_fabric_with_warnings(path: &str) -> anyhow::Result<weavelight::weave::Loaded> {
    use weavelight::geometry::patch::{PatchSpec, plain_weave_fabric};
    if path == BUILTIN_PATCH {
        return Ok(weavelight::weave::Loaded {
            fabric: plain_weave_fabric(&PatchSpec::default()),
            warnings: Vec::new(),
        });
    }
    Ok(weavelight::weave::load_with_warnings(
        std::path::Path::new(path),
    )?)
}

/// Most interpenetrations listed one per line in [`geometry_warnings`]; the rest are counted.
const LISTED_INTERPENETRATIONS: usize = 20;

/// Warnings about built tubes: yarns passing through each other (the deepest first, with yarn
/// ids, position and depth; a long list is cut short with a count) and yarns bending tighter
/// than their radius.
pub fn geometry_warnings(
    geometry: &weavelight::geometry::FabricGeometry,
    interpenetrations: &[weavelight::geometry::interpenetration::Interpenetration],
) -> Vec<String> {
    let mut deepest: Vec<_> = interpenetrations.iter().collect();
    deepest.sort_by(|a, b| b.depth_mm.total_cmp(&a.depth_mm));
    let mut warnings: Vec<String> = deepest
        .iter()
        .take(LISTED_INTERPENETRATIONS)
        .map(|p| {
            format!(
                "yarns {} and {} pass through each other by {:.4} mm at ({:.3}, {:.3}, {:.3}) mm",
                p.yarn_a,
                p.yarn_b,
                p.depth_mm,
                p.position_mm[0],
                p.position_mm[1],
                p.position_mm[2]
            )
        })
        .collect();
    if !deepest.is_empty() {
        warnings.push(
            "yarns that pass through each other: their crossings are closer than the clearance \
             their radii need (docs/weave-files.md, \"Clearance\"), or control points given \
             explicitly put them there"
                .to_owned(),
        );
    }
    if deepest.len() > LISTED_INTERPENETRATIONS {
        warnings.push(format!(
            "… and {} more places where yarns pass through each other (all shallower)",
            deepest.len() - LISTED_INTERPENETRATIONS
        ));
    }
    for (k, y) in geometry.yarns().iter().enumerate() {
        if y.max_bend() >= 1.0 {
            warnings.push(format!(
                "yarn {k} bends tighter than its radius (radius × curvature = {:.2}): its tube \
                 folds onto itself on the inside of the bend",
                y.max_bend()
            ));
        }
    }
    warnings
}

/// Where on Earth the sun is computed for: the flags `sun`, `bake` and `render` share
/// (defaults: Moscow, UTC+3, the paper's setting).
#[derive(Args, Debug, Clone)]
pub struct PlaceArgs {
    /// Latitude in degrees, north positive, −90 to 90.
    #[arg(long, value_name = "DEG", default_value_t = weavelight::light::sun::MOSCOW.0, allow_negative_numbers = true)]
    pub lat: f64,
    /// Longitude in degrees, east positive, −180 to 180.
    #[arg(long, value_name = "DEG", default_value_t = weavelight::light::sun::MOSCOW.1, allow_negative_numbers = true)]
    pub lon: f64,
    /// Local time minus UTC in hours, −14 to 14 (a fixed offset; see --tz for a zone with
    /// daylight saving).
    #[arg(
        long,
        value_name = "H",
        default_value_t = 3.0,
        allow_negative_numbers = true
    )]
    pub utc_offset: f64,
    /// IANA time zone (e.g. Europe/Moscow, America/Denver): the UTC offset of each local date
    /// and time is the zone's, daylight saving included (replaces --utc-offset).
    #[arg(long, value_name = "ZONE", value_parser = parse_time_zone, conflicts_with = "utc_offset")]
    pub tz: Option<TimeZoneArg>,
    /// Atmospheric turbidity, 2 (very clear) to 10 (hazy): it dims and colours the sun's beam
    /// and shapes the sky.
    #[arg(long, value_name = "T", default_value_t = weavelight::light::sun::SunParams::default().turbidity)]
    pub turbidity: f64,
}

/// Which analytic sky (flags of `sun`, `bake`, `render` and `chart`).
#[derive(Args, Debug, Clone, Copy)]
pub struct SkyModelArgs {
    /// The clear sky's model: Hosek & Wilkie (2012) or Preetham et al. (1999), which runs about
    /// twice as bright.
    #[arg(long, value_enum, default_value = "hosek-wilkie", value_name = "MODEL")]
    pub sky_model: SkyModelArg,
    /// Albedo of the ground under the sky, 0 to 1: what it sends back up brightens the sky
    /// (Hosek–Wilkie; Preetham's sky has no ground). There is no ground in the scene itself.
    #[arg(long, value_name = "A", default_value_t = weavelight::light::sky::DEFAULT_GROUND_ALBEDO)]
    pub ground_albedo: f64,
}

impl SkyModelArgs {
    /// The sky these flags name.
    pub fn params(&self) -> weavelight::light::sky::SkyParams {
        weavelight::light::sky::SkyParams {
            model: self.sky_model.into(),
            ground_albedo: self.ground_albedo,
        }
    }
}

/// `--sky-model`'s values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SkyModelArg {
    /// Hosek & Wilkie, "An analytic model for full spectral sky-dome radiance" (2012).
    HosekWilkie,
    /// Preetham, Shirley & Smits, "A practical analytic model for daylight" (1999).
    Preetham,
}

impl From<SkyModelArg> for weavelight::light::sky::SkyModel {
    fn from(m: SkyModelArg) -> Self {
        match m {
            SkyModelArg::HosekWilkie => Self::HosekWilkie,
            SkyModelArg::Preetham => Self::Preetham,
        }
    }
}

/// The sky as the second light of a bake or a render (flags of `bake`, `render`, `chart`).
#[derive(Args, Debug, Clone, Copy)]
pub struct SkyArgs {
    /// Light by the sun alone, under a black sky (every shadow black but for light between
    /// yarns).
    #[arg(long)]
    pub no_sky: bool,
    #[command(flatten)]
    pub model: SkyModelArgs,
    /// Bake: stratified rays per L2-grid cell towards the sky.
    #[arg(long, value_name = "N", default_value_t = weavelight::light::sky_exposure::DEFAULT_SKY_RAYS,
          value_parser = clap::value_parser!(u32).range(1..))]
    pub sky_rays: u32,
}

impl SkyArgs {
    /// The bake's sky, `None` with --no-sky.
    pub fn sky_light(&self) -> Option<weavelight::bake::SkyLight> {
        (!self.no_sky).then(|| weavelight::bake::SkyLight {
            sky: self.model.params(),
            rays_per_cell: self.sky_rays,
        })
    }

    /// The sky's model, `None` with --no-sky.
    pub fn sky_params(&self) -> Option<weavelight::light::sky::SkyParams> {
        (!self.no_sky).then(|| self.model.params())
    }
}

/// An IANA time zone named on the command line, from jiff's bundled time zone database (the
/// same answer on every machine, whatever its `/usr/share/zoneinfo`).
#[derive(Clone, Debug)]
pub struct TimeZoneArg {
    /// The zone.
    pub zone: jiff::tz::TimeZone,
}

fn parse_time_zone(name: &str) -> Result<TimeZoneArg, String> {
    jiff::tz::db()
        .get(name)
        .map(|zone| TimeZoneArg { zone })
        .map_err(|e| format!("{e} (an IANA zone such as Europe/Moscow or America/Denver)"))
}

impl TimeZoneArg {
    /// The zone's offset from UTC, hours, at local `time` on `date`. A time that occurs twice
    /// (clocks going back) takes the first; one that is skipped (clocks going forward) takes
    /// the offset before the gap, as `jiff`'s compatible disambiguation (and RFC 5545) does.
    pub fn offset_h(
        &self,
        date: weavelight::light::sun::CivilDate,
        time: weavelight::light::sun::LocalTime,
    ) -> f64 {
        let civil = jiff::civil::date(date.year as i16, date.month as i8, date.day as i8).at(
            time.hour as i8,
            time.minute as i8,
            time.second.floor() as i8,
            0,
        );
        let offset = self
            .zone
            .to_ambiguous_zoned(civil)
            .compatible()
            .map(|z| z.offset())
            .unwrap_or_else(|_| self.zone.to_offset(jiff::Timestamp::UNIX_EPOCH));
        f64::from(offset.seconds()) / 3600.0
    }
}

impl PlaceArgs {
    /// Local time minus UTC, hours, at local `time` on `date`: the zone's (--tz) or the fixed
    /// --utc-offset.
    pub fn utc_offset_h(
        &self,
        date: weavelight::light::sun::CivilDate,
        time: weavelight::light::sun::LocalTime,
    ) -> f64 {
        self.tz
            .as_ref()
            .map_or(self.utc_offset, |tz| tz.offset_h(date, time))
    }

    /// The sun's parameters at local `time` on `date` (default: 21 June of
    /// [`DEFAULT_YEAR`](weavelight::light::sun::DEFAULT_YEAR), the paper's midsummer) here:
    /// what `render` and `export --format mitsuba` light their scenes with.
    pub fn sun_params(
        &self,
        date: Option<weavelight::light::sun::CivilDate>,
        time: weavelight::light::sun::LocalTime,
    ) -> weavelight::light::sun::SunParams {
        use weavelight::light::sun::{CivilDate, DEFAULT_YEAR, SunParams};
        let date = date.unwrap_or(CivilDate {
            year: DEFAULT_YEAR,
            month: 6,
            day: 21,
        });
        SunParams {
            date,
            time,
            utc_offset_h: self.utc_offset_h(date, time),
            latitude_deg: self.lat,
            longitude_deg: self.lon,
            turbidity: self.turbidity,
            ..SunParams::default()
        }
    }
}
