//! The scene as a Mitsuba 3 scene directory, for cross-rendering in a peer renderer:
//! `DIR/scene.xml` (`version="3.0.0"`) and one binary PLY per yarn under `DIR/meshes/`.
//!
//! It lives with the renderer, not with the meshes ([`crate::geometry::export`]), because what
//! it describes is the scene the renderer sees: the yarns' media, the sun and the camera.
//!
//! What the exported scene holds, in Mitsuba's terms (scene unit: 1 unit = 1 mm):
//! - each yarn a `ply` shape with an interior `homogeneous` medium: `sigma_t` = τ (1/mm),
//!   `albedo` the material's RGB single-scattering albedo, `isotropic` phase (`hg` with `g`
//!   when the material has `hg_g ≠ 0`); its boundary a `null` BSDF (index-matched, the paper's
//!   default) or a smooth `dielectric` with `int_ior` when the material has `ior`;
//! - the sun a `directional` emitter travelling along `−Sun::direction()` with
//!   `irradiance` = `Sun::rgb` (linear sRGB, W/m² at normal incidence);
//! - the camera a `perspective` (vertical field of view, `fov_axis="y"`) or `orthographic`
//!   sensor with the renderer's [`Camera`]'s eye, target and up, an `hdrfilm` of its size and
//!   a box reconstruction filter; the `volpath` integrator.
//!
//! **Placement.** The PLY files keep weavelight's coordinates, and the scene moves every shape
//! and the camera by [`placement`] (a translation, which changes no light) so that the fabric's
//! centre is Mitsuba's origin. Mitsuba offsets a ray leaving a surface by a length that grows
//! with the point's coordinates; at the fabric's own place (its centre 11 mm from the origin for
//! the paper's scene) that darkened Mitsuba's image by 0.1–0.3 % against the same scene at the
//! origin, and by 0.04 % more per mm further (`docs/bench/mitsuba.md`).
//!
//! What it does not hold: the paper's `L1`, Phong surface reflection. Mitsuba 3 has no Phong
//! BSDF (its `roughplastic`/`plastic` are microfacet/Fresnel models, not `K_d`, `K_s`, `c`), and
//! a `null` boundary cannot carry one, so the exported scene is the yarns' volume transport
//! only (what our `L2` + `L3` + shadowing approximate), plus refraction where `ior` is set. The
//! sky is not exported either.

use crate::geometry::FabricGeometry;
use crate::geometry::export::{self, NamedMesh};
use crate::light::sun::Sun;
use crate::render::camera::{Camera, Projection};
use crate::weave::Fabric;
use glam::DVec3;
use serde::Serialize;
use std::fmt::Write as _;
use std::io;
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Why a Mitsuba scene could not be written.
#[derive(Debug, Error)]
pub enum MitsubaError {
    /// A file could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What writing it reported.
        source: io::Error,
    },
    /// The sun is below the horizon (apparent elevation held, degrees).
    #[error(
        "the sun is below the horizon (apparent elevation {0:.2}°): nothing to light the scene"
    )]
    SunBelowHorizon(f64),
    /// A sample count (named) is 0.
    #[error("{0} must be at least 1")]
    Samples(&'static str),
    /// The output path (held) exists and is not a directory.
    #[error("{0} exists and is not a directory: the Mitsuba export writes a directory")]
    NotADirectory(PathBuf),
}

/// What [`write_scene`] wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MitsubaSummary {
    /// The scene XML file.
    pub scene: PathBuf,
    /// One mesh file per yarn.
    pub meshes: Vec<PathBuf>,
    /// Yarns written.
    pub yarns: usize,
    /// Vertices written, over all meshes.
    pub vertices: usize,
    /// Triangles written, over all meshes.
    pub triangles: usize,
}

