//! Shadow masks `S(u, v)`: per yarn and sun direction, the fraction of the sun's beam that
//! reaches each grid point through the *other* yarns, `exp(−τ L)` with `L` the backend's
//! attenuation length of the ray from the point towards the sun.
//!
//! The yarn's own body is skipped: light reaching its far side through the yarn itself is the
//! subsurface term's business (L2), not a shadow. Points facing away from the sun (`n·l ≤ 0`)
//! get `S = 0`: no direct light arrives through their surface, and neither L1 nor the L2
//! gather (weighted by `cos θ_l`) would use a value there, so no ray is traced for them.

use crate::geometry::FabricGeometry;
use crate::rays::{Ray, RayBackend};
use glam::DVec3;
use rayon::prelude::*;
use thiserror::Error;

/// Why a shadow mask could not be made.
#[derive(Debug, Error, PartialEq)]
pub enum ShadowError {
    /// The sun direction (held) is zero or not finite.
    #[error("sun direction {0} is not a finite non-zero vector")]
    Direction(DVec3),
    /// The extinction τ (held, 1/mm) is negative or not finite.
    #[error("extinction τ must be a finite number ≥ 0 per mm, got {0}")]
    Tau(f64),
    /// A yarn index is out of range.
    #[error("yarn {yarn} does not exist (the fabric has {count} yarns)")]
    Yarn {
        /// The index given.
        yarn: usize,
        /// Yarns in the fabric.
        count: usize,
    },
    /// The values given do not match the grid's size.
    #[error("shadow mask of {nu} × {nv} points given {len} values")]
    Size {
        /// Cells around the yarn.
        nu: usize,
        /// Cells along the yarn.
        nv: usize,
        /// Values given.
        len: usize,
    },
}

/// Optical depth past which a point is dark: `exp(−6.25) < 1/510`, half a step of the bake
/// file's `S × 255` byte, so the byte is 0 however much more lies beyond.
const OPAQUE_DEPTH: f64 = 6.25;

/// The first leg of a shadow ray that does not leave the fabric soon, in [`OPAQUE_DEPTH`]s of
/// yarn: a ray towards a sun near the horizon crosses the whole patch (tens of yarns, most of
/// a bake's time at sunrise), but a quarter of its first `4 · OPAQUE_DEPTH / τ` mm in yarn
/// already makes it dark, and the rest is traced only where it did not.
const FIRST_LEG_DEPTHS: f64 = 4.0;

/// `S` at every grid point of one yarn, laid out as [`UvGrid::index`](crate::geometry::uv::UvGrid::index).
#[derive(Clone, Debug, PartialEq)]
pub struct ShadowMask {
    nu: usize,
    nv: usize,
    values: Vec<f32>,
}

impl ShadowMask {
    /// Traces one ray per sunlit grid point of yarn `yarn` towards `to_sun` (a direction in the
    /// scene frame, normalised here), row by row so neighbouring rays are coherent.
    pub fn compute(
        geometry: &FabricGeometry,
        backend: &dyn RayBackend,
        yarn: usize,
        to_sun: DVec3,
        tau_per_mm: f64,
    ) -> Result<Self, ShadowError> {
        let to_sun = to_sun
            .try_normalize()
            .ok_or(ShadowError::Direction(to_sun))?;
        if !(tau_per_mm.is_finite() && tau_per_mm >= 0.0) {
            return Err(ShadowError::Tau(tau_per_mm));
        }
        let count = geometry.yarns().len();
        let grid = geometry
            .yarns()
            .get(yarn)
            .ok_or(ShadowError::Yarn { yarn, count })?
            .grid();
        let (nu, nv) = (grid.nu(), grid.nv());
        let dir = to_sun.as_vec3();
        let top = geometry.bounds().1.z;
        let first_leg = (FIRST_LEG_DEPTHS * OPAQUE_DEPTH / tau_per_mm) as f32;
        let rows: Vec<Vec<f32>> = (0..nv)
            .into_par_iter()
            .map(|iv| {
                let lit: Vec<(usize, Ray)> = (0..nu)
                    .filter_map(|iu| {
                        let p = grid.point(iu, iv);
                        (p.frame.z.dot(to_sun) > 0.0).then(|| {
                            let origin = p.position.as_vec3();
                            // Past the fabric's top there is nothing: a ray that gets there
                            // within the first leg is traced whole, as one query.
                            let leaves_at =
                                (top - origin.z).max(0.0) / dir.z.max(f32::MIN_POSITIVE);
                            let end = match leaves_at <= first_leg {
                                true => f32::INFINITY,
                                false => first_leg,
                            };
                            let ray = Ray::new(origin, dir, 0.0, end)
                                .expect("grid points are finite and the direction is unit");
                            (iu, ray)
                        })
                    })
                    .collect();
                let rays: Vec<Ray> = lit.iter().map(|(_, r)| *r).collect();
                let mut lengths = vec![0.0f32; rays.len()];
                backend.attenuation_length_many(&rays, Some(yarn as u32), &mut lengths);
                // The rest of a long ray (a low sun's) only where the first leg left it less
                // than opaque: past OPAQUE_DEPTH the point's S rounds to 0 in the bake file
                // whatever lies further on.
                let (rest, of): (Vec<Ray>, Vec<usize>) = rays
                    .iter()
                    .zip(&lengths)
                    .enumerate()
                    .filter(|(_, (r, l))| {
                        r.t_max().is_finite() && tau_per_mm * f64::from(**l) < OPAQUE_DEPTH
                    })
                    .map(|(k, (r, _))| {
                        let on = Ray::new(r.origin(), dir, r.t_max(), f32::INFINITY)
                            .expect("the rest of a valid ray");
                        (on, k)
                    })
                    .unzip();
                let mut more = vec![0.0f32; rest.len()];
                backend.attenuation_length_many(&rest, Some(yarn as u32), &mut more);
                for (k, l) in of.into_iter().zip(more) {
                    lengths[k] += l;
                }
                let mut row = vec![0.0f32; nu];
                for ((iu, _), l) in lit.iter().zip(lengths) {
                    row[*iu] = (-tau_per_mm * f64::from(l)).exp() as f32;
                }
                row
            })
            .collect();
        Ok(Self {
            nu,
            nv,
            values: rows.concat(),
        })
    }

