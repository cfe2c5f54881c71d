//! Baking several weaves in one run, sharing tables along the weave's repeat, and the one
//! label of a sun position: through the library, at coarse settings so each test takes seconds.

use std::path::Path;
use weavelight::bake::repeat::RepeatClasses;
use weavelight::bake::{self, BakeParams, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::radiance::{BakedLighting, RadianceGrid};
use weavelight::light::sun::{LocalTime, SunParams};

fn weave(name: &str) -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("weaves")
        .join(name)
}

fn suns(times: &[&str]) -> Vec<bake::SunPosition> {
    let params: Vec<SunParams> = times
        .iter()
        .map(|t| SunParams {
            time: t.parse::<LocalTime>().unwrap(),
            ..SunParams::default()
        })
        .collect();
    bake::sun_positions(&params).unwrap()
}

/// Coarse: 0.08 mm shadow cells, 64 photons per direction, `l3_rays` stratified L3 rays.
fn coarse(l3_rays: u32, seed: u64) -> BakeParams {
    BakeParams {
        uv_spacing_mm: 0.08,
        photons_per_direction: 64,
        interreflection: InterreflectionParams {
            rays_per_cell: l3_rays,
            seed,
            ..InterreflectionParams::default()
        },
        ..BakeParams::default()
    }
}

#[test]
fn several_weaves_in_one_run_equal_their_single_bakes_bit_for_bit() {
    let (paper, basket) = (weave("paper.toml"), weave("basket-2.toml"));
    let suns = suns(&["12:00", "17:00"]);
    let params = coarse(2, 7);
    let run = bake::bake_weaves(&[&paper, &basket], &suns, &params, None, &|_| {}).unwrap();
    assert_eq!(run.weaves.len(), 2);
    // paper's red and green, basket's materials: one F each, however many weaves use them.
    let materials: usize = run.bssrdf.iter().map(|f| f.materials.len()).sum();
    assert!(run.bssrdf.len() <= materials);
    for (path, multi) in [&paper, &basket].into_iter().zip(&run.weaves) {
        let single = bake::bake(path, &suns, &params, None, &|_| {}).unwrap();
        assert_eq!(multi.bake.fingerprint, single.bake.fingerprint);
        assert_eq!(multi.bake.weave, single.bake.weave);
        assert_eq!(multi.bake.times.len(), 2);
        for (m, s) in multi.bake.times.iter().zip(&single.bake.times) {
            assert_eq!(m.label, s.label);
            // Every S, L2 and L3 value identical: the same rays and sums, whoever else runs.
            assert_eq!(m.lighting, s.lighting, "{} at {}", path.display(), m.label);
        }
    }
}

/// A bake of several suns keeps L3's gather rays and the sky's rays from one sun to the next
/// (what they meet does not depend on the sun); each sun's S, L2, L3 and sky tables are still
/// bit for bit those of baking that sun alone, which traces every ray afresh. The second sun
/// reads what the first kept for the yarns both bake.
#[test]
fn a_bake_of_many_suns_holds_each_suns_own_bake_bit_for_bit() {
    let paper = weave("paper.toml");
    let times = ["17:00", "12:00"];
    let params = BakeParams {
        interreflection: InterreflectionParams {
            rays_per_cell: 4,
            seed: 3,
            bounces: 2,
        },
        ..coarse(4, 3)
    };
    assert!(params.sky.is_some(), "the sky's rays are kept too");
    let all = bake::bake(&paper, &suns(&times), &params, None, &|_| {}).unwrap();
    for (time, many) in times.iter().zip(&all.bake.times) {
        let alone = bake::bake(&paper, &suns(&[time]), &params, None, &|_| {}).unwrap();
        let alone = &alone.bake.times[0];
        assert_eq!(many.repeat, alone.repeat, "{time}");
        assert!(
            many.lighting
                .yarns
                .iter()
                .any(|y| y.l3.values().iter().any(|v| v[1] > 0.0)),
            "{time}: no L3"
        );
        assert_eq!(many.lighting, alone.lighting, "{time}");
    }
}

/// Relative RMS difference of two sets of grids: `sqrt(Σ |a − b|² / Σ |a|²)`.
fn relative_rms<'a>(pairs: impl Iterator<Item = (&'a RadianceGrid, &'a RadianceGrid)>) -> f64 {
    let (mut num, mut den) = (0.0f64, 0.0f64);
    for (a, b) in pairs {
        for (p, q) in a.values().iter().zip(b.values()) {
            for c in 0..3 {
                num += f64::from(p[c] - q[c]).powi(2);
                den += f64::from(p[c]).powi(2);
            }
        }
    }
    (num / den).sqrt()
}

