//! A yarn's surface and its `(u,v)` parameterisation: `u ∈ [0,1)` around the section by arc
//! length (from the axis frame's normal towards its binormal; [`Profile`]), `v ∈ [0, length]`
//! the arc length along the spline axis in mm. The surface is the exact tube of the yarn's
//! section swept along the spline (a pipe surface for a round yarn), not its polygonal mesh, so
//! `(u,v)` and the local frame do not depend on how the tube was tessellated.
//!
//! The angular reference between axis samples is the neighbouring samples' rotation-minimising
//! frames carried to the local tangent and blended, so `u` is continuous along the whole yarn.

use super::frame::{self, AxisFrame};
use super::section::Profile;
use super::spline::{CubicSpline, SplinePoint, interval_near, point_segment_distance};
use crate::weave::Section;
use glam::DVec3;

/// An axis sample: spline parameter, arc length, position and rotation-minimising frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisSample {
    /// Spline parameter of the sample.
    pub t: f64,
    /// Arc length from the yarn's start, mm (`v` of the ring through this sample).
    pub v: f64,
    /// Position on the axis, mm.
    pub position: DVec3,
    /// Rotation-minimising frame at the sample.
    pub frame: AxisFrame,
}

/// The local frame of a surface point: `x` along the yarn, `z` the outward normal,
/// `y = z × x`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceFrame {
    /// Unit vector along the yarn (the axis tangent).
    pub x: DVec3,
    /// `z × x`, unit, around the yarn.
    pub y: DVec3,
    /// Outward unit normal.
    pub z: DVec3,
}

impl SurfaceFrame {
    fn new(tangent: DVec3, outward: DVec3) -> Self {
        Self {
            x: tangent,
            y: outward.cross(tangent),
            z: outward,
        }
    }
    /// A world direction in this frame's coordinates.
    pub fn to_local(&self, d: DVec3) -> DVec3 {
        DVec3::new(d.dot(self.x), d.dot(self.y), d.dot(self.z))
    }
    /// A direction in this frame's coordinates back in world coordinates.
    pub fn to_world(&self, d: DVec3) -> DVec3 {
        d.x * self.x + d.y * self.y + d.z * self.z
    }
}

/// Where a point lies in a yarn's `(u,v)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct UvPoint {
    /// Around the yarn, `[0, 1)`; 0 along the frame's normal.
    pub u: f64,
    /// Arc length along the yarn, mm.
    pub v: f64,
    /// Spline parameter of the nearest axis point.
    pub t: f64,
    /// Distance of the point from the axis, mm (the radius for a point on a round tube; a
    /// little less for hits on the polygonal mesh).
    pub distance_from_axis: f64,
    /// Index of the axis segment (sample `k` to `k + 1`) holding the nearest axis point: the
    /// hint for the next query nearby.
    pub segment: usize,
}

/// A point's [`UvPoint`] with the axis point and frame it was measured from
/// ([`YarnSurface::locate`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisLocation {
    /// Where the point lies in the yarn's `(u,v)`.
    pub uv: UvPoint,
    /// The nearest point of the axis (at `uv.t`), mm.
    pub axis_point: DVec3,
    /// The axis frame there ([`YarnSurface::axis_frame_at`] of `uv.t`).
    pub axis_frame: AxisFrame,
}

/// One yarn's tube: spline axis, section and the sampled axis with its frames.
#[derive(Clone, Debug)]
pub struct YarnSurface {
    spline: CubicSpline,
    profile: Profile,
    samples: Vec<AxisSample>,
}

