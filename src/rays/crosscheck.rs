//! Cross-checks ray backends against each other on one scene: the same random rays through
//! every backend, and per pair of backends the hit agreement and the differences of hit
//! distance `t` and attenuation length `L`, judged against a tolerance derived from what the
//! two backends intersect ([`Tolerance::between`]).
//!
//! Two backends on the *same solid* must agree to their arithmetic: every fast backend has an
//! exact f64 backend of its own solid (`analytic` for the mitred cylinders of
//! `obvhs-segments` and `embree-segments`, `analytic-capsules` for `embree-linear`'s capsule
//! union, `obvhs-mesh` ↔ `embree-mesh` and `analytic-mesh` for the hexagon tubes). Pairs of
//! *different solids* are reported, not judged — except `embree-curve`, whose Catmull-Rom tube
//! has no exact backend: it is judged against the mitred tube with bounds derived from the
//! two surfaces' measured separation δ ([`SceneScale::max_curve_offset_mm`]).
//!
//! The rays are a fixed function of `(seed, index)`, so results do not depend on the number of
//! threads; every backend answers every ray once and pairs are compared from those answers.

use super::select::{self, BackendInfo, Precision, TubeShape};
use super::{Ray, RayBackend};
use crate::geometry::section::Profile;
use crate::geometry::{self, YarnTube, tube};
use glam::{DVec3, Vec3};
use rand::Rng;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use serde::Serialize;
use std::time::Instant;

/// Where a random ray starts, which decides what it exercises.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum RayKind {
    /// From outside the scene, aimed at a random point of its box (a third of them end there).
    Outside,
    /// From a yarn's surface, leaving it, skipping its own yarn: a shadow ray.
    Surface,
    /// From inside a tube, in any direction.
    Inside,
}

/// One random test ray and the yarn its attenuation query skips.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TestRay {
    /// The ray.
    pub ray: Ray,
    /// The yarn the attenuation query skips (a shadow ray's own yarn).
    pub skip_yarn: Option<u32>,
    /// Where the ray starts.
    pub kind: RayKind,
}

/// `n` rays over `tubes`, half from outside, 35 % shadow rays off yarn surfaces, 15 % from
/// inside tubes; ray `k` depends on `(seed, k)` only.
pub fn random_rays(tubes: &[YarnTube], n: usize, seed: u64) -> Vec<TestRay> {
    assert!(!tubes.is_empty(), "random rays need at least one tube");
    let (lo, hi) = geometry::bounds(tubes);
    let flattened: Vec<Option<Flattened>> = tubes.iter().map(Flattened::of).collect();
    (0..n)
        .into_par_iter()
        .map(|k| {
            let mut rng = Pcg64::new(u128::from(seed), k as u128);
            random_ray(tubes, &flattened, lo, hi, &mut rng)
        })
        .collect()
}

/// A flattened tube's section and the height direction of each segment: where its surface
/// lies around a segment, as the exact pieces place it.
struct Flattened {
    profile: Profile,
    heights: Vec<DVec3>,
}

impl Flattened {
    fn of(tube: &YarnTube) -> Option<Self> {
        if tube.round_radius().is_some() {
            return None;
        }
        let centres: Vec<DVec3> = tube.axis.iter().map(|p| p.as_dvec3()).collect();
        Some(Self {
            profile: Profile::new(&tube.section),
            heights: tube::segment_heights(&centres),
        })
    }

    /// The section's point at `u` around segment `k` (axis direction `axis`), as an offset from
    /// the axis, and the outward normal there.
    fn around(&self, k: usize, axis: Vec3, u: f64) -> (Vec3, Vec3) {
        let height = self.heights[k];
        let width = axis.as_dvec3().cross(height);
        let (p, n) = self.profile.point_and_normal(u);
        (
            (height * p.x + width * p.y).as_vec3(),
            (height * n.x + width * n.y).as_vec3(),
        )
    }
}

/// Shadow rays (`Surface`) leave their surface with at least this cosine to the normal
/// (≈ 6° above the tangent plane).
pub const SURFACE_RAY_MIN_COS: f32 = 0.1;

