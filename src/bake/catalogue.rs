//! The catalogue: a TOML file listing a whole range to bake — fabrics (weave files), places,
//! dates and times of day — and the bake's parameters, read into a [`Catalogue`].
//!
//! A catalogue bakes to one bake file per fabric × place × date ([`Catalogue::bakes`]): each
//! holds that day's sun positions at that place, labelled by time of day as `weavelight bake`
//! labels them, so every file is an ordinary bake file that `render` reads, and two places or
//! dates with the same `HH:MM` never meet in one file. The file of fabric `F`, place `P` and
//! date `D` is `F/P-D.bake` under the output directory.
//!
//! ```toml
//! [bake]                       # optional: `weavelight bake`'s defaults
//! backend = "obvhs-segments"
//! photons = 16384
//! l3_rays = 12
//! l3_bounces = 3
//! sky = true                   # false: the sun alone
//! sky_rays = 16                # stratified rays per cell towards the sky
//! sky_model = "hosek-wilkie"   # or "preetham"
//! ground_albedo = 0.2
//!
//! [suns]
//! dates = ["2026-06-21", "2026-12-21"]
//! times = ["12:00"]
//! ranges = [{ from = "09:00", to = "15:00", every = "01:00" }]
//! below_horizon = "skip"       # or "error" (the default)
//!
//! [[place]]
//! name = "moscow"
//! lat = 55.7558
//! lon = 37.6173
//! utc_offset = 3
//! turbidity = 3                # optional: the atmosphere's haze, 2–10
//!
//! [[fabric]]
//! weave = "weaves/paper.toml"  # relative to the catalogue
//! name = "paper"               # optional: the weave file's stem
//! ```
//!
//! Every error names the file, the line and the field; counts are bounded ([`limits`]).

use super::{BakeParams, SunPosition};
use crate::light::interreflection::InterreflectionParams;
use crate::light::sky::SkyModel;
use crate::light::sun::{CivilDate, DEFAULT_YEAR, LocalTime, MOSCOW, Sun, SunError, SunParams};
use serde::Deserialize;
use std::collections::BTreeSet;
use std::ops::Range;
use std::path::{Component, Path, PathBuf};
use thiserror::Error;
use toml::Spanned;

/// Bounds on what a catalogue may ask for: beyond them a typo (a range stepping every second,
/// a generated list gone wrong) would make a plan nobody meant.
pub mod limits {
    /// Fabrics in one catalogue.
    pub const MAX_FABRICS: usize = 100_000;
    /// Places in one catalogue.
    pub const MAX_PLACES: usize = 1_000;
    /// Dates in one catalogue (ten years of days).
    pub const MAX_DATES: usize = 3_660;
    /// Times of day, hence sun positions per bake file (one a minute).
    pub const MAX_TIMES: usize = 1_440;
    /// Fabric × sun positions of the whole catalogue.
    pub const MAX_FABRIC_SUNS: usize = 10_000_000;
    /// Bytes of the catalogue file.
    pub const MAX_FILE_BYTES: u64 = 16 << 20;
    /// Characters of a fabric's or place's name.
    pub const MAX_NAME_CHARS: usize = 100;
}

