//! The Embree [`RayBackend`]s: yarn tubes as round Catmull-Rom curves (`embree-curve`), round
//! linear curves (`embree-linear`), N-gon triangle tubes (`embree-mesh`) or exact clipped
//! cylinder pieces as user geometry (`embree-segments`). Every yarn is its own geometry, so
//! Embree's geometry id is the yarn index.
//!
//! # Queries
//!
//! `closest_hit` is one `rtcIntersect1` (the filter accepts the first candidate); `occluded` is
//! `rtcOccluded1`, and `occluded_many` uses 16-ray packets. `attenuation_length` is one
//! `rtcIntersect1` whose filter records and rejects every candidate, so one traversal visits
//! every crossing in `[t_min, t_max]` (faster than re-casting from each hit,
//! `docs/bench/embree.md`). The crossings are then:
//! 1. **de-duplicated** in the filter: a crossing of the same yarn, in the same sense, within
//!    `merge_distance` (1e-4 r) of a recorded one is merged (double reports at joints);
//! 2. **paired by normal**, per yarn, sorted by `t`: `Ng · dir < 0` is an entry (the nearer hit
//!    is not always the entry on a bent yarn). A run of entries (or exits) closer than
//!    `collapse_distance` (1e-2 r) is one crossing — measured: a grazing curve hit is reported
//!    100–300 times over ~1e-3 mm. A yarn whose first crossing is an exit holds the origin, one
//!    still entered at the end holds the end; both claims are checked against the axis polyline;
//! 3. **recovered** when inconsistent (two entries or exits in a row, a start or end inside a
//!    yarn not holding it, an infinite ray ending inside: Embree missed a crossing, measured at
//!    joints, `tests/embree_fabric.rs`). `embree-linear` then recomputes that yarn exactly from
//!    its own solid ([`CapsuleChain`]); `embree-curve` from the mitred cylinder pieces
//!    ([`SegmentCylinder`]), within the curve's offset from the polyline; `embree-mesh` (robust
//!    mode, never seen failing) re-casts with the origin nudged sideways by 1e-5 r, then 10 and
//!    100 times that. Counted in [`PairingStats`].
//!
//! Known limitation, measured on rays aimed exactly at joint points: Embree's Catmull-Rom curve
//! sometimes misses *both* crossings of a yarn (2.7 % of such rays), which no pairing can
//! detect; `embree-linear` and `embree-segments` get those rays right.
//!
//! `embree-segments` tiles the tube by the cylinder pieces cut by the bisector planes at the
//! joints ([`SegmentCylinder`], as `analytic` and `obvhs-segments`): its intersect callback adds
//! each piece's exact f64 chord and reports no hit, so there is no pairing for a joint to break
//! (Embree calls no filter functions for user geometry). Its `occluded_many` uses single rays.
//!
//! # Tube ends
//!
//! - `embree-curve`: round cubic curves are open, so each end is closed by an oriented disc. The
//!   axis samples are the control points plus one extrapolated point per end (`2 a₀ − a₁`), so
//!   the end tangent is the end segment's and a straight yarn stays straight.
//! - `embree-linear`: Embree's end spheres. Measured (Embree 3.13.5): rays within ~1e-4 rad of
//!   an end segment's direction miss its end sphere; of 100 000 cross-check rays, 3 starting
//!   inside a yarn got no crossing of it and 1 from outside only the exit. So a yarn whose end
//!   segment the ray runs along (within [`PARALLEL_END_RAD`] and the radius) or whose tube may
//!   hold the start (within 1.01 r of the axis) is a *suspect*, answered from its exact solid
//!   ([`CapsuleChain`]) in all three queries; a nearest hit that is an exit from a yarn not
//!   holding the start is replaced by the exact entry. Counted in
//!   [`PairingStats::exact_suspects`].
//! - `embree-mesh`: the flat N-gon caps of [`tube::mesh`].
//! - `embree-segments`: flat caps perpendicular to the end segments.

