//! Weaves: which yarns a fabric has, what they are made of and the control points each passes
//! through. This is the first stage of the pipeline; `geometry` turns a [`Fabric`] into tubes.
//!
//! Sources: hand-written weave files in `weaves/` (explicit points or a weave pattern) and WIF
//! drafts. [`load`] picks the reader by file extension: `.toml` ([`file`](mod@file)) or `.wif` ([`wif`]).

pub mod file;
pub mod limits;
pub mod packing;
pub mod pattern;
pub mod section;
pub mod wif;

pub use section::Section;

use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Optical and surface properties of a yarn's material (lengths in mm).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// The material's name in the weave file.
    pub name: String,
    /// Extinction coefficient τ = σ_t of the yarn's medium, 1/mm.
    pub tau_per_mm: f64,
    /// Single-scattering albedo per RGB channel; the yarn's colour comes from it.
    pub albedo: [f64; 3],
    /// Phong diffuse coefficient per RGB channel.
    pub kd: [f64; 3],
    /// Phong glossy coefficient.
    pub ks: f64,
    /// Phong exponent c.
    pub phong_exponent: f64,
    /// Henyey–Greenstein asymmetry g (0: isotropic, the paper's choice).
    pub hg_g: f64,
    /// Refractive index of the yarn; `None` is the paper's index-matched boundary.
    pub ior: Option<f64>,
}

/// Which set a yarn belongs to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum YarnSet {
    /// Runs along x.
    Warp,
    /// Runs along y.
    Weft,
}

/// One yarn: a path through control points with a cross-section and a material.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnPath {
    /// Warp or weft.
    pub set: YarnSet,
    /// Index within its set (warp end or weft pick number, from 0).
    pub index: usize,
    /// The yarn's cross-section: round (the paper's) or flattened.
    pub section: Section,
    /// Index into [`Fabric::materials`].
    pub material: usize,
    /// Points the yarn's axis passes through, in mm.
    pub control_points: Vec<DVec3>,
    /// True when the points span whole repeats of a weave pattern, so the path continues past
    /// each end as a translated copy of itself (last − first): the spline then takes its end
    /// tangents from that continuation instead of the natural end condition.
    pub periodic: bool,
}

/// A whole fabric sample: materials and yarns, ready for `geometry`.
#[derive(Clone, Debug, PartialEq)]
pub struct Fabric {
    /// The fabric's name (the weave file's, or its stem).
    pub name: String,
    /// Materials, indexed by [`YarnPath::material`].
    pub materials: Vec<Material>,
    /// Every yarn, warp and weft.
    pub yarns: Vec<YarnPath>,
    /// Ends × picks of one repeat of the weave, where it has one.
    pub repeat: Option<(usize, usize)>,
}

impl Fabric {
    /// Yarns of `set`.
    pub fn count(&self, set: YarnSet) -> usize {
        self.yarns.iter().filter(|y| y.set == set).count()
    }
}

/// A fabric's geometric cover factor: the share of the cloth's area that yarns cover seen from
/// above, from the yarns' widths and positions alone.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct CoverFactor {
    /// The share of the cloth's width across the warp that warp yarns cover.
    pub warp: f64,
    /// The share of the cloth's length across the weft that weft yarns cover.
    pub weft: f64,
    /// Both: `warp + weft − warp × weft` (a point is bare only where both sets leave it bare).
    pub total: f64,
}

