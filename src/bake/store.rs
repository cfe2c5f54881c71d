//! The bake file: a tensor file ([`crate::tensor_file`]), like F's (`optics::store`).
//!
//! Tensors, per sun position `i` and yarn `j`: `t{i}.y{j}.S` (u8 `[nv, nu]`, S × 255 rounded: ≤
//! 0.002 error, where f32 would be four times the size for nothing the eye can see),
//! `t{i}.y{j}.L2`, `t{i}.y{j}.L3` (f16 `[nv, nu, 3]`, W/(m² sr): the Lambertian-equivalent radiance
//! `M / π`, as format 1 held), `t{i}.y{j}.L2_lobes` (i8 `[nv, nu, k − 1]`, or `[nv, nu, k − 1, 3]`
//! per channel: L2's other exit-direction coefficients on the Zernike basis named by the metadata's
//! `l2_exit_basis`, as ratios to the first, see [`split_l2`]); `t{i}.to_sun`, `t{i}.irradiance`
//! (f64 `[3]`); with a sky (the `params`' `sky`), `t{i}.y{j}.sky_E` (f16 `[nv, nu, 3]`, the sky's
//! irradiance `E_sky` in W/m² on the L2 grid) and `t{i}.y{j}.sky_open` (u8 `[nv, nu]`, its openness
//! × 255), the sky's L2 being part of `L2` and its inter-reflections of `L3`
//! ([`crate::light::sky_exposure`]); per yarn `yarn_length_mm` (f64 `[yarns]`) and `phong` (f64
//! `[yarns, 5]`: K_d RGB, K_s, c).
//!
//! With the weave's repeat shared ([`super::repeat`]) only the representative yarns of sun
//! position `i` have `t{i}.y{j}.*` tensors, and `t{i}.yarn_representative` (u32 `[yarns]`) names
//! the yarn whose tables each yarn uses under that sun; a sun position without it shares
//! nothing. The classes are per sun because how far a yarn's light comes from depends on the
//! sun's elevation: a high sun lets most of a weave's yarns share, a sun near the horizon few.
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
use crate::light::sky_exposure::{SkyExposure, openness_byte};
use crate::tensor_file::{self, Dtype, Format, Tensor, TensorFile, TensorFileError};
use glam::DVec3;
use half::f16;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use thiserror::Error;

/// The metadata's `format` of a bake file.
pub const FORMAT: &str = "weavelight.bake";
/// 5: repeat classes per sun position (`t{i}.yarn_representative`);
/// 4: sky light (`sky_E`, `sky_open`, the sky in `L2` and `L3`);
/// 3: the checksum covers the header, the fingerprint the backend, the solid and this version;
/// 2: L2's exit-direction lobes (`L2_lobes`, `l2_exit_basis`); 1 held a Lambertian L2 only.
pub const FORMAT_VERSION: u32 = 5;
const FILE_FORMAT: Format = Format {
    name: FORMAT,
    version: FORMAT_VERSION,
};

/// A bake in memory.
#[derive(Clone, Debug)]
pub struct Bake {
    /// The weave's, parameters', suns', solid's and format's fingerprint ([`super::fingerprint`]):
    /// on load its parts past the weave's are checked against the header, and
    /// [`check_weave`] checks the weave's against the weave file.
    pub fingerprint: String,
    /// The weave file as given to the bake.
    pub weave: String,
    /// The parameters the bake was made with.
    pub params: BakeParams,
    /// The lighting under each sun position, in the order baked.
    pub times: Vec<BakedTime>,
}

/// The lighting under one sun position.
#[derive(Clone, Debug)]
pub struct BakedTime {
    /// The local time as given (`12:00`).
    pub label: String,
    /// The sun position's parameters and the sun, for the renderer's metadata.
    pub sun: super::SunPosition,
    /// Which yarn's tables each yarn uses under this sun (in memory every yarn has its own
    /// copy).
    pub repeat: RepeatClasses,
    /// The shadow masks, L2 and L3 tables of every yarn under this sun.
    pub lighting: BakedLighting,
}

