//! `weavelight bake`'s catalogue modes, for a whole range of fabrics, places, dates and times
//! (`weavelight::bake::catalogue`) baked on one machine or as a batch system's array job
//! (`weavelight::bake::plan`):
//!
//! - `--catalogue CATALOGUE --out DIR`: the single-machine bake of every file;
//! - `--plan CATALOGUE --out PLAN.json`: the plan of work units;
//! - `--plan PLAN.json --unit I --out DIR`: one unit (`I` = `$SLURM_ARRAY_TASK_ID`,
//!   `$JOB_COMPLETION_INDEX`);
//! - `--merge PLAN.json --out DIR`: the units into the bake files, byte for byte the
//!   single-machine bake's.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use serde_json::json;
use std::path::{Path, PathBuf};
use weavelight::bake::cache::BssrdfCache;
use weavelight::bake::catalogue::Catalogue;
use weavelight::bake::plan::{self, Plan, PlanOptions};
use weavelight::bake::{Stage, StageSeconds};

/// Flags that conflict with the catalogue modes: the catalogue holds weaves, suns and
/// parameters.
const PER_RUN_FLAGS: [&str; 14] = [
    "weaves",
    "date",
    "times",
    "lat",
    "lon",
    "utc_offset",
    "backend",
    "uv_spacing",
    "photons",
    "l3_rays",
    "l3_bounces",
    "seed",
    "no_share_repeat",
    "repeat_reach",
];

/// The catalogue modes of `bake` (a catalogue instead of WEAVE arguments).
#[derive(Args, Debug, Clone)]
pub struct CatalogueArgs {
    /// Without --unit: the catalogue (TOML) to cut into work units; the plan (JSON) goes to
    /// --out. With --unit: the plan whose unit to bake. See docs/SLURM.md.
    #[arg(long, value_name = "CATALOGUE|PLAN.json", conflicts_with_all = PER_RUN_FLAGS,
          conflicts_with_all = ["merge", "catalogue"])]
    pub plan: Option<PathBuf>,
    /// The unit of --plan to bake into --out DIR (`DIR/units/unit-NNNNNN.bake`, or `.part` for
    /// a unit of a yarn range; written atomically; a finished unit is not baked again): `$SLURM_ARRAY_TASK_ID` or
    /// `$JOB_COMPLETION_INDEX` as they are.
    #[arg(long, value_name = "I", requires = "plan", conflicts_with_all = ["merge", "catalogue"])]
    pub unit: Option<usize>,
    /// Merge the plan's units under --out DIR into its bake files (`DIR/FABRIC/PLACE-DATE.bake`),
    /// naming any unit missing or failed (exit status 3 then).
    #[arg(long, value_name = "PLAN.json", conflicts_with_all = PER_RUN_FLAGS,
          conflicts_with = "catalogue")]
    pub merge: Option<PathBuf>,
    /// With --merge: merge only bake file I of the plan (its `bakes[I]`), so that the merge can
    /// run as an array of tasks, one per file (`$SLURM_ARRAY_TASK_ID`).
    #[arg(long, value_name = "I", requires = "merge", conflicts_with_all = ["plan", "catalogue"])]
    pub merge_file: Option<usize>,
    /// Bake a whole catalogue on this machine into --out DIR (`DIR/FABRIC/PLACE-DATE.bake`):
    /// the files a plan's merge writes, byte for byte.
    #[arg(long, value_name = "CATALOGUE", conflicts_with_all = PER_RUN_FLAGS)]
    pub catalogue: Option<PathBuf>,
    /// Planning: most sun positions per unit [default: all of a file's, one unit per fabric ×
    /// place × date].
    #[arg(long, value_name = "N", requires = "plan", conflicts_with_all = ["unit", "merge", "catalogue"])]
    pub suns_per_unit: Option<usize>,
    /// Planning: minutes the longest unit should take; sets the CPUs per task (up to
    /// --max-cpus-per-task).
    #[arg(long, value_name = "MIN", default_value_t = PlanOptions::default().task_minutes,
          requires = "plan", conflicts_with_all = ["unit", "merge", "catalogue"])]
    pub task_minutes: f64,
    /// Planning: most CPUs per task.
    #[arg(long, value_name = "N", default_value_t = PlanOptions::default().max_cpus_per_task,
          requires = "plan", conflicts_with_all = ["unit", "merge", "catalogue"])]
    pub max_cpus_per_task: usize,
    /// Planning: most baked yarns (repeat representatives) per unit, splitting each run of
    /// sun positions into yarn ranges whose parts the merge joins [default: all of a file's,
    /// unless one sun position of the fabric would take longer than --task-minutes on
    /// --max-cpus-per-task]. See docs/SLURM.md.
    #[arg(long, value_name = "N", requires = "plan", conflicts_with_all = ["unit", "merge", "catalogue"])]
    pub max_unit_yarns: Option<usize>,
}

