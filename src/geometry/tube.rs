//! Triangle tubes and round-curve control points: the two shapes a yarn's sampled axis is handed
//! to renderers in.
//!
//! **Mesh.** An N-gon cross-section (N = 6 in the paper) swept along the axis, each quad split
//! into two triangles, closed by flat caps, with Phong vertex normals and `(u,v)` on every vertex.
//! The polygon's vertices lie on the yarn's section at equal steps of `u` (arc length): on the
//! circle from the top, so the flat faces are up to `r (1 − cos π/N)` inside the round tube
//! (13 % of r for N = 6); on an ellipse or a lens from the end of the width (`u = ¼`), so an
//! even N has both ends of the width and the mesh is as wide as the yarn. The vertex normals are
//! the section's normals there.
//!
//! *Seam.* `u` wraps from 1 back to 0, and a texture coordinate cannot do both on one vertex, so
//! every ring has N + 1 vertices: the last is a copy of the first (same position bit for bit,
//! same normal) with `u` one more than the first's (`u₀ + 1`: 1 on a round yarn, 1.25 on a
//! flattened one, whose vertex `u` run from `u₀ = ¼` and are meant modulo 1). Interpolated `u` is then right on every face. The caps have their
//! own copies of the end rings with the flat cap normal, so the side normals stay radial. As an
//! index graph the mesh therefore has seam and cap-rim boundaries, but welded by position (the
//! copies are exact) every edge is shared by exactly two triangles: [`TubeMesh::open_edges`]
//! checks that, and Embree's watertight triangle test sees one closed surface because shared
//! vertices are bitwise equal. `(u,v)` of a ray hit should come from
//! [`YarnSurface`](super::uv::YarnSurface) (exact, on the round tube), not from interpolating
//! mesh uv.
//!
//! **Curves.** [`curve_control_points`] gives Embree round-curve control points (xyz + radius)
//! that reproduce the axis: Catmull-Rom through the samples, or a B-spline solved to interpolate
//! them.

use super::YarnTube;
use super::frame::{self, AxisFrame};
use super::section::Profile;
use super::spline;
use glam::{DVec3, Vec2, Vec3, Vec4};
use std::collections::HashMap;

/// A yarn's tube as triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TubeMesh {
    /// Vertex positions, mm.
    pub positions: Vec<Vec3>,
    /// Phong (smooth) vertex normals, unit length, outward.
    pub normals: Vec<Vec3>,
    /// `u` around (from the polygon's first vertex's `u₀` to `u₀ + 1` on the seam copy; `u₀` 0 on
    /// a round yarn), `v` arc length along the axis in mm.
    pub uv: Vec<Vec2>,
    /// Counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl TubeMesh {
    /// Edges not shared by exactly two triangles once vertices with equal positions are welded:
    /// zero for a watertight, manifold tube.
    pub fn open_edges(&self) -> usize {
        let mut id_of: HashMap<[u32; 3], u32> = HashMap::new();
        let welded: Vec<u32> = self
            .positions
            .iter()
            .map(|p| {
                let key = p.to_array().map(f32::to_bits);
                let next = id_of.len() as u32;
                *id_of.entry(key).or_insert(next)
            })
            .collect();
        let mut uses: HashMap<(u32, u32), usize> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (welded[t[k] as usize], welded[t[(k + 1) % 3] as usize]);
                *uses.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        uses.values().filter(|&&n| n != 2).count()
    }

    /// Signed volume enclosed (divergence theorem), positive when the triangles face outward.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.positions[i as usize].as_dvec3());
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }
}

