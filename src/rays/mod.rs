//! Ray queries against the yarn tubes, behind one trait ([`RayBackend`]) so that every later
//! stage (shadow masks, attenuation through yarns, camera rays) is written once and runs on
//! any backend. One module per family of backends, each backend naming itself:
//!
//! - [`embree`]: Debian's Embree (3.13) or Embree 4 through our own FFI, with the tubes as
//!   round curves, round linear curves, triangle meshes or exact cylinder pieces;
//! - [`obvhs`]: a pure-Rust BVH, the fallback and the cross-check of every Embree query;
//! - [`analytic`]: the exact backends, in double precision, without acceleration structure;
//! - [`solid`]: the exact `f64` solids (mitred cylinders, capsules, triangle tubes) that all
//!   three families intersect.
//!
//! [`select`] builds any of them by name (it imports the backends, never the reverse);
//! [`crosscheck`] compares them. Every backend numbers yarns as their index in the
//! `&[YarnTube]` it was built from.

pub mod analytic;
pub mod behind;
pub mod crosscheck;
#[allow(unsafe_code)]
pub mod embree;
pub mod obvhs;
pub mod select;
pub mod solid;

use glam::Vec3;
use thiserror::Error;

/// A ray with a unit direction; distances `t` are in mm along it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    origin: Vec3,
    dir: Vec3,
    t_min: f32,
    t_max: f32,
}

/// Why [`Ray::new`] refused a ray.
#[derive(Debug, Error, PartialEq)]
pub enum RayError {
    /// The origin is not finite.
    #[error("ray origin {0} is not finite")]
    Origin(Vec3),
    /// The direction is zero or not finite.
    #[error("ray direction {0} is zero or not finite")]
    Direction(Vec3),
    /// `t_min < 0`, `t_max < t_min` or either is NaN.
    #[error("ray interval [{0}, {1}] is empty or NaN")]
    Interval(f32, f32),
}

impl Ray {
    /// A ray from `origin` along `dir` (normalised here: backends differ in how they treat
    /// unnormalised directions, so none ever sees one), covering `t ∈ [t_min, t_max]` in mm.
    pub fn new(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> Result<Self, RayError> {
        if !origin.is_finite() {
            return Err(RayError::Origin(origin));
        }
        let len = dir.length();
        if !(len.is_finite() && len > 0.0) {
            return Err(RayError::Direction(dir));
        }
        if !(t_min >= 0.0 && t_max >= t_min) {
            return Err(RayError::Interval(t_min, t_max));
        }
        Ok(Self {
            origin,
            dir: dir / len,
            t_min,
            t_max,
        })
    }

    /// A ray over `[0, ∞)`.
    pub fn infinite(origin: Vec3, dir: Vec3) -> Result<Self, RayError> {
        Self::new(origin, dir, 0.0, f32::INFINITY)
    }

    /// Where the ray starts (at `t = 0`), mm.
    pub fn origin(&self) -> Vec3 {
        self.origin
    }
    /// Unit direction.
    pub fn dir(&self) -> Vec3 {
        self.dir
    }
    /// Start of the covered interval, mm.
    pub fn t_min(&self) -> f32 {
        self.t_min
    }
    /// End of the covered interval, mm (may be infinite).
    pub fn t_max(&self) -> f32 {
        self.t_max
    }
    /// The point at distance `t` along the ray.
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + t * self.dir
    }
}

/// The nearest surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Index of the yarn in the backend's tube list.
    pub yarn: u32,
    /// Backend-specific primitive within the yarn (segment or triangle), a hint for `(u,v)`.
    pub primitive: u32,
    /// Distance along the ray, mm.
    pub t: f32,
    /// Hit point, mm.
    pub point: Vec3,
    /// Unit geometric normal, pointing out of the tube.
    pub normal: Vec3,
}

impl Hit {
    /// True where the ray enters the tube here (it travels against the outward normal).
    pub fn is_entry(&self, ray: &Ray) -> bool {
        self.normal.dot(ray.dir()) < 0.0
    }
}

/// The three questions every later stage asks of the yarn geometry.
///
/// Implementations are `Sync`: one backend serves all worker threads.
pub trait RayBackend: Send + Sync {
    /// Short stable name used in reports and `--json` output, e.g. `embree-curve`.
    fn name(&self) -> &'static str;

    /// The nearest surface hit in `[t_min, t_max]`, if any.
    fn closest_hit(&self, ray: &Ray) -> Option<Hit>;

    /// True if any yarn surface lies in `[t_min, t_max]`.
    fn occluded(&self, ray: &Ray) -> bool;

    /// Total length in mm of the part of `[t_min, t_max]` that lies inside yarns, skipping
    /// `skip_yarn` (the yarn the ray leaves from) if given. A ray starting inside a tube counts
    /// from `t_min`.
    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32;

    /// [`occluded`](Self::occluded) for many rays; backends with packet queries override it.
    fn occluded_many(&self, rays: &[Ray], out: &mut [bool]) {
        for (r, o) in rays.iter().zip(out.iter_mut()) {
            *o = self.occluded(r);
        }
    }

    /// [`attenuation_length`](Self::attenuation_length) for many rays.
    fn attenuation_length_many(&self, rays: &[Ray], skip_yarn: Option<u32>, out: &mut [f32]) {
        for (r, o) in rays.iter().zip(out.iter_mut()) {
            *o = self.attenuation_length(r, skip_yarn);
        }
    }
}
