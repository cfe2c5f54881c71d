//! Loading weaves: the paper's 20 × 20 scene from TOML, and WIF drafts from 4 × 6 to
//! 641 × 641 threads (parse, drawdown, checks and control points).

use criterion::{Criterion, criterion_group, criterion_main};
use std::hint::black_box;
use std::path::Path;
use weavelight::weave;

fn load(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let files = [
        ("paper.toml (20x20 plain)", root.join("weaves/paper.toml")),
        (
            "wif 4x6 two colour",
            root.join("tests/data/wif/good/two color single treadles.wif"),
        ),
        (
            "wif 641x641 liftplan",
            root.join("tests/data/wif/good/multi-byte liftplan.wif"),
        ),
        (
            "wif 641x641 multi treadled",
            root.join("tests/data/wif/good/multi-byte multi treadled.wif"),
        ),
        // Every thread its own spacing: thousands of distinct flattened side changes.
        (
            "wif 60x60 varied spacing",
            root.join("tests/data/wif/hard/varied-spacing-60.wif"),
        ),
    ];
    let mut group = c.benchmark_group("weave_load");
    group.sample_size(20);
    for (name, path) in &files {
        group.bench_function(*name, |b| {
            b.iter(|| weave::load_with_warnings(black_box(path)).unwrap())
        });
    }
    group.finish();

    // The 641 × 641 draft in its two stages: reading the draft, building the fabric.
    let big = &files[2].1;
    let draft = weave::read_wif(big).unwrap();
    let mut group = c.benchmark_group("wif_641x641_stages");
    group.sample_size(20);
    group.bench_function("read_wif (parse + drawdown)", |b| {
        b.iter(|| weave::read_wif(black_box(big)).unwrap())
    });
    group.bench_function("to_fabric (checks + control points)", |b| {
        b.iter(|| {
            weave::wif::to_fabric(
                black_box(&draft),
                String::new(),
                &Default::default(),
                Default::default(),
            )
        })
    });
    group.finish();
}

criterion_group!(benches, load);
criterion_main!(benches);