impl YarnSurface {
    /// Samples `spline` adaptively (see [`CubicSpline::sample`]) and carries rotation-minimising
    /// frames along the samples from exact spline tangents, `u = 0` facing `+z` at the start.
    pub fn new(
        spline: CubicSpline,
        section: &Section,
        chord_tolerance_mm: f64,
        max_segment_mm: f64,
    ) -> Self {
        let params = spline.sample(chord_tolerance_mm, max_segment_mm);
        // The samples increase along the spline: each one's knot interval is found by a step
        // from the last one's, and one evaluation there gives position and tangent.
        let mut i = 0;
        let (mut positions, mut tangents, mut v) = (
            Vec::with_capacity(params.len()),
            Vec::with_capacity(params.len()),
            Vec::with_capacity(params.len()),
        );
        for &t in &params {
            i = spline.segment_near(t, i);
            let s = spline.eval_in(i, t);
            positions.push(s.position);
            tangents.push(s.d1.normalize());
            v.push(spline.arc_length_in(i, t.clamp(0.0, spline.parameter_end())));
        }
        let first = AxisFrame::with_up(tangents[0], DVec3::Z);
        let frames = frame::rotation_minimising(&positions, &tangents, first);
        let samples = params
            .iter()
            .zip(v)
            .zip(positions)
            .zip(frames)
            .map(|(((&t, v), position), frame)| AxisSample {
                t,
                v,
                position,
                frame,
            })
            .collect();
        Self {
            spline,
            profile: Profile::new(section),
            samples,
        }
    }

    /// The axis spline.
    pub fn spline(&self) -> &CubicSpline {
        &self.spline
    }
    /// The cross-section, with `u` by arc length.
    pub fn profile(&self) -> &Profile {
        &self.profile
    }
    /// Axis samples, in order along the yarn.
    pub fn samples(&self) -> &[AxisSample] {
        &self.samples
    }
    /// Arc length of the axis, mm: the range of `v`.
    pub fn length(&self) -> f64 {
        self.spline.length()
    }

    /// The axis frame at spline parameter `t`: the two neighbouring sample frames carried to
    /// the tangent at `t` and blended by angle, continuous along the yarn and equal to the
    /// sample frames at the samples.
    pub fn axis_frame_at(&self, t: f64) -> AxisFrame {
        self.axis_frame_with(self.sample_segment_of(t), t, self.spline.tangent(t))
    }

    /// [`Self::axis_frame_at`] with `t`'s sample interval `k` and the unit tangent there known.
    fn axis_frame_with(&self, k: usize, t: f64, tangent: DVec3) -> AxisFrame {
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        let fa = a.frame.rotated_to(tangent);
        let fb = b.frame.rotated_to(tangent);
        let w = ((t - a.t) / (b.t - a.t)).clamp(0.0, 1.0);
        // Signed angle from fa's normal to fb's normal about the tangent.
        let binormal = fa.binormal();
        let angle = fb.normal.dot(binormal).atan2(fb.normal.dot(fa.normal));
        let (sin, cos) = (w * angle).sin_cos();
        let normal = fa.normal * cos + binormal * sin;
        AxisFrame { tangent, normal }
    }

    /// The spline parameter at arc length `v` (clamped to `[0, length]`), bracketed by the
    /// samples around it.
    pub fn parameter_at_v(&self, v: f64) -> f64 {
        let v = v.clamp(0.0, self.length());
        let k = self
            .samples
            .partition_point(|s| s.v <= v)
            .saturating_sub(1)
            .min(self.samples.len() - 2);
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        self.spline
            .parameter_at_arc_length_within(v, (a.t, a.v), (b.t, b.v))
    }

    /// Index `k` of the sample interval `[t_k, t_{k+1}]` containing `t` (clamped).
    fn sample_segment_of(&self, t: f64) -> usize {
        self.samples
            .partition_point(|s| s.t <= t)
            .saturating_sub(1)
            .min(self.samples.len() - 2)
    }

    /// [`Self::sample_segment_of`] by a walk from interval `near`, for a `t` known to lie a
    /// few intervals from it (a yarn has thousands of samples; a hit's are next to its hint).
    fn sample_segment_near(&self, t: f64, near: usize) -> usize {
        interval_near(|k| self.samples[k].t, self.samples.len() - 2, t, near)
    }

    /// The point of the tube at `(u, v)` (`v` clamped to `[0, length]`).
    pub fn point(&self, u: f64, v: f64) -> DVec3 {
        let t = self.parameter_at_v(v);
        self.spline.position(t) + self.profile.offset(&self.axis_frame_at(t), u)
    }

    /// The local frame at `(u, v)`: x along the yarn, z the outward normal. The section lies in
    /// the plane across the tangent, so the normal is the section's own, placed in that plane
    /// (on a round tube, exactly the radial direction).
    pub fn frame(&self, u: f64, v: f64) -> SurfaceFrame {
        let t = self.parameter_at_v(v);
        let f = self.axis_frame_at(t);
        SurfaceFrame::new(f.tangent, self.profile.outward(&f, u))
    }

