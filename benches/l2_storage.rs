//! What L2's stored exit-direction representation costs in accuracy and bytes, for the paper's
//! scene (`weaves/paper.toml`, 21 June, Moscow, 12:00 and 17:00), printed as markdown tables
//! for `docs/bench/bake.md`:
//!
//! 1. every [`ExitBasis`] against F's full 4 × 8 exit bins, per L2 cell (all exit directions,
//!    `cos θ dω`-weighted) and in L2 images at the two views; next to it F's own Monte Carlo
//!    noise, the same full-bin L2 from an F on another seed;
//! 2. the paper's approach — L2 for all 16 × 16 light directions × all exit bins, interpolated
//!    bilinearly to the actual sun — computed on two yarns (one of each material), against
//!    ours, both measured from the full-bin L2 at the actual sun.
//!
//! `cargo bench --bench l2_storage` (about 15 minutes on the shared 2-core machine; most of it
//! the paper's 512 shadow masks and 32-bin gathers).

use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, TAU};
use std::path::Path;
use std::time::Instant;
use weavelight::bake::store::LobeChannels;
use weavelight::bake::{self, DEFAULT_BAKE_PHOTONS, store};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::exit_basis::ExitBasis;
use weavelight::light::radiance::RadianceGrid;
use weavelight::light::shadow::ShadowMask;
use weavelight::light::subsurface::SubsurfaceKernel;
use weavelight::light::sun::{LocalTime, SunParams};
use weavelight::optics::{BssrdfGrid, BssrdfParams};
use weavelight::rays::select::{self, TubeShape};
use weavelight::render::camera::{Camera, View};
use weavelight::render::integrator::surface_point;

const REFERENCE: ExitBasis = ExitBasis::Bins { theta: 4, phi: 8 };
const BASES: [ExitBasis; 7] = [
    ExitBasis::Zernike { order: 0 },
    ExitBasis::Zernike { order: 1 },
    ExitBasis::Zernike { order: 2 },
    ExitBasis::Zernike { order: 3 },
    ExitBasis::Zernike { order: 4 },
    ExitBasis::Bins { theta: 2, phi: 4 },
    REFERENCE,
];
/// Side of the L2 test images, pixels (one ray per pixel).
const IMAGE: usize = 256;
/// The paper's grid of light directions.
const PAPER_THETA: usize = 16;
const PAPER_PHI: usize = 16;

/// F of `params`, cached under `target/` so reruns skip the walk.
fn f_for(params: &BssrdfParams) -> BssrdfGrid {
    let key = serde_json::to_string(params).unwrap();
    let path = format!(
        "target/l2-storage-bssrdf-{:08x}.safetensors",
        crc32fast::hash(key.as_bytes())
    );
    let path = Path::new(&path);
    weavelight::optics::store::load_expecting(path, params).unwrap_or_else(|_| {
        let (f, _) = BssrdfGrid::bake(params, || {}).expect("valid params");
        let _ = weavelight::optics::store::save(path, &f);
        f
    })
}

/// Exit directions for the hemisphere measure: stratified so that each carries the same
/// projected solid angle (sin²θ and φ uniform), `cos θ dω = π / N` each.
fn hemisphere_directions() -> Vec<DVec3> {
    let (nt, np) = (8, 16);
    (0..nt * np)
        .map(|k| {
            let s = ((k / np) as f64 + 0.5) / nt as f64;
            let phi = TAU * ((k % np) as f64 + 0.5) / np as f64;
            let st = s.sqrt();
            DVec3::new(st * phi.cos(), st * phi.sin(), (1.0 - s).sqrt())
        })
        .collect()
}

/// Σ |a − b| and Σ |b| over cells × directions × channels, of grids evaluated at cell centres.
#[derive(Clone, Copy, Default)]
struct L1 {
    diff: f64,
    reference: f64,
}
impl L1 {
    fn add(&mut self, a: [f32; 3], b: [f32; 3]) {
        for c in 0..3 {
            self.diff += f64::from((a[c] - b[c]).abs());
            self.reference += f64::from(b[c].abs());
        }
    }
    fn merge(&mut self, o: L1) {
        self.diff += o.diff;
        self.reference += o.reference;
    }
    fn relative(&self) -> f64 {
        self.diff / self.reference.max(1e-300)
    }
}

