//! Rotation-minimising frames along a yarn's axis (Wang, Jüttler, Zheng & Liu 2008, "Computation
//! of rotation minimizing frames", the double-reflection method).
//!
//! A Frenet frame flips at inflection points and spins where the curvature is small; a
//! rotation-minimising frame (RMF) turns only as much as the tangent forces it to, so the
//! polygon of a tube does not twist and `u` (the angle around the yarn) means the same thing all
//! along it. Double reflection has a fourth-order local error and needs no ODE solver.

use glam::{DQuat, DVec3, Vec3};

/// An orthonormal, right-handed frame at an axis point: `tangent` along the yarn, `normal` and
/// `binormal = tangent × normal` across it. `u = 0` of a yarn's `(u,v)` lies along `normal`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AxisFrame {
    /// Unit tangent of the axis, along increasing arc length.
    pub tangent: DVec3,
    /// Unit normal, perpendicular to `tangent`; `u = 0` lies along it.
    pub normal: DVec3,
}

impl AxisFrame {
    /// `tangent × normal`, unit length. Computed, not stored: a 641 × 641 draft holds
    /// ~10⁷ axis samples, and the third vector was a fifth of their memory.
    pub fn binormal(&self) -> DVec3 {
        self.tangent.cross(self.normal)
    }

    /// The frame with `tangent`, and the normal the component of `up` across it (so `u = 0`
    /// faces `up`, the fabric's normal `+z` for yarns), or any perpendicular if `up` is parallel.
    pub fn with_up(tangent: DVec3, up: DVec3) -> Self {
        let across = up - tangent * tangent.dot(up);
        let normal = if across.length_squared() > 1e-12 {
            across.normalize()
        } else {
            tangent.any_orthonormal_vector()
        };
        Self::from_tangent_normal(tangent, normal)
    }

    fn from_tangent_normal(tangent: DVec3, normal: DVec3) -> Self {
        Self { tangent, normal }
    }

    /// The unit direction at angle `2π u` around the axis, from `normal` towards `binormal`.
    pub fn radial(&self, u: f64) -> DVec3 {
        let (sin, cos) = (std::f64::consts::TAU * u).sin_cos();
        self.normal * cos + self.binormal() * sin
    }

    /// `u ∈ [0, 1)` of a direction across the axis (its component along the tangent ignored).
    pub fn u_of(&self, dir: DVec3) -> f64 {
        let phi = dir.dot(self.binormal()).atan2(dir.dot(self.normal));
        let u = phi / std::f64::consts::TAU;
        let u = if u < 0.0 { u + 1.0 } else { u };
        // atan2 of −0 and rounding can give exactly 1.0.
        if u >= 1.0 { 0.0 } else { u }
    }

    /// This frame carried to `tangent` by the smallest rotation that maps the tangents onto each
    /// other: the frame between two close samples, to second order the RMF.
    pub fn rotated_to(&self, tangent: DVec3) -> Self {
        let q = DQuat::from_rotation_arc(self.tangent, tangent);
        let normal = q * self.normal;
        let normal = (normal - tangent * tangent.dot(normal)).normalize();
        Self::from_tangent_normal(tangent, normal)
    }
}

/// RMFs at `points` with unit `tangents` (exact curve tangents where known), starting from
/// `first`'s normal: the double-reflection method, re-orthonormalised against round-off.
pub fn rotation_minimising(
    points: &[DVec3],
    tangents: &[DVec3],
    first: AxisFrame,
) -> Vec<AxisFrame> {
    assert_eq!(points.len(), tangents.len());
    let mut frames = Vec::with_capacity(points.len());
    if points.is_empty() {
        return frames;
    }
    frames.push(first);
    for k in 1..points.len() {
        let prev = frames[k - 1];
        let v1 = points[k] - points[k - 1];
        let c1 = v1.length_squared();
        let t_next = tangents[k];
        let r_next = if c1 > 0.0 {
            // Reflect the frame in the plane bisecting the chord…
            let r_l = prev.normal - (2.0 / c1) * v1.dot(prev.normal) * v1;
            let t_l = prev.tangent - (2.0 / c1) * v1.dot(prev.tangent) * v1;
            // …then in the plane that takes the reflected tangent onto the next one.
            let v2 = t_next - t_l;
            let c2 = v2.length_squared();
            if c2 > 1e-24 {
                r_l - (2.0 / c2) * v2.dot(r_l) * v2
            } else {
                r_l
            }
        } else {
            prev.normal
        };
        let r_next = r_next - t_next * t_next.dot(r_next);
        let r_next = if r_next.length_squared() > 1e-24 {
            r_next.normalize()
        } else {
            prev.rotated_to(t_next).normal
        };
        frames.push(AxisFrame::from_tangent_normal(t_next, r_next));
    }
    frames
}

