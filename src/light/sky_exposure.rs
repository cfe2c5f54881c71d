//! How much of the sky each cell of a yarn sees: the sky's irradiance `E_sky(u, v)` arriving
//! through and around the other yarns, on the yarn's L2 grid — what L1, L2 and L3 under the
//! sky are made of (`docs/METHOD.md`, "Sky light").
//!
//! `E_sky = ∫ L_sky(ω) exp(−τ L(ω)) cos θ dω` over the cell's outward hemisphere, `L(ω)` the path
//! length through the *other* yarns of the ray towards `ω` (the sun's shadow rule, so the sky is
//! seen through yarns exactly as the sun is), estimated by stratified cosine-weighted rays as L3's
//! gather draws them. With the sky's radiance held in each direction the rays see it in, a yarn
//! under a bright circumsolar sky gets more light on its sunward side, not an average.
//!
//! Beside `E_sky` each cell keeps its **openness**: the luminance of `E_sky` over that of the
//! same rays with nothing in the way. The glossy lobe of L1 under the sky is evaluated at
//! render time from the sky's radiance in the mirror direction, dimmed by the openness
//! ([`super::radiance::BakedLighting`]).
//!
//! Each cell draws its rays from its own random stream (seed, yarn, cell) in a range of
//! streams no L3 bounce uses, so the tables do not depend on the thread count or on what else
//! the bake computes.

use super::interreflection::{strata, stratified_cosine};
use super::kept::{Kept, KeptOrTraced};
use super::shadow::{average_rows, bilinear};
use super::sky::Sky;
use super::sun::spectrum::luminance;
use crate::geometry::FabricGeometry;
use crate::optics::walker::stream_rng;
use crate::rays::{Ray, RayBackend};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::PI;

/// Stratified rays per cell by default: 16. `weavelight chart`'s `sky-rays` sweep finds 4 to
/// 64 rays within 0.0012 of each other on the paper's scene at 160 × 120 (0.1544 at 4, 0.1536
/// at 8, 0.1535 at 16, 0.1532 at 32), at about 0.3 s a sun per 4 rays; 16 is twice the first
/// point within 0.001 of the rest, because a 1024² frame resolves the cells that image
/// averages (`docs/bench/chart.md`, "Under the sun and the sky").
pub const DEFAULT_SKY_RAYS: u32 = 16;

/// The high bit of the random streams of the sky's rays: L3's bounces use bits 56–62 (its
/// bounce count is at most 64), yarns bits 32–55 and cells the low 32.
const SKY_STREAMS: u64 = 1 << 63;

/// One cell's `E_sky` split by the direction it arrives from: `(incident bin, W/m²)` pairs
/// ([`SkyExposure::compute`]).
pub type SkyArrival = Vec<(u16, [f64; 3])>;

/// What the sky's rays are drawn and weighted by.
#[derive(Clone, Copy)]
pub struct SkyRays<'a> {
    /// The sky they look at.
    pub sky: &'a Sky,
    /// Extinction of the yarns they cross, per mm.
    pub tau_per_mm: f64,
    /// Stratified rays per cell (at least one is traced).
    pub rays_per_cell: u32,
    /// The seed of their random streams.
    pub seed: u64,
}

/// The sky a yarn's cells see.
#[derive(Clone, Debug, PartialEq)]
pub struct SkyExposure {
    nu: usize,
    nv: usize,
    /// `E_sky` per cell, linear sRGB on the sun's scale, W/m².
    irradiance: Vec<[f32; 3]>,
    /// Luminance of `E_sky` over that of the unoccluded sky in the same rays, in [0, 1].
    openness: Vec<f32>,
}

/// Why stored sky tables could not be used.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error(
    "sky exposure of {nu} × {nv} cells given {irradiance} irradiances and {openness} opennesses"
)]
pub struct SkyExposureSizeError {
    nu: usize,
    nv: usize,
    irradiance: usize,
    openness: usize,
}

