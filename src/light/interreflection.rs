//! L3, one bounce between yarns (METHOD.md, "L3 (our reconstruction)"): every cell of a yarn's
//! L2 grid gathers the diffuse outgoing radiance (L1's diffuse lobe + L2) of the *other* yarns
//! it sees, by cosine-weighted hemisphere sampling through the ray backend, and responds with
//! its surface's `K_d/π` and — because the yarns are translucent and their `K_d` small — with
//! the BSSRDF under diffuse incidence, gathered like L2.
//!
//! Each cell draws its directions from its own random stream (seed, yarn, cell), so the result
//! does not depend on the thread count.

use super::radiance::{Phong, RadianceGrid};
use super::shadow::ShadowMask;
use super::subsurface::{CellPower, SubsurfaceKernel, add};
use crate::geometry::FabricGeometry;
use crate::geometry::tube::segment_of_triangle;
use crate::optics::walker::stream_rng;
use crate::rays::select::{self, TubeShape};
use crate::rays::{Ray, RayBackend};
use glam::DVec3;
use rand::Rng;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};

/// How L3 is estimated.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct InterreflectionParams {
    /// Hemisphere rays per L2-grid cell.
    pub rays_per_cell: u32,
    pub seed: u64,
}

impl Default for InterreflectionParams {
    /// 32 rays per cell: the cells are about F's bin size, and L3 is a smooth, small term.
    fn default() -> Self {
        Self {
            rays_per_cell: 32,
            seed: 1,
        }
    }
}

/// What L3 needs to know of one yarn: its sunlight and its surface.
pub struct LitYarn<'a> {
    pub phong: Phong,
    pub shadow: &'a ShadowMask,
    pub kernel: &'a SubsurfaceKernel,
    pub l2: &'a RadianceGrid,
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
    let sides = match select::info(backend.name()).map(|i| i.shape) {
        Ok(TubeShape::Polygon(n)) => Some(n),
        _ => None,
    };
    let outgoing = |hit: &crate::rays::Hit| -> [f64; 3] {
        let h = hit.yarn as usize;
        let tube = &geometry.tubes()[h];
        let hint = match sides {
            Some(n) => segment_of_triangle(hit.primitive as usize, n, tube.axis.len() - 1),
            None => hit.primitive as usize,
        };
        let uv = geometry.uv_of(h, hit.point, Some(hint));
        let y = &yarns[h];
        let g = &geometry.yarns()[h];
        let length = g.length();
        let n = g.surface().frame(uv.u, uv.v).z;
        let s = f64::from(y.shadow.at(uv.u, uv.v, length));
        let d = y.phong.diffuse(n, to_sun);
        let l2 = y.l2.at(uv.u, uv.v / length);
        std::array::from_fn(|c| irradiance[c] * s * d[c] + f64::from(l2[c]))
    };
    geometry
        .yarns()
        .iter()
        .enumerate()
        .map(|(yi, g)| {
            let y = &yarns[yi];
            let (nu, nv) = y.kernel.shape();
            let length = g.length();
            let (du, dv) = (TAU * g.radius() / nu as f64, length / nv as f64);
            // Irradiance arriving at each cell from other yarns, W/m².
            let arriving: Vec<[f64; 3]> = (0..nu * nv)
                .into_par_iter()
                .map(|cell| {
                    let (iu, iv) = (cell % nu, cell / nu);
                    let (u, v) = ((iu as f64 + 0.5) / nu as f64, (iv as f64 + 0.5) * dv);
                    let frame = g.surface().frame(u, v);
                    let origin = g.surface().point(u, v) + 1e-4 * frame.z;
                    let mut rng = stream_rng(params.seed, ((yi as u64) << 32) | cell as u64);
                    let mut sum = [0.0f64; 3];
                    for _ in 0..params.rays_per_cell {
                        let (r1, r2): (f64, f64) = (rng.random(), rng.random());
                        let (sin_t, cos_t) = (r2.sqrt(), (1.0 - r2).sqrt());
                        let (sp, cp) = (TAU * r1).sin_cos();
                        let dir = frame.to_world(DVec3::new(sin_t * cp, sin_t * sp, cos_t));
                        let Ok(ray) = Ray::infinite(origin.as_vec3(), dir.as_vec3()) else {
                            continue;
                        };
                        match backend.closest_hit(&ray) {
                            Some(hit) if hit.yarn as usize != yi && hit.is_entry(&ray) => {
                                let l = outgoing(&hit);
                                (0..3).for_each(|c| sum[c] += l[c]);
                            }
                            _ => {}
                        }
                    }
                    // Cosine-weighted sampling: E = π/N Σ L.
                    sum.map(|s| PI * s / f64::from(params.rays_per_cell.max(1)))
                })
                .collect();
            let mut entering = vec![CellPower::new(); nu * nv];
            for (cell, e) in arriving.iter().enumerate() {
                add(
                    &mut entering[cell],
                    y.kernel.diffuse_cell(),
                    e.map(|x| x * du * dv),
                );
            }
            let subsurface = y.kernel.gather(&entering);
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
