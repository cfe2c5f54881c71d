//! The bake file: safetensors, like F's (`optics::store`).
//!
//! Tensors, per sun position `i` and yarn `j`: `t{i}.y{j}.S` (u8 `[nv, nu]`, S × 255 rounded:
//! ≤ 0.002 error, where f32 would be four times the size for nothing the eye can see),
//! `t{i}.y{j}.L2`, `t{i}.y{j}.L3` (f16 `[nv, nu, 3]`, W/(m² sr)); `t{i}.to_sun`,
//! `t{i}.irradiance` (f64 `[3]`); per yarn `yarn_length_mm` (f64 `[yarns]`) and `phong`
//! (f64 `[yarns, 5]`: K_d RGB, K_s, c).
//!
//! With the weave's repeat shared ([`super::repeat`]) only the representative yarns have
//! `t{i}.y{j}.*` tensors, and `yarn_representative` (u32 `[yarns]`) names the yarn whose
//! tables each yarn uses; a file without it shares nothing.
//!
//! Metadata: `format` = `weavelight.bake`, `format_version`, `fingerprint` (see
//! [`super::fingerprint`]), `weave`, `params` (JSON of [`BakeParams`]), `times` (JSON list of
//! each sun position: label, parameters, sun), `checksum` (CRC-32 of all tensors).

use super::BakeParams;
use super::repeat::RepeatClasses;
use crate::light::radiance::{BakedLighting, Phong, RadianceGrid, YarnLighting};
use crate::light::shadow::ShadowMask;
use glam::DVec3;
use half::f16;
use safetensors::tensor::{Dtype, SafeTensors};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub const FORMAT: &str = "weavelight.bake";
pub const FORMAT_VERSION: u32 = 1;

/// A bake in memory.
#[derive(Clone, Debug)]
pub struct Bake {
    pub fingerprint: String,
    /// The weave file as given to the bake.
    pub weave: String,
    pub params: BakeParams,
    /// Which yarn's tables each yarn uses (in memory every yarn has its own copy).
    pub repeat: RepeatClasses,
    pub times: Vec<BakedTime>,
}

/// The lighting under one sun position.
#[derive(Clone, Debug)]
pub struct BakedTime {
    /// The local time as given (`12:00`).
    pub label: String,
    /// The sun position's parameters and the sun (the JSON of [`super::SunPosition`]), for
    /// the renderer's metadata.
    pub sun: serde_json::Value,
    pub lighting: BakedLighting,
}

#[derive(Debug, Error)]
pub enum BakeStoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a weavelight bake ({reason})")]
    Foreign { path: PathBuf, reason: String },
    #[error(
        "{path}: checksum mismatch (stored {stored}, computed {computed}): the file is corrupted"
    )]
    Checksum {
        path: PathBuf,
        stored: String,
        computed: String,
    },
    #[error(
        "{path}: stale bake: made from {made_from} with fingerprint {stored}, but {weave} now gives {current}; bake it again"
    )]
    Stale {
        path: PathBuf,
        made_from: String,
        weave: PathBuf,
        stored: String,
        current: String,
    },
}

impl Bake {
    /// The sun position labelled `label`.
    pub fn time(&self, label: &str) -> Option<&BakedTime> {
        self.times.iter().find(|t| t.label == label)
    }

    /// Bytes the lighting occupies in the file's tensors.
    pub fn tensor_bytes(&self) -> usize {
        tensors(self).iter().map(|t| t.3.len()).sum()
    }
}

type Tensor = (String, Dtype, Vec<usize>, Vec<u8>);