fn random_ray(
    tubes: &[YarnTube],
    flattened: &[Option<Flattened>],
    lo: Vec3,
    hi: Vec3,
    rng: &mut Pcg64,
) -> TestRay {
    let unit = |rng: &mut Pcg64| {
        let z: f32 = rng.random_range(-1.0..=1.0);
        let phi: f32 = rng.random_range(0.0..std::f32::consts::TAU);
        let s = (1.0 - z * z).max(0.0).sqrt();
        Vec3::new(s * phi.cos(), s * phi.sin(), z)
    };
    let in_box = |rng: &mut Pcg64| lo + (hi - lo) * Vec3::from(rng.random::<[f32; 3]>());
    let choice: f32 = rng.random();
    if choice < 0.5 {
        let centre = 0.5 * (lo + hi);
        let origin = centre + 0.75 * (hi - lo).length() * unit(rng);
        let target = in_box(rng);
        let t_max = if rng.random_bool(1.0 / 3.0) {
            (target - origin).length()
        } else {
            f32::INFINITY
        };
        return TestRay {
            ray: Ray::new(origin, target - origin, 0.0, t_max).expect("finite ray"),
            skip_yarn: None,
            kind: RayKind::Outside,
        };
    }
    let yarn = rng.random_range(0..tubes.len());
    let tube = &tubes[yarn];
    let segment = rng.random_range(0..tube.axis.len() - 1);
    let (a, b) = (tube.axis[segment], tube.axis[segment + 1]);
    let axis = (b - a).normalize();
    // The surface point's offset from the axis and the outward normal there.
    let (offset, radial) = match (&flattened[yarn], tube.round_radius()) {
        (None, Some(r)) => {
            let v = unit(rng);
            let radial = (v - v.dot(axis) * axis).normalize_or(axis.any_orthonormal_vector());
            (r * radial, radial)
        }
        (Some(f), _) => f.around(segment, axis, rng.random::<f64>()),
        (None, None) => unreachable!("every flattened tube has its section"),
    };
    if choice < 0.85 {
        // Mid-segment, so that the point is on this segment's wall and not inside the
        // neighbouring piece (inside bends, a wall overhangs its mitre plane by r·tan(θ/2)).
        let p = a + rng.random_range(0.25f32..0.75) * (b - a);
        let origin = p + offset;
        // A direction leaving the surface at least 6° above it, and a start 1e-4 mm out,
        // so that whether the ray meets its own yarn at t ≈ 0 is never decided by rounding.
        let dir = loop {
            let d = unit(rng);
            let c = d.dot(radial);
            if c.abs() >= SURFACE_RAY_MIN_COS {
                break d * c.signum();
            }
        };
        TestRay {
            ray: Ray::new(origin, dir, 1e-4, f32::INFINITY).expect("finite ray"),
            skip_yarn: Some(yarn as u32),
            kind: RayKind::Surface,
        }
    } else {
        let p = a + rng.random::<f32>() * (b - a);
        let origin = p + 0.9 * rng.random::<f32>().sqrt() * offset;
        TestRay {
            ray: Ray::infinite(origin, unit(rng)).expect("finite ray"),
            skip_yarn: None,
            kind: RayKind::Inside,
        }
    }
}

/// One backend's answers to one ray.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Answer {
    /// Distance and yarn of the closest hit.
    pub hit: Option<(f32, u32)>,
    /// Whether any yarn surface lies on the ray.
    pub occluded: bool,
    /// Length of the ray inside yarns, mm (the attenuation query).
    pub length: f32,
}

/// A backend's answers to all rays and how fast it gave them (all threads of the current
/// rayon pool).
#[derive(Clone, Debug, Serialize)]
pub struct BackendRun {
    /// The backend's name.
    pub name: &'static str,
    /// Its answers, one per ray in order (not serialised).
    #[serde(skip)]
    pub answers: Vec<Answer>,
    /// Closest-hit, occlusion and attenuation queries per second, all three counted as one.
    pub rays_per_s: f64,
    /// Closest-hit queries per second.
    pub closest_rays_per_s: f64,
    /// Occlusion queries per second.
    pub occluded_rays_per_s: f64,
    /// Attenuation queries per second.
    pub attenuation_rays_per_s: f64,
}

