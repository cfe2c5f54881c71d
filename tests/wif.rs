//! WIF import against the drafts in `tests/data/wif` (copied from `shared/data/wif`).
//!
//! Each good draft is checked against an independent drawdown: a deliberately simple reading of
//! the raw sections written here, not the importer's code — which shafts each warp end is on,
//! which shafts rise on each pick, hence which yarn is on top at every crossing. That is compared
//! with the importer's over/under matrix and with the heights of the control points of the
//! fabric it builds. Each bad draft must be refused with an error naming its defect.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use weavelight::weave::{self, Fabric, WeaveError, YarnSet};

fn data(dir: &str) -> Vec<PathBuf> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/wif")
        .join(dir);
    let mut files: Vec<PathBuf> = std::fs::read_dir(&root)
        .unwrap_or_else(|e| panic!("{}: {e}", root.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "wif"))
        .collect();
    files.sort();
    files
}

/// Section (lower case) → key (lower case) → value: the minimum needed for a drawdown.
fn sections(path: &Path) -> HashMap<String, HashMap<String, String>> {
    let text = String::from_utf8_lossy(&std::fs::read(path).unwrap()).into_owned();
    let mut out: HashMap<String, HashMap<String, String>> = HashMap::new();
    let mut current = String::new();
    for line in text.lines().map(str::trim) {
        if line.starts_with('[') && line.ends_with(']') {
            current = line[1..line.len() - 1].trim().to_lowercase();
            out.entry(current.clone()).or_default();
        } else if let Some((k, v)) = line.split_once('=') {
            if let Some(s) = out.get_mut(&current) {
                s.insert(k.trim().to_lowercase(), v.trim().to_owned());
            }
        }
    }
    out
}

fn numbers(v: Option<&String>) -> Vec<usize> {
    v.map(|v| {
        v.split(',')
            .filter_map(|x| x.trim().parse().ok())
            .filter(|&x| x > 0)
            .collect()
    })
    .unwrap_or_default()
}

/// `over[pick][end]`: true when the warp end is on top, computed from the raw sections.
fn reference_drawdown(s: &HashMap<String, HashMap<String, String>>) -> Vec<Vec<bool>> {
    let count = |set: &str| s[set]["threads"].parse::<usize>().unwrap();
    let (ends, picks) = (count("warp"), count("weft"));
    let empty = HashMap::new();
    let section = |name: &str| s.get(name).unwrap_or(&empty);
    let rising = section("weaving")
        .get("rising shed")
        .is_none_or(|v| matches!(v.to_lowercase().as_str(), "true" | "yes" | "1" | "on"));
    (1..=picks)
        .map(|pick| {
            let raised: Vec<usize> = if s.contains_key("liftplan") {
                numbers(section("liftplan").get(&pick.to_string()))
            } else {
                numbers(section("treadling").get(&pick.to_string()))
                    .into_iter()
                    .flat_map(|t| numbers(section("tieup").get(&t.to_string())))
                    .collect()
            };
            (1..=ends)
                .map(|end| {
                    let shafts = numbers(section("threading").get(&end.to_string()));
                    let lifted = shafts.iter().any(|sh| raised.contains(sh));
                    lifted == rising
                })
                .collect()
        })
        .collect()
}

/// Spacing of every thread of `set` in mm, from the raw sections.
fn reference_spacing(s: &HashMap<String, HashMap<String, String>>, set: &str) -> Vec<f64> {
    let main = &s[set];
    let unit = match main["units"].to_lowercase().as_str() {
        "centimeters" => 10.0,
        "inches" => 25.4,
        "decipoints" => 25.4 / 720.0,
        u => panic!("unit {u}"),
    };
    let n: usize = main["threads"].parse().unwrap();
    let per_thread = s.get(&format!("{set} spacing"));
    (1..=n)
        .map(|k| {
            let v = per_thread
                .and_then(|p| p.get(&k.to_string()))
                .filter(|v| !v.is_empty())
                .unwrap_or(&main["spacing"]);
            v.parse::<f64>().unwrap() * unit
        })
        .collect()
}