use super::device::{Device, EmbreeError};
use super::scene::{Crossing, CurveBasis, Scene, SceneBuilder};
use crate::geometry::{YarnTube, tube};
use crate::rays::solid::{CapsuleChain, TubeError, YarnPieces};
use crate::rays::{Hit, Ray, RayBackend};
use glam::Vec3;
use std::cell::RefCell;
use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

/// Rays closer than this to an end segment's direction (rad) are answered from the exact
/// solid for that yarn: Embree misses end spheres below ~1e-4 rad (measured) and finds them
/// from 1e-3 rad on.
pub const PARALLEL_END_RAD: f32 = 2e-3;

/// How many times a ray whose crossings do not pair is re-cast.
pub const MAX_NUDGES: usize = 3;

/// How the yarn tubes are given to Embree.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TubeShape {
    /// Round Catmull-Rom curves through the axis samples, closed by flat discs.
    Curve,
    /// Round linear curves between the axis samples (cone segments joined by spheres).
    Linear,
    /// Triangle tubes with an N-gon cross-section inscribed in the yarn's section.
    Mesh {
        /// Sides of the cross-section, at least 3.
        sides: usize,
    },
    /// User geometry: exact cylinder pieces between the bisector planes at the joints.
    Segments,
}

impl TubeShape {
    /// Every shape, with the paper's 6-sided mesh.
    pub const ALL: [TubeShape; 4] = [
        TubeShape::Curve,
        TubeShape::Linear,
        TubeShape::Mesh { sides: 6 },
        TubeShape::Segments,
    ];

    /// The shape a backend name (as [`backend_name`](Self::backend_name) gives) stands for;
    /// `embree-mesh` has 6 sides.
    pub fn from_backend_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|s| s.backend_name() == name)
    }

    /// The backend's name in [`crate::rays::select`] (e.g. `embree-curve`).
    pub fn backend_name(self) -> &'static str {
        match self {
            TubeShape::Curve => "embree-curve",
            TubeShape::Linear => "embree-linear",
            TubeShape::Mesh { sides } => match sides {
                8 => "embree-mesh-8",
                12 => "embree-mesh-12",
                24 => "embree-mesh-24",
                _ => "embree-mesh",
            },
            TubeShape::Segments => "embree-segments",
        }
    }
}

/// How often attenuation queries needed recovery (see the module documentation).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PairingStats {
    /// Attenuation queries answered.
    pub queries: u64,
    /// Yarns (on any ray) whose crossings did not pair and whose length was recomputed from
    /// their exact pieces.
    pub exact_fallback: u64,
    /// Queries with a yarn whose crossings did not pair and that has no exact pieces
    /// (`embree-mesh`), recast.
    pub recast: u64,
    /// Queries that still did not pair after [`MAX_NUDGES`] recasts: answered from the
    /// crossings that did pair.
    pub unresolved: u64,
    /// Queries (of any kind, `embree-linear`) with a suspect yarn answered exactly: the ray runs
    /// along one of its end segments or may start inside it.
    pub exact_suspects: u64,
}

#[derive(Default)]
struct Counters {
    queries: AtomicU64,
    exact: AtomicU64,
    recast: AtomicU64,
    unresolved: AtomicU64,
    suspects: AtomicU64,
}

