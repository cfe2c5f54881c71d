//! The cases that break naive ray/tube code, on the real Embree (3.13 or 4, whichever build.rs
//! found). Each test asserts what the backend promises — the attenuation length and the
//! de-duplicated crossings — and prints what Embree's own intersectors reported on the way
//! (repeats, misses): those depend on the kernels Embree picks for the CPU (AVX-512, AVX2,
//! SSE4.2; `WEAVELIGHT_EMBREE_CONFIG=isa=…` forces one), so they are recorded, not asserted.
//!
//! References are exact and in f64: the chord `2 sqrt(r² − d²)` of a straight cylinder for
//! the curve and linear backends, and the chord of the convex N-gon prism for the mesh.

use glam::Vec3;
use weavelight::geometry::{YarnTube, tube};
use weavelight::rays::embree::{CurveBasis, Device, EmbreeBackend, SceneBuilder, TubeShape};
use weavelight::rays::{Ray, RayBackend};

const R: f32 = 0.2;
/// Straight yarn along x from -HALF to +HALF (samples every STEP mm), axis through y = z = 0.
const HALF: f32 = 5.0;
const STEP: f32 = 0.5;

fn straight_yarn() -> YarnTube {
    let n = (2.0 * HALF / STEP) as usize;
    YarnTube::round(
        (0..=n)
            .map(|k| Vec3::new(-HALF + STEP * k as f32, 0.0, 0.0))
            .collect(),
        R,
    )
}

const SHAPES: [TubeShape; 4] = [
    TubeShape::Curve,
    TubeShape::Linear,
    TubeShape::Mesh { sides: 6 },
    TubeShape::Segments,
];

fn backend(shape: TubeShape) -> EmbreeBackend {
    EmbreeBackend::new(&[straight_yarn()], shape).expect("Embree backend")
}

/// Exact chord of the infinite cylinder of radius R around the x axis, f64.
fn cylinder_chord(o: Vec3, d: Vec3) -> f64 {
    let (o, d) = (o.as_dvec3(), d.as_dvec3().normalize());
    // |(o + t d)_yz|² = r²
    let (a, b, c) = (
        d.y * d.y + d.z * d.z,
        2.0 * (o.y * d.y + o.z * d.z),
        o.y * o.y + o.z * o.z - f64::from(R) * f64::from(R),
    );
    let disc = b * b - 4.0 * a * c;
    if a == 0.0 || disc <= 0.0 {
        return 0.0;
    }
    let (t0, t1) = (
        (-b - disc.sqrt()) / (2.0 * a),
        (-b + disc.sqrt()) / (2.0 * a),
    );
    (t1.max(0.0) - t0.max(0.0)).max(0.0)
}

/// Exact length of the ray `o + t d, t ≥ 0` inside the convex polyhedron bounded by the
/// triangles' planes (Cyrus-Beck clipping), f64.
fn convex_mesh_chord(mesh: &tube::TubeMesh, o: Vec3, d: Vec3) -> f64 {
    let (o, d) = (o.as_dvec3(), d.as_dvec3().normalize());
    let (mut t0, mut t1) = (0.0f64, f64::INFINITY);
    for tri in &mesh.triangles {
        let [a, b, c] = tri.map(|i| mesh.positions[i as usize].as_dvec3());
        let n = (b - a).cross(c - a); // outward (counter-clockwise seen from outside)
        let (num, den) = (n.dot(a - o), n.dot(d));
        if den == 0.0 {
            if num < 0.0 {
                return 0.0;
            }
        } else if den > 0.0 {
            t1 = t1.min(num / den);
        } else {
            t0 = t0.max(num / den);
        }
    }
    (t1 - t0).max(0.0)
}

fn reference(shape: TubeShape, o: Vec3, d: Vec3) -> f64 {
    match shape {
        TubeShape::Mesh { sides } => convex_mesh_chord(&tube::mesh(&straight_yarn(), sides), o, d),
        _ => cylinder_chord(o, d),
    }
}

