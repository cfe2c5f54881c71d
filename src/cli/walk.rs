//! `weavelight walk`: one photon random walk in a slab or a cylinder, with its totals.

use super::GlobalArgs;
use anyhow::{Context, bail};
use clap::{Args, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::{Value, json};
use std::time::Instant;
use weavelight::optics::walker::{Estimate, WalkSummary};
use weavelight::optics::{Launch, Medium, Shape, Walker};
use weavelight::timing::seconds_since;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Body {
    /// A slab of thickness --thickness, light entering its top face.
    Slab,
    /// An infinite straight cylinder of radius --radius (the paper's yarn).
    Cylinder,
}

#[derive(Args, Debug)]
pub struct WalkArgs {
    /// Body to walk photons in.
    #[arg(value_enum)]
    pub body: Body,
    /// Single-scattering albedo, the same in every channel [default: 0.9].
    #[arg(
        long,
        value_name = "A",
        conflicts_with = "albedo_rgb",
        allow_negative_numbers = true
    )]
    pub albedo: Option<f64>,
    /// Single-scattering albedo per channel; the JSON fields become [r, g, b] arrays.
    #[arg(long, value_name = "R,G,B", value_parser = parse_triple)]
    pub albedo_rgb: Option<[f64; 3]>,
    /// Henyey–Greenstein asymmetry g (0: isotropic, the paper's choice).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub g: f64,
    /// Extinction coefficient τ, 1/mm.
    #[arg(long, default_value_t = 1.0, allow_negative_numbers = true)]
    pub tau: f64,
    /// Cylinder radius, mm [default: 0.2].
    #[arg(
        long,
        value_name = "R",
        conflicts_with = "thickness",
        allow_negative_numbers = true
    )]
    pub radius: Option<f64>,
    /// Slab thickness, mm [default: 2].
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub thickness: Option<f64>,
    /// Refractive index of the medium (default: index-matched, as in the paper).
    #[arg(long, value_name = "N", allow_negative_numbers = true)]
    pub n: Option<f64>,
    /// Incident direction in the entry frame: polar angle from the outward normal and azimuth
    /// from the axis x toward y, degrees [default: 0,0].
    #[arg(long, value_name = "THETA_DEG,PHI_DEG", value_parser = parse_pair, conflicts_with = "lambertian")]
    pub incident: Option<[f64; 2]>,
    /// Cosine-weighted (Lambertian) incidence instead of one direction.
    #[arg(long)]
    pub lambertian: bool,
    /// Photons to walk.
    #[arg(long, default_value_t = 1_000_000)]
    pub photons: u64,
    /// Seed of the random streams (the result is identical for any --threads).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

fn parse_floats<const N: usize>(s: &str) -> Result<[f64; N], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        return Err(format!("expected {N} comma-separated numbers, got `{s}`"));
    }
    let mut out = [0.0; N];
    for (o, p) in out.iter_mut().zip(&parts) {
        *o = p
            .parse()
            .map_err(|e| format!("`{p}` is not a number: {e}"))?;
    }
    Ok(out)
}

pub fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    parse_floats::<3>(s)
}

fn parse_pair(s: &str) -> Result<[f64; 2], String> {
    parse_floats::<2>(s)
}

/// The body, medium and launch of `args`, checked.
fn setup(args: &WalkArgs) -> anyhow::Result<(Shape, Medium, Launch)> {
    let shape = match args.body {
        Body::Slab => {
            if args.radius.is_some() {
                bail!("--radius is for a cylinder; a slab takes --thickness");
            }
            Shape::slab(args.thickness.unwrap_or(2.0))?
        }
        Body::Cylinder => {
            if args.thickness.is_some() {
                bail!("--thickness is for a slab; a cylinder takes --radius");
            }
            Shape::cylinder(args.radius.unwrap_or(0.2))?
        }
    };
    let albedo = args.albedo_rgb.unwrap_or([args.albedo.unwrap_or(0.9); 3]);
    let medium = Medium::new(args.tau, albedo, args.g, args.n).context("medium")?;
    let launch = if args.lambertian {
        Launch::lambertian()
    } else {
        let [theta, phi] = args.incident.unwrap_or([0.0, 0.0]);
        Launch::from_degrees(theta, phi).context("--incident")?
    };
    Ok((shape, medium, launch))
}

pub fn run(args: WalkArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let (shape, medium, launch) = setup(&args)?;
    anyhow::ensure!(
        args.photons >= 2,
        "--photons must be at least 2 (for a standard error)"
    );

    let bar = if global.quiet || args.photons < 4_000_000 {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(args.photons).with_style(
            ProgressStyle::with_template("{bar:40} {human_pos}/{human_len} photons, {eta} left")
                .expect("valid template"),
        )
    };
    let start = Instant::now();
    let walker = Walker::new(shape, medium);
    let s = walker.run_with_progress(launch, args.photons, args.seed, |n| bar.inc(n));
    let seconds = seconds_since(start);
    bar.finish_and_clear();

    let grey = args.albedo_rgb.is_none();
    if args.json {
        println!("{}", json_report(&s, args.seed, seconds, grey));
    } else {
        print_table(&s, args.seed, seconds, grey);
    }
    Ok(())
}

/// The `--json` object of a walk; a grey medium reports numbers, an RGB one `[r, g, b]`.
fn json_report(s: &WalkSummary, seed: u64, seconds: f64, grey: bool) -> Value {
    let value = |x: [f64; 3]| if grey { json!(x[0]) } else { json!(x) };
    json!({
        "reflectance": value(s.reflectance.mean),
        "reflectance_se": value(s.reflectance.se),
        "transmittance": value(s.transmittance.mean),
        "transmittance_se": value(s.transmittance.se),
        "absorbed": value(s.absorbed.mean),
        "absorbed_se": value(s.absorbed.se),
        "mean_path_length_mm": value(s.path_length_mm.mean),
        "mean_path_length_se": value(s.path_length_mm.se),
        "mean_scattering_events": value(s.scattering_events.mean),
        "mean_scattering_events_se": value(s.scattering_events.se),
        "photons": s.photons,
        "seed": seed,
        "simulated_scattering_events": s.simulated_events,
        "seconds": seconds,
    })
}

/// The text table of a walk: one row per estimate, one column per channel (one when grey).
fn print_table(s: &WalkSummary, seed: u64, seconds: f64, grey: bool) {
    let rows: [(&str, &Estimate); 5] = [
        ("reflectance", &s.reflectance),
        ("transmittance", &s.transmittance),
        ("absorbed", &s.absorbed),
        ("mean path length, mm", &s.path_length_mm),
        ("mean scattering events", &s.scattering_events),
    ];
    println!("{} photons, seed {seed}, {seconds:.2} s", s.photons);
    for (name, e) in rows {
        let channels = if grey { 1 } else { 3 };
        let cells: Vec<String> = (0..channels)
            .map(|c| format!("{:.5} ± {:.5}", e.mean[c], e.se[c]))
            .collect();
        println!("{name:>24}  {}", cells.join("   "));
    }
}
