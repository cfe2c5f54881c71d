//! The bodies of the fuzz targets: what one fuzzer execution does with its input bytes.
//!
//! Each target hands the bytes to the crate's real entry points for one kind of user input,
//! the same calls the command line makes, and ignores the `Err` they return: a refused input is
//! the right answer. A panic, an abort (an allocation that fails), a hang or a huge allocation
//! is the bug a fuzzer is after. The coverage-guided driver is the `weavelight-fuzz` binary
//! (AFL++ through the `afl` crate, feature `fuzz`, run by `scripts/fuzz.sh`); the bodies live
//! here, in the library, so that `tests/fuzz_regressions.rs` replays the inputs it found
//! through exactly the code it fuzzed, in every `cargo test`.
//!
//! A weave file that names a WIF is given a scratch directory of the caller's that holds one.

use crate::geometry::{FabricGeometry, GeometryOptions};
use crate::tensor_file::TensorFileError;
use crate::weave::{self, Fabric};
use std::path::Path;

/// One fuzz target: the kind of input it feeds to which reader.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Target {
    /// A weave file (TOML), parsed and validated: `weave::file::parse`.
    WeaveToml,
    /// A WIF draft, read as `weave::read_wif` reads one: `weave::wif::parse`. Its drawdown
    /// (`Draft::interlacing`, one cell per crossing) and the fabric made from it
    /// (`weave::wif::to_fabric`, whose clearance check costs ~0.1 s a draft) are the
    /// [`Target::Geometry`] target's, so that the parser is fuzzed at full speed.
    Wif,
    /// A bake file: `bake::store::from_bytes` (what `bake::store::load` does once the file is
    /// read), and again with the checksum repaired when only the checksum was wrong.
    Bake,
    /// A BSSRDF (F) file: `optics::store::from_bytes`, the same way.
    Bssrdf,
    /// A weave file or a WIF draft (by content: `[WIF]` anywhere makes it a draft), loaded, then
    /// its geometry built with [`geometry_options`] (spline axes, tubes, `(u, v)` grids) and
    /// its interpenetrations found, as `weave info` does, for fabrics up to
    /// [`GEOMETRY_MAX_YARN_MM`] of yarn and [`GEOMETRY_MAX_POINTS`] control points. No rays are
    /// traced.
    Geometry,
}

impl Target {
    /// Every target, in the order `scripts/fuzz.sh` runs them.
    pub const ALL: [Target; 5] = [
        Target::WeaveToml,
        Target::Wif,
        Target::Bake,
        Target::Bssrdf,
        Target::Geometry,
    ];

    /// The target's name on the command line and in the corpus directories.
    pub fn name(self) -> &'static str {
        match self {
            Target::WeaveToml => "weave-toml",
            Target::Wif => "wif",
            Target::Bake => "bake",
            Target::Bssrdf => "bssrdf",
            Target::Geometry => "geometry",
        }
    }

    /// The target called `name`, if there is one.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|t| t.name() == name)
    }

    /// Runs one execution on `data`. `scratch` is a directory made by [`prepare_scratch`] that
    /// this target may write its input file into (one per concurrent caller: the file name is
    /// fixed).
    pub fn run(self, data: &[u8], scratch: &Path) {
        match self {
            Target::WeaveToml => {
                let _ = weave_toml(data, scratch);
            }
            Target::Wif => {
                let _ = weave::wif::parse(&String::from_utf8_lossy(data));
            }
            Target::Bake => tensor_file(data, |bytes| {
                use crate::bake::store::{BakeStoreError, from_bytes};
                matches!(
                    from_bytes(Path::new("input.bake"), bytes),
                    Err(BakeStoreError::File(TensorFileError::Checksum { .. }))
                )
            }),
            Target::Bssrdf => tensor_file(data, |bytes| {
                use crate::optics::store::{StoreError, from_bytes};
                matches!(
                    from_bytes(Path::new("input.safetensors"), bytes),
                    Err(StoreError::File(TensorFileError::Checksum { .. }))
                )
            }),
            Target::Geometry => geometry(data, scratch),
        }
    }
}

/// The draft the shipped `weaves/wif-sample.toml` names, so that a weave file's `wif = …` has
/// a real draft to reach in the scratch directory.
const SAMPLE_WIF: &[u8] = include_bytes!("../weaves/wif-sample.wif");

/// Makes `scratch` ready for [`Target::run`]: creates it and writes the sample WIF draft into it
/// (as `wif-sample.wif`).
pub fn prepare_scratch(scratch: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(scratch)?;
    std::fs::write(scratch.join("wif-sample.wif"), SAMPLE_WIF)
}

/// Weave files are UTF-8 text: other bytes are refused before parsing, as `weave::load` does.
fn weave_toml(data: &[u8], scratch: &Path) -> Option<weave::Loaded> {
    let source = std::str::from_utf8(data).ok()?;
    weave::file::parse(&scratch.join("input.toml"), source).ok()
}

