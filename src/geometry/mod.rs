//! Yarn geometry: from a [`Fabric`]'s control points to the tubes every
//! ray backend and every lighting stage works on.
//!
//! A yarn is a smooth tube of constant cross-section ([`section`]: a circle, an ellipse or a
//! lens) around its axis. The axis is kept as a densely sampled polyline ([`YarnTube::axis`]);
//! ray backends turn it into Embree curves (round yarns only), exact cylinder segments, or an
//! N-gon triangle mesh ([`tube::TubeMesh`]).
//!
//! [`FabricGeometry::build`] is the entry point: per yarn a cubic spline through the control
//! points ([`spline`]), its adaptive samples with rotation-minimising frames ([`frame`]), the
//! exact tube with its `(u,v)` parameterisation ([`uv`]; its grid is built on first use,
//! by [`YarnGeometry::grid`], so only the yarns a bake computes pay for one), and the f32
//! [`YarnTube`] for the ray backends. [`interpenetration`] reports yarns that pass through
//! each other; [`export`] writes the tubes as PLY or OBJ.
//!
//! Geometry is computed in f64; only [`YarnTube`] and [`tube::TubeMesh`] are f32 (Embree's
//! precision).

pub mod export;
pub mod frame;
pub mod gltf;
pub mod interpenetration;
pub mod patch;
pub mod section;
pub mod spline;
pub mod tube;
pub mod uv;

use crate::weave::{Fabric, Section, YarnPath, YarnSet};
use glam::{DVec3, Vec3};
use spline::{CubicSpline, EndCondition, SplineError};
use std::sync::Arc;
use thiserror::Error;
use uv::{UvGrid, YarnSurface};

/// One yarn's tube as every ray backend sees it: the sampled axis and the cross-section.
///
/// The section's height lies along the axis frame's normal: the rotation-minimising frame
/// carried along the samples from `u = 0` facing `+z` at the first
/// ([`tube::axis_frames`]), the frame every backend and the exact surface share.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnTube {
    /// Axis samples in mm, in order along the yarn; consecutive samples are distinct. Shared
    /// (`Arc`) with the backends that keep them (the exact pieces), not copied: 12 bytes a
    /// sample, 10⁷ samples on a 641 × 641 draft.
    pub axis: Arc<[Vec3]>,
    /// The cross-section swept along the axis.
    pub section: Section,
}

impl YarnTube {
    /// A round tube of `radius` mm around `axis`.
    pub fn round(axis: Vec<Vec3>, radius: f32) -> Self {
        Self {
            axis: axis.into(),
            section: Section::circle(f64::from(radius)),
        }
    }

    /// The radius of a round tube; `None` for a flattened one.
    pub fn round_radius(&self) -> Option<f32> {
        self.section.round_radius().map(|r| r as f32)
    }

    /// The farthest the tube's surface lies from its axis, mm (the radius of a round tube).
    pub fn bounding_radius(&self) -> f32 {
        self.section.bounding_radius() as f32
    }

    /// Segments of the axis polyline as (start, end) pairs.
    pub fn segments(&self) -> impl Iterator<Item = (Vec3, Vec3)> + '_ {
        self.axis.windows(2).map(|w| (w[0], w[1]))
    }

    /// Axis-aligned bounds of the tube (axis bounds grown by the bounding radius).
    pub fn bounds(&self) -> (Vec3, Vec3) {
        let r = self.bounding_radius();
        let (lo, hi) = self.axis.iter().fold(
            (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
            |(lo, hi), p| (lo.min(*p), hi.max(*p)),
        );
        (lo - Vec3::splat(r), hi + Vec3::splat(r))
    }
}

/// Axis-aligned bounds of a set of tubes.
pub fn bounds(tubes: &[YarnTube]) -> (Vec3, Vec3) {
    tubes.iter().map(YarnTube::bounds).fold(
        (Vec3::splat(f32::INFINITY), Vec3::splat(f32::NEG_INFINITY)),
        |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
    )
}

/// How finely [`FabricGeometry::build`] samples, meshes and grids the yarns.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct GeometryOptions {
    /// Largest distance between the spline axis and its sampled polyline, mm.
    pub chord_tolerance_mm: f64,
    /// Longest axis segment, mm, however straight the yarn.
    pub max_segment_mm: f64,
    /// Control points closer than this are merged into one, mm.
    pub merge_distance_mm: f64,
    /// Sides of the polygonal cross-section of meshes.
    pub sides: usize,
    /// Target cell size of the `(u,v)` grids, mm (around and along).
    pub uv_spacing_mm: f64,
    /// Tube overlaps shallower than this are not reported as interpenetration, mm.
    pub penetration_tolerance_mm: f64,
}

