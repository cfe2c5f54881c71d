//! Weaves: which yarns a fabric has, what they are made of and the control points each passes
//! through. This is the first stage of the pipeline; `geometry` turns a [`Fabric`] into tubes.
//!
//! Sources: hand-written weave files in `weaves/` (explicit points or a weave pattern) and WIF
//! drafts.

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Optical and surface properties of a yarn's material (lengths in mm).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Material {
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

/// One yarn: a path through control points with a radius and a material.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnPath {
    pub set: YarnSet,
    /// Index within its set (warp end or weft pick number, from 0).
    pub index: usize,
    pub radius_mm: f64,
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
    pub name: String,
    pub materials: Vec<Material>,
    pub yarns: Vec<YarnPath>,
    /// Ends × picks of one repeat of the weave, where it has one.
    pub repeat: Option<(usize, usize)>,
}

impl Fabric {
    pub fn count(&self, set: YarnSet) -> usize {
        self.yarns.iter().filter(|y| y.set == set).count()
    }
}