fn ray(o: Vec3, d: Vec3) -> Ray {
    Ray::infinite(o, d).unwrap()
}

/// What Embree picked on this machine, for the printed observations.
fn embree_isa() -> String {
    let d = Device::new().unwrap();
    format!("{} {} (config {:?})", d.version(), d.isa(), d.config())
}

/// Raw crossings of a one-yarn curve scene *without* our end discs or de-duplication.
fn raw_crossings(basis: CurveBasis, tube: &YarnTube, r: &Ray) -> Vec<(f32, bool)> {
    let device = Device::new().unwrap();
    let mut b = SceneBuilder::new(&device, false).unwrap();
    let a = &tube.axis;
    let n = a.len() - 1;
    let p = |v: Vec3| [v.x, v.y, v.z, tube.round_radius().unwrap()];
    let (control, starts): (Vec<[f32; 4]>, Vec<u32>) = match basis {
        CurveBasis::CatmullRom | CurveBasis::BSpline => (
            std::iter::once(p(2.0 * a[0] - a[1]))
                .chain(a.iter().map(|&v| p(v)))
                .chain(std::iter::once(p(2.0 * a[n] - a[n - 1])))
                .collect(),
            (0..n as u32).collect(),
        ),
        CurveBasis::Linear => (a.iter().map(|&v| p(v)).collect(), (0..n as u32).collect()),
    };
    b.add_round_curves(basis, &control, &starts).unwrap();
    let scene = b.commit().unwrap();
    let mut out = Vec::new();
    scene.crossings(r, 0.0, &mut out);
    out.sort_by(|a, b| a.t.partial_cmp(&b.t).unwrap());
    out.iter().map(|c| (c.t, c.entering)).collect()
}

#[test]
fn device_reports_version_and_sets_ftz_daz() {
    let b = backend(TubeShape::Linear);
    let v = b.embree_version();
    assert!(
        v.starts_with("Embree 3.") || v.starts_with("Embree 4."),
        "{v}"
    );
    let r = ray(Vec3::new(0.0, 0.0, 5.0), Vec3::NEG_Z);
    std::thread::spawn(move || {
        assert!(b.occluded(&r));
        assert!(weavelight::rays::embree::device::ftz_daz_set());
    })
    .join()
    .unwrap();
}

#[test]
fn perpendicular_rays_on_a_straight_yarn() {
    // Exactly perpendicular to the axis, between samples, on the axis and on a sample.
    for (x, y) in [(0.13f32, 0.05f32), (0.13, 0.0), (0.5, 0.0), (0.0, 0.0)] {
        let o = Vec3::new(x, y, 5.0);
        let r = ray(o, Vec3::NEG_Z);
        for basis in [
            CurveBasis::BSpline,
            CurveBasis::CatmullRom,
            CurveBasis::Linear,
        ] {
            let raw = raw_crossings(basis, &straight_yarn(), &r);
            // Seen on Embree 3.13.5 and 4.4 (AVX-512): the entry and the exit, each once; the
            // repeats reported for sun rays over flat B-spline yarns come from grazing, below.
            eprintln!(
                "perpendicular {basis:?} at ({x}, {y}), {}: {} raw crossings",
                embree_isa(),
                raw.len()
            );
        }
        for shape in SHAPES {
            let b = backend(shape);
            let len = f64::from(b.attenuation_length(&r, None));
            let exact = reference(shape, o, Vec3::NEG_Z);
            assert!((len - exact).abs() < 2e-6, "{}: {len} vs {exact}", b.name());
            assert_eq!(b.crossings(&r).len(), 2, "{}: de-duplicated", b.name());
        }
    }
}

