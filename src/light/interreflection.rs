//! L3, light between yarns (METHOD.md, "L3 (our reconstruction)"): in one bounce every cell of a
//! yarn's L2 grid gathers the radiance the yarns it sees send towards it (its own too, where a
//! bend lets one part of a yarn see another: a crimp's trough sees its crests) — under the sun
//! their whole Phong lobe and their L2 in that direction (its exit lobes), under the sky their
//! diffuse reflection, their glossy lobe's reflection of the sky and L2 — by cosine-weighted hemisphere sampling through the ray backend,
//! and responds with its surface's `K_d/π` and — because the yarns are translucent and their
//! `K_d` small — with the BSSRDF under diffuse incidence, gathered like L2. The glossy lobe
//! matters: a yarn's flank mirrors the sun onto its neighbours (`docs/bench/bias.md`).
//! A gather ray that meets a yarn also sees what lies behind it through it, by the transmittance
//! `exp(−τ L)` of its chord, as camera rays do (`rays::behind`): the yarns are translucent, and
//! near a yarn's silhouette, where the chords are short, most of the light behind gets through.
//! [`bounces_of`] repeats the gather on what the last bounce left
//! ([`InterreflectionParams::bounces`], three by default) and sums the bounces.
//!
//! Each cell draws its directions from its own random stream (seed, bounce, yarn, cell), so the
//! result does not depend on the thread count. The directions are stratified: the unit square that
//! cosine-weighted sampling maps onto the hemisphere is cut into `rays_per_cell` equal strata
//! (azimuth × `sin²θ`), one jittered ray in each. The estimate keeps its expectation and loses
//! much of its variance, since what a cell sees (sky, its own yarn, a neighbour) changes in
//! large patches over the hemisphere (`docs/bench/bake.md` measures how much).

use super::kept::{Kept, KeptOrTraced};
use super::radiance::{Phong, RadianceGrid, sky_reflection};
use super::shadow::ShadowMask;
use super::sky::Sky;
use super::sky_exposure::SkyExposure;
use super::subsurface::SubsurfaceKernel;
use crate::geometry::FabricGeometry;
use crate::geometry::tube::segment_of_triangle;
use crate::optics::walker::stream_rng;
use crate::rays::behind::SurfacesBehind;
use crate::rays::select::{self, TubeShape};
use crate::rays::{Ray, RayBackend};
use glam::DVec3;
use rand::Rng;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// How L3 is estimated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InterreflectionParams {
    /// Hemisphere rays per L2-grid cell, one per stratum.
    pub rays_per_cell: u32,
    /// Seed of the hemisphere rays' random streams.
    pub seed: u64,
    /// Bounces between yarns, at least 1 (bakes made before the field existed had 1).
    #[serde(default = "bounces_before_the_field")]
    pub bounces: u32,
}

/// What a bake that does not say how many bounces its L3 has was made with.
fn bounces_before_the_field() -> u32 {
    1
}

/// L3's bounces between yarns by default: with three, the bake's L3 leaves out what the
/// reference's paths carry after their third air hop, −0.06 % or less of the image mean
/// (`docs/bench/reference.md`); each bounce costs one gather of the first's cost.
pub const DEFAULT_BOUNCES: u32 = 3;

impl Default for InterreflectionParams {
    /// 12 stratified rays per cell (4 azimuth × 3 polar strata): the cells are about F's bin
    /// size, and L3 is a smooth, small term. On the paper's scene at 1024² (`docs/bench/bias.md`)
    /// 12 rays leave L3 noise of 0.013–0.022 per pixel against 0.012–0.021 at 20, and the same
    /// error against the truth, in 60 % of L3's time.
    fn default() -> Self {
        Self {
            rays_per_cell: 12,
            seed: 1,
            bounces: DEFAULT_BOUNCES,
        }
    }
}

/// What L3 needs to know of one yarn: its sunlight and its surface.
pub struct LitYarn<'a> {
    /// The yarn's surface reflection.
    pub phong: Phong,
    /// Its sunlight visibility `S` on its grid.
    pub shadow: &'a ShadowMask,
    /// Its subsurface kernel, turning incident light into L2-like exit.
    pub kernel: &'a SubsurfaceKernel,
    /// Its L2, the light L3's rays find when they hit it (the sky's L2 included).
    pub l2: &'a RadianceGrid,
    /// The sky it sees, when there is a sky: its diffuse and glossy reflection of the sky are
    /// passed on too.
    pub sky: Option<SkySeen<'a>>,
    /// Its medium's extinction τ, 1/mm: a gather ray that meets the yarn also sees what lies
    /// behind it, by the transmittance `exp(−τ L)` of its chord.
    pub tau_per_mm: f64,
}

