//! Bake: the precomputed lighting of fabrics under their sun positions — per yarn the shadow
//! mask `S`, and L2 and L3 on their grids.
//!
//! [`bake_weaves`] bakes several weaves in one run and shares what they have in common: one F
//! per distinct yarn medium and radius across all weaves (the same material parameters give
//! the same F), one geometry and one ray backend per weave for all its sun positions, one L2
//! kernel per distinct (F, yarn length), and — with [`BakeParams::share_repeat`] — one set of
//! tables per class of yarns that the weave's repeat maps onto each other ([`repeat`]).
//! [`store`] writes and reads the file, refusing one whose weave file or parameters have
//! changed since (the [`fingerprint`]).

pub mod cache;
pub mod catalogue;
pub mod part;
pub mod plan;
pub mod repeat;
pub mod store;

use crate::geometry::{FabricGeometry, GeometryError, GeometryOptions, YarnGeometry};
use crate::light::interreflection::{self, GatherPaths, InterreflectionParams, LitYarn, SkySeen};
use crate::light::radiance::{self, BakedLighting, Phong, RadianceGrid, YarnLighting};
use crate::light::shadow::{ShadowError, ShadowMask};
use crate::light::single_scatter::{self, ExitDirections, YarnSunlight};
use crate::light::sky::{Sky, SkyError, SkyParams};
use crate::light::sky_exposure::{self, DEFAULT_SKY_RAYS, SkyExposure, SkyPaths, SkyRays};
use crate::light::subsurface::SubsurfaceKernel;
use crate::light::sun::{LocalTime, Sun, SunError, SunParams};
use crate::optics::MediumError;
use crate::optics::grid::{BssrdfGrid, BssrdfParams, GridError};
use crate::optics::medium::Medium;
use crate::rays::RayBackend;
use crate::rays::select::{self, SelectError};
use crate::scene::{BuildSeconds, Scene};
use crate::timing::seconds_since;
use crate::weave::{Fabric, WeaveError};
use cache::BssrdfCache;
use rayon::prelude::*;
use repeat::RepeatClasses;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Instant;
use thiserror::Error;

/// Photons per incident direction of the F baked for a bake by default, `bake-bssrdf`'s too
/// ([`crate::optics::grid::DEFAULT_PHOTONS_PER_DIRECTION`], 2¹⁴): since F's cells around the
/// yarn hold the kernel between L2's cells, F's noise reaches the image, and on the paper's
/// 1024² crops 2¹⁴ is 0.004–0.008 better per pixel than 2¹² at three of four frames (0.003
/// worse at the fourth), while 2¹⁶ is within 0.002 of 2¹⁴ (`docs/bench/bias.md`). F is baked once per material and cached
/// (0.5 s a material here, against 0.15 s at 2¹²).
pub const DEFAULT_BAKE_PHOTONS: u64 = crate::optics::grid::DEFAULT_PHOTONS_PER_DIRECTION;

/// Everything besides the weave and the suns that determines a bake.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeParams {
    /// Cell size of the shadow-mask grid, mm; also the row height along the yarn of the stored
    /// L2, L3 and sky tables where it spans at least two of F's rows (they are gathered on F's
    /// rows and averaged onto it).
    pub uv_spacing_mm: f64,
    /// Photons per incident direction of each material's F.
    pub photons_per_direction: u64,
    /// L3's estimator; `rays_per_cell = 0` turns L3 off (its grids are zero).
    pub interreflection: InterreflectionParams,
    /// Ray backend name (see `rays::select`).
    pub backend: String,
    /// Bake one yarn per class of yarns equal up to a translation of the weave's repeat and
    /// share its tables ([`repeat`]). On by default: on the paper's scene it bakes 16 of 40
    /// yarns, and the image error it causes equals the Monte Carlo noise of L3
    /// (`docs/bench/bake.md`). Absent from older files, which shared nothing.
    #[serde(default)]
    pub share_repeat: bool,
    /// How far a yarn's neighbourhood reaches for [`share_repeat`](Self::share_repeat), mm;
    /// `None`: [`repeat::default_reach_mm`] of the fabric's thickness and each sun's own elevation
    /// ([`SunClasses`]): a fixed reach gives every sun the same classes.
    #[serde(default)]
    pub repeat_reach_mm: Option<f64>,
    /// Incident-direction cells `[θ_l, φ_l]` of each material's F; `None`: F's default
    /// (16 × 16, the paper's). Left out of the file when `None`, so older bakes keep their
    /// fingerprint.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub incident_cells: Option<[usize; 2]>,
    /// The sky as a second light (`None`: the sun alone, as bakes without the field were).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sky: Option<SkyLight>,
    /// The sun's single scattering in round, index-matched yarns is computed in each yarn's
    /// own bent shape (`light::single_scatter`) and F gathers only the light of two events or
    /// more; `false`: F's straight cylinder holds all of it. On by default; absent from (and
    /// `false` in) older files, which were baked without it.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub single_scatter: bool,
}

/// The sky as a bake's second light: its model, and how its light on each cell is sampled
/// ([`SkyExposure`]); its turbidity is each sun position's.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SkyLight {
    /// The analytic sky.
    #[serde(flatten)]
    pub sky: SkyParams,
    /// Stratified rays per L2-grid cell towards the sky (their streams are seeded by L3's
    /// seed).
    pub rays_per_cell: u32,
}

impl Default for SkyLight {
    fn default() -> Self {
        Self {
            sky: SkyParams::default(),
            rays_per_cell: DEFAULT_SKY_RAYS,
        }
    }
}

impl SkyLight {
    /// The sky over sun position `s` (refused as the sky model refuses it).
    pub fn over(&self, s: &SunPosition) -> Result<Sky, BakeError> {
        Sky::new(&s.sun, s.params.turbidity, &self.sky).map_err(|error| BakeError::Sky {
            label: s.label.clone(),
            error,
        })
    }
}

impl Default for BakeParams {
    fn default() -> Self {
        Self {
            uv_spacing_mm: GeometryOptions::default().uv_spacing_mm,
            photons_per_direction: DEFAULT_BAKE_PHOTONS,
            interreflection: InterreflectionParams::default(),
            backend: default_backend().to_owned(),
            share_repeat: true,
            repeat_reach_mm: None,
            incident_cells: None,
            sky: Some(SkyLight::default()),
            single_scatter: true,
        }
    }
}

/// Embree's round curves where this build has them, else the exact obvhs segments.
pub fn default_backend() -> &'static str {
    ["embree-curve", "obvhs-segments"]
        .into_iter()
        .find(|n| select::info(n).is_ok())
        .expect("obvhs-segments is always built")
}

/// One sun position of a bake: its label ([`time_label`] of the local time), what fixed it,
/// and the sun. Its JSON is the bake file's record of the sun (`store`) and the renderers'
/// image metadata is read from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SunPosition {
    /// [`time_label`] of `params.time`.
    pub label: String,
    /// When and where the sun was computed.
    pub params: SunParams,
    /// The sun then and there.
    pub sun: Sun,
}