#[test]
fn ray_through_a_joint() {
    // x = 0.5 is an axis sample: the joint between two segments.
    let o = Vec3::new(0.5, 0.07, 5.0);
    let r = ray(o, Vec3::NEG_Z);
    for basis in [CurveBasis::Linear, CurveBasis::CatmullRom] {
        let raw = raw_crossings(basis, &straight_yarn(), &r);
        eprintln!("joint {basis:?}: raw {raw:?}");
        assert!(!raw.is_empty());
    }
    for shape in SHAPES {
        let b = backend(shape);
        let len = f64::from(b.attenuation_length(&r, None));
        let exact = reference(shape, o, Vec3::NEG_Z);
        assert!((len - exact).abs() < 2e-6, "{}: {len} vs {exact}", b.name());
    }
}

#[test]
fn grazing_rays() {
    // Distance r (1 − 1e-6) from the axis: the exact chord is 2 r sqrt(2e-6) ≈ 5.7e-4 mm.
    let probe = ray(Vec3::new(-3.0, R * (1.0 - 1e-6), 5.0), Vec3::NEG_Z);
    let raw = raw_crossings(CurveBasis::CatmullRom, &straight_yarn(), &probe);
    let spread = raw.last().zip(raw.first()).map_or(0.0, |(l, f)| l.0 - f.0);
    // Seen under AVX-512: one entry and one exit reported ~100–300 times each, scattered over
    // more than the chord itself; under AVX2 (AMD EPYC), 2 crossings in all. The backend's
    // de-duplication must give the chord either way, which is what is asserted below.
    eprintln!(
        "grazing Catmull-Rom, {}: {} raw crossings spread over {spread:e} mm",
        embree_isa(),
        raw.len()
    );
    for shape in SHAPES {
        let b = backend(shape);
        let r_eff = match shape {
            TubeShape::Mesh { .. } => R * (std::f32::consts::PI / 6.0).cos(), // hexagon apothem
            _ => R,
        };
        let mut worst = 0.0f64;
        for k in 0..50 {
            let x = -3.0 + 0.123 * k as f32;
            let o = Vec3::new(x, r_eff * (1.0 - 1e-6), 5.0);
            let len = f64::from(b.attenuation_length(&ray(o, Vec3::NEG_Z), None));
            let exact = reference(shape, o, Vec3::NEG_Z);
            worst = worst.max((len - exact).abs());
        }
        eprintln!("grazing {}: worst error {worst:e} mm", b.name());
        // At this distance the chord changes by 1400 mm per mm of d, and f32 arithmetic on
        // points 5 mm from the origin (ulp 4.8e-7 mm) blurs d by ~1e-7 mm: 1.5e-4 mm is the
        // precision f32 allows. (Pairing the scattered repeats naively gave 5e-3 mm.)
        assert!(worst < 1.5e-4, "{}: {worst}", b.name());
    }
}

#[test]
fn rays_starting_inside() {
    for shape in SHAPES {
        let b = backend(shape);
        for (o, d) in [
            (Vec3::new(0.25, 0.05, 0.0), Vec3::Z),
            (Vec3::new(-1.3, 0.0, 0.1), Vec3::new(0.0, 1.0, -1.0)),
            (Vec3::new(2.2, -0.03, 0.02), Vec3::new(0.3, 0.5, 0.8)),
        ] {
            let len = f64::from(b.attenuation_length(&ray(o, d), None));
            let exact = reference(shape, o, d);
            assert!((len - exact).abs() < 2e-6, "{}: {len} vs {exact}", b.name());
        }
    }
}

