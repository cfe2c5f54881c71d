//! The Embree backends on the built-in woven patch (40 interlaced yarns), against an exact f64
//! reference: `embree-linear`'s tube is exactly the union of capsules (sphere swept along each
//! axis segment), whose length inside is computed exactly by `analytic-capsules`.
//! Also checks the three queries agree with each other.

use glam::Vec3;
use weavelight::geometry::YarnTube;
use weavelight::geometry::patch::{PatchSpec, plain_weave};
use weavelight::rays::analytic::AnalyticCapsules;
use weavelight::rays::embree::{EmbreeBackend, EmbreeError, TubeShape};
use weavelight::rays::solid::SegmentCylinder;
use weavelight::rays::{Ray, RayBackend};

const ALL_SHAPES: [TubeShape; 4] = TubeShape::ALL;

/// Deterministic rays from above the patch, tilted up to ~50° from the zenith.
fn sun_rays(n: usize) -> Vec<Ray> {
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n)
        .map(|_| {
            let o = Vec3::new(2.0 + 16.0 * next(), 2.0 + 16.0 * next(), 3.0);
            let d = Vec3::new(next() - 0.5, next() - 0.5, -1.0);
            Ray::infinite(o, d).unwrap()
        })
        .collect()
}

/// Length of `ray` inside the tubes as Embree's round linear curves build them (the union of
/// capsules), exactly: the `analytic-capsules` reference.
fn capsule_reference(capsules: &AnalyticCapsules, ray: &Ray) -> f64 {
    f64::from(capsules.attenuation_length(ray, None))
}

#[test]
fn linear_matches_the_exact_capsule_union_on_the_woven_patch() {
    let tubes = plain_weave(&PatchSpec::default());
    let capsules = AnalyticCapsules::new(&tubes).unwrap();
    let b = EmbreeBackend::new(&tubes, TubeShape::Linear).unwrap();
    let rays = sun_rays(3000);
    let (mut sum, mut worst, mut hits) = (0.0f64, 0.0f64, 0);
    for r in &rays {
        let exact = capsule_reference(&capsules, r);
        let err = (f64::from(b.attenuation_length(r, None)) - exact).abs();
        sum += err;
        worst = worst.max(err);
        hits += usize::from(exact > 0.0);
    }
    let stats = b.pairing_stats();
    eprintln!(
        "embree-linear vs capsules: {hits}/{} rays hit, mean error {:e} mm, worst {worst:e} mm, {stats:?}",
        rays.len(),
        sum / rays.len() as f64
    );
    assert!(hits > 1500);
    assert!(
        sum / (rays.len() as f64) < 1e-5,
        "mean {}",
        sum / rays.len() as f64
    );
    assert!(worst < 1e-3, "worst {worst}");
    assert_eq!(stats.unresolved, 0);
}

#[test]
fn curve_mesh_and_segments_agree_with_the_capsules_to_their_shape_difference() {
    let tubes = plain_weave(&PatchSpec::default());
    let rays = sun_rays(1000);
    let capsules = AnalyticCapsules::new(&tubes).unwrap();
    let exact: Vec<f64> = rays
        .iter()
        .map(|r| capsule_reference(&capsules, r))
        .collect();
    let mean_exact = exact.iter().sum::<f64>() / exact.len() as f64;
    // Catmull-Rom through the samples bulges ≤ 1e-3 mm off the polyline; the inscribed hexagon
    // has 0.827 of the circle's area, and a mean chord over spread rays is area / width.
    for (shape, lo, hi) in [
        (TubeShape::Curve, 0.995, 1.005),
        (TubeShape::Mesh { sides: 6 }, 0.78, 0.87),
        // Mitred joints differ from capsules' round ones only on the outside of bends.
        (TubeShape::Segments, 0.999, 1.001),
    ] {
        let b = EmbreeBackend::new(&tubes, shape).unwrap();
        let mean = rays
            .iter()
            .map(|r| f64::from(b.attenuation_length(r, None)))
            .sum::<f64>()
            / rays.len() as f64;
        let ratio = mean / mean_exact;
        eprintln!(
            "{}: mean length ratio to capsules {ratio}, {:?}",
            b.name(),
            b.pairing_stats()
        );
        assert!((lo..hi).contains(&ratio), "{}: {ratio}", b.name());
        assert_eq!(b.pairing_stats().unresolved, 0);
    }
}