/// The one label of a local time in bakes, fingerprints and reports: `HH:MM` for a whole
/// minute (`12:00`, as `--times` takes it), else `HH:MM:SS[.sss]`. However the time was
/// written (`12:00`, `12:00:00`, ` 12:0:0`), the same time gets the same label.
pub fn time_label(time: LocalTime) -> String {
    if time.second == 0.0 {
        format!("{:02}:{:02}", time.hour, time.minute)
    } else {
        time.to_string()
    }
}

/// Why a bake failed, from reading the weave to baking its lighting.
#[derive(Debug, Error)]
pub enum BakeError {
    /// The weave file (or the draft it names) could not be read or parsed.
    #[error(transparent)]
    Weave(#[from] WeaveError),
    /// The weave's geometry could not be built.
    #[error("{path}: {source}")]
    Geometry {
        /// The weave file the geometry was built from.
        path: PathBuf,
        /// What geometry reported.
        source: GeometryError,
    },
    /// No ray backend could be set up.
    #[error(transparent)]
    Backend(#[from] SelectError),
    // Errors are shown in the message, not chained as sources, so the CLI prints them once.
    /// A sun position could not be placed in the sky.
    #[error("sun position {label}: {error}")]
    Sun {
        /// The sun position's label as given.
        label: String,
        /// What the sun model reported.
        error: SunError,
    },
    /// The sky over a sun position could not be made.
    #[error("sky over sun position {label}: {error}")]
    Sky {
        /// The sun position's label.
        label: String,
        /// What the sky model reported.
        error: SkyError,
    },
    /// A material's scattering medium is invalid.
    #[error("material {name}: {source}")]
    Medium {
        /// The material's name.
        name: String,
        /// What the medium reported.
        source: MediumError,
    },
    /// A material's BSSRDF F could not be baked.
    #[error("material {name}: F: {source}")]
    Bssrdf {
        /// The material's name.
        name: String,
        /// What the F grid reported.
        source: GridError,
    },
    /// A shadow mask could not be built.
    #[error(transparent)]
    Shadow(#[from] ShadowError),
    /// The yarns' materials have different extinction τ, which the one-path-length ray backends
    /// cannot shadow.
    #[error(
        "{path}: materials differ in extinction τ ({list}): the ray backends report one path \
         length through all yarns, so shadows need one τ"
    )]
    MixedTau {
        /// The weave file.
        path: PathBuf,
        /// The materials and their τ, for the message.
        list: String,
    },
    /// A bake parameter is out of range.
    #[error("bake parameter {name} = {value}: {reason}")]
    Param {
        /// The parameter's name.
        name: &'static str,
        /// Its value as given.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The bake was given no sun position.
    #[error("no sun positions to bake")]
    NoSuns,
    /// The bake was given no weave.
    #[error("no weaves to bake")]
    NoWeaves,
}

/// Wall-clock seconds of each stage of a bake (summed over sun positions; over weaves too in a
/// [`BakeRun`]'s total).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct StageSeconds {
    /// Weave files read, geometry and ray backend built (not the repeat detection between
    /// them: `repeat_s`).
    pub prepare_s: f64,
    /// Every distinct F read from the cache or baked.
    pub bssrdf_s: f64,
    /// L2 kernels made from F.
    pub kernels_s: f64,
    /// Repeat classes found (with `share_repeat`).
    pub repeat_s: f64,
    /// Shadow-mask rays.
    pub shadow_s: f64,
    /// L2: the sun's power per cell and the BSSRDF gather.
    pub l2_s: f64,
    /// The sky: its rays from every cell, and its L2.
    pub sky_s: f64,
    /// L3: hemisphere rays and the response of the surface and the BSSRDF.
    pub l3_s: f64,
}

impl StageSeconds {
    fn add(&mut self, other: &Self) {
        self.prepare_s += other.prepare_s;
        self.bssrdf_s += other.bssrdf_s;
        self.kernels_s += other.kernels_s;
        self.repeat_s += other.repeat_s;
        self.shadow_s += other.shadow_s;
        self.l2_s += other.l2_s;
        self.sky_s += other.sky_s;
        self.l3_s += other.l3_s;
    }
}

/// One distinct F of a bake run.
#[derive(Clone, Debug, Serialize)]
pub struct BssrdfReport {
    /// The materials that use it, as `weave-file-stem:material`.
    pub materials: Vec<String>,
    /// Read from the cache directory rather than baked.
    pub cached: bool,
    /// [`exit_anisotropy`](crate::light::subsurface::exit_anisotropy): the error of storing L2
    /// as Lambertian.
    pub exit_anisotropy: f64,
}

/// What a bake of one weave made.
pub struct Baked {
    /// The bake itself, as written to its file.
    pub bake: store::Bake,
    /// Yarns actually baked under the sun position with the most (repeat classes; all yarns
    /// without `share_repeat`).
    pub baked_yarns: usize,
    /// Yarns baked under each sun position, in the bake's order.
    pub baked_yarns_per_sun: Vec<usize>,
    /// The largest neighbourhood reach the repeat classes were found with (the lowest sun's),
    /// mm (`None`: not shared).
    pub repeat_reach_mm: Option<f64>,
    /// This weave's stages (`prepare_s` overlaps other weaves'; `bssrdf_s` is the run's).
    pub seconds: StageSeconds,
}

/// What [`bake_weaves`] made: one [`Baked`] per weave, in the order given.
pub struct BakeRun {
    /// One bake per weave, in the order given.
    pub weaves: Vec<Baked>,
    /// The F of each distinct material, with whether it was read from the cache.
    pub bssrdf: Vec<BssrdfReport>,
    /// Every stage's wall time over the whole run.
    pub seconds: StageSeconds,
}

/// Stages [`bake_weaves`] reports, for progress bars.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// F of one material is ready.
    Bssrdf {
        /// F was read from the cache directory rather than baked.
        cached: bool,
    },
    /// One sun position of one weave is done.
    SunPosition,
}

/// `fingerprint` of a weave's source bytes ([`crate::weave::source_bytes`]: the weave file and
/// the draft it names), the bake's parameters and suns, the solid and precision of the ray
/// backend those parameters name, and the bake file's format version: any change to one of
/// them makes another fingerprint, so a stale bake is refused.
pub fn fingerprint(weave_bytes: &[u8], params: &BakeParams, suns: &[SunPosition]) -> String {
    let mut p = crc32fast::Hasher::new();
    p.update(
        serde_json::to_string(params)
            .expect("params serialise")
            .as_bytes(),
    );
    for s in suns {
        p.update(s.label.as_bytes());
        p.update(
            serde_json::to_string(&s.params)
                .expect("sun serialises")
                .as_bytes(),
        );
    }
    // A backend's name alone could come to mean another solid; its declared solid cannot.
    let solid = crate::rays::select::info(&params.backend)
        .map(|b| format!("{:?}/{:?}", b.shape, b.precision))
        .unwrap_or_else(|_| "unknown".to_owned());
    format!(
        "{};params-crc32:{:08x};solid:{solid};format:{}",
        weave_fingerprint(weave_bytes),
        p.finalize(),
        store::FORMAT_VERSION,
    )
}

