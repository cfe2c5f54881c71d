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
sky_rays = 2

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
            "--sky-rays",
            "2",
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
        "[bake]\nbackend = \"obvhs-segments\"\nphotons = 64\nl3_rays = 1\nuv_spacing_mm = 0.1\nsky = false\n\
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
    // One material's two F (its own, and without single scattering for the sun's gather),
    // complete, no temporary left behind.
    assert_eq!(cache.len(), 2, "{cache:?}");
    assert!(
        cache
            .iter()
            .all(|f| f.starts_with("bssrdf-") && f.ends_with(".safetensors"))
    );
    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "d"],
        "c",
    ));
    let a = std::fs::read(home.path().join("d/a/moscow-2026-06-21.bake")).unwrap();
    let b = std::fs::read(home.path().join("d/b/moscow-2026-06-21.bake")).unwrap();
    assert!(a == b, "the same weave and suns gave two different files");
}

/// One fabric, one date × 4 suns (12:00, 13:00, 16:00, 19:00): with `--suns-per-unit 2
/// --max-unit-yarns 6`, 2 runs of suns; the first in 3 ranges of the 16 yarns its suns bake
/// (6, 5, 5), the second in 5 ranges of the 28 that the low 19:00 sun bakes (16:00 bakes
/// fewer, so its last ranges hold fewer yarns or none).
const SPLIT_CATALOGUE: &str = r#"
[bake]
backend = "obvhs-segments"
photons = 64
l3_rays = 2
seed = 7
uv_spacing_mm = 0.08
sky_rays = 2

[suns]
dates = ["2026-06-21"]
times = ["12:00"]
ranges = [{ from = "13:00", to = "19:00", every = "03:00" }]

[[place]]
name = "moscow"
lat = 55.7558
lon = 37.6173
utc_offset = 3

[[fabric]]
weave = "weaves/twill-2-2.toml"
"#;

const SPLIT_FILE: &str = "twill-2-2/moscow-2026-06-21.bake";

fn unit_args<'a>(unit: &'a str, out: &'a str, threads: &'a str) -> [&'a str; 9] {
    [
        "bake",
        "--plan",
        "plan.json",
        "--unit",
        unit,
        "--out",
        out,
        "--threads",
        threads,
    ]
}

/// A split plan of [`SPLIT_CATALOGUE`] in a fresh home, with its parsed JSON.
fn split_plan() -> (tempfile::TempDir, serde_json::Value) {
    let home = setup();
    std::fs::write(home.path().join("split.toml"), SPLIT_CATALOGUE).unwrap();
    let args = [
        "bake",
        "--plan",
        "split.toml",
        "--out",
        "plan.json",
        "--suns-per-unit",
        "2",
        "--max-unit-yarns",
        "6",
    ];
    ok(run(&home, &args, "c"));
    let plan = std::fs::read_to_string(home.path().join("plan.json")).unwrap();
    (home, serde_json::from_str(&plan).unwrap())
}

#[test]
fn a_fabric_split_by_yarn_ranges_merges_to_the_single_machine_bake_byte_for_byte() {
    let (home, plan) = split_plan();
    let h = home.path();
    ok(run(
        &home,
        &[
            "bake",
            "--catalogue",
            "split.toml",
            "--out",
            "single",
            "--threads",
            "1",
        ],
        "cache-single",
    ));

    // 2 runs of suns: 3 ranges tiling the first run's 16 baked yarns, 5 the second's 28 (the
    // 19:00 sun's; each sun's classes are found at its own reach).
    assert_eq!(plan["bakes"][0]["baked_yarns"], 28);
    let units = plan["units"].as_array().unwrap();
    let layout: Vec<(u64, u64, u64, u64, u64)> = units
        .iter()
        .map(|u| {
            let f = |k: &str| u[k].as_u64().unwrap();
            let yarns = (f("first_yarn"), f("yarns"));
            (
                f("first_sun"),
                f("suns"),
                f("baked_yarns"),
                yarns.0,
                yarns.1,
            )
        })
        .collect();
    let first = [(0, 6), (6, 5), (11, 5)].map(|(y, n)| (0, 2, 16, y, n));
    let second = [(0, 6), (6, 6), (12, 6), (18, 5), (23, 5)].map(|(y, n)| (2, 2, 28, y, n));
    assert_eq!(layout, [&first[..], &second[..]].concat());
    assert_eq!(plan["totals"]["fabric_suns"], 4);
    // A range pays S and L2 of every yarn and L3 of its own: the 6-yarn range costs more.
    let cost = |i: usize| units[i]["core_seconds"].as_f64().unwrap();
    assert!(cost(0) > cost(1), "{} vs {}", cost(0), cost(1));

    for unit in 0..7 {
        let u = unit.to_string();
        let threads = if unit % 2 == 0 { "2" } else { "1" };
        ok(run(&home, &unit_args(&u, "dist", threads), "cache-units"));
    }
    assert!(h.join("dist/units/unit-000000.part").exists());
    assert!(!h.join("dist/units/unit-000000.bake").exists());

    // Unit 7 (the last range of the second run) not run yet: the merge names it.
    let out = run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "dist", "--json"],
        "c",
    );
    assert_eq!(out.status.code(), Some(3));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["resubmit_array"], "7");
    assert_eq!(report["bad_units"][0]["status"], "missing");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains(
            "unit 7 (twill-2-2 × moscow 2026-06-21, 16:00–19:00 (2 sun positions), \
             baked yarns 23–27 of 28): missing"
        ),
        "{stderr}"
    );
    assert!(!h.join("dist").join(SPLIT_FILE).exists());
    ok(run(&home, &unit_args("7", "dist", "2"), "cache-units"));

    // A finished range is not baked again: its part is left as it was.
    let part = h.join("dist/units/unit-000003.part");
    let before = (
        std::fs::read(&part).unwrap(),
        std::fs::metadata(&part).unwrap().modified().unwrap(),
    );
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
    let after = (
        std::fs::read(&part).unwrap(),
        std::fs::metadata(&part).unwrap().modified().unwrap(),
    );
    assert!(before == after, "a finished unit was written again");

    // The thread count does not change a part's bytes.
    for threads in ["1", "2"] {
        ok(run(&home, &unit_args("1", threads, threads), "cache-units"));
    }
    let one = std::fs::read(h.join("1/units/unit-000001.part")).unwrap();
    let two = std::fs::read(h.join("2/units/unit-000001.part")).unwrap();
    assert!(one == two, "--threads 1 and 2 wrote different parts");
    assert!(one == std::fs::read(h.join("dist/units/unit-000001.part")).unwrap());

    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "dist"],
        "c",
    ));
    let single = std::fs::read(h.join("single").join(SPLIT_FILE)).unwrap();
    let merged = std::fs::read(h.join("dist").join(SPLIT_FILE)).unwrap();
    assert!(
        single == merged,
        "the merged yarn ranges differ from the single-machine bake"
    );
    // The same plan without the yarn split merges to the same bytes too.
    std::fs::write(h.join("plan.json"), "").unwrap();
    ok(run(
        &home,
        &[
            "bake",
            "--plan",
            "split.toml",
            "--out",
            "plan.json",
            "--suns-per-unit",
            "2",
        ],
        "c",
    ));
    let whole: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(h.join("plan.json")).unwrap()).unwrap();
    assert_eq!(whole["units"].as_array().unwrap().len(), 2);
    assert_eq!(whole["units"][0]["yarns"], 16);
    // A range keeps one sun of every yarn and its own tables: less than all yarns × 2 suns.
    let memory = |u: &serde_json::Value| u["memory_mb"].as_f64().unwrap();
    assert!(memory(&units[0]) < memory(&whole["units"][0]));
    assert!(cost(0) < whole["units"][0]["core_seconds"].as_f64().unwrap());
    for unit in ["0", "1"] {
        ok(run(&home, &unit_args(unit, "whole", "2"), "cache-units"));
    }
    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "whole"],
        "c",
    ));
    assert!(single == std::fs::read(h.join("whole").join(SPLIT_FILE)).unwrap());
}

