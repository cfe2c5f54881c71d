//! The 1024 × 1024 render of the paper's scene (paper: about 30 s on a 1.1 GHz Pentium III;
//! target ≤ 2 s here on 2 cores), per backend and view, direct sun at 12:00 and 17:00.
//!
//! Hand-rolled: one process measures every combination on the same warmed-up geometry, so
//! the ratios between them are sound. `cargo bench --bench render [-- --quick]`; the thread
//! count is rayon's (`RAYON_NUM_THREADS`, default all cores).

use std::path::Path;
use std::time::Instant;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{LocalTime, Sun, SunParams};
use weavelight::rays::select;
use weavelight::render::camera::{Camera, View};
use weavelight::render::direct::DirectSunLight;
use weavelight::render::integrator::{self, RenderSettings};

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let side = if quick { 256 } else { 1024 };
    let repeats = if quick { 1 } else { 3 };
    let paper = Path::new(env!("CARGO_MANIFEST_DIR")).join("weaves/paper.toml");
    let fabric = weavelight::weave::load(&paper).expect("weaves/paper.toml loads");
    let t = Instant::now();
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    println!(
        "paper scene: {} yarns, geometry {:.3} s",
        fabric.yarns.len(),
        t.elapsed().as_secs_f64()
    );
    println!("threads: {}", rayon::current_num_threads());
    println!("| backend | time | view | pixels | median s | min s | Mrays/s (camera + shadow) |");
    println!("|---|---|---|---|---|---|---|");
    let names: Vec<&str> = [
        "embree-curve",
        "embree-linear",
        "obvhs-segments",
        "obvhs-mesh",
    ]
    .into_iter()
    .filter(|n| select::info(n).is_ok())
    .collect();
    for name in names {
        let backend = select::backend(geometry.tubes(), name).unwrap();
        for hour in [12, 17] {
            let params = SunParams {
                time: LocalTime::new(hour, 0, 0.0).unwrap(),
                ..SunParams::default()
            };
            let sun = Sun::lighting(&params).unwrap();
            let light = DirectSunLight::new(&fabric, &geometry, backend.as_ref(), &sun).unwrap();
            for view in [View::Top, View::Oblique] {
                let (lo, hi) = geometry.bounds();
                let camera =
                    Camera::framing(view, (lo.as_dvec3(), hi.as_dvec3()), false, side, side)
                        .unwrap();
                let mut times = Vec::new();
                let mut hits = 0;
                for _ in 0..repeats {
                    let t = Instant::now();
                    let image = integrator::render(
                        &camera,
                        &geometry,
                        backend.as_ref(),
                        &light,
                        fabric.largest_tau_per_mm(),
                        &RenderSettings::pixel_centres(),
                        &|| {},
                    )
                    .unwrap();
                    times.push(t.elapsed().as_secs_f64());
                    hits = image
                        .channel("yarn_id.Y")
                        .unwrap()
                        .iter()
                        .filter(|&&id| id >= 0.0)
                        .count();
                }
                times.sort_by(f64::total_cmp);
                let median = times[times.len() / 2];
                // One camera ray per pixel, one shadow ray per hit facing the sun (at most).
                let rays = (side * side + hits) as f64;
                println!(
                    "| {name} | {hour}:00 | {} | {side}² | {median:.3} | {:.3} | {:.2} |",
                    view.name(),
                    times[0],
                    rays / median / 1e6
                );
            }
        }
    }
}