/// The weave part of a [`fingerprint`] (before its `;`): what `store::check_weave` compares
/// with the weave file as it is now.
pub fn weave_fingerprint(weave_bytes: &[u8]) -> String {
    format!("weave-crc32:{:08x}", crc32fast::hash(weave_bytes))
}

/// The sun for each of `suns`, labelled by [`time_label`], refused below the horizon.
pub fn sun_positions(suns: &[SunParams]) -> Result<Vec<SunPosition>, BakeError> {
    suns.iter()
        .map(|params| {
            let label = time_label(params.time);
            Sun::lighting(params)
                .map(|sun| SunPosition {
                    label: label.clone(),
                    params: *params,
                    sun,
                })
                .map_err(|error| BakeError::Sun { label, error })
        })
        .collect()
}

/// Bakes the weave file at `weave_path` under `suns`: [`bake_weaves`] of one weave.
pub fn bake(
    weave_path: &Path,
    suns: &[SunPosition],
    params: &BakeParams,
    cache: Option<&BssrdfCache>,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<Baked, BakeError> {
    let mut run = bake_weaves(&[weave_path], suns, params, cache, progress)?;
    Ok(run.weaves.remove(0))
}

/// One weave, ready to light: its file's bytes (for the fingerprint), geometry and backend.
struct Prepared<'p> {
    path: &'p Path,
    bytes: Vec<u8>,
    fabric: Fabric,
    /// The weave-level warnings of loading it (yarns scaled to fit, defaults assumed).
    warnings: Vec<String>,
    geometry: FabricGeometry,
    backend: Box<dyn RayBackend>,
    /// The repeat classes under each sun position, and the reaches they were found with.
    repeat: SunClasses,
    tau: f64,
    /// Loading, geometry and backend, s.
    prepare_s: f64,
    /// Of `prepare_s`, the loading and geometry; the rest is the backend.
    geometry_s: f64,
    /// The repeat detection, s.
    repeat_s: f64,
}

impl Prepared<'_> {
    /// The weave's fabric, geometry and backend as a [`Scene`] to render.
    fn into_scene(self) -> Scene {
        Scene {
            options: self.geometry.options().clone(),
            fabric: self.fabric,
            geometry: self.geometry,
            backend: self.backend,
            build_seconds: BuildSeconds {
                geometry_s: self.geometry_s,
                backend_s: self.prepare_s - self.geometry_s,
            },
        }
    }
}

