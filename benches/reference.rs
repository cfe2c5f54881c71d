//! The volumetric reference on the paper's scene: wall time and standard error against
//! samples per pixel, its convergence against a high-spp run of itself, and the baked
//! method's error against that run (relative RMSE and the error of the mean colour).
//!
//! Hand-rolled: one process renders everything on the same geometry and backend, so ratios
//! are sound. `cargo bench --bench reference [-- --quick]`; threads are rayon's
//! (`RAYON_NUM_THREADS`, default all cores).

use std::path::Path;
use std::time::Instant;
use weavelight::bake::{self, BakeParams};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{LocalTime, SunParams};
use weavelight::rays::select;
use weavelight::render::camera::{Camera, View};
use weavelight::render::integrator::{self, RenderSettings};
use weavelight::render::reference::{
    ReferenceImage, ReferenceScene, ReferenceSettings, render_reference,
};

/// `sqrt(Σ |a − b|² / Σ |b|²)` over pixels and channels.
fn relative_rmse(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    let (mut num, mut den) = (0.0, 0.0);
    for (x, y) in a.iter().zip(b) {
        for c in 0..3 {
            num += f64::from(x[c] - y[c]).powi(2);
            den += f64::from(y[c]).powi(2);
        }
    }
    (num / den).sqrt()
}

fn mean(img: &[[f32; 3]]) -> [f64; 3] {
    let mut m = [0.0; 3];
    for p in img {
        for c in 0..3 {
            m[c] += f64::from(p[c]) / img.len() as f64;
        }
    }
    m
}

/// Largest relative error of the mean colour over the channels.
fn mean_colour_error(a: [f64; 3], truth: [f64; 3]) -> f64 {
    (0..3)
        .map(|c| (a[c] - truth[c]).abs() / truth[c])
        .fold(0.0, f64::max)
}

/// RMS of the per-pixel standard error relative to the image's RMS: the noise floor of a
/// relative RMSE measured against this image.
fn relative_noise(r: &ReferenceImage) -> f64 {
    let noise: f64 = r.variance.iter().flatten().map(|v| f64::from(*v)).sum();
    let signal: f64 = r
        .image
        .rgb()
        .iter()
        .flatten()
        .map(|x| f64::from(*x).powi(2))
        .sum();
    (noise / signal).sqrt()
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let side = if quick { 64 } else { 128 };
    let spps: &[usize] = if quick { &[4, 16] } else { &[4, 16, 64] };
    let truth_spp = if quick { 64 } else { 256 };
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("weaves/paper.toml");
    let fabric = weavelight::weave::load(&paper).expect("weaves/paper.toml loads");
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend_name = bake::default_backend();
    let backend = select::backend(geometry.tubes(), backend_name).unwrap();
    println!(
        "paper scene, {side} × {side}, backend {backend_name}, threads {}",
        rayon::current_num_threads()
    );
    let (lo, hi) = geometry.bounds();
    for (label, hour) in [("12:00", 12), ("17:00", 17)] {
        let params = SunParams {
            time: LocalTime::new(hour, 0, 0.0).unwrap(),
            ..SunParams::default()
        };
        let suns = bake::sun_positions(&[params]).unwrap();
        let sun = suns[0].sun;
        for view in [View::Top, View::Oblique] {
            let camera =
                Camera::framing(view, (lo.as_dvec3(), hi.as_dvec3()), false, side, side).unwrap();
            let scene = ReferenceScene {
                fabric: &fabric,
                geometry: &geometry,
                backend: backend.as_ref(),
                camera: &camera,
                sun: &sun,
                sky: None,
            };
            let run = |spp: usize, seed: u64| {
                let settings = ReferenceSettings {
                    samples_per_pixel: spp,
                    seed,
                    ..ReferenceSettings::default()
                };
                render_reference(&scene, &settings, &|| {}).unwrap()
            };
            let truth = run(truth_spp, 1_000_003);
            println!(
                "\n### {label}, {} view; truth: {truth_spp} spp in {:.1} s, noise floor {:.4} \
                 (relative RMS of its per-pixel SE), lost walks {}",
                view.name(),
                truth.wall_s,
                relative_noise(&truth),
                truth.lost_paths
            );
            println!(
                "| method | spp | wall s | mean RGB | SE of mean (rel.) | rel. RMSE vs truth | \
                 mean-colour error |"
            );
            println!("|---|---|---|---|---|---|---|");
            let fmt = |m: [f64; 3]| format!("{:.2}, {:.2}, {:.2}", m[0], m[1], m[2]);
            for &spp in spps {
                let r = run(spp, 7);
                let rel_se = (0..3)
                    .map(|c| r.mean_stderr[c] / r.mean_rgb[c])
                    .fold(0.0, f64::max);
                println!(
                    "| reference | {spp} | {:.2} | {} | {:.4} | {:.4} | {:.4} |",
                    r.wall_s,
                    fmt(r.mean_rgb),
                    rel_se,
                    relative_rmse(r.image.rgb(), truth.image.rgb()),
                    mean_colour_error(r.mean_rgb, truth.mean_rgb),
                );
            }
            let t = Instant::now();
            let baked = bake::bake(&paper, &suns, &BakeParams::default(), None, &|_| {}).unwrap();
            let bake_s = t.elapsed().as_secs_f64();
            for spp in [1, 4] {
                let t = Instant::now();
                let b = integrator::render(
                    &camera,
                    &geometry,
                    backend.as_ref(),
                    &baked.bake.times[0].lighting,
                    fabric.largest_tau_per_mm(),
                    &RenderSettings::everywhere(spp, 1),
                    &|| {},
                )
                .unwrap();
                let render_s = t.elapsed().as_secs_f64();
                println!(
                    "| baked (defaults; bake {bake_s:.1} s + render) | {spp} | {:.2} | {} | — | \
                     {:.4} | {:.4} |",
                    bake_s + render_s,
                    fmt(mean(b.rgb())),
                    relative_rmse(b.rgb(), truth.image.rgb()),
                    mean_colour_error(mean(b.rgb()), truth.mean_rgb),
                );
            }
            if quick {
                return;
            }
        }
    }
}