/// Why a bake file could not be written or read.
#[derive(Debug, Error)]
pub enum BakeStoreError {
    /// The file as a tensor file: unreadable, foreign, another version, damaged, or without
    /// a field or tensor the bake needs.
    #[error(transparent)]
    File(#[from] TensorFileError),
    /// A bake this format cannot hold.
    #[error("{path}: cannot store this bake: {reason}")]
    Unsupported {
        /// The bake file.
        path: PathBuf,
        /// What the format cannot hold.
        reason: String,
    },
    /// Tensors that are each well-formed but do not make a bake together.
    #[error("{path}: inconsistent bake: {reason}")]
    Inconsistent {
        /// The bake file.
        path: PathBuf,
        /// What does not fit together.
        reason: String,
    },
    /// The weave file to check the bake against could not be read.
    #[error("{path}: {source}")]
    Weave {
        /// The weave file.
        path: PathBuf,
        /// What reading it (or the draft it names) reported.
        source: Box<crate::weave::WeaveError>,
    },
    /// The weave file has changed since the bake was made (fingerprints differ).
    #[error(
        "{path}: stale bake: made from {made_from} with fingerprint {stored}, but {weave} now gives {current}; bake it again"
    )]
    Stale {
        /// The bake file.
        path: PathBuf,
        /// The weave file named in the bake.
        made_from: String,
        /// The weave file the bake was checked against.
        weave: PathBuf,
        /// The fingerprint stored in the bake.
        stored: String,
        /// The fingerprint the weave file gives now.
        current: String,
    },
}

impl Bake {
    /// The sun position labelled `label`.
    pub fn time(&self, label: &str) -> Option<&BakedTime> {
        self.times.iter().find(|t| t.label == label)
    }

    /// Yarns of the weave (baked or sharing a representative's tables).
    pub fn yarns(&self) -> usize {
        self.times.first().map_or(0, |t| t.lighting.yarns.len())
    }

    /// Bytes the lighting occupies in the file's tensors.
    pub fn tensor_bytes(&self) -> usize {
        tensors(self).iter().map(|t| t.bytes.len()).sum()
    }
}

/// The file's tensors of `bake` (in any order: the writer sorts them).
fn tensors(bake: &Bake) -> Vec<Tensor> {
    let mut out = Vec::from(surface_tensors(&bake.times[0].lighting.yarns));
    for (i, t) in bake.times.iter().enumerate() {
        out.extend(time_tensors(i, &t.lighting, &t.repeat));
    }
    out
}

/// What each yarn has under every sun alike: `yarn_length_mm` and `phong`.
fn surface_tensors(yarns: &[YarnLighting]) -> [Tensor; 2] {
    let surfaces: Vec<YarnSurface> = yarns
        .iter()
        .map(|y| YarnSurface {
            length_mm: y.length_mm,
            phong: y.phong,
        })
        .collect();
    surfaces_tensors(&surfaces)
}

/// `yarn_length_mm` and `phong` of `surfaces`, one per yarn.
pub(super) fn surfaces_tensors(surfaces: &[YarnSurface]) -> [Tensor; 2] {
    let lengths: Vec<f64> = surfaces.iter().map(|y| y.length_mm).collect();
    let phong: Vec<f64> = surfaces
        .iter()
        .flat_map(|y| {
            let p = &y.phong;
            [p.kd[0], p.kd[1], p.kd[2], p.ks, p.exponent]
        })
        .collect();
    [
        Tensor::f64s("yarn_length_mm", vec![surfaces.len()], &lengths),
        Tensor::f64s("phong", vec![surfaces.len(), 5], &phong),
    ]
}

/// `t{i}.yarn_representative` of sun position `i`, written only when some yarn uses another's
/// tables.
pub(super) fn repeat_tensor(i: usize, repeat: &RepeatClasses) -> Option<Tensor> {
    let table = repeat.table();
    (0..table.len())
        .any(|j| !repeat.is_representative(j))
        .then(|| {
            let bytes = table
                .iter()
                .flat_map(|&r| (r as u32).to_le_bytes())
                .collect();
            Tensor::new(
                format!("t{i}.yarn_representative"),
                Dtype::U32,
                vec![table.len()],
                bytes,
            )
        })
}

/// Sun position `i`: the sun's direction and irradiance, its repeat classes and each
/// representative's tables.
fn time_tensors(i: usize, lighting: &BakedLighting, repeat: &RepeatClasses) -> Vec<Tensor> {
    let mut out = vec![
        Tensor::f64s(format!("t{i}.to_sun"), vec![3], &lighting.to_sun.to_array()),
        Tensor::f64s(format!("t{i}.irradiance"), vec![3], &lighting.irradiance),
    ];
    out.extend(repeat_tensor(i, repeat));
    for (j, yarn) in lighting.yarns.iter().enumerate() {
        if repeat.is_representative(j) {
            out.extend(yarn_tensors(&format!("t{i}.y{j}"), yarn));
        }
    }
    out
}

