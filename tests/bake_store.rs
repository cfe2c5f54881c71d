//! The bake file: round trip, and a stale bake refused.

mod common;

use std::path::Path;
use weavelight::bake::{self, BakeParams, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::radiance::RadianceGrid;
use weavelight::light::sun::{LocalTime, SunParams};

#[test]
fn a_bake_round_trips_and_a_changed_weave_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("paper.toml");
    std::fs::copy(
        concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml"),
        &weave,
    )
    .unwrap();
    let time: LocalTime = "17:00".parse().unwrap();
    let suns = bake::sun_positions(&[SunParams {
        time,
        ..SunParams::default()
    }])
    .unwrap();
    let params = common::scene::coarse_bake_params();
    let baked = bake::bake(&weave, &suns, &params, None, &|_| {}).unwrap();
    let out = dir.path().join("paper.bake");
    let bytes = store::save(&out, &baked.bake).unwrap();
    assert_eq!(bytes as u64, std::fs::metadata(&out).unwrap().len());

    let back = store::load_for_weave(&out, &weave).unwrap();
    assert_eq!(back.fingerprint, baked.bake.fingerprint);
    assert_eq!(back.params, params);
    let (a, b) = (
        &baked.bake.times[0].lighting,
        &back.time("17:00").unwrap().lighting,
    );
    assert_eq!(a.to_sun, b.to_sun);
    assert_eq!(a.yarns.len(), 40);
    for (ya, yb) in a.yarns.iter().zip(&b.yarns) {
        for (sa, sb) in ya.shadow.values().iter().zip(yb.shadow.values()) {
            assert!((sa - sb).abs() <= 0.5 / 255.0 + 1e-7, "S {sa} vs {sb}");
        }
        for (la, lb) in ya.l2.values().iter().zip(yb.l2.values()) {
            for c in 0..3 {
                assert!((la[c] - lb[c]).abs() <= 1e-3 * la[c].abs() + 1e-6, "L2");
            }
        }
        assert_eq!(ya.phong, yb.phong);
        // L2's exit-direction lobes come back as the file's encoding makes them, and that is
        // within its i8 step (b_k / 254 of c_0, on the channels' sum when they share ratios).
        let basis = ya.l2.basis();
        assert_eq!(yb.l2.basis(), basis);
        let (k, bounds) = (basis.len(), basis.ratio_bounds().unwrap());
        assert!(k > 1, "L2 is stored with exit-direction lobes");
        let (mean, lobes) = store::split_l2(&ya.l2, store::LOBE_CHANNELS);
        let joined = store::join_l2(basis, &mean, lobes.as_deref(), store::LOBE_CHANNELS);
        let expected = RadianceGrid::with_basis(ya.l2.nu(), ya.l2.nv(), basis, joined).unwrap();
        for (e, b) in expected.coefficients().iter().zip(yb.l2.coefficients()) {
            for c in 0..3 {
                assert!((e[c] - b[c]).abs() <= 1e-3 * e[c].abs() + 1e-6, "lobes");
            }
        }
        for (ca, cb) in ya
            .l2
            .coefficients()
            .chunks_exact(k)
            .zip(yb.l2.coefficients().chunks_exact(k))
        {
            let sum = |c: [f32; 3]| c.iter().sum::<f32>();
            for j in 1..k {
                // One step of rounding, and as much again where the reader shortens a tilt
                // that rounding pushed past c₀.
                let step = 2.0 * bounds[j] as f32 / 254.0 * sum(ca[0]) * 1.002 + 1e-5;
                assert!((sum(ca[j]) - sum(cb[j])).abs() <= step, "lobe {j}");
            }
        }
    }
    // A file of the previous format (Lambertian L2 only) is refused, not misread.
    let raw = std::fs::read(&out).unwrap();
    let (from, to) = (
        format!("\"format_version\":\"{}\"", store::FORMAT_VERSION),
        "\"format_version\":\"1\"".to_owned(),
    );
    let header_len = u64::from_le_bytes(raw[..8].try_into().unwrap()) as usize;
    let header = std::str::from_utf8(&raw[8..8 + header_len]).unwrap();
    assert!(header.contains(&from), "{header}");
    let old = [
        &raw[..8],
        header.replace(&from, &to).as_bytes(),
        &raw[8 + header_len..],
    ]
    .concat();
    let old_path = dir.path().join("old.bake");
    std::fs::write(&old_path, old).unwrap();
    let err = store::load(&old_path).unwrap_err().to_string();
    assert!(err.contains("format version 1"), "{err}");
    // A bake of no sun position is not written, and a file whose header has none (checksum
    // and all) is refused: it used to render nothing and exit 0.
    let mut empty = baked.bake.clone();
    empty.times.clear();
    let empty_path = dir.path().join("empty.bake");
    let err = store::save(&empty_path, &empty).unwrap_err().to_string();
    assert!(err.contains("no sun position"), "{err}");
    let format = (store::FORMAT, store::FORMAT_VERSION);
    common::rewrite_with_field(&out, &empty_path, format, "times", "[]");
    let err = store::load(&empty_path).unwrap_err().to_string();
    assert!(
        err.contains("times") && err.contains("no sun position"),
        "{err}"
    );
    // Some light arrives everywhere the sun reaches: the bake is not empty.
    assert!(
        a.yarns
            .iter()
            .any(|y| y.l2.values().iter().any(|v| v[0] > 0.0))
    );
    assert!(
        a.yarns
            .iter()
            .any(|y| y.l3.values().iter().any(|v| v[1] > 0.0))
    );

    // Edit the weave: the bake no longer matches and is refused.
    let text = std::fs::read_to_string(&weave).unwrap();
    std::fs::write(&weave, text.replace("tau_per_mm = 5.0", "tau_per_mm = 6.0")).unwrap();
    let err = store::load_for_weave(&out, &weave).unwrap_err();
    assert!(matches!(err, store::BakeStoreError::Stale { .. }), "{err}");

    // A damaged file is refused, not misread.
    let mut raw = std::fs::read(&out).unwrap();
    let n = raw.len();
    raw[n - 10] ^= 0xff;
    std::fs::write(&out, raw).unwrap();
    assert!(store::load(&out).is_err());
    assert!(store::load(Path::new("no/such.bake")).is_err());
}

