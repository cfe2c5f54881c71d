//! The cross-check on the built-in 40-yarn woven patch: the obvhs backends against the exact
//! references on random rays (from outside, shadow rays off yarn surfaces, rays from inside).

mod common;

use weavelight::geometry::patch::{PatchSpec, plain_weave};
use weavelight::rays::RayBackend;
use weavelight::rays::crosscheck::{self, PairStats, Report};
use weavelight::rays::select;

fn check(names: &[&str], rays: usize, seed: u64) -> Report {
    let tubes = plain_weave(&PatchSpec::default());
    assert!(tubes.len() >= 40);
    let backends = select::backends(&tubes, names).expect("valid patch");
    let refs: Vec<&dyn RayBackend> = backends.iter().map(|b| b.as_ref()).collect();
    crosscheck::cross_check(&tubes, &refs, rays, seed, |_| {})
}

fn pair<'a>(report: &'a Report, a: &str, b: &str) -> &'a PairStats {
    report
        .pairs
        .iter()
        .find(|p| p.a == a && p.b == b)
        .expect("pair present")
}

#[test]
fn obvhs_segments_match_the_analytic_reference_on_20k_rays() {
    // 20 000 rays resolve the 0.9999 agreement asserted (2 disagreements at the most).
    let report = check(&["analytic", "obvhs-segments"], 20_000, 7);
    let p = pair(&report, "analytic", "obvhs-segments");
    eprintln!("{p:#?}");
    assert!(
        p.hit_agreement >= 0.9999,
        "hit agreement {}",
        p.hit_agreement
    );
    assert!(p.occlusion_agreement >= 0.9999);
    let tol = &p.tolerance;
    assert!(p.max_abs_dl_mm <= tol.max_abs_dl_mm.unwrap(), "{p:?}");
    assert!(p.max_abs_dt_mm <= tol.max_abs_dt_mm.unwrap(), "{p:?}");
    assert!(p.within_tolerance);
    // The rays are a real test: most hit, and lengths are not all zero.
    let a = &report.backends[0].answers;
    let hits = a.iter().filter(|x| x.hit.is_some()).count();
    let lengths = a.iter().filter(|x| x.length > 0.0).count();
    assert!(
        hits > 6_000 && lengths > 6_000,
        "{hits} hits, {lengths} lengths"
    );
}

#[test]
fn obvhs_mesh_matches_the_exact_hexagon_reference() {
    // The mesh reference is brute force over 150 000 triangles: fewer rays.
    let report = check(&["analytic-mesh", "obvhs-mesh", "analytic"], 1_000, 3);
    let p = pair(&report, "analytic-mesh", "obvhs-mesh");
    eprintln!("{p:#?}");
    assert!(p.within_tolerance, "{p:?}");
    assert!(p.hit_agreement >= 0.9999 && p.max_abs_dl_mm < 1e-4, "{p:?}");
    // The hexagon's cylinder error is real and bounded across the axis by r = 0.2 mm only in
    // the mean: it is reported, not judged.
    let c = pair(&report, "analytic-mesh", "analytic");
    assert!(c.tolerance.max_abs_dl_mm.is_none());
    assert!(c.mean_abs_dl_mm > 1e-3 && c.mean_abs_dl_mm < 0.2, "{c:?}");
}

#[test]
fn random_rays_do_not_depend_on_the_thread_count() {
    let tubes = plain_weave(&PatchSpec::default());
    let with = |threads| common::on_threads(threads, || crosscheck::random_rays(&tubes, 5_000, 11));
    assert_eq!(with(1), with(3));
    assert_ne!(with(1), crosscheck::random_rays(&tubes, 5_000, 12));
}
