//! Yarn geometry throughput on the built-in 40-yarn plain-weave patch:
//! `cargo bench --bench geometry`.

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use weavelight::geometry::export::{self, write_ply};
use weavelight::geometry::patch::{PatchSpec, plain_weave_fabric};
use weavelight::geometry::{FabricGeometry, GeometryOptions};

fn geometry(c: &mut Criterion) {
    let fabric = plain_weave_fabric(&PatchSpec::default());
    let options = GeometryOptions::default();
    let g = FabricGeometry::build(&fabric, &options).unwrap();

    // With every yarn's (u,v) grid, as a bake of all 40 yarns needs them; and without, as
    // `weave info`, a render from a bake or a bake of a repeat's yarns builds it (grids are
    // built on first use).
    c.bench_function("build_patch_40_yarns", |b| {
        b.iter(|| {
            let g = FabricGeometry::build(black_box(&fabric), &options).unwrap();
            g.yarns().iter().map(|y| y.grid().len()).sum::<usize>()
        })
    });
    c.bench_function("build_patch_40_yarns_no_grids", |b| {
        b.iter(|| FabricGeometry::build(black_box(&fabric), &options).unwrap())
    });
    c.bench_function("mesh_patch_40_yarns", |b| {
        b.iter(|| {
            (0..g.yarns().len())
                .map(|k| g.mesh(k).triangles.len())
                .sum::<usize>()
        })
    });
    c.bench_function("interpenetration_patch", |b| {
        b.iter(|| g.interpenetrations().len())
    });
    let meshes = export::yarn_meshes(&g);
    c.bench_function("write_binary_ply_patch", |b| {
        let mut buf = Vec::with_capacity(16 << 20);
        b.iter(|| {
            buf.clear();
            write_ply(&mut buf, &meshes, true, "bench", None).unwrap();
            buf.len()
        })
    });
    // (u,v) of 1000 surface points spread along one yarn, with and without a segment hint.
    let surface = g.yarns()[5].surface();
    let queries: Vec<_> = (0..1000)
        .map(|k| {
            let u = (k as f64 * 0.618_034) % 1.0;
            let v = surface.length() * k as f64 / 1000.0;
            let p = surface.point(u, v);
            (p, surface.uv_of(p, None).segment)
        })
        .collect();
    c.bench_function("uv_of_1000_hinted", |b| {
        b.iter(|| {
            queries
                .iter()
                .map(|&(p, h)| surface.uv_of(p, Some(h)).u)
                .sum::<f64>()
        })
    });
    c.bench_function("uv_of_1000_unhinted", |b| {
        b.iter(|| {
            queries
                .iter()
                .map(|&(p, _)| surface.uv_of(p, None).u)
                .sum::<f64>()
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).measurement_time(std::time::Duration::from_secs(3));
    targets = geometry
}
criterion_main!(benches);
