//! `weavelight bake`: fabrics' shadow masks, L2 and L3 under their sun positions. One weave
//! goes to one file; several weaves, baked in one run that shares their F and keeps every core
//! busy, go to one file per weave in a directory.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;
use weavelight::bake::cache::BssrdfCache;
use weavelight::bake::{self, BakeParams, BakeRun, Stage, SunPosition, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::{CivilDate, LocalTime, SunParams};
use weavelight::timing::seconds_since;

/// Defaults: the paper's two times (12:00 and 17:00) on 21 June 2026 in Moscow (UTC+3).
#[derive(Args, Debug)]
pub struct BakeArgs {
    /// Weave files (`.toml` or `.wif`); several are baked in one run.
    #[arg(required_unless_present_any = ["plan", "merge", "catalogue"], num_args = 1.., value_name = "WEAVE")]
    pub weaves: Vec<PathBuf>,
    /// Output: the bake file (safetensors) for one weave; for several, a directory (created if
    /// missing) receiving `<weave file stem>.bake` per weave. With --plan CATALOGUE, the plan
    /// file; with --unit, --merge or --catalogue, the output directory.
    #[arg(long, short, value_name = "FILE_OR_DIR")]
    pub out: PathBuf,
    /// Local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Local wall-clock times to bake, comma-separated HH:MM[:SS].
    #[arg(
        long,
        value_name = "HH:MM,…",
        value_delimiter = ',',
        default_value = "12:00,17:00"
    )]
    pub times: Vec<String>,
    #[command(flatten)]
    pub place: super::PlaceArgs,
    /// Ray backend for shadow and inter-reflection rays [default: embree-curve if built, else
    /// obvhs-segments].
    #[arg(long, value_name = "NAME")]
    pub backend: Option<String>,
    /// Cell size of the shadow mask, mm; L2, L3 and the sky's tables are kept at it along the
    /// yarn where it spans at least two rows of F (finer cells keep F's rows).
    #[arg(long, value_name = "MM", default_value_t = BakeParams::default().uv_spacing_mm)]
    pub uv_spacing: f64,
    /// Photons per incident direction of each material's BSSRDF F.
    #[arg(long, default_value_t = bake::DEFAULT_BAKE_PHOTONS)]
    pub photons: u64,
    /// Stratified hemisphere rays per L2-grid cell for L3 (0: no L3).
    #[arg(long, default_value_t = InterreflectionParams::default().rays_per_cell)]
    pub l3_rays: u32,
    /// Seed of L3's random streams (the bake is identical for any --threads).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Bounces of L3 between yarns (1: the paper's one bounce); each costs about as much as
    /// the first.
    #[arg(long, value_name = "N", default_value_t = InterreflectionParams::default().bounces,
          value_parser = clap::value_parser!(u32).range(1..=64))]
    pub l3_bounces: u32,
    #[command(flatten)]
    pub sky: super::SkyArgs,
    #[command(flatten)]
    pub repeat: RepeatArgs,
    #[command(flatten)]
    pub subsurface: SubsurfaceArgs,
    #[command(flatten)]
    pub cache: CacheArgs,
    #[command(flatten)]
    pub batch: super::bake_plan::CatalogueArgs,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

/// Sharing tables along the weave's repeat (flags of `bake` and `render`).
#[derive(Args, Debug, Clone, Copy)]
pub struct RepeatArgs {
    /// Bake every yarn on its own instead of one yarn per class of yarns whose neighbourhoods
    /// are equal up to a translation of the weave's repeat (the default shares that yarn's
    /// tables: 2.5× faster and smaller on the paper's scene, image error at the Monte Carlo
    /// noise of L3; yarns near the patch's edge are always baked on their own).
    #[arg(long)]
    pub no_share_repeat: bool,
    /// How far a yarn's neighbourhood reaches when sharing along the repeat, mm, for every sun
    /// position [default: per sun, the fabric's thickness over tan(sun elevation), plus two
    /// thicknesses].
    #[arg(long, value_name = "MM", conflicts_with = "no_share_repeat")]
    pub repeat_reach: Option<f64>,
}

/// How L2 is gathered (flags of `bake` and `render`).
#[derive(Args, Debug, Clone, Copy)]
pub struct SubsurfaceArgs {
    /// Leave the sun's single scattering in F, tabulated on a straight cylinder, instead of
    /// computing it in each round yarn's own bent shape (the default, more accurate on bent
    /// yarns: `docs/bench/bias.md`).
    #[arg(long)]
    pub no_exact_single_scatter: bool,
}

