//! `weavelight export`: a fabric's yarn tubes as a PLY or OBJ mesh for Blender and other
//! renderers, or the whole scene (media, sun, camera) as a Mitsuba 3 scene directory.

use super::GlobalArgs;
use anyhow::Context;
use clap::{Args, ValueEnum};
use serde::Serialize;
use std::path::{Path, PathBuf};
use weavelight::geometry::export::{self, MeshFormat};
use weavelight::geometry::interpenetration::Interpenetration;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{CivilDate, LocalTime, Sun};
use weavelight::render::camera::{View, Viewpoint};
use weavelight::render::mitsuba;
use weavelight::weave::Fabric;

#[derive(Args, Debug)]
pub struct ExportArgs {
    /// Weave to export: a weave file, or `builtin:patch` for the built-in 20 × 20 plain weave.
    #[arg(value_name = "FILE")]
    pub file: String,
    /// Format (default: from the extension of --out; `mitsuba` must be named).
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Output mesh file, or directory for `mitsuba` (its `scene.xml` and `meshes/` are written
    /// there, beside whatever else it holds). Every file is written atomically: a temporary
    /// renamed over it when complete.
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
    /// Mitsuba: local date, YYYY-MM-DD [default: 2026-06-21].
    #[arg(long, value_name = "YYYY-MM-DD")]
    pub date: Option<CivilDate>,
    /// Mitsuba: local wall-clock time of the sun, HH:MM or HH:MM:SS.
    #[arg(long, value_name = "HH:MM[:SS]", default_value = "12:00")]
    pub time: LocalTime,
    #[command(flatten)]
    pub place: super::PlaceArgs,
    /// Mitsuba: viewpoint, `top` (straight down) or `oblique` (45° from the south), framed as
    /// `render` frames it.
    #[arg(long, value_enum, default_value = "oblique")]
    pub view: super::render_common::ViewArg,
    /// Mitsuba: a camera placed by hand instead of --view, as `render --camera` takes it
    /// (`EYE:TARGET[:FOV]` in mm and degrees, or a TOML camera file).
    #[arg(long, value_name = "EYE:TARGET[:FOV]|FILE", value_parser = super::render_common::parse_camera, conflicts_with = "view")]
    pub camera: Option<weavelight::render::camera::LookAt>,
    /// Mitsuba: parallel projection instead of the 30° pinhole.
    #[arg(long)]
    pub orthographic: bool,
    /// Mitsuba: width the orthographic image spans, mm (as `render --ortho-width`).
    #[arg(long, value_name = "MM", requires = "orthographic", value_parser = super::render_common::parse_positive_mm)]
    pub ortho_width: Option<f64>,
    /// Mitsuba: image width in pixels.
    #[arg(long, default_value_t = 512, value_name = "PX")]
    pub width: usize,
    /// Mitsuba: image height in pixels.
    #[arg(long, default_value_t = 512, value_name = "PX")]
    pub height: usize,
    /// Mitsuba: samples per pixel of the exported sampler.
    #[arg(long, default_value_t = 64, value_name = "N")]
    pub spp: usize,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormatArg {
    /// Stanford PLY: positions, normals, uv (`s t`), yarn number and colour per vertex (mm).
    Ply,
    /// Wavefront OBJ: v/vt/vn, one object per yarn, materials in a .mtl beside it (mm).
    Obj,
    /// Binary glTF 2.0 (.glb): one mesh per yarn, its colour as a material; metres, +y up.
    Gltf,
    /// Mitsuba 3 scene directory: scene.xml (media, sun, camera, volpath) and meshes/*.ply.
    Mitsuba,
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
    interpenetrations: Vec<Interpenetration>,
    warnings: Vec<String>,
}

/// The fabric named on the command line, its tubes as the flags ask, where they pass through
/// each other, and the warnings about them.
fn build(
    args: &ExportArgs,
    global: &GlobalArgs,
) -> anyhow::Result<(Fabric, FabricGeometry, Vec<Interpenetration>, Vec<String>)> {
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
    Ok((fabric, geometry, interpenetrations, warnings))
}

/// Writes the fabric's tubes as the mesh file `--out`, or hands `--format mitsuba` to
/// [`run_mitsuba`].
pub fn run(args: ExportArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let format = match (args.format, extension_format(&args.out)) {
        (Some(f), _) | (None, Some(f)) => f,
        (None, None) => anyhow::bail!(
            "cannot tell the format from {}: pass --format ply, obj, gltf or mitsuba",
            args.out.display()
        ),
    };
    anyhow::ensure!(
        !(args.ascii && matches!(format, FormatArg::Obj | FormatArg::Gltf)),
        "--ascii applies to PLY only (OBJ is always text, glTF binary)"
    );
    let mesh_format = match format {
        FormatArg::Ply if args.ascii => MeshFormat::PlyAscii,
        FormatArg::Ply => MeshFormat::PlyBinary,
        FormatArg::Obj => MeshFormat::Obj,
        FormatArg::Gltf => MeshFormat::Glb,
        FormatArg::Mitsuba => {
            anyhow::ensure!(
                !args.ascii,
                "--ascii applies to PLY only (Mitsuba meshes are binary PLY)"
            );
            return run_mitsuba(args, global);
        }
    };
    let (fabric, geometry, interpenetrations, warnings) = build(&args, global)?;
    let units = match mesh_format {
        MeshFormat::Glb => "lengths in m (+y up), v = arc length in mm",
        _ => "lengths in mm, v = arc length in mm",
    };
    let comment = format!(
        "weavelight {} export of {} ({}), {units}",
        env!("CARGO_PKG_VERSION"),
        args.file,
        fabric.name
    );
    let summary = export::export(
        &geometry,
        &fabric.materials,
        &args.out,
        mesh_format,
        &comment,
    )?;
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
        "glb" => Some(FormatArg::Gltf),
        _ => None,
    }
}

#[derive(Serialize)]
struct MitsubaReport<'a> {
    file: &'a str,
    out: &'a Path,
    format: &'static str,
    #[serde(flatten)]
    summary: mitsuba::MitsubaSummary,
    sun: Sun,
    interpenetrations: Vec<Interpenetration>,
    warnings: Vec<String>,
}