    /// `(u, v)` of a point on (or near) the tube: the nearest axis point by a polyline search
    /// (over segments `hint ± 2` if a hint is given, e.g. a curve primitive id or
    /// [`UvPoint::segment`] of a neighbouring query; over all segments otherwise), refined by
    /// Newton's method on the spline.
    pub fn uv_of(&self, p: DVec3, hint: Option<usize>) -> UvPoint {
        self.locate(p, hint).uv
    }

    /// [`Self::uv_of`] with the axis point and frame it was measured from, which place the
    /// surface point and its frame without evaluating the axis again (a renderer's hit).
    pub fn locate(&self, p: DVec3, hint: Option<usize>) -> AxisLocation {
        let segments = self.samples.len() - 1;
        let range = match hint {
            Some(h) => h.min(segments - 1).saturating_sub(2)..(h + 3).min(segments),
            None => 0..segments,
        };
        let (segment, _) = range
            .map(|k| {
                let d = point_segment_distance(
                    p,
                    self.samples[k].position,
                    self.samples[k + 1].position,
                );
                (k, d)
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .unwrap();
        let (a, b) = (&self.samples[segment], &self.samples[segment + 1]);
        let ab = b.position - a.position;
        let frac = ((p - a.position).dot(ab) / ab.length_squared()).clamp(0.0, 1.0);
        let (t, at) = self.nearest_parameter(p, a.t + frac * (b.t - a.t), segment);
        // Newton stays within a sample of `segment`, so the interval holding `t` is a step or
        // two away, and `v` is one short quadrature from that interval's first sample.
        let k = self.sample_segment_near(t, segment);
        let (a, b) = (&self.samples[k], &self.samples[k + 1]);
        let on_axis = at.position;
        let f = self.axis_frame_with(k, t, at.d1.normalize());
        let offset = p - on_axis;
        let across = offset - f.tangent * f.tangent.dot(offset);
        AxisLocation {
            uv: UvPoint {
                u: self.profile.u_across(&f, across),
                v: self.spline.arc_length_at_within(t, (a.t, a.v), (b.t, b.v)),
                t,
                distance_from_axis: across.length(),
                segment: k,
            },
            axis_point: on_axis,
            axis_frame: f,
        }
    }

    /// The axis parameter nearest `p` ([`CubicSpline::nearest_parameter`]), from `t0`, kept
    /// within the sample segments next to `segment` (where the polyline search put it) and the
    /// spline's range; with the spline's position and derivatives there.
    fn nearest_parameter(&self, p: DVec3, t0: f64, segment: usize) -> (f64, SplinePoint) {
        let lo = self.samples[segment.saturating_sub(1)].t;
        let hi = self.samples[(segment + 2).min(self.samples.len() - 1)].t;
        let mut i = self.spline.segment_of(t0);
        self.spline
            .nearest_parameter(p, t0, (lo, hi), &mut i, (20, 1e-14))
    }

    /// The `(u,v)` grid of this surface with cells about `spacing_mm` on a side.
    pub fn grid(&self, spacing_mm: f64) -> UvGrid {
        UvGrid::new(self, spacing_mm)
    }
}

/// A regular `(u,v)` grid on one yarn: `nu` cells around, `nv` along, grid points at the cell
/// centres. Later stages (shadow masks, L2 gathers) store one value per grid point, indexed
/// [`UvGrid::index`]`(iu, iv) = iv · nu + iu`.
#[derive(Clone, Debug)]
pub struct UvGrid {
    nu: usize,
    nv: usize,
    profile: Profile,
    length: f64,
    rows: Vec<GridRow>,
}

/// What every grid point of one `v` row shares.
#[derive(Clone, Copy, Debug)]
struct GridRow {
    v: f64,
    centre: DVec3,
    frame: AxisFrame,
    /// Curvature vector of the axis (d²C/ds², across the tangent), 1/mm.
    curvature: DVec3,
}

/// One grid point: indices, `(u,v)`, position on the tube, local frame and the area of its
/// cell.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GridPoint {
    /// Index around the yarn.
    pub iu: usize,
    /// Index along the yarn.
    pub iv: usize,
    /// `u` of the cell centre, `[0, 1)`.
    pub u: f64,
    /// `v` of the cell centre, mm.
    pub v: f64,
    /// Position of the cell centre on the surface, mm.
    pub position: DVec3,
    /// The local frame at the cell centre: x along the yarn, z the outward normal.
    pub frame: SurfaceFrame,
    /// Area of the cell, mm²: `Δs Δv (1 − κ·p)` (`Δs` the cell's arc length around, `p` the
    /// centre's offset from the axis; exact for the swept surface at the cell centre, so cells on
    /// the inside of a bend are smaller).
    pub area_mm2: f64,
}

impl UvGrid {
    /// Cells around and along a grid of `spacing_mm` on a tube whose section is `perimeter` mm
    /// round and `length` mm long: known without building the grid.
    pub fn dimensions(perimeter: f64, length: f64, spacing_mm: f64) -> (usize, usize) {
        let nu = ((perimeter / spacing_mm).ceil() as usize).max(3);
        let nv = ((length / spacing_mm).ceil() as usize).max(1);
        (nu, nv)
    }

