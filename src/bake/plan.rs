//! A catalogue's bake split into work units for a batch system (a Slurm array job, a
//! Kubernetes Indexed Job): the plan ([`make`], a JSON file), one unit per task
//! ([`run_unit`]), and the merge of the units into the catalogue's bake files ([`merge`]),
//! byte for byte what [`super::catalogue`]'s single-machine bake writes.
//!
//! A unit is one fabric at one place on one date under a run of that day's sun positions (all
//! of them unless [`PlanOptions::suns_per_unit`] cuts the day into several units), for all its
//! baked yarns or — for a fabric too big for one task ([`yarn_ranges`]) — a range of them
//! (`first_yarn`, `yarns` among the bake's baked yarns, the repeat representatives in yarn
//! order): the ranges of one run of suns tile the baked yarns. A yarn-range unit computes S and
//! L2 of every baked yarn, since its L3 gathers light from all of them, and L3 of its range only
//! ([`super::bake_yarn_range`] gives the measured cost of that), and writes the range's tables
//! as a bake part ([`super::part`]) that the merge joins with the run's other parts. Everything
//! that could make a unit's tables depend on which suns or yarns share its run is fixed by the
//! plan:
//! - the repeat classes ([`super::repeat`]) of each sun position are found at that sun's own
//!   reach ([`super::SunClasses`]), so they do not depend on which suns share a unit, and the
//!   yarn ranges of a run of suns tile the baked yarns of its sun with the most;
//! - L3's random streams are seeded per (seed, yarn, cell), not by run order or by the other
//!   yarns computed, S and L2 of a yarn depend on that yarn alone, and F is a function of its
//!   parameters alone (cached or baked, the same numbers);
//! - a unit's file is an ordinary bake file of its suns, or a bake part of its yarn range
//!   holding the tables as the bake file stores them; the merge reads the units back (S, L2
//!   and L3 come back exactly as they were stored), joins a run's parts, renumbers the sun
//!   positions in the file's order and writes the file with the whole file's fingerprint and
//!   parameters, which the tensor file writer lays out in name order.
//!
//! Units write atomically (`io::write_atomically`), so a killed task leaves no half-written
//! unit; a unit whose file is there with the plan's fingerprint is done, and running it again
//! does nothing. A unit whose weave file changed since the plan is refused. F goes through the
//! shared cache directory (`--cache-dir`), each file created by an atomic rename, so tasks
//! sharing a material on many nodes never read a half-written F.

use super::catalogue::{Catalogue, CatalogueBake, CatalogueError};
use super::part;
use super::store::{self, BakeStoreError};
use super::{BakeError, BakeParams, SunPosition};
use crate::geometry::{FabricGeometry, GeometryOptions};
use crate::light::sun::SunParams;
use crate::timing::seconds_since;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::Instant;
use thiserror::Error;

/// The plan file's `format`.
pub const FORMAT: &str = "weavelight.bake-plan";
/// The plan file's `format_version`: 3 finds each sun position's repeat classes at its own
/// reach (units' `baked_yarns`); 2 added the units' yarn ranges (`first_yarn`, `yarns`).
pub const FORMAT_VERSION: u32 = 3;
/// Largest plan file read, bytes.
pub const MAX_PLAN_BYTES: u64 = 1 << 30;
/// Most units in one plan.
pub const MAX_UNITS: usize = 1_000_000;

// The plan's cost model, fitted to release-build units of the four shipped weaves `paper`,
// `twill-2-2`, `basket-2`, `satin-5` (default parameters, embree-curve, 2 sun positions each;
// `docs/bench/slurm.md`): CPU seconds and peak RSS as `/usr/bin/time` measured them. It sizes
// the batch system's request, so it errs on the large side.

/// CPU seconds of one sun position's shadow mask and L2 per baked grid cell.
pub const CORE_S_PER_CELL: f64 = 1.4e-6;
/// CPU seconds of one L3 ray per baked grid cell and sun position: twice the fit's 0.1 µs since
/// a gather ray that meets a yarn goes on through it (two more queries; the paper's L3 took
/// 1.95× as long at the same rays, `docs/bench/bias.md`).
pub const CORE_S_PER_CELL_RAY: f64 = 0.2e-6;
/// CPU seconds a task spends besides its suns: start, weave, geometry, backend, kernels.
pub const CORE_S_PER_TASK: f64 = 0.5;
/// CPU seconds of baking one F at 4096 photons per direction (the first task to need it; the
/// others read it from the cache), scaled linearly with the photons.
pub const CORE_S_PER_F_4096: f64 = 1.0;
/// Memory of a task besides its F and tables, MB.
pub const BASE_MB: f64 = 80.0;
/// Memory of one F and its L2 kernels, MB.
pub const MB_PER_F: f64 = 30.0;
/// In-memory bytes per grid cell (of every yarn) and sun position.
pub const BYTES_PER_CELL_SUN: f64 = 12.0;

/// How [`make`] cuts the catalogue and sizes the tasks.
#[derive(Clone, Debug)]
pub struct PlanOptions {
    /// Most sun positions per unit (`None`: a whole bake file per unit).
    pub suns_per_unit: Option<usize>,
    /// The longest unit should take about this long on one task, minutes: the CPUs per task
    /// are chosen for it, up to `max_cpus_per_task`.
    pub task_minutes: f64,
    /// Most CPUs a task asks for.
    pub max_cpus_per_task: usize,
    /// Most baked yarns per unit (`None`: all of a bake's, unless one sun position of the
    /// fabric costs more than a task's target, see [`yarn_ranges`]).
    pub max_unit_yarns: Option<usize>,
}

impl PlanOptions {
    /// The CPU seconds one task should take at most: `task_minutes` on `max_cpus_per_task`.
    pub fn task_core_seconds(&self) -> f64 {
        self.task_minutes.max(0.1) * 60.0 * self.max_cpus_per_task.max(1) as f64
    }
}

impl Default for PlanOptions {
    fn default() -> Self {
        Self {
            suns_per_unit: None,
            task_minutes: 30.0,
            max_cpus_per_task: 4,
            max_unit_yarns: None,
        }
    }
}

/// The plan of a catalogue's bake (its JSON is the plan file).
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Plan {
    /// [`FORMAT`].
    pub format: String,
    /// [`FORMAT_VERSION`].
    pub format_version: u32,
    /// The catalogue it was made from (absolute).
    pub catalogue: PathBuf,
    /// CRC-32 of the catalogue's bytes then.
    pub catalogue_crc32: String,
    /// The bake parameters of every bake file.
    pub params: BakeParams,
    /// The catalogue's fabrics.
    pub fabrics: Vec<PlanFabric>,
    /// Each place and date's sun positions.
    pub sun_sets: Vec<SunSet>,
    /// The bake files the merge writes.
    pub bakes: Vec<PlanBake>,
    /// The work units, one per task; a unit's index is its position.
    pub units: Vec<PlanUnit>,
    /// The distinct F (one per yarn medium and radius) and who needs them.
    pub f_groups: Vec<FGroup>,
    /// What each task of the array should ask the batch system for.
    pub task: TaskRequest,
    /// Totals over the plan.
    pub totals: Totals,
}