/// Builds the N-gon tube of `tube` with `sides` sides. Frames are rotation-minimising along the
/// polyline (tangents by central differences) with `u = 0` facing `+z` at the start;
/// [`FabricGeometry::mesh`](super::FabricGeometry::mesh) does the same from the exact spline
/// frames.
///
/// # Panics
/// If `sides < 3` or the axis has fewer than 2 samples (the [`YarnTube`] invariants).
pub fn mesh(tube: &YarnTube, sides: usize) -> TubeMesh {
    assert!(sides >= 3, "a tube needs at least 3 sides");
    assert!(tube.axis.len() >= 2, "a tube needs at least 2 axis samples");
    let centres: Vec<DVec3> = tube.axis.iter().map(|p| p.as_dvec3()).collect();
    let frames = axis_frames(&centres);
    let mut v = Vec::with_capacity(centres.len());
    let mut acc = 0.0;
    for (k, c) in centres.iter().enumerate() {
        if k > 0 {
            acc += c.distance(centres[k - 1]);
        }
        v.push(acc);
    }
    mesh_from_frames(&centres, &frames, &v, &Profile::new(&tube.section), sides)
}

/// The frames a [`YarnTube`]'s section is placed in along its axis samples `centres`:
/// rotation-minimising along the polyline (tangents by central differences) from `u = 0`
/// facing `+z` at the first sample. The mesh and the exact solids of a flattened yarn both use
/// these, so they orient its section alike.
pub fn axis_frames(centres: &[DVec3]) -> Vec<AxisFrame> {
    let tangents = frame::polyline_tangents(centres);
    frame::rotation_minimising(
        centres,
        &tangents,
        AxisFrame::with_up(tangents[0], DVec3::Z),
    )
}

/// The height direction of each axis segment of a flattened yarn (sample `k` to `k + 1`): the
/// [`axis_frames`] normals at its two ends, averaged and made perpendicular to the segment.
/// The exact solids cut a segment's piece with the section placed so (its width along
/// `segment × height`); two pieces meet exactly at their shared mitre plane wherever the two
/// segments bend in the plane of their heights (a weave's yarns, which lie in vertical planes),
/// and to second order in the twist elsewhere.
pub fn segment_heights(centres: &[DVec3]) -> Vec<DVec3> {
    let frames = axis_frames(centres);
    centres
        .windows(2)
        .zip(frames.windows(2))
        .map(|(c, f)| {
            let axis = (c[1] - c[0]).normalize();
            let n = f[0].normal + f[1].normal;
            (n - axis * axis.dot(n)).normalize()
        })
        .collect()
}

/// The tube around `centres` with the given frames and arc lengths `v` (one per centre).
pub(crate) fn mesh_from_frames(
    centres: &[DVec3],
    frames: &[AxisFrame],
    v: &[f64],
    profile: &Profile,
    sides: usize,
) -> TubeMesh {
    let ring_len = sides + 1;
    let rings = centres.len();
    let mut m = TubeMesh::default();
    let vertices = rings * ring_len + 2 * (sides + 1);
    m.positions.reserve(vertices);
    m.normals.reserve(vertices);
    m.uv.reserve(vertices);
    let start = profile.polygon_start();
    let around: Vec<f64> = (0..sides)
        .map(|s| start + s as f64 / sides as f64)
        .collect();
    for ((&c, f), &v) in centres.iter().zip(frames).zip(v) {
        let ring_start = m.positions.len();
        for &u in &around {
            let (offset, outward) = profile.placed(f, u);
            m.positions.push((c + offset).as_vec3());
            m.normals.push(outward.as_vec3());
            m.uv.push(Vec2::new(u as f32, v as f32));
        }
        // Seam copy: bitwise the same position and normal, u one turn on.
        m.positions.push(m.positions[ring_start]);
        m.normals.push(m.normals[ring_start]);
        m.uv.push(Vec2::new((start + 1.0) as f32, v as f32));
    }
    let n = ring_len as u32;
    for r in 0..rings as u32 - 1 {
        for s in 0..sides as u32 {
            let a = r * n + s;
            let b = a + 1;
            let (c, d) = (a + n, b + n);
            m.triangles.push([a, b, d]);
            m.triangles.push([a, d, c]);
        }
    }
    // Caps: a centre vertex fanned to a copy of the end ring with the flat cap normal.
    for (ring, at_start) in [(0, true), (rings - 1, false)] {
        let outward = if at_start {
            -frames[ring].tangent
        } else {
            frames[ring].tangent
        }
        .as_vec3();
        let centre = m.positions.len() as u32;
        m.positions.push(centres[ring].as_vec3());
        m.normals.push(outward);
        m.uv.push(Vec2::new(0.5, v[ring] as f32));
        for s in 0..sides {
            let src = ring * ring_len + s;
            m.positions.push(m.positions[src]);
            m.normals.push(outward);
            m.uv.push(m.uv[src]);
        }
        for s in 0..sides as u32 {
            let a = centre + 1 + s;
            let b = centre + 1 + (s + 1) % sides as u32;
            m.triangles.push(if at_start {
                [centre, b, a]
            } else {
                [centre, a, b]
            });
        }
    }
    m
}

