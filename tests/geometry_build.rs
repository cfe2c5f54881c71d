//! `FabricGeometry::build` end to end: on the built-in patch and on fabrics built by hand.

use glam::DVec3;
use weavelight::geometry::patch::{PatchSpec, plain_weave_fabric};
use weavelight::geometry::spline::point_segment_distance;
use weavelight::geometry::{FabricGeometry, GeometryError, GeometryOptions};
use weavelight::weave::{Fabric, Material, YarnPath, YarnSet};

fn material() -> Material {
    Material {
        name: "test".into(),
        tau_per_mm: 5.0,
        albedo: [0.9; 3],
        kd: [0.3; 3],
        ks: 0.04,
        phong_exponent: 20.0,
        hg_g: 0.0,
        ior: None,
    }
}

fn yarn(set: YarnSet, index: usize, radius: f64, points: Vec<DVec3>, periodic: bool) -> YarnPath {
    YarnPath {
        set,
        index,
        section: weavelight::weave::Section::circle(radius),
        material: 0,
        control_points: points,
        periodic,
    }
}

fn fabric(yarns: Vec<YarnPath>) -> Fabric {
    Fabric {
        name: "hand-made".into(),
        materials: vec![material()],
        yarns,
        repeat: None,
    }
}

#[test]
fn patch_geometry_follows_the_sine_and_meshes_watertight() {
    let spec = PatchSpec::default();
    let g = FabricGeometry::build(&plain_weave_fabric(&spec), &GeometryOptions::default()).unwrap();
    assert_eq!(g.tubes().len(), 40);
    let r = spec.radius as f64;
    for (k, y) in g.yarns().iter().enumerate() {
        // The spline through crossings and mid-points follows the sine within 3 % of r
        // (measured 2 %: a cubic's interpolation error with two points per pitch, bounded by
        // (5/384) h⁴ max|z''''| = 8 % of r).
        let s = y.spline();
        let along = |p: DVec3| if k < 20 { p.x } else { p.y };
        let sign = if (k < 20 && k % 2 == 0) || (k >= 20 && (k - 20) % 2 == 1) {
            1.0
        } else {
            -1.0
        };
        for j in 0..=2000 {
            let p = s.position(s.parameter_end() * j as f64 / 2000.0);
            let z = sign * r * (std::f64::consts::PI * (along(p) - 0.5)).cos();
            assert!(
                (p.z - z).abs() < 0.03 * r,
                "yarn {k}: z {} vs sine {z}",
                p.z
            );
        }
        let m = g.mesh(k);
        assert_eq!(m.open_edges(), 0, "yarn {k}");
        assert!(m.signed_volume() > 0.0);
        // The f32 tube is the sampled axis.
        assert_eq!(g.tubes()[k].axis.len(), y.surface().samples().len());
    }
    // Touching crossings are not interpenetrations.
    assert_eq!(g.interpenetrations(), vec![]);
}

#[test]
fn sampled_axis_is_within_the_chord_tolerance_of_the_spline() {
    let options = GeometryOptions::default();
    let g = FabricGeometry::build(&plain_weave_fabric(&PatchSpec::default()), &options).unwrap();
    for y in g.yarns().iter().take(3) {
        let samples = y.surface().samples();
        let mut worst: f64 = 0.0;
        for w in samples.windows(2) {
            assert!(w[0].position.distance(w[1].position) <= options.max_segment_mm + 1e-12);
            for j in 1..32 {
                let t = w[0].t + (w[1].t - w[0].t) * j as f64 / 32.0;
                let d =
                    point_segment_distance(y.spline().position(t), w[0].position, w[1].position);
                worst = worst.max(d);
            }
        }
        assert!(worst < options.chord_tolerance_mm, "chord error {worst}");
    }
}

