//! Ray throughput of every fast backend on the built-in 40-yarn woven patch: occlusion and
//! attenuation-length queries of shadow rays (from points around and along every yarn towards
//! the sun), in yarn order ("sorted", as a shadow-mask pass generates them) and shuffled
//! ("random"), on one thread and on all threads. All figures come from one run, so the ratios
//! between them are trustworthy even on a noisy shared machine (absolute rates vary ±30 %).
//!
//! `cargo bench --bench rays` prints markdown tables (copied into `docs/bench/rays.md`).
//! `WEAVELIGHT_BENCH_REPEATS` (default 5): passes per figure, the best is kept.

use glam::Vec3;
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_pcg::Pcg64;
use rayon::prelude::*;
use std::time::Instant;
use weavelight::geometry::patch::{PatchSpec, plain_weave};
use weavelight::geometry::{YarnTube, tube};
use weavelight::rays::{Ray, RayBackend, select};

/// A shadow ray and the yarn it leaves.
#[derive(Clone, Copy)]
struct ShadowRay {
    ray: Ray,
    yarn: u32,
}

/// Rays from `around` points on every axis sample of every yarn, on the sun-facing side,
/// towards `sun`, in order along each yarn. The points are the vertices of an `around`-sided
/// tube mesh, which lie on the round tube.
fn shadow_rays(tubes: &[YarnTube], sun: Vec3, around: usize) -> Vec<ShadowRay> {
    let mut rays = Vec::new();
    for (yarn, t) in tubes.iter().enumerate() {
        let ring = tube::mesh(t, around);
        let rings = t.axis.len() * around;
        for (p, n) in ring.positions[..rings].iter().zip(&ring.normals[..rings]) {
            if n.dot(sun) > 0.05 {
                rays.push(ShadowRay {
                    ray: Ray::new(*p, sun, 1e-4, f32::INFINITY).expect("finite ray"),
                    yarn: yarn as u32,
                });
            }
        }
    }
    rays
}

#[derive(Clone, Copy, PartialEq)]
enum Query {
    Occlusion,
    Attenuation,
}

/// Rays per second of `query` over `rays` on the current rayon pool, best of `repeats`.
fn rate(backend: &dyn RayBackend, rays: &[ShadowRay], query: Query, repeats: usize) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..repeats {
        let start = Instant::now();
        // Chunks keep the per-ray order within a thread (what makes sorted rays coherent).
        let checksum: f64 = rays
            .par_chunks(1024)
            .map(|chunk| {
                chunk
                    .iter()
                    .map(|r| match query {
                        Query::Occlusion => f64::from(u8::from(backend.occluded(&r.ray))),
                        Query::Attenuation => {
                            f64::from(backend.attenuation_length(&r.ray, Some(r.yarn)))
                        }
                    })
                    .sum::<f64>()
            })
            .sum();
        best = best.min(start.elapsed().as_secs_f64());
        std::hint::black_box(checksum);
    }
    rays.len() as f64 / best
}

fn main() {
    let repeats: usize = std::env::var("WEAVELIGHT_BENCH_REPEATS")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(5);
    let tubes = plain_weave(&PatchSpec::default());
    let sun = Vec3::new(0.3, -0.2, 1.0).normalize();
    let sorted = shadow_rays(&tubes, sun, 16);
    let mut random = sorted.clone();
    random.shuffle(&mut Pcg64::seed_from_u64(1));
    let all_threads = std::thread::available_parallelism().map_or(1, |n| n.get());

    let names: Vec<&str> = select::KNOWN
        .iter()
        .filter(|b| !b.brute_force)
        .map(|b| b.name)
        .collect();
    println!(
        "Scene: built-in plain weave, {} yarns, {} axis segments; {} shadow rays towards sun {:?}; \
         best of {repeats} passes; {all_threads} threads available.\n",
        tubes.len(),
        tubes.iter().map(|t| t.axis.len() - 1).sum::<usize>(),
        sorted.len(),
        sun
    );
    println!(
        "| backend | build ms | order | threads | occlusion Mrays/s | attenuation Mrays/s | attenuation / occlusion time |"
    );
    println!("|---|---:|---|---:|---:|---:|---:|");
    // (backend, order, threads) → (occlusion, attenuation) rays/s
    let mut figures = Vec::new();
    for name in &names {
        let start = Instant::now();
        let backend = select::backend(&tubes, name).expect("valid patch");
        let build_ms = start.elapsed().as_secs_f64() * 1e3;
        for (order, rays) in [("sorted", &sorted), ("random", &random)] {
            for threads in [1, all_threads] {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .expect("thread pool");
                let (occ, att) = pool.install(|| {
                    (
                        rate(backend.as_ref(), rays, Query::Occlusion, repeats),
                        rate(backend.as_ref(), rays, Query::Attenuation, repeats),
                    )
                });
                println!(
                    "| {name} | {build_ms:.0} | {order} | {threads} | {:.2} | {:.2} | {:.2} |",
                    occ / 1e6,
                    att / 1e6,
                    occ / att
                );
                figures.push((*name, order, threads, occ, att));
            }
        }
    }

    // Each backend against the fastest Embree backend for the same query, order and threads
    // (the target: obvhs within 2.5× of Embree); without Embree, against the first.
    let is_embree = |n: &str| n.starts_with("embree");
    let reference_kind = if names.iter().any(|n| is_embree(n)) {
        "fastest Embree backend"
    } else {
        "first backend (no Embree backend in this build)"
    };
    println!("\nSlowdown against the {reference_kind} (time ratio, 1 = as fast):\n");
    println!("| backend | order | threads | occlusion | attenuation |");
    println!("|---|---|---:|---:|---:|");
    for &(name, order, threads, occ, att) in &figures {
        let peers = figures
            .iter()
            .filter(|f| f.1 == order && f.2 == threads)
            .filter(|f| is_embree(f.0) || !names.iter().any(|n| is_embree(n)) && f.0 == names[0]);
        let best_occ = peers.clone().map(|f| f.3).fold(0.0, f64::max);
        let best_att = peers.map(|f| f.4).fold(0.0, f64::max);
        println!(
            "| {name} | {order} | {threads} | {:.2} | {:.2} |",
            best_occ / occ,
            best_att / att
        );
    }
}
