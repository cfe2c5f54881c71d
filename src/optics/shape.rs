//! The bodies a photon walks in: a slab (to validate against published tables), the infinite
//! straight cylinder of the paper's yarn, and the straight cylinder of a flattened yarn's
//! section (ellipse or lens).
//!
//! The slab and the round cylinder are placed so the entry point is the origin of the *entry
//! frame*, which is also the world frame: x along the axis (cylinder) or along the surface
//! (slab), z the outward normal at the entry point, y = z × x. A flattened cylinder is not the
//! same seen from every point of its surface, so light enters it at a point [`Entry`] of its
//! own, with that point's frame:
//!
//! - Slab of thickness d: the medium fills −d ≤ z ≤ 0. The front face z = 0 has outward normal
//!   +z and frame (x, y, z); the back face z = −d has outward normal −z and frame (x, −y, −z).
//!   An exit's position is (Δx, Δy) in mm in world coordinates.
//! - Cylinder of radius r: axis along x through (0, 0, 0), entry point (0, 0, r). The surface
//!   point at angle ψ has outward normal (0, −sin ψ, cos ψ) and frame x, y = (0, cos ψ, sin ψ),
//!   normal. An exit's position is (Δu, Δv): Δu = ψ / 2π ∈ [−½, ½) the fraction of the
//!   circumference, increasing along x × z as the geometry module's `u` does, and Δv = Δx in mm
//!   along the axis.
//! - Flattened cylinder: axis along x through the origin, the section in the (y, z) plane with
//!   the geometry module's section coordinates `(h, w) = (z, −y)`, so `u = 0` is the top
//!   (`+z`) and `u` grows along x × z as on a round yarn. `u` is the fraction of the perimeter
//!   by arc length ([`Profile`]); the frame at a surface point is x, y = normal × x, the normal
//!   (the geometry module's surface frame). An exit's position is (Δu, Δv): Δu = u(exit) −
//!   u(entry) folded into [−½, ½), Δv the run along the axis, mm.

use crate::geometry::frame::AxisFrame;
use crate::geometry::section::Profile;
use crate::weave::Section;
use glam::{DVec2, DVec3};
use std::f64::consts::TAU;
use thiserror::Error;

/// A convex body bounded by the medium's surface.
#[derive(Clone, Debug, PartialEq)]
pub enum Shape {
    /// An infinite slab filling −thickness ≤ z ≤ 0.
    Slab {
        /// Thickness, mm.
        thickness_mm: f64,
    },
    /// An infinite circular cylinder, light entering its side (the yarn).
    Cylinder {
        /// Radius, mm.
        radius_mm: f64,
    },
    /// An infinite cylinder of a flattened section (an ellipse or a lens), light entering its
    /// side at any point around it. Built by [`Shape::flattened`].
    Flattened(Flattened),
}

/// The straight cylinder of an elliptical or lenticular section, with what its chords need.
#[derive(Clone, Debug, PartialEq)]
pub struct Flattened {
    profile: Profile,
    /// Half-width `a` (along −y) and half-height `b` (along z), mm.
    a: f64,
    b: f64,
    /// For a lens, the radius of its two arcs and the distance of their centres from the axis
    /// (the upper arc's centre is at z = −off, the lower's at z = +off); `None` for an ellipse.
    lens: Option<(f64, f64)>,
}

/// Where light enters a body: the point, its frame and its `u` around the section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    /// The entry point, world coordinates.
    pub point: DVec3,
    /// The entry frame: `None` where it is the world frame (slab, round cylinder), so that
    /// their walks keep the exact arithmetic of a world-frame entry.
    pub frame: Option<EntryFrame>,
    /// `u` of the entry point (0 on the slab and the round cylinder).
    pub u: f64,
}

/// A surface point's frame in world coordinates: x along the axis, z the outward normal,
/// y = z × x.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EntryFrame {
    /// The frame's x.
    pub tangent: DVec3,
    /// The frame's y.
    pub bitangent: DVec3,
    /// The outward normal (the frame's z).
    pub normal: DVec3,
}

impl Entry {
    /// `dir` from the entry frame into world coordinates.
    #[inline]
    pub fn to_world(&self, dir: DVec3) -> DVec3 {
        match &self.frame {
            None => dir,
            Some(f) => dir.x * f.tangent + dir.y * f.bitangent + dir.z * f.normal,
        }
    }