/// The sky a yarn sees and the sky's radiance: what its surface reflects of the sky towards a
/// gathering point ([`sky_reflection`]), its glossy lobe mirroring the sky as L1 does for the
/// eye. A green yarn's red and blue are mostly that glossy light (`K_s` white, `K_d` small):
/// without it, L3 of two yarns side by side under the sky was 0.69 and 0.53 of the truth's in
/// red and blue (`docs/bench/bias.md`).
#[derive(Clone, Copy)]
pub struct SkySeen<'a> {
    /// What each of its cells receives of the sky, and its openness.
    pub exposure: &'a SkyExposure,
    /// The sky's radiance by direction.
    pub sky: &'a Sky,
}

/// L3 of every yarn on its L2 grid, in geometry order.
pub fn one_bounce(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    to_sun: DVec3,
    irradiance: [f64; 3],
    params: &InterreflectionParams,
) -> Vec<RadianceGrid> {
    let all: Vec<usize> = (0..yarns.len()).collect();
    one_bounce_of(geometry, backend, yarns, &all, to_sun, irradiance, params)
}

/// L3 of the yarns `targets` (indices into the geometry) on their L2 grids, in that order;
/// `yarns` describes every yarn, since any may send light to a target. A target's result is
/// the same whichever other targets are asked for.
pub fn one_bounce_of(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    targets: &[usize],
    to_sun: DVec3,
    irradiance: [f64; 3],
    params: &InterreflectionParams,
) -> Vec<RadianceGrid> {
    let paths = GatherPaths::unkept();
    let sun = (to_sun, irradiance);
    first_bounce(geometry, backend, yarns, targets, sun, params, &paths)
}

/// [`one_bounce_of`], its rays' paths read from `paths` where they are kept there.
fn first_bounce(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    targets: &[usize],
    (to_sun, irradiance): (DVec3, [f64; 3]),
    params: &InterreflectionParams,
    paths: &GatherPaths,
) -> Vec<RadianceGrid> {
    // What the yarn sends towards the gathering point: its whole Phong lobe under the sun and
    // its L2 in that direction (its exit lobes), as the camera would see them from there.
    let sunlit = |h: usize, u: f64, v: f64, to_gatherer: DVec3| -> [f64; 3] {
        let y = &yarns[h];
        let g = &geometry.yarns()[h];
        let length = g.length();
        let frame = g.surface().frame(u, v);
        let s = f64::from(y.shadow.at(u, v, length));
        let d = y.phong.reflect(frame.z, to_sun, to_gatherer);
        let l2 = y.l2.towards(u, v / length, frame.to_local(to_gatherer));
        let sky = y.sky.map_or([0.0; 3], |seen| {
            let at = seen.exposure.at(u, v / length);
            sky_reflection(&y.phong, at, seen.sky, frame.z, to_gatherer)
        });
        std::array::from_fn(|c| irradiance[c] * s * d[c] + sky[c] + f64::from(l2[c]))
    };
    gather(geometry, backend, yarns, targets, params, 1, paths, &sunlit)
}

/// What the gather rays of each yarn's cells meet, kept from one sun position of a bake to the
/// next. Where a cell's rays go and which surfaces they see (with the transmittance in front
/// of each) does not depend on the sun: each cell draws its directions from its own stream.
/// Only the radiance found there does. So a bake of many suns traces each yarn's gather once
/// per bounce and shades it under every sun, and the result is bit for bit that of tracing it
/// again (`a_kept_gather_is_the_gather_traced_again`). A day's bake spends most of its L3 time
/// in these rays (`docs/bench/bake.md`).
pub struct GatherPaths {
    yarns: usize,
    /// Bounce `b` (from 1) of yarn `y` at `(b − 1) · yarns + y`; room counted in surfaces.
    kept: Kept<YarnPaths>,
}

/// The most surfaces [`GatherPaths`] keeps by default: 2²⁴ (56 B each, 0.9 GB). The paper's
/// 40 yarns hold 1.5 M over three bounces (86 MB); a fabric whose paths would not fit traces
/// the rest under every sun, as a bake of one sun does.
pub const DEFAULT_KEPT_SURFACES: usize = 1 << 24;

