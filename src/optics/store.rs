//! F on disk: a safetensors file (readable with `safetensors.numpy.load_file`) whose
//! `__metadata__` says what it is, how it was made and how to check it.
//!
//! Tensors: `F` and `F_se` (f32, `[θ_l, φ_l, θ_v, φ_v, Δu, Δv, channel]`, 1/(mm² sr)); the bin
//! edges `theta_l_edges_rad`, `phi_l_edges_rad`, `theta_v_edges_rad`, `phi_v_edges_rad`,
//! `du_edges` (fraction of the circumference), `dv_edges_mm` (f64); per incident cell
//! `reflected`, `transmitted`, `absorbed`, `outside_support`, `unscattered` (f64,
//! `[θ_l, φ_l, channel]`) and
//! `specular` (f64, `[θ_l, φ_l]`).
//!
//! Metadata: `format` = `weavelight.bssrdf`, `format_version`, `params` (JSON of
//! [`BssrdfParams`]: medium, radius, grid sizes, photons per direction, seed), `dv_max_mm`,
//! `axes`, `units`, and `checksum` = `crc32:` + the CRC-32 of every tensor's name and bytes in
//! name order. Loading checks all of these; a file for other parameters is refused, not reused.

use super::grid::{Axes, BssrdfGrid, BssrdfParams};
use safetensors::tensor::{Dtype, SafeTensors, TensorView};
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use thiserror::Error;

pub const FORMAT: &str = "weavelight.bssrdf";
/// 2: F without the unscattered beam, which has its own tensor `unscattered`.
pub const FORMAT_VERSION: u32 = 2;
const AXES: &str = "theta_l,phi_l,theta_v,phi_v,du,dv,channel";

/// Why a file of F could not be written or read.
#[derive(Debug, Error)]
pub enum StoreError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{path}: not a safetensors file or damaged ({reason})")]
    Container { path: PathBuf, reason: String },
    #[error("{path}: not a weavelight BSSRDF file ({reason})")]
    Foreign { path: PathBuf, reason: String },
    #[error("{path}: format version {found}, this build reads version {FORMAT_VERSION}")]
    Version { path: PathBuf, found: String },
    #[error(
        "{path}: checksum mismatch (stored {stored}, computed {computed}): the file is corrupted"
    )]
    Checksum {
        path: PathBuf,
        stored: String,
        computed: String,
    },
    #[error("{path}: inconsistent contents: {reason}")]
    Inconsistent { path: PathBuf, reason: String },
    #[error("{path}: made with other parameters than asked for: {differences}")]
    ParamsMismatch { path: PathBuf, differences: String },
}