#[test]
fn queries_agree_with_each_other() {
    let tubes = plain_weave(&PatchSpec::default());
    let rays = sun_rays(2000);
    for shape in ALL_SHAPES {
        let b = EmbreeBackend::new(&tubes, shape).unwrap();
        let mut packet = vec![false; rays.len()];
        b.occluded_many(&rays, &mut packet);
        for (r, &in_packet) in rays.iter().zip(&packet) {
            let hit = b.closest_hit(r);
            assert_eq!(b.occluded(r), hit.is_some(), "{}", b.name());
            assert_eq!(in_packet, hit.is_some(), "{}: packet", b.name());
            let len = b.attenuation_length(r, None);
            assert_eq!(len > 0.0, hit.is_some(), "{}", b.name());
            if let Some(h) = hit {
                assert!(
                    h.is_entry(r),
                    "{}: nearest hit from outside is an entry",
                    b.name()
                );
                assert!((h.normal.length() - 1.0).abs() < 1e-5);
                assert!((h.yarn as usize) < tubes.len());
                // The rest of the ray from the hit skipping that yarn sees less material.
                let rest = Ray::infinite(h.point, r.dir()).unwrap();
                assert!(b.attenuation_length(&rest, Some(h.yarn)) <= len + 1e-5);
            }
        }
    }
}

#[test]
fn backend_names_round_trip() {
    let tubes = plain_weave(&PatchSpec::default());
    for name in [
        "embree-curve",
        "embree-linear",
        "embree-mesh",
        "embree-segments",
    ] {
        let shape = TubeShape::from_backend_name(name).unwrap();
        assert_eq!(EmbreeBackend::new(&tubes, shape).unwrap().name(), name);
    }
    assert_eq!(TubeShape::from_backend_name("embree"), None);
}

#[test]
fn bad_tubes_are_refused_with_the_reason() {
    let good = YarnTube::round(vec![Vec3::ZERO, Vec3::X], 0.1);
    let cases = [
        (YarnTube::round(good.axis.to_vec(), -0.1), "radius"),
        (YarnTube::round(good.axis.to_vec(), f32::NAN), "radius"),
        (
            YarnTube {
                axis: vec![Vec3::ZERO].into(),
                ..good.clone()
            },
            "axis samples",
        ),
        (
            YarnTube {
                axis: vec![Vec3::ZERO, Vec3::ZERO].into(),
                ..good.clone()
            },
            "coincide",
        ),
        (
            YarnTube {
                axis: vec![Vec3::ZERO, Vec3::new(f32::INFINITY, 0.0, 0.0)].into(),
                ..good.clone()
            },
            "not finite",
        ),
    ];
    for (tube, why) in cases {
        for shape in ALL_SHAPES {
            match EmbreeBackend::new(&[good.clone(), tube.clone()], shape) {
                Err(e @ EmbreeError::BadTube { yarn: 1, .. }) => {
                    assert!(e.to_string().contains(why), "{e}")
                }
                Err(e) => panic!("{e}"),
                Ok(_) => panic!("{tube:?} accepted"),
            }
        }
    }
    // A bend tighter than the radius cannot be a round cubic curve.
    let kink = YarnTube::round(
        vec![
            Vec3::ZERO,
            Vec3::new(0.1, 0.0, 0.0),
            Vec3::new(0.1, 0.1, 0.0),
        ],
        0.2,
    );
    let e = EmbreeBackend::new(std::slice::from_ref(&kink), TubeShape::Curve)
        .err()
        .unwrap();
    assert!(e.to_string().contains("curvature radius"), "{e}");
    assert!(EmbreeBackend::new(&[kink], TubeShape::Linear).is_ok());
    // A 174° turn: the mitre plane reaches r tan 87° = 1.9 mm back along a 1 mm segment.
    let hairpin = YarnTube::round(vec![Vec3::ZERO, Vec3::X, Vec3::new(0.0, 0.1, 0.0)], 0.1);
    let e = EmbreeBackend::new(&[hairpin], TubeShape::Segments)
        .err()
        .unwrap();
    assert!(e.to_string().contains("bends too sharply"), "{e}");
    assert!(EmbreeBackend::new(&[], TubeShape::Linear).is_err());
    let e = EmbreeBackend::new(&[good], TubeShape::Mesh { sides: 2 })
        .err()
        .unwrap();
    assert!(e.to_string().contains("sides"), "{e}");
}