/// One yarn's gather in one bounce: cell `c`'s surfaces are `seen[start[c]..start[c + 1]]`, in
/// the order its rays met them.
struct YarnPaths {
    start: Vec<u32>,
    seen: Vec<SeenSurface>,
}

/// A surface a gather ray met from the air: the yarn and the point `(u, v mm)` it met, the
/// transmittance of the yarns in front of it, and the direction back along the ray.
struct SeenSurface {
    yarn: u32,
    u: f64,
    v: f64,
    transmittance: f64,
    to_gatherer: DVec3,
}

impl GatherPaths {
    /// Room for the paths of `yarns` yarns over `bounces` bounces, at most `surfaces`
    /// surfaces in all.
    pub fn new(yarns: usize, bounces: u32, surfaces: usize) -> Self {
        Self {
            yarns,
            kept: Kept::new(yarns * bounces.max(1) as usize, surfaces),
        }
    }

    /// Keeps nothing: every gather is traced (a bake of one sun).
    pub fn unkept() -> Self {
        Self::new(0, 0, 0)
    }

    /// The surfaces kept so far.
    pub fn kept_surfaces(&self) -> usize {
        self.kept.values().map(|p| p.seen.len()).sum()
    }

    /// Yarn `yarn`'s paths in bounce `bounce`: the kept ones, else `trace`'s, kept where
    /// there is room.
    fn get_or_trace(
        &self,
        bounce: u32,
        yarn: usize,
        trace: impl FnOnce() -> YarnPaths,
    ) -> KeptOrTraced<'_, YarnPaths> {
        // A yarn past the paths' yarns gets a slot past the end, which keeps nothing.
        let slot = match yarn < self.yarns {
            true => (bounce as usize - 1) * self.yarns + yarn,
            false => usize::MAX,
        };
        self.kept
            .get_or_trace(slot, |_| true, |p| p.seen.len(), trace)
    }
}

/// L3 with `params.bounces` bounces between yarns, for the yarns `targets` (indices into the
/// geometry), in that order, the rays' paths read from `paths` where they are kept there (and
/// kept there where it has room): the first bounce is [`one_bounce_of`]; bounce `k + 1` gathers,
/// the same way, the light bounce `k` left on every yarn (its grid read as Lambertian
/// radiance), and L3 is their sum. Bounce `k + 1` needs bounce `k` on every yarn that any
/// target sees, so the intermediate bounces are computed for every table: `table_of[y]` is
/// yarn `y`'s position among `tables` (yarns sharing a repeat's tables share the bounce too,
/// and `tables[table_of[t]] == t` for each of `tables`), and `targets` must be some of
/// `tables`.
///
/// Each bounce passes on a fabric's albedo-weighted share of the last (for the paper's scene a
/// fifth to a third), so the sum converges geometrically; the reference at full transport
/// needs four air hops to come within 0.1 % (`docs/bench/reference.md`).
#[allow(clippy::too_many_arguments)]
pub fn bounces_of(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    tables: &[usize],
    table_of: &[usize],
    targets: &[usize],
    to_sun: DVec3,
    irradiance: [f64; 3],
    params: &InterreflectionParams,
    paths: &GatherPaths,
) -> Vec<RadianceGrid> {
    let bounces = params.bounces.max(1);
    let sun = (to_sun, irradiance);
    if bounces == 1 {
        return first_bounce(geometry, backend, yarns, targets, sun, params, paths);
    }
    let mut last = first_bounce(geometry, backend, yarns, tables, sun, params, paths);
    // L3's grids are Lambertian: their values are all they hold. A target `y` is a table's
    // yarn, so its grid in a bounce over `tables` is `table_of[y]`.
    let mut total: Vec<Vec<[f32; 3]>> = targets
        .iter()
        .map(|&y| last[table_of[y]].values().to_vec())
        .collect();
    for bounce in 2..=bounces {
        let final_bounce = bounce == bounces;
        let previous = &last;
        // A bounce's grid is Lambertian: the same radiance in every direction.
        let from_last = |h: usize, u: f64, v: f64, _: DVec3| -> [f64; 3] {
            let length = geometry.yarns()[h].length();
            previous[table_of[h]].at(u, v / length).map(f64::from)
        };
        let asked = if final_bounce { targets } else { tables };
        let next = gather(
            geometry, backend, yarns, asked, params, bounce, paths, &from_last,
        );
        for (i, (sum, &y)) in total.iter_mut().zip(targets).enumerate() {
            let grid = &next[if final_bounce { i } else { table_of[y] }];
            for (s, v) in sum.iter_mut().zip(grid.values()) {
                (0..3).for_each(|c| s[c] += v[c]);
            }
        }
        last = next;
    }
    // After the last bounce `last` holds the targets' grids, in their order.
    total
        .into_iter()
        .zip(&last)
        .map(|(rgb, shape)| RadianceGrid::new(shape.nu(), shape.nv(), rgb).expect("same shape"))
        .collect()
}