    /// The outward normal at the entry point, world coordinates.
    #[inline]
    pub fn normal(&self) -> DVec3 {
        self.frame.map_or(DVec3::Z, |f| f.normal)
    }
}

/// Why a shape was refused.
#[derive(Debug, Error, PartialEq)]
pub enum ShapeError {
    /// The slab thickness (held, mm) is not a finite number > 0.
    #[error("slab thickness must be a finite number > 0 mm, got {0}")]
    Thickness(f64),
    /// The cylinder radius (held, mm) is not a finite number > 0.
    #[error("cylinder radius must be a finite number > 0 mm, got {0}")]
    Radius(f64),
    /// The section is a circle (held, mm): that body is [`Shape::Cylinder`].
    #[error("a round section of radius {0} mm is the cylinder, not a flattened body")]
    Round(f64),
    /// The section is not a valid one.
    #[error("flattened section: {0}")]
    Section(#[from] crate::weave::section::SectionError),
}

/// Which face light leaves by: the entry side (reflection) or the far side (transmission).
/// A cylinder has only one face, so everything leaving it counts as reflected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The entry side: light leaving here is reflected.
    Front,
    /// The far side of a slab: light leaving here is transmitted.
    Back,
}

/// A point on the surface, seen from the entry point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// Which face the point lies on.
    pub side: Side,
    /// Position relative to the entry point: (Δx, Δy) mm for a slab, (Δu, Δv) for a cylinder.
    pub delta: [f64; 2],
    /// Outward unit normal (the frame's z).
    pub normal: DVec3,
    /// The frame's x.
    pub tangent: DVec3,
    /// The frame's y = z × x.
    pub bitangent: DVec3,
}

impl SurfacePoint {
    /// `dir` (world) in this point's local frame.
    pub fn to_local(&self, dir: DVec3) -> DVec3 {
        DVec3::new(
            dir.dot(self.tangent),
            dir.dot(self.bitangent),
            dir.dot(self.normal),
        )
    }
}

impl Shape {
    /// A slab `thickness_mm` thick; refused unless finite and > 0.
    pub fn slab(thickness_mm: f64) -> Result<Self, ShapeError> {
        if thickness_mm.is_finite() && thickness_mm > 0.0 {
            Ok(Shape::Slab { thickness_mm })
        } else {
            Err(ShapeError::Thickness(thickness_mm))
        }
    }

    /// A cylinder of radius `radius_mm`; refused unless finite and > 0.
    pub fn cylinder(radius_mm: f64) -> Result<Self, ShapeError> {
        if radius_mm.is_finite() && radius_mm > 0.0 {
            Ok(Shape::Cylinder { radius_mm })
        } else {
            Err(ShapeError::Radius(radius_mm))
        }
    }

    /// The cylinder of the flattened `section` (an ellipse or a lens); refused for a circle
    /// or an invalid section.
    pub fn flattened(section: &Section) -> Result<Self, ShapeError> {
        section.validate()?;
        if let Some(r) = section.round_radius() {
            return Err(ShapeError::Round(r));
        }
        let (a, b) = (section.half_width(), section.half_height());
        let lens = matches!(section, Section::Lens { .. }).then(|| {
            let (r, _) = crate::weave::section::lens_arc(a, b);
            (r, r - b)
        });
        Ok(Shape::Flattened(Flattened {
            profile: Profile::new(section),
            a,
            b,
            lens,
        }))
    }

    /// The body's perimeter around its axis, mm (`None` for the slab).
    pub fn perimeter_mm(&self) -> Option<f64> {
        match self {
            Shape::Slab { .. } => None,
            Shape::Cylinder { radius_mm } => Some(TAU * radius_mm),
            Shape::Flattened(f) => Some(f.profile.perimeter()),
        }
    }

    /// The entry point in world coordinates (its frame is the world frame; a flattened
    /// cylinder's top, `u = 0`, where its frame is the world frame too).
    pub fn entry_point(&self) -> DVec3 {
        match self {
            Shape::Slab { .. } => DVec3::ZERO,
            Shape::Cylinder { radius_mm } => DVec3::new(0.0, 0.0, *radius_mm),
            Shape::Flattened(f) => DVec3::new(0.0, 0.0, f.b),
        }
    }

