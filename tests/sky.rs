//! The sky as a second light, end to end: a bake with the sky against the reference renderer
//! under the same sky, on scenes where the sky's share of the image can be isolated exactly —
//! the same seed with and without the sky leaves the sun's light identical in both images, so
//! their difference is the sky's light alone — and the bake's sky tables against what they are
//! made from (file round trip, thread counts).

mod common;

use common::scene::{Scene, coarse_bake_params};
use std::path::Path;

use weavelight::bake::{self, BakeParams, SkyLight, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sky::Sky;
use weavelight::light::sun::SunParams;
use weavelight::render::camera::{Camera, View};
use weavelight::render::integrator::{self, RenderSettings};
use weavelight::render::reference::{ReferenceScene, ReferenceSettings, render_reference};
use weavelight::weave;

/// The sky's share of layer `layer` on one straight warp yarn along x (−1.5 to 1.5 mm, radius
/// 0.2 mm) of extinction `tau` (per mm), single-scattering albedo `albedo` and surface `kd`
/// (grey; no gloss), seen from above at 64 spp.
fn lone_yarn_sky_share(tau: f64, albedo: f64, kd: f64, layer: &str) -> SkyShare {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lone.toml");
    std::fs::write(
        &path,
        format!(
            "name = \"lone yarn\"\n[materials.m]\ntau_per_mm = {tau:?}\n\
             albedo = [{albedo:?}, {albedo:?}, {albedo:?}]\nkd = [{kd:?}, {kd:?}, {kd:?}]\n\
             ks = 0.0\nphong_exponent = 1.0\n\
             [[yarn]]\nset = \"warp\"\nradius_mm = 0.2\nmaterial = \"m\"\n\
             points_mm = [[-1.5, 0, 0], [0, 0, 0], [1.5, 0, 0]]\n"
        ),
    )
    .unwrap();
    sky_share(&path, layer, View::Top, 64)
}

fn params(sky: Option<SkyLight>) -> BakeParams {
    BakeParams {
        photons_per_direction: 20_000,
        interreflection: InterreflectionParams {
            rays_per_cell: 4,
            ..InterreflectionParams::default()
        },
        backend: "embree-curve".into(),
        sky,
        ..BakeParams::default()
    }
}

/// Per-channel means of layer `name` (`L1`, `L2`, … or the beauty `""`) of an EXR-like image.
fn layer_mean(channel: impl Fn(&str) -> Vec<f32>, name: &str) -> [f64; 3] {
    let mut m = [0.0; 3];
    for (c, s) in ["R", "G", "B"].iter().enumerate() {
        let key = if name.is_empty() {
            (*s).to_owned()
        } else {
            format!("{name}.{s}")
        };
        let v = channel(&key);
        m[c] = v.iter().map(|&x| f64::from(x)).sum::<f64>() / v.len() as f64;
    }
    m
}

/// The sky's share of layer `layer` in the baked image and in the reference (each with the sky
/// minus without it), the reference's standard error of that share per channel, and the scene.
struct SkyShare {
    baked: [f64; 3],
    reference: [f64; 3],
    stderr: [f64; 3],
    /// The layer under the sun alone: baked, reference.
    sun_only: ([f64; 3], [f64; 3]),
}

fn sky_share(path: &Path, layer: &str, view: View, spp: usize) -> SkyShare {
    let s = Scene::new(weave::load(path).unwrap());
    let suns = bake::sun_positions(&[SunParams::default()]).unwrap();
    let sky_light = SkyLight::default();
    let sky: Sky = sky_light.over(&suns[0]).unwrap();
    let (lo, hi) = s.geometry.bounds();
    let camera = Camera::framing(view, (lo.as_dvec3(), hi.as_dvec3()), false, 48, 48).unwrap();

    let baked_layer = |sky: Option<SkyLight>| {
        let baked = bake::bake(path, &suns, &params(sky), None, &|_| {}).unwrap();
        let image = integrator::render(
            &camera,
            &s.geometry,
            s.backend.as_ref(),
            &baked.bake.times[0].lighting,
            s.fabric.largest_tau_per_mm(),
            &RenderSettings::everywhere(16, 1),
            &|| {},
        )
        .unwrap();
        layer_mean(|k| image.channel(k).unwrap().to_vec(), layer)
    };
    let (with, without) = (baked_layer(Some(sky_light)), baked_layer(None));

    // The same seed with and without the sky: every path is the same, and the sun's light on
    // it too, so the difference of the two images is the sky's light and its noise alone.
    // Rendered as `RUNS` runs of independent seeds, whose spread gives the share's standard
    // error (the pixels' spread would mix the image's structure into it).
    const RUNS: usize = 8;
    let reference_layer = |sky: Option<&Sky>, seed: u64| {
        let scene = ReferenceScene {
            fabric: &s.fabric,
            geometry: &s.geometry,
            backend: s.backend.as_ref(),
            camera: &camera,
            sun: &suns[0].sun,
            sky,
        };
        let settings = ReferenceSettings {
            samples_per_pixel: spp.div_ceil(RUNS),
            seed,
            max_bounces: weavelight::render::reference::DEFAULT_MAX_BOUNCES,
        };
        let image = render_reference(&scene, &settings, &|| {}).unwrap().image;
        layer_mean(|k| image.channel(k).unwrap().to_vec(), layer)
    };
    let runs: Vec<([f64; 3], [f64; 3])> = (0..RUNS as u64)
        .map(|k| {
            (
                reference_layer(Some(&sky), 11 + k),
                reference_layer(None, 11 + k),
            )
        })
        .collect();
    let mut reference = [0.0; 3];
    let mut stderr = [0.0; 3];
    let mut sun_only = [0.0; 3];
    for c in 0..3 {
        let shares: Vec<f64> = runs.iter().map(|(w, o)| w[c] - o[c]).collect();
        let n = RUNS as f64;
        let mean = shares.iter().sum::<f64>() / n;
        let var = shares.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        reference[c] = mean;
        stderr[c] = (var / n).sqrt();
        sun_only[c] = runs.iter().map(|(_, o)| o[c]).sum::<f64>() / n;
    }
    SkyShare {
        baked: [0, 1, 2].map(|c| with[c] - without[c]),
        reference,
        stderr,
        sun_only: (without, sun_only),
    }
}

fn assert_agrees(share: &SkyShare, relative: f64, what: &str) {
    println!(
        "{what}: baked {:?}, reference {:?} ± {:?}; under the sun alone: baked {:?}, reference {:?}",
        share.baked, share.reference, share.stderr, share.sun_only.0, share.sun_only.1
    );
    for c in 0..3 {
        let (b, r) = (share.baked[c], share.reference[c]);
        assert!(r > 0.0, "{what}: the sky adds no light in channel {c}");
        assert!(
            (b - r).abs() <= relative * r + 3.0 * share.stderr[c],
            "{what}, channel {c}: baked {b:.4e} against the reference's {r:.4e} ± {:.1e}",
            share.stderr[c]
        );
    }
    // A clear sky is blue: it lights the yarn bluer than red in both renderers.
    assert!(share.baked[2] > share.baked[0] && share.reference[2] > share.reference[0]);
}

/// The sky's diffuse reflection (L1's K_d term) from a lone opaque yarn seen from above: the
/// bake's stored sky irradiance per cell against the reference's escaping surface bounces.
#[test]
fn sky_on_a_lone_diffuse_yarn_matches_the_reference() {
    let share = lone_yarn_sky_share(40.0, 0.0, 0.3, "L1");
    assert_agrees(&share, 0.03, "sky L1, top");
}

/// The sky's light scattered inside the yarn (L2) on a lone white yarn with no surface term:
/// the bake's sky irradiance through F against the reference's walks that exit towards the sky.
/// Measured 3.6–4.5 % low (the exit lobes are those of diffuse incidence,
/// `SubsurfaceKernel::directional_gather`); through F's Lambertian-incidence cell and with a
/// Lambertian exit, as the bake first had it, it was 10–29 % high.
#[test]
fn sky_under_a_lone_scattering_yarn_matches_the_reference() {
    let share = lone_yarn_sky_share(5.0, 0.9, 0.0, "L2");
    assert_agrees(&share, 0.06, "sky L2, top");
}

/// The sky's tables survive the file (f16 irradiance, 8-bit openness) and a bake is the same
/// whatever the thread count.
#[test]
fn sky_tables_round_trip_and_do_not_depend_on_threads() {
    let weave = Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml"));
    let suns = bake::sun_positions(&[SunParams::default()]).unwrap();
    let params = coarse_bake_params();
    assert!(params.sky.is_some(), "the default bake has a sky");
    let bake_on = |threads: usize| {
        common::on_threads(threads, || {
            bake::bake(weave, &suns, &params, None, &|_| {}).unwrap()
        })
    };
    let (one, two) = (bake_on(1), bake_on(2));
    let dir = tempfile::tempdir().unwrap();
    let (p1, p2) = (dir.path().join("one.bake"), dir.path().join("two.bake"));
    store::save(&p1, &one.bake).unwrap();
    store::save(&p2, &two.bake).unwrap();
    assert_eq!(
        std::fs::read(&p1).unwrap(),
        std::fs::read(&p2).unwrap(),
        "bakes on 1 and 2 threads differ"
    );

    let back = store::load_for_weave(&p1, weave).unwrap();
    let (a, b) = (
        &one.bake.times[0].lighting,
        &back.time("12:00").unwrap().lighting,
    );
    assert_eq!(
        a.sky.as_ref().map(Sky::model),
        b.sky.as_ref().map(Sky::model)
    );
    assert!(b.sky.is_some(), "the loaded bake lost its sky");
    for (ya, yb) in a.yarns.iter().zip(&b.yarns) {
        let (ea, eb) = (ya.sky.as_ref().unwrap(), yb.sky.as_ref().unwrap());
        assert_eq!((ea.nu(), ea.nv()), (eb.nu(), eb.nv()));
        for (x, y) in ea.irradiance().iter().zip(eb.irradiance()) {
            for c in 0..3 {
                assert!((x[c] - y[c]).abs() <= 1e-3 * x[c].abs() + 1e-3, "E_sky");
            }
        }
        for (x, y) in ea.openness().iter().zip(eb.openness()) {
            assert!((x - y).abs() <= 0.5 / 255.0 + 1e-6, "openness {x} vs {y}");
            assert!((0.0..=1.0).contains(x));
        }
    }
}
