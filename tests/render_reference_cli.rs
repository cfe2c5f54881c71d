//! `weavelight render --method reference` run as a user runs it, at small sizes; the EXRs are
//! read back from disk.

mod common;

use std::process::Output;
use weavelight::render::image::read_exr;

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");

fn weavelight(args: &[&str]) -> Output {
    common::run(args)
}

/// The EXR has the baked renderer's layers plus `stderr.*`; the JSON report and the metadata
/// carry the image mean and its standard error, and they agree with the pixels.
#[test]
fn reference_writes_the_baked_layout_with_standard_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let run = weavelight(&[
        "render",
        PAPER,
        "--method",
        "reference",
        "--spp",
        "4",
        "--width",
        "24",
        "--height",
        "16",
        "--view",
        "top",
        "--out",
        out,
        "--json",
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value =
        serde_json::from_slice(&run.stdout).expect("stdout is exactly one JSON object");
    assert_eq!(report["method"], "reference");
    assert_eq!(report["samples_per_pixel"], 4);
    assert_eq!(
        report["max_bounces"],
        weavelight::render::reference::DEFAULT_MAX_BOUNCES
    );
    let image_report = &report["images"][0];
    let exr = image_report["exr"].as_str().unwrap();
    assert!(exr.ends_with("paper-1200-top-reference.exr"), "{exr}");
    assert!(std::path::Path::new(image_report["png"].as_str().unwrap()).exists());
    assert!(image_report["render_s"].as_f64().unwrap() > 0.0);

    let image = read_exr(std::path::Path::new(exr)).unwrap();
    for name in [
        "L1.R",
        "L2.G",
        "L3.B",
        "yarn_id.Y",
        "depth.Z",
        "normal.Z",
        "stderr.R",
        "stderr.G",
        "stderr.B",
    ] {
        assert!(image.channel(name).is_some(), "no {name} layer");
    }
    assert_eq!(image.metadata("weavelight/method"), Some("reference"));
    let n = image.rgb().len() as f64;
    for c in 0..3 {
        let mean: f64 = image.rgb().iter().map(|p| f64::from(p[c])).sum::<f64>() / n;
        let reported = image_report["mean_rgb"][c].as_f64().unwrap();
        assert!(
            (mean - reported).abs() <= 1e-5 * reported,
            "{mean} vs {reported}"
        );
        // The image mean's SE from the per-pixel layer: √(Σ se²) / n.
        let name = ["stderr.R", "stderr.G", "stderr.B"][c];
        let se_layer = image.channel(name).unwrap();
        let se = se_layer
            .iter()
            .map(|s| f64::from(*s).powi(2))
            .sum::<f64>()
            .sqrt()
            / n;
        let reported_se = image_report["mean_stderr"][c].as_f64().unwrap();
        assert!(reported_se > 0.0 && (se - reported_se).abs() <= 1e-4 * reported_se);
    }
}

/// A bake holds the baked method's tables: the reference refuses it, naming the file and
/// what to give instead; `--direct-only` makes no sense with it either.
#[test]
fn reference_refuses_a_bake_and_direct_only() {
    let dir = tempfile::tempdir().unwrap();
    let bake = dir.path().join("paper.bake");
    std::fs::write(&bake, b"not read").unwrap();
    let run = weavelight(&[
        "render",
        bake.to_str().unwrap(),
        "--method",
        "reference",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("paper.bake") && err.contains("WEAVE"), "{err}");

    let run = weavelight(&[
        "render",
        PAPER,
        "--method",
        "reference",
        "--direct-only",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("--direct-only"));
}