/// Index of the vertex at `side` (`0 ≤ side ≤ sides`; `sides` is the seam copy of side 0) of
/// axis ring `ring` in a [`mesh`] with `sides` sides: rings of `sides + 1` vertices come first,
/// in axis order, then the two caps (centre, then a copy of the ring).
pub fn ring_vertex(ring: usize, side: usize, sides: usize) -> usize {
    ring * (sides + 1) + side
}

/// The axis segment (sample `k` to `k + 1`) a triangle of a [`mesh`] with `sides` sides and
/// `segments` axis segments belongs to: the segment hint for
/// [`YarnSurface::uv_of`](super::uv::YarnSurface::uv_of). Cap triangles give the end segments.
pub fn segment_of_triangle(triangle: usize, sides: usize, segments: usize) -> usize {
    let side_triangles = 2 * sides * segments;
    if triangle < side_triangles {
        triangle / (2 * sides)
    } else if triangle < side_triangles + sides {
        0
    } else {
        segments.saturating_sub(1)
    }
}

/// Embree round-curve bases the tubes can be uploaded as.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CurveBasis {
    /// Uniform Catmull-Rom: passes through its control points, so the axis samples are the
    /// control points, plus one phantom point at each end.
    CatmullRom,
    /// Uniform cubic B-spline: control points solved so that the curve passes through every
    /// axis sample at the segment joints.
    BSpline,
}

/// How the axis continues past its ends, which fixes the curve's end tangents.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CurveEnds {
    /// Open yarn: Catmull-Rom gets phantom points reflected through the ends (`2P₀ − P₁`); the
    /// B-spline gets zero second derivative at the ends, like the natural spline axis.
    Open,
    /// The axis continues as a copy of itself translated by this offset (its last sample is its
    /// first plus the offset): the phantom points come from that continuation.
    Continued(Vec3),
}

/// Control points (xyz, radius in w) of a round curve reproducing a round `tube`'s axis
/// (`radius` its radius: round curves cannot be flattened), for an
/// Embree `ROUND_CATMULL_ROM_CURVE` or `ROUND_BSPLINE_CURVE` with `axis.len() + 2` control
/// points: segment `i` (from sample `i` to `i + 1`, `i < axis.len() − 1`) starts at control
/// point `i`. Both reproduce the spline axis they were sampled from within half the sampling
/// chord tolerance (tested in `tests/geometry_curves.rs`: 0.36 µm for Catmull-Rom, 0.32 µm for
/// the B-spline at the default 1 µm), closer than the polyline itself.
pub fn curve_control_points(
    tube: &YarnTube,
    radius: f32,
    basis: CurveBasis,
    ends: CurveEnds,
) -> Vec<Vec4> {
    let points: Vec<DVec3> = tube.axis.iter().map(|p| p.as_dvec3()).collect();
    curve_control_points_f64(&points, basis, ends)
        .into_iter()
        .map(|p| p.as_vec3().extend(radius))
        .collect()
}

