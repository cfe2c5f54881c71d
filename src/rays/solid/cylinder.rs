//! One axis segment of a yarn as an exact solid ([`SegmentCylinder`]): a cylinder of the yarn's
//! section (round, elliptic, or a lens: the overlap of two round cylinders) cut by the mitre
//! planes at its joints or flat caps at the yarn's ends. The pieces of a yarn tile
//! its tube with no gaps or overlaps, so the length of a ray inside the tube is the plain sum
//! of the pieces' [`Chord`]s: no entry/exit pairing is needed. `analytic`, `obvhs-segments` and
//! `embree-segments` trace these pieces; `CapsuleChain` reuses flat-cut ones.

use super::interval::{elliptic_cylinder_interval, infinite_cylinder_interval};
use super::validate::{TubeError, checked_axis};
use crate::geometry::section::Profile;
use crate::geometry::{YarnTube, tube};
use crate::rays::{Hit, Ray};
use crate::weave::Section;
use crate::weave::section::lens_arc;
use glam::{DVec2, DVec3, Vec3};
use std::sync::Arc;

/// What bounds one end of a [`Chord`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Boundary {
    /// The round wall of the cylinder: a surface.
    Wall,
    /// The flat cap closing the yarn at its first sample: a surface.
    StartCap,
    /// The flat cap closing the yarn at its last sample: a surface.
    EndCap,
    /// A mitre plane shared with the neighbouring segment: inside the tube, not a surface.
    Joint,
    /// The ray's own `t_min` or `t_max`.
    RayLimit,
}

impl Boundary {
    /// True for the tube's real surfaces (wall and end caps).
    pub fn is_surface(self) -> bool {
        matches!(self, Self::Wall | Self::StartCap | Self::EndCap)
    }
}

/// The part `[t_in, t_out]` of a ray's interval that lies inside one [`SegmentCylinder`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Chord {
    /// Where the ray enters the piece.
    pub t_in: f64,
    /// Where the ray leaves the piece.
    pub t_out: f64,
    /// What bounds the chord at `t_in`.
    pub enter: Boundary,
    /// What bounds the chord at `t_out`.
    pub exit: Boundary,
}

impl Chord {
    /// `t_out − t_in`, in units of the ray's `|dir|`.
    pub fn length(&self) -> f64 {
        self.t_out - self.t_in
    }

    /// The nearest real surface on this chord (the entry, or else the exit), if any.
    pub fn first_surface(&self) -> Option<(f64, Boundary)> {
        if self.enter.is_surface() {
            Some((self.t_in, self.enter))
        } else if self.exit.is_surface() {
            Some((self.t_out, self.exit))
        } else {
            None
        }
    }
}

/// One segment of a yarn's axis polyline as a solid: the infinite cylinder of the yarn's section
/// around the segment's line (round of radius `r`; or flattened, its height along the segment's
/// [`tube::segment_heights`] direction), cut by a plane at each end. At a joint between two segments the plane is
/// the bisector of their directions (normal `normalize(u_prev + u_next)`), shared bit for bit
/// by both neighbours, so the two pieces meet exactly; at a yarn's ends it is perpendicular to
/// the segment (a flat cap).
///
/// Kept in `f64`: the chord is a difference of two roots of a quadratic, which loses half its
/// digits for grazing rays in `f32`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SegmentCylinder {
    start: DVec3,
    end: DVec3,
    /// Unit direction from `start` to `end`.
    axis: DVec3,
    /// The round wall's radius; a flattened wall's bounding radius.
    radius: f64,
    wall: Wall,
    /// The piece keeps `start_normal · (x − start) ≥ 0`.
    start_normal: DVec3,
    /// The piece keeps `end_normal · (x − end) ≤ 0`.
    end_normal: DVec3,
    start_is_cap: bool,
    end_is_cap: bool,
}

/// A piece's wall across its axis.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Wall {
    /// A circle of the piece's radius.
    Round,
    /// An ellipse of half-height `b` along `height` and half-width `a` along `axis × height`.
    Ellipse { height: DVec3, a: f64, b: f64 },
    /// A lens: the overlap of two circles of radius `r` whose centres lie `off` below and above
    /// the axis along `height` (the upper arc's circle is centred below).
    Lens { height: DVec3, r: f64, off: f64 },
}

