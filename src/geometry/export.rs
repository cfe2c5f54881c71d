//! The yarn tubes as mesh files for Blender and other renderers: PLY (binary little-endian or
//! ASCII; positions, Phong normals, uv as `s t`, and each vertex's yarn number) and Wavefront
//! OBJ (`v`/`vn`/`vt`, one `o` object per yarn, named `warp_<i>` / `weft_<i>`).
//!
//! `v` of the uv is arc length in mm, not normalised: a texture repeating every millimetre of
//! yarn maps directly. Files are written atomically ([`crate::io::write_atomically`]).

use super::FabricGeometry;
use super::tube::TubeMesh;
use crate::weave::{Material, YarnSet};
use serde::Serialize;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum MeshFormat {
    /// Binary little-endian PLY.
    PlyBinary,
    /// ASCII PLY (larger; for reading by eye or by tools without binary PLY).
    PlyAscii,
    /// Wavefront OBJ, with its `.mtl` beside it.
    Obj,
    /// Binary glTF 2.0 (`.glb`).
    Glb,
}

/// Why a mesh export failed.
#[derive(Debug, Error)]
pub enum ExportError {
    /// The file could not be written.
    #[error("writing {path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What writing it reported.
        source: io::Error,
    },
    /// The mesh has more vertices (the count held) than a 32-bit index addresses.
    #[error("the mesh has {0} vertices, more than a 32-bit index can address")]
    TooLarge(usize),
}

/// What was written.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ExportSummary {
    /// Yarns written (one mesh each).
    pub yarns: usize,
    /// Vertices written, over all yarns.
    pub vertices: usize,
    /// Triangles written, over all yarns.
    pub triangles: usize,
    /// Size of the file written, bytes.
    pub bytes: u64,
}

/// One named mesh of the file (a yarn).
pub struct NamedMesh {
    /// The mesh's name in the file, `warp_<i>` or `weft_<i>`.
    pub name: String,
    /// The yarn's tube as triangles.
    pub mesh: TubeMesh,
    /// Index of the yarn's material in the fabric.
    pub material: usize,
}

/// Every yarn's mesh of `geometry`, named by set and index.
pub fn yarn_meshes(geometry: &FabricGeometry) -> Vec<NamedMesh> {
    use rayon::prelude::*;
    (0..geometry.yarns().len())
        .into_par_iter()
        .map(|k| {
            let y = &geometry.yarns()[k];
            let set = match y.set() {
                YarnSet::Warp => "warp",
                YarnSet::Weft => "weft",
            };
            NamedMesh {
                name: format!("{set}_{}", y.index()),
                mesh: geometry.mesh(k),
                material: y.material(),
            }
        })
        .collect()
}

/// Writes all yarn tubes of `geometry` (whose yarns' materials are `materials`) to `path` in
/// `format`, atomically; an OBJ's `.mtl` goes beside it, named as the OBJ.
pub fn export(
    geometry: &FabricGeometry,
    materials: &[Material],
    path: &Path,
    format: MeshFormat,
    comment: &str,
) -> Result<ExportSummary, ExportError> {
    let meshes = yarn_meshes(geometry);
    let vertices: usize = meshes.iter().map(|m| m.mesh.positions.len()).sum();
    let triangles: usize = meshes.iter().map(|m| m.mesh.triangles.len()).sum();
    if vertices > u32::MAX as usize {
        return Err(ExportError::TooLarge(vertices));
    }
    let io_error = |path: &Path| {
        let path = path.to_owned();
        move |source| ExportError::Io { path, source }
    };
    let colours: Vec<[u8; 3]> = materials.iter().map(srgb8).collect();
    let mtl = path.with_extension("mtl");
    if format == MeshFormat::Obj {
        crate::io::write_atomically(&mtl, |out| write_mtl(out, materials, comment))
            .map_err(io_error(&mtl))?;
    }
    crate::io::write_atomically(path, |out| match format {
        MeshFormat::PlyBinary => write_ply(out, &meshes, true, comment, Some(&colours)),
        MeshFormat::PlyAscii => write_ply(out, &meshes, false, comment, Some(&colours)),
        MeshFormat::Obj => write_obj(out, &meshes, comment, Some(&mtl)),
        MeshFormat::Glb => super::gltf::write_glb(out, &meshes, materials, comment),
    })
    .map_err(io_error(path))?;
    let bytes = std::fs::metadata(path)
        .map_err(|source| ExportError::Io {
            path: path.to_owned(),
            source,
        })?
        .len();
    Ok(ExportSummary {
        yarns: meshes.len(),
        vertices,
        triangles,
        bytes,
    })
}

/// A material's colour (its albedo, linear RGB) sRGB-encoded in 8 bits.
fn srgb8(material: &Material) -> [u8; 3] {
    material
        .albedo
        .map(|a| (crate::render::image::srgb_encode(a as f32) * 255.0).round() as u8)
}

