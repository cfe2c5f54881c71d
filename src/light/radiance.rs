//! L1 (Phong, shadowed) at render time and [`BakedLighting`], the [`SurfaceRadiance`] a renderer
//! queries: per yarn the shadow mask and the baked L2 and L3 grids of one sun position.
//!
//! Units: the sun's direct normal irradiance `E` in W/m² per linear-sRGB channel, radiance in
//! W/(m² sr).

use super::exit_basis::ExitBasis;
use super::shadow::{ShadowMask, bilinear};
use super::sky::Sky;
use super::sky_exposure::{SkyExposure, mirrored_sky};
use super::{RadianceComponents, SurfacePoint, SurfaceRadiance};
use crate::weave::Material;
use glam::{DVec3, Vec3};
use std::f64::consts::PI;
use std::sync::Arc;
use thiserror::Error;

/// The paper's Phong surface term, in its energy-normalised form: BRDF
/// `K_d/π + K_s (c + 2)/(2π) · max(r_r·r_v, 0)^c`, so a surface with `K_d + K_s ≤ 1` never
/// reflects more than it receives (the paper writes the same lobes without the constants).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Phong {
    /// Diffuse albedo per RGB channel.
    pub kd: [f64; 3],
    /// Specular weight.
    pub ks: f64,
    /// Phong exponent of the specular lobe.
    pub exponent: f64,
}

impl Phong {
    /// The lobes of a weave file's material.
    pub fn from_material(m: &Material) -> Self {
        Self {
            kd: m.kd,
            ks: m.ks,
            exponent: m.phong_exponent,
        }
    }

    /// BRDF × `cos θ_l` for unit normal `n`, directions towards the light and the viewer; zero
    /// where the light is behind the surface.
    pub fn reflect(&self, n: DVec3, to_light: DVec3, to_viewer: DVec3) -> [f64; 3] {
        let cos_l = n.dot(to_light);
        if cos_l <= 0.0 {
            return [0.0; 3];
        }
        let mirror = 2.0 * cos_l * n - to_light;
        let lobe = mirror.dot(to_viewer).max(0.0).powf(self.exponent);
        let glossy = self.ks * (self.exponent + 2.0) / (2.0 * PI) * lobe;
        self.kd.map(|kd| (kd / PI + glossy) * cos_l)
    }

    /// What the glossy lobe reflects towards a viewer at `cos_v` to the normal of a radiance
    /// uniform across the lobe, as a fraction of it: `K_s cos θ_v (c + 2)/(c + 1)`, the lobe's
    /// integral with `cos θ_l` taken at its centre. A lookup in the mirror direction times this
    /// is how the sky ([`mirrored_sky`]) and the other yarns (`render::integrator`) are
    /// mirrored.
    pub fn mirror_reflectance(&self, cos_v: f64) -> f64 {
        self.ks * mirror_lobe(cos_v, self.exponent)
    }
}

/// `cos θ_v (c + 2)/(c + 1)`, 0 for a viewer behind the surface: the integral over the sphere
/// of the normalised Phong lobe of exponent `c` times `cos θ_l`, with `cos θ_l` taken at the
/// lobe's centre.
pub fn mirror_lobe(cos_v: f64, exponent: f64) -> f64 {
    if cos_v <= 0.0 {
        return 0.0;
    }
    cos_v * (exponent + 2.0) / (exponent + 1.0)
}

/// Why a radiance grid could not be made.
#[derive(Debug, Error, PartialEq)]
pub enum RadianceError {
    /// The values given do not match the grid's size.
    #[error("radiance grid of {nu} × {nv} points and {per_cell} coefficients given {len} values")]
    Size {
        /// Cells around the yarn.
        nu: usize,
        /// Cells along the yarn.
        nv: usize,
        /// Coefficients per cell (of the exit basis).
        per_cell: usize,
        /// Values given.
        len: usize,
    },
}

/// RGB radiance on a cell-centred `nu × nv` grid over one yarn's `(u, v)`: `u` periodic, the
/// rows spread evenly over the yarn's length; per cell the coefficients of an
/// [`ExitBasis`] in the exit direction (one, the Lambertian value, unless built
/// [`with_basis`](Self::with_basis)).
#[derive(Clone, Debug, PartialEq)]
pub struct RadianceGrid {
    nu: usize,
    nv: usize,
    /// Lambertian-equivalent radiance `M / π` per cell (the hemispherical mean under
    /// `cos θ dω`): what light leaving towards a neighbour sees on average.
    rgb: Vec<[f32; 3]>,
    basis: ExitBasis,
    /// `basis.len()` coefficients per cell, index `(iv · nu + iu) · len + k`.
    coefficients: Vec<[f32; 3]>,
}

