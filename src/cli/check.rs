//! `weavelight check`: the ray backends cross-checked on a scene.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use weavelight::geometry::{self, YarnTube, patch::PatchSpec};
use weavelight::rays::crosscheck::{self, Report, Verdict};
use weavelight::rays::embree::Device;
use weavelight::rays::{RayBackend, select};

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Weave file (default: the built-in 20 × 20 plain-weave patch).
    pub weave: Option<std::path::PathBuf>,
    /// Random rays to trace.
    #[arg(long, default_value_t = 100_000)]
    pub rays: usize,
    /// Seed of the random rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Backends to compare, comma-separated (default: the `analytic` reference and every fast
    /// backend). `analytic-mesh`, the exact hexagon-mesh reference, is brute force: give it few
    /// rays on a big scene.
    #[arg(long, value_delimiter = ',', value_name = "NAME,…")]
    pub backends: Option<Vec<String>>,
}

pub fn run(args: CheckArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    anyhow::ensure!(args.rays > 0, "--rays must be at least 1");
    let (scene, tubes) = load_scene(args.weave.as_deref())?;
    let names: Vec<&str> = match &args.backends {
        Some(list) => list.iter().map(String::as_str).collect(),
        None => select::default_names(&tubes),
    };
    anyhow::ensure!(
        names.len() >= 2,
        "--backends needs at least two backends to compare"
    );
    let backends = select::backends(&tubes, &names)?;
    let refs: Vec<&dyn RayBackend> = backends.iter().map(|b| b.as_ref()).collect();

    let progress = if global.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(refs.len() as u64).with_style(
            ProgressStyle::with_template("{msg:>16} {bar:30} {pos}/{len} backends {elapsed}")
                .expect("valid template"),
        )
    };
    progress.set_message(format!("{} rays", args.rays));
    let report = crosscheck::cross_check(&tubes, &refs, args.rays, args.seed, |name| {
        progress.set_message(name.to_owned());
        progress.inc(1);
    });
    progress.finish_and_clear();

    // Which kernels Embree picked (they decide how often its intersectors repeat or miss a
    // hit, which the backends must absorb), so a run on another CPU can be compared.
    let embree = Device::new().context("creating an Embree device")?;
    if args.json {
        let mut json = serde_json::to_value(&report).context("writing JSON")?;
        json["embree"] = serde_json::json!({
            "version": embree.version(),
            "isa": embree.isa().to_string(),
            "config": embree.config(),
        });
        println!("{json}");
    } else {
        println!(
            "{}, {} kernels (configuration {:?}, from {})",
            embree.version(),
            embree.isa(),
            embree.config(),
            weavelight::rays::embree::device::CONFIG_ENV
        );
        print_table(&scene, &report);
    }
    let failed: Vec<String> = report
        .failures()
        .map(|p| format!("{} vs {}", p.a, p.b))
        .collect();
    anyhow::ensure!(
        failed.is_empty(),
        "outside tolerance: {}",
        failed.join(", ")
    );
    Ok(())
}

/// The scene to check and a name for it.
fn load_scene(weave: Option<&std::path::Path>) -> anyhow::Result<(String, Vec<YarnTube>)> {
    match weave {
        Some(path) => {
            let name = path.to_string_lossy();
            let fabric = super::load_fabric(&name, false)?;
            let geometry =
                geometry::FabricGeometry::build(&fabric, &geometry::GeometryOptions::default())
                    .with_context(|| format!("building the yarn geometry of {name}"))?;
            let tubes = geometry.tubes().to_vec();
            let segments: usize = tubes.iter().map(|t| t.axis.len() - 1).sum();
            Ok((
                format!(
                    "{name}: {} ({} yarns, {segments} axis segments)",
                    fabric.name,
                    tubes.len()
                ),
                tubes,
            ))
        }
        None => {
            let spec = PatchSpec::default();
            let tubes = geometry::patch::plain_weave(&spec);
            Ok((
                format!(
                    "built-in plain weave {}×{}, pitch {} mm, radius {} mm",
                    spec.warp, spec.weft, spec.pitch, spec.radius
                ),
                tubes,
            ))
        }
    }
}

fn print_table(scene: &str, report: &Report) {
    println!("{scene}; {} rays, seed {}", report.rays, report.seed);
    println!();
    println!(
        "{:<16} {:>12} {:>12} {:>12}",
        "backend", "closest/s", "occluded/s", "atten/s"
    );
    for b in &report.backends {
        println!(
            "{:<16} {:>12.0} {:>12.0} {:>12.0}",
            b.name, b.closest_rays_per_s, b.occluded_rays_per_s, b.attenuation_rays_per_s
        );
    }
    println!();
    println!(
        "{:<16} {:<16} {:>10} {:>10} {:>10} {:>10} {:>10}  verdict",
        "a", "b", "hit agree", "max|Δt|", "mean|Δt|", "max|ΔL|", "mean|ΔL|"
    );
    for p in &report.pairs {
        let t = &p.tolerance;
        let verdict = match p.verdict {
            Verdict::Ok => "ok",
            Verdict::OutsideTolerance => "OUTSIDE TOLERANCE",
            Verdict::Reported => "reported",
        };
        println!(
            "{:<16} {:<16} {:>10.6} {:>10.2e} {:>10.2e} {:>10.2e} {:>10.2e}  {verdict}",
            p.a,
            p.b,
            p.hit_agreement,
            p.max_abs_dt_mm,
            p.mean_abs_dt_mm,
            p.max_abs_dl_mm,
            p.mean_abs_dl_mm
        );
        let d = &p.hit_disagreements;
        if d.outside + d.surface + d.inside > 0 {
            println!(
                "{:<33} hit/miss disagreements: {} outside, {} surface, {} inside rays",
                "", d.outside, d.surface, d.inside
            );
        }
        if p.own_yarn_hits_excluded > 0 {
            println!(
                "{:<33} {} shadow rays with an own-yarn hit nearer than {:.2e} mm not compared",
                "",
                p.own_yarn_hits_excluded,
                t.own_yarn_hits_below_mm.unwrap_or(0.0)
            );
        }
        if t.is_judged() {
            let fmt = |v: Option<f64>| v.map_or("-".to_owned(), |x| format!("{x:.2e}"));
            println!(
                "{:<33} tolerance: agree ≥ {}, |Δt| ≤ {}, |ΔL| ≤ {}, mean |ΔL| ≤ {}",
                "",
                t.min_hit_agreement
                    .map_or("-".to_owned(), |x| format!("{x:.6}")),
                fmt(t.max_abs_dt_mm),
                fmt(t.max_abs_dl_mm),
                fmt(t.max_mean_abs_dl_mm),
            );
        }
        println!("{:<33} basis: {}", "", t.basis);
    }
    println!();
    println!("lengths in mm; Δt over rays both backends hit, ΔL over all rays");
}