/// Bakes every weave file of `weaves` under `suns`. F of each distinct medium and radius is
/// read from `cache` when it holds F for exactly its parameters, else baked (once, for every
/// weave that uses it) and kept there. Weaves are read and built in parallel;
/// each stage of the lighting runs on all threads. The result of a weave does not depend on
/// which other weaves share the run, nor on the thread count.
pub fn bake_weaves(
    weaves: &[&Path],
    suns: &[SunPosition],
    params: &BakeParams,
    cache: Option<&BssrdfCache>,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<BakeRun, BakeError> {
    let run = bake_run(weaves, suns, params, cache, progress, None)?;
    Ok(BakeRun {
        weaves: run.lit.into_iter().map(|w| w.into_baked(params)).collect(),
        bssrdf: run.bssrdf,
        seconds: run.seconds,
    })
}

/// [`bake`], keeping what the bake built to light the weave: the fabric, its geometry and the
/// ray backend, ready to render the bake on (a render of a weave file in one process builds
/// them once, not twice).
pub fn bake_with_scene(
    weave_path: &Path,
    suns: &[SunPosition],
    params: &BakeParams,
    cache: Option<&BssrdfCache>,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<BakedScene, BakeError> {
    let mut run = bake_run(&[weave_path], suns, params, cache, progress, None)?;
    let mut p = run.prepared.remove(0);
    Ok(BakedScene {
        baked: run.lit.remove(0).into_baked(params),
        warnings: std::mem::take(&mut p.warnings),
        scene: p.into_scene(),
    })
}

/// What [`bake_with_scene`] made.
pub struct BakedScene {
    /// The bake, as [`bake`] makes it.
    pub baked: Baked,
    /// The fabric, geometry and backend it was lit on (`options` the bake's grid).
    pub scene: Scene,
    /// The weave-level warnings of loading the weave file, for the user.
    pub warnings: Vec<String>,
}

/// What [`bake_yarn_range`] made.
pub struct YarnRangeRun {
    /// The range's tables under every sun position, with the fingerprint
    /// [`part::range_fingerprint`] of the whole weave's bake of those suns.
    pub part: part::BakePart,
    /// Yarns the whole weave's bake bakes under its sun with the most (the range is among
    /// them).
    pub baked_yarns: usize,
    /// The largest neighbourhood reach the repeat classes were found with (the lowest sun's),
    /// mm (`None`: not shared).
    pub repeat_reach_mm: Option<f64>,
    /// The F of each distinct material, with whether it was read from the cache.
    pub bssrdf: Vec<BssrdfReport>,
    /// Every stage's wall time.
    pub seconds: StageSeconds,
}

/// Bakes the weave file at `weave` under `suns` for the baked yarns `l3_yarns` (a range of
/// positions in the bake's list of baked yarns, [`part::baked_yarns`]): a plan's
/// unit of a huge fabric split by yarn ranges ([`plan`]). Its S, L2 and L3 of those yarns
/// are those [`bake`] computes for them, bit for bit: S and L2 of a yarn depend on that yarn
/// alone, and L3's random streams are keyed by (seed, bounce, yarn, cell), not by what else is
/// computed ([`interreflection::bounces_of`]; its bounces before the last are computed on
/// every baked yarn).
///
/// L3 of a yarn gathers the L1 + L2 of every yarn its rays hit, so the run computes S and L2
/// of *all* baked yarns under each sun and L3 of the range only, and keeps the range's tables
/// alone from one sun to the next (its memory is one sun of every yarn plus the range's
/// tables under all its suns). Recomputing S and L2 in every unit rather than handing them
/// between tasks keeps the units independent (one array job, no dependency between tasks, no
/// exchange files): measured on
/// `weaves/paper.toml` (`weavelight bake weaves/paper.toml --threads 1 --json`, default
/// parameters, 2 suns, 16 of 40 yarns baked) the stages took S 1.49 s, L2 1.26 s and L3
/// 4.36 s of 7.1 s, so S + L2 are ~39 % of a sun's work and L3 ~61 %, as the plan's cost
/// model has it ([`plan::CORE_S_PER_CELL`] against [`plan::CORE_S_PER_CELL_RAY`] × 20 rays).
/// A range of `1/k` of the yarns thus costs ~0.39 + 0.61/k of the whole fabric's sun: the
/// split bounds a task's time (to no less than S + L2 of the fabric), at the price of
/// recomputing S + L2 `k` times.
pub fn bake_yarn_range(
    weave: &Path,
    suns: &[SunPosition],
    params: &BakeParams,
    cache: Option<&BssrdfCache>,
    progress: &(dyn Fn(Stage) + Sync),
    l3_yarns: Range<usize>,
) -> Result<YarnRangeRun, BakeError> {
    let range = l3_yarns.clone();
    let LitRun {
        mut lit,
        bssrdf,
        seconds,
        ..
    } = bake_run(&[weave], suns, params, cache, progress, Some(l3_yarns))?;
    let w = lit.remove(0);
    let baked_yarns = w.most_baked();
    let Kept::Range {
        surfaces, times, ..
    } = w.kept
    else {
        unreachable!("a bake of a yarn range keeps the range's tables")
    };
    Ok(YarnRangeRun {
        part: part::BakePart::new(
            part::range_fingerprint(&w.fingerprint, &range),
            range,
            surfaces,
            times,
        ),
        baked_yarns,
        repeat_reach_mm: w.repeat_reach_mm,
        bssrdf,
        seconds,
    })
}

/// The tables the lighting of one weave kept.
enum Kept {
    /// Every yarn's, under each sun position.
    Every(Vec<store::BakedTime>),
    /// A yarn range's (the run's L3 was of the range only), and every yarn's surface.
    Range {
        /// The positions among each sun's baked yarns whose tables are kept.
        range: Range<usize>,
        surfaces: Vec<store::YarnSurface>,
        times: Vec<part::PartTime>,
    },
}

/// One weave of a [`bake_run`]: its kept tables and what the bake file says of them.
struct LitWeave {
    kept: Kept,
    fingerprint: String,
    weave: String,
    /// Yarns baked under each sun position.
    baked_yarns: Vec<usize>,
    repeat_reach_mm: Option<f64>,
    /// This weave's stages (`prepare_s` overlaps other weaves'; `bssrdf_s` is the run's).
    seconds: StageSeconds,
}

impl LitWeave {
    /// Yarns baked under the sun position with the most.
    fn most_baked(&self) -> usize {
        self.baked_yarns.iter().copied().max().unwrap_or(0)
    }

    /// The bake of a weave whose every yarn's tables were kept.
    fn into_baked(self, params: &BakeParams) -> Baked {
        let baked_yarns = self.most_baked();
        let Kept::Every(times) = self.kept else {
            unreachable!("a bake of every yarn keeps every yarn's tables")
        };
        Baked {
            bake: store::Bake {
                fingerprint: self.fingerprint,
                weave: self.weave,
                params: params.clone(),
                times,
            },
            baked_yarns,
            baked_yarns_per_sun: self.baked_yarns,
            repeat_reach_mm: self.repeat_reach_mm,
            seconds: self.seconds,
        }
    }
}

/// [`bake_weaves`], with L3 of only the baked yarns `l3_yarns` when given; the prepared
/// weaves (fabric, geometry, backend), the run's F reports and stage times.
fn bake_run<'p>(
    weaves: &[&'p Path],
    suns: &[SunPosition],
    params: &BakeParams,
    cache: Option<&BssrdfCache>,
    progress: &(dyn Fn(Stage) + Sync),
    l3_yarns: Option<Range<usize>>,
) -> Result<LitRun<'p>, BakeError> {
    check_params(weaves, suns, params)?;
    let mut total = StageSeconds::default();

    let t = Instant::now();
    let prepared: Vec<Prepared<'p>> = weaves
        .par_iter()
        .map(|path| prepare(path, params, suns))
        .collect::<Result<_, _>>()?;
    // The repeat detection runs inside each weave's preparation and is counted as its own stage
    // (added per weave below): the wall time is split between the two in the weaves' ratio.
    let (own, repeat) = prepared
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p.prepare_s, b + p.repeat_s));
    total.prepare_s = seconds_since(t) * own / (own + repeat).max(f64::MIN_POSITIVE);

    let t = Instant::now();
    let distinct = DistinctBssrdfs::of(&prepared, params)?;
    let (fs, reports) = distinct.load_or_bake(cache, progress)?;
    let mut fs: Vec<Option<BssrdfGrid>> = fs.into_iter().map(Some).collect();
    total.bssrdf_s = seconds_since(t);

    let mut baked = Vec::with_capacity(prepared.len());
    for (w, (p, f_of_yarn)) in prepared.iter().zip(&distinct.of_yarn).enumerate() {
        let t = Instant::now();
        let kernels = YarnKernels::new(&p.geometry, &fs, &distinct.f_params(), f_of_yarn);
        let kernels_s = seconds_since(t);
        // F is read only to make the kernels: each goes once no later weave needs it (a
        // flattened yarn's F is 100 MB, as much as the kernels made from it).
        for (i, f) in fs.iter_mut().enumerate() {
            let needed = |of: &Vec<YarnFs>| of.iter().any(|y| y.all == i || y.sun == i);
            if !distinct.of_yarn[w + 1..].iter().any(needed) {
                *f = None;
            }
        }
        let weave = light_weave(
            p,
            &kernels,
            kernels_s,
            suns,
            params,
            l3_yarns.clone(),
            progress,
        )?;
        total.add(&StageSeconds {
            prepare_s: 0.0,
            bssrdf_s: 0.0,
            ..weave.seconds
        });
        baked.push(LitWeave {
            seconds: StageSeconds {
                bssrdf_s: total.bssrdf_s,
                ..weave.seconds
            },
            ..weave
        });
    }
    Ok(LitRun {
        lit: baked,
        prepared,
        bssrdf: reports,
        seconds: total,
    })
}

/// What [`bake_run`] made.
struct LitRun<'p> {
    /// Each weave's kept tables, in the order given.
    lit: Vec<LitWeave>,
    /// Each weave as prepared (fabric, geometry, backend), in the same order.
    prepared: Vec<Prepared<'p>>,
    /// The F of each distinct material, with whether it was read from the cache.
    bssrdf: Vec<BssrdfReport>,
    /// Every stage's wall time over the whole run.
    seconds: StageSeconds,
}

/// The distinct F of a bake run: one per distinct (medium, radius) over all weaves, keyed by
/// its full parameters (the same material parameters give the same F), and for the yarns
/// whose sun's single scattering is computed in their own shape, the F of the same material
/// without single scattering.
struct DistinctBssrdfs {
    /// Each F's parameters and the materials that use it (`weave-file-stem:material`).
    params: Vec<(BssrdfParams, Vec<String>)>,
    /// The F of every yarn of every weave.
    of_yarn: Vec<Vec<YarnFs>>,
}

/// The two F a yarn's L2 gathers with, as indices into [`DistinctBssrdfs::params`].
#[derive(Clone, Copy, Debug, PartialEq)]
struct YarnFs {
    /// Every scattered exit: the sky's light and the light from other yarns.
    all: usize,
    /// The sun's light: `all`, or where the single scattering is computed apart
    /// ([`light::single_scatter`](crate::light::single_scatter)), the F without it.
    sun: usize,
}