impl RadianceGrid {
    /// A Lambertian grid: `rgb` is each cell's radiance in every exit direction.
    pub fn new(nu: usize, nv: usize, rgb: Vec<[f32; 3]>) -> Result<Self, RadianceError> {
        Self::with_basis(nu, nv, ExitBasis::LAMBERTIAN, rgb)
    }

    /// A grid whose radiance depends on the exit direction: `coefficients[cell · len + k]`
    /// on `basis`.
    pub fn with_basis(
        nu: usize,
        nv: usize,
        basis: ExitBasis,
        coefficients: Vec<[f32; 3]>,
    ) -> Result<Self, RadianceError> {
        let per_cell = basis.len();
        if nu == 0 || nv == 0 || coefficients.len() != nu * nv * per_cell {
            return Err(RadianceError::Size {
                nu,
                nv,
                per_cell,
                len: coefficients.len(),
            });
        }
        let mut coefficients = coefficients;
        if basis == (ExitBasis::Zernike { order: 1 }) {
            // c₀ + c_y y + c_x x is non-negative on the disk iff |(c_x, c_y)| ≤ c₀. A steeper
            // tilt (a lobe too peaked for a plane) is shortened to that: the radiance then never
            // needs clamping at zero, and keeps exactly the energy c₀ carries.
            for cell in coefficients.chunks_exact_mut(3) {
                let [c0, cy, cx] = cell else {
                    unreachable!("chunks of three")
                };
                for ((c0, cy), cx) in c0.iter().zip(cy.iter_mut()).zip(cx.iter_mut()) {
                    let tilt = cx.hypot(*cy);
                    if tilt > c0.max(0.0) {
                        let scale = if tilt > 0.0 { c0.max(0.0) / tilt } else { 0.0 };
                        *cy *= scale;
                        *cx *= scale;
                    }
                }
            }
        }
        let rgb = lambertian_values(basis, &coefficients);
        Ok(Self {
            nu,
            nv,
            rgb,
            basis,
            coefficients,
        })
    }

    /// The same radiance on `nv` rows along the yarn, each the length-weighted mean of the rows
    /// it covers (the power leaving the yarn is kept); itself when it has no more rows than
    /// that. A bake keeps L2 and L3 at the `(u, v)` spacing it was asked for where that is
    /// coarser than F's rows (`BakeParams::uv_spacing_mm`). By value: at the default cells
    /// every grid keeps its rows, and is handed back rather than copied.
    pub fn with_rows(self, nv: usize) -> Self {
        if nv == 0 || nv >= self.nv {
            return self;
        }
        let row_len = self.nu * self.basis.len() * 3;
        let flat =
            super::shadow::average_rows(self.coefficients.as_flattened(), row_len, self.nv, nv);
        let coefficients = flat.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
        Self::with_basis(self.nu, nv, self.basis, coefficients).expect("the rows' cells")
    }

    /// A grid of `nu × nv` cells, all zero, in the Lambertian basis.
    pub fn zeros(nu: usize, nv: usize) -> Self {
        Self::new(nu, nv, vec![[0.0; 3]; nu * nv]).expect("sizes match")
    }
    /// Cells around the yarn.
    pub fn nu(&self) -> usize {
        self.nu
    }
    /// Cells along the yarn.
    pub fn nv(&self) -> usize {
        self.nv
    }
    /// The exit basis its coefficients are in.
    pub fn basis(&self) -> ExitBasis {
        self.basis
    }
    /// Lambertian-equivalent values `M / π` in grid order, index `iv · nu + iu`.
    pub fn values(&self) -> &[[f32; 3]] {
        &self.rgb
    }
    /// The exit-direction coefficients, `basis().len()` per cell in grid order.
    pub fn coefficients(&self) -> &[[f32; 3]] {
        &self.coefficients
    }
    /// Lambertian-equivalent RGB of cell `(iu, iv)`.
    pub fn get(&self, iu: usize, iv: usize) -> [f32; 3] {
        self.rgb[iv * self.nu + iu]
    }
    /// Bilinear Lambertian-equivalent value at `u` and `t = v / length`.
    pub fn at(&self, u: f64, t: f64) -> [f32; 3] {
        bilinear(self.nu, self.nv, u, t, |iu, iv| self.get(iu, iv))
    }
    /// Bilinear radiance at `u`, `t = v / length` towards unit `omega` in the point's local
    /// frame (`z` outward). A truncated basis of order ≥ 2 can dip below zero where the
    /// radiance is near zero; radiance is clamped at 0 there (order 1 is kept non-negative
    /// by [`with_basis`](Self::with_basis)).
    pub fn towards(&self, u: f64, t: f64, omega: DVec3) -> [f32; 3] {
        let k = self.basis.len();
        if k == 1 && self.basis == ExitBasis::LAMBERTIAN {
            return self.at(u, t);
        }
        // The basis functions once per query, not once per interpolated cell; on the stack
        // for every basis a bake uses.
        let (mut stack, mut heap) = ([0.0f64; 64], Vec::new());
        let weights = if k <= stack.len() {
            &mut stack[..k]
        } else {
            heap.resize(k, 0.0);
            &mut heap[..]
        };
        self.basis.evaluate(omega.to_array(), weights);
        let w = &*weights;
        let l = bilinear(self.nu, self.nv, u, t, |iu, iv| {
            let c = &self.coefficients[(iv * self.nu + iu) * k..][..k];
            std::array::from_fn(|ch| {
                c.iter()
                    .zip(w)
                    .map(|(c, &w)| f64::from(c[ch]) * w)
                    .sum::<f64>() as f32
            })
        });
        l.map(|x| x.max(0.0))
    }
}