#[test]
fn repeat_shared_bake_is_within_monte_carlo_noise_of_the_unshared_one_in_the_interior() {
    let paper = weave("paper.toml");
    let suns = suns(&["17:00"]);
    let unshared = BakeParams {
        share_repeat: false,
        ..coarse(4, 1)
    };
    let shared_params = BakeParams {
        share_repeat: true,
        ..unshared.clone()
    };
    let other_seed = BakeParams {
        share_repeat: false,
        ..coarse(4, 2)
    };
    let reference = bake::bake(&paper, &suns, &unshared, None, &|_| {}).unwrap();
    let shared = bake::bake(&paper, &suns, &shared_params, None, &|_| {}).unwrap();
    let noise = bake::bake(&paper, &suns, &other_seed, None, &|_| {}).unwrap();
    let classes = &shared.bake.times[0].repeat;
    assert!(
        shared.baked_yarns < 40 && shared.baked_yarns == classes.class_count(),
        "{} yarns baked",
        shared.baked_yarns
    );
    let light = |b: &bake::Baked| -> BakedLighting { b.bake.times[0].lighting.clone() };
    let (r, s, n) = (light(&reference), light(&shared), light(&noise));
    let sharing: Vec<usize> = (0..40).filter(|&y| !classes.is_representative(y)).collect();
    assert!(!sharing.is_empty());

    // A representative's own shadows and L2 are its unshared ones exactly (the same rays).
    for y in (0..40).filter(|&y| classes.is_representative(y)) {
        assert_eq!(r.yarns[y].shadow, s.yarns[y].shadow, "yarn {y}");
        assert_eq!(r.yarns[y].l2, s.yarns[y].l2, "yarn {y}");
    }
    // A yarn sharing tables: its shadows are its own up to rounding (its neighbourhood within
    // the shadow rays' reach is the representative's), and L2 (the sun's, exact, plus the
    // sky's, from rays), the sky it sees and L3 differ by no more than Monte Carlo noise: at
    // most 1.5× the difference another seed of those rays makes.
    for &y in &sharing {
        let (a, b) = (r.yarns[y].shadow.values(), s.yarns[y].shadow.values());
        let mean_abs = a.iter().zip(b).map(|(p, q)| (p - q).abs()).sum::<f32>() / a.len() as f32;
        assert!(mean_abs < 1e-3, "yarn {y}: mean |ΔS| {mean_abs}");
    }
    let l2 = relative_rms(sharing.iter().map(|&y| (&*r.yarns[y].l2, &*s.yarns[y].l2)));
    let l2_floor = relative_rms(sharing.iter().map(|&y| (&*r.yarns[y].l2, &*n.yarns[y].l2)));
    assert!(l2_floor > 0.0, "the sky's rays make L2's noise");
    assert!(
        l2 <= 1.5 * l2_floor,
        "L2 of the sharing yarns differs by {l2}, another seed by {l2_floor}"
    );
    let sky_irradiance = |b: &BakedLighting, y: usize| -> Vec<[f32; 3]> {
        b.yarns[y]
            .sky
            .as_ref()
            .expect("the default bake has a sky")
            .irradiance()
            .to_vec()
    };
    let (mut d_shared, mut d_seed, mut sum) = (0.0f64, 0.0f64, 0.0f64);
    for &y in &sharing {
        let (a, b, c) = (
            sky_irradiance(&r, y),
            sky_irradiance(&s, y),
            sky_irradiance(&n, y),
        );
        for ((p, q), o) in a.iter().zip(&b).zip(&c) {
            for k in 0..3 {
                d_shared += f64::from(p[k] - q[k]).powi(2);
                d_seed += f64::from(p[k] - o[k]).powi(2);
                sum += f64::from(p[k]).powi(2);
            }
        }
    }
    let (sky, sky_floor) = ((d_shared / sum).sqrt(), (d_seed / sum).sqrt());
    assert!(
        sky <= 1.5 * sky_floor,
        "the sky of the sharing yarns differs by {sky}, another seed by {sky_floor}"
    );
    let l3 = relative_rms(sharing.iter().map(|&y| (&*r.yarns[y].l3, &*s.yarns[y].l3)));
    let floor = relative_rms(sharing.iter().map(|&y| (&*r.yarns[y].l3, &*n.yarns[y].l3)));
    assert!(floor > 0.0);
    assert!(
        l3 <= 1.5 * floor,
        "L3 of the sharing yarns differs by {l3}, another seed by {floor}"
    );

    // The file holds the representatives only and reads back with every yarn's tables.
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.bake"), dir.path().join("b.bake"));
    let full = store::save(&a, &reference.bake).unwrap();
    let small = store::save(&b, &shared.bake).unwrap();
    assert!(small * 2 < full, "{small} vs {full} bytes");
    let back = store::load_for_weave(&b, &paper).unwrap();
    assert_eq!(&back.times[0].repeat, classes);
    // A file without the table (every yarn baked) shares nothing.
    let per_yarn = store::load_for_weave(&a, &paper).unwrap();
    assert_eq!(per_yarn.times[0].repeat, RepeatClasses::unshared(40));
    for y in 0..40 {
        let rep = classes.representative(y);
        assert_eq!(
            back.times[0].lighting.yarns[y].l3,
            back.times[0].lighting.yarns[rep].l3
        );
        assert_eq!(
            back.times[0].lighting.yarns[y].length_mm,
            s.yarns[y].length_mm
        );
    }
}