/// Yarn tubes in an Embree scene.
pub struct EmbreeBackend {
    scene: Scene,
    shape: TubeShape,
    /// Geometry id of the end discs (`embree-curve`); disc `2 y + e` closes end `e` of yarn `y`.
    caps: Option<u32>,
    /// Outward normals of the end discs.
    cap_normals: Vec<Vec3>,
    /// The yarns' axes and sections, to check a claim that a ray starts or ends inside a yarn.
    tubes: Vec<YarnTube>,
    /// Each flattened yarn's segment height directions ([`tube::segment_heights`]), built on
    /// first use by [`Self::contains`].
    heights: Vec<OnceLock<Vec<glam::DVec3>>>,
    /// The exact solid of each yarn (`embree-curve` and `embree-linear`), to recompute a yarn
    /// whose crossings do not pair: built on first use ([`Self::exact`]), since few yarns ever
    /// need it and a 641 × 641 draft's pieces would take 1.5 GB.
    exact: Vec<OnceLock<Option<ExactYarn>>>,
    /// `embree-linear`: each yarn's two ends as (yarn, end sample, unit end-segment direction),
    /// to find rays running along them.
    ends: Vec<(u32, Vec3, Vec3)>,
    /// `embree-linear`: each yarn's box grown by 1 %, to find yarns that may hold a ray's start.
    boxes: Vec<(Vec3, Vec3)>,
    merge_distance: f32,
    /// Same-sense crossings of one yarn closer than this are one crossing (see `paired_length`).
    collapse_distance: f32,
    nudge: f32,
    counters: Counters,
}

/// Buffers of the current attenuation query, reused to avoid allocations per ray.
#[derive(Default)]
struct Scratch {
    raw: Vec<Crossing>,
    sorted: Vec<(u32, f32, bool)>,
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = RefCell::new(Scratch::default());
}

impl EmbreeBackend {
    /// Uploads `tubes` to a new Embree device as `shape`.
    pub fn new(tubes: &[YarnTube], shape: TubeShape) -> Result<Self, EmbreeError> {
        Self::with_device(&Device::new()?, tubes, shape)
    }

