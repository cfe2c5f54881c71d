//! Every backend, Embree's included, cross-checked on random rays over the built-in 40-yarn
//! woven patch: 20 000 rays in the default suite (enough to resolve the 0.9999 agreement it
//! asserts), 1 000 000 in the opt-in `--ignored` run. Each backend is judged against an exact
//! reference of its own solid (or, for `embree-curve`, whose Catmull-Rom tube has none, against
//! the nearest exact solid with a tolerance for their stated separation); pairs of different
//! solids are reported, not judged.

use weavelight::geometry::patch::{PatchSpec, plain_weave};
use weavelight::rays::RayBackend;
use weavelight::rays::crosscheck::{self, PairStats, Report, Verdict};
use weavelight::rays::select;

fn pair<'a>(report: &'a Report, a: &str, b: &str) -> &'a PairStats {
    report
        .pairs
        .iter()
        .find(|p| (p.a == a && p.b == b) || (p.a == b && p.b == a))
        .unwrap_or_else(|| panic!("pair {a} / {b} present"))
}

#[test]
fn every_backend_matches_its_own_solid_on_20k_rays() {
    every_backend_matches_its_own_solid(20_000);
}

/// The same claim at a resolution of 10⁻⁶: `cargo test --release --test crosscheck_all -- --ignored`.
#[test]
#[ignore = "a million rays: run with --ignored"]
fn every_backend_matches_its_own_solid_on_1m_rays() {
    every_backend_matches_its_own_solid(1_000_000);
}

fn every_backend_matches_its_own_solid(rays: usize) {
    let tubes = plain_weave(&PatchSpec::default());
    assert!(tubes.len() >= 40);
    let names = select::default_names(&tubes);
    let backends = select::backends(&tubes, &names).expect("valid patch");
    let refs: Vec<&dyn RayBackend> = backends.iter().map(|b| b.as_ref()).collect();
    let report = crosscheck::cross_check(&tubes, &refs, rays, 1, |_| {});
    for p in &report.pairs {
        eprintln!(
            "{:<18} {:<18} agree {:.6} (excl. {}) max|Δt| {:.2e} max|ΔL| {:.2e} mean|ΔL| {:.2e} {:?}",
            p.a,
            p.b,
            p.hit_agreement,
            p.own_yarn_hits_excluded,
            p.max_abs_dt_mm,
            p.max_abs_dl_mm,
            p.mean_abs_dl_mm,
            p.verdict
        );
    }
    let failed: Vec<String> = report
        .failures()
        .map(|p| format!("{} vs {}: {p:?}", p.a, p.b))
        .collect();
    assert!(
        failed.is_empty(),
        "outside tolerance:\n{}",
        failed.join("\n")
    );

    // Every fast backend is judged against an exact reference of its solid.
    for (fast, reference) in [
        ("obvhs-segments", "analytic"),
        ("embree-segments", "analytic"),
        ("embree-linear", "analytic-capsules"),
        ("embree-curve", "analytic"),
        ("embree-mesh", "obvhs-mesh"),
    ] {
        let p = pair(&report, fast, reference);
        assert_eq!(p.verdict, Verdict::Ok, "{p:?}");
    }
    // Embree against obvhs on the same geometry: the issue's ≥ 0.9999 and the stated |ΔL|.
    for (e, o) in [
        ("embree-mesh", "obvhs-mesh"),
        ("embree-segments", "obvhs-segments"),
    ] {
        let p = pair(&report, e, o);
        assert!(p.hit_agreement >= 0.9999, "{p:?}");
        assert!(p.occlusion_agreement >= 0.9999, "{p:?}");
    }
    let p = pair(&report, "embree-segments", "obvhs-segments");
    assert!(
        p.max_abs_dl_mm <= p.tolerance.max_abs_dl_mm.unwrap(),
        "{p:?}"
    );
    let p = pair(&report, "embree-linear", "analytic-capsules");
    assert!(p.hit_agreement >= 0.9999, "{p:?}");
    assert!(
        p.max_abs_dl_mm <= p.tolerance.max_abs_dl_mm.unwrap(),
        "{p:?}"
    );
    // Different solids are reported, and do differ measurably.
    let p = pair(&report, "embree-linear", "analytic");
    assert_eq!(p.verdict, Verdict::Reported);
    assert!(p.max_abs_dl_mm > 1e-2, "round ends vs flat caps: {p:?}");
    // The rays are a real test: most hit, and lengths are not all zero.
    let a = &report.backends[0].answers;
    assert!(a.iter().filter(|x| x.hit.is_some()).count() > rays * 3 / 10);
    assert!(a.iter().filter(|x| x.length > 0.0).count() > rays * 3 / 10);
}

/// The flattened yarns of `weaves/plain-lens.toml` (lens sections): every backend that takes
/// them agrees with the exact mitred lens pieces (`analytic`) or, for the triangle tubes, with
/// the other backend of the same mesh, on 20 000 rays.
#[test]
fn backends_of_flattened_yarns_match_their_own_solid() {
    use weavelight::geometry::{FabricGeometry, GeometryOptions};
    let fabric = weavelight::weave::load(std::path::Path::new("weaves/plain-lens.toml")).unwrap();
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let tubes = geometry.tubes();
    assert!(tubes.iter().all(|t| t.round_radius().is_none()));
    let names = select::default_names(tubes);
    assert!(!names.contains(&"analytic-capsules") && !names.contains(&"embree-linear"));
    let backends = select::backends(tubes, &names).expect("flattened tubes");
    let refs: Vec<&dyn RayBackend> = backends.iter().map(|b| b.as_ref()).collect();
    let rays = 20_000;
    let report = crosscheck::cross_check(tubes, &refs, rays, 1, |_| {});
    for p in &report.pairs {
        eprintln!(
            "{:<18} {:<18} agree {:.6} max|Δt| {:.2e} max|ΔL| {:.2e} {:?}",
            p.a, p.b, p.hit_agreement, p.max_abs_dt_mm, p.max_abs_dl_mm, p.verdict
        );
    }
    let failed: Vec<String> = report
        .failures()
        .map(|p| format!("{} vs {}: {p:?}", p.a, p.b))
        .collect();
    assert!(
        failed.is_empty(),
        "outside tolerance:\n{}",
        failed.join("\n")
    );
    let mut judged = vec![("obvhs-segments", "analytic")];
    if select::info("embree-segments").is_ok() {
        judged.extend([
            ("embree-segments", "analytic"),
            ("embree-mesh", "obvhs-mesh"),
            // The default's round curves trace the flattened yarns as exact pieces.
            ("embree-segments", "obvhs-segments"),
        ]);
    }
    for (fast, reference) in judged {
        let p = pair(&report, fast, reference);
        assert_eq!(p.verdict, Verdict::Ok, "{p:?}");
        assert!(p.hit_agreement >= 0.9999, "{p:?}");
    }
    let a = &report.backends[0].answers;
    assert!(a.iter().filter(|x| x.hit.is_some()).count() > rays * 3 / 10);
}
