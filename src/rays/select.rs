//! Backends by name: the one place that knows every [`RayBackend`] and the shape of tube each
//! one traces, so the CLI, the cross-check and the benchmark work on `&dyn RayBackend` only.
//!
//! The backends live in [`analytic`](super::analytic), [`obvhs`](super::obvhs) and
//! [`embree`](super::embree), and each answers its own [`RayBackend::name`]; this module
//! imports them and lists their names in [`KNOWN`] and [`MESH_VARIANTS`] (a test checks the
//! two agree), so no backend depends on the selector.

use super::RayBackend;
use super::analytic::{Analytic, AnalyticCapsules, AnalyticMesh};
use super::embree::{EmbreeBackend, TubeShape as EmbreeShape};
use super::obvhs::{ObvhsMesh, ObvhsSegments};
use super::solid::TubeError;
use crate::geometry::YarnTube;
use thiserror::Error;

/// Sides of the polygon of every triangle-mesh backend (the paper's hexagon).
pub const MESH_SIDES: usize = 6;

/// The solid a backend actually intersects; it decides how closely two backends can agree
/// (see [`crosscheck::Tolerance`](super::crosscheck::Tolerance)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TubeShape {
    /// Round cylinders on the axis polyline, mitred at the joints, flat end caps.
    MitredCylinders,
    /// The union of capsules around the axis segments: round cylinders joined by balls at the
    /// joints, closed by half-balls at the ends (Embree round linear curves).
    SphereJointed,
    /// A round tube around the Catmull-Rom curve through the axis samples, closed by flat discs
    /// (Embree round curves).
    SmoothCurve,
    /// The `n`-gon triangle tube of `geometry::tube::mesh` (vertices on the yarn's section).
    Polygon(usize),
}

impl TubeShape {
    /// Whether the solid can only be round (capsules and round curves cannot be flattened).
    pub fn round_only(self) -> bool {
        matches!(self, Self::SphereJointed | Self::SmoothCurve)
    }
}

/// How a backend computes: exactly in `f64` (from the `f32` ray), or in `f32`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Precision {
    /// Exact: the solid is intersected in `f64`.
    F64,
    /// Embree's single precision.
    F32,
}

/// What is known about a backend before building it.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BackendInfo {
    /// The name the backend gives itself ([`RayBackend::name`]), also its CLI name.
    pub name: &'static str,
    /// The solid it intersects.
    pub shape: TubeShape,
    /// How it computes.
    pub precision: Precision,
    /// Brute force over every primitive: only for small scenes or few rays.
    pub brute_force: bool,
}

/// Every backend this build can make, the analytic (exact, brute-force) backends first.
pub const KNOWN: &[BackendInfo] = &[
    BackendInfo {
        name: "analytic",
        shape: TubeShape::MitredCylinders,
        precision: Precision::F64,
        brute_force: true,
    },
    BackendInfo {
        name: "analytic-capsules",
        shape: TubeShape::SphereJointed,
        precision: Precision::F64,
        brute_force: true,
    },
    BackendInfo {
        name: "analytic-mesh",
        shape: TubeShape::Polygon(MESH_SIDES),
        precision: Precision::F64,
        brute_force: true,
    },
    BackendInfo {
        name: "obvhs-segments",
        shape: TubeShape::MitredCylinders,
        precision: Precision::F64,
        brute_force: false,
    },
    BackendInfo {
        name: "obvhs-mesh",
        shape: TubeShape::Polygon(MESH_SIDES),
        precision: Precision::F64,
        brute_force: false,
    },
    BackendInfo {
        name: "embree-curve",
        shape: TubeShape::SmoothCurve,
        precision: Precision::F32,
        brute_force: false,
    },
    BackendInfo {
        name: "embree-linear",
        shape: TubeShape::SphereJointed,
        precision: Precision::F32,
        brute_force: false,
    },
    BackendInfo {
        name: "embree-mesh",
        shape: TubeShape::Polygon(MESH_SIDES),
        precision: Precision::F32,
        brute_force: false,
    },
    BackendInfo {
        name: "embree-segments",
        shape: TubeShape::MitredCylinders,
        precision: Precision::F32,
        brute_force: false,
    },
];

/// The mesh backends with other polygons than the hexagon, `embree-mesh-N` and `obvhs-mesh-N`
/// for N = 8, 12, 24: what `weavelight chart` compares against the round curves. Kept out of
/// [`KNOWN`] so that `check` and the benchmarks keep their set; [`info`] and [`backends`]
/// know them.
pub const MESH_VARIANTS: &[BackendInfo] = &[
    mesh_variant("embree-mesh-8", 8, Precision::F32),
    mesh_variant("embree-mesh-12", 12, Precision::F32),
    mesh_variant("embree-mesh-24", 24, Precision::F32),
    mesh_variant("obvhs-mesh-8", 8, Precision::F64),
    mesh_variant("obvhs-mesh-12", 12, Precision::F64),
    mesh_variant("obvhs-mesh-24", 24, Precision::F64),
];

const fn mesh_variant(name: &'static str, sides: usize, precision: Precision) -> BackendInfo {
    BackendInfo {
        name,
        shape: TubeShape::Polygon(sides),
        precision,
        brute_force: false,
    }
}