/// A fabric of the plan.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlanFabric {
    /// Its name (the directory of its bake files).
    pub name: String,
    /// The weave file, absolute.
    pub weave: PathBuf,
    /// [`super::weave_fingerprint`] of the weave file (and the draft it names) when planned.
    pub weave_fingerprint: String,
    /// Yarns of the fabric.
    pub yarns: usize,
    /// `(u,v)` grid cells over all yarns.
    pub cells: u64,
    /// Indices into [`Plan::f_groups`] of the F its yarns use.
    pub f_groups: Vec<usize>,
}

/// The sun positions of one place on one date.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct SunSet {
    /// The place's name.
    pub place: String,
    /// The date, `YYYY-MM-DD`.
    pub date: String,
    /// Each sun position's label (`HH:MM`), in order.
    pub labels: Vec<String>,
    /// Each sun position's parameters, in order.
    pub suns: Vec<SunParams>,
}

/// One bake file: a fabric under a sun set.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlanBake {
    /// Index into [`Plan::fabrics`].
    pub fabric: usize,
    /// Index into [`Plan::sun_sets`].
    pub sun_set: usize,
    /// The file, relative to the output directory.
    pub file: PathBuf,
    /// The largest reach its units find repeat classes with, mm: its lowest sun's (each sun
    /// position's classes are found at its own reach; `None`: no sharing).
    pub repeat_reach_mm: Option<f64>,
    /// Yarns baked under its sun position with the most (repeat representatives).
    pub baked_yarns: usize,
    /// The merged file's fingerprint ([`super::fingerprint`] of the weave, the plan's
    /// parameters and all the set's suns).
    pub fingerprint: String,
    /// Its units, in sun order (the yarn ranges of one run of suns in yarn order).
    pub units: Vec<usize>,
}

/// One work unit: a run of one bake file's sun positions, for a range of its baked yarns.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlanUnit {
    /// Index into [`Plan::bakes`].
    pub bake: usize,
    /// The first of its sun positions in the bake's sun set.
    pub first_sun: usize,
    /// How many sun positions it bakes.
    pub suns: usize,
    /// Yarns baked under the one of its sun positions with the most: what the yarn ranges of
    /// its run of suns tile.
    pub baked_yarns: usize,
    /// The first of its yarns among the bake's baked yarns (the repeat representatives in yarn
    /// order; 0 for a unit of all of them).
    pub first_yarn: usize,
    /// How many baked yarns it bakes ([`baked_yarns`](Self::baked_yarns) for a unit of all of them,
    /// which writes a bake file; fewer: a bake part, [`super::part`]).
    pub yarns: usize,
    /// The fingerprint of the unit's own file (its suns; for a yarn range,
    /// [`part::range_fingerprint`] of it).
    pub fingerprint: String,
    /// Expected cost relative to the plan's mean unit.
    pub relative_cost: f64,
    /// Expected CPU seconds, F baked included ([`CORE_S_PER_CELL`] for S and L2 of every baked
    /// yarn, [`CORE_S_PER_CELL_RAY`] for L3 of its range, and the others).
    pub core_seconds: f64,
    /// Expected peak memory, MB (a yarn range holds one sun of every yarn's tables and its
    /// range's under all its suns).
    pub memory_mb: f64,
}

impl PlanUnit {
    /// Its baked yarns, as positions among the bake's.
    pub fn yarn_range(&self) -> Range<usize> {
        self.first_yarn..self.first_yarn + self.yarns
    }
}

/// One distinct F: its cache file and the materials that use it.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FGroup {
    /// Its file name in the cache directory.
    pub cache_file: String,
    /// `fabric:material` of every user.
    pub materials: Vec<String>,
    /// Units that need it.
    pub units: usize,
}

/// The resources of every task of the array.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct TaskRequest {
    /// Units, hence array tasks.
    pub units: usize,
    /// Slurm's `--array` of them, `0-(N-1)`.
    pub array: String,
    /// CPUs per task.
    pub cpus_per_task: usize,
    /// Memory per task, MB (the largest unit's estimate, with a margin).
    pub mem_mb: u64,
    /// Time limit per task, minutes (the longest unit's estimate on its CPUs, with a margin).
    pub time_min: u64,
    /// Bake files, hence tasks of a merge spread over an array (`--merge-file`).
    pub bake_files: usize,
    /// Slurm's `--array` of them, `0-(B-1)`.
    pub merge_array: String,
    /// Memory to merge one bake file, MB (the largest file held whole, with a margin); a merge
    /// of all files at once holds one per thread.
    pub merge_mem_mb: u64,
}

/// Totals of a plan.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Totals {
    /// Bake files.
    pub bakes: usize,
    /// Fabric × sun positions.
    pub fabric_suns: usize,
    /// Expected core-seconds of all units.
    pub core_seconds: f64,
    /// Seconds the plan took to make.
    pub plan_seconds: f64,
}

/// Why a plan, a unit or a merge failed.
#[derive(Debug, Error)]
pub enum PlanError {
    /// The catalogue is unreadable or invalid.
    #[error(transparent)]
    Catalogue(#[from] CatalogueError),
    /// A file could not be read or written.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system reported.
        source: std::io::Error,
    },
    /// A file that is not a plan of this version.
    #[error("{}: not a weavelight bake plan: {message}", path.display())]
    NotAPlan {
        /// The file.
        path: PathBuf,
        /// Why.
        message: String,
    },
    /// Baking failed.
    #[error("{context}: {source}")]
    Bake {
        /// What was being baked.
        context: String,
        /// What the bake reported.
        source: BakeError,
    },
    /// A bake file could not be written or read.
    #[error(transparent)]
    Store(#[from] BakeStoreError),
    /// An input changed since the plan was made.
    #[error(
        "{}: changed since the plan {} was made (fingerprint {planned}, now {now}): make the plan again",
        path.display(), plan.display()
    )]
    Changed {
        /// The changed input.
        path: PathBuf,
        /// The plan.
        plan: PathBuf,
        /// Its fingerprint in the plan.
        planned: String,
        /// Its fingerprint now.
        now: String,
    },
    /// A unit index the plan does not have.
    #[error("unit {index}: the plan {} has {count} units (0 to {})", plan.display(), count.saturating_sub(1))]
    NoUnit {
        /// The index asked for.
        index: usize,
        /// Units in the plan.
        count: usize,
        /// The plan.
        plan: PathBuf,
    },
    /// A bake file index the plan does not have.
    #[error("bake file {index}: the plan {} has {count} bake files (0 to {})", plan.display(), count.saturating_sub(1))]
    NoFile {
        /// The index asked for.
        index: usize,
        /// Bake files in the plan.
        count: usize,
        /// The plan.
        plan: PathBuf,
    },
    /// A plan too big for one batch.
    #[error(
        "the plan would have {units} units, more than the limit of {limit}: use fewer sun positions per file, larger yarn ranges or split the catalogue"
    )]
    TooManyUnits {
        /// Units it would have.
        units: usize,
        /// [`MAX_UNITS`].
        limit: usize,
    },
    /// A unit's bake has another number of baked yarns than the plan's (another weavelight
    /// version made the plan).
    #[error(
        "unit {index}: baked {baked} yarns where the plan has {planned}: the plan was made by another weavelight version; make it again"
    )]
    BakedYarns {
        /// The unit.
        index: usize,
        /// Yarns the bake baked.
        baked: usize,
        /// Yarns the plan has.
        planned: usize,
    },
    /// A unit's baked file does not match the plan (another weavelight version made the plan).
    #[error(
        "unit {index}: baked fingerprint {baked} differs from the plan's {planned}: the plan was made by another weavelight version; make it again"
    )]
    Mismatch {
        /// The unit.
        index: usize,
        /// Fingerprint of what was baked.
        baked: String,
        /// Fingerprint the plan expects.
        planned: String,
    },
}

