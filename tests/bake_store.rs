//! The bake file: round trip, and a stale bake refused.

use std::path::Path;
use weavelight::bake::{self, BakeParams, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::{LocalTime, SunParams};

#[test]
fn a_bake_round_trips_and_a_changed_weave_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let weave = dir.path().join("paper.toml");
    std::fs::copy("weaves/paper.toml", &weave).unwrap();
    let time: LocalTime = "17:00".parse().unwrap();
    let suns = bake::sun_positions(&[SunParams {
        time,
        ..SunParams::default()
    }])
    .unwrap();
    let params = BakeParams {
        uv_spacing_mm: 0.05,
        photons_per_direction: 64,
        interreflection: InterreflectionParams {
            rays_per_cell: 2,
            seed: 3,
        },
        backend: "obvhs-segments".into(),
        ..BakeParams::default()
    };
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
    }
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
