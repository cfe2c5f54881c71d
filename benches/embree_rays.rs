//! Throughput of the Embree backends on the built-in 40-yarn woven patch: occlusion (single
//! rays and 16-ray packets) against attenuation length (crossings collected by a filter in one
//! traversal, and by re-casting `rtcIntersect1` from each crossing), one thread.
//!
//! `cargo bench --bench embree_rays` (Embree 3.13) or
//! `EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4 cargo bench --bench embree_rays`.
//! Prints a markdown table of Mrays/s; the figures go to docs/bench/embree.md.

use glam::Vec3;
use std::hint::black_box;
use std::time::Instant;
use weavelight::geometry::patch::{PatchSpec, plain_weave};
use weavelight::rays::embree::{EmbreeBackend, Scene, TubeShape};
use weavelight::rays::{Ray, RayBackend};

/// Sun rays at 40° elevation on a grid of origins above the patch, in scan-line order (the
/// spatial order shadow rays are made in).
fn sun_rays(per_side: usize) -> Vec<Ray> {
    let dir = -Vec3::new(0.3, 0.5, 40f32.to_radians().tan() * (0.34f32).sqrt()).normalize();
    let mut rays = Vec::with_capacity(per_side * per_side);
    for j in 0..per_side {
        for i in 0..per_side {
            let p = Vec3::new(
                1.0 + 18.0 * (i as f32 + 0.5) / per_side as f32,
                1.0 + 18.0 * (j as f32 + 0.5) / per_side as f32,
                0.0,
            );
            rays.push(Ray::infinite(p - 2.0 * dir, dir).unwrap());
        }
    }
    rays
}

/// Best of `repeats` runs, in Mrays/s.
fn rate(rays: usize, repeats: usize, mut run: impl FnMut()) -> f64 {
    (0..repeats)
        .map(|_| {
            let start = Instant::now();
            run();
            rays as f64 / start.elapsed().as_secs_f64() / 1e6
        })
        .fold(0.0, f64::max)
}

fn main() {
    let tubes = plain_weave(&PatchSpec::default());
    let rays = sun_rays(400);
    let n = rays.len();
    let repeats = 5;
    println!("{n} sun rays, 40-yarn plain weave, one thread, best of {repeats} runs (Mrays/s)\n");
    println!(
        "| backend | occluded | occluded_many (16-ray packets) | attenuation (filter) | attenuation (re-cast) | attenuation / occluded |"
    );
    println!("|---|---|---|---|---|---|");
    let mut version = String::new();
    for shape in TubeShape::ALL {
        let b = EmbreeBackend::new(&tubes, shape).expect("Embree backend");
        version = b.embree_version().to_owned();
        let occluded = rate(n, repeats, || {
            for r in &rays {
                black_box(b.occluded(r));
            }
        });
        let mut out = vec![false; n];
        let packets = rate(n, repeats, || {
            b.occluded_many(&rays, &mut out);
            black_box(&out);
        });
        let attenuation = rate(n, repeats, || {
            for r in &rays {
                black_box(b.attenuation_length(r, None));
            }
        });
        let scene: &Scene = b.scene();
        let mut buf = Vec::new();
        let recast = rate(n, repeats, || {
            for r in &rays {
                buf.clear();
                scene.crossings_by_recasting(r, &mut buf);
                black_box(&buf);
            }
        });
        println!(
            "| {} | {occluded:.2} | {packets:.2} | {attenuation:.2} | {recast:.2} | {:.2} |",
            b.name(),
            occluded / attenuation
        );
    }
    println!("\n{version}");
}