/// Asks `backend` every question about every ray, timing each kind of query.
pub fn run_backend(backend: &dyn RayBackend, rays: &[TestRay]) -> BackendRun {
    let timed = |f: &(dyn Fn(&TestRay) -> Answer + Sync)| {
        let start = Instant::now();
        let v: Vec<Answer> = rays.par_iter().map(f).collect();
        (v, crate::timing::seconds_since(start))
    };
    let blank = Answer {
        hit: None,
        occluded: false,
        length: 0.0,
    };
    let (hits, t_hit) = timed(&|r| Answer {
        hit: backend.closest_hit(&r.ray).map(|h| (h.t, h.yarn)),
        ..blank
    });
    let (occ, t_occ) = timed(&|r| Answer {
        occluded: backend.occluded(&r.ray),
        ..blank
    });
    let (len, t_len) = timed(&|r| Answer {
        length: backend.attenuation_length(&r.ray, r.skip_yarn),
        ..blank
    });
    let answers = hits
        .iter()
        .zip(&occ)
        .zip(&len)
        .map(|((h, o), l)| Answer {
            hit: h.hit,
            occluded: o.occluded,
            length: l.length,
        })
        .collect();
    let n = rays.len() as f64;
    let rate = |secs: f64| if secs > 0.0 { n / secs } else { f64::INFINITY };
    BackendRun {
        name: backend.name(),
        answers,
        rays_per_s: rate(t_hit + t_occ + t_len),
        closest_rays_per_s: rate(t_hit),
        occluded_rays_per_s: rate(t_occ),
        attenuation_rays_per_s: rate(t_len),
    }
}

/// The size of the numbers a scene produces, for tolerances.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SceneScale {
    /// Largest yarn radius (a flattened yarn's bounding radius), mm.
    pub radius_mm: f64,
    /// Largest |coordinate| a ray point takes: the box's far corner plus the distance from
    /// which outside rays start, mm. `f32` positions are good to `ε₃₂` times this.
    pub extent_mm: f64,
    /// Largest bend between consecutive axis segments, rad.
    pub max_bend_rad: f64,
    /// Largest distance of the polyline from a smooth curve through its samples,
    /// `κ ds² / 8` at the worst joint (κ ≈ bend / ds), mm.
    pub max_sagitta_mm: f64,
    /// Largest distance between the uniform Catmull-Rom curve through the axis samples (as
    /// `embree-curve` builds it, end points extrapolated) and the axis polyline, measured at
    /// 32 points per segment, mm: the separation of the two tubes' surfaces.
    pub max_curve_offset_mm: f64,
}

impl SceneScale {
    /// The scale of the scene made of `tubes`.
    pub fn of(tubes: &[YarnTube]) -> Self {
        let (lo, hi) = geometry::bounds(tubes);
        let far = lo.abs().max(hi.abs()).max_element() + 1.5 * (hi - lo).length();
        let mut bend = 0.0f64;
        let mut sagitta = 0.0f64;
        for tube in tubes {
            for w in tube.axis.windows(3) {
                let (u, v) = ((w[1] - w[0]).as_dvec3(), (w[2] - w[1]).as_dvec3());
                let theta = u.angle_between(v);
                let ds = 0.5 * (u.length() + v.length());
                bend = bend.max(theta);
                sagitta = sagitta.max(theta / ds * ds * ds / 8.0);
            }
        }
        Self {
            max_curve_offset_mm: tubes.iter().map(catmull_rom_offset).fold(0.0, f64::max),
            radius_mm: tubes
                .iter()
                .map(|t| f64::from(t.bounding_radius()))
                .fold(0.0, f64::max),
            extent_mm: f64::from(far),
            max_bend_rad: bend,
            max_sagitta_mm: sagitta,
        }
    }
}

