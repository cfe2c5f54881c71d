//! Triangle tubes: an N-gon cross-section (N = 6 in the paper) swept along a yarn's axis, each
//! quad split into two triangles, closed by flat caps, with Phong vertex normals and `(u,v)` on
//! every vertex.

use super::YarnTube;
use glam::{Vec2, Vec3};

/// A yarn's tube as triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TubeMesh {
    pub positions: Vec<Vec3>,
    /// Phong (smooth) vertex normals, unit length, outward.
    pub normals: Vec<Vec3>,
    /// `u ∈ [0,1)` around, `v` arc length along the axis in mm.
    pub uv: Vec<Vec2>,
    /// Counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

/// Builds the N-gon tube of `tube` with `sides` sides; the polygon's vertices lie on the circle
/// of the yarn's radius. Frames are carried along the axis by the double-reflection method
/// (rotation-minimising), so the polygon does not twist.
pub fn mesh(tube: &YarnTube, sides: usize) -> TubeMesh {
    assert!(sides >= 3, "a tube needs at least 3 sides");
    assert!(tube.axis.len() >= 2, "a tube needs at least 2 axis samples");
    let frames = rotation_minimising_frames(&tube.axis);
    let mut m = TubeMesh::default();
    let mut v = 0.0f32;
    for (k, (&p, &(t, n))) in tube.axis.iter().zip(&frames).enumerate() {
        if k > 0 {
            v += (p - tube.axis[k - 1]).length();
        }
        let b = t.cross(n);
        for s in 0..sides {
            let phi = std::f32::consts::TAU * s as f32 / sides as f32;
            let dir = n * phi.cos() + b * phi.sin();
            m.positions.push(p + tube.radius * dir);
            m.normals.push(dir);
            m.uv.push(Vec2::new(s as f32 / sides as f32, v));
        }
    }
    let rings = tube.axis.len() as u32;
    let n = sides as u32;
    for r in 0..rings - 1 {
        for s in 0..n {
            let a = r * n + s;
            let b = r * n + (s + 1) % n;
            let c = a + n;
            let d = b + n;
            m.triangles.push([a, b, d]);
            m.triangles.push([a, d, c]);
        }
    }
    // Caps: a centre vertex joined to its ring.
    for (ring, outward, v_cap) in [
        (0, -frames[0].0, 0.0),
        (rings - 1, frames[frames.len() - 1].0, v),
    ] {
        let centre = m.positions.len() as u32;
        m.positions.push(tube.axis[ring as usize]);
        m.normals.push(outward);
        m.uv.push(Vec2::new(0.0, v_cap));
        for s in 0..n {
            let a = ring * n + s;
            let b = ring * n + (s + 1) % n;
            if ring == 0 {
                m.triangles.push([centre, b, a])
            } else {
                m.triangles.push([centre, a, b])
            }
        }
    }
    m
}

/// Unit tangent and normal at every axis sample, by Wang et al.'s double reflection.
fn rotation_minimising_frames(axis: &[Vec3]) -> Vec<(Vec3, Vec3)> {
    let tangent = |k: usize| {
        let a = axis[k.saturating_sub(1)];
        let b = axis[(k + 1).min(axis.len() - 1)];
        (b - a).normalize()
    };
    let t0 = tangent(0);
    let mut frames = vec![(t0, t0.any_orthonormal_vector())];
    for k in 1..axis.len() {
        let (ti, ri) = frames[k - 1];
        let v1 = axis[k] - axis[k - 1];
        let c1 = v1.dot(v1);
        let r_l = ri - (2.0 / c1) * v1.dot(ri) * v1;
        let t_l = ti - (2.0 / c1) * v1.dot(ti) * v1;
        let t_next = tangent(k);
        let v2 = t_next - t_l;
        let c2 = v2.dot(v2);
        let r_next = if c2 > 1e-12 {
            r_l - (2.0 / c2) * v2.dot(r_l) * v2
        } else {
            r_l
        };
        // Re-orthonormalise against drift.
        let r_next = (r_next - t_next * t_next.dot(r_next)).normalize();
        frames.push((t_next, r_next));
    }
    frames
}