impl Fabric {
    /// The geometric cover factor (Peirce's): each set's yarns as straight bands of their
    /// sections' widths at their positions across the cloth (a warp end's `y`, a weft pick's
    /// `x`, where its path starts), their union over the cloth's extent across the set (the
    /// other set's span), and the two combined as independent. `None` without yarns of both
    /// sets.
    pub fn cover_factor(&self) -> Option<CoverFactor> {
        let set_cover = |set: YarnSet| -> Option<f64> {
            let (across, along): (fn(&DVec3) -> f64, YarnSet) = match set {
                YarnSet::Warp => (|p| p.y, YarnSet::Weft),
                YarnSet::Weft => (|p| p.x, YarnSet::Warp),
            };
            // The cloth's extent across this set: where the other set's yarns run.
            let (lo, hi) = self
                .yarns
                .iter()
                .filter(|y| y.set == along)
                .flat_map(|y| y.control_points.iter().map(across))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
                    (l.min(v), h.max(v))
                });
            let mut bands: Vec<(f64, f64)> = self
                .yarns
                .iter()
                .filter(|y| y.set == set)
                .filter_map(|y| y.control_points.first().map(|p| (across(p), y)))
                .map(|(c, y)| {
                    let a = y.section.half_width();
                    ((c - a).max(lo), (c + a).min(hi))
                })
                .filter(|(a, b)| b > a)
                .collect();
            if !(hi - lo).is_finite() || hi <= lo {
                return None;
            }
            bands.sort_by(|a, b| a.0.total_cmp(&b.0));
            let (mut covered, mut reach) = (0.0, f64::NEG_INFINITY);
            for (a, b) in bands {
                let start = a.max(reach);
                if b > start {
                    covered += b - start;
                }
                reach = reach.max(b);
            }
            Some(covered / (hi - lo))
        };
        let (warp, weft) = (set_cover(YarnSet::Warp)?, set_cover(YarnSet::Weft)?);
        Some(CoverFactor {
            warp,
            weft,
            total: warp + weft - warp * weft,
        })
    }
}

impl Fabric {
    /// The extinction τ (1/mm) every material shares. Shadow rays report one length inside
    /// yarns, not one per yarn, so `exp(−τL)` needs a single τ: when the materials differ the
    /// error lists each one's (`"red 5/mm, green 4/mm"`). A fabric without materials has τ 0.
    pub fn common_tau_per_mm(&self) -> Result<f64, String> {
        let first = self.materials.first().map_or(0.0, |m| m.tau_per_mm);
        if self.materials.iter().all(|m| m.tau_per_mm == first) {
            return Ok(first);
        }
        Err(self
            .materials
            .iter()
            .map(|m| format!("{} {}/mm", m.name, m.tau_per_mm))
            .collect::<Vec<_>>()
            .join(", "))
    }

    /// The largest extinction τ (1/mm) of the materials, 0 without materials: the one τ of a
    /// fabric whose materials share it, and otherwise the choice that errs towards darker
    /// shadows and more opaque yarns where one τ must stand for all.
    pub fn largest_tau_per_mm(&self) -> f64 {
        self.materials
            .iter()
            .map(|m| m.tau_per_mm)
            .fold(0.0, f64::max)
    }

    /// Axis-aligned bounds of the yarns: control points ± the sections' bounding radius, mm.
    /// `None` without yarns.
    pub fn bounds_mm(&self) -> Option<[DVec3; 2]> {
        self.yarns
            .iter()
            .flat_map(|y| {
                let r = y.section.bounding_radius();
                y.control_points.iter().map(move |p| (p, r))
            })
            .map(|(p, r)| [*p - DVec3::splat(r), *p + DVec3::splat(r)])
            .reduce(|a, b| [a[0].min(b[0]), a[1].max(b[1])])
    }
}

/// Why a weave could not be loaded. Every variant names the file; parse and validation errors
/// also the line and the field.
#[derive(Debug, Error)]
pub enum WeaveError {
    /// A weave file could not be read.
    #[error("{}: cannot read", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// What reading it reported.
        #[source]
        source: std::io::Error,
    },
    /// TOML syntax or type error.
    #[error("{}:{line}:{column}: {field}: {message}", path.display())]
    Toml {
        /// The file.
        path: PathBuf,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// The key the error is in (dotted path).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A value out of range or inconsistent with the rest of the file.
    #[error("{}:{line}: {field}: {message}", path.display())]
    Invalid {
        /// The file.
        path: PathBuf,
        /// 1-based line of the value.
        line: usize,
        /// The key of the value (dotted path).
        field: String,
        /// What is wrong.
        message: String,
    },
    /// A defect in a WIF draft.
    #[error("{}{}: {error}", path.display(), error.line.map(|l| format!(":{l}")).unwrap_or_default())]
    Wif {
        /// The file.
        path: PathBuf,
        /// The defect, with its line.
        error: wif::WifError,
    },
    /// The file is not a regular file (a directory, a device, a pipe) or is larger than any
    /// weave file or draft ([`limits::MAX_FILE_BYTES`]).
    #[error("{}: {reason}", path.display())]
    Unreadable {
        /// The file.
        path: PathBuf,
        /// Why it is not read.
        reason: String,
    },
    /// The file's extension is neither `.toml` nor `.wif`.
    #[error("{}: unknown weave file type (expected .toml or .wif)", path.display())]
    UnknownFormat {
        /// The file.
        path: PathBuf,
    },
}