#[test]
fn a_damaged_or_foreign_part_is_named_by_the_merge() {
    let (home, _) = split_plan();
    let h = home.path();
    for unit in 0..8 {
        ok(run(&home, &unit_args(&unit.to_string(), "d", "2"), "c"));
    }
    let part = |i: usize| h.join(format!("d/units/unit-00000{i}.part"));
    // Unit 1 damaged (one byte of its tables flipped), unit 4 holding unit 3's range.
    let mut bytes = std::fs::read(part(1)).unwrap();
    let last = bytes.len() - 1;
    bytes[last] ^= 0x40;
    std::fs::write(part(1), bytes).unwrap();
    std::fs::copy(part(3), part(4)).unwrap();
    let out = run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "d", "--json"],
        "c",
    );
    assert_eq!(out.status.code(), Some(3));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["resubmit_array"], "1,4", "{report}");
    let bad = report["bad_units"].as_array().unwrap();
    assert!(bad.iter().all(|b| b["status"] == "failed"), "{report}");
    let reason = |i: usize| bad[i]["reason"].as_str().unwrap().to_owned();
    assert!(reason(0).contains("checksum mismatch"), "{}", reason(0));
    assert!(
        reason(1).contains("made for another plan") && reason(1).contains("baked-yarns:6..12"),
        "{}",
        reason(1)
    );
    assert!(!h.join("d").join(SPLIT_FILE).exists());
    // Running the damaged units again repairs them, and the merge writes the file.
    for unit in ["1", "4"] {
        let out = ok(run(&home, &unit_args(unit, "d", "2"), "c"));
        assert!(out.contains("wrote"), "{out}");
    }
    ok(run(
        &home,
        &["bake", "--merge", "plan.json", "--out", "d"],
        "c",
    ));
    assert!(h.join("d").join(SPLIT_FILE).exists());
}

#[test]
fn a_plan_whose_yarn_ranges_do_not_tile_the_baked_yarns_is_refused() {
    let (home, plan) = split_plan();
    // A gap (unit 1 starts a yarn late), an overlap (unit 1 a yarn longer), a range past the
    // baked yarns, an empty range, a range of the second run with the first run's suns.
    let in_order = "bake 0: its units do not cover its suns and baked yarns in order";
    let edits: [(&str, usize, &str, i64, &str); 5] = [
        ("a gap", 1, "first_yarn", 7, in_order),
        ("an overlap", 1, "yarns", 6, in_order),
        (
            "past the end",
            2,
            "yarns",
            6,
            "unit 2: not a range of its run's 16 baked yarns",
        ),
        ("empty", 2, "yarns", 0, "unit 2: no yarns"),
        ("another run", 4, "first_sun", 0, in_order),
    ];
    for (what, unit, field, value, reason) in edits {
        let mut edited = plan.clone();
        edited["units"][unit][field] = value.into();
        std::fs::write(home.path().join("plan.json"), edited.to_string()).unwrap();
        let out = run(&home, &unit_args("0", "d", "1"), "c");
        assert!(!out.status.success(), "{what}");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(
            stderr.contains("not a weavelight bake plan")
                && stderr.contains(reason)
                && !stderr.contains("panicked"),
            "{what}: {stderr}"
        );
    }
}