impl DistinctBssrdfs {
    /// The F every yarn of every weave of `prepared` needs under `params`.
    fn of(prepared: &[Prepared<'_>], params: &BakeParams) -> Result<Self, BakeError> {
        let mut keys: Vec<String> = Vec::new();
        let mut distinct: Vec<(BssrdfParams, Vec<String>)> = Vec::new();
        let mut of_yarn = Vec::with_capacity(prepared.len());
        for p in prepared {
            let mut of_weave = Vec::with_capacity(p.geometry.yarns().len());
            for y in p.geometry.yarns() {
                let m = &p.fabric.materials[y.material()];
                let bssrdf = bssrdf_params(m, y.section(), params)?;
                let user = format!("{}:{}", stem(p.path), m.name);
                let mut index_of = |bssrdf: BssrdfParams, user: String| {
                    let key = serde_json::to_string(&bssrdf).expect("params serialise");
                    let i = match keys.iter().position(|k| *k == key) {
                        Some(i) => i,
                        None => {
                            keys.push(key);
                            distinct.push((bssrdf, Vec::new()));
                            keys.len() - 1
                        }
                    };
                    let users = &mut distinct[i].1;
                    if !users.contains(&user) {
                        users.push(user);
                    }
                    i
                };
                let all = index_of(bssrdf, user.clone());
                let sun = match sun_bssrdf_params(&bssrdf, y, params) {
                    Some(sun) => index_of(sun, format!("{user} (multiple scattering)")),
                    None => all,
                };
                of_weave.push(YarnFs { all, sun });
            }
            of_yarn.push(of_weave);
        }
        Ok(Self {
            params: distinct,
            of_yarn,
        })
    }

    /// The parameters of every distinct F, in order.
    fn f_params(&self) -> Vec<BssrdfParams> {
        self.params.iter().map(|(p, _)| *p).collect()
    }

    /// Every distinct F, read from `cache` or baked, in order, with its report.
    fn load_or_bake(
        &self,
        cache: Option<&BssrdfCache>,
        progress: &(dyn Fn(Stage) + Sync),
    ) -> Result<(Vec<BssrdfGrid>, Vec<BssrdfReport>), BakeError> {
        let mut fs: Vec<BssrdfGrid> = Vec::with_capacity(self.params.len());
        let mut reports = Vec::with_capacity(self.params.len());
        for (bssrdf, materials) in &self.params {
            let (mut f, cached) =
                cached_bssrdf(bssrdf, cache).map_err(|source| BakeError::Bssrdf {
                    name: materials.join(", "),
                    source,
                })?;
            progress(Stage::Bssrdf { cached });
            reports.push(BssrdfReport {
                materials: materials.clone(),
                cached,
                exit_anisotropy: crate::light::subsurface::exit_anisotropy(&f),
            });
            // The bake never reads F's standard error (the cache has it): without it F takes
            // half the memory, 100 MB less for each flattened yarn's F.
            f.f_se = Vec::new();
            fs.push(f);
        }
        Ok((fs, reports))
    }
}

/// The parameters of the F a yarn of material `m` and cross-section `section` is baked with:
/// the material's medium in the section's body, at the bake's photon count and incident grid.
pub fn bssrdf_params(
    m: &crate::weave::Material,
    section: &crate::weave::Section,
    params: &BakeParams,
) -> Result<BssrdfParams, BakeError> {
    let mut bssrdf = BssrdfParams {
        photons_per_direction: params.photons_per_direction,
        ..BssrdfParams::for_section(m, section).map_err(|source| BakeError::Medium {
            name: m.name.clone(),
            source,
        })?
    };
    if let Some([theta_l, phi_l]) = params.incident_cells {
        bssrdf.grid.theta_l = theta_l;
        bssrdf.grid.phi_l = phi_l;
    }
    Ok(bssrdf)
}

/// The F of the sun's gather on yarn `y` whose F is `bssrdf`, where it is another: the same F
/// without single scattering, which the bake then computes in the yarn's own shape
/// (`light::single_scatter`); `None` where F holds it all.
pub(crate) fn sun_bssrdf_params(
    bssrdf: &BssrdfParams,
    y: &YarnGeometry,
    params: &BakeParams,
) -> Option<BssrdfParams> {
    (params.single_scatter && single_scatter::applies(y, &bssrdf.medium)).then_some(BssrdfParams {
        multiple_only: true,
        ..*bssrdf
    })
}

fn check_params(
    weaves: &[&Path],
    suns: &[SunPosition],
    params: &BakeParams,
) -> Result<(), BakeError> {
    if weaves.is_empty() {
        return Err(BakeError::NoWeaves);
    }
    if suns.is_empty() {
        return Err(BakeError::NoSuns);
    }
    if params.photons_per_direction < 2 {
        return Err(BakeError::Param {
            name: "photons_per_direction",
            value: params.photons_per_direction.to_string(),
            reason: "must be at least 2",
        });
    }
    if let Some(cells) = params.incident_cells
        && cells.contains(&0)
    {
        return Err(BakeError::Param {
            name: "incident_cells",
            value: format!("{cells:?}"),
            reason: "needs at least one cell in θ_l and in φ_l",
        });
    }
    if let Some(sky) = &params.sky {
        if sky.rays_per_cell == 0 {
            return Err(BakeError::Param {
                name: "sky rays_per_cell",
                value: "0".into(),
                reason: "needs at least one ray (bake without a sky instead)",
            });
        }
        // Every sun position's sky, so a bad one is refused before anything is baked.
        for s in suns {
            sky.over(s)?;
        }
    }
    if let Some(reach) = params.repeat_reach_mm
        && !(reach.is_finite() && reach >= 0.0)
    {
        return Err(BakeError::Param {
            name: "repeat_reach_mm",
            value: reach.to_string(),
            reason: "must be a finite length ≥ 0",
        });
    }
    Ok(())
}

/// Reads one weave file, builds its geometry, finds its repeat classes under each of `suns`, then builds
/// its ray backend. The repeat comes before the backend because both hold much memory for a
/// while: on a 641 × 641 draft the detection's neighbourhoods take ~1.4 GB and Embree's curves
/// ~1.3 GB, and one after the other they never add up.
fn prepare<'p>(
    path: &'p Path,
    params: &BakeParams,
    suns: &[SunPosition],
) -> Result<Prepared<'p>, BakeError> {
    let t = Instant::now();
    let bytes = crate::weave::source_bytes(path)?;
    let crate::weave::Loaded { fabric, warnings } = crate::weave::load_with_warnings(path)?;
    let tau = fabric
        .common_tau_per_mm()
        .map_err(|list| BakeError::MixedTau {
            path: path.to_owned(),
            list,
        })?;
    let options = GeometryOptions {
        uv_spacing_mm: params.uv_spacing_mm,
        ..GeometryOptions::default()
    };
    let geometry =
        FabricGeometry::build(&fabric, &options).map_err(|source| BakeError::Geometry {
            path: path.to_owned(),
            source,
        })?;
    let geometry_s = seconds_since(t);

    let t = Instant::now();
    let repeat = SunClasses::detect(params, &fabric, &geometry, suns);
    let repeat_s = seconds_since(t);

    let t = Instant::now();
    let backend = select::backend(geometry.tubes(), &params.backend)?;
    Ok(Prepared {
        path,
        bytes,
        tau,
        fabric,
        warnings,
        geometry,
        backend,
        repeat,
        prepare_s: geometry_s + seconds_since(t),
        geometry_s,
        repeat_s,
    })
}