/// [`curve_control_points`] in f64, xyz only.
pub fn curve_control_points_f64(
    points: &[DVec3],
    basis: CurveBasis,
    ends: CurveEnds,
) -> Vec<DVec3> {
    let n = points.len();
    assert!(n >= 2, "a curve needs at least 2 axis samples");
    match basis {
        CurveBasis::CatmullRom => {
            let (before, after) = match ends {
                CurveEnds::Open => (
                    2.0 * points[0] - points[1],
                    2.0 * points[n - 1] - points[n - 2],
                ),
                CurveEnds::Continued(offset) => {
                    let d = offset.as_dvec3();
                    (points[n - 2] - d, points[1] + d)
                }
            };
            let mut out = Vec::with_capacity(n + 2);
            out.push(before);
            out.extend_from_slice(points);
            out.push(after);
            out
        }
        CurveBasis::BSpline => bspline_interpolating(points, ends),
    }
}

/// Control points `c_0 … c_{n+1}` of the uniform cubic B-spline with `(c_k + 4c_{k+1} + c_{k+2})/6
/// = P_k` for every sample.
fn bspline_interpolating(p: &[DVec3], ends: CurveEnds) -> Vec<DVec3> {
    let n = p.len();
    match ends {
        CurveEnds::Open => {
            // S''(0) = c_0 − 2c_1 + c_2 = 0 with the first row gives c_1 = P_0; likewise
            // c_n = P_{n−1}. The rows k = 1 … n−2 are then tridiagonal in c_2 … c_{n−1}.
            let mut c = vec![DVec3::ZERO; n + 2];
            c[1] = p[0];
            c[n] = p[n - 1];
            let m = n.saturating_sub(2);
            if m > 0 {
                let mut rhs: Vec<DVec3> = (1..=m).map(|k| 6.0 * p[k]).collect();
                rhs[0] -= c[1];
                rhs[m - 1] -= c[n];
                let x =
                    spline::solve_tridiagonal(&vec![1.0; m], &vec![4.0; m], &vec![1.0; m], &rhs);
                c[2..2 + m].copy_from_slice(&x);
            }
            c[0] = 2.0 * c[1] - c[2];
            c[n + 1] = 2.0 * c[n] - c[n - 1];
            c
        }
        CurveEnds::Continued(offset) => {
            // d_j = c_{j+1} is the control point at sample j, d_{j+m} = d_j + D (m = n − 1):
            // row j is d_{j−1} + 4 d_j + d_{j+1} = 6 P_j, cyclic once the offsets move to the
            // right-hand side.
            let d = offset.as_dvec3();
            let m = n - 1;
            let mut rhs: Vec<DVec3> = (0..m).map(|j| 6.0 * p[j]).collect();
            rhs[0] += d;
            rhs[m - 1] -= d;
            let x = if m == 1 {
                // d_{−1} + 4 d_0 + d_1 = 6 d_0 = 6 P_0.
                vec![p[0]]
            } else {
                spline::solve_cyclic_tridiagonal(&vec![1.0; m], &vec![4.0; m], &vec![1.0; m], &rhs)
            };
            let mut c = Vec::with_capacity(n + 2);
            c.push(x[m - 1] - d);
            c.extend_from_slice(&x);
            c.push(x[0] + d);
            c.push(x[1 % m] + if m == 1 { 2.0 * d } else { d });
            c
        }
    }
}