/// A bake of a weave file that names a WIF draft is stale when the draft changes (the
/// fingerprint used to cover the weave file's own bytes only).
#[test]
fn a_bake_is_stale_when_the_draft_its_weave_names_changes() {
    let dir = tempfile::tempdir().unwrap();
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/");
    for name in ["wif-sample.toml", "wif-sample.wif"] {
        std::fs::copy(format!("{shipped}{name}"), dir.path().join(name)).unwrap();
    }
    let weave = dir.path().join("wif-sample.toml");
    let suns = bake::sun_positions(&[SunParams::default()]).unwrap();
    let params = coarse();
    let baked = bake::bake(&weave, &suns, &params, None, &|_| {}).unwrap();
    let out = dir.path().join("sample.bake");
    store::save(&out, &baked.bake).unwrap();
    store::load_for_weave(&out, &weave).expect("fresh");

    // Another colour in the draft, the weave file untouched.
    let draft = dir.path().join("wif-sample.wif");
    let text = String::from_utf8_lossy(&std::fs::read(&draft).unwrap()).into_owned();
    let (line, _) = text
        .lines()
        .enumerate()
        .find(|(_, l)| l.trim_start().starts_with("1="))
        .expect("a numbered entry");
    let mut lines: Vec<String> = text.lines().map(str::to_owned).collect();
    lines[line].push_str(",1");
    std::fs::write(&draft, lines.join("\n")).unwrap();
    let err = store::load_for_weave(&out, &weave).unwrap_err();
    assert!(matches!(err, store::BakeStoreError::Stale { .. }), "{err}");
}

/// A small bake of the shipped twill, saved to `dir/twill.bake`.
fn small_bake(dir: &Path) -> (std::path::PathBuf, store::Bake) {
    let weave = Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/weaves/twill-2-2.toml"
    ));
    let suns = bake::sun_positions(&[SunParams::default()]).unwrap();
    let params = coarse();
    let baked = bake::bake(weave, &suns, &params, None, &|_| {}).unwrap();
    let out = dir.join("twill.bake");
    store::save(&out, &baked.bake).unwrap();
    (out, baked.bake)
}

/// An edit to the header (here the shadow grid's spacing, same length) is caught by the
/// checksum, which covers the header as well as the tensors.
#[test]
fn an_edited_bake_header_is_refused_by_its_checksum() {
    let dir = tempfile::tempdir().unwrap();
    let (out, _) = small_bake(dir.path());
    let mut raw = std::fs::read(&out).unwrap();
    let from = b"\\\"uv_spacing_mm\\\":0.1";
    let at = raw
        .windows(from.len())
        .position(|w| w == from)
        .expect("uv spacing in the header");
    raw[at + from.len() - 1] = b'2';
    std::fs::write(&out, raw).unwrap();
    let err = store::load(&out).unwrap_err().to_string();
    assert!(err.contains("checksum mismatch"), "{err}");
}

/// A well-formed file whose fingerprint is not what its own parameters, suns, solid and format
/// give (as from a build where the backend named another solid) is refused, naming the part.
#[test]
fn a_bake_whose_fingerprint_does_not_match_its_header_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let (out, mut bake) = small_bake(dir.path());
    assert!(
        bake.fingerprint
            .contains(";solid:MitredCylinders/F64;format:5"),
        "{}",
        bake.fingerprint
    );
    bake.fingerprint = bake
        .fingerprint
        .replace("solid:MitredCylinders/F64", "solid:Polygon(6)/F32");
    store::save(&out, &bake).unwrap();
    let err = store::load(&out).unwrap_err().to_string();
    assert!(
        err.contains("fingerprint: stored `solid:Polygon(6)/F32`, its header gives `solid:MitredCylinders/F64`"),
        "{err}"
    );
}

/// Coarse cells, few photons, no L3, the exact obvhs backend: a bake in a second.
fn coarse() -> BakeParams {
    BakeParams {
        uv_spacing_mm: 0.1,
        photons_per_direction: 64,
        interreflection: InterreflectionParams {
            rays_per_cell: 0,
            seed: 1,
            ..InterreflectionParams::default()
        },
        backend: "obvhs-segments".into(),
        ..BakeParams::default()
    }
}