/// The lighting of one prepared weave under every sun position: its repeat classes, its L2
/// kernels, then one [`WeaveLighting::light_sun`] per sun (L3 of the baked yarns `l3_yarns`
/// only, when given).
fn light_weave(
    p: &Prepared<'_>,
    kernels: &YarnKernels,
    kernels_s: f64,
    suns: &[SunPosition],
    params: &BakeParams,
    l3_yarns: Option<Range<usize>>,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<LitWeave, BakeError> {
    let mut secs = StageSeconds {
        prepare_s: p.prepare_s,
        ..StageSeconds::default()
    };

    secs.repeat_s = p.repeat_s;
    secs.kernels_s = kernels_s;

    let mut kept = match &l3_yarns {
        None => Kept::Every(Vec::with_capacity(suns.len())),
        Some(r) => {
            check_range(&p.repeat, r)?;
            Kept::Range {
                range: r.clone(),
                surfaces: Vec::new(),
                times: Vec::with_capacity(suns.len()),
            }
        }
    };
    let lighting = WeaveLighting::new(p, kernels, params, l3_yarns.clone(), suns.len());
    for (s, classes) in suns.iter().zip(&p.repeat.classes) {
        let time = lighting.light_sun(s, classes, &mut secs)?;
        match &mut kept {
            Kept::Every(times) => times.push(time),
            // Only the range's tables outlive the sun.
            Kept::Range {
                range,
                surfaces,
                times,
            } => {
                if surfaces.is_empty() {
                    *surfaces = part::surfaces_of(&time.lighting);
                }
                times.push(part::PartTime::of_range(
                    &time.lighting,
                    &time.repeat,
                    range.clone(),
                ));
            }
        }
        progress(Stage::SunPosition);
    }
    Ok(LitWeave {
        kept,
        fingerprint: fingerprint(&p.bytes, params, suns),
        weave: p.path.display().to_string(),
        baked_yarns: p
            .repeat
            .classes
            .iter()
            .map(RepeatClasses::class_count)
            .collect(),
        repeat_reach_mm: p.repeat.largest_reach_mm(),
        seconds: secs,
    })
}

/// Refuses a yarn range that is empty or past the baked yarns of every sun position.
fn check_range(repeat: &SunClasses, range: &Range<usize>) -> Result<(), BakeError> {
    let most = repeat.most_baked();
    if range.is_empty() || range.end > most {
        return Err(BakeError::Param {
            name: "yarn range",
            value: format!("{}..{} of {most} baked yarns", range.start, range.end),
            reason: "must be a non-empty range of the baked yarns",
        });
    }
    Ok(())
}

/// A weave's repeat classes under each sun position of a bake ([`repeat`]): how far a yarn's
/// light comes from follows the sun's elevation, so a high sun lets most yarns share their
/// tables and a sun near the horizon few, and each sun's tables are shared as far as that
/// sun allows rather than as far as the lowest sun of the bake does.
pub(crate) struct SunClasses {
    /// The classes under each sun position, in the bake's order.
    pub(crate) classes: Vec<RepeatClasses>,
    /// The reach each sun's classes were found with, mm (`None`: sharing off).
    pub(crate) reaches_mm: Option<Vec<f64>>,
}

impl SunClasses {
    /// The classes of `fabric` (built as `geometry`) under each of `suns`: every yarn its own
    /// without [`BakeParams::share_repeat`], else [`RepeatClasses::detect`] at each sun's
    /// [`repeat_reach_mm`] (once per distinct reach).
    pub(crate) fn detect(
        params: &BakeParams,
        fabric: &Fabric,
        geometry: &FabricGeometry,
        suns: &[SunPosition],
    ) -> Self {
        if !params.share_repeat {
            return Self {
                classes: vec![RepeatClasses::unshared(geometry.yarns().len()); suns.len()],
                reaches_mm: None,
            };
        }
        let reaches: Vec<f64> = suns
            .iter()
            .map(|s| repeat_reach_mm(params, geometry, std::slice::from_ref(s)))
            .collect();
        let mut found: Vec<(u64, RepeatClasses)> = Vec::new();
        let classes = reaches
            .iter()
            .map(|&r| {
                if let Some((_, c)) = found.iter().find(|(bits, _)| *bits == r.to_bits()) {
                    return c.clone();
                }
                let c = RepeatClasses::detect(fabric, r);
                found.push((r.to_bits(), c.clone()));
                c
            })
            .collect();
        Self {
            classes,
            reaches_mm: Some(reaches),
        }
    }

    /// The most yarns any sun position bakes: what the yarn ranges of a plan tile.
    pub(crate) fn most_baked(&self) -> usize {
        self.classes
            .iter()
            .map(RepeatClasses::class_count)
            .max()
            .unwrap_or(0)
    }

    /// The largest reach (the lowest sun's), mm; `None` with sharing off.
    pub(crate) fn largest_reach_mm(&self) -> Option<f64> {
        self.reaches_mm
            .as_ref()
            .map(|r| r.iter().copied().fold(0.0, f64::max))
    }
}

/// How far the repeat classes look around each yarn, mm: [`BakeParams::repeat_reach_mm`], or
/// [`repeat::default_reach_mm`] of the fabric's thickness and the lowest of `suns` (a bake
/// finds each sun's classes at that sun's own reach, [`SunClasses`]).
pub fn repeat_reach_mm(
    params: &BakeParams,
    geometry: &FabricGeometry,
    suns: &[SunPosition],
) -> f64 {
    params.repeat_reach_mm.unwrap_or_else(|| {
        let (lo, hi) = geometry.bounds();
        let lowest = suns
            .iter()
            .map(|s| s.sun.apparent_elevation_deg)
            .fold(f64::INFINITY, f64::min);
        repeat::default_reach_mm(f64::from(hi.z - lo.z), lowest)
    })
}

/// The L2 kernels of one weave: one per distinct (F, yarn length), since yarns of one
/// material and length share it, and which ones each yarn uses.
struct YarnKernels {
    kernels: Vec<SubsurfaceKernel>,
    /// Per yarn of the geometry: indices into `kernels` of its kernel of every scattered exit
    /// and of its sun's kernel (the same, or the one without single scattering).
    of_yarn: Vec<(usize, usize)>,
    /// Per yarn whose sun's single scattering is computed apart: its medium and the exit
    /// directions it is evaluated at.
    single: Vec<Option<(Medium, Arc<ExitDirections>)>>,
}

impl YarnKernels {
    /// The kernels of `geometry`'s yarns, yarn `y` using the F of `fs` that `f_of_yarn[y]`
    /// names (which must be kept); `params[i]` are the parameters of `fs[i]`.
    fn new(
        geometry: &FabricGeometry,
        fs: &[Option<BssrdfGrid>],
        params: &[BssrdfParams],
        f_of_yarn: &[YarnFs],
    ) -> Self {
        let f_of = |f: usize| {
            fs[f]
                .as_ref()
                .expect("F is kept until its last weave's kernels")
        };
        let key = |y: &YarnGeometry, f: usize| {
            let (rows, steps) = SubsurfaceKernel::sharing_key(f_of(f), y.length());
            (f, rows, steps, y.length())
        };
        // One kernel per (F, rows, rounded row length): every yarn of a key gives the same
        // kernel, so the one built is the one each of them would have had.
        let mut keys: Vec<(usize, usize, u64, f64)> = geometry
            .yarns()
            .iter()
            .zip(f_of_yarn)
            .flat_map(|(y, fs)| [key(y, fs.all), key(y, fs.sun)])
            .collect();
        keys.sort_by_key(|&(f, rows, steps, _)| (f, rows, steps));
        keys.dedup_by_key(|&mut (f, rows, steps, _)| (f, rows, steps));
        let kernels = keys
            .par_iter()
            .map(|&(f, _, _, length)| SubsurfaceKernel::new(f_of(f), length))
            .collect();
        let index = |y: &YarnGeometry, f: usize| {
            let (f, rows, steps, _) = key(y, f);
            keys.binary_search_by_key(&(f, rows, steps), |&(f, r, s, _)| (f, r, s))
                .expect("every key has a kernel")
        };
        let of_yarn = geometry
            .yarns()
            .iter()
            .zip(f_of_yarn)
            .map(|(y, fs)| (index(y, fs.all), index(y, fs.sun)))
            .collect();
        // The exit directions of each F that leaves single scattering out, shared by its yarns.
        let mut directions: Vec<(usize, Arc<ExitDirections>)> = Vec::new();
        let single = f_of_yarn
            .iter()
            .map(|fs| {
                (fs.sun != fs.all).then(|| {
                    let d = match directions.iter().find(|(f, _)| *f == fs.sun) {
                        Some((_, d)) => d.clone(),
                        None => {
                            let d = Arc::new(ExitDirections::new(
                                &f_of(fs.sun).axes(),
                                crate::light::subsurface::DEFAULT_EXIT_BASIS,
                            ));
                            directions.push((fs.sun, d.clone()));
                            d
                        }
                    };
                    (params[fs.sun].medium, d)
                })
            })
            .collect();
        Self {
            kernels,
            of_yarn,
            single,
        }
    }

    /// The kernel of yarn `y` for every scattered exit.
    fn of(&self, y: usize) -> &SubsurfaceKernel {
        &self.kernels[self.of_yarn[y].0]
    }

    /// The L2 of yarn `y` under the sun: its kernel's gather of the sun's power, plus, where it
    /// is computed apart, the single scattering in the yarn's own shape.
    fn sun_l2(
        &self,
        yarn: &YarnGeometry,
        y: usize,
        mask: &ShadowMask,
        to_sun: glam::DVec3,
        irradiance: [f64; 3],
    ) -> RadianceGrid {
        let k = &self.kernels[self.of_yarn[y].1];
        let gathered = k.gather(&k.sun_power(yarn, mask, to_sun, irradiance));
        let Some((medium, directions)) = &self.single[y] else {
            return gathered;
        };
        let sun = YarnSunlight {
            to_sun,
            irradiance,
            mask,
        };
        let single = single_scatter::sun_single_scatter(yarn, medium, k.shape(), directions, sun);
        radiance::sum(&gathered, &single)
    }
}

/// `tables`, each made shareable.
fn shared<T>(tables: Vec<T>) -> Vec<Arc<T>> {
    tables.into_iter().map(Arc::new).collect()
}

/// What lighting one weave under one sun needs that does not depend on the sun.
struct WeaveLighting<'a> {
    p: &'a Prepared<'a>,
    kernels: &'a YarnKernels,
    params: &'a BakeParams,
    phongs: Vec<Phong>,
    /// The positions among each sun's baked yarns whose L3 is computed (`None`: all of them,
    /// as but in a yarn-range unit of a plan); the others' L3 is left zero.
    l3_yarns: Option<Range<usize>>,
    /// L3's gather rays, traced under the first sun that needs them and kept for the others.
    gather_paths: GatherPaths,
    /// The sky's rays, the same.
    sky_paths: SkyPaths,
}