impl Default for GeometryOptions {
    /// 1 µm chord error (0.5 % of a 0.2 mm radius; below what a renderer can show at yarn
    /// scale), segments ≤ 0.25 mm, merging below 0.1 µm, hexagons as in the paper, 20 µm grid
    /// cells, overlaps reported from 1 µm.
    fn default() -> Self {
        Self {
            chord_tolerance_mm: 1e-3,
            max_segment_mm: 0.25,
            merge_distance_mm: 1e-4,
            sides: 6,
            uv_spacing_mm: 0.02,
            penetration_tolerance_mm: 1e-3,
        }
    }
}

impl GeometryOptions {
    /// Refuses non-finite, non-positive or out-of-range values, naming the option.
    pub fn validate(&self) -> Result<(), GeometryError> {
        // Below ~1e-6 mm the f32 tubes cannot hold the difference anyway.
        if !(self.chord_tolerance_mm.is_finite() && self.chord_tolerance_mm >= 1e-6) {
            return Err(GeometryError::Option {
                name: "chord_tolerance_mm",
                value: self.chord_tolerance_mm.to_string(),
                reason: "must be at least 1e-6 mm (f32 precision of the tubes)",
            });
        }
        let positive = [
            ("max_segment_mm", self.max_segment_mm),
            ("uv_spacing_mm", self.uv_spacing_mm),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(GeometryError::Option {
                    name,
                    value: value.to_string(),
                    reason: "must be a positive number",
                });
            }
        }
        let non_negative = [
            ("merge_distance_mm", self.merge_distance_mm),
            ("penetration_tolerance_mm", self.penetration_tolerance_mm),
        ];
        for (name, value) in non_negative {
            if !(value.is_finite() && value >= 0.0) {
                return Err(GeometryError::Option {
                    name,
                    value: value.to_string(),
                    reason: "must be a non-negative number",
                });
            }
        }
        if !(3..=1024).contains(&self.sides) {
            return Err(GeometryError::Option {
                name: "sides",
                value: self.sides.to_string(),
                reason: "must be between 3 and 1024",
            });
        }
        Ok(())
    }
}

/// Why a fabric's geometry could not be built.
#[derive(Debug, Error, PartialEq)]
pub enum GeometryError {
    /// A geometry option is out of range.
    #[error("geometry option {name} = {value}: {reason}")]
    Option {
        /// The option's name.
        name: &'static str,
        /// Its value as given.
        value: String,
        /// Why it is refused.
        reason: &'static str,
    },
    /// The fabric has no yarns.
    #[error("fabric has no yarns")]
    NoYarns,
    /// A yarn's section is refused (a size not a positive number, an upright lens).
    #[error("yarn {yarn} ({set:?} {index}): {source}")]
    Section {
        /// Index of the yarn in `Fabric::yarns`.
        yarn: usize,
        /// Its set (warp or weft).
        set: YarnSet,
        /// Its index within the set.
        index: usize,
        /// What is wrong with it.
        source: crate::weave::section::SectionError,
    },
    /// A yarn's control points do not make a spline.
    #[error("yarn {yarn} ({set:?} {index}): {source}")]
    Spline {
        /// Index of the yarn in `Fabric::yarns`.
        yarn: usize,
        /// Its set (warp or weft).
        set: YarnSet,
        /// Its index within the set.
        index: usize,
        /// What the spline reported.
        source: SplineError,
    },
    /// Sampling a yarn's axis at `max_segment_mm` would need more samples than the limit.
    #[error(
        "yarn {yarn} ({set:?} {index}): {length_mm} mm of axis at max_segment_mm = \
         {max_segment_mm} needs about {samples} samples, more than the limit of {limit}"
    )]
    TooManySamples {
        /// Index of the yarn in `Fabric::yarns`.
        yarn: usize,
        /// Its set (warp or weft).
        set: YarnSet,
        /// Its index within the set.
        index: usize,
        /// Arc length of the axis, mm.
        length_mm: f64,
        /// Samples it would need.
        samples: usize,
        /// The longest segment allowed, mm.
        max_segment_mm: f64,
        /// The most samples a yarn may have.
        limit: usize,
    },
}

/// Most axis samples one yarn may get: a guard against a tolerance typo turning into an
/// out-of-memory (10⁷ samples are 10 m of yarn at 1 µm spacing).
const MAX_SAMPLES_PER_YARN: usize = 10_000_000;

/// One yarn's geometry.
#[derive(Clone, Debug)]
pub struct YarnGeometry {
    set: YarnSet,
    index: usize,
    material: usize,
    periodic: bool,
    surface: YarnSurface,
    /// Built on first use: only the yarns a bake computes need their grid (a fabric's repeat,
    /// a range of yarns), and `weave info` or a render from a bake need none.
    grid: std::sync::OnceLock<UvGrid>,
    uv_spacing_mm: f64,
    /// Largest `r κ` along the sampled axis (`r` the section's reach towards the centre of
    /// curvature): at 1 the tube folds onto itself on the inside of a bend.
    max_bend: f64,
}