fn io_error(path: &Path) -> impl FnOnce(std::io::Error) -> PlanError + '_ {
    move |source| PlanError::Io {
        path: path.to_owned(),
        source,
    }
}

/// What the plan knows of one fabric before it cuts it into units.
struct Surveyed {
    bytes_fingerprint: String,
    bytes: Vec<u8>,
    fabric: crate::weave::Fabric,
    geometry: FabricGeometry,
    cells: u64,
    /// Cache file name of every F the yarns need: each yarn's, and its F without single
    /// scattering where the bake computes that apart (`YarnFs` in the bake).
    f_of_yarn: Vec<String>,
    /// `fabric:material` per entry of `f_of_yarn`.
    material_of_yarn: Vec<String>,
}

fn survey(name: &str, weave: &Path, params: &BakeParams) -> Result<Surveyed, PlanError> {
    let bake_error = |source| PlanError::Bake {
        context: format!("fabric {name}"),
        source,
    };
    let bytes = crate::weave::source_bytes(weave).map_err(|e| bake_error(e.into()))?;
    let fabric = crate::weave::load(weave).map_err(|e| bake_error(e.into()))?;
    let options = GeometryOptions {
        uv_spacing_mm: params.uv_spacing_mm,
        ..GeometryOptions::default()
    };
    let geometry = FabricGeometry::build(&fabric, &options).map_err(|source| {
        bake_error(BakeError::Geometry {
            path: weave.to_owned(),
            source,
        })
    })?;
    let cells = geometry.yarns().iter().map(|y| y.grid_cells() as u64).sum();
    let mut f_of_yarn = Vec::with_capacity(geometry.yarns().len());
    let mut material_of_yarn = Vec::with_capacity(geometry.yarns().len());
    for y in geometry.yarns() {
        let m = &fabric.materials[y.material()];
        let bssrdf = super::bssrdf_params(m, y.section(), params).map_err(bake_error)?;
        f_of_yarn.push(super::cache::file_name(&bssrdf));
        material_of_yarn.push(format!("{name}:{}", m.name));
        if let Some(sun) = super::sun_bssrdf_params(&bssrdf, y, params) {
            f_of_yarn.push(super::cache::file_name(&sun));
            material_of_yarn.push(format!("{name}:{} (multiple scattering)", m.name));
        }
    }
    Ok(Surveyed {
        bytes_fingerprint: super::weave_fingerprint(&bytes),
        bytes,
        fabric,
        geometry,
        cells,
        f_of_yarn,
        material_of_yarn,
    })
}

/// Makes the plan of `catalogue`: reads every weave file (in parallel), fixes each bake
/// file's repeat reach from its suns, cuts the files into units and estimates their cost.
pub fn make(catalogue: &Catalogue, options: &PlanOptions) -> Result<Plan, PlanError> {
    let start = Instant::now();
    let params = &catalogue.params;
    let bakes = catalogue.bakes()?;
    let surveyed: Vec<Surveyed> = catalogue
        .fabrics
        .par_iter()
        .map(|f| survey(&f.name, &f.weave, params))
        .collect::<Result<_, _>>()?;

    // Sun sets: one per place and date that has suns, in the order the bakes meet them.
    let mut sun_sets: Vec<SunSet> = Vec::new();
    let mut set_of_bake = Vec::with_capacity(bakes.len());
    for b in &bakes {
        let place = &catalogue.places[b.place].name;
        let date = b.date.to_string();
        let i = match sun_sets
            .iter()
            .position(|s| s.place == *place && s.date == date)
        {
            Some(i) => i,
            None => {
                sun_sets.push(SunSet {
                    place: place.clone(),
                    date,
                    labels: b.suns.iter().map(|s| s.label.clone()).collect(),
                    suns: b.suns.iter().map(|s| s.params).collect(),
                });
                sun_sets.len() - 1
            }
        };
        set_of_bake.push(i);
    }

    let per_unit = options.suns_per_unit.unwrap_or(usize::MAX).max(1);
    // Before any bake is planned: the units of the sun runs alone (yarn ranges, which can only
    // add units, are counted again after).
    let unit_count: usize = bakes.iter().map(|b| b.suns.len().div_ceil(per_unit)).sum();
    if unit_count > MAX_UNITS {
        return Err(PlanError::TooManyUnits {
            units: unit_count,
            limit: MAX_UNITS,
        });
    }

    // Each bake's reach, classes, fingerprints and units (in parallel over bakes).
    let planned: Vec<(PlanBake, Vec<PlanUnit>)> = bakes
        .par_iter()
        .zip(&set_of_bake)
        .map(|(b, &set)| plan_bake(b, set, &surveyed[b.fabric], params, per_unit, options))
        .collect();
    let unit_count: usize = planned.iter().map(|(_, us)| us.len()).sum();
    if unit_count > MAX_UNITS {
        return Err(PlanError::TooManyUnits {
            units: unit_count,
            limit: MAX_UNITS,
        });
    }

    let mut plan_bakes = Vec::with_capacity(planned.len());
    let mut units: Vec<PlanUnit> = Vec::with_capacity(unit_count);
    for (i, (mut b, us)) in planned.into_iter().enumerate() {
        b.units = (units.len()..units.len() + us.len()).collect();
        units.extend(us.into_iter().map(|u| PlanUnit { bake: i, ..u }));
        plan_bakes.push(b);
    }
    let total_core_s: f64 = units.iter().map(|u| u.core_seconds).sum();
    let mean = total_core_s / units.len().max(1) as f64;
    for u in &mut units {
        u.relative_cost = u.core_seconds / mean;
    }

    // F groups: every distinct cache file, its materials and how many units need it.
    let mut f_groups: Vec<FGroup> = Vec::new();
    let mut fabrics = Vec::with_capacity(surveyed.len());
    for (f, s) in catalogue.fabrics.iter().zip(&surveyed) {
        let mut groups = Vec::new();
        for (file, material) in s.f_of_yarn.iter().zip(&s.material_of_yarn) {
            let g = match f_groups.iter().position(|g| g.cache_file == *file) {
                Some(g) => g,
                None => {
                    f_groups.push(FGroup {
                        cache_file: file.clone(),
                        materials: Vec::new(),
                        units: 0,
                    });
                    f_groups.len() - 1
                }
            };
            if !f_groups[g].materials.contains(material) {
                f_groups[g].materials.push(material.clone());
            }
            if !groups.contains(&g) {
                groups.push(g);
            }
        }
        fabrics.push(PlanFabric {
            name: f.name.clone(),
            weave: f.weave.clone(),
            weave_fingerprint: s.bytes_fingerprint.clone(),
            yarns: s.geometry.yarns().len(),
            cells: s.cells,
            f_groups: groups,
        });
    }
    for b in &plan_bakes {
        for &g in &fabrics[b.fabric].f_groups {
            f_groups[g].units += b.units.len();
        }
    }

    let task = task_request(&units, &plan_bakes, &fabrics, &sun_sets, options);
    // A run of suns split by yarns counts once.
    let fabric_suns = units
        .iter()
        .filter(|u| u.first_yarn == 0)
        .map(|u| u.suns)
        .sum();
    Ok(Plan {
        format: FORMAT.into(),
        format_version: FORMAT_VERSION,
        catalogue: catalogue.path.clone(),
        catalogue_crc32: format!("{:08x}", catalogue.crc32),
        params: params.clone(),
        fabrics,
        sun_sets,
        bakes: plan_bakes,
        units,
        f_groups,
        task,
        totals: Totals {
            bakes: bakes.len(),
            fabric_suns,
            core_seconds: total_core_s,
            plan_seconds: seconds_since(start),
        },
    })
}