/// Writes the scene directory `dir` for `fabric` (built as `geometry`) under `sun`, seen by
/// `camera`, with `spp` samples per pixel: `dir/meshes/<yarn>.ply`, then `dir/scene.xml`.
/// Each file is written atomically and the scene last, so a `scene.xml` only ever names
/// complete meshes; nothing else in `dir` is touched (a user's notes or renders beside the
/// scene stay, and `dir` may be the current directory).
pub fn write_scene(
    dir: &Path,
    fabric: &Fabric,
    geometry: &FabricGeometry,
    sun: &Sun,
    camera: &Camera,
    spp: usize,
    comment: &str,
) -> Result<MitsubaSummary, MitsubaError> {
    if !sun.above_horizon {
        return Err(MitsubaError::SunBelowHorizon(sun.apparent_elevation_deg));
    }
    if spp == 0 {
        return Err(MitsubaError::Samples("samples per pixel"));
    }
    if dir.exists() && !dir.is_dir() {
        return Err(MitsubaError::NotADirectory(dir.to_path_buf()));
    }
    let io_err = |path: &Path| {
        let path = path.to_path_buf();
        move |source| MitsubaError::Io { path, source }
    };
    std::fs::create_dir_all(dir.join("meshes")).map_err(io_err(dir))?;
    let meshes = export::yarn_meshes(geometry);
    let mut files = Vec::with_capacity(meshes.len());
    for m in &meshes {
        let relative = PathBuf::from("meshes").join(format!("{}.ply", m.name));
        let path = dir.join(&relative);
        crate::io::write_atomically(&path, |out| {
            export::write_ply(out, std::slice::from_ref(m), true, comment, None)
        })
        .map_err(io_err(&path))?;
        files.push(relative);
    }
    let xml = scene_xml(fabric, geometry, &meshes, &files, sun, camera, spp, comment);
    let scene = dir.join("scene.xml");
    crate::io::write_atomically(&scene, |out| io::Write::write_all(out, xml.as_bytes()))
        .map_err(io_err(&scene))?;
    Ok(MitsubaSummary {
        scene: dir.join("scene.xml"),
        meshes: files.iter().map(|f| dir.join(f)).collect(),
        yarns: meshes.len(),
        vertices: meshes.iter().map(|m| m.mesh.positions.len()).sum(),
        triangles: meshes.iter().map(|m| m.mesh.triangles.len()).sum(),
    })
}

/// The translation the scene applies to every shape and the camera: minus the centre of the
/// fabric's bounds, so that Mitsuba's coordinates (and with them its ray offsets) are as small
/// as the fabric allows (module docs).
pub fn placement(geometry: &FabricGeometry) -> DVec3 {
    let (lo, hi) = geometry.bounds();
    -0.5 * (lo.as_dvec3() + hi.as_dvec3())
}

/// `x, y, z` with enough digits to round-trip an f64.
fn vec3(v: DVec3) -> String {
    format!("{:?}, {:?}, {:?}", v.x, v.y, v.z)
}

fn rgb(c: [f64; 3]) -> String {
    format!("{:?}, {:?}, {:?}", c[0], c[1], c[2])
}

/// Characters XML does not allow in attribute values or comments, replaced.
fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace("--", "- -")
}