/// One bounce: every cell of each of `targets` gathers the radiance `outgoing(yarn, u, v, ω)`
/// (mm along the yarn for `v`; `ω` the unit direction back along the ray, in the world) of the
/// yarns its hemisphere rays hit (its own included), and responds by its
/// surface's `K_d/π` and its subsurface kernel. Bounce `bounce` draws its rays from streams of
/// its own (the first bounce's are those of a one-bounce bake). What the rays meet comes from
/// `paths` where it is kept there; the sum over them is the same either way.
#[allow(clippy::too_many_arguments)]
fn gather(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    targets: &[usize],
    params: &InterreflectionParams,
    bounce: u32,
    paths: &GatherPaths,
    outgoing: &(dyn Fn(usize, f64, f64, DVec3) -> [f64; 3] + Sync),
) -> Vec<RadianceGrid> {
    let rays_per_cell = rays_for_bounce(params.rays_per_cell, bounce);
    targets
        .iter()
        .map(|&yi| {
            let (g, y) = (&geometry.yarns()[yi], &yarns[yi]);
            let (nu, nv) = y.kernel.shape();
            let seen = paths.get_or_trace(bounce, yi, || {
                trace_gather(geometry, backend, yarns, yi, (nu, nv), params, bounce)
            });
            // Irradiance arriving at each cell from the yarns, W/m², in the order the rays
            // met the surfaces (so the sum is the same whether the paths were kept or not).
            let arriving: Vec<[f64; 3]> = (0..nu * nv)
                .into_par_iter()
                .map(|cell| {
                    let (a, b) = (seen.start[cell] as usize, seen.start[cell + 1] as usize);
                    let mut sum = [0.0f64; 3];
                    for s in &seen.seen[a..b] {
                        let l = outgoing(s.yarn as usize, s.u, s.v, s.to_gatherer);
                        (0..3).for_each(|c| sum[c] += s.transmittance * l[c]);
                    }
                    // Cosine-weighted sampling: E = π/N Σ L.
                    sum.map(|s| PI * s / f64::from(rays_per_cell.max(1)))
                })
                .collect();
            let subsurface = y.kernel.diffuse_exitance(g, &arriving);
            let rgb = arriving
                .iter()
                .zip(subsurface.values())
                .map(|(e, sss)| {
                    std::array::from_fn(|c| (y.phong.kd[c] / PI * e[c]) as f32 + sss[c])
                })
                .collect();
            RadianceGrid::new(nu, nv, rgb).expect("one value per cell")
        })
        .collect()
}