fn f32_bytes(v: &[f32]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

fn f64_bytes(v: &[f64]) -> Vec<u8> {
    v.iter().flat_map(|x| x.to_le_bytes()).collect()
}

/// The tensors of `grid`: (name, dtype, shape, little-endian bytes), in name order.
fn tensors(grid: &BssrdfGrid) -> Vec<(&'static str, Dtype, Vec<usize>, Vec<u8>)> {
    let d = grid.dims();
    let axes = grid.axes();
    let cells = vec![d[0], d[1], 3];
    let mut t = vec![
        ("F", Dtype::F32, d.to_vec(), f32_bytes(&grid.f)),
        ("F_se", Dtype::F32, d.to_vec(), f32_bytes(&grid.f_se)),
        (
            "absorbed",
            Dtype::F64,
            cells.clone(),
            f64_bytes(&grid.absorbed),
        ),
        (
            "du_edges",
            Dtype::F64,
            vec![axes.du.len()],
            f64_bytes(&axes.du),
        ),
        (
            "dv_edges_mm",
            Dtype::F64,
            vec![axes.dv.len()],
            f64_bytes(&axes.dv),
        ),
        (
            "outside_support",
            Dtype::F64,
            cells.clone(),
            f64_bytes(&grid.outside_support),
        ),
        (
            "phi_l_edges_rad",
            Dtype::F64,
            vec![axes.phi_l.len()],
            f64_bytes(&axes.phi_l),
        ),
        (
            "phi_v_edges_rad",
            Dtype::F64,
            vec![axes.phi_v.len()],
            f64_bytes(&axes.phi_v),
        ),
        (
            "reflected",
            Dtype::F64,
            cells.clone(),
            f64_bytes(&grid.reflected),
        ),
        (
            "specular",
            Dtype::F64,
            vec![d[0], d[1]],
            f64_bytes(&grid.specular),
        ),
        (
            "theta_l_edges_rad",
            Dtype::F64,
            vec![axes.theta_l.len()],
            f64_bytes(&axes.theta_l),
        ),
        (
            "theta_v_edges_rad",
            Dtype::F64,
            vec![axes.theta_v.len()],
            f64_bytes(&axes.theta_v),
        ),
        (
            "transmitted",
            Dtype::F64,
            cells.clone(),
            f64_bytes(&grid.transmitted),
        ),
        (
            "unscattered",
            Dtype::F64,
            cells,
            f64_bytes(&grid.unscattered),
        ),
    ];
    t.sort_by_key(|x| x.0);
    t
}

/// Writes `grid` to `path` atomically.
pub fn save(path: &Path, grid: &BssrdfGrid) -> Result<(), StoreError> {
    let tensors = tensors(grid);
    let sum = crate::tensor_file::checksum(tensors.iter().map(|t| (t.0, t.3.as_slice())));
    let units = serde_json::json!({
        "F": "1/(mm^2 sr)", "theta": "rad", "phi": "rad", "du": "fraction of circumference",
        "dv": "mm", "radius_mm": "mm", "tau_per_mm": "1/mm", "fractions": "of incident power",
    });
    let metadata: HashMap<String, String> = [
        ("format", FORMAT.to_owned()),
        ("format_version", FORMAT_VERSION.to_string()),
        (
            "params",
            serde_json::to_string(&grid.params).expect("params serialise"),
        ),
        ("dv_max_mm", grid.dv_max_mm.to_string()),
        ("axes", AXES.to_owned()),
        ("units", units.to_string()),
        ("checksum", sum),
    ]
    .into_iter()
    .map(|(k, v)| (k.to_owned(), v))
    .collect();
    let bytes =
        crate::tensor_file::serialize(&tensors, metadata).map_err(|e| StoreError::Container {
            path: path.to_owned(),
            reason: e.to_string(),
        })?;
    crate::io::write_bytes_atomically(path, &bytes).map_err(|source| StoreError::Io {
        path: path.to_owned(),
        source,
    })
}

/// Reads and checks a file written by [`save`].
pub fn load(path: &Path) -> Result<BssrdfGrid, StoreError> {
    let bytes = std::fs::read(path).map_err(|source| StoreError::Io {
        path: path.to_owned(),
        source,
    })?;
    let p = || path.to_owned();
    let st = SafeTensors::deserialize(&bytes).map_err(|e| StoreError::Container {
        path: p(),
        reason: e.to_string(),
    })?;
    let (_, header) = SafeTensors::read_metadata(&bytes).map_err(|e| StoreError::Container {
        path: p(),
        reason: e.to_string(),
    })?;
    let meta = header.metadata().clone().unwrap_or_default();
    let field = |key: &str| {
        meta.get(key).ok_or_else(|| StoreError::Foreign {
            path: p(),
            reason: format!("no `{key}` in its metadata"),
        })
    };
    if field("format")? != FORMAT {
        return Err(StoreError::Foreign {
            path: p(),
            reason: format!("format is `{}`", meta["format"]),
        });
    }
    let version = field("format_version")?;
    if version != &FORMAT_VERSION.to_string() {
        return Err(StoreError::Version {
            path: p(),
            found: version.clone(),
        });
    }
    let mut names: Vec<String> = st.names().into_iter().map(str::to_owned).collect();
    names.sort();
    let views: Vec<(String, TensorView)> = names
        .iter()
        .map(|n| {
            Ok((
                n.clone(),
                st.tensor(n).map_err(|e| StoreError::Container {
                    path: p(),
                    reason: e.to_string(),
                })?,
            ))
        })
        .collect::<Result<_, StoreError>>()?;
    let computed = crate::tensor_file::checksum(views.iter().map(|(n, v)| (n.as_str(), v.data())));
    let stored = field("checksum")?;
    if stored != &computed {
        return Err(StoreError::Checksum {
            path: p(),
            stored: stored.clone(),
            computed,
        });
    }
    let inconsistent = |reason: String| StoreError::Inconsistent { path: p(), reason };
    let params: BssrdfParams =
        serde_json::from_str(field("params")?).map_err(|e| inconsistent(format!("params: {e}")))?;
    params
        .validate()
        .map_err(|e| inconsistent(format!("params: {e}")))?;
    let dv_max_mm: f64 = field("dv_max_mm")?
        .parse()
        .map_err(|e| inconsistent(format!("dv_max_mm: {e}")))?;
    let mut grid = BssrdfGrid {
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
    };
    // The expected tensors of a grid with these parameters: names, dtypes and shapes must match.
    let expected = tensors(&BssrdfGrid {
        f: vec![0.0; grid.dims().iter().product()],
        f_se: vec![0.0; grid.dims().iter().product()],
        ..grid.clone()
    });
    if expected.len() != views.len() {
        return Err(inconsistent(format!(
            "{} tensors, expected {}",
            views.len(),
            expected.len()
        )));
    }
    let axes = Axes::new(&params.grid, dv_max_mm);
    for ((name, dtype, shape, _), (found, view)) in expected.iter().zip(&views) {
        if *name != found || view.dtype() != *dtype || view.shape() != shape.as_slice() {
            return Err(inconsistent(format!(
                "tensor `{found}` {:?} {:?}, expected `{name}` {dtype:?} {shape:?}",
                view.dtype(),
                view.shape()
            )));
        }
        let data = view.data();
        let f32s = || {
            data.chunks_exact(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect::<Vec<_>>()
        };
        let f64s = || {
            data.chunks_exact(8)
                .map(|b| f64::from_le_bytes(b.try_into().unwrap()))
                .collect::<Vec<_>>()
        };
        let edges = |want: &Vec<f64>| {
            if &f64s() == want {
                Ok(())
            } else {
                Err(inconsistent(format!(
                    "`{name}` differs from the grid its params describe"
                )))
            }
        };
        match *name {
            "F" => grid.f = f32s(),
            "F_se" => grid.f_se = f32s(),
            "absorbed" => grid.absorbed = f64s(),
            "outside_support" => grid.outside_support = f64s(),
            "reflected" => grid.reflected = f64s(),
            "transmitted" => grid.transmitted = f64s(),
            "unscattered" => grid.unscattered = f64s(),
            "specular" => grid.specular = f64s(),
            "du_edges" => edges(&axes.du)?,
            "dv_edges_mm" => edges(&axes.dv)?,
            "phi_l_edges_rad" => edges(&axes.phi_l)?,
            "phi_v_edges_rad" => edges(&axes.phi_v)?,
            "theta_l_edges_rad" => edges(&axes.theta_l)?,
            "theta_v_edges_rad" => edges(&axes.theta_v)?,
            _ => unreachable!("names were checked against the expected list"),
        }
    }
    Ok(grid)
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
