//! Benchmarks of the photon walk, printed as markdown tables for `docs/bench/optics.md`.
//!
//! - `cargo bench --bench optics`: scattering events (and photons) per second on 1 and 2
//!   threads, for three media.
//! - `cargo bench --bench optics -- error`: the relative RMS error of F for the paper's yarn
//!   against a run with 100× the default photons, versus photons per direction and time; also
//!   written as CSV to `target/bench-optics-error.csv`.

use std::time::Instant;
use weavelight::optics::grid::{Axes, bake_incident_cell, dv_max_mm, projected_solid_angle};
use weavelight::optics::{BssrdfParams, Launch, Medium, Shape, Walker};

fn main() {
    if std::env::args().any(|a| a == "error") {
        error_sweep();
    } else {
        throughput();
    }
}

/// CPU time of this process, user + system, from /proc (Linux; 100 ticks per second there).
/// On a shared machine wall time measures the neighbours too; CPU time measures the walk.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let fields: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    let ticks: f64 = fields.get(11)?.parse::<f64>().ok()? + fields.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("thread pool")
}

fn throughput() {
    let grey = |tau, albedo, g| Medium::new(tau, [albedo; 3], g, None).expect("valid medium");
    let cases = [
        (
            "van de Hulst slab: τ 1/mm, d 2 mm, α 0.9, g 0.75, normal incidence",
            Walker::new(Shape::slab(2.0).unwrap(), grey(1.0, 0.9, 0.75)),
            Launch::from_degrees(0.0, 0.0).unwrap(),
            4_000_000,
        ),
        (
            "paper yarn: cylinder r 0.2 mm, τ 4/mm, α (0.95, 0.4, 0.3), Lambertian",
            Walker::new(
                Shape::cylinder(0.2).unwrap(),
                BssrdfParams::paper_yarn().medium,
            ),
            Launch::lambertian(),
            4_000_000,
        ),
        (
            "deep yarn: cylinder r 0.5 mm, τ 20/mm, α 0.99, isotropic, Lambertian",
            Walker::new(Shape::cylinder(0.5).unwrap(), grey(20.0, 0.99, 0.0)),
            Launch::lambertian(),
            200_000,
        ),
    ];
    println!(
        "| medium | threads | photons | scattering events | wall s | M events/s (wall) | \
         M photons/s (wall) | M events per CPU-s |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|");
    for (name, walker, launch, photons) in cases {
        for threads in [1, 2] {
            pool(threads).install(|| {
                walker.run(launch, photons / 20, 99); // warm caches and threads
                // Best of three: the machine is shared, the minimum is the least disturbed.
                let (mut best, mut best_cpu) = (f64::INFINITY, f64::INFINITY);
                let mut events = 0;
                for seed in 1..=3 {
                    let (start, cpu) = (Instant::now(), cpu_seconds());
                    let s = walker.run(launch, photons, seed);
                    best = best.min(start.elapsed().as_secs_f64());
                    if let (Some(a), Some(b)) = (cpu, cpu_seconds()) {
                        best_cpu = best_cpu.min(b - a);
                    }
                    events = s.simulated_events;
                }
                println!(
                    "| {name} | {threads} | {photons} | {events} | {best:.3} | {:.1} | {:.2} | {:.1} |",
                    events as f64 / best / 1e6,
                    photons as f64 / best / 1e6,
                    events as f64 / best_cpu / 1e6,
                );
            });
        }
    }
}

/// Photons per direction of the reference: 100× the 65 536 of the highest point the sweep
/// compares fairly (beyond it the reference's own noise is a fifth or more of the error).
const REFERENCE_PHOTONS: u64 = 100 << 16;

/// Incident cells of the 16 × 16 grid sampled by the sweep: normal to near-grazing.
const CELLS: [(usize, usize); 4] = [(0, 0), (5, 3), (10, 6), (15, 9)];

fn error_sweep() {
    let base = BssrdfParams::paper_yarn();
    let dv = dv_max_mm(&base).expect("valid params");
    let axes = Axes::new(&base.grid, dv);
    let g = base.grid;
    let cells: Vec<usize> = CELLS.iter().map(|&(t, p)| t * g.phi_l + p).collect();
    // Bin measure (projected solid angle of the exit cell; the bin area is a constant factor).
    let bin_weights: Vec<f64> = (0..g.theta_v * g.phi_v * g.du * g.dv * 3)
        .map(|k| {
            let dir = k / (g.du * g.dv * 3);
            let (a, b) = (dir / g.phi_v, dir % g.phi_v);
            projected_solid_angle(
                [axes.theta_v[a], axes.theta_v[a + 1]],
                [axes.phi_v[b], axes.phi_v[b + 1]],
            )
        })
        .collect();
    let bake = |photons: u64, seed: u64| -> (Vec<Vec<f32>>, f64, f64) {
        let params = BssrdfParams {
            photons_per_direction: photons,
            seed,
            ..base
        };
        let (start, cpu) = (Instant::now(), cpu_seconds());
        let f = pool(2).install(|| {
            use rayon::prelude::*;
            cells
                .par_iter()
                .map(|&c| bake_incident_cell(&params, dv, c).unwrap())
                .collect()
        });
        let cpu = cpu.zip(cpu_seconds()).map_or(f64::NAN, |(a, b)| b - a);
        (f, start.elapsed().as_secs_f64(), cpu)
    };
    // 100× the largest count swept that is not marked as reference-limited.
    let reference_photons = REFERENCE_PHOTONS;
    let (reference, ref_seconds, _) = bake(reference_photons, 1_000);
    eprintln!("reference: {reference_photons} photons per direction in {ref_seconds:.1} s");
    let mut csv = String::from(
        "photons_per_direction,relative_rms_error,relative_l1_error,wall_seconds_4_cells,\
         cpu_seconds_4_cells,wall_seconds_full_grid_estimate\n",
    );
    println!(
        "Δv support ±{dv:.4} mm; reference {reference_photons} photons per direction, 4 incident cells {CELLS:?}"
    );
    println!();
    println!(
        "| photons per direction | relative RMS error of F | relative L1 error of F | \
         wall s, 4 cells (2 threads) | CPU s, 4 cells | est. wall s, 16 × 16 grid |"
    );
    println!("|---:|---:|---:|---:|---:|---:|");
    for shift in (8..=18).step_by(2) {
        let photons = 1u64 << shift;
        let (f, seconds, cpu) = bake(photons, 1);
        // RMS: dominated by the sharp unscattered peak. L1: the fraction of exiting energy put
        // in the wrong bins, which weighs the diffuse halo as the L2 gather sees it.
        let (mut num, mut den, mut num1, mut den1) = (0.0, 0.0, 0.0, 0.0);
        for (fc, rc) in f.iter().zip(&reference) {
            for ((&x, &r), w) in fc.iter().zip(rc).zip(&bin_weights) {
                let (x, r) = (f64::from(x), f64::from(r));
                num += w * (x - r).powi(2);
                den += w * r * r;
                num1 += w * (x - r).abs();
                den1 += w * r.abs();
            }
        }
        let (error, error1) = ((num / den).sqrt(), num1 / den1);
        let full = seconds * (g.theta_l * g.phi_l) as f64 / cells.len() as f64;
        println!("| {photons} | {error:.4} | {error1:.4} | {seconds:.3} | {cpu:.2} | {full:.1} |");
        csv += &format!("{photons},{error},{error1},{seconds},{cpu},{full}\n");
    }
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/bench-optics-error.csv");
    weavelight::io::write_bytes_atomically(&path, csv.as_bytes()).expect("write CSV");
    eprintln!("wrote {}", path.display());
}