/// Where `bake` and `render` (of a WEAVE) keep each material's F between runs.
#[derive(Args, Debug, Clone)]
pub struct CacheArgs {
    /// Directory caching each material's F between runs (for `render`: of a WEAVE input)
    /// [default: $XDG_CACHE_HOME/weavelight, else ~/.cache/weavelight].
    #[arg(long, value_name = "DIR", env = "WEAVELIGHT_CACHE_DIR")]
    pub cache_dir: Option<PathBuf>,
    /// Most the cache's F files may take, MB; the least recently used are removed beyond it
    /// (0: no cache, F is baked every run).
    #[arg(
        long,
        value_name = "MB",
        env = "WEAVELIGHT_CACHE_MAX_MB",
        default_value_t = bake::cache::DEFAULT_MAX_BYTES >> 20
    )]
    pub cache_max_mb: u64,
}

impl CacheArgs {
    /// The cache these flags name; `None` when it is off or no directory is known (no
    /// `--cache-dir`, no `XDG_CACHE_HOME` and no `HOME`).
    pub fn cache(&self) -> Option<BssrdfCache> {
        if self.cache_max_mb == 0 {
            return None;
        }
        let dir = self.cache_dir.clone().or_else(BssrdfCache::default_dir)?;
        Some(BssrdfCache::new(
            dir,
            self.cache_max_mb.saturating_mul(1 << 20),
        ))
    }
}

/// The sun parameters of each `--times` entry on `date` at `place`.
pub fn sun_params(
    times: &[String],
    date: Option<CivilDate>,
    place: &super::PlaceArgs,
) -> anyhow::Result<Vec<SunParams>> {
    anyhow::ensure!(!times.is_empty(), "--times needs at least one time");
    times
        .iter()
        .map(|label| {
            let time: LocalTime = label
                .trim()
                .parse()
                .with_context(|| format!("--times {label}"))?;
            Ok(place.sun_params(date, time))
        })
        .collect()
}

/// Where each weave's bake goes: `out` itself for one weave, `out/<stem>.bake` for several
/// (two weaves with one stem would overwrite each other, so that is refused).
fn outputs(weaves: &[PathBuf], out: &Path) -> anyhow::Result<Vec<PathBuf>> {
    if let [_] = weaves {
        if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
        }
        return Ok(vec![out.to_owned()]);
    }
    anyhow::ensure!(
        !out.is_file(),
        "--out {} is a file, but several weaves need a directory",
        out.display()
    );
    let paths: Vec<PathBuf> = weaves
        .iter()
        .map(|w| out.join(format!("{}.bake", bake::stem(w))))
        .collect();
    for (i, p) in paths.iter().enumerate() {
        if let Some(j) = paths[..i].iter().position(|q| q == p) {
            anyhow::bail!(
                "{} and {} would both be baked to {}: rename one or bake them separately",
                weaves[j].display(),
                weaves[i].display(),
                p.display()
            );
        }
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    Ok(paths)
}

/// The bake's parameters from the flags `bake` and `render` share: grid spacing, photons,
/// L3's estimator, backend (default: [`bake::default_backend`]), the repeat's sharing, the
/// sky and how L2 is gathered.
pub fn bake_params(
    uv_spacing_mm: f64,
    photons_per_direction: u64,
    interreflection: InterreflectionParams,
    backend: Option<&str>,
    (repeat, sky, subsurface): (&RepeatArgs, &super::SkyArgs, &SubsurfaceArgs),
) -> BakeParams {
    BakeParams {
        uv_spacing_mm,
        photons_per_direction,
        interreflection,
        backend: backend.map_or_else(|| bake::default_backend().to_owned(), str::to_owned),
        share_repeat: !repeat.no_share_repeat,
        repeat_reach_mm: repeat.repeat_reach,
        incident_cells: None,
        sky: sky.sky_light(),
        single_scatter: !subsurface.no_exact_single_scatter,
    }
}

pub fn run(args: BakeArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    if args.batch.active() {
        let cache = args.cache.cache();
        return super::bake_plan::run(&args.batch, &args.out, cache.as_ref(), args.json, global);
    }
    let suns = bake::sun_positions(&sun_params(&args.times, args.date, &args.place)?)?;
    let params = bake_params(
        args.uv_spacing,
        args.photons,
        InterreflectionParams {
            rays_per_cell: args.l3_rays,
            seed: args.seed,
            bounces: args.l3_bounces,
        },
        args.backend.as_deref(),
        (&args.repeat, &args.sky, &args.subsurface),
    );
    let outs = outputs(&args.weaves, &args.out)?;

    let jobs = (args.weaves.len() * suns.len()) as u64;
    let bar = if global.quiet || args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(jobs).with_style(
            ProgressStyle::with_template(
                "{msg:>12} [{bar:30}] {pos}/{len} fabric × sun positions, {elapsed}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        )
    };
    bar.set_message("BSSRDF F");
    let start = Instant::now();
    let progress = |stage: Stage| match stage {
        Stage::Bssrdf { .. } => bar.set_message("lighting"),
        Stage::SunPosition => bar.inc(1),
    };
    let weaves: Vec<&Path> = args.weaves.iter().map(PathBuf::as_path).collect();
    let run = bake::bake_weaves(
        &weaves,
        &suns,
        &params,
        args.cache.cache().as_ref(),
        &progress,
    )
    .context("baking")?;
    bar.set_message("writing");
    let t = Instant::now();
    let bytes = run
        .weaves
        .iter()
        .zip(&outs)
        .map(|(b, out)| store::save(out, &b.bake))
        .collect::<Result<Vec<_>, _>>()?;
    let written = Written {
        outs: &outs,
        bytes: &bytes,
        write_s: seconds_since(t),
        seconds: seconds_since(start),
        jobs,
    };
    bar.finish_and_clear();
    if args.json {
        println!("{}", json_report(&args, &suns, &params, &run, &written));
    } else if !global.quiet {
        print_summary(&suns, &run, &written);
    }
    Ok(())
}

/// What a bake run wrote and how long it took.
struct Written<'a> {
    outs: &'a [PathBuf],
    bytes: &'a [usize],
    write_s: f64,
    /// The whole run, writing included.
    seconds: f64,
    /// Fabric × sun positions baked.
    jobs: u64,
}

