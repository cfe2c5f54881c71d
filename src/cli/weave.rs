//! `weavelight weave …`: commands on weave files (`info` for now).

use super::GlobalArgs;
use clap::{Args, Subcommand};
use serde::Serialize;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::weave::YarnSet;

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
    /// Weave file: a TOML weave description or a WIF draft, or `builtin:patch` for the
    /// built-in 20 × 20 plain weave.
    #[arg(value_name = "FILE")]
    pub file: String,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: WeaveArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    match args.command {
        WeaveCommand::Info(info) => run_info(info, global),
    }
}

/// The fabric's distinct sections, in order of first use, with their yarn counts per set.
fn section_counts(fabric: &weavelight::weave::Fabric) -> Vec<SectionCount> {
    let mut out: Vec<SectionCount> = Vec::new();
    for y in &fabric.yarns {
        let k = match out.iter().position(|s| s.section.key() == y.section.key()) {
            Some(k) => k,
            None => {
                out.push(SectionCount {
                    section: y.section,
                    warp: 0,
                    weft: 0,
                });
                out.len() - 1
            }
        };
        match y.set {
            YarnSet::Warp => out[k].warp += 1,
            YarnSet::Weft => out[k].weft += 1,
        }
    }
    out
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
    /// Each distinct cross-section with the yarns of each set that have it.
    sections: Vec<SectionCount>,
    /// The geometric cover factor from the yarns' widths and positions.
    cover: Option<weavelight::weave::CoverFactor>,
    bbox_mm: Option<[[f64; 3]; 2]>,
    warnings: Vec<String>,
}

/// One distinct cross-section of a fabric and how many yarns of each set have it.
#[derive(Serialize)]
struct SectionCount {
    #[serde(flatten)]
    section: weavelight::weave::Section,
    warp: usize,
    weft: usize,
}

fn run_info(args: InfoArgs, _global: &GlobalArgs) -> anyhow::Result<()> {
    // The error already names the file, line and field: no extra context.
    let loaded = super::load_fabric_with_warnings(&args.file)?;
    let fabric = &loaded.fabric;
    // The box and the interpenetrations come from the tubes every later stage uses, not from
    // the control points: the spline between them can bulge past them.
    let geometry = FabricGeometry::build(fabric, &GeometryOptions::default())
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.file))?;
    let (lo, hi) = geometry.bounds();
    let mut warnings = loaded.warnings.clone();
    warnings.extend(super::geometry_warnings(
        &geometry,
        &geometry.interpenetrations(),
    ));
    let info = Info {
        name: fabric.name.clone(),
        yarns: fabric.yarns.len(),
        warp: fabric.count(YarnSet::Warp),
        weft: fabric.count(YarnSet::Weft),
        repeat: fabric.repeat.map(|(e, p)| [e, p]),
        materials: fabric.materials.iter().map(|m| m.name.clone()).collect(),
        sections: section_counts(fabric),
        cover: fabric.cover_factor(),
        bbox_mm: Some([lo.as_dvec3().to_array(), hi.as_dvec3().to_array()]),
        warnings,
    };
    if args.json {
        println!("{}", serde_json::to_string(&info)?);
        return Ok(());
    }
    println!("{}  ({})", info.name, args.file);
    println!(
        "yarns     {} ({} warp, {} weft)",
        info.yarns, info.warp, info.weft
    );
    match info.repeat {
        Some([ends, picks]) => println!("repeat    {ends} ends × {picks} picks"),
        None => println!("repeat    none (explicit yarns)"),
    }
    println!("materials {}", info.materials.join(", "));
    for (k, s) in info.sections.iter().enumerate() {
        println!(
            "{} {} ({} warp, {} weft)",
            if k == 0 { "sections " } else { "          " },
            s.section,
            s.warp,
            s.weft
        );
    }
    if let Some(c) = info.cover {
        println!(
            "cover     {:.3} (warp {:.3}, weft {:.3}; from the widths and spacings)",
            c.total, c.warp, c.weft
        );
    }
    if let Some([lo, hi]) = info.bbox_mm {
        println!(
            "bbox      [{:.3}, {:.3}, {:.3}] – [{:.3}, {:.3}, {:.3}] mm (tubes)",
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