/// Which yarns one sun position's tables are computed for, and who uses them.
struct SunTables {
    /// The yarns whose tables are computed: the representatives of their classes.
    baked_yarns: Vec<usize>,
    /// Where yarn `y`'s tables are among `baked_yarns`' (its representative's position).
    table_of: Vec<usize>,
    /// The positions in `baked_yarns` whose L3 is computed.
    l3_yarns: Range<usize>,
}

impl SunTables {
    /// The tables of `classes`, L3 of the positions `l3_yarns` among the baked yarns (those
    /// this sun has of them) or of all.
    fn new(classes: &RepeatClasses, l3_yarns: Option<Range<usize>>) -> Self {
        let yarn_count = classes.len();
        let baked_yarns: Vec<usize> = (0..yarn_count)
            .filter(|&y| classes.is_representative(y))
            .collect();
        let mut slot = vec![usize::MAX; yarn_count];
        for (i, &y) in baked_yarns.iter().enumerate() {
            slot[y] = i;
        }
        let table_of = (0..yarn_count)
            .map(|y| slot[classes.representative(y)])
            .collect();
        let n = baked_yarns.len();
        let l3_yarns = l3_yarns.map_or(0..n, |r| r.start.min(n)..r.end.min(n));
        Self {
            baked_yarns,
            table_of,
            l3_yarns,
        }
    }
}

impl<'a> WeaveLighting<'a> {
    fn new(
        p: &'a Prepared<'a>,
        kernels: &'a YarnKernels,
        params: &'a BakeParams,
        l3_yarns: Option<Range<usize>>,
        suns: usize,
    ) -> Self {
        // One sun uses each ray once: nothing to keep them for.
        let yarns = p.geometry.yarns().len();
        let (gather_paths, sky_paths) = match suns {
            0 | 1 => (GatherPaths::unkept(), SkyPaths::unkept()),
            _ => (
                GatherPaths::new(
                    yarns,
                    params.interreflection.bounces,
                    interreflection::DEFAULT_KEPT_SURFACES,
                ),
                SkyPaths::new(yarns, sky_exposure::DEFAULT_KEPT_SKY_RAYS),
            ),
        };
        let phongs = p
            .geometry
            .yarns()
            .iter()
            .map(|y| Phong::from_material(&p.fabric.materials[y.material()]))
            .collect();
        Self {
            p,
            kernels,
            params,
            phongs,
            l3_yarns,
            gather_paths,
            sky_paths,
        }
    }

