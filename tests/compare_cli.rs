//! `weavelight compare IMAGE TRUTH` run as a user runs it, on reference renders written by the
//! CLI: the truth's noise is removed (an independent render of the same scene shows only its
//! own noise), the truth against itself has no error, and what cannot be compared is refused.

mod common;

use std::path::{Path, PathBuf};

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");

/// An 8-spp reference of the paper's scene (top view, 24 × 16) on streams `seed`, in `dir`,
/// under the sun alone: at 8 spp the sky's bright circumsolar ring, reached only by paths that
/// happen to escape towards it, gives a few pixels a large share of the noise, and a few
/// outliers in 384 pixels make the √2 below a matter of luck.
fn reference(dir: &Path, seed: &str) -> PathBuf {
    let out = dir.join(format!("seed{seed}"));
    let run = common::run([
        "render",
        PAPER,
        "--method",
        "reference",
        "--spp",
        "8",
        "--width",
        "24",
        "--height",
        "16",
        "--view",
        "top",
        "--seed",
        seed,
        "--no-sky",
        "--quiet",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    out.join("paper-1200-top-reference.exr")
}

/// `weavelight render` of the paper's scene with `args` into `out`; the EXR it wrote.
fn render_exr(out: &Path, args: &[&str]) -> PathBuf {
    let mut all = vec!["render", PAPER, "--quiet", "--out", out.to_str().unwrap()];
    all.extend_from_slice(args);
    let run = common::run(all);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .find(|p| p.extension().is_some_and(|e| e == "exr"))
        .expect("an EXR")
}

fn compare(image: &Path, truth: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["compare", image.to_str().unwrap(), truth.to_str().unwrap()];
    args.extend_from_slice(extra);
    common::run(args)
}

fn json(output: &std::process::Output) -> serde_json::Value {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    serde_json::from_slice(&output.stdout).expect("one JSON object")
}

#[test]
fn an_independent_render_of_the_truth_shows_only_its_own_noise() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (reference(dir.path(), "1"), reference(dir.path(), "2"));

    let itself = json(&compare(&a, &a, &["--json"]));
    assert_eq!(itself["pixel_rmse"], 0.0);
    assert_eq!(itself["pixel_rmse_raw"], 0.0);
    assert_eq!(itself["pixel_rmse_resolved"], false);
    assert!(itself["fabric_pixels"].as_u64().unwrap() > 100);

    // Both renders have the same noise σ per pixel: the raw error holds σ² twice, and with
    // the truth's σ² removed what is left is the image's own, about the floor again.
    let other = json(&compare(&b, &a, &["--json"]));
    let (raw, floor, excess) = (
        other["pixel_rmse_raw"].as_f64().unwrap(),
        other["pixel_rmse_floor"].as_f64().unwrap(),
        other["pixel_rmse"].as_f64().unwrap(),
    );
    assert!(floor > 0.0);
    let ratio = raw / floor;
    assert!(
        (1.15..1.7).contains(&ratio),
        "raw / floor = {ratio} (√2 expected)"
    );
    assert!(
        (0.6..1.4).contains(&(excess / floor)),
        "excess {excess}, floor {floor}"
    );
    for c in 0..3 {
        let m = other["mean_error_rgb"][c].as_f64().unwrap();
        let se = other["mean_error_floor_rgb"][c].as_f64().unwrap();
        assert!(
            m.abs() < 5.0 * se * 2f64.sqrt(),
            "channel {c}: {m} against SE {se}"
        );
    }

    let text = compare(&b, &a, &[]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("per-pixel relative RMSE"), "{text}");
    assert!(text.contains("mean error R, G, B"), "{text}");
}

#[test]
fn a_truth_without_noise_or_of_another_size_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let a = reference(dir.path(), "1");
    // A baked render has no stderr layer: as a truth it is refused unless called noiseless.
    let baked = render_exr(
        &dir.path().join("baked"),
        &["--width", "24", "--height", "16", "--view", "top"],
    );
    let refused = compare(&a, &baked, &[]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("no stderr.R/G/B layer"), "{err}");
    let noiseless = json(&compare(&baked, &baked, &["--noiseless-truth", "--json"]));
    assert_eq!(noiseless["truth_noise_from_stderr"], false);
    assert_eq!(noiseless["pixel_rmse"], 0.0);

    let small = render_exr(
        &dir.path().join("small"),
        &[
            "--method",
            "reference",
            "--spp",
            "2",
            "--width",
            "8",
            "--height",
            "8",
        ],
    );
    let refused = compare(&small, &a, &[]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("images of one size"), "{err}");
}
