//! The bake of the paper's scene (paper: about 7 minutes on a 1.1 GHz Pentium III for 40
//! yarns; target ≤ 10 s here on 2 cores), what sharing tables along the weave's repeat saves
//! and costs, and the throughput of several weaves in one run.
//!
//! Hand-rolled, one process, sections chosen by argument (default all):
//!
//! - `stages`: wall and CPU seconds of each stage (shadow masks, L2, L3), unshared and shared;
//! - `repeat`: the image error of the shared bake against the unshared one, per yarn, for the
//!   yarns baked (representatives, which include every yarn near the patch's edge) and those
//!   sharing a representative's tables, beside the Monte Carlo noise floor (the unshared bake
//!   with another L3 seed, measured the same way);
//! - `throughput`: fabric × sun positions per minute, the shipped weaves baked one by one and
//!   all in one run.
//!
//! `cargo bench --bench bake [-- stages repeat throughput]`. F comes from (and goes to) the
//! crate's `.weavelight-cache/`, as for `weavelight bake`.

use std::path::{Path, PathBuf};
use std::time::Instant;
use weavelight::bake::cache::BssrdfCache;
use weavelight::bake::{self, BakeParams, Baked, SunPosition, store};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::{LocalTime, SunParams};
use weavelight::rays::select;
use weavelight::render::camera::{Camera, View};
use weavelight::render::image::LinearImage;
use weavelight::render::integrator::{self, RenderSettings, Translucency};

fn crate_path(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// User + system CPU seconds of this process so far (Linux `/proc`, USER_HZ = 100).
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit(')').next().unwrap_or_default();
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // Fields after the command name: state is 0, utime 11, stime 12.
    (ticks(11) + ticks(12)) / 100.0
}

fn suns() -> Vec<SunPosition> {
    let params: Vec<SunParams> = [12, 17]
        .iter()
        .map(|&h| SunParams {
            time: LocalTime::new(h, 0, 0.0).unwrap(),
            ..SunParams::default()
        })
        .collect();
    bake::sun_positions(&params).unwrap()
}

fn cache() -> BssrdfCache {
    BssrdfCache::new(crate_path(".weavelight-cache"), u64::MAX)
}

/// Bakes `weave` with `params`; returns the bake, wall and CPU seconds.
fn timed_bake(weave: &Path, params: &BakeParams) -> (Baked, f64, f64) {
    let (t, cpu) = (Instant::now(), cpu_seconds());
    let baked = bake::bake(weave, &suns(), params, Some(&cache()), &|_| {}).unwrap();
    (baked, t.elapsed().as_secs_f64(), cpu_seconds() - cpu)
}

fn file_bytes(bake: &store::Bake) -> usize {
    let dir = tempfile::tempdir().unwrap();
    store::save(&dir.path().join("b.bake"), bake).unwrap()
}

fn stages(paper: &Path) {
    println!("## stages: weaves/paper.toml, 12:00 + 17:00, default parameters");
    println!("threads: {}", rayon::current_num_threads());
    println!(
        "| tables | yarns baked | wall s | CPU s | shadow s | L2 s | L3 s | kernels s | geometry s | F s | file bytes |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|");
    for share in [false, true] {
        let params = BakeParams {
            share_repeat: share,
            ..BakeParams::default()
        };
        let (baked, wall, cpu) = timed_bake(paper, &params);
        let s = baked.seconds;
        println!(
            "| {} | {} | {wall:.2} | {cpu:.2} | {:.2} | {:.2} | {:.2} | {:.3} | {:.3} | {:.3} | {} |",
            if share { "shared (repeat)" } else { "per yarn" },
            baked.baked_yarns,
            s.shadow_s,
            s.l2_s,
            s.l3_s,
            s.kernels_s,
            s.prepare_s,
            s.bssrdf_s,
            file_bytes(&baked.bake)
        );
    }
}

/// Per-yarn relative RMS difference of the total RGB between two renders of one camera:
/// `sqrt(Σ |a − b|² / Σ |a|²)` over the pixels that see each yarn.
fn per_yarn_error(a: &LinearImage, b: &LinearImage, yarns: usize) -> Vec<f64> {
    let ids = a.channel("yarn_id.Y").unwrap();
    let (mut num, mut den) = (vec![0.0f64; yarns], vec![0.0f64; yarns]);
    for ((p, q), &id) in a.rgb().iter().zip(b.rgb()).zip(ids) {
        if id < 0.0 {
            continue;
        }
        let y = id as usize;
        for c in 0..3 {
            num[y] += f64::from(p[c] - q[c]).powi(2);
            den[y] += f64::from(p[c]).powi(2);
        }
    }
    num.iter()
        .zip(&den)
        .map(|(n, d)| if *d > 0.0 { (n / d).sqrt() } else { 0.0 })
        .collect()
}

/// Which yarns belong to a group of the error table.
/// Whether yarn `y` belongs to a group under sun position `t`: `(t, y)`.
type Membership<'a> = Box<dyn Fn(usize, usize) -> bool + 'a>;

fn render_all(geometry: &FabricGeometry, bake: &store::Bake, side: usize) -> Vec<LinearImage> {
    let backend = select::backend(geometry.tubes(), &bake.params.backend).unwrap();
    let (lo, hi) = geometry.bounds();
    let mut out = Vec::new();
    for t in &bake.times {
        for view in [View::Top, View::Oblique] {
            let camera =
                Camera::framing(view, (lo.as_dvec3(), hi.as_dvec3()), false, side, side).unwrap();
            out.push(
                integrator::render(
                    &camera,
                    geometry,
                    backend.as_ref(),
                    &t.lighting,
                    0.0,
                    // Each yarn's own tables, compared per yarn: the first surface alone.
                    &RenderSettings {
                        translucency: Translucency::Opaque,
                        ..RenderSettings::pixel_centres()
                    },
                    &|| {},
                )
                .unwrap(),
            );
        }
    }
    out
}

