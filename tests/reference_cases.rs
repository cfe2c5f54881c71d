//! The exact references and the obvhs backends on cases with known answers: straight cylinder
//! chords `2 √(r² − d²)`, grazing rays, rays from inside, along the axis, through joints,
//! unnormalised directions, the ray's own yarn, and hexagonal tubes against the polygon's
//! chord computed independently (Cyrus–Beck clipping in the cross-section).

use glam::{DVec2, Vec3};
use weavelight::geometry::{YarnTube, tube};
use weavelight::rays::{Ray, RayBackend, select};

/// Exact f64 results cast to f32, and f32 inputs of size ≤ 4 mm: a few f32 ulps.
const EXACT_MM: f64 = 2e-6;

const ROUND: &[&str] = &["analytic", "obvhs-segments"];
const MESH: &[&str] = &["analytic-mesh", "obvhs-mesh"];

fn straight(radius: f32) -> YarnTube {
    // Two segments, so the joint at x = 1 is exercised too.
    YarnTube::round(vec![Vec3::ZERO, Vec3::X, Vec3::new(2.0, 0.0, 0.0)], radius)
}

fn each(tubes: &[YarnTube], names: &[&str]) -> Vec<Box<dyn RayBackend>> {
    select::backends(tubes, names).expect("valid tubes")
}

fn close(got: f32, want: f64, tol: f64, what: &str) {
    assert!(
        (f64::from(got) - want).abs() <= tol,
        "{what}: got {got}, want {want} (tol {tol})"
    );
}

#[test]
fn perpendicular_chords_are_two_root_r2_minus_d2() {
    let r = 0.5f32;
    for b in each(&[straight(r)], ROUND) {
        for k in 0..50 {
            // Offsets across the whole radius, both sides, in two directions across the axis.
            let d = r * (k as f32 / 25.0 - 1.0) * 0.999;
            for (origin, dir, distance) in [
                (Vec3::new(0.37, d, -2.0), Vec3::Z, 2.0),
                (Vec3::new(1.61, -3.0, d), Vec3::Y, 3.0),
            ] {
                let ray = Ray::infinite(origin, dir).unwrap();
                let (rr, dd) = (f64::from(r), f64::from(d));
                let want = 2.0 * (rr * rr - dd * dd).sqrt();
                close(b.attenuation_length(&ray, None), want, EXACT_MM, b.name());
                let hit = b.closest_hit(&ray).expect("hits");
                close(
                    hit.t,
                    distance - (rr * rr - dd * dd).sqrt(),
                    EXACT_MM,
                    b.name(),
                );
                assert!(hit.is_entry(&ray), "{}: first hit enters", b.name());
                let radial = (hit.point - Vec3::new(hit.point.x, 0.0, 0.0)).normalize();
                assert!(hit.normal.dot(radial) > 0.9999, "{}: wall normal", b.name());
                assert!(b.occluded(&ray));
            }
        }
    }
}

#[test]
fn grazing_rays_just_inside_and_just_outside() {
    let r = 0.5f32;
    for b in each(&[straight(r)], ROUND) {
        let inside = r * (1.0 - 1e-6);
        let outside = r * (1.0 + 1e-6);
        let ray = Ray::infinite(Vec3::new(0.5, inside, -1.0), Vec3::Z).unwrap();
        // The expected chord from the f32 offset actually used: √ amplifies its rounding.
        let (rr, dd) = (f64::from(r), f64::from(inside));
        let want = 2.0 * (rr * rr - dd * dd).sqrt(); // ≈ 1.4e-3 mm
        close(b.attenuation_length(&ray, None), want, 1e-7, b.name());
        assert!(b.closest_hit(&ray).is_some(), "{}: grazing hit", b.name());
        let ray = Ray::infinite(Vec3::new(0.5, outside, -1.0), Vec3::Z).unwrap();
        assert_eq!(b.attenuation_length(&ray, None), 0.0, "{}", b.name());
        assert!(b.closest_hit(&ray).is_none(), "{}: grazing miss", b.name());
        assert!(!b.occluded(&ray), "{}", b.name());
    }
}