impl CatalogueArgs {
    /// Whether a catalogue mode was asked for.
    pub fn active(&self) -> bool {
        self.plan.is_some() || self.merge.is_some() || self.catalogue.is_some()
    }
}

/// Runs the catalogue mode asked for, writing to `out` with F cached in `cache`.
pub fn run(
    args: &CatalogueArgs,
    out: &Path,
    cache: Option<&BssrdfCache>,
    json: bool,
    global: &GlobalArgs,
) -> anyhow::Result<()> {
    let quiet = global.quiet || json;
    let progress = |_: Stage| {};
    if let Some(path) = &args.catalogue {
        let catalogue = Catalogue::load(path)?;
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let run = plan::bake_catalogue(&catalogue, out, cache, &progress)?;
        let per_minute = run.fabric_suns as f64 / run.seconds * 60.0;
        if json {
            println!(
                "{}",
                json!({
                    "catalogue": catalogue.path,
                    "out": out,
                    "files": run.written.iter().map(|(p, b)| json!({"file": p, "bytes": b})).collect::<Vec<_>>(),
                    "fabric_sun_positions": run.fabric_suns,
                    "bssrdf": run.bssrdf,
                    "seconds": run.seconds,
                    "fabric_sun_positions_per_minute": per_minute,
                    "threads": rayon::current_num_threads(),
                })
            );
        } else if !quiet {
            for (p, b) in &run.written {
                println!("wrote {} ({:.2} MB)", p.display(), *b as f64 / 1e6);
            }
            println!(
                "{:.2} s: {} fabric × sun positions, {per_minute:.1} per minute",
                run.seconds, run.fabric_suns
            );
        }
        return Ok(());
    }
    if let Some(plan_path) = &args.merge {
        let plan = plan::load(plan_path)?;
        let report = plan::merge(&plan, plan_path, out, args.merge_file)?;
        if json {
            println!(
                "{}",
                serde_json::to_string(&report).expect("report serialises")
            );
        } else if !quiet {
            for p in &report.written {
                println!("wrote {}", p.display());
            }
            println!(
                "{} of {} bake files written in {:.2} s",
                report.written.len(),
                report.written.len() + report.incomplete.len(),
                report.seconds
            );
        }
        if !report.bad_units.is_empty() {
            for b in &report.bad_units {
                eprintln!("unit {} ({}): {}: {}", b.unit, b.what, b.status, b.reason);
            }
            eprintln!(
                "resubmit: sbatch --array={} … (scripts/slurm/submit.sh {} {} --array {})",
                report.resubmit_array,
                plan_path.display(),
                out.display(),
                report.resubmit_array
            );
            eprintln!(
                "{} of {} units missing or failed; {} bake files not written",
                report.bad_units.len(),
                plan.units.len(),
                report.incomplete.len()
            );
            std::process::exit(3);
        }
        return Ok(());
    }
    let path = args.plan.as_ref().expect("active() checked");
    match args.unit {
        Some(index) => run_unit(path, index, out, cache, json, quiet),
        None => make_plan(args, path, out, json, quiet),
    }
}

