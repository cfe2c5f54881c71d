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

/// Drafts with more yarns than this (the 641 × 641 multi-byte drafts, 10⁷ axis samples: minutes
/// to build on the 2-core CI machine) are checked on windows of the cloth instead
/// ([`window`]); `weavelight weave info FILE` checks them whole (docs/weave-files.md).
const MAX_WHOLE_YARNS: usize = 200;

/// Crossings on each side of a window ([`window`]), and the margin of crossings kept around it so
/// that the cut ends of the splines (natural end conditions instead of the cloth's neighbours)
/// do not reach into it: a cubic spline's response to a change at one knot decays by
/// 2 − √3 ≈ 0.27 per knot, and each crossing has 10 knots.
const WINDOW_CROSSINGS: f64 = 24.0;
const WINDOW_MARGIN_CROSSINGS: f64 = 2.0;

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

/// A window of `fabric` (laid out on a grid of pitch `pitch_mm`) starting `start` crossings from
/// the origin: the yarns crossing it, cut to the window plus a margin and made open. Returns the
/// fabric and the window's bounds in x and y.
fn window(
    fabric: &weavelight::weave::Fabric,
    pitch_mm: f64,
    start: f64,
) -> (weavelight::weave::Fabric, [f64; 2]) {
    use weavelight::weave::YarnSet;
    let lo = start * pitch_mm;
    let hi = lo + WINDOW_CROSSINGS * pitch_mm;
    let margin = WINDOW_MARGIN_CROSSINGS * pitch_mm;
    let yarns = fabric
        .yarns
        .iter()
        .filter_map(|y| {
            // Position along the yarn and across it.
            let (along, across) = match y.set {
                YarnSet::Warp => (0, 1),
                YarnSet::Weft => (1, 0),
            };
            let position = y.control_points[0][across];
            if !(lo - margin..=hi + margin).contains(&position) {
                return None;
            }
            let mut cut = y.clone();
            cut.control_points
                .retain(|p| (lo - margin..=hi + margin).contains(&p[along]));
            cut.periodic = false;
            Some(cut)
        })
        .collect();
    let cut = weavelight::weave::Fabric {
        name: format!("{} [{lo}, {hi}] mm", fabric.name),
        materials: fabric.materials.clone(),
        yarns,
        repeat: None,
    };
    (cut, [lo, hi])
}

/// Builds `fabric` and asserts watertight meshes, no overlap beyond the tolerance (only those
/// inside `region`, if given, in x and y) and no folds.
fn assert_clean_fabric(name: &str, fabric: &weavelight::weave::Fabric, region: Option<[f64; 2]>) {
    let options = GeometryOptions {
        penetration_tolerance_mm: TOLERANCE_MM,
        ..GeometryOptions::default()
    };
    let geometry =
        FabricGeometry::build(fabric, &options).unwrap_or_else(|e| panic!("{name}: {e}"));
    for k in 0..geometry.yarns().len() {
        let mesh = geometry.mesh(k);
        assert_eq!(mesh.open_edges(), 0, "{name}: yarn {k} mesh not watertight");
        assert!(
            mesh.signed_volume() > 0.0,
            "{name}: yarn {k} mesh inside out"
        );
    }
    let inside = |p: &[f64; 3]| {
        region.is_none_or(|[lo, hi]| (lo..=hi).contains(&p[0]) && (lo..=hi).contains(&p[1]))
    };
    let overlaps: Vec<_> = geometry
        .interpenetrations()
        .into_iter()
        .filter(|p| inside(&p.position_mm))
        .collect();
    let deepest = overlaps
        .iter()
        .max_by(|a, b| a.depth_mm.total_cmp(&b.depth_mm));
    assert!(
        overlaps.is_empty(),
        "{name}: {} interpenetration(s) deeper than {TOLERANCE_MM} mm, deepest {deepest:?}",
        overlaps.len()
    );
    for (k, y) in geometry.yarns().iter().enumerate() {
        assert!(
            y.max_bend() < 1.0,
            "{name}: yarn {k} folds (r κ = {})",
            y.max_bend()
        );
    }
}

/// Builds `path` (whole, or in three windows when it has more than [`MAX_WHOLE_YARNS`] yarns)
/// and asserts clean tubes; returns the number of yarns of the whole fabric.
fn assert_clean(path: &Path) -> usize {
    let name = path.display().to_string();
    let fabric = weavelight::weave::load(path).unwrap_or_else(|e| panic!("{e}"));
    if fabric.yarns.len() <= MAX_WHOLE_YARNS {
        assert_clean_fabric(&name, &fabric, None);
        return fabric.yarns.len();
    }
    // The multi-byte drafts have one spacing for all threads: read it off the first two weft
    // picks' positions.
    let across = |k: usize| {
        fabric
            .yarns
            .iter()
            .filter(|y| y.set == weavelight::weave::YarnSet::Weft)
            .nth(k)
            .unwrap()
            .control_points[0]
            .x
    };
    let pitch = across(1) - across(0);
    let crossings = (fabric.yarns.len() / 2) as f64;
    for start in [
        WINDOW_MARGIN_CROSSINGS,
        0.5 * (crossings - WINDOW_CROSSINGS),
        crossings - WINDOW_CROSSINGS - WINDOW_MARGIN_CROSSINGS,
    ] {
        let (cut, region) = window(&fabric, pitch, start.floor());
        assert_clean_fabric(
            &format!("{name} window at {region:?} mm"),
            &cut,
            Some(region),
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
    let windowed = drafts
        .iter()
        .filter(|p| assert_clean(p) > MAX_WHOLE_YARNS)
        .count();
    assert_eq!(windowed, 3, "the three 641 × 641 drafts, in windows");
}