/// Rays aimed exactly at points of the joint circles (surface points at axis samples) of a
/// few yarns, from several directions.
fn joint_rays(tubes: &[YarnTube]) -> Vec<Ray> {
    let mut rays = Vec::new();
    for y in [0usize, 3, 25] {
        let a = &tubes[y].axis;
        for k in 1..a.len() - 1 {
            let t = (a[k + 1] - a[k - 1]).normalize();
            let side = t.cross(Vec3::Z).normalize();
            let up = side.cross(t);
            for (i, angle) in [0.3f32, 1.0, 1.5, 2.2].into_iter().enumerate() {
                let n = up * angle.cos() + side * angle.sin();
                let d = -(n + t * 0.3 * i as f32).normalize();
                rays.push(
                    Ray::infinite(a[k] + tubes[y].round_radius().unwrap() * n - 3.0 * d, d)
                        .unwrap(),
                );
            }
        }
    }
    rays
}

#[test]
fn rays_aimed_at_joints_are_recovered() {
    let tubes = plain_weave(&PatchSpec::default());
    let rays = joint_rays(&tubes);
    let capsules = AnalyticCapsules::new(&tubes).unwrap();
    let b = EmbreeBackend::new(&tubes, TubeShape::Linear).unwrap();
    let mut worst = 0.0f64;
    for r in &rays {
        let exact = capsule_reference(&capsules, r);
        // Relative: many of these rays run nearly horizontally through up to 20 yarns.
        let err = (f64::from(b.attenuation_length(r, None)) - exact).abs() / exact.max(0.1);
        worst = worst.max(err);
    }
    let stats = b.pairing_stats();
    eprintln!("joint rays, embree-linear: worst relative error {worst:e}, {stats:?}");
    // Seen on 3.13.5 under AVX-512: on ~5 % of these rays Embree misses a crossing of the
    // aimed-at yarn (a few show as two entries or exits in a row, most as a missed entry that
    // would pass for "the ray starts inside": 3 mm errors before the containment check). Each
    // such yarn is recomputed exactly from its own solid, the union of capsules; how many
    // depends on Embree's kernels (printed above), the result must not.
    assert_eq!(stats.recast + stats.unresolved, 0, "{stats:?}");
    assert!(worst < 1e-3, "worst {worst}");
    // Flat-ended shapes against the flat-ended mitred tube, summed on the CPU in f64: exactly
    // `embree-segments`' shape, and `embree-curve`'s to within the Catmull-Rom bulge.
    let pieces: Vec<SegmentCylinder> = tubes
        .iter()
        .enumerate()
        .flat_map(|(y, t)| SegmentCylinder::pieces(t, y).unwrap())
        .collect();
    let s = EmbreeBackend::new(&tubes, TubeShape::Segments).unwrap();
    let c = EmbreeBackend::new(&tubes, TubeShape::Curve).unwrap();
    let (mut worst_s, mut sum_c, mut curve_missed) = (0.0f64, 0.0f64, 0);
    for r in &rays {
        let exact: f64 = pieces
            .iter()
            .filter_map(|p| {
                let (o, d) = (r.origin().as_dvec3(), r.dir().as_dvec3());
                p.chord(o, d, f64::from(r.t_min()), f64::from(r.t_max()))
            })
            .map(|c| c.length())
            .sum();
        worst_s = worst_s.max((f64::from(s.attenuation_length(r, None)) - exact).abs());
        let curve = f64::from(c.attenuation_length(r, None));
        sum_c += (curve - exact).abs();
        // A yarn missed whole: the length falls by about a chord (≥ 0.1 mm here).
        curve_missed += usize::from(exact - curve > 0.1);
    }
    let mean_c = sum_c / rays.len() as f64;
    eprintln!(
        "joint rays: embree-segments worst {worst_s:e} mm; embree-curve mean difference {mean_c:e} mm, {curve_missed} yarns missed whole, {:?}",
        c.pairing_stats()
    );
    assert!(worst_s < 1e-5, "{worst_s}");
    // Measured (3.13.5): on rays aimed exactly at joint points the Catmull-Rom curve misses
    // *both* crossings of the aimed-at yarn 2.7 % of the time (102 of 3 828) — nothing to pair,
    // so nothing to detect. A known limitation of `embree-curve` (none of the 3 000 sun rays
    // above is affected); `embree-linear` and `embree-segments` get these rays right.
    // (Its surface is not the polyline's, so the other rays are not compared here.)
    assert!(
        curve_missed <= rays.len() / 20,
        "{curve_missed} yarns missed"
    );
    assert!(mean_c.is_finite());
    assert_eq!(c.pairing_stats().unresolved, 0);
}