impl SkyExposure {
    /// Traces `rays.rays_per_cell` stratified rays from the centre of every cell of yarn
    /// `yarn`'s `nu × nv` grid (`u` around, `v` spread evenly along the yarn), skipping the
    /// yarn itself; returns the tables and beside them the same `E_sky` of every cell split by
    /// the direction it arrives from: `(bin(ω), E)` pairs, `ω` in the cell's surface frame (`z`
    /// outward) and `bin` F's incident cell of it. L2 under the sky is gathered from these, so F
    /// answers each part of the sky with its own incidence — the circumsolar sky arrives near
    /// the normal on a yarn's sunward side, where F's Lambertian-incidence cell would send too
    /// much of it back out (`docs/bench/sky.md`). The rays' lengths through the other yarns
    /// come from `paths` where they are kept there (and are kept there where it has room; a
    /// yarn's `bin` must be the same in every call that shares `paths`).
    #[allow(clippy::too_many_arguments)]
    pub fn compute(
        geometry: &FabricGeometry,
        backend: &dyn RayBackend,
        yarn: usize,
        (nu, nv): (usize, usize),
        rays: &SkyRays<'_>,
        bin: &(dyn Fn(DVec3) -> u16 + Sync),
        paths: &SkyPaths,
    ) -> (Self, Vec<SkyArrival>) {
        let SkyRays {
            sky,
            tau_per_mm,
            rays_per_cell,
            seed,
        } = *rays;
        let rays_per_cell = rays_per_cell.max(1);
        let traced = paths.get_or_trace(yarn, rays_per_cell, || {
            trace_sky(geometry, backend, yarn, (nu, nv), rays_per_cell, seed, bin)
        });
        let per_cell = rays_per_cell as usize;
        let cells: Vec<([f32; 3], f32, SkyArrival)> = (0..nu * nv)
            .into_par_iter()
            .map(|cell| {
                // Cosine-weighted sampling: E = π/N Σ L.
                let scale = PI / f64::from(rays_per_cell);
                let (mut seen, mut open) = ([0.0f64; 3], [0.0f64; 3]);
                let mut arriving = SkyArrival::new();
                for ray in &traced.rays[cell * per_cell..(cell + 1) * per_cell] {
                    // The sky is black below the horizon (`Sky::radiance`), where no ray was
                    // traced; a ray the sky sends nothing along adds nothing.
                    let Some(length) = ray.length else { continue };
                    let l = sky.radiance(ray.dir);
                    if l == [0.0; 3] {
                        continue;
                    }
                    let t = (-tau_per_mm * f64::from(length)).exp();
                    for c in 0..3 {
                        seen[c] += l[c] * t;
                        open[c] += l[c];
                    }
                    let e = l.map(|x| x * t * scale);
                    match arriving.iter_mut().find(|(c, _)| *c == ray.bin) {
                        Some((_, sum)) => (0..3).for_each(|c| sum[c] += e[c]),
                        None => arriving.push((ray.bin, e)),
                    }
                }
                let e = seen.map(|x| (x * scale) as f32);
                let (lum_seen, lum_open) = (luminance(seen), luminance(open));
                let openness = if lum_open > 0.0 {
                    (lum_seen / lum_open).clamp(0.0, 1.0) as f32
                } else {
                    0.0
                };
                (e, openness, arriving)
            })
            .collect();
        let mut irradiance = Vec::with_capacity(cells.len());
        let mut openness = Vec::with_capacity(cells.len());
        let mut arriving = Vec::with_capacity(cells.len());
        for (e, o, a) in cells {
            irradiance.push(e);
            openness.push(o);
            arriving.push(a);
        }
        let exposure = Self {
            nu,
            nv,
            irradiance,
            openness,
        };
        (exposure, arriving)
    }

