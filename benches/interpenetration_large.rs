//! Load, geometry build and interpenetration search of one large draft, timed once each (a
//! criterion loop would take an hour on the 641 × 641 drafts).
//!
//! `cargo bench --bench interpenetration_large [-- FILE]`; default: the 641 × 641
//! `tests/data/wif/good/multi-byte liftplan.wif`. The `(u,v)` grid is built at 1 mm (it plays no
//! part in the search).

use std::path::PathBuf;
use std::time::Instant;
use weavelight::geometry::{FabricGeometry, GeometryOptions};

fn main() {
    let path = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with("--"))
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(env!("CARGO_MANIFEST_DIR"))
                .join("tests/data/wif/good/multi-byte liftplan.wif")
        });
    let t = Instant::now();
    let fabric = weavelight::weave::load(&path).unwrap_or_else(|e| panic!("{e}"));
    println!("{}: {} yarns", path.display(), fabric.yarns.len());
    println!("load                {:>8.2} s", t.elapsed().as_secs_f64());
    let options = GeometryOptions {
        penetration_tolerance_mm: 0.0,
        uv_spacing_mm: 1.0,
        ..GeometryOptions::default()
    };
    let t = Instant::now();
    let geometry = FabricGeometry::build(&fabric, &options).unwrap_or_else(|e| panic!("{e}"));
    let segments: usize = geometry.tubes().iter().map(|t| t.axis.len() - 1).sum();
    println!(
        "build               {:>8.2} s  ({segments} axis segments)",
        t.elapsed().as_secs_f64()
    );
    let t = Instant::now();
    let found = geometry.interpenetrations();
    let deepest = found.iter().map(|p| p.depth_mm).fold(0.0, f64::max);
    println!(
        "interpenetrations   {:>8.2} s  ({} contact regions, deepest {:.4} µm)",
        t.elapsed().as_secs_f64(),
        found.len(),
        deepest * 1e3
    );
}