/// `--format mitsuba`: the scene directory.
fn run_mitsuba(args: ExportArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let (fabric, geometry, interpenetrations, warnings) = build(&args, global)?;
    let params = args.place.sun_params(args.date, args.time);
    let sun = Sun::compute(&params).context("cannot place the sun")?;
    let (lo, hi) = geometry.bounds();
    let viewpoint = match args.camera {
        Some(look_at) => Viewpoint::LookAt(look_at),
        None => Viewpoint::Preset(View::from(args.view)),
    };
    let camera = viewpoint.camera(
        (lo.as_dvec3(), hi.as_dvec3()),
        args.orthographic,
        args.ortho_width,
        args.width,
        args.height,
    )?;
    let comment = format!(
        "weavelight {} Mitsuba 3 export of {} ({}), {} {} at {:.4} N {:.4} E (UTC{:+})",
        env!("CARGO_PKG_VERSION"),
        args.file,
        fabric.name,
        params.date,
        params.time,
        params.latitude_deg,
        params.longitude_deg,
        params.utc_offset_h
    );
    let summary = mitsuba::write_scene(
        &args.out, &fabric, &geometry, &sun, &camera, args.spp, &comment,
    )?;
    if args.json {
        let report = MitsubaReport {
            file: &args.file,
            out: &args.out,
            format: "mitsuba",
            summary,
            sun,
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
            "wrote {}: {} yarns ({} PLY files), {} vertices, {} triangles",
            summary.scene.display(),
            summary.yarns,
            summary.meshes.len(),
            summary.vertices,
            summary.triangles
        );
    }
    Ok(())
}