    /// Tables from stored values (a bake file), `nu · nv` of each in grid order.
    pub fn from_values(
        nu: usize,
        nv: usize,
        irradiance: Vec<[f32; 3]>,
        openness: Vec<f32>,
    ) -> Result<Self, SkyExposureSizeError> {
        let cells = nu * nv;
        if cells == 0 || irradiance.len() != cells || openness.len() != cells {
            return Err(SkyExposureSizeError {
                nu,
                nv,
                irradiance: irradiance.len(),
                openness: openness.len(),
            });
        }
        Ok(Self {
            nu,
            nv,
            irradiance,
            openness: openness.into_iter().map(|o| o.clamp(0.0, 1.0)).collect(),
        })
    }

    /// Cells around the yarn.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Cells along the yarn.
    pub fn nv(&self) -> usize {
        self.nv
    }
    /// `E_sky` per cell, index `iv · nu + iu`, W/m².
    pub fn irradiance(&self) -> &[[f32; 3]] {
        &self.irradiance
    }
    /// Openness per cell, index `iv · nu + iu`, in [0, 1].
    pub fn openness(&self) -> &[f32] {
        &self.openness
    }

    /// Bilinear `E_sky` (W/m²) and openness at `u` and `t = v / length`.
    pub fn at(&self, u: f64, t: f64) -> ([f32; 3], f32) {
        let e = bilinear(self.nu, self.nv, u, t, |iu, iv| {
            self.irradiance[iv * self.nu + iu]
        });
        let open = bilinear(self.nu, self.nv, u, t, |iu, iv| {
            [self.openness[iv * self.nu + iu], 0.0, 0.0]
        })[0];
        (e, open)
    }

    /// The same tables on `nv` rows along the yarn, each the length-weighted mean of the rows
    /// it covers (as [`RadianceGrid::with_rows`](super::radiance::RadianceGrid::with_rows)
    /// does for the L2 it sits beside); itself when it has no more rows than that.
    pub fn with_rows(self, nv: usize) -> Self {
        if nv == 0 || nv >= self.nv {
            return self;
        }
        let irradiance = average_rows(self.irradiance.as_flattened(), self.nu * 3, self.nv, nv)
            .chunks_exact(3)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        Self {
            nu: self.nu,
            nv,
            irradiance,
            openness: average_rows(&self.openness, self.nu, self.nv, nv),
        }
    }

    /// The same tables as a bake file holds them: `E_sky` rounded to f16, openness to
    /// 1/255 (the reader sees these values, so a bake in memory renders as its file does).
    pub fn as_stored(&self) -> Self {
        Self {
            irradiance: self
                .irradiance
                .iter()
                .map(|e| e.map(|x| half::f16::from_f32(x).to_f32()))
                .collect(),
            openness: self
                .openness
                .iter()
                .map(|&o| f32::from(openness_byte(o)) / 255.0)
                .collect(),
            ..self.clone()
        }
    }
}