/// Largest distance from the uniform Catmull-Rom curve through `tube`'s samples (end points
/// extrapolated, `2 a₀ − a₁`) to the segment it spans.
fn catmull_rom_offset(tube: &YarnTube) -> f64 {
    let a: Vec<DVec3> = tube.axis.iter().map(|p| p.as_dvec3()).collect();
    let n = a.len();
    if n < 3 {
        return 0.0; // one segment: a straight curve
    }
    let at = |k: isize| -> DVec3 {
        match k {
            -1 => 2.0 * a[0] - a[1],
            k if k as usize == n => 2.0 * a[n - 1] - a[n - 2],
            k => a[k as usize],
        }
    };
    let mut worst = 0.0f64;
    for k in 0..n - 1 {
        let (p0, p1, p2, p3) = (at(k as isize - 1), a[k], a[k + 1], at(k as isize + 2));
        let ab = p2 - p1;
        for i in 1..32 {
            let u = f64::from(i) / 32.0;
            let c = 0.5
                * (2.0 * p1
                    + (p2 - p0) * u
                    + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * u * u
                    + (3.0 * p1 - p0 - 3.0 * p2 + p3) * u * u * u);
            let s = ((c - p1).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
            worst = worst.max(c.distance(p1 + s * ab));
        }
    }
    worst
}

/// `f32` unit round-off.
const EPS32: f64 = f32::EPSILON as f64 / 2.0;

/// How closely two backends must agree, and why. `None` bounds are not checked; a pair with
/// no bound at all intersects two different solids and its difference is reported, not judged
/// (each of the two is judged against an exact backend of its own solid instead).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Tolerance {
    /// Lowest fraction of rays on which both report a closest hit or neither does.
    pub min_hit_agreement: Option<f64>,
    /// Bound on |t_a − t_b| over rays both hit, mm.
    pub max_abs_dt_mm: Option<f64>,
    /// Bound on |L_a − L_b| over all rays, mm.
    pub max_abs_dl_mm: Option<f64>,
    /// Bound on the mean |ΔL| over all rays, mm.
    pub max_mean_abs_dl_mm: Option<f64>,
    /// Closest hits on a shadow ray's own yarn nearer than this are not compared (the ray is
    /// left out of the hit agreement and Δt): the ray starts on one solid's surface, which may
    /// lie this far inside the other's.
    pub own_yarn_hits_below_mm: Option<f64>,
    /// Why the bounds are what they are (e.g. `same … arithmetic`), for the report.
    pub basis: String,
}