fn make_plan(
    args: &CatalogueArgs,
    catalogue: &Path,
    out: &Path,
    json: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    anyhow::ensure!(
        args.suns_per_unit != Some(0),
        "--suns-per-unit must be at least 1"
    );
    anyhow::ensure!(
        args.task_minutes.is_finite() && args.task_minutes > 0.0,
        "--task-minutes must be positive"
    );
    anyhow::ensure!(
        args.max_unit_yarns != Some(0),
        "--max-unit-yarns must be at least 1"
    );
    anyhow::ensure!(
        args.max_cpus_per_task >= 1,
        "--max-cpus-per-task must be at least 1"
    );
    let looks_like_plan = std::fs::read(catalogue)
        .map(|b| b.trim_ascii_start().starts_with(b"{"))
        .unwrap_or(false);
    anyhow::ensure!(
        !looks_like_plan,
        "{}: a plan, not a catalogue: `--plan PLAN.json --unit I --out DIR` bakes one of its units",
        catalogue.display()
    );
    let c = Catalogue::load(catalogue)?;
    let options = PlanOptions {
        suns_per_unit: args.suns_per_unit,
        task_minutes: args.task_minutes,
        max_cpus_per_task: args.max_cpus_per_task,
        max_unit_yarns: args.max_unit_yarns,
    };
    let p = plan::make(&c, &options)?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    plan::save(out, &p)?;
    if json {
        println!("{}", plan_summary(&p, out));
    } else if !quiet {
        print_plan(&p, out);
    }
    Ok(())
}

/// The plan's `--json` summary: what a submit script needs.
fn plan_summary(p: &Plan, out: &Path) -> serde_json::Value {
    json!({
        "plan": out,
        "catalogue": p.catalogue,
        "units": p.units.len(),
        "bakes": p.totals.bakes,
        "fabrics": p.fabrics.len(),
        "fabric_sun_positions": p.totals.fabric_suns,
        "f_groups": p.f_groups.len(),
        "core_seconds": p.totals.core_seconds,
        "max_relative_cost": p.units.iter().map(|u| u.relative_cost).fold(0.0, f64::max),
        "task": p.task,
        "seconds": p.totals.plan_seconds,
    })
}

fn print_plan(p: &Plan, out: &Path) {
    println!(
        "wrote {}: {} units ({} fabrics, {} bake files, {} fabric × sun positions), {} distinct F",
        out.display(),
        p.units.len(),
        p.fabrics.len(),
        p.totals.bakes,
        p.totals.fabric_suns,
        p.f_groups.len()
    );
    let max = p.units.iter().map(|u| u.relative_cost).fold(0.0, f64::max);
    let min = p
        .units
        .iter()
        .map(|u| u.relative_cost)
        .fold(f64::MAX, f64::min);
    println!(
        "cost per unit {min:.2}–{max:.2} × the mean; about {:.0} core-seconds in all",
        p.totals.core_seconds
    );
    let t = &p.task;
    println!(
        "per task: --array={} --cpus-per-task={} --mem={}M --time={}",
        t.array, t.cpus_per_task, t.mem_mb, t.time_min
    );
}

fn run_unit(
    plan_path: &Path,
    index: usize,
    out: &Path,
    cache: Option<&BssrdfCache>,
    json: bool,
    quiet: bool,
) -> anyhow::Result<()> {
    let p = plan::load(plan_path)?;
    let outcome = plan::run_unit(&p, plan_path, index, out, cache, &|_| {})?;
    if json {
        println!(
            "{}",
            serde_json::to_string(&outcome).expect("outcome serialises")
        );
    } else if !quiet {
        let StageSeconds {
            prepare_s,
            bssrdf_s,
            shadow_s,
            l2_s,
            l3_s,
            ..
        } = outcome.stage_seconds;
        match outcome.status {
            "done" => println!(
                "unit {index} ({}): {} is there already; nothing to do",
                outcome.what,
                outcome.out.display()
            ),
            _ => println!(
                "unit {index} ({}): wrote {} ({:.2} MB) in {:.2} s (prepare {prepare_s:.2}, \
                 F {bssrdf_s:.2}, shadows {shadow_s:.2}, L2 {l2_s:.2}, L3 {l3_s:.2})",
                outcome.what,
                outcome.out.display(),
                outcome.bytes as f64 / 1e6,
                outcome.seconds
            ),
        }
    }
    Ok(())
}