fn repeat(paper: &Path) {
    println!(
        "## repeat: image error of sharing, weaves/paper.toml, 12:00 + 17:00, top + oblique, 512²"
    );
    let fabric = weavelight::weave::load(paper).unwrap();
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let n = fabric.yarns.len();
    let unshared = BakeParams {
        share_repeat: false,
        ..BakeParams::default()
    };
    let reference = timed_bake(paper, &unshared).0.bake;
    let reference_images = render_all(&geometry, &reference, 512);
    let other_seed = BakeParams {
        interreflection: InterreflectionParams {
            seed: 2,
            ..unshared.interreflection
        },
        ..unshared.clone()
    };
    let noise = timed_bake(paper, &other_seed).0.bake;
    let noise_err: Vec<Vec<f64>> = render_all(&geometry, &noise, 512)
        .iter()
        .zip(&reference_images)
        .map(|(b, a)| per_yarn_error(a, b, n))
        .collect();
    println!(
        "| reach mm | yarns baked | file bytes | group | yarns | mean error | max error | noise floor (L3 seed 2): mean | max |"
    );
    println!("|---|---|---|---|---|---|---|---|---|");
    for reach in [None, Some(1.0), Some(0.5)] {
        let params = BakeParams {
            share_repeat: true,
            repeat_reach_mm: reach,
            ..unshared.clone()
        };
        let (baked, _, _) = timed_bake(paper, &params);
        let errs: Vec<Vec<f64>> = render_all(&geometry, &baked.bake, 512)
            .iter()
            .zip(&reference_images)
            .map(|(b, a)| per_yarn_error(a, b, n))
            .collect();
        // Each sun position has its own classes; the images are 2 views per sun.
        let classes = |t: usize| &baked.bake.times[t].repeat;
        let edge = |y: usize| {
            let yarn = &fabric.yarns[y];
            let count = fabric.count(yarn.set);
            yarn.index.min(count - 1 - yarn.index)
        };
        let groups: [(&str, Membership<'_>); 4] = [
            (
                "baked (own tables)",
                Box::new(|t, y| classes(t).is_representative(y)),
            ),
            (
                "shared (a representative's tables)",
                Box::new(|t, y| !classes(t).is_representative(y)),
            ),
            (
                "edge: first/last 2 of each set",
                Box::new(|_, y| edge(y) < 2),
            ),
            ("interior: the rest", Box::new(|_, y| edge(y) >= 2)),
        ];
        for (name, member) in &groups {
            let members = |image: usize| (0..n).filter(move |&y| member(image / 2, y));
            let count: usize = (0..errs.len()).map(|i| members(i).count()).sum();
            if count == 0 {
                continue;
            }
            let stat = |e: &[Vec<f64>]| {
                let all: Vec<f64> = e
                    .iter()
                    .enumerate()
                    .flat_map(|(i, img)| members(i).map(move |y| img[y]))
                    .collect();
                let mean = all.iter().sum::<f64>() / all.len() as f64;
                (mean, all.iter().copied().fold(0.0, f64::max))
            };
            let (mean, max) = stat(&errs);
            let (noise_mean, noise_max) = stat(&noise_err);
            let reach_text = params
                .repeat_reach_mm
                .map_or_else(|| "default".to_owned(), |r| format!("{r}"));
            println!(
                "| {reach_text} | {} | {} | {name} | {} | {mean:.2e} | {max:.2e} | {noise_mean:.2e} | {noise_max:.2e} |",
                baked.baked_yarns,
                file_bytes(&baked.bake),
                count / errs.len()
            );
        }
    }
}

fn throughput() {
    println!("## throughput: the shipped weaves, 12:00 + 17:00, default parameters");
    let weaves: Vec<PathBuf> = [
        "weaves/paper.toml",
        "weaves/twill-2-2.toml",
        "weaves/satin-5.toml",
        "weaves/basket-2.toml",
        "weaves/explicit-plain.toml",
    ]
    .iter()
    .map(|w| crate_path(w))
    .collect();
    let refs: Vec<&Path> = weaves.iter().map(PathBuf::as_path).collect();
    let jobs = (weaves.len() * 2) as f64;
    println!("| run | wall s | CPU s | fabric × sun positions / min |");
    println!("|---|---|---|---|");
    for share in [false, true] {
        let params = BakeParams {
            share_repeat: share,
            ..BakeParams::default()
        };
        let label = if share { ", shared repeat" } else { "" };
        let (t, cpu) = (Instant::now(), cpu_seconds());
        for w in &refs {
            bake::bake(w, &suns(), &params, Some(&cache()), &|_| {}).unwrap();
        }
        let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu);
        println!(
            "| one by one{label} | {wall:.2} | {cpu:.2} | {:.1} |",
            jobs / wall * 60.0
        );
        let (t, cpu) = (Instant::now(), cpu_seconds());
        bake::bake_weaves(&refs, &suns(), &params, Some(&cache()), &|_| {}).unwrap();
        let (wall, cpu) = (t.elapsed().as_secs_f64(), cpu_seconds() - cpu);
        println!(
            "| one run{label} | {wall:.2} | {cpu:.2} | {:.1} |",
            jobs / wall * 60.0
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let wants = |s: &str| args.is_empty() || args.iter().any(|a| a == s);
    let paper = crate_path("weaves/paper.toml");
    if wants("stages") {
        stages(&paper);
    }
    if wants("repeat") {
        repeat(&paper);
    }
    if wants("throughput") {
        throughput();
    }
}