    /// The entry at `u` around the section: the world-frame entry of
    /// [`entry_point`](Self::entry_point) for the slab and the round cylinder (whose entries
    /// are all alike), the point and frame at `u` for a flattened one.
    pub fn entry_at(&self, u: f64) -> Entry {
        match self {
            Shape::Flattened(f) => {
                let (offset, normal) = f.profile.placed(&WALK_AXIS, u);
                Entry {
                    point: offset,
                    frame: Some(EntryFrame {
                        tangent: DVec3::X,
                        bitangent: normal.cross(DVec3::X),
                        normal,
                    }),
                    u: u.rem_euclid(1.0),
                }
            }
            _ => Entry {
                point: self.entry_point(),
                frame: None,
                u: 0.0,
            },
        }
    }

    /// Whether `p` is inside the medium (boundary included).
    #[inline]
    pub fn contains(&self, p: DVec3) -> bool {
        match self {
            Shape::Slab { thickness_mm } => p.z <= 0.0 && p.z >= -thickness_mm,
            Shape::Cylinder { radius_mm } => p.y * p.y + p.z * p.z <= radius_mm * radius_mm,
            Shape::Flattened(f) => match f.lens {
                None => {
                    let (h, w) = (p.z / f.b, p.y / f.a);
                    h * h + w * w <= 1.0
                }
                Some((r, off)) => {
                    let r2 = r * r;
                    let y2 = p.y * p.y;
                    (p.z + off).powi(2) + y2 <= r2 && (p.z - off).powi(2) + y2 <= r2
                }
            },
        }
    }

    /// Distance from `p` inside along unit `dir` to the boundary (infinite if never reached).
    #[inline]
    pub fn distance_to_exit(&self, p: DVec3, dir: DVec3) -> f64 {
        match *self {
            Shape::Flattened(ref f) => match f.lens {
                // The ellipse in coordinates scaled to the unit circle.
                None => far_root(
                    DVec2::new(p.y / f.a, p.z / f.b),
                    DVec2::new(dir.y / f.a, dir.z / f.b),
                    1.0,
                ),
                // Inside both discs, the segment ends where it leaves the first of them.
                Some((r, off)) => {
                    let d = DVec2::new(dir.y, dir.z);
                    let upper = far_root(DVec2::new(p.y, p.z + off), d, r);
                    let lower = far_root(DVec2::new(p.y, p.z - off), d, r);
                    upper.min(lower)
                }
            },
            Shape::Slab { thickness_mm } => {
                if dir.z > 0.0 {
                    (-p.z / dir.z).max(0.0)
                } else if dir.z < 0.0 {
                    ((-thickness_mm - p.z) / dir.z).max(0.0)
                } else {
                    f64::INFINITY
                }
            }
            Shape::Cylinder { radius_mm } => {
                far_root(DVec2::new(p.y, p.z), DVec2::new(dir.y, dir.z), radius_mm)
            }
        }
    }

    /// The surface point nearest `p` (a point on or just off the boundary after an exit step),
    /// with its frame and its position relative to the entry point.
    pub fn surface_point(&self, p: DVec3) -> SurfacePoint {
        match *self {
            Shape::Flattened(ref f) => {
                let u = f.profile.u_of(DVec2::new(p.z, -p.y));
                let n = f.profile.normal(u);
                let normal = DVec3::new(0.0, -n.y, n.x);
                SurfacePoint {
                    side: Side::Front,
                    delta: [if u >= 0.5 { u - 1.0 } else { u }, p.x],
                    normal,
                    tangent: DVec3::X,
                    bitangent: normal.cross(DVec3::X),
                }
            }
            Shape::Slab { thickness_mm } => {
                let front = p.z > -0.5 * thickness_mm;
                let sign = if front { 1.0 } else { -1.0 };
                SurfacePoint {
                    side: if front { Side::Front } else { Side::Back },
                    delta: [p.x, p.y],
                    normal: DVec3::new(0.0, 0.0, sign),
                    tangent: DVec3::X,
                    bitangent: DVec3::new(0.0, sign, 0.0),
                }
            }
            Shape::Cylinder { .. } => {
                let radial = DVec3::new(0.0, p.y, p.z);
                let normal = radial.normalize();
                let psi = (-normal.y).atan2(normal.z);
                // atan2 gives (−π, π]; fold π onto −π so Δu lies in [−½, ½).
                let mut du = psi / TAU;
                if du >= 0.5 {
                    du -= 1.0;
                }
                SurfacePoint {
                    side: Side::Front,
                    delta: [du, p.x],
                    normal,
                    tangent: DVec3::X,
                    bitangent: DVec3::new(0.0, normal.z, -normal.y),
                }
            }
        }
    }
}