    fn new(surface: &YarnSurface, spacing_mm: f64) -> Self {
        let profile = surface.profile.clone();
        let length = surface.length();
        let (nu, nv) = Self::dimensions(profile.perimeter(), length, spacing_mm);
        let spline = surface.spline();
        let rows = (0..nv)
            .map(|iv| {
                let v = (iv as f64 + 0.5) * length / nv as f64;
                let t = surface.parameter_at_v(v);
                let s = spline.eval(t);
                let curvature = s.curvature();
                GridRow {
                    v,
                    centre: s.position,
                    frame: surface.axis_frame_at(t),
                    curvature,
                }
            })
            .collect();
        Self {
            nu,
            nv,
            profile,
            length,
            rows,
        }
    }

    /// Cells around the yarn.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Cells along the yarn.
    pub fn nv(&self) -> usize {
        self.nv
    }
    /// Cells in all, `nu · nv`.
    pub fn len(&self) -> usize {
        self.nu * self.nv
    }
    /// The grid has no cells.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Index of cell `(iu, iv)` in grid order, `iv · nu + iu`.
    pub fn index(&self, iu: usize, iv: usize) -> usize {
        iv * self.nu + iu
    }
    /// Cell size around (`du` in mm of the section's perimeter) and along (`dv`, mm).
    pub fn cell_size_mm(&self) -> (f64, f64) {
        (
            self.profile.perimeter() / self.nu as f64,
            self.length / self.nv as f64,
        )
    }
    /// The cell holding `(u, v)` (u wrapped, v clamped).
    pub fn cell_of(&self, u: f64, v: f64) -> (usize, usize) {
        let iu = ((u.rem_euclid(1.0) * self.nu as f64) as usize).min(self.nu - 1);
        let iv = ((v / self.length * self.nv as f64).max(0.0) as usize).min(self.nv - 1);
        (iu, iv)
    }

    /// The centre of cell `(iu, iv)`, with its frame and area.
    pub fn point(&self, iu: usize, iv: usize) -> GridPoint {
        let row = &self.rows[iv];
        let u = (iu as f64 + 0.5) / self.nu as f64;
        let (offset, outward) = self.profile.placed(&row.frame, u);
        let (du, dv) = self.cell_size_mm();
        // κ·p: for a round tube r κ·n̂, written as it always was (bit for bit).
        let bend = match self.profile.round_radius() {
            Some(r) => r * row.curvature.dot(outward),
            None => row.curvature.dot(offset),
        };
        GridPoint {
            iu,
            iv,
            u,
            v: row.v,
            position: row.centre + offset,
            frame: SurfaceFrame::new(row.frame.tangent, outward),
            area_mm2: du * dv * (1.0 - bend),
        }
    }

    /// All grid points, row by row (`iv` outer, `iu` inner: the [`index`](Self::index) order).
    pub fn points(&self) -> impl Iterator<Item = GridPoint> + '_ {
        (0..self.nv).flat_map(move |iv| (0..self.nu).map(move |iu| self.point(iu, iv)))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::spline::EndCondition;