/// What the hemisphere rays of bounce `bounce` from each of yarn `yi`'s `nu × nv` cells meet:
/// the first yarn each ray enters (not `yi`) and what lies behind it, seen through it by
/// `exp(−τ L)` of the chord, as the camera sees it (`rays::behind`).
fn trace_gather(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarns: &[LitYarn<'_>],
    yi: usize,
    (nu, nv): (usize, usize),
    params: &InterreflectionParams,
    bounce: u32,
) -> YarnPaths {
    let sides = match select::info(backend.name()).map(|i| i.shape) {
        Ok(TubeShape::Polygon(n)) => Some(n),
        _ => None,
    };
    let surface_of = |hit: &crate::rays::Hit, transmittance: f64, to_gatherer: DVec3| {
        let h = hit.yarn as usize;
        let tube = &geometry.tubes()[h];
        let hint = match sides {
            Some(n) => segment_of_triangle(hit.primitive as usize, n, tube.axis.len() - 1),
            None => hit.primitive as usize,
        };
        let uv = geometry.uv_of(h, hit.point, Some(hint));
        SeenSurface {
            yarn: hit.yarn,
            u: uv.u,
            v: uv.v,
            transmittance,
            to_gatherer,
        }
    };
    // Bounce 1 keeps the streams a one-bounce bake always had; later ones are offset in the
    // stream's high bits, which yarn and cell indices never reach.
    let stream_base = u64::from(bounce - 1) << 56;
    let rays_per_cell = rays_for_bounce(params.rays_per_cell, bounce);
    let (strata_phi, strata_r) = strata(rays_per_cell);
    let g = &geometry.yarns()[yi];
    let dv = g.length() / nv as f64;
    let cells: Vec<Vec<SeenSurface>> = (0..nu * nv)
        .into_par_iter()
        .map(|cell| {
            let (iu, iv) = (cell % nu, cell / nu);
            let (u, v) = ((iu as f64 + 0.5) / nu as f64, (iv as f64 + 0.5) * dv);
            let frame = g.surface().frame(u, v);
            let origin = g.surface().point(u, v) + 1e-4 * frame.z;
            let stream = stream_base | ((yi as u64) << 32) | cell as u64;
            let mut rng = stream_rng(params.seed, stream);
            let mut seen = Vec::new();
            for k in 0..rays_per_cell {
                let local = stratified_cosine(k, (strata_phi, strata_r), &mut rng);
                let dir = frame.to_world(local);
                let Ok(ray) = Ray::infinite(origin.as_vec3(), dir.as_vec3()) else {
                    continue;
                };
                match backend.closest_hit(&ray) {
                    // The yarn met — its own, too, where a bend lets a cell see another part
                    // of it — and what lies behind it shows through it unscattered.
                    Some(hit) if hit.is_entry(&ray) => {
                        let behind = SurfacesBehind::new(
                            backend,
                            yarns.len(),
                            hit,
                            ray.dir(),
                            true,
                            yarns[hit.yarn as usize].tau_per_mm,
                        );
                        seen.extend(
                            std::iter::once((hit, 1.0))
                                .chain(behind)
                                .map(|(h, t)| surface_of(&h, t, -dir)),
                        );
                    }
                    _ => {}
                }
            }
            seen
        })
        .collect();
    let mut start = Vec::with_capacity(cells.len() + 1);
    start.push(0u32);
    let mut seen = Vec::with_capacity(cells.iter().map(Vec::len).sum());
    for cell in cells {
        seen.extend(cell);
        start.push(u32::try_from(seen.len()).expect("a yarn's gather meets < 2³² surfaces"));
    }
    YarnPaths { start, seen }
}

/// Hemisphere rays per cell of bounce `bounce` when the first has `rays`: a quarter of them
/// (at least 4) after the first. A later bounce carries a fifth to a third of the light of the
/// one before, over the same smooth fields, so its noise adds little to the image's; on the
/// paper's scene three bounces at a quarter of the rays change the image by the same as at
/// all of them, for a third of the cost (`docs/bench/bake.md`).
fn rays_for_bounce(rays: u32, bounce: u32) -> u32 {
    if bounce <= 1 {
        rays
    } else {
        (rays / 4).max(4).min(rays)
    }
}

/// Ray `k` of a stratified cosine-weighted set over the hemisphere around local `z`: the unit
/// square that cosine-weighted sampling maps onto the hemisphere is cut into `strata`
/// (azimuth × `sin²θ`) cells, and ray `k` is jittered in cell `k`.
pub(crate) fn stratified_cosine(k: u32, strata: (u32, u32), rng: &mut impl Rng) -> DVec3 {
    let (strata_phi, strata_r) = strata;
    let (a, b) = (k % strata_phi, k / strata_phi);
    let r1 = (f64::from(a) + rng.random::<f64>()) / f64::from(strata_phi);
    let r2 = (f64::from(b) + rng.random::<f64>()) / f64::from(strata_r);
    let (sin_t, cos_t) = (r2.sqrt(), (1.0 - r2).sqrt());
    let (sp, cp) = (TAU * r1).sin_cos();
    DVec3::new(sin_t * cp, sin_t * sp, cos_t)
}

/// Strata of `n` rays: `(azimuth, sin²θ)` counts whose product is `n`, as square as `n`'s
/// divisors allow, with more azimuth strata (the wider range).
pub(crate) fn strata(n: u32) -> (u32, u32) {
    let radial = (1..=n.max(1))
        .take_while(|d| d * d <= n)
        .filter(|d| n % d == 0)
        .last()
        .unwrap_or(1);
    (n.max(1) / radial, radial)
}

#[cfg(test)]
mod tests {
    use super::strata;

    #[test]
    fn strata_tile_the_rays() {
        assert_eq!(strata(32), (8, 4));
        assert_eq!(strata(16), (4, 4));
        assert_eq!(strata(7), (7, 1));
        assert_eq!(strata(1), (1, 1));
        for n in 1..100 {
            let (a, b) = strata(n);
            assert_eq!(a * b, n);
            assert!(a >= b);
        }
    }
}