fn f64s(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn tensors(bake: &Bake) -> Vec<Tensor> {
    let mut out: Vec<Tensor> = Vec::new();
    let first = &bake.times[0].lighting.yarns;
    let lengths: Vec<f64> = first.iter().map(|y| y.length_mm).collect();
    out.push((
        "yarn_length_mm".into(),
        Dtype::F64,
        vec![lengths.len()],
        f64s(&lengths),
    ));
    let phong: Vec<f64> = first
        .iter()
        .flat_map(|y| {
            [
                y.phong.kd[0],
                y.phong.kd[1],
                y.phong.kd[2],
                y.phong.ks,
                y.phong.exponent,
            ]
        })
        .collect();
    out.push((
        "phong".into(),
        Dtype::F64,
        vec![first.len(), 5],
        f64s(&phong),
    ));
    let table = bake.repeat.table();
    if (0..table.len()).any(|j| !bake.repeat.is_representative(j)) {
        out.push((
            "yarn_representative".into(),
            Dtype::U32,
            vec![table.len()],
            table
                .iter()
                .flat_map(|&r| (r as u32).to_le_bytes())
                .collect(),
        ));
    }
    let rgb16 = |g: &RadianceGrid| -> Vec<u8> {
        g.values()
            .iter()
            .flatten()
            .flat_map(|&x| f16::from_f32(x).to_le_bytes())
            .collect()
    };
    for (i, t) in bake.times.iter().enumerate() {
        let l = &t.lighting;
        out.push((
            format!("t{i}.to_sun"),
            Dtype::F64,
            vec![3],
            f64s(&l.to_sun.to_array()),
        ));
        out.push((
            format!("t{i}.irradiance"),
            Dtype::F64,
            vec![3],
            f64s(&l.irradiance),
        ));
        for (j, y) in l.yarns.iter().enumerate() {
            if !bake.repeat.is_representative(j) {
                continue;
            }
            let s: Vec<u8> = y
                .shadow
                .values()
                .iter()
                .map(|&s| (s.clamp(0.0, 1.0) * 255.0).round() as u8)
                .collect();
            out.push((
                format!("t{i}.y{j}.S"),
                Dtype::U8,
                vec![y.shadow.nv(), y.shadow.nu()],
                s,
            ));
            for (name, g) in [("L2", &y.l2), ("L3", &y.l3)] {
                out.push((
                    format!("t{i}.y{j}.{name}"),
                    Dtype::F16,
                    vec![g.nv(), g.nu(), 3],
                    rgb16(g),
                ));
            }
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn checksum(tensors: &[Tensor]) -> String {
    crate::tensor_file::checksum(tensors.iter().map(|t| (t.0.as_str(), t.3.as_slice())))
}

/// Writes `bake` to `path` atomically; returns the file's size in bytes.
pub fn save(path: &Path, bake: &Bake) -> Result<usize, BakeStoreError> {
    let ts = tensors(bake);
    let times: Vec<serde_json::Value> = bake
        .times
        .iter()
        .map(|t| serde_json::json!({ "label": t.label, "sun": t.sun }))
        .collect();
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_owned()),
        ("format_version", FORMAT_VERSION.to_string()),
        ("fingerprint", bake.fingerprint.clone()),
        ("weave", bake.weave.clone()),
        (
            "params",
            serde_json::to_string(&bake.params).expect("params serialise"),
        ),
        ("times", serde_json::Value::Array(times).to_string()),
        ("checksum", checksum(&ts)),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect();
    let bytes =
        crate::tensor_file::serialize(&ts, metadata).map_err(|e| BakeStoreError::Foreign {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    crate::io::write_bytes_atomically(path, &bytes).map_err(|source| BakeStoreError::Io {
        path: path.to_owned(),
        source,
    })?;
    Ok(bytes.len())
}

/// Reads and checks a bake file.
pub fn load(path: &Path) -> Result<Bake, BakeStoreError> {
    let bytes = std::fs::read(path).map_err(|source| BakeStoreError::Io {
        path: path.to_owned(),
        source,
    })?;
    let foreign = |reason: String| BakeStoreError::Foreign {
        path: path.to_owned(),
        reason,
    };
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| foreign(e.to_string()))?;
    let st = SafeTensors::deserialize(&bytes).map_err(|e| foreign(e.to_string()))?;
    let meta = header.metadata().clone().unwrap_or_default();
    let get = |k: &str| {
        meta.get(k)
            .cloned()
            .ok_or_else(|| foreign(format!("no {k} in metadata")))
    };
    if get("format")? != FORMAT {
        return Err(foreign("format is not weavelight.bake".into()));
    }
    let version = get("format_version")?;
    if version != FORMAT_VERSION.to_string() {
        return Err(foreign(format!(
            "format version {version}, this build reads {FORMAT_VERSION}"
        )));
    }
    let mut ts: Vec<Tensor> = st
        .tensors()
        .into_iter()
        .map(|(n, v)| (n, v.dtype(), v.shape().to_vec(), v.data().to_vec()))
        .collect();
    ts.sort_by(|a, b| a.0.cmp(&b.0));
    let (stored, computed) = (get("checksum")?, checksum(&ts));
    if stored != computed {
        return Err(BakeStoreError::Checksum {
            path: path.to_owned(),
            stored,
            computed,
        });
    }
    let find = |name: &str, dtype: Dtype| -> Result<(&[usize], &[u8]), BakeStoreError> {
        ts.iter()
            .find(|t| t.0 == name && t.1 == dtype)
            .map(|t| (t.2.as_slice(), t.3.as_slice()))
            .ok_or_else(|| foreign(format!("no {dtype:?} tensor {name}")))
    };
    let f64_of = |b: &[u8]| -> Vec<f64> {
        b.chunks_exact(8)
            .map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes")))
            .collect()
    };
    let params: BakeParams =
        serde_json::from_str(&get("params")?).map_err(|e| foreign(format!("params: {e}")))?;
    let times_meta: Vec<serde_json::Value> =
        serde_json::from_str(&get("times")?).map_err(|e| foreign(format!("times: {e}")))?;
    let lengths = f64_of(find("yarn_length_mm", Dtype::F64)?.1);
    let phong = f64_of(find("phong", Dtype::F64)?.1);
    if phong.len() != 5 * lengths.len() {
        return Err(foreign(
            "phong and yarn_length_mm disagree on the yarn count".into(),
        ));
    }
    let repeat = match ts.iter().find(|t| t.0 == "yarn_representative") {
        None => RepeatClasses::unshared(lengths.len()),
        Some((_, Dtype::U32, shape, b)) if shape[..] == [lengths.len()] => {
            let table = b
                .chunks_exact(4)
                .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")) as usize)
                .collect();
            RepeatClasses::from_table(table).ok_or_else(|| {
                foreign("yarn_representative names a yarn that is not baked".into())
            })?
        }
        Some(_) => {
            return Err(foreign("yarn_representative is not u32 [yarns]".into()));
        }
    };
    let mut times = Vec::new();
    for (i, tm) in times_meta.iter().enumerate() {
        let v3 = |name: &str| -> Result<[f64; 3], BakeStoreError> {
            let v = f64_of(find(&format!("t{i}.{name}"), Dtype::F64)?.1);
            v.try_into()
                .map_err(|_| foreign(format!("t{i}.{name} is not 3 values")))
        };
        let to_sun = DVec3::from_array(v3("to_sun")?);
        let irradiance = v3("irradiance")?;
        let mut yarns: Vec<YarnLighting> = Vec::new();
        for (j, &length_mm) in lengths.iter().enumerate() {
            let p = &phong[5 * j..5 * j + 5];
            let phong = Phong {
                kd: [p[0], p[1], p[2]],
                ks: p[3],
                exponent: p[4],
            };
            let rep = repeat.representative(j);
            if rep != j {
                // The tables are the representative's, the surface this yarn's own.
                let shared = YarnLighting {
                    length_mm,
                    phong,
                    ..yarns[rep].clone()
                };
                yarns.push(shared);
                continue;
            }
            let (shape, s) = find(&format!("t{i}.y{j}.S"), Dtype::U8)?;
            let bad = |e: &dyn std::fmt::Display| foreign(format!("t{i}.y{j}: {e}"));
            let shadow = ShadowMask::from_values(
                shape.get(1).copied().unwrap_or(0),
                shape.first().copied().unwrap_or(0),
                s.iter().map(|&b| f32::from(b) / 255.0).collect(),
            )
            .map_err(|e| bad(&e))?;
            let grid = |name: &str| -> Result<RadianceGrid, BakeStoreError> {
                let (shape, b) = find(&format!("t{i}.y{j}.{name}"), Dtype::F16)?;
                let vals: Vec<f32> = b
                    .chunks_exact(2)
                    .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect();
                let rgb = vals.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
                RadianceGrid::new(
                    shape.get(1).copied().unwrap_or(0),
                    shape.first().copied().unwrap_or(0),
                    rgb,
                )
                .map_err(|e| bad(&e))
            };
            yarns.push(YarnLighting {
                length_mm,
                phong,
                shadow,
                l2: grid("L2")?,
                l3: grid("L3")?,
            });
        }
        times.push(BakedTime {
            label: tm["label"].as_str().unwrap_or_default().to_owned(),
            sun: tm["sun"].clone(),
            lighting: BakedLighting {
                to_sun,
                irradiance,
                yarns,
            },
        });
    }
    Ok(Bake {
        fingerprint: get("fingerprint")?,
        weave: get("weave")?,
        params,
        repeat,
        times,
    })
}

/// Reads the bake at `path` and checks it still matches the weave file at `weave`: the same
/// weave bytes, parameters and suns give the same fingerprint; anything else is refused.
pub fn load_for_weave(path: &Path, weave: &Path) -> Result<Bake, BakeStoreError> {
    let bake = load(path)?;
    let bytes = std::fs::read(weave).map_err(|source| BakeStoreError::Io {
        path: weave.to_owned(),
        source,
    })?;
    let weave_part = |fp: &str| fp.split(';').next().unwrap_or_default().to_owned();
    let current = format!("weave-crc32:{:08x}", crc32fast::hash(&bytes));
    if weave_part(&bake.fingerprint) != current {
        return Err(BakeStoreError::Stale {
            path: path.to_owned(),
            made_from: bake.weave.clone(),
            weave: weave.to_owned(),
            stored: bake.fingerprint.clone(),
            current,
        });
    }
    Ok(bake)
}
