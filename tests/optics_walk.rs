//! The photon walker against published tables and analytic limits.

mod common;

use glam::DVec3;
use weavelight::optics::walker::{Launch, stream_rng};
use weavelight::optics::{Medium, Shape, Side, Walker};
use weavelight::weave::Section;

fn grey(tau: f64, albedo: f64, g: f64, n: Option<f64>) -> Medium {
    Medium::new(tau, [albedo; 3], g, n).unwrap()
}

/// van de Hulst's slab (MCML's standard check, Wang, Jacques & Zheng 1995, table 2): albedo
/// 0.9, g = 0.75, optical thickness 2, index-matched, normal incidence. Total diffuse
/// reflectance 0.09739 and total transmittance 0.66096 (the unscattered e⁻² included), each
/// within 3 standard errors at 10⁶ photons.
#[test]
fn van_de_hulst_slab() {
    let walker = Walker::new(Shape::slab(2.0).unwrap(), grey(1.0, 0.9, 0.75, None));
    let s = walker.run(Launch::from_degrees(0.0, 0.0).unwrap(), 1_000_000, 1);
    let (r, r_se) = (s.reflectance.mean[0], s.reflectance.se[0]);
    let (t, t_se) = (s.transmittance.mean[0], s.transmittance.se[0]);
    assert!(
        (r - 0.09739).abs() < 3.0 * r_se,
        "R = {r} ± {r_se}, table 0.09739"
    );
    assert!(
        (t - 0.66096).abs() < 3.0 * t_se,
        "T = {t} ± {t_se}, table 0.66096"
    );
    // The standard errors are those of 10⁶ photons, not accidentally tiny or huge.
    assert!(
        r_se > 1e-4 && r_se < 5e-4 && t_se > 2e-4 && t_se < 1e-3,
        "{r_se} {t_se}"
    );
}

/// The lens of `weaves/plain-lens.toml`, 0.42 × 0.09 mm, and an ellipse twice as wide as high.
fn flat_sections() -> [Section; 2] {
    [
        Section::Lens {
            width_mm: 0.42,
            height_mm: 0.09,
        },
        Section::Ellipse {
            width_mm: 0.5,
            height_mm: 0.25,
        },
    ]
}

fn flat_lens() -> Shape {
    Shape::flattened(&flat_sections()[0]).unwrap()
}

fn flat_ellipse() -> Shape {
    Shape::flattened(&flat_sections()[1]).unwrap()
}

/// Exits + absorbed = 1 on average to rounding, and albedo 1 absorbs nothing at all.
#[test]
fn energy_is_conserved() {
    for shape in [
        Shape::slab(0.5).unwrap(),
        Shape::cylinder(0.2).unwrap(),
        flat_lens(),
        flat_ellipse(),
    ] {
        for n in [None, Some(1.5)] {
            let medium = Medium::new(5.0, [1.0, 0.8, 0.2], 0.5, n).unwrap();
            let s = Walker::new(shape.clone(), medium).run(Launch::lambertian(), 50_000, 9);
            for c in 0..3 {
                let total = s.reflectance.mean[c] + s.transmittance.mean[c] + s.absorbed.mean[c];
                assert!(
                    (total - 1.0).abs() < 1e-12,
                    "{shape:?} n {n:?} channel {c}: {total}"
                );
            }
            assert_eq!(
                s.absorbed.mean[0], 0.0,
                "albedo 1 absorbed light in {shape:?}"
            );
            assert!(s.absorbed.mean[2] > s.absorbed.mean[1]);
        }
    }
}

/// Where the photon's straight line from the entry point (0, 0, r) along −ω leaves the
/// cylinder, and after what length: t = 2 r ω_z / (ω_y² + ω_z²).
fn cylinder_chord(r: f64, omega: DVec3) -> (f64, DVec3) {
    let t = 2.0 * r * omega.z / (omega.y * omega.y + omega.z * omega.z);
    (t, DVec3::new(0.0, 0.0, r) - omega * t)
}

