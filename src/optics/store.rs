//! F on disk: a tensor file ([`crate::tensor_file`], readable with `safetensors.numpy.load_file`) whose
//! `__metadata__` says what it is, how it was made and how to check it.
//!
//! Tensors: `F` and `F_se` (f32, `[θ_l, φ_l, θ_v, φ_v, Δu, Δv, channel]`, 1/(mm² sr), with an
//! entry axis `e` first for a flattened yarn, as the metadata's `axes` says); the bin
//! edges `theta_l_edges_rad`, `phi_l_edges_rad`, `theta_v_edges_rad`, `phi_v_edges_rad`,
//! `du_edges` (fraction of the circumference: cells centred on the offsets `k / du`, F at each
//! the mean from one cell around the yarn to another, see [`super::grid`]), `dv_edges_mm`
//! (f64); per incident cell
//! `reflected`, `transmitted`, `absorbed`, `outside_support`, `unscattered` (f64,
//! `[θ_l, φ_l, channel]`, `e` first for a flattened yarn) and
//! `specular` (f64, `[θ_l, φ_l]`, likewise).
//!
//! Metadata: `format` = `weavelight.bssrdf`, `format_version`, `params` (JSON of
//! [`BssrdfParams`]: medium, radius, grid sizes, photons per direction, seed), `dv_max_mm`,
//! `axes`, `units`, and the `checksum` of [`crate::tensor_file`] over every other field and
//! every tensor. Loading checks all of these; a file for other parameters is refused, not reused.

use super::grid::{Axes, BssrdfGrid, BssrdfParams};
use crate::tensor_file::{self, Dtype, Format, Tensor, TensorFile, TensorFileError};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// The metadata's `format` of a F file.
pub const FORMAT: &str = "weavelight.bssrdf";
/// 4: F's Δu holds the kernel between cells (`optics::grid`), not a histogram of offsets; 3: the
/// checksum covers the header too; 2: F without the unscattered beam, which has its own
/// tensor `unscattered`.
pub const FORMAT_VERSION: u32 = 4;
const FILE_FORMAT: Format = Format {
    name: FORMAT,
    version: FORMAT_VERSION,
};
const AXES: &str = "theta_l,phi_l,theta_v,phi_v,du,dv,channel";
/// The axes of a flattened yarn's F, whose first is where light enters.
const ENTRY_AXES: &str = "entry,theta_l,phi_l,theta_v,phi_v,du,dv,channel";

/// The shapes of F and of its per-cell tallies and specular part: a round yarn's without an
/// entry axis (the file of the paper's 7-D F), a flattened one's with it first.
fn shapes(grid: &BssrdfGrid) -> [Vec<usize>; 3] {
    let d = grid.dims();
    let entry: Vec<usize> = match grid.entry_cells() {
        1 => Vec::new(),
        n => vec![n],
    };
    let with = |rest: &[usize]| [entry.as_slice(), rest].concat();
    [with(&d), with(&[d[0], d[1], 3]), with(&[d[0], d[1]])]
}
/// F, F_se, the six bin edges and the six per-cell tallies.
const TENSOR_COUNT: usize = 14;