/// Openness as the bake file's byte: `round(255 o)`.
pub fn openness_byte(openness: f32) -> u8 {
    (openness.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// The sky's radiance arriving at a surface of normal `n` from the mirror image of `to_viewer`
/// (unit vectors): what the glossy lobe of a Phong surface of exponent `c` reflects of a sky
/// that varies slowly across the lobe, `∫ (c + 2)/(2π) cos^c α L cos θ dω ≈ L(r) (n·r)
/// (c + 2)/(c + 1)`; 0 when the mirror direction points below the horizon or into the
/// surface.
pub fn mirrored_sky(sky: &Sky, n: DVec3, to_viewer: DVec3, exponent: f64) -> [f64; 3] {
    let cos_v = n.dot(to_viewer);
    if cos_v <= 0.0 {
        return [0.0; 3];
    }
    let mirror = 2.0 * cos_v * n - to_viewer;
    let l = sky.radiance(mirror);
    let lobe = super::radiance::mirror_lobe(cos_v, exponent);
    l.map(|x| x * lobe)
}

/// The sky rays of each yarn's cells and their lengths through the other yarns, kept from one
/// sun position of a bake to the next: the rays' directions come from each cell's own stream
/// and what they cross does not depend on the sun; only the sky's radiance along them does. A
/// bake of many suns traces each yarn's sky rays once and weighs them by every sun's sky; the
/// tables are bit for bit those of tracing them again.
pub struct SkyPaths {
    /// Yarn `y`'s rays at slot `y`; room counted in rays.
    kept: Kept<YarnSkyRays>,
}

/// The most sky rays [`SkyPaths`] keeps by default: 2²³ (40 B each, 340 MB). The paper's 40
/// yarns at 16 rays a cell hold 1.9 M (75 MB); a fabric whose rays would not fit traces the
/// rest under every sun, as a bake of one sun does.
pub const DEFAULT_KEPT_SKY_RAYS: usize = 1 << 23;

/// One yarn's sky rays, `rays_per_cell` a cell in grid order, each cell's in its stream's
/// order.
struct YarnSkyRays {
    rays_per_cell: u32,
    rays: Vec<SkyRay>,
}

/// One sky ray: its direction in the world, F's incident cell of it in the cell's frame, and its
/// length through the other yarns, mm (`None`: below the horizon, or no ray could start there).
struct SkyRay {
    dir: DVec3,
    bin: u16,
    length: Option<f32>,
}

impl SkyPaths {
    /// Room for the sky rays of `yarns` yarns, at most `rays` in all.
    pub fn new(yarns: usize, rays: usize) -> Self {
        Self {
            kept: Kept::new(yarns, rays),
        }
    }

    /// Keeps nothing: every yarn's rays are traced (a bake of one sun).
    pub fn unkept() -> Self {
        Self::new(0, 0)
    }

    /// The rays kept so far.
    pub fn kept_rays(&self) -> usize {
        self.kept.values().map(|r| r.rays.len()).sum()
    }

    /// Yarn `yarn`'s rays at `rays_per_cell` a cell: the kept ones, else `trace`'s, kept where
    /// there is room.
    fn get_or_trace(
        &self,
        yarn: usize,
        rays_per_cell: u32,
        trace: impl FnOnce() -> YarnSkyRays,
    ) -> KeptOrTraced<'_, YarnSkyRays> {
        let fits = |r: &YarnSkyRays| r.rays_per_cell == rays_per_cell;
        self.kept.get_or_trace(yarn, fits, |r| r.rays.len(), trace)
    }
}

/// Yarn `yarn`'s `rays_per_cell` stratified cosine-weighted rays from the centre of each of
/// its `nu × nv` cells (`u` around, `v` spread evenly along the yarn), with their lengths
/// through the other yarns.
fn trace_sky(
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    yarn: usize,
    (nu, nv): (usize, usize),
    rays_per_cell: u32,
    seed: u64,
    bin: &(dyn Fn(DVec3) -> u16 + Sync),
) -> YarnSkyRays {
    let g = &geometry.yarns()[yarn];
    let dv = g.length() / nv as f64;
    let strata = strata(rays_per_cell);
    let cells: Vec<Vec<SkyRay>> = (0..nu * nv)
        .into_par_iter()
        .map(|cell| {
            let (iu, iv) = (cell % nu, cell / nu);
            let (u, v) = ((iu as f64 + 0.5) / nu as f64, (iv as f64 + 0.5) * dv);
            let frame = g.surface().frame(u, v);
            // Off the surface as L3's rays start, so a ray cannot meet the yarn it leaves.
            let origin = (g.surface().point(u, v) + 1e-4 * frame.z).as_vec3();
            let mut rng = stream_rng(seed, SKY_STREAMS | ((yarn as u64) << 32) | cell as u64);
            let mut cell_rays = Vec::with_capacity(rays_per_cell as usize);
            let mut traced = Vec::with_capacity(rays_per_cell as usize);
            for k in 0..rays_per_cell {
                // Each stratum keeps its place in the stream, whatever the sky.
                let local = stratified_cosine(k, strata, &mut rng);
                let dir = frame.to_world(local);
                let ray = (dir.z > 0.0)
                    .then(|| Ray::infinite(origin, dir.as_vec3()).ok())
                    .flatten();
                if let Some(ray) = ray {
                    traced.push((k as usize, ray));
                }
                cell_rays.push(SkyRay {
                    dir,
                    bin: bin(local),
                    length: None,
                });
            }
            let rays: Vec<Ray> = traced.iter().map(|(_, r)| *r).collect();
            let mut lengths = vec![0.0f32; rays.len()];
            backend.attenuation_length_many(&rays, Some(yarn as u32), &mut lengths);
            for ((k, _), length) in traced.iter().zip(lengths) {
                cell_rays[*k].length = Some(length);
            }
            cell_rays
        })
        .collect();
    YarnSkyRays {
        rays_per_cell,
        rays: cells.into_iter().flatten().collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::GeometryOptions;
    use crate::light::sky::SkyParams;
    use crate::light::sun::{Sun, SunParams};
    use crate::scene::Scene;
    use crate::weave::file::parse;

    fn noon_sky() -> Sky {
        let sun = Sun::lighting(&SunParams::default()).unwrap();
        Sky::new(&sun, 3.0, &SkyParams::default()).unwrap()
    }

    /// A straight yarn along x, and (with `cover`) a second one 0.6 mm above it.
    fn scene(cover: bool, tau: f64) -> Scene {
        let yarn = |z: f64| {
            format!(
                "[[yarn]]\nset = \"warp\"\nradius_mm = 0.2\nmaterial = \"m\"\n\
                 points_mm = [[-3, 0, {z}], [-1, 0, {z}], [1, 0, {z}], [3, 0, {z}]]\n"
            )
        };
        let mut text = format!(
            "name = \"sky\"\n[materials.m]\ntau_per_mm = {tau}\nalbedo = [0.9, 0.9, 0.9]\n\
             kd = [0.1, 0.1, 0.1]\nks = 0.04\nphong_exponent = 10.0\n{}",
            yarn(0.0)
        );
        if cover {
            text.push_str(&yarn(0.6));
        }
        let fabric = parse(std::path::Path::new("sky.toml"), &text)
            .unwrap()
            .fabric;
        Scene::build(fabric, GeometryOptions::default(), "obvhs-segments").unwrap()
    }

    /// [`SkyExposure::compute`] of `yarn` in scene `s`.
    fn exposure(
        s: &Scene,
        yarn: usize,
        cells: (usize, usize),
        sky: &Sky,
        tau_per_mm: f64,
        rays_per_cell: u32,
        seed: u64,
    ) -> SkyExposure {
        let rays = SkyRays {
            sky,
            tau_per_mm,
            rays_per_cell,
            seed,
        };
        let paths = SkyPaths::unkept();
        SkyExposure::compute(
            &s.geometry,
            s.backend.as_ref(),
            yarn,
            cells,
            &rays,
            &|_| 0,
            &paths,
        )
        .0
    }

    /// The sky's rays kept from one sky to the next give, bit for bit, the tables of tracing
    /// them again, under a second sky whose sun is elsewhere; the second traces nothing more.
    #[test]
    fn kept_sky_rays_are_the_rays_traced_again() {
        let s = scene(true, 2.0);
        let evening = SunParams {
            time: "17:30".parse().unwrap(),
            ..SunParams::default()
        };
        let evening = Sky::new(
            &Sun::lighting(&evening).unwrap(),
            3.0,
            &SkyParams::default(),
        );
        let kept = SkyPaths::new(2, usize::MAX);
        let mut rays = Vec::new();
        for sky in [noon_sky(), evening.unwrap()] {
            let sky_rays = SkyRays {
                sky: &sky,
                tau_per_mm: 2.0,
                rays_per_cell: 8,
                seed: 5,
            };
            let bin = |local: DVec3| u16::from(local.z > 0.5);
            let with = |paths: &SkyPaths| {
                let backend = s.backend.as_ref();
                SkyExposure::compute(&s.geometry, backend, 0, (8, 4), &sky_rays, &bin, paths)
            };
            let traced = with(&SkyPaths::unkept());
            assert!(traced.0.openness().iter().any(|&o| o > 0.0 && o < 1.0));
            assert_eq!(with(&kept), traced);
            rays.push(kept.kept_rays());
        }
        assert_eq!(rays, [8 * 4 * 8, 8 * 4 * 8]);
    }

    /// `∫ L_sky cos θ dω` over the hemisphere around `n`.
    fn open_irradiance(sky: &Sky, n: DVec3) -> [f64; 3] {
        hemisphere_irradiance(sky, n, |_| 1.0)
    }

    /// `∫ L_sky(ω) T(ω) cos θ dω` over the hemisphere around `n`, by a fine midpoint rule.
    fn hemisphere_irradiance(
        sky: &Sky,
        n: DVec3,
        transmittance: impl Fn(DVec3) -> f64,
    ) -> [f64; 3] {
        let (t, x) = (n.any_orthonormal_vector(), n);
        let y = x.cross(t);
        let (nt, np) = (200, 400);
        let mut e = [0.0; 3];
        for i in 0..nt {
            let theta = (i as f64 + 0.5) / nt as f64 * PI / 2.0;
            for j in 0..np {
                let phi = (j as f64 + 0.5) / np as f64 * 2.0 * PI;
                let d = x * theta.cos() + (t * phi.cos() + y * phi.sin()) * theta.sin();
                let w = theta.cos() * theta.sin() * (PI / 2.0 / nt as f64) * (2.0 * PI / np as f64);
                let w = w * transmittance(d);
                let l = sky.radiance(d);
                (0..3).for_each(|c| e[c] += l[c] * w);
            }
        }
        e
    }

    #[test]
    fn a_yarn_alone_sees_the_whole_sky_on_every_side() {
        let sky = noon_sky();
        let s = scene(false, 2.0);
        let (nu, nv) = (8, 4);
        let ex = exposure(&s, 0, (nu, nv), &sky, 2.0, 256, 7);
        let g = &s.geometry.yarns()[0];
        for iu in 0..nu {
            let cell = nv / 2 * nu + iu;
            let u = (iu as f64 + 0.5) / nu as f64;
            let n = g.surface().frame(u, g.length() / 2.0).z;
            let truth = luminance(open_irradiance(&sky, n));
            let got = luminance(ex.irradiance()[cell].map(f64::from));
            // 256 stratified rays: within 3 % of the quadrature wherever the sky is bright
            // enough to matter (the underside sees only a sliver of sky near the horizon).
            let scale = luminance(open_irradiance(&sky, DVec3::Z));
            assert!(
                (got - truth).abs() < 0.03 * truth + 0.01 * scale,
                "u {u}: {got} against {truth}"
            );
            assert!(
                ex.openness()[cell] > 0.999 || truth < 1e-9,
                "{}",
                ex.openness()[cell]
            );
        }
        // Up-facing cells see more sky than down-facing ones.
        let top = (0..nu)
            .max_by(|&a, &b| {
                let n = |iu: usize| g.surface().frame((iu as f64 + 0.5) / nu as f64, 1.0).z.z;
                n(a).total_cmp(&n(b))
            })
            .unwrap();
        let bottom = (top + nu / 2) % nu;
        let at = |iu: usize| luminance(ex.irradiance()[nv / 2 * nu + iu].map(f64::from));
        assert!(at(top) > 5.0 * at(bottom), "{} {}", at(top), at(bottom));
    }

    /// `∫ L_sky cos θ exp(−τ c(ω)) dω` over the hemisphere around `n` at `p`, where `c` is
    /// the exact chord through the cover of [`scene`] (an infinite cylinder along x of radius
    /// 0.2 mm about y = 0, z = 0.6 mm; the real one is 6 mm long, which only rays within 10° of
    /// the horizon along x could tell apart).
    fn covered_irradiance(sky: &Sky, p: DVec3, n: DVec3, tau: f64) -> [f64; 3] {
        let chord = |d: DVec3| {
            // In the yz plane: the ray from (p.y, p.z) along (d.y, d.z) against the circle.
            let (oy, oz) = (p.y, p.z - 0.6);
            let (a, b, c) = (
                d.y * d.y + d.z * d.z,
                oy * d.y + oz * d.z,
                oy * oy + oz * oz - 0.04,
            );
            let disc = b * b - a * c;
            if a < 1e-15 || disc <= 0.0 {
                return 0.0;
            }
            let (t0, t1) = ((-b - disc.sqrt()) / a, (-b + disc.sqrt()) / a);
            (t1.max(0.0) - t0.max(0.0)).max(0.0)
        };
        hemisphere_irradiance(sky, n, |d| (-tau * chord(d)).exp())
    }

    #[test]
    fn a_yarn_above_dims_the_sky_by_its_exact_chords() {
        let sky = noon_sky();
        let (nu, nv) = (8, 4);
        let top = |s: &Scene| {
            let g = &s.geometry.yarns()[0];
            (0..nu)
                .max_by(|&a, &b| {
                    let n = |iu: usize| g.surface().frame((iu as f64 + 0.5) / nu as f64, 1.0).z.z;
                    n(a).total_cmp(&n(b))
                })
                .unwrap()
        };
        // The extinction is the computation's argument; the file's is left at 2/mm.
        let s = scene(true, 2.0);
        for tau in [0.0, 2.0, 8.0] {
            let ex = exposure(&s, 0, (nu, nv), &sky, tau, 256, 3);
            let g = &s.geometry.yarns()[0];
            let iu = top(&s);
            let cell = nv / 2 * nu + iu;
            let (u, v) = (
                (iu as f64 + 0.5) / nu as f64,
                (nv / 2) as f64 * g.length() / nv as f64 + 0.5 * g.length() / nv as f64,
            );
            let (p, n) = (g.surface().point(u, v), g.surface().frame(u, v).z);
            let truth = luminance(covered_irradiance(&sky, p, n, tau));
            let open = luminance(open_irradiance(&sky, n));
            let got = luminance(ex.irradiance()[cell].map(f64::from));
            // 256 stratified rays across the cover's sharp edge: within 3 % of the quadrature.
            assert!(
                (got - truth).abs() < 0.03 * truth,
                "τ {tau}: {got} against {truth}"
            );
            let openness = f64::from(ex.openness()[cell]);
            assert!(
                (openness - truth / open).abs() < 0.03,
                "τ {tau}: openness {openness} against {}",
                truth / open
            );
            if tau == 0.0 {
                // A clear cover hides nothing.
                assert!(openness > 0.999, "{openness}");
            } else {
                assert!(
                    truth < 0.95 * open,
                    "τ {tau}: the cover hides too little to test"
                );
            }
        }
    }

    #[test]
    fn the_tables_do_not_depend_on_the_thread_count() {
        let sky = noon_sky();
        let s = scene(true, 2.0);
        let run = |threads| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| exposure(&s, 1, (8, 6), &sky, 2.0, 16, 5))
        };
        assert_eq!(run(1), run(2));
    }

    #[test]
    fn the_mirrored_sky_is_the_sky_behind_the_mirror() {
        let sky = noon_sky();
        let n = DVec3::Z;
        let to_viewer = DVec3::new(0.6, 0.0, 0.8);
        let l = mirrored_sky(&sky, n, to_viewer, 10.0);
        let want = sky.radiance(DVec3::new(-0.6, 0.0, 0.8));
        for c in 0..3 {
            assert!((l[c] - want[c] * 0.8 * 12.0 / 11.0).abs() < 1e-9 * want[c]);
        }
        assert_eq!(
            mirrored_sky(&sky, n, DVec3::new(0.6, 0.0, -0.8), 10.0),
            [0.0; 3]
        );
        // Looking up at a surface facing down: the mirror points below the horizon.
        assert_eq!(
            mirrored_sky(&sky, -n, DVec3::new(0.6, 0.0, -0.8), 10.0),
            [0.0; 3]
        );
    }
}