#[allow(clippy::too_many_arguments)]
fn scene_xml(
    fabric: &Fabric,
    geometry: &FabricGeometry,
    meshes: &[NamedMesh],
    files: &[PathBuf],
    sun: &Sun,
    camera: &Camera,
    spp: usize,
    comment: &str,
) -> String {
    let shift = placement(geometry);
    let mut x = String::new();
    let w = &mut x;
    let _ = writeln!(w, "<?xml version=\"1.0\" encoding=\"utf-8\"?>");
    let _ = writeln!(
        w,
        "<!-- {}\n     Scene unit: 1 unit = 1 mm (sigma_t in 1/mm).\n     Included: every yarn as a PLY tube with an interior homogeneous medium (sigma_t = tau,\n     albedo, isotropic or Henyey-Greenstein phase), an index-matched (null) or dielectric\n     boundary; the sun as a directional emitter (irradiance = linear-sRGB colour, W/m2);\n     the camera; the volpath integrator.\n     Placement: every shape and the camera are translated by {} mm (the PLY files keep\n     weavelight's coordinates), so that the fabric's centre is at the origin, where\n     Mitsuba's ray offsets, which grow with the coordinates, are smallest.\n     Not included: the paper's L1 Phong surface reflection (Mitsuba 3 has no Phong BSDF and a\n     null boundary carries none) and the sky. -->",
        escape(comment),
        vec3(shift)
    );
    let _ = writeln!(w, "<scene version=\"3.0.0\">");
    let _ = writeln!(
        w,
        "  <integrator type=\"volpath\">\n    <integer name=\"max_depth\" value=\"-1\"/>\n  </integrator>"
    );
    // Sensor.
    let eye = camera.eye() + shift;
    let target = eye + camera.forward();
    let (kind, fov, scale) = match camera.projection() {
        Projection::Perspective { vertical_fov_deg } => {
            ("perspective", Some(vertical_fov_deg), None)
        }
        Projection::Orthographic { height_mm } => {
            // Mitsuba's orthographic sensor sees x ∈ [−1, 1] (and y over the aspect) in camera
            // space: scale by half the image width in mm.
            let aspect = camera.width() as f64 / camera.height() as f64;
            ("orthographic", None, Some(0.5 * height_mm * aspect))
        }
    };
    let _ = writeln!(w, "  <sensor type=\"{kind}\">");
    if let Some(fov) = fov {
        let _ = writeln!(
            w,
            "    <float name=\"fov\" value=\"{fov:?}\"/>\n    <string name=\"fov_axis\" value=\"y\"/>"
        );
    }
    let _ = writeln!(w, "    <transform name=\"to_world\">");
    if let Some(s) = scale {
        let _ = writeln!(w, "      <scale x=\"{s:?}\" y=\"{s:?}\" z=\"1\"/>");
    }
    let _ = writeln!(
        w,
        "      <lookat origin=\"{}\" target=\"{}\" up=\"{}\"/>\n    </transform>",
        vec3(eye),
        vec3(target),
        vec3(camera.up())
    );
    let _ = writeln!(
        w,
        "    <sampler type=\"independent\">\n      <integer name=\"sample_count\" value=\"{spp}\"/>\n    </sampler>"
    );
    let _ = writeln!(
        w,
        "    <film type=\"hdrfilm\">\n      <integer name=\"width\" value=\"{}\"/>\n      <integer name=\"height\" value=\"{}\"/>\n      <string name=\"pixel_format\" value=\"rgb\"/>\n      <rfilter type=\"box\"/>\n    </film>\n  </sensor>",
        camera.width(),
        camera.height()
    );
    // Sun.
    let _ = writeln!(
        w,
        "  <!-- sun: azimuth {:.3} deg, apparent elevation {:.3} deg -->\n  <emitter type=\"directional\">\n    <vector name=\"direction\" value=\"{}\"/>\n    <rgb name=\"irradiance\" value=\"{}\"/>\n  </emitter>",
        sun.azimuth_deg,
        sun.apparent_elevation_deg,
        vec3(-sun.direction()),
        rgb(sun.rgb)
    );
    // One medium per material.
    for (k, m) in fabric.materials.iter().enumerate() {
        let _ = writeln!(
            w,
            "  <medium type=\"homogeneous\" id=\"medium_{k}\">\n    <!-- material {} -->\n    <float name=\"sigma_t\" value=\"{:?}\"/>\n    <rgb name=\"albedo\" value=\"{}\"/>\n    <float name=\"scale\" value=\"1\"/>",
            escape(&m.name),
            m.tau_per_mm,
            rgb(m.albedo)
        );
        if m.hg_g == 0.0 {
            let _ = writeln!(w, "    <phase type=\"isotropic\"/>");
        } else {
            let _ = writeln!(
                w,
                "    <phase type=\"hg\">\n      <float name=\"g\" value=\"{:?}\"/>\n    </phase>",
                m.hg_g
            );
        }
        let _ = writeln!(w, "  </medium>");
    }
    // One shape per yarn.
    for (k, (mesh, file)) in meshes.iter().zip(files).enumerate() {
        let material = geometry.yarns()[k].material();
        let ior = fabric.materials[material].ior;
        let _ = writeln!(
            w,
            "  <shape type=\"ply\" id=\"{}\">\n    <string name=\"filename\" value=\"{}\"/>\n    <transform name=\"to_world\">\n      <translate value=\"{}\"/>\n    </transform>",
            mesh.name,
            file.to_string_lossy().replace('\\', "/"),
            vec3(shift)
        );
        match ior {
            None => {
                let _ = writeln!(w, "    <bsdf type=\"null\"/>");
            }
            Some(n) => {
                let _ = writeln!(
                    w,
                    "    <bsdf type=\"dielectric\">\n      <float name=\"int_ior\" value=\"{n:?}\"/>\n      <float name=\"ext_ior\" value=\"1.0\"/>\n    </bsdf>"
                );
            }
        }
        let _ = writeln!(
            w,
            "    <ref name=\"interior\" id=\"medium_{material}\"/>\n  </shape>"
        );
    }
    let _ = writeln!(w, "</scene>");
    x
}