/// One yarn's tables under one sun: `{prefix}.S`, `.L2` (and `.L2_lobes`), `.L3`.
pub(super) fn yarn_tensors(prefix: &str, yarn: &YarnLighting) -> Vec<Tensor> {
    let (shadow, l2, l3) = (&yarn.shadow, &yarn.l2, &yarn.l3);
    let s = shadow
        .values()
        .iter()
        .map(|&s| (s.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect();
    let (mean, lobes) = split_l2(l2, LOBE_CHANNELS);
    let mut out = vec![
        Tensor::new(
            format!("{prefix}.S"),
            Dtype::U8,
            vec![shadow.nv(), shadow.nu()],
            s,
        ),
        Tensor::new(
            format!("{prefix}.L2"),
            Dtype::F16,
            vec![l2.nv(), l2.nu(), 3],
            rgb16(&mean),
        ),
        Tensor::new(
            format!("{prefix}.L3"),
            Dtype::F16,
            vec![l3.nv(), l3.nu(), 3],
            rgb16(l3.values()),
        ),
    ];
    if let Some(sky) = &yarn.sky {
        out.push(Tensor::new(
            format!("{prefix}.sky_E"),
            Dtype::F16,
            vec![sky.nv(), sky.nu(), 3],
            rgb16(sky.irradiance()),
        ));
        out.push(Tensor::new(
            format!("{prefix}.sky_open"),
            Dtype::U8,
            vec![sky.nv(), sky.nu()],
            sky.openness().iter().map(|&o| openness_byte(o)).collect(),
        ));
    }
    if let Some(lobes) = lobes {
        let mut shape = vec![l2.nv(), l2.nu(), l2.basis().len() - 1];
        if LOBE_CHANNELS == LobeChannels::PerChannel {
            shape.push(3);
        }
        out.push(Tensor::new(
            format!("{prefix}.L2_lobes"),
            Dtype::I8,
            shape,
            lobes,
        ));
    }
    out
}

/// RGB values as f16 bytes.
fn rgb16(values: &[[f32; 3]]) -> Vec<u8> {
    values
        .iter()
        .flatten()
        .flat_map(|&x| f16::from_f32(x).to_le_bytes())
        .collect()
}

/// Steps of a stored lobe ratio: `c_k / (b_k c_0)` ∈ [−1, 1] as an i8.
const LOBE_STEPS: f32 = 127.0;

/// How L2's exit lobes are stored: one ratio per channel, or one for all three channels
/// (the exit shape of the channel-summed L2; a third of the bytes).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LobeChannels {
    /// One lobe ratio table per RGB channel.
    PerChannel,
    /// One lobe ratio table shared by the three channels.
    Shared,
}

/// What the bake writes: one lobe for the three channels. Per channel, a yarn's singly
/// scattered channels (low albedo) keep their own exit lobes, which gave a green yarn's red and
/// blue L2 3 % less from above; but on the paper's scene per-channel lobes follow F's noise
/// (their 1024² crops up to 2.4 points darker at 16 384 photons than at 4096, where shared
/// lobes move less than 1) and at 16 384 photons they are 0.006–0.011 worse per pixel than
/// shared ones (`docs/bench/bias.md`). Shared lobes also keep the paper's two-sun bake at
/// 5.3 MB against 7.9 MB.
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
pub(super) fn l2_basis(bake: &Bake) -> ExitBasis {
    bake.times
        .first()
        .and_then(|t| t.lighting.yarns.first())
        .map_or(ExitBasis::LAMBERTIAN, |y| y.l2.basis())
}

/// Writes `bake` to `path` atomically; returns the file's size in bytes.
pub fn save(path: &Path, bake: &Bake) -> Result<usize, BakeStoreError> {
    if bake.times.is_empty() {
        return Err(BakeStoreError::Unsupported {
            path: path.to_owned(),
            reason: "a bake of no sun position".into(),
        });
    }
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
    Ok(tensor_file::write(
        path,
        FILE_FORMAT,
        &metadata(bake),
        tensors(bake),
    )?)
}

/// The bake's own metadata fields (the writer adds the format's).
fn metadata(bake: &Bake) -> [(&'static str, String); 5] {
    let times: Vec<serde_json::Value> = bake
        .times
        .iter()
        .map(|t| serde_json::json!({ "label": t.label, "sun": t.sun }))
        .collect();
    [
        ("fingerprint", bake.fingerprint.clone()),
        ("weave", bake.weave.clone()),
        (
            "params",
            serde_json::to_string(&bake.params).expect("params serialise"),
        ),
        ("times", serde_json::Value::Array(times).to_string()),
        ("l2_exit_basis", l2_basis(bake).name()),
    ]
}

/// Reads and checks a bake file.
pub fn load(path: &Path) -> Result<Bake, BakeStoreError> {
    decode(TensorFile::open(path, FILE_FORMAT)?)
}

/// Checks and decodes `bytes` as a bake file read from `path` (named in errors only): what
/// [`load`] does once the file is read.
pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<Bake, BakeStoreError> {
    decode(TensorFile::from_bytes(path, bytes, FILE_FORMAT)?)
}

fn decode(file: TensorFile) -> Result<Bake, BakeStoreError> {
    let header = read_header(&file)?;
    let surfaces = read_surfaces(&file)?;
    let times = header
        .times
        .iter()
        .enumerate()
        .map(|(i, entry)| read_time(&file, i, entry, &surfaces, &header))
        .collect::<Result<_, _>>()?;
    let bake = Bake {
        fingerprint: header.fingerprint,
        weave: header.weave,
        params: header.params,
        times,
    };
    check_fingerprint(&file, &bake)?;
    Ok(bake)
}

/// The stored fingerprint's parts past the weave's are those this build computes from the
/// file's own parameters and suns, with the solid its backend names today: a bake whose
/// backend now names another solid, or whose header no longer gives its fingerprint, is
/// refused with the part that differs.
fn check_fingerprint(file: &TensorFile, bake: &Bake) -> Result<(), BakeStoreError> {
    let suns: Vec<super::SunPosition> = bake.times.iter().map(|t| t.sun.clone()).collect();
    let computed = super::fingerprint(&[], &bake.params, &suns);
    let stored_parts = bake.fingerprint.split(';').skip(1);
    for (stored, computed) in stored_parts.zip(computed.split(';').skip(1)) {
        if stored != computed {
            return Err(inconsistent(
                file,
                format!("fingerprint: stored `{stored}`, its header gives `{computed}`"),
            ));
        }
    }
    if bake.fingerprint.split(';').count() != computed.split(';').count() {
        return Err(inconsistent(
            file,
            format!(
                "fingerprint `{}` has not the parts of `{computed}`",
                bake.fingerprint
            ),
        ));
    }
    Ok(())
}

/// The bake's metadata, beyond the format's own fields.
struct Header {
    fingerprint: String,
    weave: String,
    params: BakeParams,
    /// Per sun position, `{label, sun}` as [`save`] wrote it.
    times: Vec<serde_json::Value>,
    l2_basis: ExitBasis,
}

fn read_header(file: &TensorFile) -> Result<Header, TensorFileError> {
    let basis_name = file.field("l2_exit_basis")?;
    let l2_basis = ExitBasis::from_name(basis_name)
        .filter(|b| b.ratio_bounds().is_some())
        .ok_or_else(|| file.field_error("l2_exit_basis", format!("unknown basis {basis_name}")))?;
    let times: Vec<serde_json::Value> = file.json_field("times")?;
    // A bake is of at least one sun position: an empty list would render nothing and exit 0.
    if times.is_empty() {
        return Err(file.field_error("times", "no sun position"));
    }
    Ok(Header {
        fingerprint: file.field("fingerprint")?.to_owned(),
        weave: file.field("weave")?.to_owned(),
        params: file.json_field("params")?,
        times,
        l2_basis,
    })
}

/// What a yarn has under every sun alike.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct YarnSurface {
    pub(super) length_mm: f64,
    pub(super) phong: Phong,
}

/// `yarn_length_mm` and `phong`, one per yarn.
pub(super) fn read_surfaces(file: &TensorFile) -> Result<Vec<YarnSurface>, TensorFileError> {
    let lengths = file.tensor("yarn_length_mm", Dtype::F64)?;
    let &[yarns] = lengths.shape() else {
        return Err(lengths.shape_error("[yarns]"));
    };
    let phong = file.tensor_shaped("phong", Dtype::F64, &[yarns, 5])?.f64s();
    let surfaces = lengths
        .f64s()
        .into_iter()
        .zip(phong.chunks_exact(5))
        .map(|(length_mm, p)| YarnSurface {
            length_mm,
            phong: Phong {
                kd: [p[0], p[1], p[2]],
                ks: p[3],
                exponent: p[4],
            },
        })
        .collect();
    Ok(surfaces)
}

/// Which yarn's tables each yarn uses under sun position `i`: `t{i}.yarn_representative`, or
/// each its own without it.
pub(super) fn read_repeat(
    file: &TensorFile,
    i: usize,
    yarns: usize,
) -> Result<RepeatClasses, BakeStoreError> {
    let name = format!("t{i}.yarn_representative");
    let Some(table) = file.optional_tensor(&name, Dtype::U32)? else {
        return Ok(RepeatClasses::unshared(yarns));
    };
    let table = table.expect_shape(&[yarns])?.u32s();
    RepeatClasses::from_table(table.into_iter().map(|r| r as usize).collect())
        .ok_or_else(|| inconsistent(file, format!("{name} names a yarn that is not baked")))
}

/// Sun position `i`: its `times` entry and tensors `t{i}.*`.
fn read_time(
    file: &TensorFile,
    i: usize,
    entry: &serde_json::Value,
    surfaces: &[YarnSurface],
    header: &Header,
) -> Result<BakedTime, BakeStoreError> {
    let repeat = read_repeat(file, i, surfaces.len())?;
    let tables = Tables {
        l2_basis: header.l2_basis,
        sky: header.params.sky.is_some(),
    };
    let v3 = |name: &str| -> Result<[f64; 3], TensorFileError> {
        let t = file.tensor_shaped(&format!("t{i}.{name}"), Dtype::F64, &[3])?;
        Ok(t.f64s().try_into().expect("shape [3]"))
    };
    let (to_sun, irradiance) = (DVec3::from_array(v3("to_sun")?), v3("irradiance")?);
    let mut yarns: Vec<YarnLighting> = Vec::with_capacity(surfaces.len());
    for (j, surface) in surfaces.iter().enumerate() {
        let rep = repeat.representative(j);
        let yarn = if rep == j {
            read_yarn(file, &format!("t{i}.y{j}"), surface, tables)?
        } else {
            // The tables are the representative's, the surface this yarn's own.
            YarnLighting {
                length_mm: surface.length_mm,
                phong: surface.phong,
                ..yarns[rep].clone()
            }
        };
        yarns.push(yarn);
    }
    let sun: super::SunPosition = serde_json::from_value(entry["sun"].clone())
        .map_err(|e| file.field_error("times", format!("sun {i}: {e}")))?;
    let sky = sky_over(&header.params, &sun).map_err(|e| file.field_error("params", e))?;
    Ok(BakedTime {
        label: entry["label"].as_str().unwrap_or_default().to_owned(),
        sun,
        repeat,
        lighting: BakedLighting {
            to_sun,
            irradiance,
            sky,
            yarns,
        },
    })
}

/// The sky of a bake's `params` over sun position `sun`, as the bake made it; `None` for a
/// bake of the sun alone.
pub(super) fn sky_over(
    params: &BakeParams,
    sun: &super::SunPosition,
) -> Result<Option<crate::light::sky::Sky>, String> {
    params
        .sky
        .as_ref()
        .map(|p| p.over(sun))
        .transpose()
        .map_err(|e| e.to_string())
}

/// What a yarn's tables hold in a file: L2's exit basis, and whether there are sky tables.
#[derive(Clone, Copy, Debug)]
pub(super) struct Tables {
    pub(super) l2_basis: ExitBasis,
    pub(super) sky: bool,
}

/// One yarn's tables under one sun (`{prefix}.S`, `.L2`, `.L3`, and with a sky `.sky_E`,
/// `.sky_open`) on its surface.
pub(super) fn read_yarn(
    file: &TensorFile,
    prefix: &str,
    surface: &YarnSurface,
    tables: Tables,
) -> Result<YarnLighting, BakeStoreError> {
    let s = file.tensor(&format!("{prefix}.S"), Dtype::U8)?;
    let &[nv, nu] = s.shape() else {
        return Err(s.shape_error("[nv, nu]").into());
    };
    let values = s.bytes().iter().map(|&b| f32::from(b) / 255.0).collect();
    let shadow = ShadowMask::from_values(nu, nv, values)
        .map_err(|e| inconsistent(file, format!("{prefix}.S: {e}")))?;
    let l2 = read_grid(file, &format!("{prefix}.L2"), tables.l2_basis)?;
    let sky = match tables.sky {
        true => Some(read_sky(file, prefix, l2.nu(), l2.nv())?),
        false => None,
    };
    Ok(YarnLighting {
        length_mm: surface.length_mm,
        phong: surface.phong,
        shadow: Arc::new(shadow),
        l2: Arc::new(l2),
        l3: Arc::new(read_grid(
            file,
            &format!("{prefix}.L3"),
            ExitBasis::LAMBERTIAN,
        )?),
        sky: sky.map(Arc::new),
    })
}

/// `{prefix}.sky_E` and `.sky_open`, on the L2 grid of `nu × nv` cells.
fn read_sky(
    file: &TensorFile,
    prefix: &str,
    nu: usize,
    nv: usize,
) -> Result<SkyExposure, BakeStoreError> {
    let e = file.tensor_shaped(&format!("{prefix}.sky_E"), Dtype::F16, &[nv, nu, 3])?;
    let irradiance = e
        .f16s_as_f32()
        .chunks_exact(3)
        .map(|c| [c[0], c[1], c[2]])
        .collect();
    let open = file.tensor_shaped(&format!("{prefix}.sky_open"), Dtype::U8, &[nv, nu])?;
    let openness = open.bytes().iter().map(|&b| f32::from(b) / 255.0).collect();
    SkyExposure::from_values(nu, nv, irradiance, openness)
        .map_err(|e| inconsistent(file, format!("{prefix}: {e}")))
}

/// A radiance grid: `name` (f16 `[nv, nu, 3]`, the first coefficient) and, on a basis of
/// more than one function, the other coefficients' ratios `{name}_lobes`.
fn read_grid(
    file: &TensorFile,
    name: &str,
    basis: ExitBasis,
) -> Result<RadianceGrid, BakeStoreError> {
    let t = file.tensor(name, Dtype::F16)?;
    let &[nv, nu, 3] = t.shape() else {
        return Err(t.shape_error("[nv, nu, 3]").into());
    };
    let values = t.f16s_as_f32();
    let mean: Vec<[f32; 3]> = values.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let (lobes, channels) = if basis.len() > 1 {
        let (lobes, channels) =
            read_lobes(file, &format!("{name}_lobes"), [nv, nu, basis.len() - 1])?;
        (Some(lobes), channels)
    } else {
        (None, LobeChannels::Shared)
    };
    let coefficients = join_l2(basis, &mean, lobes, channels);
    RadianceGrid::with_basis(nu, nv, basis, coefficients)
        .map_err(|e| inconsistent(file, format!("{name}: {e}")))
}

/// The lobe ratios `name` over `cells`; their last axis tells per-channel ratios from
/// shared ones.
fn read_lobes<'a>(
    file: &'a TensorFile,
    name: &str,
    cells: [usize; 3],
) -> Result<(&'a [u8], LobeChannels), TensorFileError> {
    let t = file.tensor(name, Dtype::I8)?;
    let channels = if t.shape() == [cells[0], cells[1], cells[2], 3] {
        LobeChannels::PerChannel
    } else if t.shape() == cells {
        LobeChannels::Shared
    } else {
        return Err(t.shape_error(format!("{cells:?} or {cells:?} × 3")));
    };
    Ok((t.bytes(), channels))
}