/// The Lambertian-equivalent radiance `M / π = Σ_k c_k ∫Z_k cos θ dω / π` of each group of
/// `basis.len()` coefficients: the hemispherical mean that light leaving towards a neighbour
/// sees, whatever the lobes.
pub fn lambertian_values(basis: ExitBasis, coefficients: &[[f32; 3]]) -> Vec<[f32; 3]> {
    let integrals = basis.hemispherical_integrals();
    coefficients
        .chunks_exact(basis.len())
        .map(|c| {
            std::array::from_fn(|ch| {
                let m: f64 = c
                    .iter()
                    .zip(&integrals)
                    .map(|(c, i)| f64::from(c[ch]) * i)
                    .sum();
                (m / PI) as f32
            })
        })
        .collect()
}

/// Everything one yarn needs at render time for one sun position. The tables are shared
/// (`Arc`): yarns of one repeat class hold their representative's, not copies of them (a
/// 641 × 641 draft's L2 grids are ~18 MB a yarn).
#[derive(Clone, Debug, PartialEq)]
pub struct YarnLighting {
    /// Arc length of the yarn's axis, mm (maps `v` to `t = v / length`).
    pub length_mm: f64,
    /// Its surface reflection (L1).
    pub phong: Phong,
    /// Its sunlight visibility `S`.
    pub shadow: Arc<ShadowMask>,
    /// Its subsurface light, L2.
    pub l2: Arc<RadianceGrid>,
    /// Its interreflected light, L3.
    pub l3: Arc<RadianceGrid>,
    /// The sky it sees, on its L2 grid, when the bake has a sky (L1 under the sky; the sky's
    /// L2 is in `l2` and its inter-reflections in `l3`).
    pub sky: Option<Arc<SkyExposure>>,
}

/// What a surface of `phong` and normal `n` reflects of the sky towards `to_viewer` (unit),
/// given what its cell sees of the sky (`(E_sky, openness)`, [`SkyExposure::at`]): `K_d/π ·
/// E_sky` and the glossy lobe's reflection of the sky in the mirror direction, dimmed by the
/// openness. The sky's part of L1, and what a gather ray of L3 finds on the yarn it meets.
pub fn sky_reflection(
    phong: &Phong,
    (e, open): ([f32; 3], f32),
    sky: &Sky,
    n: DVec3,
    to_viewer: DVec3,
) -> [f64; 3] {
    let glossy = mirrored_sky(sky, n, to_viewer, phong.exponent);
    std::array::from_fn(|c| {
        phong.kd[c] / PI * f64::from(e[c]) + phong.ks * f64::from(open) * glossy[c]
    })
}

/// The baked lighting of a fabric under one sun: what `weavelight render` reads from a bake.
#[derive(Clone, Debug, PartialEq)]
pub struct BakedLighting {
    /// Unit direction towards the sun, scene frame.
    pub to_sun: DVec3,
    /// Direct normal irradiance of the sun per channel, W/m².
    pub irradiance: [f64; 3],
    /// The sky of this sun position, when the bake has one.
    pub sky: Option<Sky>,
    /// One entry per yarn, in the geometry's order.
    pub yarns: Vec<YarnLighting>,
}