impl Written<'_> {
    fn per_minute(&self) -> f64 {
        self.jobs as f64 / self.seconds * 60.0
    }
}

/// The `--json` report of a bake run.
fn json_report(
    args: &BakeArgs,
    suns: &[SunPosition],
    params: &BakeParams,
    run: &BakeRun,
    written: &Written<'_>,
) -> serde_json::Value {
    let weaves: Vec<_> = run
        .weaves
        .iter()
        .zip(written.outs)
        .zip(written.bytes)
        .map(|((b, out), bytes)| {
            json!({
                "weave": b.bake.weave,
                "out": out,
                "fingerprint": b.bake.fingerprint,
                "yarns": b.bake.yarns(),
                "baked_yarns": b.baked_yarns,
                "baked_yarns_per_sun": b.baked_yarns_per_sun,
                "repeat_reach_mm": b.repeat_reach_mm,
                "bytes": bytes,
                "stage_seconds": b.seconds,
            })
        })
        .collect();
    let first = &run.weaves[0];
    json!({
        "weave": args.weaves[0],
        "out": args.out,
        "fingerprint": first.bake.fingerprint,
        "backend": params.backend,
        "times": suns.iter().zip(&first.baked_yarns_per_sun).map(|(s, baked)| json!({
            "label": s.label,
            "elevation_deg": s.sun.apparent_elevation_deg,
            "azimuth_deg": s.sun.azimuth_deg,
            "baked_yarns": baked,
        })).collect::<Vec<_>>(),
        "yarns": first.bake.yarns(),
        "baked_yarns": first.baked_yarns,
        "repeat_reach_mm": first.repeat_reach_mm,
        "bssrdf": run.bssrdf,
        "cache_dir": args.cache.cache().map(|c| c.dir().to_owned()),
        "bytes": written.bytes.iter().sum::<usize>(),
        "weaves": weaves,
        "stage_seconds": run.seconds,
        "write_s": written.write_s,
        "seconds": written.seconds,
        "fabric_sun_positions_per_minute": written.per_minute(),
        "threads": rayon::current_num_threads(),
        "params": params,
    })
}

/// The text summary of a bake run: each F, each sun, each file, and the stages' times.
fn print_summary(suns: &[SunPosition], run: &BakeRun, written: &Written<'_>) {
    for f in &run.bssrdf {
        let source = if f.cached { "from the cache" } else { "baked" };
        println!(
            "F of {}: {source}, exit anisotropy {:.3}",
            f.materials.join(", "),
            f.exit_anisotropy
        );
    }
    for s in suns {
        println!(
            "{}: sun at elevation {:.2}°, azimuth {:.2}°",
            s.label, s.sun.apparent_elevation_deg, s.sun.azimuth_deg
        );
    }
    for ((b, out), bytes) in run.weaves.iter().zip(written.outs).zip(written.bytes) {
        let fewest = b.baked_yarns_per_sun.iter().min().copied().unwrap_or(0);
        let baked = match fewest == b.baked_yarns {
            true => b.baked_yarns.to_string(),
            false => format!("{fewest}–{}", b.baked_yarns),
        };
        println!(
            "wrote {} ({:.2} MB, {baked} of {} yarns baked)",
            out.display(),
            *bytes as f64 / 1e6,
            b.bake.yarns()
        );
    }
    let s = &run.seconds;
    println!(
        "{:.2} s (geometry {:.2}, F {:.2}, repeat {:.2}, kernels {:.2}, shadows {:.2}, \
         L2 {:.2}, L3 {:.2}, write {:.2}): {:.1} fabric × sun positions per minute",
        written.seconds,
        s.prepare_s,
        s.bssrdf_s,
        s.repeat_s,
        s.kernels_s,
        s.shadow_s,
        s.l2_s,
        s.l3_s,
        written.write_s,
        written.per_minute()
    );
}
