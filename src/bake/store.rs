//! The bake file: safetensors, like F's (`optics::store`).
//!
//! Tensors, per sun position `i` and yarn `j`: `t{i}.y{j}.S` (u8 `[nv, nu]`, S × 255 rounded:
//! ≤ 0.002 error, where f32 would be four times the size for nothing the eye can see),
//! `t{i}.y{j}.L2`, `t{i}.y{j}.L3` (f16 `[nv, nu, 3]`, W/(m² sr): the Lambertian-equivalent
//! radiance `M / π`, as format 1 held), `t{i}.y{j}.L2_lobes` (i8 `[nv, nu, k − 1]`, or
//! `[nv, nu, k − 1, 3]` per channel: L2's other exit-direction coefficients on the Zernike
//! basis named by the metadata's `l2_exit_basis`, as ratios to the first, see
//! [`split_l2`]); `t{i}.to_sun`,
//! `t{i}.irradiance` (f64 `[3]`); per yarn `yarn_length_mm` (f64 `[yarns]`) and `phong`
//! (f64 `[yarns, 5]`: K_d RGB, K_s, c).
//!
//! With the weave's repeat shared ([`super::repeat`]) only the representative yarns have
//! `t{i}.y{j}.*` tensors, and `yarn_representative` (u32 `[yarns]`) names the yarn whose
//! tables each yarn uses; a file without it shares nothing.
//!
//! Metadata: `format` = `weavelight.bake`, `format_version`, `fingerprint` (see
//! [`super::fingerprint`]), `weave`, `params` (JSON of [`BakeParams`]), `times` (JSON list of
//! each sun position: label, parameters, sun), `l2_exit_basis` (e.g. `zernike2`), `checksum`
//! (CRC-32 of all tensors).

use super::BakeParams;
use super::repeat::RepeatClasses;
use crate::light::exit_basis::ExitBasis;
use crate::light::radiance::{BakedLighting, Phong, RadianceGrid, YarnLighting};
use crate::light::shadow::ShadowMask;
use glam::DVec3;
use half::f16;
use safetensors::tensor::{Dtype, SafeTensors};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub const FORMAT: &str = "weavelight.bake";
/// 2: L2's exit-direction lobes (`L2_lobes`, `l2_exit_basis`); 1 held a Lambertian L2 only.
pub const FORMAT_VERSION: u32 = 2;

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
    /// The sun position's parameters and the sun, for the renderer's metadata.
    pub sun: super::SunPosition,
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
    #[error("{path}: cannot store this bake: {reason}")]
    Unsupported { path: PathBuf, reason: String },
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
    let rgb16 = |values: &[[f32; 3]]| -> Vec<u8> {
        values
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
            let (mean, lobes) = split_l2(&y.l2, LOBE_CHANNELS);
            out.push((
                format!("t{i}.y{j}.L2"),
                Dtype::F16,
                vec![y.l2.nv(), y.l2.nu(), 3],
                rgb16(&mean),
            ));
            if let Some(lobes) = lobes {
                let mut shape = vec![y.l2.nv(), y.l2.nu(), y.l2.basis().len() - 1];
                if LOBE_CHANNELS == LobeChannels::PerChannel {
                    shape.push(3);
                }
                out.push((format!("t{i}.y{j}.L2_lobes"), Dtype::I8, shape, lobes));
            }
            out.push((
                format!("t{i}.y{j}.L3"),
                Dtype::F16,
                vec![y.l3.nv(), y.l3.nu(), 3],
                rgb16(y.l3.values()),
            ));
        }
    }
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

/// Steps of a stored lobe ratio: `c_k / (b_k c_0)` ∈ [−1, 1] as an i8.
const LOBE_STEPS: f32 = 127.0;

/// How L2's exit lobes are stored: one ratio per channel, or one for all three channels
/// (the exit shape of the channel-summed L2; a third of the bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeChannels {
    PerChannel,
    Shared,
}

/// What the bake writes: per-channel lobe ratios keep the paper's scene, two suns, at
/// 10.2 MB with Zernike order 1; shared ones at 9.1 MB, and within F's noise of them (see
/// `docs/bench-bake.md`).
pub const LOBE_CHANNELS: LobeChannels = LobeChannels::Shared;