pub(super) fn inconsistent(file: &TensorFile, reason: impl Into<String>) -> BakeStoreError {
    BakeStoreError::Inconsistent {
        path: file.path().to_owned(),
        reason: reason.into(),
    }
}

/// Reads the bake at `path` and checks it still matches the weave file at `weave`
/// ([`check_weave`]).
pub fn load_for_weave(path: &Path, weave: &Path) -> Result<Bake, BakeStoreError> {
    let bake = load(path)?;
    check_weave(&bake, path, weave)?;
    Ok(bake)
}

/// Checks that `bake` (read from `path`) still matches the weave file at `weave`: the same
/// weave bytes give the same weave part of the fingerprint ([`super::weave_fingerprint`]);
/// anything else is refused as stale.
pub fn check_weave(bake: &Bake, path: &Path, weave: &Path) -> Result<(), BakeStoreError> {
    let bytes = crate::weave::source_bytes(weave).map_err(|source| BakeStoreError::Weave {
        path: weave.to_owned(),
        source: Box::new(source),
    })?;
    let current = super::weave_fingerprint(&bytes);
    if bake.fingerprint.split(';').next() != Some(current.as_str()) {
        return Err(BakeStoreError::Stale {
            path: path.to_owned(),
            made_from: bake.weave.clone(),
            weave: weave.to_owned(),
            stored: bake.fingerprint.clone(),
            current,
        });
    }
    Ok(())
}