/// τ = 0: every photon leaves unscattered at the end of the analytic chord, in its entry
/// direction; the walk reports exactly that path length and no events.
#[test]
fn empty_cylinder_passes_light_straight_through() {
    let r = 0.25;
    let walker = Walker::new(Shape::cylinder(r).unwrap(), grey(0.0, 0.5, 0.0, None));
    let mut rng = stream_rng(5, 0);
    for (theta, phi) in [
        (0.0, 0.0),
        (30.0, 40.0),
        (60.0, 100.0),
        (80.0, 250.0),
        (89.9, 90.0),
    ] {
        let Launch::Direction(omega) = Launch::from_degrees(theta, phi).unwrap() else {
            unreachable!()
        };
        let (chord, end) = cylinder_chord(r, omega);
        let mut exit = None;
        let fate = walker.walk(omega, &mut rng, |e| exit = Some(*e));
        let e = exit.expect("an empty cylinder absorbs nothing");
        assert_eq!((e.events, e.weight), (0, [1.0; 3]));
        assert!(
            (fate.path_mm[0] - chord).abs() < 1e-12 * chord.max(1.0),
            "θ {theta}"
        );
        // Δv is the axial run, Δu the angle about the axis of the chord's end.
        let psi = (-end.y).atan2(end.z) / std::f64::consts::TAU;
        let du = if psi >= 0.5 { psi - 1.0 } else { psi };
        assert!((e.delta[1] - end.x).abs() < 1e-12 && (e.delta[0] - du).abs() < 1e-12);
        // Leaving outward, in the same world direction −ω it entered with.
        let surface = Shape::cylinder(r).unwrap().surface_point(end);
        assert!(surface.to_local(-omega).abs_diff_eq(e.dir_local, 1e-12));
        assert!(e.dir_local.z > 0.0);

        let s = walker.run(Launch::Direction(omega), 1000, 1);
        assert_eq!(s.reflectance.mean[0], 1.0);
        assert!((s.path_length_mm.mean[0] - chord).abs() < 1e-12);
        assert_eq!(s.scattering_events.mean[0], 0.0);
    }
}

/// τ → 0 as a limit: at τ = 10⁻⁶ /mm the mean path is still the chord to 10⁻⁵.
#[test]
fn thin_cylinder_tends_to_the_chord() {
    let r = 0.2;
    let walker = Walker::new(Shape::cylinder(r).unwrap(), grey(1e-6, 0.9, 0.0, None));
    let Launch::Direction(omega) = Launch::from_degrees(45.0, 30.0).unwrap() else {
        unreachable!()
    };
    let s = walker.run(Launch::Direction(omega), 100_000, 2);
    let (chord, _) = cylinder_chord(r, omega);
    assert!((s.path_length_mm.mean[0] - chord).abs() < 1e-5 * chord);
    assert!(s.scattering_events.mean[0] < 1e-5);
    // Cauchy's mean chord for a long cylinder under Lambertian incidence (uniform random
    // lines) is 4V/S → 2r; at τ = 0 the walk reproduces it within 3 standard errors.
    let empty = Walker::new(Shape::cylinder(r).unwrap(), grey(0.0, 0.9, 0.0, None));
    let s = empty.run(Launch::lambertian(), 400_000, 3);
    let (mean, se) = (s.path_length_mm.mean[0], s.path_length_mm.se[0]);
    assert!(
        (mean - 2.0 * r).abs() < 3.0 * se,
        "mean chord {mean} ± {se}, Cauchy {}",
        2.0 * r
    );
}

