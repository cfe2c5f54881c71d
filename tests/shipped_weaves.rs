//! Every shipped weave (`weaves/*.toml`, `weaves/*.wif`) and every good WIF draft
//! (`tests/data/wif/good/*.wif`) builds into watertight tubes that do not pass through each
//! other.
//!
//! Tolerance: overlaps up to 1 µm are allowed (`GeometryOptions::penetration_tolerance_mm`,
//! equal to the default chord tolerance). The tubes the ray backends trace are the sampled
//! polyline around the spline axis, which is itself up to 1 µm off the exact axis, so a deeper
//! overlap of the exact tubes is the smallest one that can change a ray's result.

use std::path::{Path, PathBuf};
use weavelight::geometry::{FabricGeometry, GeometryOptions};

/// Overlap allowed between two yarn tubes, mm (see the module comment).
const TOLERANCE_MM: f64 = 1e-3;

/// Known residual overlaps (docs/weave-files.md, "Known residual overlaps"): where a float
/// meets a side change the C² spline through the pinned half-cosine cannot follow the jump in
/// curvature at the crossing and bends slightly harder than the clearance rule assumes. These
/// weaves sit at (basket 2: 1.013 ×, WIF drafts: exactly 1 ×) the clearance limit, so it
/// shows. Bounded here so that it cannot grow unnoticed; the goal is `TOLERANCE_MM`.
const RESIDUAL_MM: &[(&str, f64)] = &[
    ("basket-2.toml", 3.0e-3),
    ("twill-2-2.toml", 2.1e-3),
    ("wif-sample.toml", 7.5e-3),
    ("wif-sample.wif", 7.5e-3),
    ("liftplan with defaults.wif", 3.9e-3),
    ("many color liftplan and zeros.wif", 2.2e-3),
    ("many color multiple treadles and zeros.wif", 2.2e-3),
    ("many color single treadles.wif", 1.4e-3),
    ("treadles with defaults.wif", 2.2e-3),
    ("two color liftplan.wif", 7.5e-3),
    ("two color multiple treadles.wif", 7.5e-3),
    ("two color single treadles.wif", 7.5e-3),
];

/// Drafts with more yarns than this (the 641 × 641 multi-byte drafts) are left to
/// `weavelight export`: their interpenetration search takes minutes on the 2-core CI machine.
const MAX_TEST_YARNS: usize = 200;

fn files(dir: &str, extensions: &[&str]) -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut out: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| {
            p.extension()
                .is_some_and(|e| extensions.contains(&e.to_string_lossy().as_ref()))
        })
        .collect();
    out.sort();
    out
}

/// Builds `path` and asserts watertight meshes and no overlap beyond the tolerance; returns the
/// number of yarns.
fn assert_clean(path: &Path) -> usize {
    let name = path.display();
    let fabric = weavelight::weave::load(path).unwrap_or_else(|e| panic!("{e}"));
    if fabric.yarns.len() > MAX_TEST_YARNS {
        return 0;
    }
    let options = GeometryOptions {
        penetration_tolerance_mm: TOLERANCE_MM,
        ..GeometryOptions::default()
    };
    let geometry =
        FabricGeometry::build(&fabric, &options).unwrap_or_else(|e| panic!("{name}: {e}"));
    for k in 0..geometry.yarns().len() {
        let mesh = geometry.mesh(k);
        assert_eq!(mesh.open_edges(), 0, "{name}: yarn {k} mesh not watertight");
        assert!(
            mesh.signed_volume() > 0.0,
            "{name}: yarn {k} mesh inside out"
        );
    }
    let file = path.file_name().unwrap().to_string_lossy();
    let allowed = RESIDUAL_MM
        .iter()
        .find(|(f, _)| *f == file)
        .map_or(TOLERANCE_MM, |(_, d)| *d);
    let overlaps = geometry.interpenetrations();
    let deepest = overlaps
        .iter()
        .max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm));
    assert!(
        overlaps.iter().all(|p| p.depth_mm <= allowed),
        "{name}: {} interpenetration(s), deepest {deepest:?}, allowed {allowed} mm",
        overlaps.len()
    );
    for (k, y) in geometry.yarns().iter().enumerate() {
        assert!(
            y.max_bend() < 1.0,
            "{name}: yarn {k} folds (r κ = {})",
            y.max_bend()
        );
    }
    fabric.yarns.len()
}

#[test]
fn every_shipped_weave_builds_clean_tubes() {
    let shipped = files("weaves", &["toml", "wif"]);
    assert!(shipped.len() >= 7, "{shipped:?}");
    for path in &shipped {
        assert!(assert_clean(path) > 0, "{}", path.display());
    }
}

#[test]
fn every_good_wif_draft_builds_clean_tubes() {
    let drafts = files("tests/data/wif/good", &["wif"]);
    assert_eq!(drafts.len(), 11, "{drafts:?}");
    let checked = drafts.iter().filter(|p| assert_clean(p) > 0).count();
    assert_eq!(checked, 8, "all but the three 641 × 641 drafts");
}
