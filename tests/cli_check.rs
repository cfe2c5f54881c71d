//! `weavelight check` run as the real binary.

mod common;

fn weavelight(args: &[&str]) -> std::process::Output {
    common::run(args)
}

#[test]
fn check_json_is_one_object_with_the_issue_s_fields() {
    let out = weavelight(&["check", "--json", "--rays", "20000", "--quiet"]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON object");
    assert_eq!(v["rays"], 20000);
    let pairs = v["pairs"].as_array().expect("pairs");
    assert!(!pairs.is_empty());
    for p in pairs {
        for field in [
            "hit_agreement",
            "max_abs_dt_mm",
            "mean_abs_dl_mm",
            "max_abs_dl_mm",
        ] {
            assert!(p[field].is_number(), "{field} in {p}");
        }
        assert!(p["a"].is_string() && p["b"].is_string());
        // The run exited 0: every judged pair is within its tolerance.
        let verdict = p["verdict"].as_str().expect("verdict");
        assert!(verdict == "ok" || verdict == "reported", "{p}");
    }
    // Every fast backend, Embree's included, is judged against its own solid's reference.
    for (a, b) in [
        ("analytic", "obvhs-segments"),
        ("analytic", "embree-segments"),
        ("analytic", "embree-curve"),
        ("analytic-capsules", "embree-linear"),
        ("obvhs-mesh", "embree-mesh"),
    ] {
        let p = pairs
            .iter()
            .find(|p| p["a"] == a && p["b"] == b)
            .unwrap_or_else(|| panic!("{a} vs {b}"));
        assert_eq!(p["verdict"], "ok", "{p}");
    }
    let exact = pairs
        .iter()
        .find(|p| p["a"] == "analytic" && p["b"] == "obvhs-segments")
        .expect("analytic vs obvhs-segments");
    assert!(
        exact["hit_agreement"].as_f64().unwrap() >= 0.9999,
        "{exact}"
    );
    assert!(exact["max_abs_dl_mm"].as_f64().unwrap() < 1e-4, "{exact}");
    for b in v["backends"].as_array().expect("backends") {
        assert!(b["rays_per_s"].as_f64().unwrap() > 0.0, "{b}");
    }
    // Which Embree and which of its kernels answered, as the test run configured them.
    let embree = &v["embree"];
    assert!(embree["version"].as_str().unwrap().starts_with("Embree "));
    assert!(["sse", "avx/avx2", "avx512"].contains(&embree["isa"].as_str().unwrap()));
    let config = std::env::var("WEAVELIGHT_EMBREE_CONFIG").unwrap_or_default();
    assert_eq!(embree["config"], config.as_str());
}

#[test]
fn an_embree_configuration_forces_its_kernels() {
    // SSE4.2 is on every x86-64 CPU these run on; the 4-wide kernels then answer.
    let home = tempfile::tempdir().unwrap();
    let out = common::weavelight(&home)
        .args(["check", "--json", "--rays", "2000", "--quiet"])
        .env("WEAVELIGHT_EMBREE_CONFIG", "isa=sse4.2")
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["embree"]["isa"], "sse", "{}", v["embree"]);
    assert_eq!(v["embree"]["config"], "isa=sse4.2");
}

#[test]
fn the_same_seed_gives_the_same_numbers_whatever_the_threads() {
    let run = |threads: &str| {
        let out = weavelight(&[
            "check",
            "--json",
            "--rays",
            "3000",
            "--seed",
            "5",
            "--quiet",
            "--threads",
            threads,
            "--backends",
            "analytic,obvhs-mesh",
        ]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        v["pairs"][0]["mean_abs_dl_mm"].as_f64().unwrap()
    };
    assert_eq!(run("1"), run("2"));
}

#[test]
fn bad_input_is_refused_clearly() {
    let out = weavelight(&["check", "no-such.weave.toml", "--quiet"]);
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("no-such.weave.toml: cannot read"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let out = weavelight(&["check", "--rays", "0"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("--rays must be at least 1"));
    let out = weavelight(&["check", "--backends", "analytic,nonesuch", "--rays", "10"]);
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown ray backend \"nonesuch\""));
}