/// The z of `yarn`'s control point nearest to `along` (x for warp, y for weft).
fn height_at(fabric: &Fabric, set: YarnSet, index: usize, along: f64) -> f64 {
    let yarn = fabric
        .yarns
        .iter()
        .find(|y| y.set == set && y.index == index)
        .unwrap();
    let coordinate = |p: &glam::DVec3| if set == YarnSet::Warp { p.x } else { p.y };
    let p = yarn
        .control_points
        .iter()
        .min_by(|a, b| {
            (coordinate(a) - along)
                .abs()
                .total_cmp(&(coordinate(b) - along).abs())
        })
        .unwrap();
    assert!(
        (coordinate(p) - along).abs() < 1e-9,
        "a control point at every crossing"
    );
    p.z
}

#[test]
fn good_drafts_import_with_the_reference_drawdown_and_heights() {
    let files = data("good");
    assert_eq!(files.len(), 11);
    for path in files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let raw = sections(&path);
        let expected = reference_drawdown(&raw);
        let draft = weave::read_wif(&path).unwrap_or_else(|e| panic!("{name}: {e}"));
        let interlacing = draft.interlacing();
        let (ends, picks) = (interlacing.ends(), interlacing.picks());
        assert_eq!((picks, ends), (expected.len(), expected[0].len()), "{name}");
        for (i, row) in expected.iter().enumerate() {
            for (j, &over) in row.iter().enumerate() {
                assert_eq!(
                    interlacing.warp_over(i, j),
                    over,
                    "{name}: pick {i}, end {j}"
                );
            }
        }

        let loaded = weave::load_with_warnings(&path).unwrap();
        let fabric = &loaded.fabric;
        assert_eq!(
            (fabric.count(YarnSet::Warp), fabric.count(YarnSet::Weft)),
            (ends, picks)
        );
        // Axis positions follow the spacings (with their units) thread by thread.
        let centres = |spacing: Vec<f64>| {
            let mut start = 0.0;
            spacing
                .iter()
                .map(|s| {
                    let c = start + s / 2.0;
                    start += s;
                    c
                })
                .collect::<Vec<_>>()
        };
        let warp_y = centres(reference_spacing(&raw, "warp"));
        let weft_x = centres(reference_spacing(&raw, "weft"));
        for y in fabric.yarns.iter() {
            let across = if y.set == YarnSet::Warp {
                warp_y[y.index]
            } else {
                weft_x[y.index]
            };
            let coordinate = |p: &glam::DVec3| if y.set == YarnSet::Warp { p.y } else { p.x };
            assert!(
                y.control_points
                    .iter()
                    .all(|p| (coordinate(p) - across).abs() < 1e-9),
                "{name}"
            );
        }
        // Large drafts: every crossing of a sample of ends; small ones: all of them.
        let step = if ends > 50 { 37 } else { 1 };
        for j in (0..ends).step_by(step) {
            for (i, row) in expected.iter().enumerate() {
                let warp_z = height_at(fabric, YarnSet::Warp, j, weft_x[i]);
                let weft_z = height_at(fabric, YarnSet::Weft, i, warp_y[j]);
                assert_eq!(warp_z > 0.0, row[j], "{name}: warp end {j} at pick {i}");
                assert_eq!(weft_z > 0.0, !row[j], "{name}: weft pick {i} at end {j}");
                let (rw, rf) = (
                    fabric.yarns[j].section.half_height(),
                    fabric.yarns[ends + i].section.half_height(),
                );
                assert!(
                    ((warp_z - weft_z).abs() - (rw + rf)).abs() < 1e-9,
                    "{name}: touching"
                );
            }
        }
        // After the importer's scaling, no warning about overlaps or tight crossings remains.
        assert!(
            !loaded
                .warnings
                .iter()
                .any(|w| w.contains("neighbouring yarns overlap") || w.contains("too close")),
            "{name}: {:?}",
            loaded.warnings
        );
    }
}