/// Why a catalogue could not be read.
#[derive(Debug, Error)]
pub enum CatalogueError {
    /// The file could not be read.
    #[error("{}: {source}", path.display())]
    Io {
        /// The catalogue file.
        path: PathBuf,
        /// What reading it reported.
        source: std::io::Error,
    },
    /// A syntax, type or value error at a line of the file.
    #[error("{}:{line}: {field}: {message}", path.display())]
    Invalid {
        /// The catalogue file.
        path: PathBuf,
        /// 1-based line.
        line: usize,
        /// The key (dotted path) of the value.
        field: String,
        /// What is wrong.
        message: String,
    },
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CatalogueSpec {
    bake: Option<BakeSpec>,
    suns: Option<SunsSpec>,
    #[serde(default)]
    place: Vec<Spanned<PlaceSpec>>,
    #[serde(default)]
    fabric: Vec<Spanned<FabricSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct BakeSpec {
    backend: Option<Spanned<String>>,
    uv_spacing_mm: Option<Spanned<f64>>,
    photons: Option<Spanned<i64>>,
    l3_rays: Option<Spanned<i64>>,
    l3_bounces: Option<Spanned<i64>>,
    seed: Option<Spanned<i64>>,
    share_repeat: Option<bool>,
    repeat_reach_mm: Option<Spanned<f64>>,
    sky: Option<bool>,
    sky_rays: Option<Spanned<i64>>,
    sky_model: Option<Spanned<String>>,
    ground_albedo: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SunsSpec {
    dates: Option<Spanned<Vec<Spanned<String>>>>,
    times: Option<Vec<Spanned<String>>>,
    #[serde(default)]
    ranges: Vec<Spanned<RangeSpec>>,
    below_horizon: Option<Spanned<String>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeSpec {
    from: Spanned<String>,
    to: Spanned<String>,
    every: Spanned<String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PlaceSpec {
    name: Spanned<String>,
    lat: Spanned<f64>,
    lon: Spanned<f64>,
    utc_offset: Spanned<f64>,
    turbidity: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FabricSpec {
    weave: Spanned<String>,
    name: Option<Spanned<String>>,
}

/// What to do with a time at which the sun is below the horizon at a place and date.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BelowHorizon {
    /// Refuse the catalogue, naming the place, date and time.
    Error,
    /// Leave that sun position out of that place's and date's file.
    Skip,
}

/// A place of the catalogue.
#[derive(Clone, Debug, PartialEq)]
pub struct Place {
    /// Its name in file names (`[A-Za-z0-9_.-]`).
    pub name: String,
    /// Latitude, degrees north.
    pub lat: f64,
    /// Longitude, degrees east.
    pub lon: f64,
    /// Local time minus UTC, hours.
    pub utc_offset_h: f64,
    /// The atmosphere's turbidity there (2–10; `weavelight bake --turbidity`).
    pub turbidity: f64,
}

/// A fabric of the catalogue.
#[derive(Clone, Debug, PartialEq)]
pub struct Fabric {
    /// Its name in file names: `name`, or the weave file's stem.
    pub name: String,
    /// The weave file, absolute (resolved against the catalogue's directory): the path every
    /// bake of it records, so it must name the same file on every node.
    pub weave: PathBuf,
}

/// A read catalogue.
#[derive(Clone, Debug)]
pub struct Catalogue {
    /// The catalogue file, absolute.
    pub path: PathBuf,
    /// CRC-32 of the file's bytes.
    pub crc32: u32,
    /// The bake parameters every fabric is baked with.
    pub params: BakeParams,
    /// Fabrics, in the file's order.
    pub fabrics: Vec<Fabric>,
    /// Places, in the file's order (Moscow when the file names none).
    pub places: Vec<Place>,
    /// Dates, in the file's order.
    pub dates: Vec<CivilDate>,
    /// Times of day, sorted, each once (by its label).
    pub times: Vec<LocalTime>,
    /// What to do with a sun below the horizon.
    pub below_horizon: BelowHorizon,
}

/// One bake file of a catalogue: a fabric at a place on a date, under that day's suns.
#[derive(Clone, Debug)]
pub struct CatalogueBake {
    /// Index into [`Catalogue::fabrics`].
    pub fabric: usize,
    /// Index into [`Catalogue::places`].
    pub place: usize,
    /// The date.
    pub date: CivilDate,
    /// The file, relative to the output directory: `FABRIC/PLACE-DATE.bake`.
    pub file: PathBuf,
    /// The sun positions, in the order of [`Catalogue::times`].
    pub suns: Vec<SunPosition>,
}

impl Catalogue {
    /// Reads and checks the catalogue at `path`.
    pub fn load(path: &Path) -> Result<Self, CatalogueError> {
        let io = |source| CatalogueError::Io {
            path: path.to_owned(),
            source,
        };
        let bytes =
            crate::io::read_bounded(path, limits::MAX_FILE_BYTES, "catalogue").map_err(io)?;
        let source =
            String::from_utf8(bytes).map_err(|_| io(std::io::Error::other("not UTF-8 text")))?;
        Self::parse(path, &source)
    }

    /// Reads a catalogue from its text; `path` is used in messages and to resolve weave files.
    pub fn parse(path: &Path, source: &str) -> Result<Self, CatalogueError> {
        let v = Validator { path, source };
        let spec: CatalogueSpec = toml::from_str(source).map_err(|e| {
            let offset = e.span().map_or(0, |s| s.start);
            v.invalid(
                offset..offset,
                &key_at(source, offset),
                e.message().trim().to_owned(),
            )
        })?;
        let absolute = lexically_absolute(path).map_err(|source| CatalogueError::Io {
            path: path.to_owned(),
            source,
        })?;
        let dir = absolute.parent().unwrap_or(Path::new("/")).to_owned();
        let params = v.params(spec.bake.as_ref())?;
        let (dates, times, below_horizon) = v.suns(spec.suns.as_ref())?;
        let places = v.places(&spec.place)?;
        let fabrics = v.fabrics(&spec.fabric, &dir)?;
        let fabric_suns = fabrics.len() * places.len() * dates.len() * times.len();
        if fabric_suns > limits::MAX_FABRIC_SUNS {
            return Err(v.invalid(
                0..0,
                "fabric",
                format!(
                    "{} fabrics × {} places × {} dates × {} times = {fabric_suns} fabric × sun \
                     positions, more than the limit of {}",
                    fabrics.len(),
                    places.len(),
                    dates.len(),
                    times.len(),
                    limits::MAX_FABRIC_SUNS
                ),
            ));
        }
        Ok(Self {
            path: absolute,
            crc32: crc32fast::hash(source.as_bytes()),
            params,
            fabrics,
            places,
            dates,
            times,
            below_horizon,
        })
    }

    /// The sun parameters of `time` on `date` at `place` (the same as `weavelight bake
    /// --date --times --lat --lon --utc-offset` would compute).
    pub fn sun_params(place: &Place, date: CivilDate, time: LocalTime) -> SunParams {
        SunParams {
            date,
            time,
            utc_offset_h: place.utc_offset_h,
            latitude_deg: place.lat,
            longitude_deg: place.lon,
            turbidity: place.turbidity,
            ..SunParams::default()
        }
    }

    /// The sun positions of one place and date, in the order of [`Self::times`]: those below
    /// the horizon refused or left out ([`Self::below_horizon`]).
    pub fn suns_of(&self, place: &Place, date: CivilDate) -> Result<Vec<SunPosition>, String> {
        let mut out = Vec::with_capacity(self.times.len());
        for &time in &self.times {
            let params = Self::sun_params(place, date, time);
            match Sun::lighting(&params) {
                Ok(sun) => out.push(SunPosition {
                    label: super::time_label(time),
                    params,
                    sun,
                }),
                Err(SunError::BelowHorizon { .. }) if self.below_horizon == BelowHorizon::Skip => {}
                Err(e) => {
                    return Err(format!(
                        "place {}, {date}, {}: {e}{}",
                        place.name,
                        super::time_label(time),
                        if matches!(e, SunError::BelowHorizon { .. }) {
                            " (set [suns] below_horizon = \"skip\" to leave it out)"
                        } else {
                            ""
                        }
                    ));
                }
            }
        }
        Ok(out)
    }

    /// Every bake file of the catalogue, fabric by fabric, then place, then date; a place and
    /// date whose every sun is below the horizon (with `below_horizon = "skip"`) has none.
    pub fn bakes(&self) -> Result<Vec<CatalogueBake>, CatalogueError> {
        let mut suns = Vec::with_capacity(self.places.len() * self.dates.len());
        for place in &self.places {
            for &date in &self.dates {
                let s = self
                    .suns_of(place, date)
                    .map_err(|message| CatalogueError::Invalid {
                        path: self.path.clone(),
                        line: 1,
                        field: "suns".into(),
                        message,
                    })?;
                suns.push(s);
            }
        }
        let mut out = Vec::new();
        for (f, fabric) in self.fabrics.iter().enumerate() {
            for (p, place) in self.places.iter().enumerate() {
                for (d, &date) in self.dates.iter().enumerate() {
                    let s = &suns[p * self.dates.len() + d];
                    if s.is_empty() {
                        continue;
                    }
                    out.push(CatalogueBake {
                        fabric: f,
                        place: p,
                        date,
                        file: Path::new(&fabric.name).join(format!("{}-{date}.bake", place.name)),
                        suns: s.clone(),
                    });
                }
            }
        }
        Ok(out)
    }
}

/// `path` made absolute against the working directory, with its `.` components dropped (not
/// its `..`, which a symbolic link could make mean something else): however the catalogue is
/// named on the command line, the same weave path comes out.
pub fn lexically_absolute(path: &Path) -> std::io::Result<PathBuf> {
    let absolute = std::path::absolute(path)?;
    Ok(absolute
        .components()
        .filter(|c| *c != Component::CurDir)
        .collect())
}

/// Checks values against the source, turning spans into lines.
struct Validator<'a> {
    path: &'a Path,
    source: &'a str,
}

impl Validator<'_> {
    fn invalid(&self, span: Range<usize>, field: &str, message: String) -> CatalogueError {
        let before = &self.source[..span.start.min(self.source.len())];
        CatalogueError::Invalid {
            path: self.path.to_owned(),
            line: before.matches('\n').count() + 1,
            field: field.to_owned(),
            message,
        }
    }

    fn params(&self, spec: Option<&BakeSpec>) -> Result<BakeParams, CatalogueError> {
        let mut params = BakeParams::default();
        let Some(b) = spec else {
            return Ok(params);
        };
        if let Some(name) = &b.backend {
            crate::rays::select::info(name.get_ref())
                .map_err(|e| self.invalid(name.span(), "bake.backend", e.to_string()))?;
            params.backend = name.get_ref().clone();
        }
        if let Some(s) = &b.uv_spacing_mm {
            let x = *s.get_ref();
            if !(x.is_finite() && (1e-4..=10.0).contains(&x)) {
                return Err(self.invalid(
                    s.span(),
                    "bake.uv_spacing_mm",
                    format!("must be between 0.0001 and 10 mm, got {x}"),
                ));
            }
            params.uv_spacing_mm = x;
        }
        if let Some(p) = &b.photons {
            params.photons_per_direction = self.count(p, "bake.photons", 2, 1 << 24)? as u64;
        }
        let mut l3 = InterreflectionParams::default();
        if let Some(r) = &b.l3_rays {
            l3.rays_per_cell = self.count(r, "bake.l3_rays", 0, 1 << 16)? as u32;
        }
        if let Some(n) = &b.l3_bounces {
            l3.bounces = self.count(n, "bake.l3_bounces", 1, 64)? as u32;
        }
        if let Some(s) = &b.seed {
            l3.seed = self.count(s, "bake.seed", 0, i64::MAX)? as u64;
        }
        params.interreflection = l3;
        if let Some(share) = b.share_repeat {
            params.share_repeat = share;
        }
        if let Some(r) = &b.repeat_reach_mm {
            let x = *r.get_ref();
            if !(x.is_finite() && (0.0..=1e4).contains(&x)) {
                return Err(self.invalid(
                    r.span(),
                    "bake.repeat_reach_mm",
                    format!("must be a length between 0 and 10000 mm, got {x}"),
                ));
            }
            if !params.share_repeat {
                return Err(self.invalid(
                    r.span(),
                    "bake.repeat_reach_mm",
                    "is for sharing along the repeat, which share_repeat = false turns off".into(),
                ));
            }
            params.repeat_reach_mm = Some(x);
        }
        self.sky(b, &mut params)?;
        Ok(params)
    }

    /// The `[bake]` table's sky keys: `sky = false` bakes by the sun alone; the others set the
    /// sky's rays and model, and are refused where there is no sky for them to set.
    fn sky(&self, b: &BakeSpec, params: &mut BakeParams) -> Result<(), CatalogueError> {
        if b.sky == Some(false) {
            params.sky = None;
            let set = [
                b.sky_rays.as_ref().map(|v| ("bake.sky_rays", v.span())),
                b.sky_model.as_ref().map(|v| ("bake.sky_model", v.span())),
                b.ground_albedo
                    .as_ref()
                    .map(|v| ("bake.ground_albedo", v.span())),
            ];
            if let Some((field, span)) = set.into_iter().flatten().next() {
                return Err(self.invalid(
                    span,
                    field,
                    "sets the sky, which sky = false turns off".into(),
                ));
            }
            return Ok(());
        }
        let sky = params.sky.get_or_insert_with(Default::default);
        if let Some(r) = &b.sky_rays {
            sky.rays_per_cell = self.count(r, "bake.sky_rays", 1, 1 << 16)? as u32;
        }
        if let Some(m) = &b.sky_model {
            sky.sky.model = match m.get_ref().as_str() {
                "hosek-wilkie" => SkyModel::HosekWilkie,
                "preetham" => SkyModel::Preetham,
                other => {
                    return Err(self.invalid(
                        m.span(),
                        "bake.sky_model",
                        format!("must be \"hosek-wilkie\" or \"preetham\", got {other:?}"),
                    ));
                }
            };
        }
        if let Some(a) = &b.ground_albedo {
            let x = *a.get_ref();
            if !(x.is_finite() && (0.0..=1.0).contains(&x)) {
                return Err(self.invalid(
                    a.span(),
                    "bake.ground_albedo",
                    format!("must be a reflectance between 0 and 1, got {x}"),
                ));
            }
            sky.sky.ground_albedo = x;
        }
        Ok(())
    }

    fn count(
        &self,
        v: &Spanned<i64>,
        field: &str,
        lo: i64,
        hi: i64,
    ) -> Result<i64, CatalogueError> {
        let x = *v.get_ref();
        if (lo..=hi).contains(&x) {
            Ok(x)
        } else {
            Err(self.invalid(
                v.span(),
                field,
                format!("must be between {lo} and {hi}, got {x}"),
            ))
        }
    }

    #[allow(clippy::type_complexity)]
    fn suns(
        &self,
        spec: Option<&SunsSpec>,
    ) -> Result<(Vec<CivilDate>, Vec<LocalTime>, BelowHorizon), CatalogueError> {
        let default_date = CivilDate {
            year: DEFAULT_YEAR,
            month: 6,
            day: 21,
        };
        let Some(s) = spec else {
            let times = ["12:00", "17:00"].map(|t| t.parse().expect("valid default"));
            return Ok((vec![default_date], times.to_vec(), BelowHorizon::Error));
        };
        let dates = match &s.dates {
            None => vec![default_date],
            Some(list) => {
                self.bounded(
                    list.get_ref().len(),
                    list.span(),
                    "suns.dates",
                    1,
                    limits::MAX_DATES,
                )?;
                let mut dates: Vec<CivilDate> = Vec::with_capacity(list.get_ref().len());
                for d in list.get_ref() {
                    let date: CivilDate = d.get_ref().parse().map_err(|e: SunError| {
                        self.invalid(d.span(), "suns.dates", e.to_string())
                    })?;
                    if dates.contains(&date) {
                        return Err(self.invalid(
                            d.span(),
                            "suns.dates",
                            format!("{date} is listed twice"),
                        ));
                    }
                    dates.push(date);
                }
                dates
            }
        };
        let mut labels = BTreeSet::new();
        let mut times: Vec<LocalTime> = Vec::new();
        let mut add = |time: LocalTime, span: Range<usize>, field: &str| {
            if labels.insert(super::time_label(time)) {
                times.push(time);
            }
            if times.len() > limits::MAX_TIMES {
                return Err(self.invalid(
                    span,
                    field,
                    format!(
                        "more than {} times of day (one a minute): a range's step too small?",
                        limits::MAX_TIMES
                    ),
                ));
            }
            Ok(())
        };
        let explicit = s.times.as_deref().unwrap_or_default();
        for t in explicit {
            let time = self.time(t, "suns.times")?;
            add(time, t.span(), "suns.times")?;
        }
        for r in &s.ranges {
            let r = r.get_ref();
            let from = self.time(&r.from, "suns.ranges.from")?;
            let to = self.time(&r.to, "suns.ranges.to")?;
            let every = self.time(&r.every, "suns.ranges.every")?;
            let step = seconds(every);
            if step < 1.0 {
                return Err(self.invalid(
                    r.every.span(),
                    "suns.ranges.every",
                    "the step must be at least one second (HH:MM[:SS])".into(),
                ));
            }
            let (start, end) = (seconds(from), seconds(to));
            if end < start {
                return Err(self.invalid(
                    r.to.span(),
                    "suns.ranges.to",
                    format!("{} is before from = {}", r.to.get_ref(), r.from.get_ref()),
                ));
            }
            let mut k = 0u64;
            loop {
                let at = start + k as f64 * step;
                if at > end + 1e-9 {
                    break;
                }
                add(time_at(at), r.every.span(), "suns.ranges")?;
                k += 1;
            }
        }
        if s.times.is_none() && s.ranges.is_empty() {
            for t in ["12:00", "17:00"] {
                add(t.parse().expect("valid default"), 0..0, "suns.times")?;
            }
        }
        if times.is_empty() {
            return Err(self.invalid(0..0, "suns.times", "no time of day to bake".into()));
        }
        times.sort_by(|a, b| seconds(*a).total_cmp(&seconds(*b)));
        let below = match &s.below_horizon {
            None => BelowHorizon::Error,
            Some(b) => match b.get_ref().as_str() {
                "error" => BelowHorizon::Error,
                "skip" => BelowHorizon::Skip,
                other => {
                    return Err(self.invalid(
                        b.span(),
                        "suns.below_horizon",
                        format!("must be \"error\" or \"skip\", got {other:?}"),
                    ));
                }
            },
        };
        Ok((dates, times, below))
    }

    fn time(&self, t: &Spanned<String>, field: &str) -> Result<LocalTime, CatalogueError> {
        t.get_ref()
            .parse()
            .map_err(|e: SunError| self.invalid(t.span(), field, e.to_string()))
    }

    fn bounded(
        &self,
        n: usize,
        span: Range<usize>,
        field: &str,
        lo: usize,
        hi: usize,
    ) -> Result<(), CatalogueError> {
        if (lo..=hi).contains(&n) {
            Ok(())
        } else {
            Err(self.invalid(
                span,
                field,
                format!("{n} entries: between {lo} and {hi} are allowed"),
            ))
        }
    }

    fn name(&self, name: &Spanned<String>, field: &str) -> Result<String, CatalogueError> {
        let n = name.get_ref();
        let ok = !n.is_empty()
            && n.chars().count() <= limits::MAX_NAME_CHARS
            && !n.starts_with('.')
            && n.chars()
                .all(|c| c.is_ascii_alphanumeric() || "_.-".contains(c));
        if ok {
            Ok(n.clone())
        } else {
            Err(self.invalid(
                name.span(),
                field,
                format!(
                    "{n:?}: a name in file names needs 1 to {} of A–Z, a–z, 0–9, '_', '.', '-' \
                     and must not start with '.'",
                    limits::MAX_NAME_CHARS
                ),
            ))
        }
    }

    fn places(&self, specs: &[Spanned<PlaceSpec>]) -> Result<Vec<Place>, CatalogueError> {
        if specs.is_empty() {
            return Ok(vec![Place {
                name: "moscow".into(),
                lat: MOSCOW.0,
                lon: MOSCOW.1,
                utc_offset_h: 3.0,
                turbidity: SunParams::default().turbidity,
            }]);
        }
        self.bounded(specs.len(), specs[0].span(), "place", 1, limits::MAX_PLACES)?;
        let mut out: Vec<Place> = Vec::with_capacity(specs.len());
        for s in specs {
            let p = s.get_ref();
            let name = self.name(&p.name, "place.name")?;
            if out.iter().any(|q| q.name == name) {
                return Err(self.invalid(
                    p.name.span(),
                    "place.name",
                    format!("{name:?} names two places"),
                ));
            }
            let range = |v: &Spanned<f64>, field: &str, lim: f64| {
                let x = *v.get_ref();
                if x.is_finite() && x.abs() <= lim {
                    Ok(x)
                } else {
                    Err(self.invalid(v.span(), field, format!("must be within ±{lim}, got {x}")))
                }
            };
            out.push(Place {
                name,
                lat: range(&p.lat, "place.lat", 90.0)?,
                lon: range(&p.lon, "place.lon", 180.0)?,
                utc_offset_h: range(&p.utc_offset, "place.utc_offset", 14.0)?,
                turbidity: match &p.turbidity {
                    None => SunParams::default().turbidity,
                    Some(t) => {
                        let x = *t.get_ref();
                        if !(x.is_finite() && (2.0..=10.0).contains(&x)) {
                            return Err(self.invalid(
                                t.span(),
                                "place.turbidity",
                                format!("must be between 2 (very clear) and 10 (hazy), got {x}"),
                            ));
                        }
                        x
                    }
                },
            });
        }
        Ok(out)
    }

    fn fabrics(
        &self,
        specs: &[Spanned<FabricSpec>],
        dir: &Path,
    ) -> Result<Vec<Fabric>, CatalogueError> {
        if specs.is_empty() {
            return Err(self.invalid(
                0..0,
                "fabric",
                "no fabric: add [[fabric]] entries with weave = \"FILE\"".into(),
            ));
        }
        self.bounded(
            specs.len(),
            specs[0].span(),
            "fabric",
            1,
            limits::MAX_FABRICS,
        )?;
        let mut out: Vec<Fabric> = Vec::with_capacity(specs.len());
        for s in specs {
            let f = s.get_ref();
            let given = Path::new(f.weave.get_ref());
            if f.weave.get_ref().is_empty() {
                return Err(self.invalid(f.weave.span(), "fabric.weave", "empty path".into()));
            }
            let weave: PathBuf = dir
                .join(given)
                .components()
                .filter(|c| *c != Component::CurDir)
                .collect();
            let name = match &f.name {
                Some(n) => self.name(n, "fabric.name")?,
                None => {
                    let stem = Spanned::new(f.weave.span(), super::stem(given));
                    self.name(&stem, "fabric.weave")?
                }
            };
            if let Some(other) = out.iter().find(|o| o.name == name) {
                return Err(self.invalid(
                    f.weave.span(),
                    "fabric",
                    format!(
                        "two fabrics are named {name:?} ({} and {}): give one a name = \"…\"",
                        other.weave.display(),
                        weave.display()
                    ),
                ));
            }
            out.push(Fabric { name, weave });
        }
        Ok(out)
    }
}

fn seconds(t: LocalTime) -> f64 {
    f64::from(t.hour * 3600 + t.minute * 60) + t.second
}

/// The time of day `s` seconds after midnight (`s` < 86 400).
fn time_at(s: f64) -> LocalTime {
    let whole = s.floor();
    let (hour, minute) = ((whole / 3600.0) as u32, ((whole % 3600.0) / 60.0) as u32);
    let second = s - f64::from(hour * 3600 + minute * 60);
    LocalTime::new(hour.min(23), minute, second.clamp(0.0, 59.999_999))
        .expect("a time within the day")
}

/// The key of the `key = value` line at `offset` (with its `[table]`), for syntax errors.
fn key_at(source: &str, offset: usize) -> String {
    let before = &source[..offset.min(source.len())];
    let line_start = before.rfind('\n').map_or(0, |n| n + 1);
    let line = source[line_start..].lines().next().unwrap_or("");
    let key = line.split_once('=').map(|(k, _)| k.trim()).unwrap_or("");
    let table = before[..line_start]
        .lines()
        .rev()
        .map(str::trim)
        .find(|l| l.starts_with('['))
        .map(|l| l.trim_matches(|c| c == '[' || c == ']').trim());
    match (table, key.is_empty()) {
        (Some(t), false) => format!("{t}.{key}"),
        (Some(t), true) => t.to_owned(),
        (None, false) => key.to_owned(),
        (None, true) => "catalogue".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<Catalogue, CatalogueError> {
        Catalogue::parse(Path::new("/cat/catalogue.toml"), text)
    }

    #[test]
    fn defaults_and_paths_relative_to_the_catalogue() {
        let c = parse("[[fabric]]\nweave = \"./w/paper.toml\"\n").unwrap();
        assert_eq!(c.fabrics[0].weave, Path::new("/cat/w/paper.toml"));
        assert_eq!(c.fabrics[0].name, "paper");
        assert_eq!(c.places[0].name, "moscow");
        assert_eq!(c.times.len(), 2);
        assert_eq!(c.params, BakeParams::default());
    }

    #[test]
    fn ranges_are_merged_sorted_and_deduplicated() {
        let c = parse(
            "[suns]\ntimes = [\"12:00\", \"09:30\"]\n\
             ranges = [{ from = \"09:00\", to = \"12:00\", every = \"01:00\" }]\n\
             [[fabric]]\nweave = \"a.toml\"\n",
        )
        .unwrap();
        let labels: Vec<String> = c
            .times
            .iter()
            .map(|&t| super::super::time_label(t))
            .collect();
        assert_eq!(labels, ["09:00", "09:30", "10:00", "11:00", "12:00"]);
    }

    #[test]
    fn errors_name_line_and_field() {
        let e = parse("[[fabric]]\nweave = \"a.toml\"\n[bake]\nphotons = 1\n")
            .unwrap_err()
            .to_string();
        assert_eq!(
            e,
            "/cat/catalogue.toml:4: bake.photons: must be between 2 and 16777216, got 1"
        );
        let e = parse("[[fabric]]\nweave = \"a.toml\"\n[[place]]\nname = \"x\"\nlat = \"n\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("/cat/catalogue.toml:5: place.lat:"), "{e}");
        let e = parse("[[fabric]]\nweave = \"a.toml\"\n[[fabric]]\nweave = \"b/a.toml\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":4: fabric: two fabrics are named \"a\""), "{e}");
        let e = parse(
            "[suns]\nranges = [{ from = \"00:00\", to = \"23:59\", every = \"00:00:30\" }]\n\
             [[fabric]]\nweave = \"a.toml\"\n",
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains(":2: suns.ranges: more than 1440 times"), "{e}");
        let e = parse("[[fabric]]\nweave = \"a.toml\"\nname = \"../x\"\n")
            .unwrap_err()
            .to_string();
        assert!(e.contains(":3: fabric.name:"), "{e}");
    }

    #[test]
    fn a_sun_below_the_horizon_is_refused_or_skipped() {
        let text = |mode: &str| {
            format!(
                "[suns]\ntimes = [\"02:00\", \"12:00\"]\nbelow_horizon = \"{mode}\"\n\
                 [[fabric]]\nweave = \"a.toml\"\n"
            )
        };
        let e = parse(&text("error"))
            .unwrap()
            .bakes()
            .unwrap_err()
            .to_string();
        assert!(e.contains("place moscow, 2026-06-21, 02:00"), "{e}");
        let bakes = parse(&text("skip")).unwrap().bakes().unwrap();
        assert_eq!(bakes.len(), 1);
        assert_eq!(bakes[0].suns.len(), 1);
        assert_eq!(bakes[0].file, Path::new("a/moscow-2026-06-21.bake"));
    }

    #[test]
    fn the_sky_keys_set_the_bakes_sky_or_turn_it_off() {
        let with = |keys: &str| parse(&format!("[[fabric]]\nweave = \"a.toml\"\n[bake]\n{keys}"));
        let c = with("sky_rays = 4\nsky_model = \"preetham\"\nground_albedo = 0.5\n").unwrap();
        let sky = c.params.sky.unwrap();
        assert_eq!(sky.rays_per_cell, 4);
        assert_eq!(sky.sky.model, SkyModel::Preetham);
        assert_eq!(sky.sky.ground_albedo, 0.5);
        assert_eq!(with("sky = false\n").unwrap().params.sky, None);
        let e = with("sky = false\nsky_rays = 4\n").unwrap_err().to_string();
        assert!(
            e.contains(":5: bake.sky_rays: sets the sky, which sky = false"),
            "{e}"
        );
        let e = with("ground_albedo = 1.5\n").unwrap_err().to_string();
        assert!(
            e.contains(":4: bake.ground_albedo: must be a reflectance"),
            "{e}"
        );
        let e = with("sky_model = \"cie\"\n").unwrap_err().to_string();
        assert!(e.contains(":4: bake.sky_model: must be"), "{e}");
        let e = with("sky_rays = 0\n").unwrap_err().to_string();
        assert!(e.contains(":4: bake.sky_rays: must be between 1"), "{e}");
    }

    #[test]
    fn a_places_turbidity_reaches_its_suns() {
        let place = |t: &str| {
            parse(&format!(
                "[[place]]\nname = \"x\"\nlat = 10\nlon = 20\nutc_offset = 1\n{t}\
                 [[fabric]]\nweave = \"a.toml\"\n"
            ))
        };
        let c = place("turbidity = 6.5\n").unwrap();
        let bakes = c.bakes().unwrap();
        assert!(bakes[0].suns.iter().all(|s| s.params.turbidity == 6.5));
        let default = place("").unwrap().places[0].turbidity;
        assert_eq!(default, SunParams::default().turbidity);
        let e = place("turbidity = 12\n").unwrap_err().to_string();
        assert!(e.contains(":6: place.turbidity: must be between 2"), "{e}");
    }
}