/// A tube's [`SegmentCylinder`]s, kept compact: the axis samples as the tube holds them (`f32`,
/// so nothing is rounded) and, for a flattened yarn, each segment's height direction;
/// [`piece`](Self::piece) makes segment `k`'s cylinder from them, its end planes (a flat cap at
/// each end of the tube, the bisector of the neighbouring segments between) included, bit for
/// bit the one [`SegmentCylinder::pieces`] lists. 12 bytes a segment (36 flattened) where the
/// pieces themselves take 184: what Embree's user geometry holds for a 641 × 641 draft's 10⁷
/// segments.
#[derive(Clone, Debug, PartialEq)]
pub struct YarnPieces {
    /// The tube's own samples (shared with it, not copied).
    points: Arc<[Vec3]>,
    /// Per segment, the unit height of a flattened section (in `f32`: made perpendicular to
    /// the segment again with each piece); empty for a round one.
    heights: Vec<Vec3>,
    /// The round wall's radius (of the `f32` tube); a flattened wall's bounding radius.
    radius: f64,
    kind: WallKind,
}

/// A wall's shape without its orientation (which each segment has of its own).
#[derive(Clone, Copy, Debug, PartialEq)]
enum WallKind {
    Round,
    Ellipse { a: f64, b: f64 },
    Lens { r: f64, off: f64 },
}

impl YarnPieces {
    /// Cuts a tube into its segment pieces, in order along the axis.
    ///
    /// Refuses tubes on which the pieces would not tile the tube: the two planes of a segment
    /// must not meet inside its cylinder, which holds when `r (tan α₀ + tan α₁) < length`
    /// (`α` the half bend angle at each end) — for a smooth axis, when the radius is below the
    /// radius of curvature, the same condition Embree's round curves need (for a flattened
    /// section, `r tan α` is the section's reach in the plane's tilt).
    pub fn new(tube: &YarnTube, yarn: usize) -> Result<Self, TubeError> {
        let radius = tube.bounding_radius();
        let points = checked_axis(tube, yarn)?;
        let heights = match tube.section {
            Section::Circle { .. } => Vec::new(),
            _ => tube::segment_heights(&points)
                .iter()
                .map(|h| h.as_vec3())
                .collect(),
        };
        let n = points.len();
        let dirs: Vec<DVec3> = points
            .windows(2)
            .map(|w| (w[1] - w[0]).normalize())
            .collect();
        // Plane normals at every sample: caps at the ends, bisectors between (made again by
        // `plane` whenever a piece is, from the same arithmetic).
        let mut planes = Vec::with_capacity(n);
        planes.push(dirs[0]);
        for w in dirs.windows(2) {
            if (w[0] + w[1]).length_squared() < 1e-12 {
                return Err(TubeError::JointTooSharp {
                    yarn,
                    segment: planes.len() - 1,
                    radius,
                });
            }
            planes.push(bisector(w[0], w[1]));
        }
        planes.push(dirs[n - 2]);
        let r = match tube.section {
            Section::Circle { radius_mm } => f64::from(radius_mm as f32),
            other => other.bounding_radius(),
        };
        let (a, b) = (tube.section.half_width(), tube.section.half_height());
        let kind = match tube.section {
            Section::Circle { .. } => WallKind::Round,
            Section::Ellipse { .. } => WallKind::Ellipse { a, b },
            Section::Lens { .. } => {
                let (arc_r, _) = lens_arc(a, b);
                WallKind::Lens {
                    r: arc_r,
                    off: arc_r - b,
                }
            }
        };
        let profile = (!heights.is_empty()).then(|| Profile::new(&tube.section));
        for (segment, &axis) in dirs.iter().enumerate() {
            let (start, end) = (points[segment], points[segment + 1]);
            // How far a plane of normal m reaches along the axis over the section: r tan α for
            // a round one; for a flattened one its support in the plane's tilt direction over
            // cos α.
            let reach_along = |m: DVec3| {
                let c = m.dot(axis).clamp(-1.0, 1.0);
                match &profile {
                    None => r * (1.0 - c * c).max(0.0).sqrt() / c,
                    Some(p) => {
                        let height = unit_height(heights[segment], axis);
                        let width = axis.cross(height);
                        p.support(DVec2::new(m.dot(height), m.dot(width))) / c
                    }
                }
            };
            let overhang = reach_along(planes[segment]) + reach_along(planes[segment + 1]);
            if overhang.is_nan() || overhang >= (end - start).length() {
                return Err(TubeError::JointTooSharp {
                    yarn,
                    segment,
                    radius,
                });
            }
        }
        Ok(Self {
            points: Arc::clone(&tube.axis),
            heights,
            radius: r,
            kind,
        })
    }

    /// Sample `j` of the axis.
    #[inline]
    fn point(&self, j: usize) -> DVec3 {
        self.points[j].as_dvec3()
    }

