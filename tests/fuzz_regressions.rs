//! Inputs the fuzz suite (`scripts/fuzz.sh`, docs/FUZZING.md) found, replayed through the same
//! target bodies the fuzzer ran (`weavelight::fuzzing`): each must be refused or accepted
//! without a panic, within the suite's 5 s an execution. The inputs are files under
//! `tests/data/fuzz/TARGET/`, one per finding, named for what it found; docs/FUZZING.md lists
//! them. The shipped weave files and drafts go through every target too, so the targets
//! themselves stay working (a target that refuses everything fuzzes nothing).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use weavelight::fuzzing::{self, Target};

/// The fuzz suite's limit on one execution (afl-fuzz `-t 5000`).
const LIMIT: Duration = Duration::from_secs(5);

fn repo() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// Runs `target` on `file`'s bytes and checks it took under [`LIMIT`].
fn replay(target: Target, file: &Path) {
    let scratch = tempfile::tempdir().unwrap();
    fuzzing::prepare_scratch(scratch.path()).unwrap();
    let data = std::fs::read(file).unwrap();
    let t = Instant::now();
    target.run(&data, scratch.path());
    let took = t.elapsed();
    assert!(
        took < LIMIT,
        "{} on {}: {took:?}, over the fuzz suite's {LIMIT:?}",
        target.name(),
        file.display()
    );
}

/// The files of `tests/data/fuzz/TARGET/`, sorted (none when the folder is absent).
fn findings(target: Target) -> Vec<PathBuf> {
    let dir = repo().join("tests/data/fuzz").join(target.name());
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| d.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default();
    files.sort();
    files
}

#[test]
fn every_finding_replays_without_a_panic_or_a_hang() {
    for target in Target::ALL {
        for file in findings(target) {
            replay(target, &file);
        }
    }
}

#[test]
fn target_names_round_trip() {
    for target in Target::ALL {
        assert_eq!(Target::from_name(target.name()), Some(target));
    }
    assert_eq!(Target::from_name("nothing"), None);
}

#[test]
fn the_shipped_weaves_go_through_their_targets() {
    let weaves = repo().join("weaves");
    for entry in std::fs::read_dir(&weaves).unwrap() {
        let path = entry.unwrap().path();
        match path.extension().and_then(|e| e.to_str()) {
            Some("toml") => replay(Target::WeaveToml, &path),
            Some("wif") => replay(Target::Wif, &path),
            _ => continue,
        }
    }
    // One of each for the geometry target (the slowest: tubes and grids of a whole fabric).
    replay(Target::Geometry, &weaves.join("explicit-plain.toml"));
    replay(Target::Geometry, &weaves.join("wif-sample.wif"));
}

/// The seed-making part of the targets: a weave file that names the sample draft finds it in
/// the scratch directory, so `wif = …` is fuzzed past the file's opening.
#[test]
fn the_scratch_directory_holds_the_sample_draft() {
    let scratch = tempfile::tempdir().unwrap();
    fuzzing::prepare_scratch(scratch.path()).unwrap();
    let source = std::fs::read_to_string(repo().join("weaves/wif-sample.toml")).unwrap();
    let loaded = weavelight::weave::file::parse(&scratch.path().join("input.toml"), &source);
    assert!(loaded.is_ok(), "{:?}", loaded.err());
}

/// Found by the `wif` target's stability (67 %: the same input took different paths): a
/// section's entries were checked in hash-map order, so a draft with several bad entries in
/// one section named a different one from run to run. The first in the file is named.
#[test]
fn a_wif_with_several_bad_entries_names_the_first_every_time() {
    let file = repo().join("tests/data/fuzz/wif/several-bad-entries-in-one-section.wif");
    let text = std::fs::read_to_string(&file).unwrap();
    // Line 20, `7=1`, is the first of five bad [THREADING] entries (7, 8, 9, x, 0).
    for _ in 0..32 {
        let error = weavelight::weave::wif::parse(&text).unwrap_err();
        assert_eq!(error.line, Some(20), "{error}");
    }
}

/// The geometry target builds the shipped weaves (the paper's scene is well inside its size
/// budget) and skips a fabric past it at once, which would otherwise take minutes (and be
/// reported as a hang) while being valid cloth.
#[test]
fn the_geometry_target_builds_small_fabrics_and_skips_huge_ones() {
    let paper = weavelight::weave::load(&repo().join("weaves/paper.toml")).unwrap();
    let points: usize = paper.yarns.iter().map(|y| y.control_points.len()).sum();
    let length_mm: f64 = paper
        .yarns
        .iter()
        .flat_map(|y| y.control_points.windows(2))
        .map(|w| w[0].distance(w[1]))
        .sum();
    println!(
        "paper: {} yarns, {points} points, {length_mm:.0} mm",
        paper.yarns.len()
    );
    assert!(points * 2 <= fuzzing::GEOMETRY_MAX_POINTS);
    assert!(length_mm * 4.0 <= fuzzing::GEOMETRY_MAX_YARN_MM);

    let source = std::fs::read_to_string(repo().join("weaves/paper.toml")).unwrap();
    // 1000 ends × 20 picks: 40 m of yarn, well within the weave limits, 10× the budget.
    let huge = source.replacen("count = 20", "count = 1000", 1);
    let scratch = tempfile::tempdir().unwrap();
    fuzzing::prepare_scratch(scratch.path()).unwrap();
    let t = Instant::now();
    Target::Geometry.run(huge.as_bytes(), scratch.path());
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
}

