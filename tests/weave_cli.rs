//! `weavelight weave info`, run as the real binary.

use std::path::Path;
use std::process::Command;

fn weavelight(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_weavelight"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run weavelight")
}

#[test]
fn info_json_on_the_paper_scene() {
    let out = weavelight(&["weave", "info", "weaves/paper.toml", "--json"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert_eq!(stdout.trim().lines().count(), 1, "exactly one JSON object");
    let info: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    assert_eq!(info["yarns"], 40);
    assert_eq!(info["warp"], 20);
    assert_eq!(info["weft"], 20);
    assert_eq!(info["warnings"], serde_json::json!([]));
    let bbox: Vec<Vec<f64>> = serde_json::from_value(info["bbox_mm"].clone()).unwrap();
    // From the built tubes (f32 axis samples ± radius): the cloth [0, 20]² grown by the
    // radius, and crossings at ±0.2 mm grown by it.
    let expected = [[-0.2, -0.2, -0.4], [20.2, 20.2, 0.4]];
    for (got, want) in bbox.iter().flatten().zip(expected.iter().flatten()) {
        assert!((got - want).abs() < 1e-5, "{bbox:?}");
    }
}

#[test]
fn info_text_lists_warnings_of_a_wif_draft() {
    let out = weavelight(&["weave", "info", "weaves/wif-sample.wif"]);
    assert!(out.status.success());
    let stdout = String::from_utf8(out.stdout).unwrap();
    assert!(stdout.contains("yarns     10 (4 warp, 6 weft)"), "{stdout}");
    assert!(
        stdout.contains("yarns flattened to lens sections"),
        "{stdout}"
    );
    assert!(
        stdout.contains("sections  lens ") && stdout.contains("cover     0.882"),
        "{stdout}"
    );
}

#[test]
fn malformed_file_exits_non_zero_naming_file_line_and_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("x.toml");
    let paper =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("weaves/paper.toml"))
            .unwrap();
    std::fs::write(
        &path,
        paper.replacen("radius_mm = 0.2", "radius_mm = -0.1", 1),
    )
    .unwrap();
    let line = paper[..paper.find("radius_mm = 0.2").unwrap()]
        .matches('\n')
        .count()
        + 1;
    let out = weavelight(&["weave", "info", path.to_str().unwrap(), "--json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(out.stdout.is_empty(), "no JSON on failure");
    let stderr = String::from_utf8(out.stderr).unwrap();
    let expected = format!(
        "error: {}:{line}: warp.radius_mm: must be positive, got -0.1",
        path.display()
    );
    assert_eq!(stderr.trim(), expected);

    let out = weavelight(&["weave", "info", "no/such/file.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("no/such/file.toml: cannot read"));
}