#[test]
fn each_sun_shares_as_far_as_its_own_elevation_allows_whatever_suns_share_the_bake() {
    // 05:00 in Moscow in June is ~7° up: its shadow rays run far across the patch, so few
    // yarns may share; at noon (57°) most do. Baked together, each sun keeps its own classes
    // and its tables are those of its bake alone, bit for bit.
    let paper = weave("paper.toml");
    let params = coarse(2, 3);
    let both = bake::bake(&paper, &suns(&["05:00", "12:00"]), &params, None, &|_| {}).unwrap();
    let low = bake::bake(&paper, &suns(&["05:00"]), &params, None, &|_| {}).unwrap();
    let noon = bake::bake(&paper, &suns(&["12:00"]), &params, None, &|_| {}).unwrap();
    let counts = &both.baked_yarns_per_sun;
    assert_eq!(counts, &[low.baked_yarns, noon.baked_yarns]);
    assert!(
        counts[1] < counts[0],
        "noon bakes fewer yarns than the low sun: {counts:?}"
    );
    assert_eq!(both.baked_yarns, counts[0]);
    for (t, alone) in both.bake.times.iter().zip([&low, &noon]) {
        let a = &alone.bake.times[0];
        assert_eq!(t.repeat, a.repeat, "{}", t.label);
        assert_eq!(t.lighting, a.lighting, "{}", t.label);
    }
    // The file keeps each sun's classes, and only each sun's representatives' tables.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("day.bake");
    store::save(&path, &both.bake).unwrap();
    let back = store::load_for_weave(&path, &paper).unwrap();
    for (b, t) in back.times.iter().zip(&both.bake.times) {
        assert_eq!(b.repeat, t.repeat, "{}", t.label);
    }
    let file = std::fs::read(&path).unwrap();
    let has = |name: &str| file.windows(name.len()).any(|w| w == name.as_bytes());
    let shared_at_noon = (0..40)
        .find(|&y| {
            both.bake.times[0].repeat.is_representative(y)
                && !both.bake.times[1].repeat.is_representative(y)
        })
        .expect("a yarn baked under the low sun shares at noon");
    assert!(has(&format!("t0.y{shared_at_noon}.L3")));
    assert!(!has(&format!("t1.y{shared_at_noon}.L3")));
}

#[test]
fn a_time_has_one_label_and_one_fingerprint_however_it_is_written() {
    let written = ["17:00", "17:00:00", "17:0:0.0"];
    let labels: Vec<String> = written
        .iter()
        .map(|t| bake::time_label(t.parse().unwrap()))
        .collect();
    assert_eq!(labels, ["17:00", "17:00", "17:00"]);
    assert_eq!(
        bake::time_label("17:00:30".parse().unwrap()),
        "17:00:30".to_owned()
    );
    let params = BakeParams::default();
    let fingerprints: Vec<String> = written
        .iter()
        .map(|t| bake::fingerprint(b"weave", &params, &suns(&[t])))
        .collect();
    assert!(fingerprints.iter().all(|f| *f == fingerprints[0]));
    assert_ne!(
        fingerprints[0],
        bake::fingerprint(b"weave", &params, &suns(&["17:01"]))
    );
}