    /// The unit direction of segment `k`.
    #[inline]
    fn direction(&self, k: usize) -> DVec3 {
        (self.point(k + 1) - self.point(k)).normalize()
    }

    /// The plane normal at sample `j`: the first or last segment's direction at a cap, the
    /// bisector of the two segments' directions at a joint.
    #[inline]
    fn plane(&self, j: usize) -> DVec3 {
        if j == 0 {
            self.direction(0)
        } else if j + 1 == self.points.len() {
            self.direction(j - 1)
        } else {
            bisector(self.direction(j - 1), self.direction(j))
        }
    }

    /// Segments (pieces) of the tube.
    pub fn len(&self) -> usize {
        self.points.len() - 1
    }

    /// Whether the tube has no pieces (never: a checked axis has two samples).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Segment `k`'s piece.
    #[inline]
    pub fn piece(&self, k: usize) -> SegmentCylinder {
        let (start, end) = (self.point(k), self.point(k + 1));
        let axis = (end - start).normalize();
        let height = || unit_height(self.heights[k], axis);
        let wall = match self.kind {
            WallKind::Round => Wall::Round,
            WallKind::Ellipse { a, b } => Wall::Ellipse {
                height: height(),
                a,
                b,
            },
            WallKind::Lens { r, off } => Wall::Lens {
                height: height(),
                r,
                off,
            },
        };
        SegmentCylinder {
            start,
            end,
            axis,
            radius: self.radius,
            wall,
            start_normal: self.plane(k),
            end_normal: self.plane(k + 1),
            start_is_cap: k == 0,
            end_is_cap: k + 2 == self.points.len(),
        }
    }

    /// Every piece, in order along the axis.
    pub fn iter(&self) -> impl Iterator<Item = SegmentCylinder> + '_ {
        (0..self.len()).map(|k| self.piece(k))
    }
}

/// The joint plane's normal between segments of unit directions `a` and `b`.
#[inline]
fn bisector(a: DVec3, b: DVec3) -> DVec3 {
    (a + b).normalize()
}

impl SegmentCylinder {
    /// Cuts a tube into its segment pieces, in order along the axis (see [`YarnPieces::new`]
    /// for what is refused).
    pub fn pieces(tube: &YarnTube, yarn: usize) -> Result<Vec<Self>, TubeError> {
        Ok(YarnPieces::new(tube, yarn)?.iter().collect())
    }

    /// The cylinder of `radius` around `start → end` cut flat at both ends (both ends caps):
    /// the middle of a capsule.
    pub(super) fn flat(start: DVec3, end: DVec3, radius: f64) -> Self {
        let axis = (end - start).normalize();
        Self {
            start,
            end,
            axis,
            radius,
            wall: Wall::Round,
            start_normal: axis,
            end_normal: axis,
            start_is_cap: true,
            end_is_cap: true,
        }
    }