/// Why a file of F could not be written or read.
#[derive(Debug, Error)]
pub enum StoreError {
    /// The file as a tensor file: unreadable, foreign, another version, damaged, or without
    /// a field or tensor of the right dtype and shape.
    #[error(transparent)]
    File(#[from] TensorFileError),
    /// Tensors and parameters that are each well-formed but do not make one grid.
    #[error("{path}: inconsistent contents: {reason}")]
    Inconsistent {
        /// The F file.
        path: PathBuf,
        /// What does not fit together.
        reason: String,
    },
    /// The file holds an F made with other parameters than those asked for.
    #[error("{path}: made with other parameters than asked for: {differences}")]
    ParamsMismatch {
        /// The file.
        path: PathBuf,
        /// The parameters that differ, for the message.
        differences: String,
    },
}

/// The bin edges' tensors, which the grid's parameters determine.
fn edges(axes: &Axes) -> [(&'static str, &Vec<f64>); 6] {
    [
        ("du_edges", &axes.du),
        ("dv_edges_mm", &axes.dv),
        ("phi_l_edges_rad", &axes.phi_l),
        ("phi_v_edges_rad", &axes.phi_v),
        ("theta_l_edges_rad", &axes.theta_l),
        ("theta_v_edges_rad", &axes.theta_v),
    ]
}

/// The tensors of `grid`.
fn tensors(grid: &BssrdfGrid) -> Vec<Tensor> {
    let [d, cells, incident] = shapes(grid);
    let mut t = vec![
        Tensor::f32s("F", d.clone(), &grid.f),
        Tensor::f32s("F_se", d.clone(), &grid.f_se),
        Tensor::f64s("absorbed", cells.clone(), &grid.absorbed),
        Tensor::f64s("outside_support", cells.clone(), &grid.outside_support),
        Tensor::f64s("reflected", cells.clone(), &grid.reflected),
        Tensor::f64s("transmitted", cells.clone(), &grid.transmitted),
        Tensor::f64s("unscattered", cells, &grid.unscattered),
        Tensor::f64s("specular", incident, &grid.specular),
    ];
    for (name, values) in edges(&grid.axes()) {
        t.push(Tensor::f64s(name, vec![values.len()], values));
    }
    t
}

/// Writes `grid` to `path` atomically.
pub fn save(path: &Path, grid: &BssrdfGrid) -> Result<(), StoreError> {
    let units = serde_json::json!({
        "F": "1/(mm^2 sr)", "theta": "rad", "phi": "rad", "du": "fraction of circumference",
        "dv": "mm", "radius_mm": "mm", "tau_per_mm": "1/mm", "fractions": "of incident power",
    });
    let metadata = [
        (
            "params",
            serde_json::to_string(&grid.params).expect("params serialise"),
        ),
        ("dv_max_mm", grid.dv_max_mm.to_string()),
        (
            "axes",
            if grid.entry_cells() > 1 {
                ENTRY_AXES
            } else {
                AXES
            }
            .to_owned(),
        ),
        ("units", units.to_string()),
    ];
    tensor_file::write(path, FILE_FORMAT, &metadata, tensors(grid))?;
    Ok(())
}

/// Reads and checks a file written by [`save`].
pub fn load(path: &Path) -> Result<BssrdfGrid, StoreError> {
    decode(TensorFile::open(path, FILE_FORMAT)?)
}

/// Checks and decodes `bytes` as an F file read from `path` (named in errors only): what
/// [`load`] does once the file is read.
pub fn from_bytes(path: &Path, bytes: Vec<u8>) -> Result<BssrdfGrid, StoreError> {
    decode(TensorFile::from_bytes(path, bytes, FILE_FORMAT)?)
}

fn decode(file: TensorFile) -> Result<BssrdfGrid, StoreError> {
    let grid = read_header(&file)?;
    if file.tensor_count() != TENSOR_COUNT {
        return Err(inconsistent(
            &file,
            format!("{} tensors, expected {TENSOR_COUNT}", file.tensor_count()),
        ));
    }
    check_edges(&file, &grid.axes())?;
    read_tensors(&file, grid)
}

/// The grid the metadata describes (its parameters, checked, and the half-width of its Δv
/// range), its values still empty.
fn read_header(file: &TensorFile) -> Result<BssrdfGrid, StoreError> {
    let params: BssrdfParams = file.json_field("params")?;
    params
        .validate()
        .map_err(|e| inconsistent(file, format!("params: {e}")))?;
    let dv_max_mm: f64 = file
        .field("dv_max_mm")?
        .parse()
        .map_err(|e| file.field_error("dv_max_mm", e))?;
    Ok(BssrdfGrid {
        params,
        dv_max_mm,
        f: Vec::new(),
        f_se: Vec::new(),
        reflected: Vec::new(),
        transmitted: Vec::new(),
        absorbed: Vec::new(),
        outside_support: Vec::new(),
        unscattered: Vec::new(),
        specular: Vec::new(),
    })
}

/// The stored bin edges are those the parameters describe.
fn check_edges(file: &TensorFile, axes: &Axes) -> Result<(), StoreError> {
    for (name, want) in edges(axes) {
        if &file.tensor_shaped(name, Dtype::F64, &[want.len()])?.f64s() != want {
            return Err(inconsistent(
                file,
                format!("`{name}` differs from the grid its params describe"),
            ));
        }
    }
    Ok(())
}

/// `grid` filled with F and the per-cell tallies, each of the shape its parameters give.
fn read_tensors(file: &TensorFile, grid: BssrdfGrid) -> Result<BssrdfGrid, StoreError> {
    let [d, cells, incident] = shapes(&grid);
    let f32s = |name: &str| -> Result<Vec<f32>, TensorFileError> {
        Ok(file.tensor_shaped(name, Dtype::F32, &d)?.f32s())
    };
    let f64s = |name: &str, shape: &[usize]| -> Result<Vec<f64>, TensorFileError> {
        Ok(file.tensor_shaped(name, Dtype::F64, shape)?.f64s())
    };
    Ok(BssrdfGrid {
        f: f32s("F")?,
        f_se: f32s("F_se")?,
        reflected: f64s("reflected", &cells)?,
        transmitted: f64s("transmitted", &cells)?,
        absorbed: f64s("absorbed", &cells)?,
        outside_support: f64s("outside_support", &cells)?,
        unscattered: f64s("unscattered", &cells)?,
        specular: f64s("specular", &incident)?,
        ..grid
    })
}

fn inconsistent(file: &TensorFile, reason: String) -> StoreError {
    StoreError::Inconsistent {
        path: file.path().to_owned(),
        reason,
    }
}

/// Reads the file at `path` and checks it was made with exactly `params`.
pub fn load_expecting(path: &Path, params: &BssrdfParams) -> Result<BssrdfGrid, StoreError> {
    let grid = load(path)?;
    if &grid.params != params {
        return Err(StoreError::ParamsMismatch {
            path: path.to_owned(),
            differences: describe_differences(&grid.params, params),
        });
    }
    Ok(grid)
}

/// `field: file value ≠ asked value` for every leaf that differs.
fn describe_differences(found: &BssrdfParams, asked: &BssrdfParams) -> String {
    fn walk(prefix: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                for (k, va) in x {
                    let vb = y.get(k).unwrap_or(&serde_json::Value::Null);
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, va, vb, out);
                }
            }
            _ if a != b => out.push(format!("{prefix}: file {a} ≠ asked {b}")),
            _ => {}
        }
    }
    let (a, b) = (
        serde_json::to_value(found).unwrap(),
        serde_json::to_value(asked).unwrap(),
    );
    let mut out = Vec::new();
    walk("", &a, &b, &mut out);
    out.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tensor_count_is_that_of_the_tensors_written() {
        let params = BssrdfParams::smallest(1);
        let (grid, _) = BssrdfGrid::bake(&params, || {}).unwrap();
        assert_eq!(tensors(&grid).len(), TENSOR_COUNT);
    }
}