#[test]
fn rays_starting_inside_count_from_their_origin_and_hit_the_exit() {
    let r = 0.25f32;
    for b in each(&[straight(r)], ROUND) {
        let ray = Ray::infinite(Vec3::new(0.7, 0.1, 0.0), Vec3::Z).unwrap();
        let exit = (0.25f64 * 0.25 - 0.1f64.powi(2)).sqrt();
        close(b.attenuation_length(&ray, None), exit, EXACT_MM, b.name());
        let hit = b.closest_hit(&ray).expect("the exit");
        close(hit.t, exit, EXACT_MM, b.name());
        assert!(!hit.is_entry(&ray), "{}: an exit", b.name());
        // A ray that starts and ends inside meets no surface, but has length.
        let short = Ray::new(Vec3::new(0.7, 0.0, -0.1), Vec3::Z, 0.0, 0.2).unwrap();
        assert!(!b.occluded(&short) && b.closest_hit(&short).is_none());
        close(b.attenuation_length(&short, None), 0.2, EXACT_MM, b.name());
    }
}

#[test]
fn rays_along_the_axis_cross_both_caps() {
    for b in each(&[straight(0.3)], ROUND) {
        // On the axis and off it, from outside through both caps and the joint between.
        for off in [0.0f32, 0.29] {
            let ray = Ray::infinite(Vec3::new(-1.0, off, 0.0), Vec3::X).unwrap();
            close(b.attenuation_length(&ray, None), 2.0, EXACT_MM, b.name());
            let hit = b.closest_hit(&ray).expect("the start cap");
            close(hit.t, 1.0, EXACT_MM, b.name());
            assert_eq!(hit.normal, -Vec3::X, "{}: cap normal", b.name());
            // From inside, backwards: exits through the start cap.
            let back = Ray::infinite(Vec3::new(1.5, off, 0.0), -Vec3::X).unwrap();
            close(b.attenuation_length(&back, None), 1.5, EXACT_MM, b.name());
            let hit = b.closest_hit(&back).expect("the start cap from inside");
            close(hit.t, 1.5, EXACT_MM, b.name());
            assert_eq!(hit.normal, -Vec3::X, "{}: cap normal", b.name());
        }
    }
}

#[test]
fn mesh_rays_along_the_axis_cross_both_caps_once() {
    // Through the caps' centre vertex (six triangles meet there: duplicates) and off it.
    for b in each(&[straight(0.3)], MESH) {
        for off in [0.0f32, 0.2] {
            let ray = Ray::infinite(Vec3::new(-1.0, off, 0.0), Vec3::X).unwrap();
            close(b.attenuation_length(&ray, None), 2.0, EXACT_MM, b.name());
            let hit = b.closest_hit(&ray).expect("the start cap");
            close(hit.t, 1.0, EXACT_MM, b.name());
            assert!(
                (hit.normal + Vec3::X).length() < 1e-6,
                "{}: cap normal",
                b.name()
            );
            let back = Ray::infinite(Vec3::new(1.5, off, 0.0), -Vec3::X).unwrap();
            close(b.attenuation_length(&back, None), 1.5, EXACT_MM, b.name());
        }
    }
}

#[test]
fn rays_through_a_joint_count_it_once() {
    // A bend of 2α = 0.2 rad at the joint (1, 0, 0), in the xy plane.
    let alpha = 0.1f64;
    let r = 0.2f32;
    let bent = YarnTube::round(
        vec![
            Vec3::ZERO,
            Vec3::X,
            Vec3::new(
                1.0 + (2.0 * alpha).cos() as f32,
                (2.0 * alpha).sin() as f32,
                0.0,
            ),
        ],
        r,
    );
    for b in each(&[straight(r)], ROUND) {
        // In the joint's plane, perpendicular to the axis: one chord, not two.
        let ray = Ray::infinite(Vec3::new(1.0, 0.05, -1.0), Vec3::Z).unwrap();
        let want = 2.0 * (0.2f64 * 0.2 - 0.05f64.powi(2)).sqrt();
        close(b.attenuation_length(&ray, None), want, EXACT_MM, b.name());
    }
    for b in each(&[bent], ROUND) {
        // Through the joint point along z: the mitre ellipse's short axis, 2r.
        let ray = Ray::infinite(Vec3::new(1.0, 0.0, -1.0), Vec3::Z).unwrap();
        close(b.attenuation_length(&ray, None), 0.4, 1e-6, b.name());
        // Through the joint point along the mitre plane's in-plane direction: its long
        // axis, 2r / cos α.
        let across = Vec3::new(-(alpha.sin() as f32), alpha.cos() as f32, 0.0);
        let ray = Ray::infinite(Vec3::X - across, across).unwrap();
        close(
            b.attenuation_length(&ray, None),
            0.4 / alpha.cos(),
            1e-6,
            b.name(),
        );
        // No surface at the joint: the closest hit of a ray along the first segment's axis
        // from inside is the second segment's wall, beyond the joint.
        let along = Ray::infinite(Vec3::new(0.5, 0.0, 0.0), Vec3::X).unwrap();
        let hit = b.closest_hit(&along).expect("exit through the bent wall");
        assert!(
            hit.t > 0.5 && !hit.is_entry(&along),
            "{}: {hit:?}",
            b.name()
        );
    }
}