/// Evaluates segment `i` of a uniform cubic curve with these control points at `τ ∈ [0,1]`,
/// as Embree does: the reference for testing uploaded curves.
pub fn eval_curve(control: &[DVec3], basis: CurveBasis, i: usize, tau: f64) -> DVec3 {
    let [p0, p1, p2, p3] = [control[i], control[i + 1], control[i + 2], control[i + 3]];
    let (t, t2, t3) = (tau, tau * tau, tau * tau * tau);
    match basis {
        CurveBasis::CatmullRom => {
            0.5 * ((2.0 * p1)
                + (p2 - p0) * t
                + (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3) * t2
                + (3.0 * p1 - p0 - 3.0 * p2 + p3) * t3)
        }
        CurveBasis::BSpline => {
            let s = 1.0 - t;
            (s * s * s * p0
                + (3.0 * t3 - 6.0 * t2 + 4.0) * p1
                + (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) * p2
                + t3 * p3)
                / 6.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wavy_tube() -> YarnTube {
        YarnTube::round(
            (0..=40)
                .map(|k| {
                    let x = k as f32 * 0.1;
                    Vec3::new(x, 0.1 * x, 0.2 * (std::f32::consts::PI * x).cos())
                })
                .collect(),
            0.2,
        )
    }

    #[test]
    fn mesh_is_watertight_and_outward() {
        for sides in [3, 6, 11] {
            let tube = wavy_tube();
            let m = mesh(&tube, sides);
            assert_eq!(
                m.positions.len(),
                tube.axis.len() * (sides + 1) + 2 * (sides + 1)
            );
            assert_eq!(
                m.triangles.len(),
                2 * sides * (tube.axis.len() - 1) + 2 * sides
            );
            assert_eq!(m.open_edges(), 0, "sides {sides}");
            // Without welding the seam and cap rims would be open: the test has teeth.
            let mut unwelded = m.clone();
            for (k, p) in unwelded.positions.iter_mut().enumerate() {
                *p += Vec3::splat(k as f32 * 1e-3);
            }
            assert!(unwelded.open_edges() > 0);
            assert!(m.signed_volume() > 0.0);
        }
    }

    #[test]
    fn mesh_volume_matches_the_prism() {
        // Straight tube: volume of an N-gon prism inscribed in the circle, (N/2) r² sin(2π/N) L.
        let tube = YarnTube::round(
            (0..=10)
                .map(|k| Vec3::new(k as f32 * 0.3, 0.0, 0.0))
                .collect(),
            0.25,
        );
        let sides = 6;
        let m = mesh(&tube, sides);
        let r = 0.25f64;
        let expect =
            0.5 * sides as f64 * r * r * (std::f64::consts::TAU / sides as f64).sin() * 3.0;
        assert!(
            (m.signed_volume() - expect).abs() < 1e-5 * expect,
            "{}",
            m.signed_volume()
        );
    }

    #[test]
    fn normals_are_unit_and_radial_on_the_sides() {
        let tube = wavy_tube();
        let m = mesh(&tube, 6);
        let ring_len = ring_vertex(1, 0, 6);
        assert_eq!(ring_len, 7);
        for (k, (p, n)) in m.positions.iter().zip(&m.normals).enumerate() {
            assert!((n.length() - 1.0).abs() < 1e-5);
            if k < tube.axis.len() * ring_len {
                let centre = tube.axis[k / ring_len];
                let radial = (*p - centre) / tube.round_radius().unwrap();
                assert!((radial - *n).length() < 1e-4, "vertex {k}");
            }
        }
        // Triangle → segment: side quads ring by ring, then the start cap, then the end cap.
        let segments = tube.axis.len() - 1;
        assert_eq!(segment_of_triangle(0, 6, segments), 0);
        assert_eq!(segment_of_triangle(12 * 5 + 3, 6, segments), 5);
        assert_eq!(segment_of_triangle(12 * segments, 6, segments), 0);
        assert_eq!(
            segment_of_triangle(12 * segments + 6, 6, segments),
            segments - 1
        );
        // uv: u steps by 1/N round each ring, seam copy at 1, v increasing along.
        assert_eq!(m.uv[6].x, 1.0);
        assert!((m.uv[1].x - 1.0 / 6.0).abs() < 1e-7);
        assert!(m.uv[ring_len].y > m.uv[0].y);
    }
}