/// A loaded fabric and the weave-level warnings about it (defaults chosen, yarns scaled,
/// crossings too tight, floats that never interlace, …).
#[derive(Clone, Debug)]
pub struct Loaded {
    /// The fabric.
    pub fabric: Fabric,
    /// Weave-level warnings, one message each, for the user.
    pub warnings: Vec<String>,
}

/// Loads a weave file (`.toml` or `.wif`).
pub fn load(path: &Path) -> Result<Fabric, WeaveError> {
    load_with_warnings(path).map(|l| l.fabric)
}

/// Loads a weave file (`.toml` or `.wif`) with its warnings.
pub fn load_with_warnings(path: &Path) -> Result<Loaded, WeaveError> {
    let extension = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match extension.as_deref() {
        Some("toml") => {
            let bytes = read_bounded(path)?;
            let source = String::from_utf8(bytes).map_err(|e| WeaveError::Unreadable {
                path: path.to_owned(),
                reason: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
            })?;
            file::parse(path, &source)
        }
        Some("wif") => {
            let draft = read_wif(path)?;
            let name = draft.title.clone().unwrap_or_else(|| {
                path.file_stem()
                    .map_or_else(|| "draft".to_owned(), |s| s.to_string_lossy().into_owned())
            });
            let (fabric, warnings) =
                wif::to_fabric(&draft, name, &wif::WifOptics::default(), Default::default());
            Ok(Loaded { fabric, warnings })
        }
        _ => Err(WeaveError::UnknownFormat {
            path: path.to_owned(),
        }),
    }
}

/// Reads and decodes a WIF draft. Bytes that are not UTF-8 (older drafts are often Latin-1) are
/// replaced: only ASCII keys and numbers are read.
pub fn read_wif(path: &Path) -> Result<wif::Draft, WeaveError> {
    let bytes = read_bounded(path)?;
    wif::parse(&String::from_utf8_lossy(&bytes)).map_err(|error| WeaveError::Wif {
        path: path.to_owned(),
        error,
    })
}

/// The bytes a fabric is made from: the weave file's, then those of the WIF draft a `.toml`
/// weave file names (`wif = …`). A bake's fingerprint covers them, so a bake is stale when the
/// draft changes as much as when the weave file does. For a file that names no other, its own
/// bytes.
pub fn source_bytes(path: &Path) -> Result<Vec<u8>, WeaveError> {
    let mut bytes = read_bounded(path)?;
    let is_toml = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    if is_toml {
        // A file that does not parse names nothing here; loading it reports why.
        let draft = std::str::from_utf8(&bytes)
            .ok()
            .and_then(|text| text.parse::<toml::Table>().ok())
            .and_then(|table| table.get("wif")?.as_str().map(str::to_owned));
        if let Some(draft) = draft {
            let full = path.parent().unwrap_or_else(|| Path::new("")).join(draft);
            bytes.extend(read_bounded(&full)?);
        }
    }
    Ok(bytes)
}

/// The bytes of a regular file of at most [`limits::MAX_FILE_BYTES`] ([`crate::io::read_bounded`]).
fn read_bounded(path: &Path) -> Result<Vec<u8>, WeaveError> {
    crate::io::read_bounded(path, limits::MAX_FILE_BYTES, "weave file or draft").map_err(
        |e| match e.kind() {
            std::io::ErrorKind::InvalidInput | std::io::ErrorKind::FileTooLarge => {
                WeaveError::Unreadable {
                    path: path.to_owned(),
                    reason: e.to_string(),
                }
            }
            _ => WeaveError::Io {
                path: path.to_owned(),
                source: e,
            },
        },
    )
}