/// The unscattered slab beam e^{−τ d / cos θ} at 89.9°, and conserving, finite results at
/// grazing incidence for albedo 0 and 1, both shapes, with and without a refractive boundary.
#[test]
fn grazing_incidence_and_extreme_albedo() {
    let launch = Launch::from_degrees(89.9, 30.0).unwrap();
    for shape in [
        Shape::slab(1.0).unwrap(),
        Shape::cylinder(0.2).unwrap(),
        flat_lens(),
        flat_ellipse(),
    ] {
        for albedo in [0.0, 1.0] {
            for n in [None, Some(1.5)] {
                let walker = Walker::new(shape.clone(), grey(3.0, albedo, 0.0, n));
                let s = walker.run(launch, 20_000, 4);
                let [r, t, a] = [s.reflectance, s.transmittance, s.absorbed].map(|e| e.mean[0]);
                for v in [
                    r,
                    t,
                    a,
                    s.path_length_mm.mean[0],
                    s.scattering_events.mean[0],
                ] {
                    assert!(
                        v.is_finite() && v >= 0.0,
                        "{shape:?} α {albedo} n {n:?}: {v}"
                    );
                }
                assert!(
                    (r + t + a - 1.0).abs() < 1e-12,
                    "{shape:?} α {albedo} n {n:?}"
                );
                if albedo == 1.0 {
                    assert_eq!(a, 0.0);
                } else {
                    assert_eq!(s.scattering_events.mean[0], 0.0);
                }
                if n.is_some() {
                    // Near grazing the Fresnel reflection is almost total.
                    assert!(r > 0.98, "{shape:?}: {r}");
                }
            }
        }
    }
    // Albedo 0, index-matched slab: transmittance is the unscattered beam only.
    let walker = Walker::new(Shape::slab(0.001).unwrap(), grey(1.0, 0.0, 0.0, None));
    let s = walker.run(launch, 200_000, 4);
    let expected = (-0.001 / 89.9f64.to_radians().cos()).exp();
    let (t, se) = (s.transmittance.mean[0], s.transmittance.se[0]);
    assert!(
        (t - expected).abs() < 3.0 * se.max(1e-12),
        "{t} ± {se} vs {expected}"
    );
    // Every photon that goes through leaves by the back face.
    let mut rng = stream_rng(1, 1);
    let Launch::Direction(omega) = launch else {
        unreachable!()
    };
    let mut side = None;
    Walker::new(Shape::slab(0.001).unwrap(), grey(0.0, 0.0, 0.0, None)).walk(
        omega,
        &mut rng,
        |e| side = Some(e.side),
    );
    assert_eq!(side, Some(Side::Back));
}

/// A fixed seed gives bit-identical totals with 1, 2 and 8 threads.
#[test]
fn walk_is_identical_for_any_thread_count() {
    let walker = Walker::new(
        Shape::cylinder(0.2).unwrap(),
        grey(4.0, 0.9, 0.3, Some(1.4)),
    );
    let runs: Vec<_> = [1, 2, 8]
        .iter()
        .map(|&threads| {
            common::on_threads(threads, || walker.run(Launch::lambertian(), 100_000, 11))
        })
        .collect();
    assert_eq!(runs[0], runs[1]);
    assert_eq!(runs[0], runs[2]);
}

/// The distance from `origin` (on or next to the convex polygon) along `dir` to where the line
/// leaves the polygon: an independent chord of a section, from its curve sampled finely.
fn polygon_exit(polygon: &[glam::DVec2], origin: glam::DVec2, dir: glam::DVec2) -> f64 {
    let mut hi = f64::INFINITY;
    let n = polygon.len();
    let centre = polygon.iter().copied().sum::<glam::DVec2>() / n as f64;
    for k in 0..n {
        let (a, b) = (polygon[k], polygon[(k + 1) % n]);
        let e = b - a;
        let mut normal = glam::DVec2::new(e.y, -e.x);
        if normal.dot(centre - a) > 0.0 {
            normal = -normal;
        }
        let (f0, f1) = (normal.dot(origin - a), normal.dot(dir));
        if f1 > 0.0 {
            hi = hi.min(-f0 / f1);
        }
    }
    hi
}