#[test]
fn hit_points_on_the_mesh_map_to_uv_near_the_vertex_uv() {
    let g = FabricGeometry::build(
        &plain_weave_fabric(&PatchSpec::default()),
        &GeometryOptions::default(),
    )
    .unwrap();
    let (yarn, sides) = (7, g.options().sides);
    let m = g.mesh(yarn);
    let surface = g.yarns()[yarn].surface();
    let rings = surface.samples().len();
    // Triangle centroids (points on the flat faces, inside the round tube) map to the
    // segment the triangle spans, through the public hint helper.
    for (tri, t) in m.triangles.iter().enumerate().step_by(7) {
        let c = t
            .iter()
            .map(|&i| m.positions[i as usize].as_dvec3())
            .sum::<glam::DVec3>()
            / 3.0;
        let hint = weavelight::geometry::tube::segment_of_triangle(tri, sides, rings - 1);
        let q = g.uv_of(yarn, c.as_vec3(), Some(hint));
        let mean_v = t.iter().map(|&i| m.uv[i as usize].y as f64).sum::<f64>() / 3.0;
        assert!(
            (q.v - mean_v).abs() < 0.1,
            "triangle {tri}: v {} vs {mean_v}",
            q.v
        );
        assert!(q.distance_from_axis <= surface.profile().round_radius().unwrap() + 1e-6);
        assert!(q.distance_from_axis > 0.4 * surface.profile().round_radius().unwrap());
        let back = g.point_at(yarn, q.u, q.v);
        assert!(
            (back.distance(c) - (surface.profile().round_radius().unwrap() - q.distance_from_axis))
                .abs()
                < 1e-5
        );
    }
    for ring in (0..rings).step_by(13) {
        for s in 0..sides {
            let k = ring * (sides + 1) + s;
            let q = surface.uv_of(m.positions[k].as_dvec3(), Some(ring.min(rings - 2)));
            let du = (q.u - m.uv[k].x as f64).abs();
            let du = du.min(1.0 - du);
            assert!(
                du < 1e-5,
                "ring {ring} side {s}: u {} vs {}",
                q.u,
                m.uv[k].x
            );
            assert!(
                (q.v - m.uv[k].y as f64).abs() < 1e-4,
                "v {} vs {}",
                q.v,
                m.uv[k].y
            );
            assert!(
                (q.distance_from_axis - surface.profile().round_radius().unwrap()).abs() < 1e-5
            );
        }
    }
}

#[test]
fn yarns_crossing_too_low_are_reported_with_ids_and_position() {
    // A straight warp along x at z = 0 and three weft yarns along y crossing it at x = 1, 2, 3:
    // the first clears it (axes 0.4 apart for r = 0.2 + 0.2), the second sinks 0.1 into it,
    // the third lies right through it.
    let r = 0.2;
    let warp = yarn(
        YarnSet::Warp,
        0,
        r,
        (0..=8)
            .map(|k| DVec3::new(0.5 * k as f64, 0.0, 0.0))
            .collect(),
        false,
    );
    let weft = |i: usize, x: f64, z: f64| {
        yarn(
            YarnSet::Weft,
            i,
            r,
            (0..=4)
                .map(|k| DVec3::new(x, -1.0 + 0.5 * k as f64, z))
                .collect(),
            false,
        )
    };
    let f = fabric(vec![
        warp,
        weft(0, 1.0, 0.4),
        weft(1, 2.0, 0.3),
        weft(2, 3.0, 0.0),
    ]);
    let g = FabricGeometry::build(&f, &GeometryOptions::default()).unwrap();
    let found = g.interpenetrations();
    assert_eq!(found.len(), 2, "{found:?}");
    let (a, b) = (&found[0], &found[1]);
    assert_eq!((a.yarn_a, a.yarn_b), (0, 2));
    assert!((a.depth_mm - 0.1).abs() < 1e-9, "depth {}", a.depth_mm);
    assert!(DVec3::from(a.position_mm).distance(DVec3::new(2.0, 0.0, 0.15)) < 1e-6);
    assert!((a.v_a_mm - 2.0).abs() < 1e-6 && (a.v_b_mm - 1.0).abs() < 1e-6);
    assert_eq!((b.yarn_a, b.yarn_b), (0, 3));
    assert!((b.depth_mm - 0.4).abs() < 1e-9);
    // Two parallel yarns overlapping along their whole length are one region, not hundreds.
    let p = |y: f64| {
        yarn(
            YarnSet::Warp,
            0,
            r,
            (0..=20)
                .map(|k| DVec3::new(0.25 * k as f64, y, 0.0))
                .collect(),
            false,
        )
    };
    let g =
        FabricGeometry::build(&fabric(vec![p(0.0), p(0.3)]), &GeometryOptions::default()).unwrap();
    let found = g.interpenetrations();
    assert_eq!(found.len(), 1, "{found:?}");
    assert!((found[0].depth_mm - 0.1).abs() < 1e-9);
}