    /// Every yarn's S, L2 and L3 under the sun position `s` (the representatives of
    /// `classes` computed, the others sharing their tables); each stage's time added to
    /// `secs`.
    fn light_sun(
        &self,
        s: &SunPosition,
        classes: &RepeatClasses,
        secs: &mut StageSeconds,
    ) -> Result<store::BakedTime, BakeError> {
        let (geometry, backend) = (&self.p.geometry, self.p.backend.as_ref());
        let to_sun = s.sun.direction();
        let irradiance = s.sun.rgb;
        let tables = SunTables::new(classes, self.l3_yarns.clone());

        let t = Instant::now();
        let masks: Vec<ShadowMask> = tables
            .baked_yarns
            .iter()
            .map(|&y| ShadowMask::compute(geometry, backend, y, to_sun, self.p.tau))
            .collect::<Result<_, _>>()?;
        secs.shadow_s += seconds_since(t);

        let t = Instant::now();
        let l2: Vec<_> = tables
            .baked_yarns
            .par_iter()
            .zip(&masks)
            .map(|(&y, mask)| {
                let l2 = self
                    .kernels
                    .sun_l2(&geometry.yarns()[y], y, mask, to_sun, irradiance);
                store::as_stored(&l2.with_rows(self.table_rows(y)))
            })
            .collect();
        secs.l2_s += seconds_since(t);

        let t = Instant::now();
        let (sky, l2, exposures) = match &self.params.sky {
            Some(p) => {
                let sky = p.over(s)?;
                let (l2, exposures) = self.sky_light(&tables, &sky, p, l2);
                (Some(sky), l2, exposures)
            }
            None => (None, l2, Vec::new()),
        };
        secs.sky_s += seconds_since(t);

        let t = Instant::now();
        let l3 = self.interreflection(
            &tables,
            &masks,
            &l2,
            (&exposures, sky.as_ref()),
            to_sun,
            irradiance,
        );
        secs.l3_s += seconds_since(t);

        // Yarns of one repeat class share their representative's tables.
        let (masks, l2, l3, exposures) = (shared(masks), shared(l2), shared(l3), shared(exposures));
        let yarns = (0..geometry.yarns().len())
            .map(|y| {
                let table = tables.table_of[y];
                YarnLighting {
                    length_mm: geometry.yarns()[y].length(),
                    phong: self.phongs[y],
                    shadow: Arc::clone(&masks[table]),
                    l2: Arc::clone(&l2[table]),
                    l3: Arc::clone(&l3[table]),
                    sky: exposures.get(table).map(Arc::clone),
                }
            })
            .collect();
        Ok(store::BakedTime {
            label: s.label.clone(),
            sun: s.clone(),
            repeat: classes.clone(),
            lighting: BakedLighting {
                to_sun,
                irradiance,
                sky,
                yarns,
            },
        })
    }

    /// Rows along yarn `y` of its stored L2, L3 and sky tables: F's rows (the L2 kernel's),
    /// or fewer where the bake's `(u, v)` spacing asks for cells of at least two of them. The
    /// gather runs on F's rows either way, and the rows are averaged down after it: a 68 cm yarn
    /// holds ~14 000 of F's rows (18 MB of L2 coefficients), which a bake at 1 mm cells, for a
    /// frame whose pixels span 0.66 mm, does not need.
    fn table_rows(&self, y: usize) -> usize {
        let kernel_rows = self.kernels.of(y).shape().1;
        let length = self.p.geometry.yarns()[y].length();
        let asked = (length / self.params.uv_spacing_mm).round().max(1.0) as usize;
        if asked * 2 <= kernel_rows {
            asked
        } else {
            kernel_rows
        }
    }

    /// The sky's light on the baked yarns: each one's [`SkyExposure`] (as the file stores it)
    /// and its L2 grid `sun_l2` with the sky's L2 added — the BSSRDF's response to `E_sky`,
    /// each ray's share entering through F's incident cell of its own direction.
    fn sky_light(
        &self,
        tables: &SunTables,
        sky: &Sky,
        params: &SkyLight,
        sun_l2: Vec<RadianceGrid>,
    ) -> (Vec<RadianceGrid>, Vec<SkyExposure>) {
        let geometry = &self.p.geometry;
        tables
            .baked_yarns
            .iter()
            .zip(sun_l2)
            .map(|(&y, sun_l2)| {
                let k = self.kernels.of(y);
                let (exposure, arriving) = SkyExposure::compute(
                    geometry,
                    self.p.backend.as_ref(),
                    y,
                    k.shape(),
                    &SkyRays {
                        sky,
                        tau_per_mm: self.p.tau,
                        rays_per_cell: params.rays_per_cell,
                        seed: self.params.interreflection.seed,
                    },
                    &|local| k.incident_cell(local),
                    &self.sky_paths,
                );
                let rows = self.table_rows(y);
                let sky_l2 = k
                    .directional_gather(&geometry.yarns()[y], &arriving)
                    .with_rows(rows);
                let l2 = radiance::sum(&sun_l2, &sky_l2);
                (store::as_stored(&l2), exposure.with_rows(rows).as_stored())
            })
            .unzip()
    }

    /// L3 of the baked yarns, one per entry of `masks` and `l2` (theirs): the bake's bounces
    /// of every yarn's L1 + L2, zero when the bake asks for no L3 rays and outside `l3_yarns`
    /// (whose intermediate bounces are still computed on every yarn: the last bounce of a
    /// range sees them all).
    fn interreflection(
        &self,
        tables: &SunTables,
        masks: &[ShadowMask],
        l2: &[RadianceGrid],
        (sky, sky_radiance): (&[SkyExposure], Option<&Sky>),
        to_sun: glam::DVec3,
        irradiance: [f64; 3],
    ) -> Vec<RadianceGrid> {
        // No L3 rays asked: the chart's "L3 off" point (a bake without inter-reflection).
        if self.params.interreflection.rays_per_cell == 0 {
            return l2
                .iter()
                .map(|g| RadianceGrid::zeros(g.nu(), g.nv()))
                .collect();
        }
        let lit: Vec<LitYarn<'_>> = (0..self.p.geometry.yarns().len())
            .map(|y| LitYarn {
                phong: self.phongs[y],
                shadow: &masks[tables.table_of[y]],
                kernel: self.kernels.of(y),
                l2: &l2[tables.table_of[y]],
                sky: sky_radiance.and_then(|sky_radiance| {
                    sky.get(tables.table_of[y]).map(|exposure| SkySeen {
                        exposure,
                        sky: sky_radiance,
                    })
                }),
                tau_per_mm: self.p.fabric.materials[self.p.geometry.yarns()[y].material()]
                    .tau_per_mm,
            })
            .collect();
        let mut of_range = interreflection::bounces_of(
            &self.p.geometry,
            self.p.backend.as_ref(),
            &lit,
            &tables.baked_yarns,
            &tables.table_of,
            &tables.baked_yarns[tables.l3_yarns.clone()],
            to_sun,
            irradiance,
            &self.params.interreflection,
            &self.gather_paths,
        )
        .into_iter();
        (0..l2.len())
            .map(|i| match tables.l3_yarns.contains(&i) {
                // Gathered on F's rows, kept on L2's.
                true => of_range
                    .next()
                    .expect("one grid per yarn of the range")
                    .with_rows(l2[i].nv()),
                false => RadianceGrid::zeros(l2[i].nu(), l2[i].nv()),
            })
            .collect()
    }
}

/// The file name of `path` without its extension (`weaves/paper.toml` → `paper`).
pub fn stem(path: &Path) -> String {
    path.file_stem()
        .map_or_else(|| "weave".to_owned(), |s| s.to_string_lossy().into_owned())
}

/// F for `params` from `cache` if it holds it (and whether it did); else baked and kept there.
fn cached_bssrdf(
    params: &BssrdfParams,
    cache: Option<&BssrdfCache>,
) -> Result<(BssrdfGrid, bool), GridError> {
    if let Some(f) = cache.and_then(|c| c.load(params)) {
        return Ok((f, true));
    }
    let (f, _) = BssrdfGrid::bake(params, || {})?;
    if let Some(c) = cache {
        c.store(params, &f);
    }
    Ok((f, false))
}
