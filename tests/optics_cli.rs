//! The real binary: `walk … --json` and `bake-bssrdf`, and their refusals.

mod common;

use weavelight::optics::store;

fn weavelight(args: &[&str]) -> std::process::Output {
    common::run(args)
}

fn json(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is one JSON object")
}

#[test]
fn walk_slab_json_has_the_fields_and_the_tables_values() {
    let out = weavelight(&[
        "walk",
        "slab",
        "--albedo",
        "0.9",
        "--g",
        "0.75",
        "--tau",
        "1",
        "--thickness",
        "2",
        "--incident",
        "0,0",
        "--photons",
        "200000",
        "--seed",
        "3",
        "--json",
    ]);
    let v = json(&out);
    let num = |k: &str| {
        v[k].as_f64()
            .unwrap_or_else(|| panic!("field {k} missing: {v}"))
    };
    for k in [
        "reflectance",
        "reflectance_se",
        "transmittance",
        "transmittance_se",
        "absorbed",
        "absorbed_se",
        "mean_path_length_mm",
        "mean_path_length_se",
        "mean_scattering_events",
    ] {
        assert!(num(k).is_finite() && num(k) >= 0.0, "{k}");
    }
    assert!((num("reflectance") - 0.09739).abs() < 4.0 * num("reflectance_se"));
    assert!((num("transmittance") - 0.66096).abs() < 4.0 * num("transmittance_se"));
    let total = num("reflectance") + num("transmittance") + num("absorbed");
    assert!((total - 1.0).abs() < 1e-9);
}

#[test]
fn walk_cylinder_rgb_reports_arrays_and_no_transmittance() {
    let v = json(&weavelight(&[
        "walk",
        "cylinder",
        "--albedo-rgb",
        "0.9,0.5,0.1",
        "--tau",
        "4",
        "--radius",
        "0.2",
        "--lambertian",
        "--n",
        "1.5",
        "--photons",
        "20000",
        "--json",
    ]));
    let r: Vec<f64> = serde_json::from_value(v["reflectance"].clone()).unwrap();
    let t: Vec<f64> = serde_json::from_value(v["transmittance"].clone()).unwrap();
    assert_eq!(t, vec![0.0; 3]);
    assert!(r[0] > r[1] && r[1] > r[2], "{r:?}");
}

#[test]
fn walk_refuses_bad_input_with_reasons() {
    for (args, needle) in [
        (vec!["walk", "slab", "--tau", "-1"], "τ"),
        (vec!["walk", "cylinder", "--radius", "0"], "radius"),
        (
            vec!["walk", "slab", "--albedo-rgb", "0.5,0.5"],
            "3 comma-separated",
        ),
        (vec!["walk", "slab", "--albedo", "1.2"], "albedo"),
        (vec!["walk", "slab", "--incident", "90,0"], "90"),
        (vec!["walk", "slab", "--radius", "1"], "--thickness"),
    ] {
        let out = weavelight(&args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(
            !out.status.success() && err.contains(needle),
            "{args:?}: {err}"
        );
    }
}

#[test]
fn bake_bssrdf_writes_a_file_that_loads_and_is_not_reused_for_other_parameters() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("yarn.safetensors");
    let p = path.to_str().unwrap();
    let small = [
        "--theta-l",
        "2",
        "--phi-l",
        "4",
        "--theta-v",
        "2",
        "--phi-v",
        "4",
        "--du",
        "4",
        "--dv",
        "4",
    ];
    let run = |extra: &[&str]| {
        let mut args = vec![
            "--quiet",
            "bake-bssrdf",
            "--output",
            p,
            "--photons",
            "4000",
            "--json",
        ];
        args.extend_from_slice(&small);
        args.extend_from_slice(extra);
        json(&weavelight(&args))
    };
    let v = run(&[]);
    assert_eq!(v["reused"], false);
    assert!(v["max_energy_error"].as_f64().unwrap() < 1e-5, "{v}");
    let grid = store::load(&path).unwrap();
    assert_eq!(grid.dims(), [2, 4, 2, 4, 4, 4, 3]);
    assert_eq!(grid.params.photons_per_direction, 4000);
    assert_eq!(grid.params.radius_mm, 0.2);
    // The same parameters: reused. Another seed: baked anew, and the file says so.
    assert_eq!(run(&[])["reused"], true);
    assert_eq!(run(&["--seed", "9"])["reused"], false);
    assert_eq!(store::load(&path).unwrap().params.seed, 9);
    // A damaged file is not reused either.
    let mut bytes = std::fs::read(&path).unwrap();
    bytes.truncate(bytes.len() - 10);
    std::fs::write(&path, &bytes).unwrap();
    assert_eq!(run(&["--seed", "9"])["reused"], false);
    assert!(store::load(&path).is_ok());
}