#[test]
fn bad_yarns_and_options_are_refused_with_the_reason() {
    let ok = || yarn(YarnSet::Warp, 3, 0.2, vec![DVec3::ZERO, DVec3::X], false);
    let mut bad = ok();
    bad.section = weavelight::weave::Section::circle(-0.1);
    let err =
        FabricGeometry::build(&fabric(vec![ok(), bad]), &GeometryOptions::default()).unwrap_err();
    assert!(
        matches!(
            err,
            GeometryError::Section {
                yarn: 1,
                index: 3,
                ..
            }
        ),
        "{err}"
    );
    assert!(
        err.to_string()
            .contains("radius_mm must be a positive number, got -0.1"),
        "{err}"
    );

    let mut nan = ok();
    nan.control_points[1].y = f64::NAN;
    let err = FabricGeometry::build(&fabric(vec![nan]), &GeometryOptions::default()).unwrap_err();
    assert!(
        err.to_string().contains("control point 1 is not finite"),
        "{err}"
    );

    let mut dup = ok();
    dup.control_points = vec![DVec3::ZERO, DVec3::splat(1e-9), DVec3::ZERO];
    let err = FabricGeometry::build(&fabric(vec![dup]), &GeometryOptions::default()).unwrap_err();
    assert!(
        err.to_string()
            .contains("at least 2 distinct control points"),
        "{err}"
    );

    let err = FabricGeometry::build(&fabric(vec![]), &GeometryOptions::default()).unwrap_err();
    assert_eq!(err, GeometryError::NoYarns);

    for options in [
        GeometryOptions {
            sides: 2,
            ..Default::default()
        },
        GeometryOptions {
            chord_tolerance_mm: f64::NAN,
            ..Default::default()
        },
        GeometryOptions {
            uv_spacing_mm: 0.0,
            ..Default::default()
        },
        GeometryOptions {
            merge_distance_mm: -1.0,
            ..Default::default()
        },
        GeometryOptions {
            max_segment_mm: 1e-12,
            ..Default::default()
        },
    ] {
        let err = FabricGeometry::build(&fabric(vec![ok()]), &options).unwrap_err();
        assert!(
            err.to_string().contains("must be") || err.to_string().contains("limit"),
            "{err}"
        );
    }
}

#[test]
fn periodic_yarn_tangent_matches_across_the_repeat() {
    let f = plain_weave_fabric(&PatchSpec::default());
    assert!(f.yarns.iter().all(|y| y.periodic));
    let g = FabricGeometry::build(&f, &GeometryOptions::default()).unwrap();
    for y in g.yarns() {
        let s = y.spline();
        let (start, end) = (s.eval(0.0), s.eval(s.parameter_end()));
        assert!((start.d1 - end.d1).length() < 1e-9 && (start.d2 - end.d2).length() < 1e-9);
    }
}

#[test]
fn fabric_frames_are_orthonormal_and_never_flip() {
    let g = FabricGeometry::build(
        &plain_weave_fabric(&PatchSpec::default()),
        &GeometryOptions::default(),
    )
    .unwrap();
    let mut worst_dot: f64 = 1.0;
    for y in g.yarns() {
        let samples = y.surface().samples();
        for s in samples {
            let f = s.frame;
            assert!(
                (f.normal.length() - 1.0).abs() < 1e-12 && f.normal.dot(f.tangent).abs() < 1e-12
            );
            assert!((f.tangent - y.spline().tangent(s.t)).length() < 1e-12);
        }
        for w in samples.windows(2) {
            worst_dot = worst_dot.min(w[0].frame.normal.dot(w[1].frame.normal));
        }
        // A plain-weave yarn undulates in one plane: the RMF keeps its binormal across it.
        let b0 = samples[0].frame.binormal();
        assert!(
            samples
                .iter()
                .all(|s| s.frame.binormal().dot(b0) > 1.0 - 1e-9)
        );
    }
    assert!(
        worst_dot > 0.99,
        "neighbouring frames turn by up to acos({worst_dot})"
    );
}