impl Tolerance {
    /// The tolerance for backends `a` and `b` on a scene of scale `s`, on rays whose mean
    /// length inside yarns is `mean_length_mm` (by the exact backend).
    pub fn between(
        a: Option<&BackendInfo>,
        b: Option<&BackendInfo>,
        s: &SceneScale,
        mean_length_mm: f64,
    ) -> Self {
        let (Some(a), Some(b)) = (a, b) else {
            return Self::reported("a backend of unknown shape".into());
        };
        let r = s.radius_mm;
        // Rays and tubes are f32: a position carries ~ε₃₂·extent of error either way.
        let rounding = EPS32 * s.extent_mm;
        let f32_maths = a.precision == Precision::F32 || b.precision == Precision::F32;
        // An f32 chord is the difference of the roots of a quadratic; near tangency an error
        // δ in position moves the roots by ~√(2 r δ), the dominant f32 error of a round tube.
        let arithmetic = if f32_maths {
            (8.0 * r * 16.0 * rounding).sqrt() + 64.0 * rounding
        } else {
            // Same f64 formulas on the same f32 inputs: only the order of a sum and the final
            // rounding to f32 differ.
            8.0 * rounding
        };
        let how = if f32_maths {
            "f32 (grazing √(2rδ))"
        } else {
            "f64 (8 ε₃₂ · extent)"
        };
        let same_solid = |what: &str| Self {
            min_hit_agreement: Some(0.9999),
            max_abs_dt_mm: Some(arithmetic),
            max_abs_dl_mm: Some(arithmetic),
            max_mean_abs_dl_mm: None,
            own_yarn_hits_below_mm: None,
            basis: format!("same {what}: {how} arithmetic"),
        };
        use TubeShape::*;
        match (a.shape, b.shape) {
            (MitredCylinders, MitredCylinders) => same_solid("mitred cylinders"),
            (SphereJointed, SphereJointed) => same_solid("capsule unions"),
            (Polygon(m), Polygon(n)) if m == n => Self {
                min_hit_agreement: Some(0.9999),
                // A flat face met at grazing incidence moves t without bound in f32: only the
                // f64 pair has a bound on t and L.
                max_abs_dt_mm: (!f32_maths).then_some(arithmetic),
                max_abs_dl_mm: (!f32_maths).then_some(arithmetic),
                max_mean_abs_dl_mm: None,
                own_yarn_hits_below_mm: None,
                basis: format!("same {n}-gon triangle tubes"),
            },
            (SmoothCurve, MitredCylinders) | (MitredCylinders, SmoothCurve) => {
                // No exact backend of the Catmull-Rom tube exists, so it is judged against
                // the nearest exact solid, the mitred tube, whose surface is everywhere within
                // δ = the curve's largest offset from the polyline (+ f32 rounding of positions;
                // the grazing-ray error of f32 roots moves t, not the surface).
                let delta = s.max_curve_offset_mm + 16.0 * rounding;
                // A shadow ray leaves the polyline tube rising ≥ SURFACE_RAY_MIN_COS per mm
                // along it, so it is clear of a surface δ further out once t ≥ δ / cos.
                let own = delta / f64::from(SURFACE_RAY_MIN_COS);
                Self {
                    // Hit and miss differ only on rays whose decisive pass by a yarn has an
                    // impact parameter within δ of r: a fraction 2δ/(r+δ) of the passes.
                    min_hit_agreement: Some(1.0 - 2.0 * delta / r),
                    // A ray almost along the axis runs inside the δ shell for any length: the
                    // worst Δt and ΔL are unbounded and reported only.
                    max_abs_dt_mm: None,
                    max_abs_dl_mm: None,
                    // The mean is bounded: a ray crosses ~L̄/r surfaces (mean chord of a tube
                    // is 2r, two surfaces per chord), and a surface crossed at angle θ to its
                    // normal adds ≤ δ/cosθ, E[1/cosθ] = 2 over random crossings.
                    max_mean_abs_dl_mm: Some(2.0 * delta * mean_length_mm / r + 64.0 * rounding),
                    own_yarn_hits_below_mm: Some(own),
                    basis: format!(
                        "Catmull-Rom tube vs mitred polyline tube, surfaces ≤ δ = {delta:.2e} mm \
                         apart: hit agreement ≥ 1 − 2δ/r, mean |ΔL| ≤ 2δ L̄/r, worst case \
                         unbounded along the axis (reported); own-yarn hits at t < δ/{} not \
                         compared",
                        SURFACE_RAY_MIN_COS
                    ),
                }
            }
            (SphereJointed, MitredCylinders) | (MitredCylinders, SphereJointed) => {
                Self::reported(format!(
                    "capsule union vs mitred cylinders: round ends reach r = {r:.3} mm past the \
                     flat caps; on the outside of a bend θ the mitre overhangs the joint ball by \
                     a sliver 2 r tan(θ/2) = {:.2e} mm long (cross-solid, reported)",
                    2.0 * r * (s.max_bend_rad / 2.0).tan()
                ))
            }
            (Polygon(n), _) | (_, Polygon(n)) => Self::reported(format!(
                "{n}-gon vs round tube: the polygon's chord is up to 2 r sin(π/{n}) = {:.3} mm \
                 shorter across the axis, unboundedly along it (cylinder error, reported)",
                2.0 * r * (std::f64::consts::PI / n as f64).sin()
            )),
            (SmoothCurve, SphereJointed) | (SphereJointed, SmoothCurve) => Self::reported(format!(
                "Catmull-Rom tube with flat ends vs capsule union with round ends reaching \
                 r = {r:.3} mm further (cross-solid, reported)"
            )),
            _ => Self::reported("different tubes (cross-solid, reported)".into()),
        }
    }