    /// A mask from stored values (e.g. a bake file), `nu · nv` of them in grid order.
    pub fn from_values(nu: usize, nv: usize, values: Vec<f32>) -> Result<Self, ShadowError> {
        if nu == 0 || nv == 0 || values.len() != nu * nv {
            return Err(ShadowError::Size {
                nu,
                nv,
                len: values.len(),
            });
        }
        Ok(Self { nu, nv, values })
    }

    /// Cells around the yarn.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Cells along the yarn.
    pub fn nv(&self) -> usize {
        self.nv
    }
    /// `S` per grid point, index `iv · nu + iu`.
    pub fn values(&self) -> &[f32] {
        &self.values
    }
    /// `S` of cell `(iu, iv)`, in [0, 1].
    pub fn get(&self, iu: usize, iv: usize) -> f32 {
        self.values[iv * self.nu + iu]
    }

    /// `S` at `(u, v)` of a yarn of arc length `length_mm`, bilinear between grid points
    /// (periodic in `u`, clamped in `v`).
    pub fn at(&self, u: f64, v: f64, length_mm: f64) -> f32 {
        bilinear(self.nu, self.nv, u, v / length_mm, |iu, iv| {
            [self.get(iu, iv), 0.0, 0.0]
        })[0]
    }
}

/// A cell-centred grid's rows along the yarn averaged onto `new_nv` rows, each the mean of the
/// old rows it covers weighted by the length it covers of each (so the integral along the
/// yarn, and with it a table's power, is kept). `flat` holds `nv` rows of `row_len` values.
pub(crate) fn average_rows(flat: &[f32], row_len: usize, nv: usize, new_nv: usize) -> Vec<f32> {
    debug_assert_eq!(flat.len(), row_len * nv);
    let scale = nv as f64 / new_nv as f64;
    let mut out = vec![0.0f32; row_len * new_nv];
    let mut sum = vec![0.0f64; row_len];
    for (r, row) in out.chunks_exact_mut(row_len).enumerate() {
        let (a, b) = (r as f64 * scale, (r + 1) as f64 * scale);
        sum.fill(0.0);
        for i in (a.floor() as usize)..(b.ceil() as usize).min(nv) {
            let w = (b.min((i + 1) as f64) - a.max(i as f64)).max(0.0);
            for (s, &x) in sum.iter_mut().zip(&flat[i * row_len..(i + 1) * row_len]) {
                *s += w * f64::from(x);
            }
        }
        for (o, s) in row.iter_mut().zip(&sum) {
            *o = (s / scale) as f32;
        }
    }
    out
}

/// Bilinear interpolation on a cell-centred `nu × nv` grid at `u ∈ [0,1)` (periodic) and
/// `t = v / length ∈ [0,1]` (clamped), of up to three channels given by `fetch(iu, iv)`.
pub(crate) fn bilinear(
    nu: usize,
    nv: usize,
    u: f64,
    t: f64,
    fetch: impl Fn(usize, usize) -> [f32; 3],
) -> [f32; 3] {
    let x = u.rem_euclid(1.0) * nu as f64 - 0.5;
    let y = (t * nv as f64 - 0.5).clamp(0.0, (nv - 1) as f64);
    let (x0, y0) = (x.floor(), y.floor());
    let (fx, fy) = ((x - x0) as f32, (y - y0) as f32);
    let iu0 = (x0 as isize).rem_euclid(nu as isize) as usize;
    let iu1 = (iu0 + 1) % nu;
    let iv0 = y0 as usize;
    let iv1 = (iv0 + 1).min(nv - 1);
    let (a, b, c, d) = (
        fetch(iu0, iv0),
        fetch(iu1, iv0),
        fetch(iu0, iv1),
        fetch(iu1, iv1),
    );
    std::array::from_fn(|k| {
        (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy
    })
}