/// Unit tangents of a polyline by central differences (one-sided at the ends), for axes known
/// only as samples, such as a bare [`YarnTube`](super::YarnTube).
pub fn polyline_tangents(points: &[DVec3]) -> Vec<DVec3> {
    let last = points.len().saturating_sub(1);
    (0..points.len())
        .map(|k| (points[(k + 1).min(last)] - points[k.saturating_sub(1)]).normalize_or_zero())
        .collect()
}

/// RMFs of an f32 polyline (a [`YarnTube`](super::YarnTube) axis), `u = 0` facing `+z` at the
/// start, as (tangent, normal) pairs in f32.
pub fn polyline_frames_f32(axis: &[Vec3]) -> Vec<(Vec3, Vec3)> {
    let points: Vec<DVec3> = axis.iter().map(|p| p.as_dvec3()).collect();
    let tangents = polyline_tangents(&points);
    if points.is_empty() {
        return Vec::new();
    }
    let first = AxisFrame::with_up(tangents[0], DVec3::Z);
    rotation_minimising(&points, &tangents, first)
        .iter()
        .map(|f| (f.tangent.as_vec3(), f.normal.as_vec3()))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn helix(n: usize) -> (Vec<DVec3>, Vec<DVec3>) {
        let (r, c) = (1.0, 0.3);
        let pts = (0..n)
            .map(|k| {
                let a = k as f64 * 0.05;
                DVec3::new(r * a.cos(), r * a.sin(), c * a)
            })
            .collect();
        let tan = (0..n)
            .map(|k| {
                let a = k as f64 * 0.05;
                DVec3::new(-r * a.sin(), r * a.cos(), c).normalize()
            })
            .collect();
        (pts, tan)
    }

    #[test]
    fn frames_stay_orthonormal_and_never_flip() {
        let (pts, tan) = helix(2000);
        let frames = rotation_minimising(&pts, &tan, AxisFrame::with_up(tan[0], DVec3::Z));
        for f in &frames {
            assert!((f.tangent.length() - 1.0).abs() < 1e-12);
            assert!((f.normal.length() - 1.0).abs() < 1e-12);
            assert!(f.tangent.dot(f.normal).abs() < 1e-12);
            assert!((f.tangent.cross(f.normal) - f.binormal()).length() < 1e-12);
        }
        for w in frames.windows(2) {
            assert!(
                w[0].normal.dot(w[1].normal) > 0.99,
                "flip between neighbours"
            );
        }
    }

    /// On a helix the RMF rotates against the Frenet frame at the rate of the torsion:
    /// the angle between them grows by `τ Δs`, so the RMF normal's twist about the tangent
    /// relative to Frenet is known exactly.
    #[test]
    fn helix_frames_match_the_analytic_rmf() {
        let n = 2000;
        let (pts, tan) = helix(n);
        let (r, c): (f64, f64) = (1.0, 0.3);
        let speed = (r * r + c * c).sqrt(); // ds/da
        let torsion = c / (r * r + c * c);
        let frenet_normal = |a: f64| DVec3::new(-a.cos(), -a.sin(), 0.0);
        let first = AxisFrame {
            tangent: tan[0],
            normal: frenet_normal(0.0),
        };
        let frames = rotation_minimising(&pts, &tan, first);
        let mut worst: f64 = 0.0;
        for (k, f) in frames.iter().enumerate() {
            let a = k as f64 * 0.05;
            let theta = -torsion * speed * a;
            let nf = frenet_normal(a);
            let bf = tan[k].cross(nf);
            let expect = nf * theta.cos() + bf * theta.sin();
            worst = worst.max((f.normal - expect).length());
        }
        eprintln!("helix RMF vs analytic: {worst:.1e}");
        assert!(worst < 1e-5, "RMF off the analytic one by {worst}");
    }

    #[test]
    fn planar_curve_keeps_the_plane_normal() {
        // A wavy curve in the xz plane: the RMF keeps one frame vector equal to ±y.
        let pts: Vec<DVec3> = (0..500)
            .map(|k| {
                let x = k as f64 * 0.01;
                DVec3::new(x, 0.0, 0.2 * (3.0 * x).sin())
            })
            .collect();
        let tan = polyline_tangents(&pts);
        let frames = rotation_minimising(&pts, &tan, AxisFrame::with_up(tan[0], DVec3::Z));
        for f in &frames {
            assert!((f.binormal().dot(DVec3::Y).abs() - 1.0).abs() < 1e-9);
        }
    }

    #[test]
    fn u_round_trips_through_radial() {
        let f = AxisFrame::with_up(DVec3::new(1.0, 1.0, 0.2).normalize(), DVec3::Z);
        for k in 0..100 {
            let u = k as f64 / 100.0;
            assert!((f.u_of(f.radial(u)) - u).abs() < 1e-12);
        }
        // u = 0 faces up.
        assert!(f.radial(0.0).z > 0.9);
    }
}
