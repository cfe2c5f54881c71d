//! `weavelight bake-bssrdf`: the grid function F of a yarn, baked by a photon walk and written
//! to a safetensors file.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use weavelight::optics::grid::DEFAULT_PHOTONS_PER_DIRECTION;
use weavelight::optics::store::{self, StoreError};
use weavelight::optics::{BssrdfGrid, BssrdfParams, GridSpec, Medium};
use weavelight::tensor_file::TensorFileError;
use weavelight::timing::seconds_since;
use weavelight::weave::Section;

#[derive(Args, Debug)]
pub struct BakeBssrdfArgs {
    /// Output file (safetensors).
    #[arg(long, short, default_value = "bssrdf.safetensors")]
    pub output: PathBuf,
    /// Single-scattering albedo, the same in every channel [default: the paper yarn's RGB].
    #[arg(
        long,
        value_name = "A",
        conflicts_with = "albedo_rgb",
        allow_negative_numbers = true
    )]
    pub albedo: Option<f64>,
    /// Single-scattering albedo per channel [default: 0.95,0.4,0.3].
    #[arg(long, value_name = "R,G,B", value_parser = super::walk::parse_triple)]
    pub albedo_rgb: Option<[f64; 3]>,
    /// Henyey–Greenstein asymmetry g (0: isotropic, the paper's choice).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub g: f64,
    /// Extinction coefficient τ, 1/mm.
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true)]
    pub tau: f64,
    /// Yarn radius, mm (a round yarn).
    #[arg(
        long,
        default_value_t = 0.2,
        allow_negative_numbers = true,
        conflicts_with = "section"
    )]
    pub radius: f64,
    /// A flattened yarn's cross-section instead of a circle, `--width` across and `--height`
    /// high (F then has an entry axis: where light enters around the section).
    #[arg(long, value_enum, requires_all = ["width", "height"])]
    pub section: Option<FlatSection>,
    /// Full width of a flattened section, mm.
    #[arg(long, requires = "section", allow_negative_numbers = true)]
    pub width: Option<f64>,
    /// Full height of a flattened section, mm.
    #[arg(long, requires = "section", allow_negative_numbers = true)]
    pub height: Option<f64>,
    /// Refractive index of the yarn (default: index-matched, as in the paper).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub n: Option<f64>,
    /// Photons per incident direction cell.
    #[arg(long, default_value_t = DEFAULT_PHOTONS_PER_DIRECTION)]
    pub photons: u64,
    /// Seed of the random streams (F is identical for any --threads).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Incident polar cells θ_l over [0°, 90°].
    #[arg(long, default_value_t = GridSpec::default().theta_l)]
    pub theta_l: usize,
    /// Incident azimuth cells φ_l over [0°, 360°).
    #[arg(long, default_value_t = GridSpec::default().phi_l)]
    pub phi_l: usize,
    /// Exit polar cells θ_v.
    #[arg(long, default_value_t = GridSpec::default().theta_v)]
    pub theta_v: usize,
    /// Exit azimuth cells φ_v.
    #[arg(long, default_value_t = GridSpec::default().phi_v)]
    pub phi_v: usize,
    /// Exit position cells around the circumference (even).
    #[arg(long, default_value_t = GridSpec::default().du)]
    pub du: usize,
    /// Exit position cells along the axis.
    #[arg(long, default_value_t = GridSpec::default().dv)]
    pub dv: usize,
    /// Fraction of the exiting energy allowed beyond the Δv range, which is chosen from it.
    #[arg(long, default_value_t = GridSpec::default().dv_energy_tail)]
    pub dv_tail: f64,
    /// Bake even if the output already holds F for exactly these parameters.
    #[arg(long)]
    pub force: bool,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

/// The flattened sections F can be baked for.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum FlatSection {
    /// An ellipse.
    Ellipse,
    /// Two circular arcs meeting at the ends of the width (lenticular).
    Lens,
}

