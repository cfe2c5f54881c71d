//! The checks a yarn tube passes before any solid is cut from it, and [`TubeError`], the one
//! error every backend's constructor returns for a tube it cannot trace.

use crate::geometry::YarnTube;
use glam::DVec3;
use thiserror::Error;

/// Why a set of tubes cannot be cut into [`SegmentCylinder`](super::SegmentCylinder)s (or
/// the other solids, which follow the same rules).
#[derive(Debug, Error, PartialEq)]
pub enum TubeError {
    /// The radius is zero, negative or not finite.
    #[error("yarn {yarn}: radius {radius} mm is not a positive finite number")]
    Radius {
        /// The yarn's index.
        yarn: usize,
        /// The radius given, mm.
        radius: f32,
    },
    /// A flattened section's size is refused.
    #[error("yarn {yarn}: {source}")]
    Section {
        /// The yarn's index.
        yarn: usize,
        /// What is wrong with it.
        source: crate::weave::section::SectionError,
    },
    /// A solid that is round by construction was asked for a flattened yarn.
    #[error(
        "yarn {yarn} has a {shape} section, and {solid} are round: trace it as mitred pieces \
         (analytic, obvhs-segments, embree-segments) or as triangles (the mesh backends)"
    )]
    Flattened {
        /// The yarn's index.
        yarn: usize,
        /// The section's shape (`ellipse`, `lens`).
        shape: &'static str,
        /// What the refusing solid is made of (`capsules`, `round curves`).
        solid: &'static str,
    },
    /// A triangle tube was asked for with fewer than 3 sides.
    #[error("a triangle tube needs at least 3 sides, got {0}")]
    Sides(usize),
    /// The axis has fewer than 2 samples.
    #[error("yarn {yarn}: an axis needs at least 2 samples, got {samples}")]
    TooFewSamples {
        /// The yarn's index.
        yarn: usize,
        /// Samples it has.
        samples: usize,
    },
    /// An axis sample is not finite.
    #[error("yarn {yarn}: axis sample {sample} is not finite")]
    NonFinite {
        /// The yarn's index.
        yarn: usize,
        /// The sample's index.
        sample: usize,
    },
    /// Two consecutive axis samples are equal (a segment of no direction).
    #[error("yarn {yarn}: axis samples {sample} and {} coincide", sample + 1)]
    RepeatedSample {
        /// The yarn's index.
        yarn: usize,
        /// The first of the two samples.
        sample: usize,
    },
    /// The mitre planes of a segment meet inside its cylinder: the pieces would not tile the
    /// tube.
    #[error(
        "yarn {yarn}: the axis bends too sharply around segment {segment} for radius {radius} mm \
         (the mitre planes at its two ends meet inside the tube; sample the axis more densely \
         or use a smaller radius)"
    )]
    JointTooSharp {
        /// The yarn's index.
        yarn: usize,
        /// The segment's index.
        segment: usize,
        /// The tube radius, mm.
        radius: f32,
    },
}

/// The radius of a round `tube`, refusing a flattened one for `solid` (what it is made of).
pub(super) fn round_radius(
    tube: &YarnTube,
    yarn: usize,
    solid: &'static str,
) -> Result<f32, TubeError> {
    tube.round_radius().ok_or(TubeError::Flattened {
        yarn,
        shape: tube.section.shape_name(),
        solid,
    })
}

/// The axis samples of `tube` in `f64`, once its section and samples are checked: a valid
/// section (a positive finite radius), at least two finite samples, no two consecutive ones
/// equal.
pub(super) fn checked_axis(tube: &YarnTube, yarn: usize) -> Result<Vec<DVec3>, TubeError> {
    match tube.section.round_radius() {
        Some(r) => {
            let radius = r as f32;
            if !(radius.is_finite() && radius > 0.0) {
                return Err(TubeError::Radius { yarn, radius });
            }
        }
        None => tube
            .section
            .validate()
            .map_err(|source| TubeError::Section { yarn, source })?,
    }
    let n = tube.axis.len();
    if n < 2 {
        return Err(TubeError::TooFewSamples { yarn, samples: n });
    }
    if let Some(sample) = tube.axis.iter().position(|p| !p.is_finite()) {
        return Err(TubeError::NonFinite { yarn, sample });
    }
    if let Some(sample) = tube.axis.windows(2).position(|w| w[0] == w[1]) {
        return Err(TubeError::RepeatedSample { yarn, sample });
    }
    Ok(tube.axis.iter().map(|p| p.as_dvec3()).collect())
}