#[test]
fn unnormalised_directions_give_the_same_answers() {
    for b in each(
        &[straight(0.4)],
        ROUND
            .iter()
            .chain(MESH)
            .copied()
            .collect::<Vec<_>>()
            .as_slice(),
    ) {
        let dir = Vec3::new(0.3, 0.2, 1.0);
        let unit = Ray::infinite(Vec3::new(0.4, -0.1, -2.0), dir.normalize()).unwrap();
        let long = Ray::infinite(Vec3::new(0.4, -0.1, -2.0), 37.0 * dir).unwrap();
        let short = Ray::infinite(Vec3::new(0.4, -0.1, -2.0), 1e-3 * dir).unwrap();
        let l = unit;
        for r in [long, short] {
            assert!(
                (b.attenuation_length(&r, None) - b.attenuation_length(&l, None)).abs() < 1e-6,
                "{}",
                b.name()
            );
            assert!(
                (b.closest_hit(&r).unwrap().t - b.closest_hit(&l).unwrap().t).abs() < 1e-6,
                "{}",
                b.name()
            );
        }
    }
}

#[test]
fn the_rays_own_yarn_is_skipped() {
    // Yarn 0 along x at y = 0, yarn 1 along x at y = 1.
    let r = 0.2f32;
    let mut other = straight(r);
    other.axis = other
        .axis
        .iter()
        .map(|p| Vec3::new(p.x, 1.0, p.z))
        .collect();
    let tubes = [straight(r), other];
    for b in each(
        &tubes,
        ROUND
            .iter()
            .chain(MESH)
            .copied()
            .collect::<Vec<_>>()
            .as_slice(),
    ) {
        // From yarn 0's axis across both yarns: r in its own, 2r (round) in the other.
        let ray = Ray::infinite(Vec3::new(0.5, 0.0, 0.0), Vec3::Y).unwrap();
        let own = b.attenuation_length(&ray, None) - b.attenuation_length(&ray, Some(0));
        let other = b.attenuation_length(&ray, Some(0));
        if b.name().contains("mesh") {
            // Hexagon: the apothem-to-vertex range, whatever the polygon's rotation.
            let apothem = 0.2 * (std::f32::consts::PI / 6.0).cos();
            assert!(
                own >= apothem - 1e-6 && own <= 0.2 + 1e-6,
                "{}: {own}",
                b.name()
            );
            assert!(
                other >= 2.0 * apothem - 1e-6 && other <= 0.4 + 1e-6,
                "{}",
                b.name()
            );
        } else {
            close(own, 0.2, EXACT_MM, b.name());
            close(other, 0.4, EXACT_MM, b.name());
        }
        close(
            b.attenuation_length(&ray, Some(1)),
            f64::from(own),
            1e-6,
            b.name(),
        );
        assert_eq!(
            b.closest_hit(&ray).unwrap().yarn,
            0,
            "{}: leaves its own yarn",
            b.name()
        );
    }
}

