//! A catalogue's bake through the real CLI, without a batch system: the plan, its units run one
//! by one (with another thread count and F cache than the single-machine bake, the suns split
//! across units) and the merge write byte for byte the files of `bake --catalogue` and of a
//! plain `bake WEAVE`; a missing unit is named, a finished one is not baked again, a weave
//! changed since the plan is refused. Coarse settings, so the whole file takes seconds.

mod common;

use std::path::Path;
use std::process::Output;

/// Two fabrics, one place, two dates × three times (one date's 3 suns split into units of 2).
const CATALOGUE: &str = r#"
[bake]
backend = "obvhs-segments"
photons = 64
l3_rays = 2
seed = 7
uv_spacing_mm = 0.08

[suns]
dates = ["2026-06-21", "2026-03-20"]
times = ["12:00"]
ranges = [{ from = "13:00", to = "14:00", every = "01:00" }]

[[place]]
name = "moscow"
lat = 55.7558
lon = 37.6173
utc_offset = 3

[[fabric]]
weave = "weaves/twill-2-2.toml"
[[fabric]]
weave = "weaves/basket-2.toml"
name = "basket"
"#;

fn setup() -> tempfile::TempDir {
    let home = tempfile::tempdir().unwrap();
    let weaves = home.path().join("weaves");
    std::fs::create_dir(&weaves).unwrap();
    for w in ["twill-2-2.toml", "basket-2.toml"] {
        std::fs::copy(
            Path::new(env!("CARGO_MANIFEST_DIR")).join("weaves").join(w),
            weaves.join(w),
        )
        .unwrap();
    }
    std::fs::write(home.path().join("catalogue.toml"), CATALOGUE).unwrap();
    home
}

fn run(home: &tempfile::TempDir, args: &[&str], cache: &str) -> Output {
    common::weavelight(home)
        .args(args)
        .env("WEAVELIGHT_CACHE_DIR", home.path().join(cache))
        .output()
        .unwrap()
}

fn ok(out: Output) -> String {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).unwrap()
}

const FILES: [&str; 4] = [
    "twill-2-2/moscow-2026-06-21.bake",
    "twill-2-2/moscow-2026-03-20.bake",
    "basket/moscow-2026-06-21.bake",
    "basket/moscow-2026-03-20.bake",
];

#[test]
fn plan_units_and_merge_equal_the_single_machine_bake_byte_for_byte() {
    let home = setup();
    let h = home.path();
    ok(run(
        &home,
        &[
            "bake",
            "--catalogue",
            "catalogue.toml",
            "--out",
            "single",
            "--threads",
            "1",
        ],
        "cache-single",
    ));
    let plan = ok(run(
        &home,
        &[
            "bake",
            "--plan",
            "./catalogue.toml",
            "--out",
            "plan.json",
            "--suns-per-unit",
            "2",
            "--json",
        ],
        "cache-plan",
    ));
    let summary: serde_json::Value = serde_json::from_str(&plan).unwrap();
    // 2 fabrics × 2 dates, 3 suns each in units of 2 and 1.
    assert_eq!(summary["units"], 8, "{summary}");
    assert_eq!(summary["task"]["array"], "0-7");

    for unit in 0..8 {
        let u = unit.to_string();
        ok(run(
            &home,
            &[
                "bake",
                "--plan",
                "plan.json",
                "--unit",
                &u,
                "--out",
                "dist",
                "--threads",
                "2",
            ],
            "cache-units",
        ));
        if unit == 6 {
            // Unit 7 not run yet: the merge names it and writes what is complete.
            let out = run(
                &home,
                &["bake", "--merge", "plan.json", "--out", "dist", "--json"],
                "c",
            );
            assert_eq!(out.status.code(), Some(3));
            let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            assert_eq!(report["resubmit_array"], "7");
            assert_eq!(report["bad_units"][0]["status"], "missing");
            assert_eq!(report["incomplete"].as_array().unwrap().len(), 1);
            let stderr = String::from_utf8_lossy(&out.stderr);
            assert!(
                stderr.contains(
                    "unit 7 (basket × moscow 2026-03-20, 14:00–14:00 (1 sun positions)): missing"
                ),
                "{stderr}"
            );
        }
    }
    let again = ok(run(
        &home,
        &[
            "bake",
            "--plan",
            "plan.json",
            "--unit",
            "3",
            "--out",
            "dist",
            "--json",
        ],
        "cache-units",
    ));
    assert!(again.contains("\"status\":\"done\""), "{again}");
    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "dist"],
        "c",
    ));
    let merged: Vec<Vec<u8>> = FILES
        .iter()
        .map(|f| std::fs::read(h.join("dist").join(f)).unwrap())
        .collect();
    // The same merge spread over tasks, one per bake file (the files removed first).
    for f in FILES {
        std::fs::remove_file(h.join("dist").join(f)).unwrap();
    }
    for i in 0..4 {
        let i = i.to_string();
        let args = [
            "bake",
            "--merge",
            "plan.json",
            "--merge-file",
            &i,
            "--out",
            "dist",
        ];
        ok(run(&home, &args, "c"));
    }

    for (f, merged) in FILES.iter().zip(merged) {
        let single = std::fs::read(h.join("single").join(f)).unwrap();
        let by_file = std::fs::read(h.join("dist").join(f)).unwrap();
        assert!(single == by_file, "{f}: the merge by file differs");
        assert!(
            single == merged,
            "{f}: merged and single-machine bakes differ"
        );
    }

    // The same file as a plain `weavelight bake` of that weave and day.
    let weave = h.join("weaves/twill-2-2.toml");
    ok(run(
        &home,
        &[
            "bake",
            weave.to_str().unwrap(),
            "--date",
            "2026-03-20",
            "--times",
            "12:00,13:00,14:00",
            "--backend",
            "obvhs-segments",
            "--photons",
            "64",
            "--l3-rays",
            "2",
            "--seed",
            "7",
            "--uv-spacing",
            "0.08",
            "--out",
            "plain.bake",
        ],
        "cache-plain",
    ));
    assert!(
        std::fs::read(h.join("plain.bake")).unwrap()
            == std::fs::read(h.join("single/twill-2-2/moscow-2026-03-20.bake")).unwrap(),
        "bake --catalogue differs from a plain bake of the same weave and day"
    );
}