/// The axis frame of a flattened cylinder in walk coordinates: along x, its normal (`u = 0`,
/// the section's height) along z, so its binormal x × z is −y.
const WALK_AXIS: AxisFrame = AxisFrame {
    tangent: DVec3::X,
    normal: DVec3::Z,
};

/// The larger root `t` of `|p + t d| = r` in 2-D, for `p` inside the circle of radius `r` about
/// the origin (infinite if `d` is zero: a line along the axis never leaves).
#[inline]
fn far_root(p: DVec2, d: DVec2, r: f64) -> f64 {
    let a = d.length_squared();
    if a == 0.0 {
        return f64::INFINITY;
    }
    let b = p.dot(d);
    // c ≤ 0 inside; clamp rounding so a point on the surface stays on it.
    let c = (p.length_squared() - r * r).min(0.0);
    let root = (b * b - a * c).sqrt();
    // The larger root of a t² + 2 b t + c = 0, in the form that does not cancel.
    if b > 0.0 {
        -c / (b + root)
    } else {
        (root - b) / a
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_impossible_sizes() {
        assert_eq!(Shape::slab(0.0), Err(ShapeError::Thickness(0.0)));
        assert!(Shape::cylinder(-0.2).is_err());
        assert!(Shape::cylinder(f64::NAN).is_err());
        assert!(Shape::slab(f64::INFINITY).is_err());
    }

    #[test]
    fn cylinder_chord_and_frames() {
        let r = 0.3;
        let cyl = Shape::cylinder(r).unwrap();
        // Straight down through the axis: the diameter.
        let t = cyl.distance_to_exit(cyl.entry_point(), -DVec3::Z);
        assert!((t - 2.0 * r).abs() < 1e-15);
        // A line at distance d from the axis, perpendicular to it: 2 sqrt(r² − d²).
        let d = 0.1;
        let start = DVec3::new(0.0, d, -(r * r - d * d).sqrt());
        let t = cyl.distance_to_exit(start, DVec3::Z);
        assert!((t - 2.0 * (r * r - d * d).sqrt()).abs() < 1e-14);
        // The entry frame is the world frame; a quarter turn along x × z = −y is Δu = ¼.
        let entry = cyl.surface_point(cyl.entry_point());
        assert_eq!(
            (entry.delta, entry.normal, entry.bitangent),
            ([0.0, 0.0], DVec3::Z, DVec3::Y)
        );
        let quarter = cyl.surface_point(DVec3::new(2.0, -r, 0.0));
        assert!((quarter.delta[0] - 0.25).abs() < 1e-15 && quarter.delta[1] == 2.0);
        assert!(
            quarter
                .normal
                .cross(quarter.tangent)
                .abs_diff_eq(quarter.bitangent, 1e-15)
        );
        let opposite = cyl.surface_point(DVec3::new(0.0, 0.0, -r));
        assert_eq!(opposite.delta[0], -0.5);
    }

    #[test]
    fn slab_faces() {
        let slab = Shape::slab(2.0).unwrap();
        let down = DVec3::new(0.6, 0.0, -0.8);
        assert!((slab.distance_to_exit(DVec3::ZERO, down) - 2.5).abs() < 1e-15);
        let back = slab.surface_point(DVec3::new(1.5, 0.0, -2.0));
        assert_eq!(back.side, Side::Back);
        assert!(back.to_local(down).z > 0.0);
        assert!(
            back.normal
                .cross(back.tangent)
                .abs_diff_eq(back.bitangent, 0.0)
        );
    }
}