    /// Uploads `tubes` as `shape` to an existing `device` (devices can be shared between scenes).
    pub fn with_device(
        device: &Device,
        tubes: &[YarnTube],
        shape: TubeShape,
    ) -> Result<Self, EmbreeError> {
        if tubes.is_empty() {
            return Err(EmbreeError::BadTube {
                yarn: 0,
                reason: "no yarns".into(),
            });
        }
        // Validating `embree-segments` cuts the pieces; they are kept for the upload.
        let mut pieces = tubes
            .iter()
            .enumerate()
            .map(|(yarn, tube)| {
                validate(tube, shape).map_err(|reason| EmbreeError::BadTube { yarn, reason })
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut builder = SceneBuilder::new(device, matches!(shape, TubeShape::Mesh { .. }))?;
        for (tube, pieces) in tubes.iter().zip(&mut pieces) {
            // Round curves are refused for flattened yarns by `validate`.
            let r = tube.round_radius().unwrap_or(0.0);
            let n = tube.axis.len() - 1; // segments
            match shape {
                TubeShape::Curve => {
                    let a: &[Vec3] = &tube.axis;
                    let mut control = Vec::with_capacity(n + 3);
                    control.push(with_radius(2.0 * a[0] - a[1], r));
                    control.extend(a.iter().map(|&p| with_radius(p, r)));
                    control.push(with_radius(2.0 * a[n] - a[n - 1], r));
                    let starts: Vec<u32> = (0..n as u32).collect();
                    builder.add_round_curves(CurveBasis::CatmullRom, &control, &starts)?;
                }
                TubeShape::Linear => {
                    let control: Vec<[f32; 4]> =
                        tube.axis.iter().map(|&p| with_radius(p, r)).collect();
                    let starts: Vec<u32> = (0..n as u32).collect();
                    builder.add_round_curves(CurveBasis::Linear, &control, &starts)?;
                }
                TubeShape::Mesh { sides } => {
                    let mesh = tube::mesh(tube, sides);
                    builder.add_triangles(&mesh.positions, &mesh.triangles)?;
                }
                TubeShape::Segments => {
                    let pieces = pieces.take().expect("validate cuts the pieces");
                    builder.add_clipped_cylinders(pieces)?;
                }
            }
        }
        let mut cap_normals = Vec::new();
        let caps = if shape == TubeShape::Curve {
            let mut discs = Vec::with_capacity(2 * tubes.len());
            for tube in tubes {
                let a: &[Vec3] = &tube.axis;
                let n = a.len() - 1;
                let r = tube.round_radius().unwrap_or(0.0);
                discs.push(with_radius(a[0], r));
                cap_normals.push((a[0] - a[1]).normalize());
                discs.push(with_radius(a[n], r));
                cap_normals.push((a[n] - a[n - 1]).normalize());
            }
            let normals: Vec<[f32; 3]> = cap_normals.iter().map(|n| n.to_array()).collect();
            Some(builder.add_oriented_discs(&discs, &normals)?)
        } else {
            None
        };
        let scene = builder.commit()?;
        // The smallest reach of any section from its axis (a flattened yarn's half-height).
        let min_radius = tubes
            .iter()
            .map(|t| t.section.half_width().min(t.section.half_height()) as f32)
            .fold(f32::INFINITY, f32::min);
        let (lo, hi) = crate::geometry::bounds(tubes);
        let extent = (hi - lo).length().max(lo.abs().max(hi.abs()).length());
        Ok(Self {
            scene,
            shape,
            tubes: tubes.to_vec(),
            heights: tubes.iter().map(|_| OnceLock::new()).collect(),
            exact: tubes.iter().map(|_| OnceLock::new()).collect(),
            ends: if shape == TubeShape::Linear {
                tubes
                    .iter()
                    .enumerate()
                    .flat_map(|(y, t)| {
                        let (a, n) = (&t.axis, t.axis.len());
                        [
                            (y as u32, a[0], (a[1] - a[0]).normalize()),
                            (y as u32, a[n - 1], (a[n - 1] - a[n - 2]).normalize()),
                        ]
                    })
                    .collect()
            } else {
                Vec::new()
            },
            boxes: if shape == TubeShape::Linear {
                tubes
                    .iter()
                    .map(|t| {
                        let (lo, hi) = t.bounds();
                        let grow = Vec3::splat(0.01 * t.bounding_radius());
                        (lo - grow, hi + grow)
                    })
                    .collect()
            } else {
                Vec::new()
            },
            caps,
            cap_normals,
            // Far below any real gap between two crossings of one yarn in one sense (which need
            // an opposite crossing between them), above the f32 noise of one crossing's t.
            merge_distance: 1e-4 * min_radius + 8.0 * f32::EPSILON * extent,
            collapse_distance: 1e-2 * min_radius,
            nudge: 1e-5 * min_radius,
            counters: Counters::default(),
        })
    }

    /// The underlying scene, for lower-level queries.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The tube shape the scene was built with.
    pub fn shape(&self) -> TubeShape {
        self.shape
    }

    /// The Embree version in use, e.g. `Embree 3.13.5`.
    pub fn embree_version(&self) -> &str {
        self.scene.device().version()
    }

    /// Recovery counts of attenuation queries since the backend was built.
    pub fn pairing_stats(&self) -> PairingStats {
        PairingStats {
            queries: self.counters.queries.load(Ordering::Relaxed),
            exact_fallback: self.counters.exact.load(Ordering::Relaxed),
            recast: self.counters.recast.load(Ordering::Relaxed),
            unresolved: self.counters.unresolved.load(Ordering::Relaxed),
            exact_suspects: self.counters.suspects.load(Ordering::Relaxed),
        }
    }

    /// Every distinct crossing of `ray` (after de-duplication, unsorted), as yarn index,
    /// distance and sense. For tests and diagnostics.
    pub fn crossings(&self, ray: &Ray) -> Vec<(u32, f32, bool)> {
        let mut raw = Vec::new();
        self.scene.crossings(ray, self.merge_distance, &mut raw);
        raw.iter().map(|c| self.classify(c, ray.dir())).collect()
    }

    /// (yarn, t, entering) of a crossing.
    fn classify(&self, c: &Crossing, dir: Vec3) -> (u32, f32, bool) {
        if Some(c.geometry) == self.caps {
            let outward = self.cap_normals[c.primitive as usize];
            (c.primitive / 2, c.t, outward.dot(dir) < 0.0)
        } else {
            (c.geometry, c.t, c.entering)
        }
    }

    fn outward_normal(&self, c: &Crossing) -> Vec3 {
        if Some(c.geometry) == self.caps {
            self.cap_normals[c.primitive as usize]
        } else {
            c.normal.normalize_or_zero()
        }
    }

    /// Length inside yarns from the crossings in `raw`, or `None` if some yarn's crossings do
    /// not pair and it has no exact pieces to fall back on. `sorted` is scratch space.
    fn paired_length(
        &self,
        ray: &Ray,
        skip_yarn: Option<u32>,
        raw: &[Crossing],
        sorted: &mut Vec<(u32, f32, bool)>,
        lenient: bool,
    ) -> Option<f32> {
        sorted.clear();
        sorted.extend(
            raw.iter()
                .map(|c| self.classify(c, ray.dir()))
                .filter(|&(yarn, _, _)| Some(yarn) != skip_yarn),
        );
        // Per yarn by distance; at equal distance an entry before an exit (a tangent ray).
        sorted.sort_unstable_by(|a, b| (a.0, a.1, !a.2).partial_cmp(&(b.0, b.1, !b.2)).unwrap());
        let mut total = 0.0f64;
        for group in sorted.chunk_by(|a, b| a.0 == b.0) {
            let yarn = group[0].0;
            if let Some(len) = self.yarn_length(ray, yarn, group, lenient) {
                total += len;
            } else if let Some(exact) = self.exact(yarn) {
                self.counters.exact.fetch_add(1, Ordering::Relaxed);
                total += exact.length(ray);
            } else {
                return None;
            }
        }
        Some(total as f32)
    }

    /// Length inside one yarn from its crossings `group` (sorted by distance), or `None` if
    /// they do not pair (see the module documentation); `lenient` skips what does not pair.
    fn yarn_length(
        &self,
        ray: &Ray,
        yarn: u32,
        group: &[(u32, f32, bool)],
        lenient: bool,
    ) -> Option<f64> {
        let mut total = 0.0f64;
        let mut inside_since: Option<f32> = None;
        let mut last_exit: Option<f32> = None;
        for &(_, t, entering) in group {
            match (entering, inside_since, last_exit) {
                (true, None, _) => inside_since = Some(t),
                // A cluster of entries (one crossing reported at scattered distances, as
                // curves do at grazing incidence): the ray is inside from the last of them.
                (true, Some(t0), _) if t - t0 <= self.collapse_distance => {
                    inside_since = Some(t);
                }
                (false, Some(t0), _) => {
                    total += f64::from(t - t0);
                    inside_since = None;
                    last_exit = Some(t);
                }
                // A cluster of exits: the ray left at the first of them.
                (false, None, Some(t1)) if t - t1 <= self.collapse_distance => {}
                // First crossing an exit: the origin is inside this yarn — or Embree missed
                // the entry, which the check tells apart.
                (false, None, None) if lenient || self.contains(yarn, ray.at(ray.t_min())) => {
                    total += f64::from(t - ray.t_min());
                    last_exit = Some(t);
                }
                _ if lenient => {}
                _ => return None,
            }
        }
        if let Some(t0) = inside_since {
            if ray.t_max().is_finite() && (lenient || self.contains(yarn, ray.at(ray.t_max()))) {
                total += f64::from(ray.t_max() - t0);
            } else if !lenient {
                return None;
            }
        }
        Some(total)
    }
}

impl EmbreeBackend {
    /// The suspect yarns of `ray` (other than `skip`), answered from their exact solids (see
    /// the module documentation): those one of whose end segments the ray runs along, within
    /// [`PARALLEL_END_RAD`] and the yarn's radius of its end sample, and those that may hold
    /// the ray's start. Empty except for `embree-linear`.
    fn suspects(&self, ray: &Ray, skip: Option<u32>) -> Vec<u32> {
        let mut yarns: Vec<u32> = Vec::new();
        if self.shape != TubeShape::Linear {
            return yarns;
        }
        let cos_limit = PARALLEL_END_RAD.cos();
        for &(yarn, end, dir) in &self.ends {
            if Some(yarn) == skip || yarns.last() == Some(&yarn) {
                continue;
            }
            let w = end - ray.origin();
            let off_line = (w - w.dot(ray.dir()) * ray.dir()).length();
            if ray.dir().dot(dir).abs() >= cos_limit
                && off_line <= self.tubes[yarn as usize].bounding_radius() * 1.01
            {
                yarns.push(yarn);
            }
        }
        let start = ray.at(ray.t_min());
        for (yarn, (lo, hi)) in (0u32..).zip(&self.boxes) {
            if Some(yarn) != skip
                && start.cmpge(*lo).all()
                && start.cmple(*hi).all()
                && !yarns.contains(&yarn)
                && self.contains(yarn, start)
            {
                yarns.push(yarn);
            }
        }
        if !yarns.is_empty() {
            self.counters.suspects.fetch_add(1, Ordering::Relaxed);
        }
        yarns
    }

    /// `yarn`'s exact solid: mitred cylinder pieces (`embree-curve`) or a capsule chain
    /// (`embree-linear`), the same whenever it is built; `None` for the other shapes.
    fn exact(&self, yarn: u32) -> Option<&ExactYarn> {
        let y = yarn as usize;
        self.exact[y]
            .get_or_init(|| {
                let tube = &self.tubes[y];
                match self.shape {
                    TubeShape::Curve => YarnPieces::new(tube, y).ok().map(ExactYarn::Mitred),
                    TubeShape::Linear => CapsuleChain::new(tube, y).ok().map(ExactYarn::Capsules),
                    _ => None,
                }
            })
            .as_ref()
    }

    /// The first surface of `yarn`'s exact solid on `ray`, as a hit.
    fn exact_hit(&self, ray: &Ray, yarn: u32) -> Option<Hit> {
        let Some(ExactYarn::Capsules(chain)) = self.exact(yarn) else {
            return None;
        };
        let (o, d) = (ray.origin().as_dvec3(), ray.dir().as_dvec3());
        let (t0, t1) = (f64::from(ray.t_min()), f64::from(ray.t_max()));
        let t = chain.first_surface(o, d, t0, t1, &mut Vec::new())?;
        let point = o + t * d;
        let (primitive, normal) = chain.normal_at(point);
        Some(Hit {
            yarn,
            primitive,
            t: t as f32,
            point: point.as_vec3(),
            normal: normal.as_vec3(),
        })
    }

    /// Whether `p` lies inside yarn `yarn`, to within 1 % of its size (the shapes differ
    /// from the polyline's capsules by less: Catmull-Rom bulges, inscribed N-gons, flat caps).
    /// Linear in the yarn's samples, but only asked when a ray seems to start or end inside.
    fn contains(&self, yarn: u32, p: Vec3) -> bool {
        let tube = &self.tubes[yarn as usize];
        if let Some(r) = tube.round_radius() {
            let reach = r * 1.01;
            return tube.segments().any(|(a, b)| {
                let ab = b - a;
                let s = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
                (a + s * ab).distance_squared(p) <= reach * reach
            });
        }
        let heights = self.heights[yarn as usize].get_or_init(|| {
            let centres: Vec<glam::DVec3> = tube.axis.iter().map(|a| a.as_dvec3()).collect();
            tube::segment_heights(&centres)
        });
        let p = p.as_dvec3();
        tube.segments().zip(heights).any(|((a, b), &height)| {
            let (a, b) = (a.as_dvec3(), b.as_dvec3());
            let ab = b - a;
            let s = ((p - a).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            let off = (p - (a + s * ab)) / 1.01;
            let width = ab.normalize().cross(height);
            tube.section.contains(off.dot(height), off.dot(width))
        })
    }
}

/// A yarn's exact solid, for a yarn whose Embree crossings do not pair.
enum ExactYarn {
    /// Mitred cylinder pieces with flat end caps (for `embree-curve`: the nearest exact solid).
    Mitred(YarnPieces),
    /// The union of capsules: exactly `embree-linear`'s solid.
    Capsules(CapsuleChain),
}

impl ExactYarn {
    /// Length of `ray`'s interval inside the yarn, in `f64`.
    fn length(&self, ray: &Ray) -> f64 {
        let (o, d) = (ray.origin().as_dvec3(), ray.dir().as_dvec3());
        let (t0, t1) = (f64::from(ray.t_min()), f64::from(ray.t_max()));
        match self {
            ExactYarn::Mitred(pieces) => pieces
                .iter()
                .filter_map(|p| p.chord(o, d, t0, t1))
                .map(|c| c.length())
                .sum(),
            ExactYarn::Capsules(chain) => chain.length(o, d, t0, t1),
        }
    }
}

fn with_radius(p: Vec3, r: f32) -> [f32; 4] {
    [p.x, p.y, p.z, r]
}

/// Refuses a tube `shape` cannot trace, with the reason; for `embree-segments`, returns the
/// pieces the check cut.
fn validate(tube: &YarnTube, shape: TubeShape) -> Result<Option<YarnPieces>, String> {
    if matches!(shape, TubeShape::Curve | TubeShape::Linear) && tube.round_radius().is_none() {
        return Err(format!(
            "it has a {} section, and {} traces round curves only: use embree-segments (exact) \
             or embree-mesh",
            tube.section.shape_name(),
            shape.backend_name()
        ));
    }
    tube.section.validate().map_err(|e| e.to_string())?;
    let r = tube.bounding_radius();
    if !(r.is_finite() && r > 0.0) {
        return Err(format!("radius {r} is not a positive finite number"));
    }
    if tube.axis.len() < 2 {
        return Err(format!("{} axis samples; a tube needs 2", tube.axis.len()));
    }
    if let Some(k) = tube.axis.iter().position(|p| !p.is_finite()) {
        return Err(format!("axis sample {k} is not finite"));
    }
    if let Some(k) = tube.axis.windows(2).position(|w| w[0] == w[1]) {
        return Err(format!("axis samples {k} and {} coincide", k + 1));
    }
    match shape {
        TubeShape::Mesh { sides } if sides < 3 => {
            return Err(format!("{sides} sides; a tube mesh needs at least 3"));
        }
        TubeShape::Segments => {
            return match YarnPieces::new(tube, 0) {
                Ok(pieces) => Ok(Some(pieces)),
                Err(TubeError::JointTooSharp { segment, .. }) => Err(format!(
                    "the axis bends too sharply around segment {segment} for radius {r} mm: \
                     the mitre planes of its joints meet inside the tube, so it cannot be cut \
                     into exact pieces"
                )),
                // The checks above refuse everything else first.
                Err(e) => Err(e.to_string()),
            };
        }
        // Embree's swept-sphere cubic curves need the radius below the curvature radius.
        TubeShape::Curve => {
            if let Some((k, rc)) = tube.axis.windows(3).enumerate().find_map(|(k, w)| {
                let rc = circumradius(w[0], w[1], w[2]);
                (rc <= r).then_some((k + 1, rc))
            }) {
                return Err(format!(
                    "radius {r} mm exceeds the axis's curvature radius {rc} mm at sample {k}: cannot be a round curve"
                ));
            }
        }
        _ => {}
    }
    Ok(None)
}

/// Radius of the circle through three points (infinite if collinear).
fn circumradius(a: Vec3, b: Vec3, c: Vec3) -> f32 {
    let (u, v) = (b - a, c - a);
    let cross = u.cross(v).length();
    if cross == 0.0 {
        return f32::INFINITY;
    }
    u.length() * v.length() * (c - b).length() / (2.0 * cross)
}

impl RayBackend for EmbreeBackend {
    fn name(&self) -> &'static str {
        self.shape.backend_name()
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let embree = self.scene.closest(ray).map(|c| {
            let (yarn, t, _) = self.classify(&c, ray.dir());
            Hit {
                yarn,
                primitive: c.primitive,
                t,
                point: ray.at(t),
                normal: self.outward_normal(&c),
            }
        });
        if self.shape != TubeShape::Linear {
            return embree;
        }
        let suspects = self.suspects(ray, None);
        // An exit from a yarn that cannot hold the start: Embree missed the entry.
        let missed_entry = embree
            .filter(|h| !h.is_entry(ray) && !suspects.contains(&h.yarn))
            .map(|h| h.yarn);
        let embree = embree.filter(|_| missed_entry.is_none());
        suspects
            .into_iter()
            .chain(missed_entry)
            .filter_map(|yarn| self.exact_hit(ray, yarn))
            .chain(embree)
            .min_by(|a, b| a.t.total_cmp(&b.t))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.scene.occluded(ray)
            || self
                .suspects(ray, None)
                .into_iter()
                .any(|yarn| self.exact_hit(ray, yarn).is_some())
    }

    fn occluded_many(&self, rays: &[Ray], out: &mut [bool]) {
        if self.shape == TubeShape::Segments {
            for (r, o) in rays.iter().zip(out.iter_mut()) {
                *o = self.scene.occluded(r);
            }
            return;
        }
        for (rays, out) in rays.chunks(16).zip(out.chunks_mut(16)) {
            self.scene.occluded16(rays, out);
        }
        if self.shape == TubeShape::Linear {
            for (r, o) in rays.iter().zip(out.iter_mut()).filter(|(_, o)| !**o) {
                *o = self
                    .suspects(r, None)
                    .into_iter()
                    .any(|yarn| self.exact_hit(r, yarn).is_some());
            }
        }
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        self.counters.queries.fetch_add(1, Ordering::Relaxed);
        if self.shape == TubeShape::Segments {
            return self.scene.pieces_length(ray, skip_yarn) as f32;
        }
        let suspects = self.suspects(ray, skip_yarn);
        if !suspects.is_empty() {
            // Those yarns exactly, every other from Embree's crossings as usual.
            let exact: f64 = suspects
                .iter()
                .filter_map(|&y| self.exact(y))
                .map(|e| e.length(ray))
                .sum();
            let rest = SCRATCH.with_borrow_mut(|Scratch { raw, sorted }| {
                raw.clear();
                self.scene.crossings(ray, self.merge_distance, raw);
                raw.retain(|c| !suspects.contains(&self.classify(c, ray.dir()).0));
                // Every `embree-linear` yarn has an exact solid to fall back on: never `None`.
                self.paired_length(ray, skip_yarn, raw, sorted, false)
                    .unwrap_or(0.0)
            });
            return rest + exact as f32;
        }
        SCRATCH.with_borrow_mut(|Scratch { raw, sorted }| {
            raw.clear();
            self.scene.crossings(ray, self.merge_distance, raw);
            if let Some(len) = self.paired_length(ray, skip_yarn, raw, sorted, false) {
                return len;
            }
            self.counters.recast.fetch_add(1, Ordering::Relaxed);
            let (u, v) = ray.dir().any_orthonormal_pair();
            for k in 0..MAX_NUDGES {
                // Growing steps (1, 10, 100 × nudge) in turning directions: the smallest move
                // that gets off the joint changes the answer least.
                let angle = std::f32::consts::TAU * k as f32 / MAX_NUDGES as f32;
                let step = self.nudge * 10f32.powi(k as i32);
                let side = step * (u * angle.cos() + v * angle.sin());
                let Ok(moved) = Ray::new(ray.origin() + side, ray.dir(), ray.t_min(), ray.t_max())
                else {
                    break;
                };
                raw.clear();
                self.scene.crossings(&moved, self.merge_distance, raw);
                if let Some(len) = self.paired_length(&moved, skip_yarn, raw, sorted, false) {
                    return len;
                }
            }
            self.counters.unresolved.fetch_add(1, Ordering::Relaxed);
            raw.clear();
            self.scene.crossings(ray, self.merge_distance, raw);
            self.paired_length(ray, skip_yarn, raw, sorted, true)
                .unwrap_or(0.0)
        })
    }
}