#[test]
fn colours_map_per_thread_with_the_default_for_missing_entries() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/wif/good/treadles with defaults.wif");
    let draft = weave::read_wif(&path).unwrap();
    // [WARP] Color=3; [WARP COLORS] 2=4, 4= (empty: default), 5=2.
    assert_eq!(
        draft.warp.colour,
        [Some(3), Some(4), Some(3), Some(3), Some(2)]
    );
    assert_eq!(draft.colours[&4], [0.0, 0.0, 1.0]);
    // [WEFT] Color=8; [WEFT COLORS] 2= , 3=10, 5=7.
    assert_eq!(
        draft.weft.colour,
        [Some(8), Some(8), Some(10), Some(8), Some(7), Some(8)]
    );
    let fabric = weave::load(&path).unwrap();
    let distinct = [2, 3, 4, 7, 8, 10].len();
    assert_eq!(
        fabric.materials.len(),
        distinct,
        "one material per colour used"
    );
    let blue = fabric
        .materials
        .iter()
        .find(|m| m.name.starts_with("colour 4 "))
        .unwrap();
    assert!(
        blue.albedo[2] > 0.99 && blue.albedo[0] < 1e-3,
        "{:?}",
        blue.albedo
    );
}

/// `(file, what the error must name)`: section and key, and the defect.
const BAD: &[(&str, &[&str])] = &[
    (
        "default warp color too big.wif",
        &["[WARP] Color", "colour 11 is not in the [COLOR TABLE]"],
    ),
    (
        "default warp color too small.wif",
        &["[WARP] Color", "colour 0 is not in the [COLOR TABLE]"],
    ),
    (
        "default weft color too big.wif",
        &["[WEFT] Color", "colour 11 is not in the [COLOR TABLE]"],
    ),
    (
        "default weft color too small.wif",
        &["[WEFT] Color", "colour 0 is not in the [COLOR TABLE]"],
    ),
    ("missing liftplan.wif", &["[LIFTPLAN]", "missing section"]),
    ("missing tieup.wif", &["[TIEUP]", "missing section"]),
    ("missing treadling.wif", &["[TREADLING]", "missing section"]),
    (
        "missing_color_table_warp.wif",
        &["[WARP] Color", "no [COLOR TABLE]"],
    ),
    (
        "missing_color_table_weft.wif",
        &["Color", "no [COLOR TABLE]"],
    ),
    (
        "too many treadles in treadline.wif",
        &["[TREADLING] 1", "treadle 7 does not exist", "Treadles=6"],
    ),
    // These two files' names say warp, their defect is in the weft colours (and vice versa).
    (
        "warp_color too big.wif",
        &["[WEFT COLORS] 6", "colour 11 is not in the [COLOR TABLE]"],
    ),
    (
        "warp_color too small.wif",
        &["[WARP COLORS] 1", "colour 0 is not in the [COLOR TABLE]"],
    ),
    (
        "weft_color too big.wif",
        &["[WEFT COLORS] 1", "colour 11 is not in the [COLOR TABLE]"],
    ),
    (
        "weft_color too small.wif",
        &["[WARP COLORS] 4", "colour 0 is not in the [COLOR TABLE]"],
    ),
];

/// 1-based line of the first line equal to `entry` after the line `[section]`.
fn line_of(path: &Path, section: &str, entry: &str) -> usize {
    let text = std::fs::read_to_string(path).unwrap();
    let lines: Vec<&str> = text.lines().map(str::trim).collect();
    let start = lines.iter().position(|l| *l == section).unwrap();
    start + 1 + lines[start..].iter().position(|l| *l == entry).unwrap()
}

#[test]
fn bad_drafts_are_refused_naming_their_defect() {
    let files = data("bad");
    assert_eq!(files.len(), BAD.len());
    for path in &files {
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        let (_, needles) = BAD
            .iter()
            .find(|(f, _)| *f == name)
            .unwrap_or_else(|| panic!("no expectation for {name}"));
        let err = weave::load(path).expect_err(&name);
        assert!(matches!(err, WeaveError::Wif { .. }), "{name}: {err:?}");
        let message = err.to_string();
        assert!(
            message.starts_with(&path.display().to_string()),
            "{message}"
        );
        for needle in *needles {
            assert!(
                message.contains(needle),
                "{name}: {message:?} lacks {needle:?}"
            );
        }
    }
    // The line is the offending entry's.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/wif/bad");
    for (file, section, entry) in [
        (
            "too many treadles in treadline.wif",
            "[TREADLING]",
            "1=1,6,7",
        ),
        ("warp_color too big.wif", "[WEFT COLORS]", "6=11"),
        ("default weft color too small.wif", "[WEFT]", "Color=0"),
    ] {
        let path = dir.join(file);
        let line = line_of(&path, section, entry);
        let message = weave::load(&path).unwrap_err().to_string();
        assert!(
            message.starts_with(&format!("{}:{line}: ", path.display())),
            "{message} (line {line})"
        );
    }
}

