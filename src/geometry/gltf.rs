//! Binary glTF 2.0 (`.glb`) of the yarn tubes, for Blender and any glTF viewer: one mesh and
//! one node per yarn (named `warp_<i>` / `weft_<i>`), one material per yarn material.
//!
//! glTF's conventions, not ours: lengths in metres (ours are mm) and +y up (ours is +z), so a
//! point `(x, y, z)` mm is written `(x, z, −y) / 1000` m — the fabric lies in glTF's ground
//! plane facing up, north towards −z. Each primitive has `POSITION` (with the `min`/`max` glTF
//! requires), `NORMAL`, `TEXCOORD_0` (`u` around, `v` arc length in mm, as in the other mesh
//! formats) and `u32` indices.
//!
//! The material is `pbrMetallicRoughness` with the medium's albedo as base colour (linear, as
//! glTF's factors are), not metallic, rough. glTF has no ratified subsurface extension; the
//! medium's physics (τ, albedo, phase asymmetry, index) travel in the material's `extras`, in
//! the units of `docs/METHOD.md`, for tools that can use them.

use super::export::NamedMesh;
use crate::weave::Material;
use serde_json::{Value, json};
use std::io::{self, Write};

/// glTF's unit, the metre, in our millimetres.
const MM_PER_METRE: f32 = 1000.0;

/// Ours (x east, y north, z up, mm) to glTF's (+y up, metres).
fn to_gltf([x, y, z]: [f32; 3], scale: f32) -> [f32; 3] {
    [x / scale, z / scale, -y / scale]
}

/// The binary buffer and the JSON views, accessors and meshes that describe it.
#[derive(Default)]
struct Buffer {
    bytes: Vec<u8>,
    views: Vec<Value>,
    accessors: Vec<Value>,
}

impl Buffer {
    /// Appends `data` (4-byte aligned, as every glTF component type here needs) as a buffer
    /// view of `target` and an accessor over it; returns the accessor's index.
    fn push(&mut self, data: &[u8], target: u32, accessor: Value) -> usize {
        let offset = self.bytes.len();
        self.bytes.extend_from_slice(data);
        self.bytes.resize(self.bytes.len().next_multiple_of(4), 0);
        self.views.push(json!({
            "buffer": 0, "byteOffset": offset, "byteLength": data.len(), "target": target,
        }));
        let mut accessor = accessor;
        accessor["bufferView"] = json!(self.views.len() - 1);
        self.accessors.push(accessor);
        self.accessors.len() - 1
    }

    /// A `VEC3`/`VEC2` float attribute.
    fn floats<const N: usize>(&mut self, values: &[[f32; N]], bounds: bool) -> usize {
        let bytes: Vec<u8> = values
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let mut accessor = json!({
            "componentType": 5126, "count": values.len(), "type": format!("VEC{N}"),
        });
        if bounds {
            let fold = |f: fn(f32, f32) -> f32, init: f32| {
                (0..N)
                    .map(|c| values.iter().map(|v| v[c]).fold(init, f))
                    .collect::<Vec<f32>>()
            };
            accessor["min"] = json!(fold(f32::min, f32::INFINITY));
            accessor["max"] = json!(fold(f32::max, f32::NEG_INFINITY));
        }
        self.push(&bytes, 34962, accessor)
    }
}

/// Writes `meshes` (with their yarns' `materials`) as a binary glTF 2.0 file; `comment` goes
/// into the asset's `extras`.
pub fn write_glb(
    out: &mut impl Write,
    meshes: &[NamedMesh],
    materials: &[Material],
    comment: &str,
) -> io::Result<()> {
    let mut buffer = Buffer::default();
    let mut gltf_meshes = Vec::with_capacity(meshes.len());
    for named in meshes {
        let m = &named.mesh;
        let positions: Vec<[f32; 3]> = m
            .positions
            .iter()
            .map(|p| to_gltf(p.to_array(), MM_PER_METRE))
            .collect();
        let normals: Vec<[f32; 3]> = m
            .normals
            .iter()
            .map(|n| to_gltf(n.to_array(), 1.0))
            .collect();
        let uv: Vec<[f32; 2]> = m.uv.iter().map(|t| t.to_array()).collect();
        let position = buffer.floats(&positions, true);
        let normal = buffer.floats(&normals, false);
        let texcoord = buffer.floats(&uv, false);
        let indices: Vec<u8> = m
            .triangles
            .iter()
            .flatten()
            .flat_map(|i| i.to_le_bytes())
            .collect();
        let count = m.triangles.len() * 3;
        let indices = buffer.push(
            &indices,
            34963,
            json!({ "componentType": 5125, "count": count, "type": "SCALAR" }),
        );
        gltf_meshes.push(json!({
            "name": named.name,
            "primitives": [{
                "attributes": { "POSITION": position, "NORMAL": normal, "TEXCOORD_0": texcoord },
                "indices": indices,
                "material": named.material,
                "mode": 4,
            }],
        }));
    }
    let nodes: Vec<Value> = meshes
        .iter()
        .enumerate()
        .map(|(i, m)| json!({ "name": m.name, "mesh": i }))
        .collect();
    let gltf_materials: Vec<Value> = materials.iter().map(material).collect();
    let document = json!({
        "asset": {
            "version": "2.0",
            "generator": format!("weavelight {}", env!("CARGO_PKG_VERSION")),
            "extras": { "comment": comment },
        },
        "scene": 0,
        "scenes": [{ "name": "fabric", "nodes": (0..meshes.len()).collect::<Vec<_>>() }],
        "nodes": nodes,
        "meshes": gltf_meshes,
        "materials": gltf_materials,
        "accessors": buffer.accessors,
        "bufferViews": buffer.views,
        "buffers": [{ "byteLength": buffer.bytes.len() }],
    });
    write_container(out, &document, &buffer.bytes)
}

/// A yarn material: base colour the albedo, the medium in `extras`.
fn material(m: &Material) -> Value {
    let [r, g, b] = m.albedo;
    json!({
        "name": m.name,
        "pbrMetallicRoughness": {
            "baseColorFactor": [r, g, b, 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 0.9,
        },
        "extras": {
            "tau_per_mm": m.tau_per_mm,
            "albedo": m.albedo,
            "hg_g": m.hg_g,
            "ior": m.ior,
            "phong": { "kd": m.kd, "ks": m.ks, "exponent": m.phong_exponent },
        },
    })
}

/// The GLB container: a 12-byte header, the JSON chunk (padded with spaces) and the BIN chunk
/// (padded with zeros), each length a multiple of 4.
fn write_container(out: &mut impl Write, document: &Value, bin: &[u8]) -> io::Result<()> {
    let mut json = serde_json::to_vec(document).map_err(io::Error::other)?;
    json.resize(json.len().next_multiple_of(4), b' ');
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let total = u32::try_from(total)
        .map_err(|_| io::Error::other("a glTF binary file holds at most 4 GiB"))?;
    out.write_all(b"glTF")?;
    out.write_all(&2u32.to_le_bytes())?;
    out.write_all(&total.to_le_bytes())?;
    out.write_all(&(json.len() as u32).to_le_bytes())?;
    out.write_all(b"JSON")?;
    out.write_all(&json)?;
    out.write_all(&(bin.len() as u32).to_le_bytes())?;
    out.write_all(b"BIN\0")?;
    out.write_all(bin)
}