fn cell_centre(g: &RadianceGrid, cell: usize) -> (f64, f64) {
    let (iu, iv) = (cell % g.nu(), cell / g.nu());
    (
        (iu as f64 + 0.5) / g.nu() as f64,
        (iv as f64 + 0.5) / g.nv() as f64,
    )
}

/// The error of `a` against `b` at `b`'s cell centres (`a` may have other cells: the noise
/// estimate's F has its own Δv range).
fn hemisphere_error(a: &RadianceGrid, b: &RadianceGrid, dirs: &[DVec3]) -> L1 {
    (0..b.nu() * b.nv())
        .into_par_iter()
        .map(|cell| {
            let (u, t) = cell_centre(b, cell);
            let mut e = L1::default();
            for &d in dirs {
                e.add(a.towards(u, t, d), b.towards(u, t, d));
            }
            e
        })
        .reduce(L1::default, |mut x, y| {
            x.merge(y);
            x
        })
}

/// The world direction at the centre of cell (i, j) of the paper's light grid (z up).
fn paper_direction(i: usize, j: usize) -> DVec3 {
    let theta = (i as f64 + 0.5) / PAPER_THETA as f64 * FRAC_PI_2;
    let phi = (j as f64 + 0.5) / PAPER_PHI as f64 * TAU;
    DVec3::new(
        theta.sin() * phi.cos(),
        theta.sin() * phi.sin(),
        theta.cos(),
    )
}

/// The paper's bilinear stencil at world direction `d`: `((i, j), weight)` of the four
/// surrounding grid directions (θ clamped at the first and last centres, φ periodic).
fn paper_stencil(d: DVec3) -> Vec<((usize, usize), f64)> {
    let theta = d.z.clamp(-1.0, 1.0).acos();
    let phi = d.y.atan2(d.x).rem_euclid(TAU);
    let x = (theta / FRAC_PI_2 * PAPER_THETA as f64 - 0.5).clamp(0.0, (PAPER_THETA - 1) as f64);
    let y = phi / TAU * PAPER_PHI as f64 - 0.5;
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = (x - x0, y - y0);
    let i0 = x0 as usize;
    let i1 = (i0 + 1).min(PAPER_THETA - 1);
    let j0 = (y0 as isize).rem_euclid(PAPER_PHI as isize) as usize;
    let j1 = (j0 + 1) % PAPER_PHI;
    vec![
        ((i0, j0), (1.0 - fx) * (1.0 - fy)),
        ((i1, j0), fx * (1.0 - fy)),
        ((i0, j1), (1.0 - fx) * fy),
        ((i1, j1), fx * fy),
    ]
}