/// One bake file's reach, repeat classes, fingerprint and units.
fn plan_bake(
    b: &CatalogueBake,
    sun_set: usize,
    s: &Surveyed,
    params: &BakeParams,
    per_unit: usize,
    options: &PlanOptions,
) -> (PlanBake, Vec<PlanUnit>) {
    let yarns = s.geometry.yarns();
    let rays = f64::from(params.interreflection.rays_per_cell);
    let bounces = params.interreflection.bounces;
    let mut distinct_f = s.f_of_yarn.clone();
    distinct_f.sort();
    distinct_f.dedup();
    let fs = distinct_f.len() as f64;
    let f_core_s = fs * CORE_S_PER_F_4096 * params.photons_per_direction as f64 / 4096.0;
    let mut units = Vec::new();
    let (mut most_baked, mut largest_reach) = (0, None::<f64>);
    for (k, suns) in b.suns.chunks(per_unit).enumerate() {
        // Each sun's classes are its own ([`super::SunClasses`]); a run's yarn ranges tile the
        // baked yarns of its sun with the most, and are sized by them.
        let classes = super::SunClasses::detect(params, &s.fabric, &s.geometry, suns);
        largest_reach = classes
            .largest_reach_mm()
            .map(|r| largest_reach.map_or(r, |l| l.max(r)));
        let widest = classes
            .classes
            .iter()
            .max_by_key(|c| c.class_count())
            .expect("a run has a sun");
        let baked = part::baked_yarns(widest);
        most_baked = most_baked.max(baked.len());
        let cells_of_baked: Vec<u64> = baked
            .iter()
            .map(|&y| yarns[y].grid_cells() as u64)
            .collect();
        let baked_cells: u64 = cells_of_baked.iter().sum();
        let ranges = yarn_ranges(
            &cells_of_baked,
            rays,
            CORE_S_PER_TASK + f_core_s,
            options.max_unit_yarns,
            options.task_core_seconds(),
            params.interreflection.bounces,
        );
        let n = suns.len() as f64;
        let fingerprint = super::fingerprint(&s.bytes, params, suns);
        for range in &ranges {
            let range_cells: u64 = cells_of_baked[range.clone()].iter().sum();
            // A unit of every yarn holds every yarn's tables under all its suns; a range, one
            // sun of every yarn and its own tables under all its suns.
            let memory_cells = if range.len() == baked.len() {
                n * s.cells as f64
            } else {
                s.cells as f64 + n * range_cells as f64
            };
            let core_seconds = CORE_S_PER_TASK
                + f_core_s
                + n * (baked_cells as f64 * shared_core_s_per_cell(rays, bounces)
                    + range_cells as f64 * rays * CORE_S_PER_CELL_RAY);
            units.push(PlanUnit {
                bake: usize::MAX,
                first_sun: k * per_unit,
                suns: suns.len(),
                baked_yarns: baked.len(),
                first_yarn: range.start,
                yarns: range.len(),
                fingerprint: if range.len() == baked.len() {
                    fingerprint.clone()
                } else {
                    part::range_fingerprint(&fingerprint, range)
                },
                relative_cost: 0.0,
                core_seconds,
                memory_mb: BASE_MB + fs * MB_PER_F + memory_cells * BYTES_PER_CELL_SUN / 1e6,
            });
        }
    }
    (
        PlanBake {
            fabric: b.fabric,
            sun_set,
            file: b.file.clone(),
            repeat_reach_mm: largest_reach,
            baked_yarns: most_baked,
            fingerprint: super::fingerprint(&s.bytes, params, &b.suns),
            units: Vec::new(),
        },
        units,
    )
}

/// CPU seconds per grid cell of every baked yarn that each unit computes whatever its range:
/// S, L2 and the bounces of L3 before the last.
fn shared_core_s_per_cell(rays: f64, bounces: u32) -> f64 {
    CORE_S_PER_CELL + rays * f64::from(bounces.max(1) - 1) * CORE_S_PER_CELL_RAY
}

/// The ranges of a bake's baked yarns (grid cells `cells_of_baked` each, L3 at `rays` per
/// cell) that each unit of one run of its suns bakes: ranges of at most `max_unit_yarns`
/// yarns when given; else one range of all, unless one sun position of the whole fabric costs
/// more than `task_core_s` (the target of one task; `fixed_core_s` of it go to the task's
/// start and F). Then each range gets what the target leaves for L3 after the fixed part and
/// S + L2 of every baked yarn (which every range computes, [`super::bake_yarn_range`]) — but
/// never less L3 than that S + L2, since past it another range would add more recomputed
/// S + L2 than it takes off the others' L3. Ranges are consecutive and as equal in yarns as
/// their count allows, the longer first. With L3 of several `bounces`, every range computes
/// all but the last bounce on every yarn too (`interreflection::bounces_of`).
pub fn yarn_ranges(
    cells_of_baked: &[u64],
    rays: f64,
    fixed_core_s: f64,
    max_unit_yarns: Option<usize>,
    task_core_s: f64,
    bounces: u32,
) -> Vec<Range<usize>> {
    let n = cells_of_baked.len();
    let count = match max_unit_yarns {
        Some(most) => n.div_ceil(most.max(1)),
        None => {
            let cells = cells_of_baked.iter().sum::<u64>() as f64;
            let shared = cells * shared_core_s_per_cell(rays, bounces);
            let l3 = cells * rays * CORE_S_PER_CELL_RAY;
            if fixed_core_s + shared + l3 <= task_core_s {
                1
            } else {
                let room = (task_core_s - fixed_core_s - shared).max(shared);
                if room > 0.0 {
                    (l3 / room).ceil() as usize
                } else {
                    1
                }
            }
        }
    }
    .clamp(1, n.max(1));
    let (base, longer) = (n / count, n % count);
    let mut start = 0;
    (0..count)
        .map(|k| {
            let len = base + usize::from(k < longer);
            start += len;
            start - len..start
        })
        .collect()
}