/// The chord of a line across a straight N-gon tube, in the cross-section plane x = const,
/// by Cyrus–Beck clipping against the polygon's edges: independent of any triangle code.
fn polygon_chord(polygon: &[DVec2], origin: DVec2, dir: DVec2) -> f64 {
    let (mut lo, mut hi) = (f64::NEG_INFINITY, f64::INFINITY);
    let n = polygon.len();
    // Counter-clockwise or not, the centroid is inside: orient each edge's normal outward.
    let centre = polygon.iter().copied().sum::<DVec2>() / n as f64;
    for k in 0..n {
        let (a, b) = (polygon[k], polygon[(k + 1) % n]);
        let e = b - a;
        let mut normal = DVec2::new(e.y, -e.x);
        if normal.dot(centre - a) > 0.0 {
            normal = -normal;
        }
        let (f0, f1) = (normal.dot(origin - a), normal.dot(dir));
        if f1 == 0.0 {
            if f0 > 0.0 {
                return 0.0;
            }
        } else if f1 < 0.0 {
            lo = lo.max(-f0 / f1);
        } else {
            hi = hi.min(-f0 / f1);
        }
    }
    (hi - lo).max(0.0) * dir.length()
}

#[test]
fn hexagonal_tubes_have_the_polygons_chord() {
    let tube = straight(0.5);
    let ring: Vec<DVec2> = tube::mesh(&tube, 6).positions[..6]
        .iter()
        .map(|p| DVec2::new(f64::from(p.y), f64::from(p.z)))
        .collect();
    let backends = each(std::slice::from_ref(&tube), MESH);
    let round = each(std::slice::from_ref(&tube), &["analytic"]);
    let (mut worst_polygon, mut worst_cylinder) = (0.0f64, 0.0f64);
    for k in 0..400 {
        let phi = k as f64 * 2.399_963; // golden angle: directions spread evenly
        let dir2 = DVec2::new(phi.cos(), phi.sin());
        // Offsets stop short of ±r: a ray exactly tangent to a polygon vertex (the hexagon has
        // vertices at ±z) touches it with a zero-length chord, and whether that counts as a
        // hit is not what this test is about (grazing rays have their own test).
        let offset = 0.499 * ((k % 37) as f64 / 18.0 - 1.0);
        let origin2 = -2.0 * dir2 + offset * DVec2::new(-dir2.y, dir2.x);
        let origin = Vec3::new(0.3 + 0.004 * k as f32, origin2.x as f32, origin2.y as f32);
        let dir = Vec3::new(0.0, dir2.x as f32, dir2.y as f32);
        let ray = Ray::infinite(origin, dir).unwrap();
        let o2 = DVec2::new(f64::from(origin.y), f64::from(origin.z));
        let d2 = DVec2::new(f64::from(ray.dir().y), f64::from(ray.dir().z));
        let want = polygon_chord(&ring, o2, d2);
        for b in &backends {
            let got = f64::from(b.attenuation_length(&ray, None));
            worst_polygon = worst_polygon.max((got - want).abs());
            assert_eq!(
                b.closest_hit(&ray).is_some(),
                want > 0.0,
                "{} ray {k}",
                b.name()
            );
        }
        let cylinder = f64::from(round[0].attenuation_length(&ray, None));
        worst_cylinder = worst_cylinder.max((cylinder - want).abs());
    }
    assert!(
        worst_polygon < 1e-5,
        "mesh vs polygon chord: {worst_polygon}"
    );
    // The cylinder error of a hexagon: up to 2 r sin(π/6) = r across the axis, and seen.
    assert!(
        worst_cylinder <= 0.5 + 1e-6 && worst_cylinder > 0.05,
        "{worst_cylinder}"
    );
}

#[test]
fn impossible_tubes_are_refused_with_a_reason() {
    let bad = YarnTube::round(vec![Vec3::ZERO, Vec3::ZERO], 0.1);
    let err = select::backends(&[bad], &["obvhs-segments"])
        .err()
        .expect("refused");
    assert!(err.to_string().contains("coincide"), "{err}");
    let err = select::backends(&[straight(f32::NAN)], &["analytic"])
        .err()
        .expect("refused");
    assert!(err.to_string().contains("radius"), "{err}");
    let err = select::backends(&[straight(0.1)], &["no-such"])
        .err()
        .expect("refused");
    assert!(err.to_string().contains("known: analytic"), "{err}");
}