    /// The part of `origin + t dir, t ∈ [t_min, t_max]` inside this piece, if any. `dir` need
    /// not be unit length (`t` is then in units of `|dir|`).
    #[inline]
    pub fn chord(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> Option<Chord> {
        let (mut lo, mut hi) = self.wall_interval(origin, dir)?;
        let (mut enter, mut exit) = (Boundary::Wall, Boundary::Wall);
        let start_kind = if self.start_is_cap {
            Boundary::StartCap
        } else {
            Boundary::Joint
        };
        let end_kind = if self.end_is_cap {
            Boundary::EndCap
        } else {
            Boundary::Joint
        };
        // Half-space s·(x − p) ≥ 0 in t: f0 + t f1 ≥ 0. A ray lying exactly in a joint's
        // plane belongs to the piece after the joint only (else both neighbours would count
        // it); a ray in a cap's plane grazes the cap and is kept, like a tangent ray.
        for (f0, f1, kind, exclusive) in [
            (
                self.start_normal.dot(origin - self.start),
                self.start_normal.dot(dir),
                start_kind,
                false,
            ),
            (
                -self.end_normal.dot(origin - self.end),
                -self.end_normal.dot(dir),
                end_kind,
                !self.end_is_cap,
            ),
        ] {
            if f1 > 0.0 {
                let t = -f0 / f1;
                if t > lo {
                    (lo, enter) = (t, kind);
                }
            } else if f1 < 0.0 {
                let t = -f0 / f1;
                if t < hi {
                    (hi, exit) = (t, kind);
                }
            } else if f0 < 0.0 || (f0 == 0.0 && exclusive) {
                return None;
            }
        }
        if t_min > lo {
            (lo, enter) = (t_min, Boundary::RayLimit);
        }
        if t_max < hi {
            (hi, exit) = (t_max, Boundary::RayLimit);
        }
        (lo <= hi).then_some(Chord {
            t_in: lo,
            t_out: hi,
            enter,
            exit,
        })
    }

    /// The interval of the line inside the infinite cylinder of the piece's wall.
    #[inline]
    fn wall_interval(&self, origin: DVec3, dir: DVec3) -> Option<(f64, f64)> {
        match self.wall {
            // |(w + t d)⊥|² = r², ⊥ = component across the axis.
            Wall::Round => {
                infinite_cylinder_interval(self.start, self.axis, self.radius, origin, dir)
            }
            Wall::Ellipse { height, a, b } => elliptic_cylinder_interval(
                self.start,
                (height, b),
                (self.axis.cross(height), a),
                origin,
                dir,
            ),
            Wall::Lens { height, r, off } => {
                let upper = infinite_cylinder_interval(
                    self.start - off * height,
                    self.axis,
                    r,
                    origin,
                    dir,
                )?;
                let lower = infinite_cylinder_interval(
                    self.start + off * height,
                    self.axis,
                    r,
                    origin,
                    dir,
                )?;
                let (lo, hi) = (upper.0.max(lower.0), upper.1.min(lower.1));
                (lo <= hi).then_some((lo, hi))
            }
        }
    }

    /// Unit outward normal of the surface `boundary` at `point` (on that surface).
    pub fn outward_normal(&self, point: DVec3, boundary: Boundary) -> DVec3 {
        match boundary {
            Boundary::StartCap => -self.start_normal,
            Boundary::EndCap => self.end_normal,
            _ => {
                let w = point - self.start;
                let across = w - w.dot(self.axis) * self.axis;
                match self.wall {
                    Wall::Round => across.normalize_or_zero(),
                    Wall::Ellipse { height, a, b } => {
                        let width = self.axis.cross(height);
                        (height * (across.dot(height) / (b * b))
                            + width * (across.dot(width) / (a * a)))
                            .normalize_or_zero()
                    }
                    Wall::Lens { height, r, off } => {
                        // On the arc whose circle the point lies on (the nearer to radius r).
                        let (up, down) = (across + off * height, across - off * height);
                        let from = if (up.length() - r).abs() <= (down.length() - r).abs() {
                            up
                        } else {
                            down
                        };
                        from.normalize_or_zero()
                    }
                }
            }
        }
    }

    /// Axis-aligned box holding the piece: the box of its two end faces (the piece is their
    /// convex hull, every point on a line along the axis between them). An end face is the
    /// section placed in its plane of normal `n`: a section point `p` (across the axis) lies at
    /// `p − (n·p / n·a) a`, so its extent along a world axis `e` is the section's support of
    /// `e⊥ − (e·a / n·a) n⊥` (`⊥`: across the axis), exact for every wall.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let across = |v: DVec3| v - self.axis * v.dot(self.axis);
        let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
        for (centre, normal) in [(self.start, self.start_normal), (self.end, self.end_normal)] {
            let tilt = across(normal) / normal.dot(self.axis);
            let reach = |e: DVec3| self.wall_support(across(e) - tilt * e.dot(self.axis));
            // The sections are symmetric about the axis: the reach is the same both ways.
            let extent = DVec3::new(reach(DVec3::X), reach(DVec3::Y), reach(DVec3::Z));
            lo = lo.min(centre - extent);
            hi = hi.max(centre + extent);
        }
        // Rounding in the supports must not cut a rim off: a pad far below any chord's size.
        let pad = DVec3::splat(1e-9 * self.radius);
        (lo - pad, hi + pad)
    }

    /// The wall section's support of `q` (across the axis): the largest `p · q` over its points.
    fn wall_support(&self, q: DVec3) -> f64 {
        match self.wall {
            Wall::Round => self.radius * q.length(),
            Wall::Ellipse { height, a, b } => {
                let width = self.axis.cross(height);
                (b * q.dot(height)).hypot(a * q.dot(width))
            }
            Wall::Lens { height, r, off } => {
                let width = self.axis.cross(height);
                let (dh, dw) = (q.dot(height), q.dot(width));
                let tip = (r * r - off * off).max(0.0).sqrt();
                // The arc facing q (the upper's circle is centred `off` below), or a tip: the
                // arc when q's angle from the height, of (along_h, |dw|), is at most the tip's,
                // of (off, tip). Both lie in [0, π] and along_h ≥ 0, so the sign of their cross
                // product decides, without the two atan2 of every piece's bounds.
                let (centre, along_h) = if dh >= 0.0 { (-off, dh) } else { (off, -dh) };
                if off * dw.abs() <= tip * along_h {
                    centre * dh + r * dh.hypot(dw)
                } else {
                    tip * dw.abs()
                }
            }
        }
    }
}