#[test]
fn a_weave_changed_since_the_plan_is_refused_by_name() {
    let home = setup();
    ok(run(
        &home,
        &["bake", "--plan", "catalogue.toml", "--out", "plan.json"],
        "c",
    ));
    let weave = home.path().join("weaves/basket-2.toml");
    let mut text = std::fs::read_to_string(&weave).unwrap();
    text.push_str("\n# edited\n");
    std::fs::write(&weave, text).unwrap();
    // Units of basket (fabric 2): 2 and 3.
    let out = run(
        &home,
        &["bake", "--plan", "plan.json", "--unit", "2", "--out", "d"],
        "c",
    );
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("weaves/basket-2.toml: changed since the plan"),
        "{stderr}"
    );
    assert!(!home.path().join("d/units/unit-000002.bake").exists());
    // The failed unit leaves its reason for the merge.
    let out = run(&home, &["bake", "--merge", "plan.json", "--out", "d"], "c");
    assert!(!out.status.success());
}

#[test]
fn bad_input_is_a_clear_error() {
    let home = setup();
    let cases: [(&[&str], &str); 5] = [
        (
            &["bake", "--merge", "plan.json", "--unit", "1", "--out", "d"],
            "cannot be used with",
        ),
        (
            &["bake", "--plan", "plan.json", "--unit", "0", "--out", "d"],
            "plan.json: No such file",
        ),
        (
            &["bake", "--catalogue", "weaves/basket-2.toml", "--out", "d"],
            "weaves/basket-2.toml:",
        ),
        (
            &[
                "bake",
                "--plan",
                "catalogue.toml",
                "--unit",
                "0",
                "--out",
                "d",
            ],
            "not a weavelight bake plan",
        ),
        (
            &[
                "bake",
                "--catalogue",
                "catalogue.toml",
                "--times",
                "12:00",
                "--out",
                "d",
            ],
            "cannot be used with",
        ),
    ];
    for (args, expected) in cases {
        let out = run(&home, args, "c");
        assert!(!out.status.success(), "{args:?}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
    }
    ok(run(
        &home,
        &["bake", "--plan", "catalogue.toml", "--out", "plan.json"],
        "c",
    ));
    let out = run(
        &home,
        &["bake", "--plan", "plan.json", "--unit", "9", "--out", "d"],
        "c",
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("unit 9: the plan plan.json has 4 units (0 to 3)"),
        "{stderr}"
    );
}

#[test]
fn concurrent_units_share_one_f_cache_without_races() {
    let home = setup();
    // One weave under two names: two units needing the same F, run at once on an empty cache.
    std::fs::write(
        home.path().join("twice.toml"),
        "[bake]\nbackend = \"obvhs-segments\"\nphotons = 64\nl3_rays = 1\nuv_spacing_mm = 0.1\n\
         [suns]\ntimes = [\"12:00\"]\n\
         [[fabric]]\nweave = \"weaves/basket-2.toml\"\nname = \"a\"\n\
         [[fabric]]\nweave = \"weaves/basket-2.toml\"\nname = \"b\"\n",
    )
    .unwrap();
    ok(run(
        &home,
        &["bake", "--plan", "twice.toml", "--out", "plan.json"],
        "c",
    ));
    let tasks: Vec<_> = ["0", "1"]
        .into_iter()
        .map(|u| {
            common::weavelight(&home)
                .args([
                    "bake",
                    "--plan",
                    "plan.json",
                    "--unit",
                    u,
                    "--out",
                    "d",
                    "--threads",
                    "1",
                ])
                .env("WEAVELIGHT_CACHE_DIR", home.path().join("shared"))
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for t in tasks {
        let out = t.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let cache: Vec<String> = std::fs::read_dir(home.path().join("shared"))
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    // One F, complete, no temporary left behind.
    assert_eq!(cache.len(), 1, "{cache:?}");
    assert!(cache[0].starts_with("bssrdf-") && cache[0].ends_with(".safetensors"));
    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "d"],
        "c",
    ));
    let a = std::fs::read(home.path().join("d/a/moscow-2026-06-21.bake")).unwrap();
    let b = std::fs::read(home.path().join("d/b/moscow-2026-06-21.bake")).unwrap();
    assert!(a == b, "the same weave and suns gave two different files");
}