/// Loads `text` as a WIF draft from a file; the error message without the file's name.
fn load_wif_text(text: &str) -> Result<Fabric, String> {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("draft.wif");
    std::fs::write(&path, text).unwrap();
    weave::load(&path).map_err(|e| {
        let message = e.to_string();
        let prefix = format!("{}:", path.display());
        assert!(message.starts_with(&prefix), "{message}");
        message[prefix.len()..].to_owned()
    })
}

fn refuse_wif(text: &str) -> String {
    load_wif_text(text).expect_err("refused")
}

/// A 4-pick plain-weave draft on 2 shafts with `warp` as its `[WARP]` section and `threading`
/// as its `[THREADING]`.
fn draft(warp: &str, threading: &str) -> String {
    format!(
        "[WIF]\nVersion=1.1\n[CONTENTS]\n[WEAVING]\nRising Shed=yes\n\
         [WARP]\n{warp}\n[WEFT]\nThreads=4\nSpacing=0.1\nUnits=Inches\n\
         [THREADING]\n{threading}\n[LIFTPLAN]\n1=1\n2=2\n3=1\n4=2\n"
    )
}

/// Inputs that panicked or took gigabytes: each is refused with the field, value and limit.
#[test]
fn counts_and_lengths_beyond_the_limits_are_refused() {
    use weavelight::weave::limits::{MAX_SHAFTS, MAX_THREADS_PER_SET};
    let good = draft("Threads=4\nSpacing=0.1\nUnits=Inches", "1=1\n2=2\n3=1\n4=2");
    load_wif_text(&good).expect("the base draft is valid");

    // A shaft number that overflowed `highest_shaft + 1` (no Shafts= to check it against).
    let message = refuse_wif(&draft(
        "Threads=4\nSpacing=0.1\nUnits=Inches",
        "1=18446744073709551615\n2=2\n3=1\n4=2",
    ));
    assert!(
        message.contains(&format!(
            "shaft 18446744073709551615 is more than weavelight reads (at most {MAX_SHAFTS} shafts)"
        )),
        "{message}"
    );
    // A thread count that allocated 8 GB.
    let message = refuse_wif(&draft(
        "Threads=1000000000\nSpacing=0.1\nUnits=Inches",
        "1=1",
    ));
    assert!(
        message.contains(&format!(
            "1000000000 is more than weavelight reads (at most {MAX_THREADS_PER_SET})"
        )),
        "{message}"
    );
    let message = refuse_wif(&good.replace("Rising Shed=yes", "Rising Shed=yes\nShafts=99999999"));
    assert!(
        message.contains("99999999 is more than weavelight reads"),
        "{message}"
    );
    // A spacing that made the geometry NaN (a clamp panic).
    let message = refuse_wif(&draft(
        "Threads=4\nSpacing=1e300\nUnits=Inches",
        "1=1\n2=2\n3=1\n4=2",
    ));
    assert!(
        message.contains("mm is more than any thread's spacing or thickness (at most 100 mm)"),
        "{message}"
    );
}

/// A 60 × 60 plain weave whose every thread has its own spacing has thousands of distinct side
/// changes, each with its own clearance: `weave info` reads it, flattens its yarns and says so.
/// Its cost is a benchmark's (`cargo bench --bench weave`, "wif 60x60 varied spacing"), not a
/// wall-clock bound here, which a loaded machine breaks.
#[test]
fn a_draft_of_varied_spacing_is_read_and_flattened() {
    let draft =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/wif/hard/varied-spacing-60.wif");
    let run = std::process::Command::new(env!("CARGO_BIN_EXE_weavelight"))
        .args(["weave", "info", "--json"])
        .arg(&draft)
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let info: serde_json::Value = serde_json::from_slice(&run.stdout).unwrap();
    assert_eq!(info["yarns"], 120, "{info}");
    assert!(
        info["warnings"]
            .to_string()
            .contains("yarns flattened to lens sections"),
        "{info}"
    );
}
