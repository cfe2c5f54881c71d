//! `weavelight export`: a fabric's yarn tubes as a PLY or OBJ mesh for Blender and other
//! renderers.

use super::GlobalArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};
use weavelight::geometry::export::{self, MeshFormat};
use weavelight::geometry::{FabricGeometry, GeometryOptions};

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Weave to export: a weave file, or `builtin:patch` for the built-in 20 × 20 plain weave.
    #[arg(value_name = "FILE")]
    pub file: String,
    /// Mesh format (default: from the extension of --out).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Output mesh file; written atomically (a temporary file renamed over it when complete).
    #[arg(long, value_name = "PATH")]
    pub out: PathBuf,
    /// Write ASCII PLY instead of binary little-endian (PLY only).
    #[arg(long)]
    pub ascii: bool,
    /// Sides of each tube's polygonal cross-section.
    #[arg(long, default_value_t = GeometryOptions::default().sides, value_name = "N")]
    pub sides: usize,
    /// Largest distance between the spline axis and its sampled polyline, mm.
    #[arg(long, default_value_t = GeometryOptions::default().chord_tolerance_mm, value_name = "MM")]
    pub chord_tolerance_mm: f64,
    /// Longest axis segment, mm.
    #[arg(long, default_value_t = GeometryOptions::default().max_segment_mm, value_name = "MM")]
    pub max_segment_mm: f64,
    /// Print one JSON object (what was written, interpenetrations) instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Stanford PLY: positions, normals, uv (`s t`) and yarn number per vertex.
    Ply,
    /// Wavefront OBJ: v/vt/vn, one object per yarn.
    Obj,
}

#[derive(Serialize)]
struct Report<'a> {
    file: &'a str,
    out: &'a Path,
    format: MeshFormat,
    yarns: usize,
    vertices: usize,
    triangles: usize,
    bytes: u64,
    interpenetrations: Vec<weavelight::geometry::interpenetration::Interpenetration>,
    warnings: Vec<String>,
}

/// Loads the fabric named on the command line. For now only the built-in patch; the weave
/// loader (`weave::load`) is wired in here at merge time.
pub fn run(args: ExportArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let format = match (args.format, extension_format(&args.out)) {
        (Some(f), _) | (None, Some(f)) => f,
        (None, None) => anyhow::bail!(
            "cannot tell the format from {}: pass --format ply or --format obj",
            args.out.display()
        ),
    };
    anyhow::ensure!(
        !(args.ascii && format == FormatArg::Obj),
        "--ascii applies to PLY only (OBJ is always text)"
    );
    let mesh_format = match format {
        FormatArg::Ply if args.ascii => MeshFormat::PlyAscii,
        FormatArg::Ply => MeshFormat::PlyBinary,
        FormatArg::Obj => MeshFormat::Obj,
    };
    let fabric = super::load_fabric(&args.file, global.quiet)?;
    let options = GeometryOptions {
        sides: args.sides,
        chord_tolerance_mm: args.chord_tolerance_mm,
        max_segment_mm: args.max_segment_mm,
        ..GeometryOptions::default()
    };
    let geometry = FabricGeometry::build(&fabric, &options)
        .with_context(|| format!("building the yarn geometry of {}", args.file))?;
    let interpenetrations = geometry.interpenetrations();
    let warnings = super::geometry_warnings(&geometry, &interpenetrations);
    let comment = format!(
        "weavelight {} export of {} ({}), lengths in mm, v = arc length in mm",
        env!("CARGO_PKG_VERSION"),
        args.file,
        fabric.name
    );
    let summary = export::export(&geometry, &args.out, mesh_format, &comment)?;
    if args.json {
        let report = Report {
            file: &args.file,
            out: &args.out,
            format: mesh_format,
            yarns: summary.yarns,
            vertices: summary.vertices,
            triangles: summary.triangles,
            bytes: summary.bytes,
            interpenetrations,
            warnings,
        };
        println!("{}", serde_json::to_string(&report)?);
        return Ok(());
    }
    for w in &warnings {
        eprintln!("warning: {w}");
    }
    if !global.quiet {
        println!(
            "wrote {}: {} yarns, {} vertices, {} triangles, {} bytes",
            args.out.display(),
            summary.yarns,
            summary.vertices,
            summary.triangles,
            summary.bytes
        );
    }
    Ok(())
}

fn extension_format(path: &Path) -> Option<FormatArg> {
    match path.extension()?.to_str()?.to_ascii_lowercase().as_str() {
        "ply" => Some(FormatArg::Ply),
        "obj" => Some(FormatArg::Obj),
        _ => None,
    }
}