/// CPUs, memory and time for every task: enough CPUs for the longest unit to take about
/// `task_minutes`, memory and time of the largest unit with margins.
fn task_request(
    units: &[PlanUnit],
    bakes: &[PlanBake],
    fabrics: &[PlanFabric],
    sun_sets: &[SunSet],
    options: &PlanOptions,
) -> TaskRequest {
    let bake_files = bakes.len();
    let largest_file = bakes
        .iter()
        .map(|b| {
            let suns = sun_sets[b.sun_set].suns.len();
            BASE_MB + suns as f64 * fabrics[b.fabric].cells as f64 * BYTES_PER_CELL_SUN / 1e6
        })
        .fold(0.0, f64::max);
    let longest = units.iter().map(|u| u.core_seconds).fold(0.0, f64::max);
    let largest = units.iter().map(|u| u.memory_mb).fold(0.0, f64::max);
    let cpus = ((longest / (options.task_minutes.max(0.1) * 60.0)).ceil() as usize)
        .clamp(1, options.max_cpus_per_task.max(1));
    // Threads share the work but not perfectly; the estimate is rough: ×3 and 5 minutes.
    let time_min = (longest / cpus as f64 * 3.0 / 60.0).ceil() as u64 + 5;
    let mem_mb = ((largest * 1.5 / 100.0).ceil() as u64 * 100).max(256);
    TaskRequest {
        units: units.len(),
        array: format!("0-{}", units.len().saturating_sub(1)),
        cpus_per_task: cpus,
        mem_mb,
        time_min,
        bake_files,
        merge_array: format!("0-{}", bake_files.saturating_sub(1)),
        merge_mem_mb: ((largest_file * 1.5 / 100.0).ceil() as u64 * 100).max(256),
    }
}

/// Writes the plan as pretty JSON, atomically.
pub fn save(path: &Path, plan: &Plan) -> Result<(), PlanError> {
    let text = serde_json::to_string_pretty(plan).expect("plan serialises");
    crate::io::write_bytes_atomically(path, format!("{text}\n").as_bytes()).map_err(io_error(path))
}

/// Reads a plan file and checks its format.
pub fn load(path: &Path) -> Result<Plan, PlanError> {
    let not_a_plan = |message: String| PlanError::NotAPlan {
        path: path.to_owned(),
        message,
    };
    let bytes =
        crate::io::read_bounded(path, MAX_PLAN_BYTES, "plan").map_err(|e| match e.kind() {
            std::io::ErrorKind::InvalidInput | std::io::ErrorKind::FileTooLarge => {
                not_a_plan(e.to_string())
            }
            _ => io_error(path)(e),
        })?;
    let value: serde_json::Value = serde_json::from_slice(&bytes).map_err(|e| {
        not_a_plan(format!(
            "{e}{}",
            if matches!(bytes.trim_ascii_start().first(), Some(b'[' | b'#')) {
                " (a catalogue? `--plan CATALOGUE --out PLAN.json` makes the plan)"
            } else {
                ""
            }
        ))
    })?;
    match (value.get("format"), value.get("format_version")) {
        (Some(f), Some(v)) if f == FORMAT && v == FORMAT_VERSION => {}
        (Some(f), v) if f == FORMAT => {
            return Err(not_a_plan(format!(
                "format version {}, this weavelight reads {FORMAT_VERSION}: make the plan again",
                v.map_or("none".into(), ToString::to_string)
            )));
        }
        _ => return Err(not_a_plan(format!("no \"format\": \"{FORMAT}\""))),
    }
    let plan: Plan = serde_json::from_value(value).map_err(|e| not_a_plan(e.to_string()))?;
    check_consistent(&plan).map_err(not_a_plan)?;
    Ok(plan)
}

/// Cross-references of a plan in range (a hand-edited or damaged plan is refused, not a panic).
fn check_consistent(plan: &Plan) -> Result<(), String> {
    for (i, b) in plan.bakes.iter().enumerate() {
        let set = plan
            .sun_sets
            .get(b.sun_set)
            .ok_or(format!("bake {i}: no sun set {}", b.sun_set))?;
        if b.fabric >= plan.fabrics.len() {
            return Err(format!("bake {i}: no fabric {}", b.fabric));
        }
        if set.labels.len() != set.suns.len() {
            return Err(format!(
                "sun set {}: labels and suns differ in count",
                b.sun_set
            ));
        }
        if b.file.is_absolute()
            || b.file
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(format!(
                "bake {i}: file {} leaves the output directory",
                b.file.display()
            ));
        }
        if b.units.is_empty() {
            return Err(format!("bake {i}: no units"));
        }
        if b.baked_yarns == 0 {
            return Err(format!("bake {i}: no baked yarns"));
        }
        for &u in &b.units {
            let unit = plan.units.get(u).ok_or(format!("bake {i}: no unit {u}"))?;
            if unit.suns == 0 {
                return Err(format!("unit {u}: no sun positions"));
            }
            if unit.yarns == 0 {
                return Err(format!("unit {u}: no yarns"));
            }
            if unit.bake != i
                || unit
                    .first_sun
                    .checked_add(unit.suns)
                    .is_none_or(|e| e > set.suns.len())
            {
                return Err(format!("unit {u}: not a run of bake {i}'s suns"));
            }
            if unit
                .first_yarn
                .checked_add(unit.yarns)
                .is_none_or(|e| e > unit.baked_yarns)
                || unit.baked_yarns > b.baked_yarns
            {
                return Err(format!(
                    "unit {u}: not a range of its run's {} baked yarns (bake {i}'s most: {})",
                    unit.baked_yarns, b.baked_yarns
                ));
            }
        }
        // The units, in order, are runs of suns that follow each other; the units of one run
        // are yarn ranges of its suns that follow each other from the first baked yarn to the
        // last.
        let mut next_sun = 0;
        let mut open_run: Option<(usize, usize, usize)> = None;
        let mut next_yarn = 0;
        for &u in &b.units {
            let unit = &plan.units[u];
            let run = open_run.unwrap_or((next_sun, unit.suns, unit.baked_yarns));
            if (unit.first_sun, unit.suns, unit.baked_yarns) != run || unit.first_yarn != next_yarn
            {
                return Err(format!(
                    "bake {i}: its units do not cover its suns and baked yarns in order"
                ));
            }
            if open_run.is_none() {
                open_run = Some(run);
                next_sun += unit.suns;
            }
            next_yarn += unit.yarns;
            if next_yarn == unit.baked_yarns {
                (open_run, next_yarn) = (None, 0);
            }
        }
        if next_sun != set.suns.len() || open_run.is_some() {
            return Err(format!(
                "bake {i}: its units do not cover its suns and baked yarns in order"
            ));
        }
    }
    for (u, unit) in plan.units.iter().enumerate() {
        if !plan
            .bakes
            .get(unit.bake)
            .is_some_and(|b| b.units.contains(&u))
        {
            return Err(format!("unit {u}: its bake {} does not list it", unit.bake));
        }
    }
    Ok(())
}

/// The file of unit `index` under the output directory: `units/unit-NNNNNN.bake`.
pub fn unit_file(out_dir: &Path, index: usize) -> PathBuf {
    out_dir.join("units").join(format!("unit-{index:06}.bake"))
}

/// The file of unit `index` of a yarn range under the output directory (a bake part,
/// [`super::part`]): `units/unit-NNNNNN.part`.
pub fn unit_part_file(out_dir: &Path, index: usize) -> PathBuf {
    unit_file(out_dir, index).with_extension("part")
}

/// Whether unit `index` bakes a range of its bake's baked yarns rather than all of them.
pub fn is_yarn_range(plan: &Plan, index: usize) -> bool {
    let u = &plan.units[index];
    u.yarns != u.baked_yarns
}

/// The file unit `index` writes: [`unit_part_file`] for a yarn range, else [`unit_file`].
pub fn unit_output(plan: &Plan, out_dir: &Path, index: usize) -> PathBuf {
    if is_yarn_range(plan, index) {
        unit_part_file(out_dir, index)
    } else {
        unit_file(out_dir, index)
    }
}