impl BakeBssrdfArgs {
    fn params(&self) -> anyhow::Result<BssrdfParams> {
        let paper = BssrdfParams::paper_yarn();
        let albedo = match (self.albedo, self.albedo_rgb) {
            (Some(a), _) => [a; 3],
            (None, Some(rgb)) => rgb,
            (None, None) => paper.medium.albedo(),
        };
        let params = BssrdfParams {
            medium: Medium::new(self.tau, albedo, self.g, self.n).context("medium")?,
            radius_mm: self.radius,
            section: None,
            grid: GridSpec {
                theta_l: self.theta_l,
                phi_l: self.phi_l,
                theta_v: self.theta_v,
                phi_v: self.phi_v,
                du: self.du,
                dv: self.dv,
                dv_energy_tail: self.dv_tail,
            },
            photons_per_direction: self.photons,
            seed: self.seed,
            multiple_only: false,
        };
        let params = match (self.section, self.width, self.height) {
            (Some(shape), Some(width_mm), Some(height_mm)) => {
                let section = match shape {
                    FlatSection::Ellipse => Section::Ellipse {
                        width_mm,
                        height_mm,
                    },
                    FlatSection::Lens => Section::Lens {
                        width_mm,
                        height_mm,
                    },
                };
                section.validate().context("--section")?;
                params.with_section(section)
            }
            _ => params,
        };
        params.validate()?;
        Ok(params)
    }
}

pub fn run(args: BakeBssrdfArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let params = args.params()?;
    if args.output.exists() && !args.force && reuse(&args, &params, global.quiet) {
        return Ok(());
    }
    let g = params.grid;
    let bar = if global.quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new((params.entry_cells() * g.theta_l * g.phi_l) as u64).with_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} incident directions, {eta} left")
                .expect("valid template"),
        )
    };
    let start = Instant::now();
    let (grid, stats) = BssrdfGrid::bake(&params, || bar.inc(1))?;
    let bake_seconds = seconds_since(start);
    bar.finish_and_clear();
    store::save(&args.output, &grid)?;
    let bytes = std::fs::metadata(&args.output)
        .map(|m| m.len())
        .unwrap_or(0);
    let worst = worst_energy_error(&grid);
    let events_per_second = stats.simulated_events as f64 / bake_seconds;
    if args.json {
        println!(
            "{}",
            json!({
                "output": args.output,
                "reused": false,
                "seconds": bake_seconds,
                "photons": stats.photons,
                "simulated_scattering_events": stats.simulated_events,
                "scattering_events_per_second": events_per_second,
                "dv_max_mm": grid.dv_max_mm,
                "bytes": bytes,
                "max_energy_error": worst,
            })
        );
    } else if !global.quiet {
        println!(
            "{}: F {:?} ({:.1} MB), Δv within ±{:.3} mm; {} photons in {bake_seconds:.2} s \
             ({:.1} M scattering events/s); energy balance within {worst:.1e}",
            args.output.display(),
            grid.dims(),
            bytes as f64 / 1e6,
            grid.dv_max_mm,
            stats.photons,
            events_per_second / 1e6,
        );
    }
    Ok(())
}

/// Whether the existing output already holds F for `params` (said so, and nothing to do); a
/// file made otherwise or damaged is never reused: why is said, and it is baked over.
fn reuse(args: &BakeBssrdfArgs, params: &BssrdfParams, quiet: bool) -> bool {
    let note = |msg: String| {
        if !quiet && !args.json {
            eprintln!("{msg}");
        }
    };
    match store::load_expecting(&args.output, params) {
        Ok(_) => {
            if args.json {
                println!("{}", json!({ "output": args.output, "reused": true }));
            } else {
                note(format!(
                    "{}: already F for these parameters (--force to bake anew)",
                    args.output.display()
                ));
            }
            true
        }
        Err(
            e @ (StoreError::ParamsMismatch { .. }
            | StoreError::File(TensorFileError::Checksum { .. })),
        ) => {
            note(format!("{e}; baking anew"));
            false
        }
        Err(e) => {
            note(format!("not reusing it: {e}; baking anew"));
            false
        }
    }
}

/// The worst energy balance over the entry and incident cells and the channels: F's integral
/// plus what left beyond the support or unscattered, was reflected at entry or absorbed, must
/// be 1.
fn worst_energy_error(grid: &BssrdfGrid) -> f64 {
    let g = grid.params.grid;
    let mut worst = 0.0f64;
    for e in 0..grid.entry_cells() {
        for it in 0..g.theta_l {
            for ip in 0..g.phi_l {
                for total in grid.energy_at(e, it, ip) {
                    worst = worst.max((total - 1.0).abs());
                }
            }
        }
    }
    worst
}