/// A WIF is read as `weave::read_wif` reads one (bytes that are not UTF-8 replaced) and made a
/// fabric as `weave::load` makes one.
fn wif_fabric(data: &[u8]) -> Option<(Fabric, Vec<String>)> {
    let draft = weave::wif::parse(&String::from_utf8_lossy(data)).ok()?;
    // The yarn the fabric will have, mm (each end spans the picks' spacings, and each pick the
    // ends'), known before the drawdown and the clearance check are paid for: a draft over
    // the target's budget is skipped as `too_large_to_build` would skip its fabric.
    let (warp, weft) = (&draft.warp.spacing_mm, &draft.weft.spacing_mm);
    let yarn_mm =
        warp.len() as f64 * weft.iter().sum::<f64>() + weft.len() as f64 * warp.iter().sum::<f64>();
    if yarn_mm > GEOMETRY_MAX_YARN_MM {
        return None;
    }
    Some(weave::wif::to_fabric(
        &draft,
        "fuzz".to_owned(),
        &weave::wif::WifOptics::default(),
        Default::default(),
    ))
}

fn geometry(data: &[u8], scratch: &Path) {
    let is_wif = data.windows(5).any(|w| w.eq_ignore_ascii_case(b"[WIF]"));
    let fabric = if is_wif {
        wif_fabric(data).map(|(fabric, _)| fabric)
    } else {
        weave_toml(data, scratch).map(|loaded| loaded.fabric)
    };
    let Some(fabric) = fabric else { return };
    if too_large_to_build(&fabric) {
        return;
    }
    if let Ok(geometry) = FabricGeometry::build(&fabric, &geometry_options()) {
        // Grids are built on first use: a bake builds every one it computes.
        for yarn in geometry.yarns() {
            let _ = yarn.grid();
        }
        let _ = geometry.interpenetrations();
        let _ = geometry.bounds();
    }
}

/// The options the geometry target builds with: the default sections and overlap tolerance at
/// a coarse resolution, one a user asks for with `bake --uv-spacing 0.1` and `export
/// --chord-tolerance-mm 0.01 --max-segment-mm 1`.
///
/// The number of axis samples and grid rows scales with the resolution, not what the code does
/// with them: at the defaults (1 µm chords, 20 µm rows) a 3 × 3 plain weave took 4 ms in the
/// instrumented build, most of it evaluating the spline for rows, which held the target at
/// ~60 executions a second. The default resolution is what every test and bake builds.
pub fn geometry_options() -> GeometryOptions {
    GeometryOptions {
        chord_tolerance_mm: 0.01,
        max_segment_mm: 1.0,
        uv_spacing_mm: 0.1,
        ..GeometryOptions::default()
    }
}

/// Most yarn, mm, summed over the control polygons, that the geometry target builds.
///
/// The weave limits (`weave::limits`) admit real cloth up to 10 000 threads a set, whose
/// geometry costs time in proportion to its size (a 641 × 641 draft's interpenetration search
/// alone takes ~12 s, docs/BENCHMARKS.md): a fuzzer that raised a `count` would report that
/// as a hang. The target builds fabrics up to 4.5× the paper's scene (0.87 m of yarn; 33 ms in
/// the fuzz build at [`geometry_options`]), so that one over 5 s is a small input that takes
/// long, the bug it is after.
pub const GEOMETRY_MAX_YARN_MM: f64 = 4000.0;

/// Most control points, over all yarns, that the geometry target builds (for the same reason:
/// the paper's scene has 40 yarns of 201 points, 8 040 in all).
pub const GEOMETRY_MAX_POINTS: usize = 20_000;

/// True when `fabric` is larger than the geometry target builds. A length that is not a number
/// is built: such points are the parser's bug to find.
fn too_large_to_build(fabric: &Fabric) -> bool {
    let points: usize = fabric.yarns.iter().map(|y| y.control_points.len()).sum();
    let length_mm: f64 = fabric
        .yarns
        .iter()
        .flat_map(|y| y.control_points.windows(2))
        .map(|w| w[0].distance(w[1]))
        .sum();
    points > GEOMETRY_MAX_POINTS || length_mm > GEOMETRY_MAX_YARN_MM
}

/// A tensor-file reader on `data` as it is, then, if all it found wrong was the checksum, on
/// `data` with its checksum repaired (`tensor_file::with_checksum_repaired`): a mutated
/// header field or tensor byte is refused by the checksum before anything reads it, so without
/// the second run the fuzzer would never reach the checks of the format's fields and shapes.
/// `read` returns whether its error was a checksum mismatch.
///
/// The bytes are decoded in memory (`store::from_bytes`), as `store::load` decodes a file once
/// it is read: the read itself is `io::read_bounded`'s, which the other targets reach.
fn tensor_file(data: &[u8], read: impl Fn(Vec<u8>) -> bool) {
    if read(data.to_vec()) {
        if let Some(repaired) = crate::tensor_file::with_checksum_repaired(data) {
            read(repaired);
        }
    }
}
