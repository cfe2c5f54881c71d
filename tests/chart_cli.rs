//! `weavelight chart --quick` on the paper's scene: the CSV has every sweep with finite
//! positive times and errors, the PNG decodes and the SVG parses, F's error falls with its
//! photons and the image error does not grow with them; the reference is cached, reused, and
//! refused when the weave file changes.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");

fn weavelight(args: &[&str]) -> Output {
    common::run(args)
}

fn chart_json(args: &[&str]) -> serde_json::Value {
    let out = weavelight(args);
    assert!(
        out.status.success(),
        "weavelight {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("one JSON object on stdout")
}

fn read_csv(path: &Path) -> Vec<std::collections::HashMap<String, String>> {
    let mut reader = csv::Reader::from_path(path).expect("CSV opens");
    let headers = reader.headers().expect("a header row").clone();
    reader
        .records()
        .map(|r| {
            let r = r.expect("a well-formed row");
            headers
                .iter()
                .zip(r.iter())
                .map(|(h, v)| (h.to_owned(), v.to_owned()))
                .collect()
        })
        .collect()
}

fn number(row: &std::collections::HashMap<String, String>, column: &str) -> f64 {
    row[column]
        .parse()
        .unwrap_or_else(|_| panic!("{column} = {:?} is not a number", row[column]))
}

fn check_png_and_svg(dir: &Path, stem: &str) {
    let png = image::open(dir.join(format!("{stem}.png"))).expect("the PNG decodes");
    assert!(png.width() > 600 && png.height() > 300);
    let svg = std::fs::read_to_string(dir.join(format!("{stem}.svg"))).unwrap();
    let doc = roxmltree::Document::parse(&svg).expect("the SVG is well-formed XML");
    assert_eq!(doc.root_element().tag_name().name(), "svg");
    let texts = doc
        .descendants()
        .filter(|n| n.tag_name().name() == "text")
        .count();
    assert!(
        texts > 10,
        "the SVG has axis labels and a legend ({texts} texts)"
    );
}

#[test]
fn quick_chart_of_the_paper_scene_measures_every_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let report = chart_json(&["chart", PAPER, "--quick", "--out", out, "--json"]);

    let rows = read_csv(&dir.path().join("chart.csv"));
    for sweep in [
        "photons",
        "incident-grid",
        "uv-grid",
        "tube-sides",
        "backend",
        "l3",
        "l3-bounces",
        "sky-rays",
        "reference",
    ] {
        let points: Vec<_> = rows.iter().filter(|r| r["sweep"] == sweep).collect();
        assert!(
            points.len() >= 2,
            "sweep {sweep} has {} points",
            points.len()
        );
        for r in points {
            for column in ["wall_s", "pixel_rmse_raw", "pixel_rmse_floor"] {
                let v = number(r, column);
                assert!(
                    v.is_finite() && v > 0.0,
                    "{sweep} {}: {column} = {v}",
                    r["label"]
                );
            }
            for column in ["mean_error_r", "mean_error_g", "mean_error_b", "pixel_rmse"] {
                let v = number(r, column);
                assert!(v.is_finite(), "{sweep} {}: {column} = {v}", r["label"]);
            }
            assert!(number(r, "model_bytes_total") > 0.0);
        }
    }
    // The model's bytes grow with the tube's sides.
    let sides = |n: &str| {
        rows.iter()
            .find(|r| r["label"] == format!("embree-mesh {n} sides"))
            .map(|r| number(r, "model_bytes_geometry_primitives"))
            .expect("mesh point")
    };
    assert!(sides("24") > 3.0 * sides("6"));
    // F is baked for the photon points, read from the cache elsewhere.
    for r in &rows {
        let expect = r["sweep"] == "photons" || r["sweep"] == "incident-grid";
        if r["sweep"] != "reference" {
            assert_eq!(r["f_recomputed"], expect.to_string(), "{}", r["label"]);
        }
    }

    // More photons never give a larger image error, beyond what the reference's noise allows
    // (the points share the reference and the pixel pattern: only F's noise differs).
    let photons: Vec<_> = rows.iter().filter(|r| r["sweep"] == "photons").collect();
    for pair in photons.windows(2) {
        let (fewer, more) = (pair[0], pair[1]);
        let slack = 0.25 * number(fewer, "pixel_rmse_floor");
        assert!(
            number(more, "pixel_rmse_raw") <= number(fewer, "pixel_rmse_raw") + slack,
            "{}: {} > {}: {} + {slack}",
            more["label"],
            more["pixel_rmse_raw"],
            fewer["label"],
            fewer["pixel_rmse_raw"]
        );
    }

    // F's own error halves (within its noise) for every 4× the photons.
    let f = read_csv(&dir.path().join("bssrdf.csv"));
    assert!(f.len() >= 3);
    for pair in f.windows(2) {
        let (a, b) = (number(&pair[0], "rel_l2"), number(&pair[1], "rel_l2"));
        assert!(b < 0.75 * a, "F's L2 error {a} → {b} does not fall as 1/√N");
        assert!(b > number(&pair[1], "rel_l2_noise_floor"));
    }

    check_png_and_svg(dir.path(), "chart");
    check_png_and_svg(dir.path(), "bssrdf");
    assert_eq!(report["reference"]["cache"], "rendered");
    let cached = PathBuf::from(report["reference"]["cache_file"].as_str().unwrap());
    assert!(cached.exists());
}

#[test]
fn the_reference_is_reused_and_a_stale_one_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("paper.toml");
    std::fs::copy(PAPER, &weave).unwrap();
    let out = dir.path().join("chart");
    let args = |w: &Path| -> Vec<String> {
        [
            "chart",
            w.to_str().unwrap(),
            "--quick",
            "--sweeps",
            "reference",
            "--width",
            "12",
            "--height",
            "8",
            "--reference-spp",
            "8",
            "--out",
            out.to_str().unwrap(),
            "--json",
        ]
        .map(str::to_owned)
        .to_vec()
    };
    let run = |w: &Path| {
        let a = args(w);
        chart_json(&a.iter().map(String::as_str).collect::<Vec<_>>())
    };
    assert_eq!(run(&weave)["reference"]["cache"], "rendered");
    let again = run(&weave);
    assert_eq!(again["reference"]["cache"], "reused");
    // Same settings, another weave file content: the cache's fingerprint no longer matches.
    let mut text = std::fs::read_to_string(&weave).unwrap();
    text = text.replace("tau_per_mm = 5.0", "tau_per_mm = 4.0");
    std::fs::write(&weave, text).unwrap();
    assert_eq!(run(&weave)["reference"]["cache"], "replaced-stale");
}

#[test]
fn bad_input_is_refused_with_the_reason() {
    let unknown = weavelight(&["chart", PAPER, "--quick", "--sweeps", "photons,colour"]);
    assert!(!unknown.status.success());
    let err = String::from_utf8_lossy(&unknown.stderr);
    assert!(
        err.contains("colour") && err.contains("incident-grid"),
        "{err}"
    );

    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nowhere.toml");
    let out = weavelight(&[
        "chart",
        missing.to_str().unwrap(),
        "--quick",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("nowhere.toml"));

    let zero = weavelight(&[
        "chart",
        PAPER,
        "--quick",
        "--width",
        "0",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!zero.status.success());
    assert!(String::from_utf8_lossy(&zero.stderr).contains("at least 1"));
}