/// A stored `f32` segment height as the unit vector across `axis` (f32 rounding leaves it
/// ~10⁻⁷ off both), the same wherever a piece is made.
#[inline]
fn unit_height(height: Vec3, axis: DVec3) -> DVec3 {
    let h = height.as_dvec3();
    (h - axis * axis.dot(h)).normalize()
}

/// The [`Hit`] of `ray` at distance `t` on surface `boundary` of `piece`.
pub(crate) fn hit_on_piece(
    piece: &SegmentCylinder,
    ray: &Ray,
    t: f64,
    boundary: Boundary,
    yarn: u32,
    primitive: u32,
) -> Hit {
    let (o, d) = (ray.origin().as_dvec3(), ray.dir().as_dvec3());
    let point = o + t * d;
    Hit {
        yarn,
        primitive,
        t: t as f32,
        point: point.as_vec3(),
        normal: piece.outward_normal(point, boundary).as_vec3(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn flattened_piece_bounds_hold_their_end_faces_and_are_tight() {
        // A waving lens yarn: each piece's box holds its end faces' rims (sampled on the mitre
        // planes), and touches them (the box is no larger than the faces need).
        for section in [
            Section::Lens {
                width_mm: 0.5,
                height_mm: 0.16,
            },
            Section::Ellipse {
                width_mm: 0.5,
                height_mm: 0.2,
            },
        ] {
            let axis: Vec<glam::Vec3> = (0..=40)
                .map(|k| {
                    let x = 0.05 * k as f32;
                    glam::Vec3::new(x, 0.02 * x, 0.1 * (std::f32::consts::PI * x).cos())
                })
                .collect();
            let tube = YarnTube {
                axis: axis.into(),
                section,
            };
            let profile = Profile::new(&section);
            for p in SegmentCylinder::pieces(&tube, 0).unwrap() {
                let (lo, hi) = p.bounds();
                let height = match p.wall {
                    Wall::Ellipse { height, .. } | Wall::Lens { height, .. } => height,
                    Wall::Round => unreachable!(),
                };
                let width = p.axis.cross(height);
                let (mut seen_lo, mut seen_hi) =
                    (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
                for (centre, normal) in [(p.start, p.start_normal), (p.end, p.end_normal)] {
                    for k in 0..2000 {
                        let q = profile.point(k as f64 / 2000.0);
                        let off = height * q.x + width * q.y;
                        let x = centre + off - p.axis * (normal.dot(off) / normal.dot(p.axis));
                        assert!(
                            x.cmpge(lo - 1e-12).all() && x.cmple(hi + 1e-12).all(),
                            "{x} outside {lo}..{hi}"
                        );
                        seen_lo = seen_lo.min(x);
                        seen_hi = seen_hi.max(x);
                    }
                }
                assert!(
                    (seen_lo - lo).abs().max_element() < 1e-5,
                    "{seen_lo} vs {lo}"
                );
                assert!(
                    (seen_hi - hi).abs().max_element() < 1e-5,
                    "{seen_hi} vs {hi}"
                );
            }
        }
    }

    #[test]
    fn piece_bounds_hold_the_rims_of_both_mitre_ellipses() {
        // The BVH backends cull with these boxes: a box too small would lose chords unseen.
        let tubes = crate::geometry::patch::plain_weave(&Default::default());
        for (y, tube) in tubes.iter().enumerate().step_by(7) {
            for p in SegmentCylinder::pieces(tube, y).unwrap() {
                let (lo, hi) = p.bounds();
                let e1 = p.axis.any_orthonormal_vector();
                let e2 = p.axis.cross(e1);
                for (centre, normal) in [(p.start, p.start_normal), (p.end, p.end_normal)] {
                    for k in 0..64 {
                        let phi = std::f64::consts::TAU * f64::from(k) / 64.0;
                        let e = phi.cos() * e1 + phi.sin() * e2;
                        let s = -p.radius * normal.dot(e) / normal.dot(p.axis);
                        let x = centre + p.radius * e + s * p.axis;
                        assert!(
                            x.cmpge(lo).all() && x.cmple(hi).all(),
                            "{x} outside {lo}..{hi}"
                        );
                    }
                }
            }
        }
    }
}