/// L2 as the file holds it: the Lambertian-equivalent `c_0` per cell and channel (f16), and
/// for a directional basis the other coefficients as ratios `c_k / (b_k c_0)` in i8, per
/// channel or shared by the channels (`[cell][k − 1][3]` or `[cell][k − 1]`). The ratios are
/// bounded by [`ExitBasis::ratio_bounds`], so the error is ≤ `b_k / 254` of `c_0`. Two bytes
/// of f16 per lobe and channel would put the paper's scene over the 10 MB target.
pub fn split_l2(l2: &RadianceGrid, channels: LobeChannels) -> (Vec<[f32; 3]>, Option<Vec<u8>>) {
    let k = l2.basis().len();
    let c = l2.coefficients();
    let mean: Vec<[f32; 3]> = c.chunks_exact(k).map(|cell| cell[0]).collect();
    let Some(bounds) = l2.basis().ratio_bounds().filter(|_| k > 1) else {
        return (mean, None);
    };
    let quantise = |r: f32| (r.clamp(-1.0, 1.0) * LOBE_STEPS).round() as i8 as u8;
    let mut lobes = Vec::with_capacity(mean.len() * (k - 1) * 3);
    for cell in c.chunks_exact(k) {
        // Ratios to the value the reader will see, so the f16 rounding does not add up.
        let c0 = cell[0].map(|x| f16::from_f32(x).to_f32());
        let c0_sum: f32 = c0.iter().sum();
        for (ck, b) in cell[1..].iter().zip(&bounds[1..]) {
            let b = *b as f32;
            match channels {
                LobeChannels::PerChannel => {
                    for ch in 0..3 {
                        let r = if c0[ch] > 0.0 {
                            ck[ch] / (b * c0[ch])
                        } else {
                            0.0
                        };
                        lobes.push(quantise(r));
                    }
                }
                LobeChannels::Shared => {
                    let r = if c0_sum > 0.0 {
                        ck.iter().sum::<f32>() / (b * c0_sum)
                    } else {
                        0.0
                    };
                    lobes.push(quantise(r));
                }
            }
        }
    }
    if basis_is_tilt(l2.basis()) {
        // Keep each stored tilt inside the plane's non-negativity bound (see
        // `RadianceGrid::with_basis`) after rounding, so that the reader never has to shorten
        // it, and a grid read back stores the same bytes again.
        let groups = match channels {
            LobeChannels::PerChannel => 3,
            LobeChannels::Shared => 1,
        };
        let limit = (LOBE_STEPS as f64 / bounds[1]).powi(2) * (1.0 - 1e-4);
        for cell in lobes.chunks_exact_mut(2 * groups) {
            for g in 0..groups {
                let (mut y, mut x) = (cell[g] as i8, cell[groups + g] as i8);
                while f64::from(y).powi(2) + f64::from(x).powi(2) > limit {
                    if y.unsigned_abs() >= x.unsigned_abs() {
                        y -= y.signum();
                    } else {
                        x -= x.signum();
                    }
                }
                (cell[g], cell[groups + g]) = (y as u8, x as u8);
            }
        }
    }
    (mean, Some(lobes))
}

/// Zernike order 1: a tilt, whose stored ratios must stay non-negative as a plane.
fn basis_is_tilt(basis: ExitBasis) -> bool {
    basis == (ExitBasis::Zernike { order: 1 })
}

/// The inverse of [`split_l2`]: coefficients `basis.len()` per cell.
pub fn join_l2(
    basis: ExitBasis,
    mean: &[[f32; 3]],
    lobes: Option<&[u8]>,
    channels: LobeChannels,
) -> Vec<[f32; 3]> {
    let k = basis.len();
    let bounds = basis.ratio_bounds().unwrap_or_else(|| vec![1.0; k]);
    let mut out = Vec::with_capacity(mean.len() * k);
    for (cell, c0) in mean.iter().enumerate() {
        out.push(*c0);
        for (j, b) in bounds.iter().enumerate().skip(1) {
            let lobe = cell * (k - 1) + j - 1;
            out.push(std::array::from_fn(|ch| {
                let at = match channels {
                    LobeChannels::PerChannel => lobe * 3 + ch,
                    LobeChannels::Shared => lobe,
                };
                let q = lobes.map_or(0, |l| l[at] as i8);
                f32::from(q) / LOBE_STEPS * *b as f32 * c0[ch]
            }));
        }
    }
    out
}

