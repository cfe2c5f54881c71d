//! Cost of the sun and the sky: what a bake or a render pays per light set-up and per sky lookup.

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use std::hint::black_box;
use weavelight::light::sky::Sky;
use weavelight::light::sun::{Sun, SunParams};

fn sun_and_sky(c: &mut Criterion) {
    let params = SunParams::default();
    c.bench_function("Sun::compute (SPA + air mass + 41-sample spectrum)", |b| {
        b.iter(|| Sun::compute(black_box(&params)).unwrap())
    });
    let sun = Sun::compute(&params).unwrap();
    c.bench_function("Sky::preetham", |b| {
        b.iter(|| Sky::preetham(black_box(&sun), 3.0).unwrap())
    });
    let sky = Sky::preetham(&sun, 3.0).unwrap();
    let directions: Vec<DVec3> = (0..1024)
        .map(|i| {
            let (z, phi) = ((i as f64 + 0.5) / 1024.0, i as f64 * 2.399_963);
            let r = (1.0 - z * z).sqrt();
            DVec3::new(r * phi.cos(), r * phi.sin(), z)
        })
        .collect();
    c.bench_function("Sky::radiance x1024 directions", |b| {
        b.iter(|| {
            directions
                .iter()
                .map(|&d| sky.radiance(black_box(d))[2])
                .sum::<f64>()
        })
    });
    c.bench_function("Sky::horizontal_irradiance (64 x 128 cells)", |b| {
        b.iter(|| black_box(&sky).horizontal_irradiance())
    });
}

criterion_group!(benches, sun_and_sky);
criterion_main!(benches);