impl YarnGeometry {
    fn build(
        yarn_id: usize,
        yarn: &YarnPath,
        options: &GeometryOptions,
    ) -> Result<Self, GeometryError> {
        let (set, index) = (yarn.set, yarn.index);
        yarn.section
            .validate()
            .map_err(|source| GeometryError::Section {
                yarn: yarn_id,
                set,
                index,
                source,
            })?;
        let end = if yarn.periodic {
            EndCondition::PeriodicContinuation
        } else {
            EndCondition::Natural
        };
        let spline = CubicSpline::new(&yarn.control_points, end, options.merge_distance_mm)
            .map_err(|source| GeometryError::Spline {
                yarn: yarn_id,
                set,
                index,
                source,
            })?;
        // Too-fine sampling is refused before allocating it (the chord tolerance has a floor,
        // so the segment limit is what can blow up).
        let estimate = (spline.length() / options.max_segment_mm) as usize;
        if estimate > MAX_SAMPLES_PER_YARN {
            return Err(GeometryError::TooManySamples {
                yarn: yarn_id,
                set,
                index,
                length_mm: spline.length(),
                samples: estimate,
                max_segment_mm: options.max_segment_mm,
                limit: MAX_SAMPLES_PER_YARN,
            });
        }
        let surface = YarnSurface::new(
            spline,
            &yarn.section,
            options.chord_tolerance_mm,
            options.max_segment_mm,
        );
        let mut knot_interval = 0;
        let max_bend = surface
            .samples()
            .iter()
            .map(|s| {
                let spline = surface.spline();
                knot_interval = spline.segment_near(s.t, knot_interval);
                let p = spline.eval_in(knot_interval, s.t);
                let speed2 = p.d1.length_squared();
                match yarn.section.round_radius() {
                    Some(r) => (p.d1.cross(p.d2).length() / (speed2 * speed2.sqrt())) * r,
                    None => {
                        // The section's reach towards the centre of curvature, times κ: the
                        // curvature vector's support (the tube folds where 1 − κ·p reaches 0).
                        let tangent = p.d1 / speed2.sqrt();
                        let k = (p.d2 - tangent * tangent.dot(p.d2)) / speed2;
                        let f = &s.frame;
                        surface
                            .profile()
                            .support(glam::DVec2::new(k.dot(f.normal), k.dot(f.binormal())))
                    }
                }
            })
            .fold(0.0, f64::max);
        Ok(Self {
            set,
            index,
            material: yarn.material,
            periodic: yarn.periodic,
            surface,
            grid: std::sync::OnceLock::new(),
            uv_spacing_mm: options.uv_spacing_mm,
            max_bend,
        })
    }

    /// The yarn's set (warp or weft).
    pub fn set(&self) -> YarnSet {
        self.set
    }
    /// Index within its set (warp end or weft pick).
    pub fn index(&self) -> usize {
        self.index
    }
    /// Index into `Fabric::materials`.
    pub fn material(&self) -> usize {
        self.material
    }
    /// Whether the path continues past each end as a translated copy of itself (spans whole pattern
    /// repeats), so the spline takes its end tangents from that continuation.
    pub fn periodic(&self) -> bool {
        self.periodic
    }
    /// The yarn's cross-section.
    pub fn section(&self) -> &Section {
        self.surface.profile().section()
    }
    /// The cross-section's curve, with `u` by arc length.
    pub fn profile(&self) -> &section::Profile {
        self.surface.profile()
    }
    /// Length of the cross-section's curve, mm (`2πr` for a round yarn).
    pub fn perimeter(&self) -> f64 {
        self.surface.profile().perimeter()
    }
    /// Arc length of the axis, mm.
    pub fn length(&self) -> f64 {
        self.surface.length()
    }
    /// The tube: spline axis (with its arc-length table), samples and frames, section, `(u,v)`.
    pub fn surface(&self) -> &YarnSurface {
        &self.surface
    }
    /// The yarn's axis spline.
    pub fn spline(&self) -> &CubicSpline {
        self.surface.spline()
    }
    /// The `(u,v)` grid at [`GeometryOptions::uv_spacing_mm`].
    pub fn grid(&self) -> &UvGrid {
        self.grid
            .get_or_init(|| self.surface.grid(self.uv_spacing_mm))
    }
    /// Cells in the grid (`nu · nv`), without building it.
    pub fn grid_cells(&self) -> usize {
        let (nu, nv) = UvGrid::dimensions(self.perimeter(), self.length(), self.uv_spacing_mm);
        nu * nv
    }
    /// Largest reach × curvature along the axis (the radius of a round yarn; a flattened one's
    /// reach towards the centre of curvature): ≥ 1, the tube folds on the inside of a bend.
    pub fn max_bend(&self) -> f64 {
        self.max_bend
    }
    /// How the axis continues past its ends, for curve end tangents.
    pub fn curve_ends(&self) -> tube::CurveEnds {
        if self.periodic {
            tube::CurveEnds::Continued(self.spline().repeat_offset().as_vec3())
        } else {
            tube::CurveEnds::Open
        }
    }
}