    /// True if any bound is checked.
    pub fn is_judged(&self) -> bool {
        self.min_hit_agreement.is_some()
            || self.max_abs_dt_mm.is_some()
            || self.max_abs_dl_mm.is_some()
            || self.max_mean_abs_dl_mm.is_some()
    }

    fn reported(basis: String) -> Self {
        Self {
            min_hit_agreement: None,
            max_abs_dt_mm: None,
            max_abs_dl_mm: None,
            max_mean_abs_dl_mm: None,
            own_yarn_hits_below_mm: None,
            basis,
        }
    }
}

/// How two backends' answers compare.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PairStats {
    /// Name of the first backend.
    pub a: &'static str,
    /// Name of the second backend.
    pub b: &'static str,
    /// Fraction of the compared rays on which both or neither report a closest hit.
    pub hit_agreement: f64,
    /// Shadow rays left out of the hit comparison: a closest hit on their own yarn nearer
    /// than [`Tolerance::own_yarn_hits_below_mm`].
    pub own_yarn_hits_excluded: usize,
    /// Fraction of rays on which both give the same occlusion answer.
    pub occlusion_agreement: f64,
    /// Over rays both hit: |t_a − t_b|.
    pub max_abs_dt_mm: f64,
    /// Over rays both hit: mean |t_a − t_b|.
    pub mean_abs_dt_mm: f64,
    /// Over all rays: |L_a − L_b|.
    pub max_abs_dl_mm: f64,
    /// Over all rays: mean |L_a − L_b|.
    pub mean_abs_dl_mm: f64,
    /// Index (in the seed's ray sequence) of the ray with the largest |ΔL|, to look it up.
    pub worst_dl_ray: usize,
    /// The bounds the pair was judged against.
    pub tolerance: Tolerance,
    /// Every bound holds.
    pub within_tolerance: bool,
    /// `ok`, `outside_tolerance`, or `reported` (different solids: nothing judged).
    pub verdict: Verdict,
    /// Rays of each kind on which the two disagree on hit or miss: where to look first.
    pub hit_disagreements: KindCounts,
}

/// What a pair's numbers say.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Every bound holds.
    Ok,
    /// Some bound does not hold.
    OutsideTolerance,
    /// The two intersect different solids: the differences are reported, not judged.
    Reported,
}

/// A count per [`RayKind`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct KindCounts {
    /// Rays from outside the scene.
    pub outside: usize,
    /// Shadow rays from yarn surfaces.
    pub surface: usize,
    /// Rays from inside tubes.
    pub inside: usize,
}

impl KindCounts {
    fn add(&mut self, kind: RayKind) {
        match kind {
            RayKind::Outside => self.outside += 1,
            RayKind::Surface => self.surface += 1,
            RayKind::Inside => self.inside += 1,
        }
    }
}

