//! `weavelight bake` run as a user runs it: several weaves to a directory, the thread count
//! changing nothing, and a render from a bake file carrying the metadata of a render from the
//! weave. Coarse bakes (0.08 mm cells, 256 photons, 4 L3 rays per cell) keep each test short.

mod common;

use std::path::Path;
use std::process::Output;
use weavelight::bake::store;
use weavelight::render::image::read_exr;

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");
const BASKET: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/basket-2.toml");
const COARSE: [&str; 6] = ["--uv-spacing", "0.08", "--photons", "256", "--l3-rays", "4"];

fn weavelight(args: &[&str]) -> Output {
    common::run(args.iter().chain(&COARSE))
}

fn succeeded(run: &Output) -> serde_json::Value {
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).unwrap_or(serde_json::Value::Null)
}

#[test]
fn several_weaves_go_to_one_file_each_in_a_directory_whatever_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let mut loaded = Vec::new();
    for threads in ["1", "2"] {
        let out = dir.path().join(format!("t{threads}"));
        let report = succeeded(&weavelight(&[
            "--threads",
            threads,
            "bake",
            PAPER,
            BASKET,
            "--times",
            "17:00",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ]));
        assert!(report["fabric_sun_positions_per_minute"].as_f64().unwrap() > 0.0);
        for stage in ["shadow_s", "l2_s", "l3_s", "bssrdf_s", "prepare_s"] {
            assert!(
                report["stage_seconds"][stage].as_f64().unwrap() >= 0.0,
                "{stage}"
            );
        }
        let weaves = report["weaves"].as_array().unwrap();
        assert_eq!(weaves.len(), 2);
        assert!(weaves[0]["baked_yarns"].as_u64().unwrap() < 40);
        let files = [out.join("paper.bake"), out.join("basket-2.bake")];
        for (file, weave) in files.iter().zip([PAPER, BASKET]) {
            assert!(file.is_file(), "{}", file.display());
            loaded.push(store::load_for_weave(file, Path::new(weave)).unwrap());
        }
    }
    // One thread or two: every tensor identical.
    for (a, b) in loaded[..2].iter().zip(&loaded[2..]) {
        assert_eq!(a.fingerprint, b.fingerprint);
        assert_eq!(a.times[0].repeat, b.times[0].repeat);
        assert_eq!(a.times[0].lighting, b.times[0].lighting);
    }
}

#[test]
fn several_weaves_need_a_directory_and_distinct_names_and_a_reach_must_be_a_length() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("a.bake");
    std::fs::write(&file, b"").unwrap();
    let run = weavelight(&["bake", PAPER, BASKET, "--out", file.to_str().unwrap()]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("directory"));
    let run = weavelight(&["bake", PAPER, PAPER, "--out", dir.path().to_str().unwrap()]);
    assert!(!run.status.success());
    assert!(String::from_utf8_lossy(&run.stderr).contains("both be baked to"));
    let run = weavelight(&[
        "bake",
        PAPER,
        "--repeat-reach",
        "nan",
        "--out",
        file.to_str().unwrap(),
    ]);
    assert!(!run.status.success());
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("repeat_reach_mm = NaN"), "{err}");
}

#[test]
fn a_render_from_a_bake_file_carries_the_metadata_of_a_render_from_the_weave() {
    let dir = tempfile::tempdir().unwrap();
    let bake_file = dir.path().join("paper.bake");
    // The bake is asked for 17:00:00, the render of the weave for 17:00: one time, one label.
    succeeded(&weavelight(&[
        "bake",
        PAPER,
        "--times",
        "17:00:00",
        "--quiet",
        "--out",
        bake_file.to_str().unwrap(),
    ]));
    let render = |input: &str, out: &str, extra: &[&str]| {
        let out = dir.path().join(out);
        let base = [
            "render",
            input,
            "--width",
            "24",
            "--height",
            "16",
            "--json",
            "--out",
            out.to_str().unwrap(),
        ];
        // The bake's parameters go with the weave; a bake file has its own (and refuses them).
        let coarse: &[&str] = if input == PAPER { &COARSE } else { &[] };
        let report = succeeded(&common::run([&base[..], extra, coarse].concat()));
        read_exr(Path::new(report["images"][0]["exr"].as_str().unwrap())).unwrap()
    };
    let from_weave = render(PAPER, "weave", &["--time", "17:00"]);
    let from_bake = render(bake_file.to_str().unwrap(), "bake", &[]);
    for key in [
        "weave",
        "weave_file",
        "date",
        "time",
        "utc_offset_h",
        "latitude_deg",
        "longitude_deg",
        "sun_elevation_deg",
        "sun_azimuth_deg",
        "sun_irradiance_w_m2",
        "view",
        "light",
        "backend",
        "geometry",
        "bake_params",
        "bake_fingerprint",
    ] {
        let key = format!("weavelight/{key}");
        let (a, b) = (from_weave.metadata(&key), from_bake.metadata(&key));
        assert!(a.is_some(), "{key} missing");
        assert_eq!(a, b, "{key}");
    }
}

/// With no `--cache-dir`, F is cached under `$XDG_CACHE_HOME/weavelight`, not in the folder
/// the user stands in; a second run reads it from there; `--cache-max-mb 0` turns it off.
#[test]
fn f_is_cached_where_caches_belong() {
    let home = tempfile::tempdir().unwrap();
    let xdg = home.path().join("xdg");
    let bake = |extra: &[&str]| {
        let run = common::weavelight(&home)
            .env_remove("WEAVELIGHT_CACHE_DIR")
            .env("XDG_CACHE_HOME", &xdg)
            .args(["--quiet", "bake", BASKET, "--out", "b.bake", "--json"])
            .args(COARSE)
            .args(extra)
            .output()
            .unwrap();
        succeeded(&run)
    };
    let cached = |json: &serde_json::Value| json["bssrdf"][0]["cached"].as_bool().unwrap();
    let first = bake(&[]);
    assert!(!cached(&first));
    assert_eq!(first["cache_dir"], xdg.join("weavelight").to_str().unwrap());
    let files: Vec<_> = std::fs::read_dir(xdg.join("weavelight"))
        .unwrap()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    // One material: its F, and its F without single scattering for the sun's gather.
    assert!(
        files.len() == 2 && files.iter().all(|f| f.starts_with("bssrdf-")),
        "{files:?}"
    );
    assert!(!home.path().join(".weavelight-cache").exists());
    assert!(cached(&bake(&[])));
    let off = bake(&["--cache-max-mb", "0"]);
    assert!(!cached(&off) && off["cache_dir"].is_null());
}