/// The error note a failed unit leaves beside its file (`.error`), for the merge to report.
pub fn unit_error_file(out_dir: &Path, index: usize) -> PathBuf {
    unit_file(out_dir, index).with_extension("error")
}

/// What one unit is, in words: `fabric × place date, suns a–b`.
pub fn describe_unit(plan: &Plan, index: usize) -> String {
    let u = &plan.units[index];
    let b = &plan.bakes[u.bake];
    let set = &plan.sun_sets[b.sun_set];
    let yarns = if is_yarn_range(plan, index) {
        format!(
            ", baked yarns {}–{} of {}",
            u.first_yarn,
            u.first_yarn + u.yarns - 1,
            u.baked_yarns
        )
    } else {
        String::new()
    };
    format!(
        "{} × {} {}, {}–{} ({} sun positions){yarns}",
        plan.fabrics[b.fabric].name,
        set.place,
        set.date,
        set.labels[u.first_sun],
        set.labels[u.first_sun + u.suns - 1],
        u.suns
    )
}

/// The sun positions of unit `index` (recomputed from the plan's parameters).
fn unit_suns(
    plan: &Plan,
    b: &PlanBake,
    first: usize,
    count: usize,
) -> Result<Vec<SunPosition>, PlanError> {
    super::sun_positions(&plan.sun_sets[b.sun_set].suns[first..first + count]).map_err(|source| {
        PlanError::Bake {
            context: format!("{}", b.file.display()),
            source,
        }
    })
}

/// Checks that the weave file of `fabric` is what the plan saw; returns its bytes.
fn check_weave_unchanged(
    plan: &Plan,
    plan_path: &Path,
    fabric: usize,
) -> Result<Vec<u8>, PlanError> {
    let f = &plan.fabrics[fabric];
    let bytes = crate::weave::source_bytes(&f.weave).map_err(|e| PlanError::Bake {
        context: format!("fabric {}", f.name),
        source: e.into(),
    })?;
    let now = super::weave_fingerprint(&bytes);
    if now != f.weave_fingerprint {
        return Err(PlanError::Changed {
            path: f.weave.clone(),
            plan: plan_path.to_owned(),
            planned: f.weave_fingerprint.clone(),
            now,
        });
    }
    Ok(bytes)
}

/// Unit `index`'s file is done when it reads back whole (its checksum and format checked)
/// with the plan's fingerprint.
fn unit_done(plan: &Plan, out_dir: &Path, index: usize) -> Result<(), String> {
    let path = unit_output(plan, out_dir, index);
    let fingerprint = &plan.units[index].fingerprint;
    let stored = if is_yarn_range(plan, index) {
        part::load(&path).map(|p| p.fingerprint)
    } else {
        store::load(&path).map(|b| b.fingerprint)
    };
    match stored {
        Ok(f) if f == *fingerprint => Ok(()),
        Ok(f) => Err(format!(
            "made for another plan (fingerprint {f}, the plan's {fingerprint})"
        )),
        Err(e) => Err(e.to_string()),
    }
}

/// What [`run_unit`] did.
#[derive(Clone, Debug, Serialize)]
pub struct UnitOutcome {
    /// The unit's index.
    pub unit: usize,
    /// [`describe_unit`].
    pub what: String,
    /// Its file.
    pub out: PathBuf,
    /// `baked`, or `done` when a valid file was there already (nothing was baked).
    pub status: &'static str,
    /// Fabric × sun positions baked (0 when done already).
    pub fabric_suns: usize,
    /// Each F: read from the cache or baked.
    pub bssrdf: Vec<super::BssrdfReport>,
    /// The bake's stages, seconds.
    pub stage_seconds: super::StageSeconds,
    /// Bytes written.
    pub bytes: usize,
    /// The whole unit, seconds.
    pub seconds: f64,
}

/// Bakes unit `index` of `plan` (read from `plan_path`) into [`unit_output`] under `out_dir`
/// (a bake file, or for a yarn range a bake part), atomically; does nothing if that file is
/// there with the plan's fingerprint. Refuses a unit
/// whose weave file changed since the plan. On failure leaves the error in
/// [`unit_error_file`] for the merge to report.
pub fn run_unit(
    plan: &Plan,
    plan_path: &Path,
    index: usize,
    out_dir: &Path,
    cache: Option<&super::cache::BssrdfCache>,
    progress: &(dyn Fn(super::Stage) + Sync),
) -> Result<UnitOutcome, PlanError> {
    let start = Instant::now();
    let unit = plan.units.get(index).ok_or_else(|| PlanError::NoUnit {
        index,
        count: plan.units.len(),
        plan: plan_path.to_owned(),
    })?;
    let out = unit_output(plan, out_dir, index);
    let error_file = unit_error_file(out_dir, index);
    let dir = out.parent().expect("units/ is a parent");
    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    let result = (|| {
        let b = &plan.bakes[unit.bake];
        let _ = check_weave_unchanged(plan, plan_path, b.fabric)?;
        if out.exists() && unit_done(plan, out_dir, index).is_ok() {
            return Ok(UnitOutcome {
                unit: index,
                what: describe_unit(plan, index),
                out: out.clone(),
                status: "done",
                fabric_suns: 0,
                bssrdf: Vec::new(),
                stage_seconds: super::StageSeconds::default(),
                bytes: 0,
                seconds: seconds_since(start),
            });
        }
        let suns = unit_suns(plan, b, unit.first_sun, unit.suns)?;
        let params = &plan.params;
        let weave = plan.fabrics[b.fabric].weave.as_path();
        let bake_error = |source| PlanError::Bake {
            context: format!("unit {index} ({})", describe_unit(plan, index)),
            source,
        };
        let check = |baked_yarns: usize, fingerprint: &str| {
            if baked_yarns != unit.baked_yarns {
                return Err(PlanError::BakedYarns {
                    index,
                    baked: baked_yarns,
                    planned: unit.baked_yarns,
                });
            }
            if fingerprint != unit.fingerprint {
                return Err(PlanError::Mismatch {
                    index,
                    baked: fingerprint.to_owned(),
                    planned: unit.fingerprint.clone(),
                });
            }
            Ok(())
        };
        let (bytes, bssrdf, stage_seconds) = if is_yarn_range(plan, index) {
            let run =
                super::bake_yarn_range(weave, &suns, params, cache, progress, unit.yarn_range())
                    .map_err(bake_error)?;
            check(run.baked_yarns, &run.part.fingerprint)?;
            (part::save(&out, &run.part)?, run.bssrdf, run.seconds)
        } else {
            let run =
                super::bake_weaves(&[weave], &suns, params, cache, progress).map_err(bake_error)?;
            let baked = &run.weaves[0];
            check(baked.baked_yarns, &baked.bake.fingerprint)?;
            (store::save(&out, &baked.bake)?, run.bssrdf, run.seconds)
        };
        Ok(UnitOutcome {
            unit: index,
            what: describe_unit(plan, index),
            out: out.clone(),
            status: "baked",
            fabric_suns: unit.suns,
            bssrdf,
            stage_seconds,
            bytes,
            seconds: seconds_since(start),
        })
    })();
    match &result {
        Ok(_) => {
            if error_file.exists() {
                std::fs::remove_file(&error_file).map_err(io_error(&error_file))?;
            }
        }
        Err(e) => {
            // Best effort: the task's own exit status and log say it too.
            let _ = crate::io::write_bytes_atomically(&error_file, format!("{e}\n").as_bytes());
        }
    }
    result
}