    /// A plain-weave-like yarn: 1 mm between crossings at ±r, so its radius of curvature
    /// (≈ 0.5 mm) exceeds the radius and the pipe surface is regular.
    fn surface() -> YarnSurface {
        let pts: Vec<DVec3> = (0..=8)
            .map(|k| {
                DVec3::new(
                    k as f64,
                    0.04 * k as f64,
                    if k % 2 == 0 { 0.2 } else { -0.2 },
                )
            })
            .collect();
        let spline = CubicSpline::new(&pts, EndCondition::PeriodicContinuation, 1e-6).unwrap();
        YarnSurface::new(spline, &Section::circle(0.2), 1e-3, 0.25)
    }

    #[test]
    fn uv_round_trips_on_the_surface() {
        let s = surface();
        let mut worst_uv: f64 = 0.0;
        let mut worst_point: f64 = 0.0;
        for i in 0..37 {
            for j in 0..=50 {
                let u = i as f64 / 37.0;
                let v = s.length() * j as f64 / 50.0;
                let p = s.point(u, v);
                for hint in [
                    None,
                    Some(s.sample_segment_of(s.spline().parameter_at_arc_length(v))),
                ] {
                    let q = s.uv_of(p, hint);
                    let du = (q.u - u).abs().min(1.0 - (q.u - u).abs());
                    worst_uv = worst_uv
                        .max(du * s.profile().perimeter())
                        .max((q.v - v).abs());
                    worst_point = worst_point.max(s.point(q.u, q.v).distance(p));
                    assert!((q.distance_from_axis - 0.2).abs() < 1e-9);
                }
            }
        }
        eprintln!("(u,v) round trip {worst_uv:.1e} mm, point round trip {worst_point:.1e} mm");
        assert!(worst_uv < 1e-9, "(u,v) round trip off by {worst_uv} mm");
        assert!(
            worst_point < 1e-9,
            "point round trip off by {worst_point} mm"
        );
    }

    #[test]
    fn frames_are_orthonormal_with_z_outward() {
        let s = surface();
        let grid = s.grid(0.05);
        for g in grid.points() {
            let f = g.frame;
            assert!((f.x.length() - 1.0).abs() < 1e-12 && (f.z.length() - 1.0).abs() < 1e-12);
            assert!(f.x.dot(f.z).abs() < 1e-12 && f.x.cross(f.y).dot(f.z) > 1.0 - 1e-12);
            // z points from the axis to the point.
            let q = s.uv_of(g.position, None);
            assert!((s.spline().position(q.t) + 0.2 * f.z).distance(g.position) < 1e-9);
            // x is the axis tangent there.
            assert!(f.x.dot(s.spline().tangent(q.t)) > 1.0 - 1e-12);
        }
    }

    #[test]
    fn frame_is_continuous_along_the_yarn() {
        let s = surface();
        let n = 20_000;
        let mut prev = s.frame(0.0, 0.0);
        for j in 1..=n {
            let f = s.frame(0.0, s.length() * j as f64 / n as f64);
            assert!(f.z.dot(prev.z) > 0.9999, "jump at step {j}");
            prev = f;
        }
    }

    #[test]
    fn grid_resolution_and_area() {
        let s = surface();
        let spacing = 0.02;
        let g = s.grid(spacing);
        assert_eq!(
            g.nu(),
            (std::f64::consts::TAU * 0.2 / spacing).ceil() as usize
        );
        assert_eq!(g.nv(), (s.length() / spacing).ceil() as usize);
        // Known without building the grid (a bake's plan sizes every yarn's by it).
        assert_eq!(
            (g.nu(), g.nv()),
            UvGrid::dimensions(s.profile().perimeter(), s.length(), spacing)
        );
        let (du, dv) = g.cell_size_mm();
        assert!(du <= spacing && dv <= spacing);
        // Total area of a pipe surface is 2πrL (the curvature term integrates to zero round
        // each ring).
        let area: f64 = g.points().map(|p| p.area_mm2).sum();
        let exact = std::f64::consts::TAU * 0.2 * s.length();
        assert!((area - exact).abs() < 1e-6 * exact, "{area} vs {exact}");
        // Index order and cell lookup agree.
        for (k, p) in g.points().enumerate().step_by(97) {
            assert_eq!(g.index(p.iu, p.iv), k);
            assert_eq!(g.cell_of(p.u, p.v), (p.iu, p.iv));
        }
    }
}