/// PLY with `x y z nx ny nz s t yarn` per vertex (and `red green blue` when `colours`, per
/// material, are given) and `vertex_indices` per face.
pub fn write_ply(
    out: &mut impl Write,
    meshes: &[NamedMesh],
    binary: bool,
    comment: &str,
    colours: Option<&[[u8; 3]]>,
) -> io::Result<()> {
    let vertices: usize = meshes.iter().map(|m| m.mesh.positions.len()).sum();
    let faces: usize = meshes.iter().map(|m| m.mesh.triangles.len()).sum();
    let format = if binary {
        "binary_little_endian"
    } else {
        "ascii"
    };
    writeln!(out, "ply\nformat {format} 1.0")?;
    for line in comment.lines() {
        writeln!(out, "comment {line}")?;
    }
    writeln!(
        out,
        "comment yarns in vertex property `yarn`, in order: {}",
        yarn_names(meshes)
    )?;
    writeln!(out, "element vertex {vertices}")?;
    for p in ["x", "y", "z", "nx", "ny", "nz", "s", "t"] {
        writeln!(out, "property float {p}")?;
    }
    writeln!(out, "property uint yarn")?;
    if colours.is_some() {
        for c in ["red", "green", "blue"] {
            writeln!(out, "property uchar {c}")?;
        }
    }
    writeln!(out, "element face {faces}")?;
    writeln!(out, "property list uchar uint vertex_indices")?;
    writeln!(out, "end_header")?;
    for (yarn, named) in meshes.iter().enumerate() {
        let m = &named.mesh;
        let rgb = colours.map(|c| c[named.material]);
        for k in 0..m.positions.len() {
            let (p, n, uv) = (m.positions[k], m.normals[k], m.uv[k]);
            let floats = [p.x, p.y, p.z, n.x, n.y, n.z, uv.x, uv.y];
            if binary {
                for f in floats {
                    out.write_all(&f.to_le_bytes())?;
                }
                out.write_all(&(yarn as u32).to_le_bytes())?;
                if let Some(rgb) = rgb {
                    out.write_all(&rgb)?;
                }
            } else {
                let [x, y, z, nx, ny, nz, s, t] = floats;
                write!(out, "{x} {y} {z} {nx} {ny} {nz} {s} {t} {yarn}")?;
                if let Some([r, g, b]) = rgb {
                    write!(out, " {r} {g} {b}")?;
                }
                writeln!(out)?;
            }
        }
    }
    let mut base = 0u32;
    for m in meshes {
        for t in &m.mesh.triangles {
            let [a, b, c] = t.map(|i| base + i);
            if binary {
                out.write_all(&[3u8])?;
                for i in [a, b, c] {
                    out.write_all(&i.to_le_bytes())?;
                }
            } else {
                writeln!(out, "3 {a} {b} {c}")?;
            }
        }
        base += m.mesh.positions.len() as u32;
    }
    Ok(())
}

/// OBJ with one `o` per yarn; `v`, `vt` and `vn` share indices (`f a/a/a …`); with `mtl`, the
/// material library it names and each yarn's `usemtl`.
pub fn write_obj(
    out: &mut impl Write,
    meshes: &[NamedMesh],
    comment: &str,
    mtl: Option<&Path>,
) -> io::Result<()> {
    for line in comment.lines() {
        writeln!(out, "# {line}")?;
    }
    if let Some(name) = mtl.and_then(Path::file_name) {
        writeln!(out, "mtllib {}", name.to_string_lossy())?;
    }
    let mut base = 1u32; // OBJ indices start at 1
    for NamedMesh {
        name,
        mesh: m,
        material,
    } in meshes
    {
        writeln!(out, "o {name}")?;
        if mtl.is_some() {
            writeln!(out, "usemtl material_{material}")?;
        }
        for p in &m.positions {
            writeln!(out, "v {} {} {}", p.x, p.y, p.z)?;
        }
        for uv in &m.uv {
            writeln!(out, "vt {} {}", uv.x, uv.y)?;
        }
        for n in &m.normals {
            writeln!(out, "vn {} {} {}", n.x, n.y, n.z)?;
        }
        for t in &m.triangles {
            let [a, b, c] = t.map(|i| base + i);
            writeln!(out, "f {a}/{a}/{a} {b}/{b}/{b} {c}/{c}/{c}")?;
        }
        base += m.positions.len() as u32;
    }
    Ok(())
}

/// The `.mtl` of [`write_obj`]: per material `material_<i>` (its name in a comment), diffuse
/// colour `Kd` the albedo, specular `Ks` and exponent `Ns` the Phong ones.
fn write_mtl(out: &mut impl Write, materials: &[Material], comment: &str) -> io::Result<()> {
    for line in comment.lines() {
        writeln!(out, "# {line}")?;
    }
    for (i, m) in materials.iter().enumerate() {
        let [r, g, b] = m.albedo;
        writeln!(out, "\n# {}\nnewmtl material_{i}", m.name)?;
        writeln!(
            out,
            "Kd {r} {g} {b}\nKs {0} {0} {0}\nNs {1}\nillum 2",
            m.ks, m.phong_exponent
        )?;
    }
    Ok(())
}

fn yarn_names(meshes: &[NamedMesh]) -> String {
    meshes
        .iter()
        .map(|m| m.name.as_str())
        .collect::<Vec<_>>()
        .join(" ")
}