/// One unit the merge could not use.
#[derive(Clone, Debug, Serialize)]
pub struct BadUnit {
    /// Its index.
    pub unit: usize,
    /// [`describe_unit`].
    pub what: String,
    /// `missing` (never run, still running, or killed before it wrote) or `failed`.
    pub status: &'static str,
    /// Why: the error the task left, or what is wrong with its file.
    pub reason: String,
}

/// What [`merge`] did.
#[derive(Clone, Debug, Serialize)]
pub struct MergeReport {
    /// Bake files written.
    pub written: Vec<PathBuf>,
    /// Bake files not written because a unit of theirs is missing or failed.
    pub incomplete: Vec<PathBuf>,
    /// The units to run again, in order.
    pub bad_units: Vec<BadUnit>,
    /// Their indices as Slurm's `--array` list (`3,7-9`); empty when all are there.
    pub resubmit_array: String,
    /// Bytes written.
    pub bytes: usize,
    /// Seconds the merge took.
    pub seconds: f64,
}

/// Merges the units of `plan` under `out_dir` into the plan's bake files (each written
/// atomically, in parallel over files), or with `only = Some(i)` into bake file `i` alone (a
/// merge spread over an array of tasks, one per file). A file whose every unit is there and
/// valid is written; the others are listed as incomplete, with the units to run again.
pub fn merge(
    plan: &Plan,
    plan_path: &Path,
    out_dir: &Path,
    only: Option<usize>,
) -> Result<MergeReport, PlanError> {
    if let Some(i) = only
        && i >= plan.bakes.len()
    {
        return Err(PlanError::NoFile {
            index: i,
            count: plan.bakes.len(),
            plan: plan_path.to_owned(),
        });
    }
    let chosen = |b: usize| only.is_none_or(|i| i == b);
    let start = Instant::now();
    // Every unit's state first, so that the report names all of them at once.
    let states: Vec<Result<(), BadUnit>> = (0..plan.units.len())
        .into_par_iter()
        .map(|i| {
            if chosen(plan.units[i].bake) {
                unit_state(plan, out_dir, i)
            } else {
                Ok(())
            }
        })
        .collect();
    let bad_units: Vec<BadUnit> = states.iter().filter_map(|s| s.clone().err()).collect();
    for f in 0..plan.fabrics.len() {
        if (0..plan.bakes.len()).any(|b| chosen(b) && plan.bakes[b].fabric == f) {
            check_weave_unchanged(plan, plan_path, f)?;
        }
    }
    let results: Vec<Result<Option<(PathBuf, usize)>, PlanError>> = plan
        .bakes
        .par_iter()
        .enumerate()
        .filter(|(i, _)| chosen(*i))
        .map(|(_, b)| {
            if b.units.iter().any(|&u| states[u].is_err()) {
                return Ok(None);
            }
            let path = out_dir.join(&b.file);
            let bytes = merge_bake(plan, b, out_dir, &path)?;
            Ok(Some((path, bytes)))
        })
        .collect();
    let mut written = Vec::new();
    let mut incomplete = Vec::new();
    let mut bytes = 0;
    let chosen_bakes = plan.bakes.iter().enumerate().filter(|(i, _)| chosen(*i));
    for ((_, b), r) in chosen_bakes.zip(results) {
        match r? {
            Some((path, n)) => {
                written.push(path);
                bytes += n;
            }
            None => incomplete.push(out_dir.join(&b.file)),
        }
    }
    let indices: Vec<usize> = bad_units.iter().map(|b| b.unit).collect();
    Ok(MergeReport {
        written,
        incomplete,
        bad_units,
        resubmit_array: array_list(&indices),
        bytes,
        seconds: seconds_since(start),
    })
}

/// Whether unit `i`'s file is there and valid.
fn unit_state(plan: &Plan, out_dir: &Path, i: usize) -> Result<(), BadUnit> {
    let path = unit_output(plan, out_dir, i);
    let bad = |status, reason| BadUnit {
        unit: i,
        what: describe_unit(plan, i),
        status,
        reason,
    };
    if !path.exists() {
        let error = unit_error_file(out_dir, i);
        return Err(match std::fs::read_to_string(&error) {
            Ok(text) => bad("failed", text.trim().to_owned()),
            Err(_) => bad(
                "missing",
                format!(
                    "{} is not there (not run, still running, or killed)",
                    path.display()
                ),
            ),
        });
    }
    unit_done(plan, out_dir, i)
        .map_err(|reason| bad("failed", format!("{}: {reason}", path.display())))
}

/// Writes bake file `b` from its units; returns its size. A run of suns is one unit's bake
/// file, or the bake parts of its yarn ranges joined ([`part::join`]).
fn merge_bake(plan: &Plan, b: &PlanBake, out_dir: &Path, path: &Path) -> Result<usize, PlanError> {
    let set = &plan.sun_sets[b.sun_set];
    let suns = unit_suns(plan, b, 0, set.suns.len())?;
    let mut times = Vec::with_capacity(suns.len());
    let mut rest = b.units.as_slice();
    while let Some(&first) = rest.first() {
        let run_start = plan.units[first].first_sun;
        let run_len = rest
            .iter()
            .take_while(|&&u| plan.units[u].first_sun == run_start)
            .count();
        let (run, after) = rest.split_at(run_len);
        rest = after;
        let (unit_path, lighting) = if is_yarn_range(plan, first) {
            let mut parts = run
                .iter()
                .map(|&u| {
                    let p = unit_part_file(out_dir, u);
                    part::load(&p).map(|part| (p, part))
                })
                .collect::<Result<Vec<_>, _>>()?;
            let lighting = part::join(&parts)?;
            (parts.swap_remove(0).0, lighting)
        } else {
            let p = unit_file(out_dir, first);
            let unit = store::load(&p)?;
            let lighting = unit
                .times
                .into_iter()
                .map(|t| (t.repeat, t.lighting))
                .collect();
            (p, lighting)
        };
        let inconsistent = |reason: &str| BakeStoreError::Inconsistent {
            path: unit_path.clone(),
            reason: reason.into(),
        };
        if lighting.len() != plan.units[first].suns {
            return Err(
                inconsistent("it holds another number of sun positions than its unit").into(),
            );
        }
        for (s, (repeat, mut lighting)) in suns[run_start..].iter().zip(lighting) {
            lighting.sky = store::sky_over(&plan.params, s).map_err(|reason| {
                BakeStoreError::Inconsistent {
                    path: unit_path.clone(),
                    reason,
                }
            })?;
            times.push(store::BakedTime {
                label: s.label.clone(),
                sun: s.clone(),
                repeat,
                lighting,
            });
        }
    }
    let bake = store::Bake {
        fingerprint: b.fingerprint.clone(),
        weave: plan.fabrics[b.fabric].weave.display().to_string(),
        params: plan.params.clone(),
        times,
    };
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir).map_err(io_error(dir))?;
    }
    Ok(store::save(path, &bake)?)
}

/// Indices as a Slurm `--array` list: runs of consecutive indices as `a-b`, joined by commas.
pub fn array_list(indices: &[usize]) -> String {
    let mut parts: Vec<String> = Vec::new();
    let mut i = 0;
    while i < indices.len() {
        let mut j = i;
        while j + 1 < indices.len() && indices[j + 1] == indices[j] + 1 {
            j += 1;
        }
        parts.push(if i == j {
            indices[i].to_string()
        } else {
            format!("{}-{}", indices[i], indices[j])
        });
        i = j + 1;
    }
    parts.join(",")
}