/// Four of the 100 000 rays of `weavelight check` (seed 1) on which Embree 3.13.5's round linear
/// curves (AVX-512 kernels) were measured to miss crossings without a trace in the crossings: three start inside
/// a yarn and get no exit from it, one from outside gets only the exit as its nearest hit.
#[test]
fn linear_misses_measured_on_the_cross_check_rays_are_answered_exactly() {
    let tubes = plain_weave(&PatchSpec::default());
    let capsules = AnalyticCapsules::new(&tubes).unwrap();
    let b = EmbreeBackend::new(&tubes, TubeShape::Linear).unwrap();
    let rays = [
        (
            [16.33441, 26.133663, 12.96612],
            [-0.31626952, -0.5197387, -0.7936279],
        ),
        (
            [17.565914, 14.354056, 0.23040663],
            [-0.603591, -0.6396155, -0.47599363],
        ),
        (
            [14.897096, 16.366522, 0.12105873],
            [-0.40133178, -0.52513736, -0.7504423],
        ),
        (
            [9.615834, 4.0414205, 0.1400473],
            [0.46788976, 0.8530407, -0.23108603],
        ),
    ]
    .map(|(o, d)| Ray::infinite(Vec3::from(o), Vec3::from(d)).unwrap());
    for r in &rays {
        let exact = capsules.attenuation_length(r, None);
        let got = b.attenuation_length(r, None);
        assert!((got - exact).abs() < 1e-4, "{r:?}: L {got} vs {exact}");
        let (want, hit) = (capsules.closest_hit(r).unwrap(), b.closest_hit(r).unwrap());
        assert_eq!(hit.yarn, want.yarn, "{r:?}");
        assert!(
            (hit.t - want.t).abs() < 1e-4,
            "{r:?}: t {} vs {}",
            hit.t,
            want.t
        );
        assert!(b.occluded(r));
    }
    // Seen under AVX-512: these rays make their yarns suspects, answered exactly. Whether
    // Embree misses them depends on its kernels; the answers above must not.
    eprintln!("cross-check misses: {:?}", b.pairing_stats());
}