#[test]
fn rays_along_the_axis() {
    let o = Vec3::new(-10.0, 0.05, 0.03);
    let length = 2.0 * f64::from(HALF);
    for shape in [
        TubeShape::Curve,
        TubeShape::Mesh { sides: 6 },
        TubeShape::Segments,
    ] {
        let b = backend(shape);
        let len = f64::from(b.attenuation_length(&ray(o, Vec3::X), None));
        assert!(
            (len - length).abs() < 1e-5,
            "{}: {len} vs {length}",
            b.name()
        );
    }
    // Seen under AVX-512, AVX2 and SSE4.2: round linear curves report no crossing at all (end
    // spheres included) for rays within 1e-4 rad of the axis; from 1e-3 rad on, both
    // crossings. The backend finds such rays by their direction along a segment and answers
    // that yarn from its exact solid, the union of capsules, so the length holds either way.
    let b = backend(TubeShape::Linear);
    for tilt in [0.0f32, 1e-6, 1e-4, 1e-3] {
        let r = ray(o, Vec3::new(1.0, tilt, 0.0));
        let tilt = f64::from(tilt);
        let rho_end = |x: f64| {
            let y = 0.05 + tilt * (x + 10.0);
            (y * y + 0.03f64 * 0.03).sqrt()
        };
        // Through the spheres closing both ends.
        let cap = |x: f64| (f64::from(R).powi(2) - rho_end(x).powi(2)).sqrt();
        let exact = (length + cap(-5.0) + cap(5.0)) * (1.0 + tilt * tilt).sqrt();
        let found = b.crossings(&r).len();
        let len = f64::from(b.attenuation_length(&r, None));
        eprintln!(
            "embree-linear along the axis, tilt {tilt}, {}: {found} crossings, L {len} (exact {exact})",
            embree_isa()
        );
        assert!(
            (len - exact).abs() < 2e-3,
            "embree-linear, tilt {tilt}: {len} vs {exact}"
        );
    }
}

#[test]
fn open_tube_ends() {
    // Enters through the end at x = -HALF, leaves through the side.
    let o = Vec3::new(-HALF - 1.0, 0.0, 0.0);
    let d = Vec3::new(1.0, 0.0, 0.1);
    let r = ray(o, d);
    let raw = raw_crossings(CurveBasis::CatmullRom, &straight_yarn(), &r);
    // Seen under AVX-512: the cubic curve is open, so no entry. Embree 3.13.5 reports the exit
    // (3.6 mm further on, in the third segment); Embree 4.4 reports nothing at all. The
    // backend's disc caps close the tube, so the length is right either way.
    eprintln!("open end Catmull-Rom raw, {}: {raw:?}", embree_isa());
    // Exact: from the end plane x = -HALF to the exit through the side.
    let dn = d.as_dvec3().normalize();
    let t_end = 1.0 / dn.x;
    let exit = f64::from(R) / dn.z;
    let exact = exit - t_end;
    let b = backend(TubeShape::Curve);
    let len = f64::from(b.attenuation_length(&r, None));
    assert!((len - exact).abs() < 2e-6, "embree-curve: {len} vs {exact}");
}

#[test]
fn unnormalised_directions_give_the_same_answers() {
    let o = Vec3::new(0.3, -2.0, 0.6);
    let d = Vec3::new(0.1, 1.0, -0.3);
    for shape in SHAPES {
        let b = backend(shape);
        let base = b.attenuation_length(&ray(o, d), None);
        assert!(base > 0.0);
        for scale in [1e-3f32, 7.0, 1e4] {
            let len = b.attenuation_length(&ray(o, d * scale), None);
            assert!((len - base).abs() < 1e-6, "{}: {len} vs {base}", b.name());
            let exact = reference(shape, o, d);
            assert!((f64::from(len) - exact).abs() < 2e-6);
        }
    }
}

#[test]
fn own_yarn_is_skipped() {
    for shape in SHAPES {
        let b = backend(shape);
        // From the top of the yarn, down through it.
        let o = Vec3::new(0.31, 0.0, 0.5);
        let r = ray(o, Vec3::NEG_Z);
        let hit = b.closest_hit(&r).unwrap();
        assert_eq!(hit.yarn, 0);
        assert!(
            hit.is_entry(&r),
            "{}: outward normal {:?}",
            b.name(),
            hit.normal
        );
        let through = ray(hit.point, Vec3::NEG_Z);
        assert_eq!(b.attenuation_length(&through, Some(0)), 0.0);
        let len = f64::from(b.attenuation_length(&through, None));
        let exact = reference(shape, hit.point, Vec3::NEG_Z);
        assert!((len - exact).abs() < 1e-5, "{}: {len} vs {exact}", b.name());
    }
}