/// What [`bake_catalogue`] did.
pub struct CatalogueRun {
    /// Bake files written, with their sizes.
    pub written: Vec<(PathBuf, usize)>,
    /// Fabric × sun positions baked.
    pub fabric_suns: usize,
    /// Each F of each run.
    pub bssrdf: Vec<super::BssrdfReport>,
    /// Stages over all runs.
    pub seconds: f64,
}

/// Fabrics baked together in one run of [`bake_catalogue`] (sharing F, keeping every core
/// busy) while the memory of their tables stays bounded.
const FABRICS_PER_RUN: usize = 8;

/// The single-machine bake of a whole catalogue: for each place and date, its fabrics in runs
/// of [`super::bake_weaves`] (a few at a time, sharing F), each to `out_dir/FABRIC/PLACE-DATE.bake`
/// — the same files `weavelight bake WEAVE --date --times --lat --lon --utc-offset` writes,
/// and the ones [`merge`] writes from a plan's units.
pub fn bake_catalogue(
    catalogue: &Catalogue,
    out_dir: &Path,
    cache: Option<&super::cache::BssrdfCache>,
    progress: &(dyn Fn(super::Stage) + Sync),
) -> Result<CatalogueRun, PlanError> {
    let start = Instant::now();
    let bakes = catalogue.bakes()?;
    let mut written = Vec::with_capacity(bakes.len());
    let mut bssrdf = Vec::new();
    let mut fabric_suns = 0;
    // Group the bakes by place and date (same suns), keeping the catalogue's order inside.
    let mut groups: Vec<Vec<&CatalogueBake>> = Vec::new();
    for b in &bakes {
        match groups
            .iter_mut()
            .find(|g| g[0].place == b.place && g[0].date == b.date)
        {
            Some(g) => g.push(b),
            None => groups.push(vec![b]),
        }
    }
    for group in &groups {
        for chunk in group.chunks(FABRICS_PER_RUN) {
            let weaves: Vec<&Path> = chunk
                .iter()
                .map(|b| catalogue.fabrics[b.fabric].weave.as_path())
                .collect();
            let suns = &chunk[0].suns;
            let run = super::bake_weaves(&weaves, suns, &catalogue.params, cache, progress)
                .map_err(|source| PlanError::Bake {
                    context: format!(
                        "{} {}",
                        catalogue.places[chunk[0].place].name, chunk[0].date
                    ),
                    source,
                })?;
            for (b, baked) in chunk.iter().zip(&run.weaves) {
                let path = out_dir.join(&b.file);
                if let Some(dir) = path.parent() {
                    std::fs::create_dir_all(dir).map_err(io_error(dir))?;
                }
                let n = store::save(&path, &baked.bake)?;
                written.push((path, n));
                fabric_suns += suns.len();
            }
            bssrdf.extend(run.bssrdf);
        }
    }
    Ok(CatalogueRun {
        written,
        fabric_suns,
        bssrdf,
        seconds: seconds_since(start),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One range of all `n` baked yarns: an unsplit run.
    fn all_of(n: usize) -> Vec<Range<usize>> {
        std::iter::once(0..n).collect()
    }

    /// Core seconds of one sun position of the baked yarns `range` out of `cells`.
    fn range_cost(cells: &[u64], range: &Range<usize>, rays: f64) -> f64 {
        let all: u64 = cells.iter().sum();
        let own: u64 = cells[range.clone()].iter().sum();
        all as f64 * CORE_S_PER_CELL + own as f64 * rays * CORE_S_PER_CELL_RAY
    }

    #[test]
    fn yarn_ranges_of_at_most_max_unit_yarns_tile_the_baked_yarns() {
        let cells = [100; 16];
        assert_eq!(
            yarn_ranges(&cells, 20.0, 1.0, Some(6), f64::MAX, 1),
            [0..6, 6..11, 11..16]
        );
        assert_eq!(yarn_ranges(&cells, 20.0, 1.0, Some(16), 0.0, 1), all_of(16));
        assert_eq!(
            yarn_ranges(&cells, 20.0, 1.0, Some(100), 0.0, 1),
            all_of(16)
        );
        assert_eq!(yarn_ranges(&cells, 20.0, 1.0, Some(1), 0.0, 1).len(), 16);
        for most in 1..=17 {
            let ranges = yarn_ranges(&cells, 20.0, 1.0, Some(most), 0.0, 1);
            assert!(ranges.iter().all(|r| !r.is_empty() && r.len() <= most));
            assert_eq!(ranges[0].start, 0);
            assert_eq!(ranges.last().unwrap().end, 16);
            assert!(ranges.windows(2).all(|w| w[0].end == w[1].start));
            let (min, max) = (
                ranges.iter().map(Range::len).min().unwrap(),
                ranges.iter().map(Range::len).max().unwrap(),
            );
            assert!(max - min <= 1, "{most}: {ranges:?}");
        }
    }

    #[test]
    fn a_fabric_is_split_only_when_one_sun_exceeds_the_task_target() {
        let target = PlanOptions::default().task_core_seconds();
        assert_eq!(target, 30.0 * 60.0 * 4.0);
        // The shipped weaves: far below a task's target, one range.
        assert_eq!(
            yarn_ranges(&[20_000; 16], 20.0, 1.5, None, target, 1),
            all_of(16)
        );
        // 250 yarns of 10⁷ cells: one sun is ~13 500 core-s at 20 rays, S + L2 3 500 of them.
        let huge = [10_000_000u64; 250];
        let ranges = yarn_ranges(&huge, 20.0, 1.5, None, target, 1);
        assert!(ranges.len() > 1, "{ranges:?}");
        assert!(
            ranges
                .iter()
                .all(|r| 1.5 + range_cost(&huge, r, 20.0) <= target),
            "{ranges:?}"
        );
        // One range fewer would not fit: the fewest that do.
        let fewer = ranges.len() - 1;
        let all: u64 = huge.iter().sum();
        let l3 = all as f64 * 20.0 * CORE_S_PER_CELL_RAY;
        let shared = all as f64 * CORE_S_PER_CELL;
        assert!(1.5 + shared + l3 / fewer as f64 > target);
    }

    #[test]
    fn past_the_shared_s_and_l2_more_ranges_do_not_help() {
        // S + L2 of the whole fabric alone exceed the target: each range's L3 is kept about
        // as large as the S + L2 it recomputes (L3 = 12 × 0.2 / 1.4 of it: 2 ranges).
        let cells = [1_000_000_000u64; 8];
        let ranges = yarn_ranges(&cells, 12.0, 1.5, None, 60.0, 1);
        assert_eq!(ranges, [0..4, 4..8]);
        // No L3 rays: nothing to split.
        assert_eq!(yarn_ranges(&cells, 0.0, 1.5, None, 60.0, 1), all_of(8));
    }

    #[test]
    fn array_lists_join_runs() {
        assert_eq!(array_list(&[]), "");
        assert_eq!(array_list(&[3]), "3");
        assert_eq!(array_list(&[0, 1, 2, 5, 7, 8]), "0-2,5,7-8");
    }
}
