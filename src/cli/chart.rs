//! `weavelight chart`: error against time of every approximation of the baked method,
//! measured against the volumetric reference, to CSV and log–log charts (PNG and SVG).
//!
//! The full run uses the product's defaults and takes many minutes; `--quick` is the CI-sized
//! run (32 × 24 pixels, coarse bakes, two or three points per sweep, about a minute on 2
//! cores in the dev build).

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use std::path::PathBuf;
use weavelight::chart::sweep::{Plan, Sweep};
use weavelight::chart::{self, ChartOptions, ChartReport};
use weavelight::light::sun::{CivilDate, LocalTime};

#[derive(Args, Debug)]
pub struct ChartArgs {
    /// Weave file of the scene.
    #[arg(default_value = "weaves/paper.toml", value_name = "WEAVE")]
    pub weave: PathBuf,
    /// The CI-sized run: tiny image, few points, low spp, coarse bakes.
    #[arg(long)]
    pub quick: bool,
    /// Sweeps to run, comma-separated [default: all]: photons, incident-grid, uv-grid,
    /// tube-sides, backend, l3, l3-bounces, sky-rays, pixel-samples, reference, bssrdf.
    #[arg(long, value_delimiter = ',', value_name = "LIST")]
    pub sweeps: Option<Vec<Sweep>>,
    /// Output directory: chart.csv, chart.png, chart.svg, bssrdf.*, the cached reference.
    #[arg(long, default_value = "chart", value_name = "DIR")]
    pub out: PathBuf,
    /// Seed of the reference, the baked images' sub-pixel pattern, L3 and F's sweep.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Local wall-clock time of the sun.
    #[arg(long, default_value = "12:00", value_name = "HH:MM[:SS]")]
    pub time: LocalTime,
    #[command(flatten)]
    pub place: super::PlaceArgs,
    /// The sky over the sun, in the truth and in every bake.
    #[command(flatten)]
    pub sky: super::SkyArgs,
    /// Viewpoint: `top` or `oblique`.
    #[arg(long, value_enum, default_value = "oblique")]
    pub view: super::render_common::ViewArg,
    /// Image width in pixels [default: 160, or 32 with --quick].
    #[arg(long, value_name = "PX")]
    pub width: Option<usize>,
    /// Image height in pixels [default: 120, or 24 with --quick].
    #[arg(long, value_name = "PX")]
    pub height: Option<usize>,
    /// Samples per pixel of the reference the errors are measured against [default: 1024, or
    /// 256 with --quick].
    #[arg(long, value_name = "N")]
    pub reference_spp: Option<usize>,
    /// Print one JSON object (every point, the reference, the files) instead of a table.
    #[arg(long)]
    pub json: bool,
}

/// The plan of `args`: the quick or full plan of the sweeps asked for, with the image size and
/// reference samples the flags override.
fn plan(args: &ChartArgs) -> Plan {
    let sweeps = args.sweeps.clone().unwrap_or_else(|| Sweep::ALL.to_vec());
    let sky = args.sky.sky_light();
    let mut plan = if args.quick {
        Plan::quick(&sweeps, sky)
    } else {
        Plan::full(&sweeps, sky)
    };
    let (width, height) = (
        args.width.unwrap_or(plan.width),
        args.height.unwrap_or(plan.height),
    );
    plan = plan.with_image(width, height);
    if let Some(spp) = args.reference_spp {
        plan.reference_spp = spp;
    }
    plan
}

pub fn run(args: ChartArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let plan = plan(&args);
    let sun = args.place.sun_params(args.date, args.time);
    let total = 1 + plan.points.len() + plan.convergence_spp.len() + plan.bssrdf.photons.len();
    let bar = if global.quiet || args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(total as u64).with_style(
            ProgressStyle::with_template("{msg:>28} {bar:30} {pos}/{len} points {elapsed}")
                .expect("valid template"),
        )
    };
    bar.set_message("reference");
    let options = ChartOptions {
        weave: args.weave.clone(),
        sun,
        view: args.view.into(),
        plan,
        seed: args.seed,
        out: args.out.clone(),
    };
    let report = chart::run(&options, &|label| {
        bar.set_message(label.to_owned());
        bar.inc(1);
    })
    .with_context(|| format!("charting {}", args.weave.display()))?;
    bar.finish_and_clear();

    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).context("writing JSON")?
        );
    } else if !global.quiet {
        print_table(&report);
    }
    Ok(())
}

/// The text report: the reference, one row per point, F's sweep and the files written.
fn print_table(report: &ChartReport) {
    let r = &report.reference;
    println!(
        "reference: {} spp, {} bounces, {:.1} s ({:?}), noise: per-pixel RMSE {:.4}, mean {:.4}",
        r.spp,
        r.max_bounces,
        r.seconds,
        r.cache,
        r.pixel_rmse_floor,
        r.mean_error_floor_rgb.iter().copied().fold(0.0, f64::max)
    );
    println!(
        "{:<14} {:<28} {:>9} {:>10} {:>9} {:>22} {:>11}",
        "sweep", "point", "wall s", "MB", "px RMSE", "mean err R/G/B %", "ref s same"
    );
    for p in &report.points {
        let mark = |resolved: bool| if resolved { ' ' } else { '~' };
        println!(
            "{:<14} {:<28} {:>9.2} {:>10.1} {:>8.4}{} {:>21}{} {:>11}{}{}",
            p.sweep.name(),
            p.label,
            p.wall_s,
            p.model_bytes.total() as f64 / 1e6,
            p.accuracy.pixel_rmse,
            mark(p.accuracy.pixel_rmse_resolved()),
            p.accuracy
                .mean_error_rgb
                .map(|e| format!("{:+.1}", 100.0 * e))
                .join("/"),
            mark(p.accuracy.mean_error_resolved()),
            p.reference_s_same_error
                .map_or_else(|| "—".to_owned(), |s| format!("{s:.1}")),
            if p.is_default { "  default" } else { "" },
            if p.is_knee { "  knee" } else { "" },
        );
    }
    if let Some(f) = &report.bssrdf {
        println!(
            "F of {} against {} photons:",
            f.material, f.reference_photons
        );
        for p in &f.points {
            println!(
                "  {:>7} photons  {:>7.2} s  L2 {:.4} (floor {:.4})  L1 {:.4}",
                p.photons, p.bake_s, p.rel_l2, p.rel_l2_floor, p.rel_l1
            );
        }
    }
    println!("(~: within the reference's noise)");
    for f in &report.files {
        println!("{}", f.display());
    }
}