impl PairStats {
    /// Compares the answers of `a` and `b` to `rays`.
    pub fn compare(rays: &[TestRay], a: &BackendRun, b: &BackendRun, tolerance: Tolerance) -> Self {
        let n = a.answers.len().max(1) as f64;
        let (mut hit_agree, mut occ_agree, mut both, mut excluded) = (0usize, 0usize, 0usize, 0);
        let (mut max_dt, mut sum_dt, mut max_dl, mut sum_dl) = (0.0f64, 0.0, 0.0f64, 0.0);
        let mut hit_disagreements = KindCounts::default();
        let own_near = |ray: &TestRay, hit: Option<(f32, u32)>| match (hit, ray.skip_yarn) {
            (Some((t, yarn)), Some(own)) => {
                yarn == own
                    && tolerance
                        .own_yarn_hits_below_mm
                        .is_some_and(|m| f64::from(t) < m)
            }
            _ => false,
        };
        let mut worst_dl_ray = 0;
        for (k, ((x, y), ray)) in a.answers.iter().zip(&b.answers).zip(rays).enumerate() {
            occ_agree += usize::from(x.occluded == y.occluded);
            let dl = f64::from((x.length - y.length).abs());
            if dl > max_dl {
                (max_dl, worst_dl_ray) = (dl, k);
            }
            sum_dl += dl;
            if own_near(ray, x.hit) || own_near(ray, y.hit) {
                excluded += 1;
                continue;
            }
            if x.hit.is_some() == y.hit.is_some() {
                hit_agree += 1;
            } else {
                hit_disagreements.add(ray.kind);
            }
            if let (Some((tx, _)), Some((ty, _))) = (x.hit, y.hit) {
                let dt = f64::from((tx - ty).abs());
                both += 1;
                max_dt = max_dt.max(dt);
                sum_dt += dt;
            }
        }
        let compared = (a.answers.len() - excluded).max(1) as f64;
        let hit_agreement = hit_agree as f64 / compared;
        let mean_abs_dl_mm = sum_dl / n;
        let within = tolerance
            .min_hit_agreement
            .is_none_or(|m| hit_agreement >= m)
            && tolerance.max_abs_dt_mm.is_none_or(|m| max_dt <= m)
            && tolerance.max_abs_dl_mm.is_none_or(|m| max_dl <= m)
            && tolerance
                .max_mean_abs_dl_mm
                .is_none_or(|m| mean_abs_dl_mm <= m);
        let verdict = match (tolerance.is_judged(), within) {
            (false, _) => Verdict::Reported,
            (true, true) => Verdict::Ok,
            (true, false) => Verdict::OutsideTolerance,
        };
        Self {
            a: a.name,
            b: b.name,
            hit_agreement,
            own_yarn_hits_excluded: excluded,
            occlusion_agreement: occ_agree as f64 / n,
            max_abs_dt_mm: max_dt,
            mean_abs_dt_mm: if both > 0 { sum_dt / both as f64 } else { 0.0 },
            max_abs_dl_mm: max_dl,
            mean_abs_dl_mm,
            worst_dl_ray,
            tolerance,
            within_tolerance: within,
            verdict,
            hit_disagreements,
        }
    }
}

/// The whole cross-check of a scene.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// Rays asked of each backend.
    pub rays: usize,
    /// Seed of the rays.
    pub seed: u64,
    /// The scene's scale the tolerances are set from.
    pub scale: SceneScale,
    /// Each backend's answers and speed.
    pub backends: Vec<BackendRun>,
    /// Every pair of backends compared.
    pub pairs: Vec<PairStats>,
}

impl Report {
    /// Pairs whose tolerance is stated and not met.
    pub fn failures(&self) -> impl Iterator<Item = &PairStats> {
        self.pairs.iter().filter(|p| !p.within_tolerance)
    }
}

/// Runs `backends` on `n` random rays from `seed` and compares every pair. `on_backend_done`
/// is called after each backend (for progress).
pub fn cross_check(
    tubes: &[YarnTube],
    backends: &[&dyn RayBackend],
    n: usize,
    seed: u64,
    mut on_backend_done: impl FnMut(&str),
) -> Report {
    let rays = random_rays(tubes, n, seed);
    let runs: Vec<BackendRun> = backends
        .iter()
        .map(|b| {
            let run = run_backend(*b, &rays);
            on_backend_done(b.name());
            run
        })
        .collect();
    let scale = SceneScale::of(tubes);
    let mut pairs = Vec::new();
    for (i, a) in runs.iter().enumerate() {
        for b in &runs[i + 1..] {
            // The mean length inside yarns sets the scale of a mean |ΔL|; either backend's
            // mean will do for a bound (they differ by that |ΔL|): take the larger.
            let mean_length = [a, b]
                .map(|r| {
                    r.answers.iter().map(|x| f64::from(x.length)).sum::<f64>() / n.max(1) as f64
                })
                .into_iter()
                .fold(0.0, f64::max);
            let tol = Tolerance::between(
                select::info(a.name).ok(),
                select::info(b.name).ok(),
                &scale,
                mean_length,
            );
            pairs.push(PairStats::compare(&rays, a, b, tol));
        }
    }
    Report {
        rays: n,
        seed,
        scale,
        backends: runs,
        pairs,
    }
}