impl BakedLighting {
    /// L1 at `point` towards `to_viewer`: `E · S(u, v) · Phong` under the sun, and under the
    /// sky `K_d/π · E_sky(u, v)` plus the glossy lobe's reflection of the sky in the mirror
    /// direction, dimmed by the cell's openness (`light::sky_exposure`).
    pub fn l1(&self, point: &SurfacePoint, to_viewer: DVec3) -> Vec3 {
        let Some(y) = self.yarns.get(point.yarn as usize) else {
            return Vec3::ZERO;
        };
        let s = f64::from(y.shadow.at(point.u, point.v, y.length_mm));
        let f = y.phong.reflect(point.frame.z, self.to_sun, to_viewer);
        let mut l1: [f64; 3] = std::array::from_fn(|c| self.irradiance[c] * s * f[c]);
        if let (Some(sky), Some(exposure)) = (&self.sky, &y.sky) {
            let seen = exposure.at(point.u, point.v / y.length_mm);
            let l = sky_reflection(&y.phong, seen, sky, point.frame.z, to_viewer);
            (0..3).for_each(|c| l1[c] += l[c]);
        }
        Vec3::from_array(l1.map(|x| x as f32))
    }
}

/// The sum of two radiance grids of the same cells on the same exit basis (the sun's L2 and
/// the sky's).
///
/// # Panics
/// If their cells or bases differ: both come from one yarn's
/// [`super::subsurface::SubsurfaceKernel`].
pub fn sum(a: &RadianceGrid, b: &RadianceGrid) -> RadianceGrid {
    assert!(
        (a.nu(), a.nv(), a.basis()) == (b.nu(), b.nv(), b.basis()),
        "radiance grids of different cells or bases"
    );
    let coefficients = a
        .coefficients()
        .iter()
        .zip(b.coefficients())
        .map(|(x, y)| std::array::from_fn(|c| x[c] + y[c]))
        .collect();
    RadianceGrid::with_basis(a.nu(), a.nv(), a.basis(), coefficients).expect("the same cells")
}

impl SurfaceRadiance for BakedLighting {
    fn radiance(&self, point: &SurfacePoint, to_viewer: DVec3) -> RadianceComponents {
        let Some(y) = self.yarns.get(point.yarn as usize) else {
            return RadianceComponents::default();
        };
        let t = point.v / y.length_mm;
        RadianceComponents {
            l1: self.l1(point, to_viewer),
            l2: Vec3::from_array(y.l2.towards(point.u, t, point.frame.to_local(to_viewer))),
            l3: Vec3::from_array(y.l3.at(point.u, t)),
        }
    }

    fn glossy_surface(&self, yarn: u32) -> Option<Phong> {
        let phong = self.yarns.get(yarn as usize)?.phong;
        (phong.ks > 0.0).then_some(phong)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fewer_rows_keep_the_power_and_average_whole_groups_exactly() {
        let basis = ExitBasis::Zernike { order: 2 };
        let (nu, nv, k) = (3, 10, basis.len());
        let coefficients: Vec<[f32; 3]> = (0..nu * nv * k)
            .map(|i| {
                let x = i as f32;
                [1.0 + 0.01 * x, 2.0 + (0.37 * x).sin(), 0.5]
            })
            .collect();
        let grid = RadianceGrid::with_basis(nu, nv, basis, coefficients).unwrap();
        let total = |g: &RadianceGrid| -> [f64; 3] {
            let row_length = 1.0 / g.nv() as f64;
            std::array::from_fn(|c| {
                g.values().iter().map(|v| f64::from(v[c])).sum::<f64>() * row_length
            })
        };
        // Rows in pairs: each new row is the mean of two, coefficient by coefficient.
        let halved = grid.clone().with_rows(5);
        assert_eq!((halved.nu(), halved.nv(), halved.basis()), (nu, 5, basis));
        for (cell, got) in halved.coefficients().chunks_exact(k).enumerate() {
            let (iu, iv) = (cell % nu, cell / nu);
            for (j, c) in got.iter().enumerate() {
                let a = grid.coefficients()[((2 * iv) * nu + iu) * k + j];
                let b = grid.coefficients()[((2 * iv + 1) * nu + iu) * k + j];
                for ch in 0..3 {
                    assert!((c[ch] - 0.5 * (a[ch] + b[ch])).abs() < 1e-5);
                }
            }
        }
        // Rows that do not divide evenly (10 onto 3) keep the integral along the yarn.
        for rows in [5, 3, 1] {
            let (a, b) = (total(&grid), total(&grid.clone().with_rows(rows)));
            for ch in 0..3 {
                assert!(
                    (a[ch] - b[ch]).abs() < 1e-5 * a[ch].abs(),
                    "{rows}: {a:?} {b:?}"
                );
            }
        }
        // Never more rows than it has.
        assert_eq!(grid.clone().with_rows(10), grid);
        assert_eq!(grid.clone().with_rows(40), grid);
    }
}