fn main() {
    let weave = Path::new("weaves/paper.toml");
    let fabric = weavelight::weave::load(weave).expect("the paper's weave");
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).expect("geometry");
    let backend_name = bake::default_backend();
    let backend = select::backend(geometry.tubes(), backend_name).expect("backend");
    let shape = select::info(backend_name).map_or(TubeShape::MitredCylinders, |i| i.shape);
    let tau = fabric.materials[0].tau_per_mm;
    let suns = bake::sun_positions(&["12:00", "17:00"].map(|label| {
        let time: LocalTime = label.parse().unwrap();
        SunParams {
            time,
            ..SunParams::default()
        }
    }))
    .expect("suns above the horizon");
    let yarns = geometry.yarns();
    let n_yarns = yarns.len();
    // One F per material (all yarns of the paper's scene share a radius), and one on another
    // seed for the noise.
    let f_of = |material: usize, seed: u64| -> BssrdfGrid {
        let params = BssrdfParams {
            photons_per_direction: DEFAULT_BAKE_PHOTONS,
            seed,
            ..BssrdfParams::for_section(&fabric.materials[material], yarns[0].section()).unwrap()
        };
        f_for(&params)
    };
    let fs: Vec<[BssrdfGrid; 2]> = (0..fabric.materials.len())
        .map(|m| [f_of(m, 1), f_of(m, 2)])
        .collect();
    let dirs = hemisphere_directions();
    let cameras: Vec<(View, Camera)> = [View::Top, View::Oblique]
        .into_iter()
        .map(|v| {
            let (lo, hi) = geometry.bounds();
            (
                v,
                Camera::framing(v, (lo.as_dvec3(), hi.as_dvec3()), false, IMAGE, IMAGE).unwrap(),
            )
        })
        .collect();
    // Camera hits: (pixel, surface point, direction to the viewer), traced once per view.
    let hits: Vec<Vec<_>> = cameras
        .iter()
        .map(|(_, cam)| {
            (0..IMAGE * IMAGE)
                .into_par_iter()
                .filter_map(|p| {
                    let ray = cam.ray(p % IMAGE, p / IMAGE, [0.5, 0.5]);
                    let hit = backend.closest_hit(&ray)?;
                    ((hit.yarn as usize) < n_yarns).then(|| {
                        let sp = surface_point(&geometry, shape, &hit);
                        (sp, -ray.dir().as_dvec3())
                    })
                })
                .collect()
        })
        .collect();

    // ---- 1. every basis against the full exit bins, whole scene -------------------------
    let t0 = Instant::now();
    // [sun][basis + noise][yarn] grids.
    let mut grids: Vec<Vec<Vec<RadianceGrid>>> =
        vec![vec![Vec::with_capacity(n_yarns); BASES.len() + 1]; suns.len()];
    let mut masks: Vec<Vec<ShadowMask>> = vec![Vec::new(); suns.len()];
    for (yi, y) in yarns.iter().enumerate() {
        let [f1, f2] = &fs[y.material()];
        let kernels: Vec<SubsurfaceKernel> = BASES
            .iter()
            .map(|&b| SubsurfaceKernel::with_basis(f1, y.length(), b).unwrap())
            .chain(std::iter::once(
                SubsurfaceKernel::with_basis(f2, y.length(), REFERENCE).unwrap(),
            ))
            .collect();
        for (si, s) in suns.iter().enumerate() {
            let to_sun = s.sun.direction();
            let mask = ShadowMask::compute(&geometry, backend.as_ref(), yi, to_sun, tau).unwrap();
            let power = kernels[0].sun_power(y, &mask, to_sun, s.sun.rgb);
            for (k, kernel) in kernels.iter().enumerate() {
                // F on another seed has its own Δv range, so its own L2 cells.
                let power = if kernel.shape() == kernels[0].shape() {
                    power.clone()
                } else {
                    kernel.sun_power(y, &mask, to_sun, s.sun.rgb)
                };
                grids[si][k].push(kernel.gather(&power));
            }
            masks[si].push(mask);
        }
    }
    let reference = BASES.len() - 1;
    let noise = BASES.len();
    let cells: usize = grids[0][0].iter().map(|g| g.nu() * g.nv()).sum();
    eprintln!("scene L2 grids in {:.1} s", t0.elapsed().as_secs_f64());

    println!("### Every exit representation against F's full 4 × 8 exit bins (whole scene)\n");
    println!(
        "{cells} L2 cells per sun position. Hemisphere: relative L1 error over all cells × \
         128 exit directions (equal projected solid angle) × RGB. Images: relative L1 error \
         of the L2 layer, {IMAGE} × {IMAGE}, one ray per pixel, top and oblique views.\n"
    );
    println!(
        "| L2 exit representation | coefficients per cell | L2 bytes, 2 suns | \
         hemisphere 12:00 | hemisphere 17:00 | image top 12:00 | image oblique 12:00 | \
         image top 17:00 | image oblique 17:00 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    // Rows: (name, coefficients, bytes per cell and sun, index into grids[sun]). The
    // directional Zernike bases also as the bake file stores them (f16 c₀, i8 lobe ratios).
    let mut rows: Vec<(String, usize, usize, usize)> = BASES
        .iter()
        .enumerate()
        .map(|(k, b)| (format!("{}, f16", b.name()), b.len(), b.len() * 6, k))
        .collect();
    let mut stored_at: Vec<(ExitBasis, LobeChannels, usize)> = Vec::new();
    for (k, b) in BASES.iter().enumerate() {
        if b.ratio_bounds().is_none() || b.len() == 1 {
            continue;
        }
        for channels in [LobeChannels::PerChannel, LobeChannels::Shared] {
            for per_sun in grids.iter_mut() {
                let stored: Vec<RadianceGrid> = per_sun[k]
                    .iter()
                    .map(|g| {
                        let (mean, lobes) = store::split_l2(g, channels);
                        let c = store::join_l2(*b, &mean, lobes.as_deref(), channels);
                        RadianceGrid::with_basis(g.nu(), g.nv(), *b, c).unwrap()
                    })
                    .collect();
                per_sun.push(stored);
            }
            let index = grids[0].len() - 1;
            stored_at.push((*b, channels, index));
            let (what, lobe_bytes) = match channels {
                LobeChannels::PerChannel => ("per channel", 3),
                LobeChannels::Shared => ("shared by RGB", 1),
            };
            rows.push((
                format!("{}, as stored: f16 c₀ + i8 lobes {what}", b.name()),
                b.len(),
                6 + lobe_bytes * (b.len() - 1),
                index,
            ));
        }
    }
    rows.push((
        "F's Monte Carlo noise: bins4x8 from F on another seed".to_owned(),
        REFERENCE.len(),
        REFERENCE.len() * 6,
        noise,
    ));
    for (name, len, bytes, k) in rows {
        let mut cols = Vec::new();
        for per_sun in &grids {
            let mut e = L1::default();
            for (g, r) in per_sun[k].iter().zip(&per_sun[reference]) {
                e.merge(hemisphere_error(g, r, &dirs));
            }
            cols.push(format!("{:.4}", e.relative()));
        }
        for per_sun in &grids {
            for hv in &hits {
                let mut e = L1::default();
                for (p, to_viewer) in hv {
                    let y = p.yarn as usize;
                    let t = p.v / yarns[y].length();
                    let local = p.frame.to_local(*to_viewer);
                    e.add(
                        per_sun[k][y].towards(p.u, t, local),
                        per_sun[reference][y].towards(p.u, t, local),
                    );
                }
                cols.push(format!("{:.4}", e.relative()));
            }
        }
        println!(
            "| {name} | {len} | {} | {} |",
            cells * bytes * suns.len(),
            cols.join(" | ")
        );
    }

    // ---- 2. the paper's all-direction tables on two yarns ------------------------------
    let subset: Vec<usize> = (0..fabric.materials.len())
        .filter_map(|m| yarns.iter().position(|y| y.material() == m))
        .collect();
    let t1 = Instant::now();
    // For each subset yarn: the full-bin L2 for each of the paper's light directions that
    // the suns' stencils use (all 256 are computed, as the paper would; only those are kept).
    let stencils: Vec<Vec<((usize, usize), f64)>> = suns
        .iter()
        .map(|s| paper_stencil(s.sun.direction()))
        .collect();
    let mut paper_l2: Vec<Vec<RadianceGrid>> = Vec::new(); // [subset yarn][sun] interpolated
    let mut directions_done = 0usize;
    for &yi in &subset {
        let y = &yarns[yi];
        let kernel =
            SubsurfaceKernel::with_basis(&fs[y.material()][0], y.length(), REFERENCE).unwrap();
        let table: Vec<((usize, usize), RadianceGrid)> = (0..PAPER_THETA * PAPER_PHI)
            .map(|ij| {
                let (i, j) = (ij / PAPER_PHI, ij % PAPER_PHI);
                let d = paper_direction(i, j);
                let mask = ShadowMask::compute(&geometry, backend.as_ref(), yi, d, tau).unwrap();
                // Unit irradiance: the tables hold L2 per W/m² of sun, scaled at render time.
                let power = kernel.sun_power(y, &mask, d, [1.0; 3]);
                ((i, j), kernel.gather(&power))
            })
            .collect();
        directions_done += table.len();
        let per_sun = suns
            .iter()
            .zip(&stencils)
            .map(|(s, stencil)| {
                let g0 = &table[0].1;
                let nk = REFERENCE.len();
                let mut c = vec![[0.0f32; 3]; g0.nu() * g0.nv() * nk];
                for &((i, j), w) in stencil {
                    let g = &table[i * PAPER_PHI + j].1;
                    for (a, b) in c.iter_mut().zip(g.coefficients()) {
                        for ch in 0..3 {
                            a[ch] += (w * s.sun.rgb[ch]) as f32 * b[ch];
                        }
                    }
                }
                RadianceGrid::with_basis(g0.nu(), g0.nv(), REFERENCE, c).unwrap()
            })
            .collect();
        paper_l2.push(per_sun);
    }
    let paper_seconds = t1.elapsed().as_secs_f64();
    let subset_cells: usize = subset
        .iter()
        .map(|&y| grids[0][0][y].nu() * grids[0][0][y].nv())
        .sum();
    println!(
        "\n### The paper's all-direction tables against ours (yarns {subset:?}, {subset_cells} \
         cells)\n"
    );
    println!(
        "Both against the full-bin L2 at the actual sun. The paper's tables: {} light \
         directions × 32 exit bins per cell, computed ({directions_done} shadow masks and \
         gathers in {paper_seconds:.1} s here), interpolated bilinearly in (θ, φ) to the sun. \
         View: the radiance towards the camera's eye at each cell centre facing it, top and \
         oblique.\n",
        PAPER_THETA * PAPER_PHI
    );
    println!(
        "| stored | bytes per cell | bytes, whole scene (f16) | hemisphere 12:00 | \
         hemisphere 17:00 | view top 12:00 | view oblique 12:00 | view top 17:00 | \
         view oblique 17:00 |"
    );
    println!("|---|---:|---:|---:|---:|---:|---:|---:|---:|");
    let view_error = |si: usize, ours: &dyn Fn(usize) -> RadianceGrid, cam: &Camera| -> L1 {
        let mut e = L1::default();
        for (n, &yi) in subset.iter().enumerate() {
            let y = &yarns[yi];
            let (a, b) = (ours(n), &grids[si][reference][yi]);
            for cell in 0..a.nu() * a.nv() {
                let (u, t) = cell_centre(&a, cell);
                let frame = y.surface().frame(u, t * y.length());
                let p = y.surface().point(u, t * y.length());
                let local = frame.to_local((cam.eye() - p).normalize());
                if local.z > 0.0 {
                    e.add(a.towards(u, t, local), b.towards(u, t, local));
                }
            }
        }
        e
    };
    let ours_name = weavelight::light::subsurface::DEFAULT_EXIT_BASIS;

    let (grids, subset) = (&grids, &subset);
    type Stored<'a> = Box<dyn Fn(usize, usize) -> RadianceGrid + 'a>;
    let mut candidates: Vec<(String, usize, Stored<'_>)> = vec![(
        format!(
            "paper: {} light dirs × bins4x8, bilinear in light direction",
            PAPER_THETA * PAPER_PHI
        ),
        PAPER_THETA * PAPER_PHI * 32 * 3 * 2,
        Box::new(|si: usize, n: usize| paper_l2[n][si].clone()),
    )];
    for &(basis, channels, k) in &stored_at {
        let (what, lobe_bytes) = match channels {
            LobeChannels::PerChannel => ("per channel", 3),
            LobeChannels::Shared => ("shared by RGB", 1),
        };
        let default = if basis == ours_name && channels == store::LOBE_CHANNELS {
            " (the bake's default)"
        } else {
            ""
        };
        candidates.push((
            format!(
                "ours: scene's suns only, {} as stored, lobes {what}{default}",
                basis.name()
            ),
            6 + lobe_bytes * (basis.len() - 1),
            Box::new(move |si: usize, n: usize| grids[si][k][subset[n]].clone()),
        ));
    }
    candidates.push((
        "ours: scene's suns only, zernike0 (Lambertian, before)".to_owned(),
        3 * 2,
        Box::new(move |si: usize, n: usize| grids[si][0][subset[n]].clone()),
    ));
    for (name, bytes_per_cell_per_sun, get) in &candidates {
        let mut cols = Vec::new();
        for (si, per_sun) in grids.iter().enumerate() {
            let mut e = L1::default();
            for (n, &yi) in subset.iter().enumerate() {
                e.merge(hemisphere_error(
                    &get(si, n),
                    &per_sun[reference][yi],
                    &dirs,
                ));
            }
            cols.push(format!("{:.4}", e.relative()));
        }
        for si in 0..suns.len() {
            for (_, cam) in &cameras {
                cols.push(format!(
                    "{:.4}",
                    view_error(si, &|n| get(si, n), cam).relative()
                ));
            }
        }
        // The paper's tables serve every sun; ours hold one set per sun position.
        let (per_cell, scene) = if name.starts_with("paper") {
            (*bytes_per_cell_per_sun, cells * bytes_per_cell_per_sun)
        } else {
            (
                bytes_per_cell_per_sun * suns.len(),
                cells * bytes_per_cell_per_sun * suns.len(),
            )
        };
        println!("| {name} | {per_cell} | {scene} | {} |", cols.join(" | "));
    }
}