/// The geometry of a whole fabric, one [`YarnGeometry`] and one [`YarnTube`] per yarn, in the
/// order of `Fabric::yarns` (which is how ray backends number yarns).
#[derive(Clone, Debug)]
pub struct FabricGeometry {
    yarns: Vec<YarnGeometry>,
    tubes: Vec<YarnTube>,
    options: GeometryOptions,
}

impl FabricGeometry {
    /// Splines, samples and frames of every yarn of `fabric` (grids follow on first use).
    pub fn build(fabric: &Fabric, options: &GeometryOptions) -> Result<Self, GeometryError> {
        options.validate()?;
        if fabric.yarns.is_empty() {
            return Err(GeometryError::NoYarns);
        }
        use rayon::prelude::*;
        let yarns = fabric
            .yarns
            .par_iter()
            .enumerate()
            .map(|(id, y)| YarnGeometry::build(id, y, options))
            .collect::<Result<Vec<_>, _>>()?;
        let tubes = yarns
            .iter()
            .map(|y| YarnTube {
                axis: y
                    .surface
                    .samples()
                    .iter()
                    .map(|s| s.position.as_vec3())
                    .collect::<Vec<_>>()
                    .into(),
                section: *y.section(),
            })
            .collect();
        Ok(Self {
            yarns,
            tubes,
            options: options.clone(),
        })
    }

    /// Every yarn's geometry, in the fabric's order.
    pub fn yarns(&self) -> &[YarnGeometry] {
        &self.yarns
    }
    /// The sampled tubes for the ray backends (yarn `i` is `tubes()[i]`).
    pub fn tubes(&self) -> &[YarnTube] {
        &self.tubes
    }
    /// The options the geometry was built with.
    pub fn options(&self) -> &GeometryOptions {
        &self.options
    }

    /// Yarn `yarn`'s triangle tube with [`GeometryOptions::sides`] sides, from the exact spline
    /// frames (so mesh `u` agrees with [`uv::YarnSurface::uv_of`] at the vertices).
    pub fn mesh(&self, yarn: usize) -> tube::TubeMesh {
        let y = &self.yarns[yarn];
        let samples = y.surface.samples();
        let centres: Vec<DVec3> = samples.iter().map(|s| s.position).collect();
        let frames: Vec<frame::AxisFrame> = samples.iter().map(|s| s.frame).collect();
        let v: Vec<f64> = samples.iter().map(|s| s.v).collect();
        tube::mesh_from_frames(&centres, &frames, &v, y.profile(), self.options.sides)
    }

    /// Round-curve control points of yarn `yarn` for Embree (see [`tube::curve_control_points`]),
    /// with end tangents from the periodic continuation where the yarn has one; `None` for a
    /// flattened yarn (round curves cannot be).
    pub fn curve_control_points(
        &self,
        yarn: usize,
        basis: tube::CurveBasis,
    ) -> Option<Vec<glam::Vec4>> {
        let tube = &self.tubes[yarn];
        let radius = tube.round_radius()?;
        Some(tube::curve_control_points(
            tube,
            radius,
            basis,
            self.yarns[yarn].curve_ends(),
        ))
    }

    /// `(u,v)` of a surface point of yarn `yarn` (e.g. a ray hit), with an optional segment hint:
    /// a curve or segment primitive id, or [`tube::segment_of_triangle`] for mesh hits.
    pub fn uv_of(&self, yarn: usize, point: Vec3, segment_hint: Option<usize>) -> uv::UvPoint {
        self.yarns[yarn]
            .surface
            .uv_of(point.as_dvec3(), segment_hint)
    }

    /// The point of yarn `yarn`'s tube at `(u, v)`, mm.
    pub fn point_at(&self, yarn: usize, u: f64, v: f64) -> DVec3 {
        self.yarns[yarn].surface.point(u, v)
    }

    /// Pairs of yarns whose tubes pass through each other, deeper than
    /// [`GeometryOptions::penetration_tolerance_mm`].
    pub fn interpenetrations(&self) -> Vec<interpenetration::Interpenetration> {
        interpenetration::find(self, self.options.penetration_tolerance_mm)
    }

    /// Axis-aligned bounds of all tubes, mm.
    pub fn bounds(&self) -> (Vec3, Vec3) {
        bounds(&self.tubes)
    }
}
