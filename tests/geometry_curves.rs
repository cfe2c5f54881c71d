//! Embree round-curve control points reproduce the spline axis they were sampled from.
//!
//! Stated tolerance: evaluated as Embree evaluates them, the Catmull-Rom and the interpolating
//! B-spline curves stay within 0.5 × the sampling chord tolerance of the spline axis (the
//! polyline itself may be 1 × away; measured on the patch at the default 1 µm: Catmull-Rom
//! 0.36 µm, B-spline 0.32 µm), and pass through every axis sample to f32 precision.

use glam::DVec3;
use weavelight::geometry::patch::{PatchSpec, plain_weave_fabric};
use weavelight::geometry::spline::point_segment_distance;
use weavelight::geometry::tube::{CurveBasis, eval_curve};
use weavelight::geometry::{FabricGeometry, GeometryOptions};

/// Largest distance from the curve (sampled 32 times per segment) to the spline axis, measured
/// against a 64-piece polyline of the spline on the same and neighbouring segments.
fn max_deviation(g: &FabricGeometry, yarn: usize, basis: CurveBasis) -> (f64, f64) {
    let control: Vec<DVec3> = g
        .curve_control_points(yarn, basis)
        .expect("round yarns")
        .iter()
        .map(|c| c.truncate().as_dvec3())
        .collect();
    let y = &g.yarns()[yarn];
    let samples = y.surface().samples();
    assert_eq!(control.len(), samples.len() + 2);
    let fine: Vec<DVec3> = (0..samples.len() - 1)
        .flat_map(|k| {
            let (a, b) = (samples[k].t, samples[k + 1].t);
            (0..64).map(move |j| a + (b - a) * j as f64 / 64.0)
        })
        .chain(std::iter::once(samples.last().unwrap().t))
        .map(|t| y.spline().position(t))
        .collect();
    let mut worst: f64 = 0.0;
    let mut at_samples: f64 = 0.0;
    for i in 0..samples.len() - 1 {
        at_samples =
            at_samples.max(eval_curve(&control, basis, i, 0.0).distance(samples[i].position));
        let window = &fine[(i * 64).saturating_sub(64)..((i + 2) * 64 + 1).min(fine.len())];
        for j in 0..=32 {
            let p = eval_curve(&control, basis, i, j as f64 / 32.0);
            let d = window
                .windows(2)
                .map(|w| point_segment_distance(p, w[0], w[1]))
                .fold(f64::INFINITY, f64::min);
            worst = worst.max(d);
        }
    }
    (worst, at_samples)
}

#[test]
fn curves_reproduce_the_spline_axis() {
    let options = GeometryOptions::default();
    let g = FabricGeometry::build(&plain_weave_fabric(&PatchSpec::default()), &options).unwrap();
    for basis in [CurveBasis::CatmullRom, CurveBasis::BSpline] {
        for yarn in [0, 1, 25] {
            let (worst, at_samples) = max_deviation(&g, yarn, basis);
            eprintln!(
                "{basis:?} yarn {yarn}: max deviation {worst:.3e} mm, at samples {at_samples:.1e}"
            );
            assert!(
                worst < 0.5 * options.chord_tolerance_mm,
                "{basis:?} yarn {yarn}: {worst} mm off the axis"
            );
            assert!(
                at_samples < 1e-5,
                "{basis:?}: misses a sample by {at_samples}"
            );
        }
    }
}

#[test]
fn curves_of_an_open_yarn_reproduce_its_axis() {
    // A yarn with natural ends: the B-spline gets natural ends too, Catmull-Rom reflected
    // phantoms.
    let mut f = plain_weave_fabric(&PatchSpec {
        warp: 1,
        weft: 5,
        ..PatchSpec::default()
    });
    f.yarns.truncate(1);
    f.yarns[0].periodic = false;
    let options = GeometryOptions::default();
    let g = FabricGeometry::build(&f, &options).unwrap();
    for basis in [CurveBasis::CatmullRom, CurveBasis::BSpline] {
        let (worst, _) = max_deviation(&g, 0, basis);
        eprintln!("open {basis:?}: max deviation {worst:.3e} mm");
        assert!(
            worst < 0.5 * options.chord_tolerance_mm,
            "{basis:?}: {worst}"
        );
    }
}

#[test]
fn radius_rides_in_w() {
    let g = FabricGeometry::build(
        &plain_weave_fabric(&PatchSpec::default()),
        &GeometryOptions::default(),
    )
    .unwrap();
    let c = g
        .curve_control_points(3, CurveBasis::BSpline)
        .expect("round yarns");
    assert!(c.iter().all(|p| p.w == 0.2));
}
