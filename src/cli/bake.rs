//! `weavelight bake`: a fabric's shadow masks, L2 and L3 under its sun positions, to one file.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use serde_json::json;
use std::path::PathBuf;
use std::time::Instant;
use weavelight::bake::{self, BakeParams, Stage, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::{CivilDate, DEFAULT_YEAR, LocalTime, SunParams};

/// Defaults: the paper's two times (12:00 and 17:00) on 21 June 2026 in Moscow (UTC+3).
#[derive(Args, Debug)]
pub struct BakeArgs {
    /// Weave file (`.toml` or `.wif`).
    pub weave: PathBuf,
    /// Output bake file (safetensors).
    #[arg(long, short)]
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
    /// Shadow-mask grid cell size, mm.
    #[arg(long, value_name = "MM", default_value_t = BakeParams::default().uv_spacing_mm)]
    pub uv_spacing: f64,
    /// Photons per incident direction of each material's BSSRDF F.
    #[arg(long, default_value_t = bake::DEFAULT_BAKE_PHOTONS)]
    pub photons: u64,
    /// Hemisphere rays per L2-grid cell for L3 (0: no L3).
    #[arg(long, default_value_t = InterreflectionParams::default().rays_per_cell)]
    pub l3_rays: u32,
    /// Seed of L3's random streams (the bake is identical for any --threads).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Directory caching each material's F between runs.
    #[arg(long, value_name = "DIR", default_value = ".weavelight-cache")]
    pub cache_dir: PathBuf,
    /// Print one JSON object instead of a summary.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: BakeArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let date = args.date.unwrap_or(CivilDate {
        year: DEFAULT_YEAR,
        month: 6,
        day: 21,
    });
    anyhow::ensure!(!args.times.is_empty(), "--times needs at least one time");
    let suns = args
        .times
        .iter()
        .map(|label| {
            let time: LocalTime = label
                .trim()
                .parse()
                .with_context(|| format!("--times {label}"))?;
            Ok((
                label.trim().to_owned(),
                SunParams {
                    date,
                    time,
                    utc_offset_h: args.place.utc_offset,
                    latitude_deg: args.place.lat,
                    longitude_deg: args.place.lon,
                    ..SunParams::default()
                },
            ))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let suns = bake::sun_positions(&suns)?;
    let params = BakeParams {
        uv_spacing_mm: args.uv_spacing,
        photons_per_direction: args.photons,
        interreflection: InterreflectionParams {
            rays_per_cell: args.l3_rays,
            seed: args.seed,
        },
        backend: args
            .backend
            .clone()
            .unwrap_or_else(|| bake::default_backend().to_owned()),
        incident_cells: None,
    };

    let bar = if global.quiet || args.json {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(suns.len() as u64).with_style(
            ProgressStyle::with_template(
                "{msg:>12} [{bar:30}] {pos}/{len} sun positions, {elapsed}",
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
    let baked = bake::bake(
        &args.weave,
        &suns,
        &params,
        Some(&args.cache_dir),
        &progress,
    )
    .with_context(|| format!("baking {}", args.weave.display()))?;
    let bytes = store::save(&args.out, &baked.bake)?;
    let seconds = start.elapsed().as_secs_f64();
    bar.finish_and_clear();
    let per_minute = suns.len() as f64 / seconds * 60.0;
    if args.json {
        let report = json!({
            "weave": args.weave,
            "out": args.out,
            "fingerprint": baked.bake.fingerprint,
            "backend": params.backend,
            "times": suns.iter().map(|s| json!({
                "label": s.label,
                "elevation_deg": s.sun.apparent_elevation_deg,
                "azimuth_deg": s.sun.azimuth_deg,
            })).collect::<Vec<_>>(),
            "yarns": baked.bake.times[0].lighting.yarns.len(),
            "bssrdf": baked.bssrdf.iter().map(|(m, cached, a)| json!({"material": m, "cached": cached, "exit_anisotropy": a})).collect::<Vec<_>>(),
            "bytes": bytes,
            "seconds": seconds,
            "fabric_sun_positions_per_minute": per_minute,
            "params": params,
        });
        println!("{report}");
    } else if !global.quiet {
        for (m, cached, a) in &baked.bssrdf {
            let source = if *cached { "from the cache" } else { "baked" };
            println!("F of {m}: {source}, exit anisotropy {a:.3}");
        }
        for s in &suns {
            println!(
                "{}: sun at elevation {:.2}°, azimuth {:.2}°",
                s.label, s.sun.apparent_elevation_deg, s.sun.azimuth_deg
            );
        }
        println!(
            "wrote {} ({:.2} MB) in {seconds:.2} s: {per_minute:.1} fabric × sun positions per minute",
            args.out.display(),
            bytes as f64 / 1e6
        );
    }
    Ok(())
}