/// τ = 0 in a flattened cylinder: from entries all round the section, every photon leaves
/// unscattered at the end of the chord of the section's curve (sampled at 2⁻¹⁸ of its
/// perimeter), in its entry direction, the Δv of its run along the axis.
#[test]
fn empty_flattened_cylinder_passes_light_along_the_sections_chord() {
    use weavelight::geometry::section::Profile;
    for section in flat_sections() {
        let shape = Shape::flattened(&section).unwrap();
        let walker = Walker::new(shape.clone(), grey(0.0, 0.5, 0.0, None));
        let profile = Profile::new(&section);
        let n = 1 << 18;
        let polygon: Vec<glam::DVec2> =
            (0..n).map(|k| profile.point(k as f64 / n as f64)).collect();
        let mut rng = stream_rng(8, 0);
        for u in [0.0, 0.03, 0.2, 0.249, 0.26, 0.6, 0.9] {
            let entry = shape.entry_at(u);
            for (theta, phi) in [(0.0, 0.0), (30.0, 40.0), (60.0, 100.0), (85.0, 250.0)] {
                let Launch::Direction(omega) = Launch::from_degrees(theta, phi).unwrap() else {
                    unreachable!()
                };
                let mut exit = None;
                let fate = walker.walk_from(&entry, omega, &mut rng, |e| exit = Some(*e));
                let e = exit.expect("an empty body absorbs nothing");
                assert_eq!((e.events, e.weight), (0, [1.0; 3]));
                // Section coordinates (h, w) are (z, −y) of the walk's.
                let d = -entry.to_world(omega);
                let start = glam::DVec2::new(entry.point.z, -entry.point.y);
                let chord = polygon_exit(&polygon, start, glam::DVec2::new(d.z, -d.y));
                assert!(
                    (fate.path_mm[0] - chord).abs() < 1e-6,
                    "{section:?} u {u} θ {theta} φ {phi}: walk {} against chord {chord}",
                    fate.path_mm[0]
                );
                assert!((e.delta[1] - chord * d.x).abs() < 1e-6);
                let end = entry.point + d * fate.path_mm[0];
                let surface = shape.surface_point(end);
                assert!(surface.to_local(d).abs_diff_eq(e.dir_local, 1e-9));
                assert!(e.dir_local.z > 0.0, "leaves outward");
                let du = profile.u_of(glam::DVec2::new(end.z, -end.y)) - u;
                let du = du - du.round();
                assert!((e.delta[0] - du).abs() < 1e-9 || (e.delta[0] - du).abs() > 1.0 - 1e-9);
            }
        }
    }
}

/// Cauchy's mean chord of a convex body under uniform random lines is 4V/S: for a long
/// cylinder of a flattened section under Lambertian incidence spread evenly around its
/// perimeter, 4 · area / perimeter. At τ = 0 the walk reproduces it within 3 standard errors.
#[test]
fn flattened_cylinder_has_cauchys_mean_chord() {
    use weavelight::geometry::section::Profile;
    for section in flat_sections() {
        let shape = Shape::flattened(&section).unwrap();
        let walker = Walker::new(shape.clone(), grey(0.0, 0.5, 0.0, None));
        let mut rng = stream_rng(9, 0);
        let launch = Launch::lambertian();
        let photons = 400_000;
        let (mut sum, mut sum_sq) = (0.0, 0.0);
        for _ in 0..photons {
            use rand::Rng;
            let entry = shape.entry_at(rng.random::<f64>());
            let path = walker
                .walk_from(&entry, launch.sample(&mut rng), &mut rng, |_| {})
                .path_mm[0];
            sum += path;
            sum_sq += path * path;
        }
        let n = f64::from(photons);
        let mean = sum / n;
        let se = ((sum_sq / n - mean * mean) / (n - 1.0)).sqrt();
        let cauchy = 4.0 * section.area_mm2() / Profile::new(&section).perimeter();
        eprintln!("{section:?}: mean chord {mean:.6} ± {se:.6}, Cauchy {cauchy:.6}");
        assert!(
            (mean - cauchy).abs() < 3.0 * se,
            "{section:?}: mean chord {mean} ± {se}, Cauchy {cauchy}"
        );
    }
}