/// Found by timing the `weave-toml` target on a seed with larger counts: each set's `count`
/// was bounded (10 000) but not their product, so a 900-byte weave file asked for 10⁸
/// crossings (count = 1000 each way already took 9 s and 0.5 GB, 3000 took 43 s and 4.2 GB;
/// 10 000 runs out of memory). The same for a WIF's `Threads`. Both are refused before
/// anything is allocated, naming the field, the value and the limit.
#[test]
fn a_fabric_of_more_crossings_than_the_limit_is_refused_at_once() {
    let max = weavelight::weave::limits::MAX_CROSSINGS;
    let toml = repo().join("tests/data/fuzz/weave-toml/ten-thousand-by-ten-thousand.toml");
    let t = Instant::now();
    let error = weavelight::weave::load(&toml).unwrap_err().to_string();
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    assert!(error.contains("weft.count"), "{error}");
    assert!(error.contains("100000000 crossings"), "{error}");
    assert!(error.contains(&format!("at most {max}")), "{error}");

    let wif = repo().join("tests/data/fuzz/wif/ten-thousand-by-ten-thousand.wif");
    let t = Instant::now();
    let error = weavelight::weave::load(&wif).unwrap_err().to_string();
    assert!(t.elapsed() < Duration::from_secs(1), "{:?}", t.elapsed());
    assert!(error.contains("[WEFT] Threads"), "{error}");
    assert!(error.contains("100000000 crossings"), "{error}");
    assert!(error.contains(&format!("at most {max}")), "{error}");

    // 1024 × 1024 is still woven: the limit is a product, not a smaller count.
    let source = std::fs::read_to_string(repo().join("weaves/paper.toml")).unwrap();
    let at_limit = source.replace("count = 20", "count = 1024");
    let loaded = weavelight::weave::file::parse(Path::new("at-limit.toml"), &at_limit);
    assert!(loaded.is_ok(), "{:?}", loaded.err());
}

/// Found by the `geometry` target (a hang: 12 s where the limit is 5): a 16 × 16 basket whose
/// warp is thicker than its pitch (radius 1.2 mm, pitch 0.9 mm), so neighbouring warp yarns lie
/// in each other along their whole length. The interpenetration search refined every close
/// pair of axis segments on the splines, (overlap / segment length)² refinements per segment;
/// it now refines each segment's closest partner only. The overlaps are still all reported.
#[test]
fn thick_yarns_lying_in_each_other_are_checked_in_time() {
    let file = repo().join("tests/data/fuzz/geometry/thick-warp-against-its-neighbours.toml");
    let fabric = weavelight::weave::load(&file).unwrap();
    let geometry = weavelight::geometry::FabricGeometry::build(
        &fabric,
        &weavelight::geometry::GeometryOptions::default(),
    )
    .unwrap();
    let t = Instant::now();
    let found = geometry.interpenetrations();
    let took = t.elapsed();
    println!("{} interpenetrations in {took:?}", found.len());
    // 2.2 s before the fix in the test build, 0.45 s after.
    assert!(took < Duration::from_millis(1500), "{took:?}");
    // Every pair of neighbouring warp yarns (15), and warp against weft.
    let warp_pairs = found
        .iter()
        .filter(|p| p.yarn_a < 16 && p.yarn_b < 16 && p.yarn_b == p.yarn_a + 1)
        .map(|p| (p.yarn_a, p.yarn_b))
        .collect::<std::collections::BTreeSet<_>>();
    assert_eq!(warp_pairs.len(), 15, "{warp_pairs:?}");
}

/// Found by the `geometry` target (a hang): the 16 × 16 basket with a warp radius of 8.2 mm on
/// a 0.9 mm pitch (each warp yarn lies inside its 18 nearest neighbours) took 93 s and 2.3 GB
/// in `weave info`, most of it in the interpenetration search's refinements, which grow with
/// the overlap. A pattern's radius is now bounded by its pitch (`limits::MAX_RADIUS_PER_PITCH`):
/// the file is refused at once, naming the field.
#[test]
fn a_yarn_far_thicker_than_its_pitch_is_refused_at_once() {
    let path = repo().join("tests/data/fuzz/geometry/yarn-nine-times-thicker-than-its-pitch.toml");
    replay(Target::Geometry, &path);
    let err = weavelight::weave::load(&path).unwrap_err().to_string();
    assert!(
        err.contains("warp.radius_mm: 8.2 mm is more than 1.5 × the pitch (0.9 mm)"),
        "{err}"
    );
}