/// The name of the `family` (`"embree-mesh"` or `"obvhs-mesh"`) backend with `sides`-gon
/// tubes: the family's own name for the hexagon, `family-N` for a [`MESH_VARIANTS`] entry,
/// and the family name for any other count (which [`backends`] never builds).
pub fn mesh_backend_name(family: &'static str, sides: usize) -> &'static str {
    KNOWN
        .iter()
        .chain(MESH_VARIANTS)
        .find(|b| b.shape == TubeShape::Polygon(sides) && b.name.starts_with(family))
        .map_or(family, |b| b.name)
}

/// Why a ray backend could not be chosen or built.
#[derive(Debug, Error)]
pub enum SelectError {
    /// No backend has this name.
    #[error("unknown ray backend {name:?} (known: {known})")]
    Unknown {
        /// The name asked for.
        name: String,
        /// Every known name, comma-separated.
        known: String,
    },
    /// The backend refused the tubes (or Embree failed).
    #[error("building ray backend {name}: {source}")]
    Build {
        /// The backend's name.
        name: &'static str,
        /// What went wrong.
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
}

/// Facts about backend `name`.
pub fn info(name: &str) -> Result<&'static BackendInfo, SelectError> {
    KNOWN
        .iter()
        .chain(MESH_VARIANTS)
        .find(|b| b.name == name)
        .ok_or_else(|| SelectError::Unknown {
            name: name.to_owned(),
            known: KNOWN
                .iter()
                .chain(MESH_VARIANTS)
                .map(|b| b.name)
                .collect::<Vec<_>>()
                .join(", "),
        })
}

/// Builds the named backends over `tubes`, in the order given.
pub fn backends(
    tubes: &[YarnTube],
    names: &[&str],
) -> Result<Vec<Box<dyn RayBackend>>, SelectError> {
    names.iter().map(|name| backend(tubes, name)).collect()
}

/// The analytic backends of the round solids (`analytic`, `analytic-capsules`) and every fast
/// (non-brute-force) backend that can trace `tubes`: the default set of `weavelight check`.
/// (`analytic-mesh` is left out: brute force over every triangle, too slow for 100 000 rays.)
/// Flattened yarns leave out the round-only solids (capsules, round curves).
pub fn default_names(tubes: &[YarnTube]) -> Vec<&'static str> {
    let flattened = tubes.iter().any(|t| t.round_radius().is_none());
    KNOWN
        .iter()
        .filter(|b| matches!(b.name, "analytic" | "analytic-capsules") || !b.brute_force)
        .filter(|b| !(flattened && b.shape.round_only()))
        .map(|b| b.name)
        .collect()
}

/// Builds the backend called `name` over `tubes`: the one constructor by name, which the bake,
/// the renderers and the CLI use to turn a `--backend` into a tracer.
///
/// Round curves cannot be flattened: `embree-curve` (the default where Embree is built) traces
/// a fabric with elliptical or lens yarns as `embree-segments`, the same tube cut into exact
/// pieces, and the backend's [`RayBackend::name`] says so. The other round-only solids
/// (`embree-linear`, `analytic-capsules`) refuse such a fabric, naming the backends that take it.
pub fn backend(tubes: &[YarnTube], name: &str) -> Result<Box<dyn RayBackend>, SelectError> {
    let name = if name == "embree-curve" && tubes.iter().any(|t| t.round_radius().is_none()) {
        "embree-segments"
    } else {
        name
    };
    let info = info(name)?;
    let wrap = |source: TubeError| SelectError::Build {
        name: info.name,
        source: source.into(),
    };
    Ok(match info.name {
        "analytic" => Box::new(Analytic::new(tubes).map_err(wrap)?),
        "analytic-capsules" => Box::new(AnalyticCapsules::new(tubes).map_err(wrap)?),
        "analytic-mesh" => Box::new(AnalyticMesh::new(tubes, MESH_SIDES).map_err(wrap)?),
        "obvhs-segments" => Box::new(ObvhsSegments::new(tubes).map_err(wrap)?),
        obvhs if obvhs.starts_with("obvhs-mesh") => {
            Box::new(ObvhsMesh::new(tubes, polygon_sides(info)).map_err(wrap)?)
        }
        embree if embree.starts_with("embree-") => {
            let shape = match embree {
                mesh if mesh.starts_with("embree-mesh") => EmbreeShape::Mesh {
                    sides: polygon_sides(info),
                },
                other => EmbreeShape::from_backend_name(other)
                    .unwrap_or_else(|| unreachable!("{other} is listed in KNOWN")),
            };
            Box::new(
                EmbreeBackend::new(tubes, shape).map_err(|e| SelectError::Build {
                    name: info.name,
                    source: e.into(),
                })?,
            )
        }
        other => unreachable!("backend {other} is listed in KNOWN but has no constructor"),
    })
}

fn polygon_sides(info: &BackendInfo) -> usize {
    match info.shape {
        TubeShape::Polygon(sides) => sides,
        other => unreachable!(
            "{} is listed as a mesh backend with shape {other:?}",
            info.name
        ),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The names listed here are the names the backends give themselves: the mesh backends
    /// name their polygon variants without asking this module.
    #[test]
    fn listed_mesh_names_are_the_backends_own() {
        for info in KNOWN.iter().chain(MESH_VARIANTS) {
            let TubeShape::Polygon(sides) = info.shape else {
                continue;
            };
            let (family, own) = match info.name {
                name if name.starts_with("obvhs-mesh") => {
                    ("obvhs-mesh", ObvhsMesh::backend_name(sides))
                }
                name if name.starts_with("embree-mesh") => {
                    ("embree-mesh", EmbreeShape::Mesh { sides }.backend_name())
                }
                _ => continue,
            };
            assert_eq!(own, info.name, "{sides} sides");
            assert_eq!(mesh_backend_name(family, sides), info.name);
        }
    }
}
