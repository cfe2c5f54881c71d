//! `weavelight weave …`: commands on weave files (`info` for now).

use super::GlobalArgs;
use clap::{Args, Subcommand};
use serde::Serialize;
use std::path::PathBuf;
use weavelight::weave::{self, YarnSet};

#[derive(Args, Debug)]
pub struct WeaveArgs {
    #[command(subcommand)]
    pub command: WeaveCommand,
}

#[derive(Subcommand, Debug)]
pub enum WeaveCommand {
    /// Yarn counts, repeat, bounding box and warnings of a weave file (.toml or .wif).
    Info(InfoArgs),
}

#[derive(Args, Debug)]
pub struct InfoArgs {
    /// Weave file: a TOML weave description or a WIF draft.
    pub file: PathBuf,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: WeaveArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    match args.command {
        WeaveCommand::Info(info) => run_info(info, global),
    }
}

/// What `weave info --json` prints.
#[derive(Serialize)]
struct Info {
    name: String,
    yarns: usize,
    warp: usize,
    weft: usize,
    /// `[ends, picks]` of one repeat of the weave, `null` for explicit yarns.
    repeat: Option<[usize; 2]>,
    materials: Vec<String>,
    bbox_mm: Option<[[f64; 3]; 2]>,
    warnings: Vec<String>,
}

fn run_info(args: InfoArgs, _global: &GlobalArgs) -> anyhow::Result<()> {
    // The error already names the file, line and field: no extra context.
    let loaded = weave::load_with_warnings(&args.file)?;
    let fabric = &loaded.fabric;
    let info = Info {
        name: fabric.name.clone(),
        yarns: fabric.yarns.len(),
        warp: fabric.count(YarnSet::Warp),
        weft: fabric.count(YarnSet::Weft),
        repeat: fabric.repeat.map(|(e, p)| [e, p]),
        materials: fabric.materials.iter().map(|m| m.name.clone()).collect(),
        bbox_mm: fabric
            .bounds_mm()
            .map(|[lo, hi]| [lo.to_array(), hi.to_array()]),
        warnings: loaded.warnings.clone(),
    };
    if args.json {
        println!("{}", serde_json::to_string(&info)?);
        return Ok(());
    }
    println!("{}  ({})", info.name, args.file.display());
    println!(
        "yarns     {} ({} warp, {} weft)",
        info.yarns, info.warp, info.weft
    );
    match info.repeat {
        Some([ends, picks]) => println!("repeat    {ends} ends × {picks} picks"),
        None => println!("repeat    none (explicit yarns)"),
    }
    println!("materials {}", info.materials.join(", "));
    if let Some([lo, hi]) = info.bbox_mm {
        println!(
            "bbox      [{:.3}, {:.3}, {:.3}] – [{:.3}, {:.3}, {:.3}] mm (control points ± radius)",
            lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]
        );
    }
    if info.warnings.is_empty() {
        println!("warnings  none");
    } else {
        println!("warnings  {}", info.warnings.len());
        for w in &info.warnings {
            println!("  - {w}");
        }
    }
    Ok(())
}