/// `l2` exactly as [`load`] will read it back from a file: the first coefficient rounded to
/// f16, the lobes through their i8 ratios ([`LOBE_CHANNELS`]). A bake keeps this form in
/// memory too, so rendering a weave (baked in memory) and its bake file give the same image.
pub fn as_stored(l2: &RadianceGrid) -> RadianceGrid {
    let basis = l2.basis();
    if basis.ratio_bounds().is_none() {
        return l2.clone();
    }
    let (mean, lobes) = split_l2(l2, LOBE_CHANNELS);
    let mean: Vec<[f32; 3]> = mean
        .iter()
        .map(|c| c.map(|x| f16::from_f32(x).to_f32()))
        .collect();
    let coefficients = join_l2(basis, &mean, lobes.as_deref(), LOBE_CHANNELS);
    RadianceGrid::with_basis(l2.nu(), l2.nv(), basis, coefficients)
        .expect("the same cells and basis")
}

/// The exit basis of the bake's L2 grids (one for the whole file).
fn l2_basis(bake: &Bake) -> ExitBasis {
    bake.times
        .first()
        .and_then(|t| t.lighting.yarns.first())
        .map_or(ExitBasis::LAMBERTIAN, |y| y.l2.basis())
}

fn checksum(tensors: &[Tensor]) -> String {
    crate::tensor_file::checksum(tensors.iter().map(|t| (t.0.as_str(), t.3.as_slice())))
}

/// Writes `bake` to `path` atomically; returns the file's size in bytes.
pub fn save(path: &Path, bake: &Bake) -> Result<usize, BakeStoreError> {
    let basis = l2_basis(bake);
    let uniform = bake
        .times
        .iter()
        .flat_map(|t| &t.lighting.yarns)
        .all(|y| y.l2.basis() == basis);
    if basis.ratio_bounds().is_none() || !uniform {
        return Err(BakeStoreError::Unsupported {
            path: path.to_owned(),
            reason: format!(
                "L2 must be on one Zernike exit basis for every yarn (first yarn: {})",
                basis.name()
            ),
        });
    }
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
        ("l2_exit_basis", l2_basis(bake).name()),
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
    let basis_name = get("l2_exit_basis")?;
    let l2_basis = ExitBasis::from_name(&basis_name)
        .filter(|b| b.ratio_bounds().is_some())
        .ok_or_else(|| foreign(format!("unknown l2_exit_basis {basis_name}")))?;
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
            let grid = |name: &str, basis: ExitBasis| -> Result<RadianceGrid, BakeStoreError> {
                let (shape, b) = find(&format!("t{i}.y{j}.{name}"), Dtype::F16)?;
                if shape.len() != 3 || shape[2] != 3 {
                    return Err(bad(&format!(
                        "{name} has shape {shape:?}, expected [nv, nu, 3]"
                    )));
                }
                let vals: Vec<f32> = b
                    .chunks_exact(2)
                    .map(|c| f16::from_le_bytes([c[0], c[1]]).to_f32())
                    .collect();
                let mean: Vec<[f32; 3]> =
                    vals.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
                let (lobes, channels) = if basis.len() > 1 {
                    let (lshape, l) = find(&format!("t{i}.y{j}.{name}_lobes"), Dtype::I8)?;
                    let cells = [shape[0], shape[1], basis.len() - 1];
                    // The lobes' last axis tells per-channel ratios from shared ones.
                    let channels = if lshape == [cells[0], cells[1], cells[2], 3] {
                        LobeChannels::PerChannel
                    } else if lshape == cells {
                        LobeChannels::Shared
                    } else {
                        return Err(bad(&format!(
                            "{name}_lobes has shape {lshape:?}, expected {cells:?} or \
                             {cells:?} × 3"
                        )));
                    };
                    (Some(l), channels)
                } else {
                    (None, LobeChannels::Shared)
                };
                let coefficients = join_l2(basis, &mean, lobes, channels);
                RadianceGrid::with_basis(shape[1], shape[0], basis, coefficients)
                    .map_err(|e| bad(&e))
            };
            yarns.push(YarnLighting {
                length_mm,
                phong,
                shadow,
                l2: grid("L2", l2_basis)?,
                l3: grid("L3", ExitBasis::LAMBERTIAN)?,
            });
        }
        times.push(BakedTime {
            label: tm["label"].as_str().unwrap_or_default().to_owned(),
            sun: serde_json::from_value(tm["sun"].clone())
                .map_err(|e| foreign(format!("times: sun of {}: {e}", tm["label"])))?,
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
