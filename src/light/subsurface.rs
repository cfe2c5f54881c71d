//! L2, the BSSRDF gather over the same yarn (METHOD.md, "L2 as a gather"):
//! `L2(p) = Σ_q E · S(q) · cos θ_l(q) · F(ω_l in q's frame; p − q; ω_v) · ΔA_q`.
//!
//! # What is stored, and why
//!
//! - **Exit direction**: the yarn of the paper's scene is optically thin (τ r = 1), so much
//!   of the light leaving it is unscattered or singly scattered and far from Lambertian
//!   ([`exit_anisotropy`] measures how far). L2 is stored per cell as the coefficients of an
//!   [`ExitBasis`] in the exit direction, projected exactly from F's exit bins:
//!   [`DEFAULT_EXIT_BASIS`], Zernike functions on the projected disk, whose first
//!   coefficient is the Lambertian-equivalent radiance `M / π` and whose others carry no
//!   energy, so the exit dependence changes where light goes, not how much. The renderer
//!   evaluates them from the view direction in the cell's frame; L3, which gathers what
//!   leaves towards other yarns from all directions, uses the hemispherical mean.
//!   `docs/bench/bake.md` measures every basis against F's full exit bins.
//! - **Resolution**: nothing is gained by gathering on a finer grid than F's `(Δu, Δv)` cells.
//!   L2 lives on a grid of F's `du` cells around and rows of F's Δv bin height along the yarn.
//!   Around the yarn, F's Δu cells already hold the kernel between two such cells (the mean
//!   from an entry cell to the exit cell `k` around, `optics::grid`), exact whatever F's shape
//!   within a cell; along it, the kernel is the cell average of F's Δv bins, exact for F
//!   constant within a bin. Both conserve energy exactly. The sun's power is collected from
//!   the fine shadow-mask grid into those cells, keeping the incident direction of each fine
//!   point. A bake whose cells are coarser than
//!   two of F's rows keeps the result on its own rows instead (`RadianceGrid::with_rows`).
//! - **Support**: only |Δv| ≤ V (F's support, which holds all but `dv_energy_tail` of the
//!   exiting light) is gathered.
//! - **Flattened yarns**: where light enters around a flattened section changes where it
//!   leaves, so the kernel has one slice per entry cell of F's stored quarter of the section
//!   (`nu / 4`; a round yarn's has one). Light entering the other quarters takes the slice of
//!   its equivalent entry by the section's symmetry (`optics::grid::entry_symmetry`): as it
//!   is across half a turn, mirrored (incident cell, offset around and exit lobe reversed)
//!   across a mirror line. Mirroring at the gather instead of storing mirrored slices halves
//!   the kernel.

use super::exit_basis::{ExitBasis, ExitBasisError};
use super::radiance::RadianceGrid;
use super::shadow::ShadowMask;
use crate::geometry::YarnGeometry;
use crate::optics::grid::{BssrdfGrid, du_cell, projected_solid_angle};
use glam::DVec3;
use rayon::prelude::*;
use std::f64::consts::{FRAC_PI_2, PI, TAU};

/// Incident power collected in one cell of the L2 grid: `(incident cell, W/m² · mm²)` pairs,
/// the incident cell indexing F's `(θ_l, φ_l)` or [`SubsurfaceKernel::diffuse_cell`].
pub type CellPower = Vec<(u16, [f32; 3])>;

/// The exit-direction representation L2 is baked with: Zernike functions up to order 4 on
/// the projected disk (15 coefficients per cell, their ratios to the Lambertian value shared by
/// the channels in the file). Measured in `docs/bench/bake.md` ("Accuracy of what is stored")
/// against F's full 4 × 8 exit bins it is the closest of the orders (0.07 against 0.10–0.13 at
/// order 1), and against the full-transport reference on 1024 × 1024 crops of the paper's
/// scene it takes the per-pixel error from 0.131–0.139 (order 1) to 0.097–0.133
/// (`docs/bench/bias.md`), for 1.1 MB more in a two-sun bake and about 0.6 s more per sun.
pub const DEFAULT_EXIT_BASIS: ExitBasis = ExitBasis::Zernike { order: 4 };

/// Steps per F dv bin in which a kernel's row length is rounded. A row 0.05 % off its yarn's
/// (at most half a step) moves the kernel's reach along the yarn by that fraction of a row, far
/// below F's own noise; without the rounding a fabric whose yarns all differ a little in length
/// (a 641 × 641 draft's 1282, by crimp) would build one kernel of several MB per yarn.
pub const CELL_STEPS_PER_BIN: f64 = 1000.0;

/// The L2 grid's shape on one yarn and the kernel between its cells.
#[derive(Clone, Debug)]
pub struct SubsurfaceKernel {
    theta_l: usize,
    phi_l: usize,
    /// Cells around the yarn (as many as F's Δu cells).
    nu: usize,
    /// Rows along the yarn.
    nv: usize,
    /// Rows of reach either side: the kernel is zero beyond.
    reach: usize,
    basis: ExitBasis,
    /// Entry slices: 1 for a round yarn, `nu / 4` for a flattened one (module docs).
    slices: usize,
    /// The exit basis's mirror ([`ExitBasis::mirror`]), for light entering a mirrored quarter.
    mirror: Vec<(usize, f32)>,
    /// `K[slice][cell][ku][jv + reach][k]`, 1/(mm² sr): coefficient `k` of the radiance leaving
    /// a cell per unit power entering, in the slice's cell, a cell `ku` around and `jv` rows
    /// behind it.
    k: Vec<[f32; 3]>,
    /// The same kernel's Lambertian-equivalent radiance, one value per entry of `k`'s lobes.
    exitance: Vec<[f32; 3]>,
}

impl SubsurfaceKernel {
    /// The kernel of `f` on a yarn of arc length `length_mm`, exit directions on
    /// [`DEFAULT_EXIT_BASIS`].
    pub fn new(f: &BssrdfGrid, length_mm: f64) -> Self {
        Self::with_basis(f, length_mm, DEFAULT_EXIT_BASIS)
            .expect("Zernike bases project from any exit bins")
    }

    /// The L2 rows of a yarn of arc length `length_mm` under `f` (one per dv bin of F, as near
    /// as a whole number of them fits), and the length of a row in steps of
    /// 1/[`CELL_STEPS_PER_BIN`] of that bin: the kernel is built for that rounded row length, so
    /// yarns with the same rows and steps share one kernel ([`Self::sharing_key`]).
    fn rows(f: &BssrdfGrid, length_mm: f64) -> (usize, u64) {
        let bin_v = 2.0 * f.dv_max_mm / f.dims()[5] as f64;
        let nv = ((length_mm / bin_v).round() as usize).max(1);
        let steps = (length_mm / nv as f64 / bin_v * CELL_STEPS_PER_BIN)
            .round()
            .max(1.0);
        (nv, steps as u64)
    }

    /// Yarns of F `f` whose keys are equal get equal kernels: the same rows, and row lengths
    /// within 1/[`CELL_STEPS_PER_BIN`] of a bin of each other.
    pub fn sharing_key(f: &BssrdfGrid, length_mm: f64) -> (usize, u64) {
        Self::rows(f, length_mm)
    }

    /// The kernel of `f` on a yarn of arc length `length_mm`, exit directions on `basis`
    /// (refused if `basis` is bins that do not divide F's exit bins).
    pub fn with_basis(
        f: &BssrdfGrid,
        length_mm: f64,
        basis: ExitBasis,
    ) -> Result<Self, ExitBasisError> {
        let d = f.dims();
        let (theta_l, phi_l, du_bins, dv_bins) = (d[0], d[1], d[4], d[5]);
        let axes = f.axes();
        let projection = basis.projection(&axes.theta_v, &axes.phi_v)?;
        let nk = basis.len();
        let nu = du_bins;
        let (nv, steps) = Self::rows(f, length_mm);
        let bin_v = 2.0 * f.dv_max_mm / dv_bins as f64;
        let cell_v = steps as f64 / CELL_STEPS_PER_BIN * bin_v;
        let reach = ((f.dv_max_mm + 0.5 * cell_v) / cell_v).ceil() as usize;
        let cells = theta_l * phi_l;
        // Lambertian incidence: F's incident cells weighted by their share of cos θ dω.
        let weights: Vec<f64> = (0..cells)
            .map(|c| {
                let (it, ip) = (c / phi_l, c % phi_l);
                projected_solid_angle(
                    [axes.theta_l[it], axes.theta_l[it + 1]],
                    [axes.phi_l[ip], axes.phi_l[ip + 1]],
                ) / PI
            })
            .collect();
        let slices = f.entry_cells();
        debug_assert!(
            slices == 1 || slices * 4 == nu,
            "entry cells are a quarter's cells around the yarn"
        );
        // Around the yarn F holds the kernel between cells already: offset `ku` reads F's Δu
        // cell of that offset (`optics::grid`). Along it, the fractions of each row offset that
        // fall in F's Δv bins.
        let v_overlap: Vec<Vec<(usize, f64)>> = (0..=2 * reach)
            .map(|j| {
                let centre = (j as f64 - reach as f64) * cell_v;
                overlaps(centre, cell_v, &axes.dv)
            })
            .collect();
        let span = 2 * reach + 1;
        let per_slice = (cells + 1) * nu * span * nk;
        let mut k = vec![[0.0f32; 3]; slices * per_slice];
        for (slice, k) in k.chunks_exact_mut(per_slice).enumerate() {
            let radiance = exit_coefficients(f.entry_values(slice), d, &projection, &weights);
            for cell in 0..=cells {
                for ku in 0..nu {
                    let bu = du_cell(ku as i64, du_bins);
                    for (jv, vo) in v_overlap.iter().enumerate() {
                        for kk in 0..nk {
                            let mut sum = [0.0f64; 3];
                            for &(bv, fv) in vo {
                                let r = &radiance
                                    [(((cell * du_bins + bu) * dv_bins + bv) * nk + kk) * 3..][..3];
                                for (s, r) in sum.iter_mut().zip(r) {
                                    *s += r * fv;
                                }
                            }
                            k[((cell * nu + ku) * span + jv) * nk + kk] = sum.map(|x| x as f32);
                        }
                    }
                }
            }
        }
        // The Lambertian-equivalent value of each entry's lobe: all that L3's gathers keep
        // (L3 is stored Lambertian).
        let exitance = super::radiance::lambertian_values(basis, &k);
        Ok(Self {
            theta_l,
            phi_l,
            nu,
            nv,
            reach,
            basis,
            slices,
            mirror: basis.mirror(),
            k,
            exitance,
        })
    }

    /// The kernel slice of light entering around-cell `iu`, and whether that entry is the
    /// slice's mirror image (module docs): cells of the quarters from the top and the bottom
    /// towards `+w` are the slices' own (the bottom's half a turn on), the other two their
    /// mirror images.
    #[inline]
    fn slice_of(&self, iu: usize) -> (usize, bool) {
        if self.slices == 1 {
            return (0, false);
        }
        let (quarter, within) = (iu / self.slices, iu % self.slices);
        if quarter % 2 == 0 {
            (within, false)
        } else {
            (self.slices - 1 - within, true)
        }
    }

    /// The incident cell of the mirror image of a direction in `cell` (`φ → −φ`; the diffuse
    /// cell is its own).
    #[inline]
    fn mirrored_cell(&self, cell: usize) -> usize {
        if cell == self.theta_l * self.phi_l {
            return cell;
        }
        let (it, ip) = (cell / self.phi_l, cell % self.phi_l);
        it * self.phi_l + (self.phi_l - 1 - ip)
    }

    /// The exit-direction basis of the radiance [`gather`](Self::gather) returns.
    pub fn basis(&self) -> ExitBasis {
        self.basis
    }

    /// Cells around and rows along of the L2 grid.
    pub fn shape(&self) -> (usize, usize) {
        (self.nu, self.nv)
    }

    /// The incident-cell index meaning "Lambertian (diffuse) incidence".
    pub fn diffuse_cell(&self) -> u16 {
        (self.theta_l * self.phi_l) as u16
    }

    /// F's incident cell of `omega_l` (unit, entry frame, `z > 0`).
    pub fn incident_cell(&self, omega_l: DVec3) -> u16 {
        let theta = omega_l.x.hypot(omega_l.y).atan2(omega_l.z);
        let phi = omega_l.y.atan2(omega_l.x).rem_euclid(TAU);
        let it = ((theta / FRAC_PI_2 * self.theta_l as f64) as usize).min(self.theta_l - 1);
        let ip = ((phi / TAU * self.phi_l as f64) as usize).min(self.phi_l - 1);
        (it * self.phi_l + ip) as u16
    }

    /// The L2 cell holding `(u, v)` of a yarn of length `length_mm`, as a grid index.
    pub fn cell_of(&self, u: f64, v: f64, length_mm: f64) -> usize {
        let iu = ((u.rem_euclid(1.0) * self.nu as f64) as usize).min(self.nu - 1);
        let iv = ((v / length_mm * self.nv as f64).max(0.0) as usize).min(self.nv - 1);
        iv * self.nu + iu
    }

    /// Outgoing radiance of every cell, on the kernel's exit basis, from the power entering
    /// each cell (`incident[iv · nu + iu]`). Rows run in parallel; each sums in a fixed order.
    pub fn gather(&self, incident: &[CellPower]) -> RadianceGrid {
        let coefficients = self.convolve(incident, &self.k, &self.mirror);
        RadianceGrid::with_basis(self.nu, self.nv, self.basis, coefficients)
            .expect("one coefficient set per cell")
    }

    /// [`gather`](Self::gather)'s Lambertian-equivalent radiance alone, as a Lambertian grid:
    /// the same values as its `values()`, for a basis-size fraction of the work (what L3,
    /// stored Lambertian, needs).
    pub fn gather_exitance(&self, incident: &[CellPower]) -> RadianceGrid {
        let values = self.convolve(incident, &self.exitance, &[(0, 1.0)]);
        RadianceGrid::new(self.nu, self.nv, values).expect("one value per cell")
    }

    /// [`gather_exitance`](Self::gather_exitance) under `irradiance` (W/m², one value per L2
    /// cell of `yarn`) arriving diffusely, from the whole hemisphere: light from other yarns
    /// (L3) and from the sky.
    pub fn diffuse_exitance(&self, yarn: &YarnGeometry, irradiance: &[[f64; 3]]) -> RadianceGrid {
        let area = self.cell_area(yarn);
        let mut entering = vec![CellPower::new(); self.nu * self.nv];
        for (cell, e) in entering.iter_mut().zip(irradiance) {
            add(cell, self.diffuse_cell(), e.map(|x| x * area));
        }
        self.gather_exitance(&entering)
    }

    /// [`gather`](Self::gather) under irradiance that arrives from known directions: per L2
    /// cell of `yarn`, `(incident cell, W/m²)` pairs binned by
    /// [`incident_cell`](Self::incident_cell) (the sky's light, which is far from diffuse).
    ///
    /// The light leaving each cell — its Lambertian value, the energy — is gathered from every
    /// incident cell exactly. Its exit lobe (the basis coefficients beyond the first) is that
    /// of the same power arriving diffusely, scaled to that energy: the lobe is mostly the
    /// yarn's shape (an optically thin yarn seen face-on sends out less than its Lambertian
    /// mean, the chords towards the viewer being shorter than their average), and gathering it
    /// from every incident cell would cost a basis-size multiple of the sky's many directions
    /// per cell. `docs/bench/sky.md` measures both against the reference.
    pub fn directional_gather(
        &self,
        yarn: &YarnGeometry,
        irradiance: &[Vec<(u16, [f64; 3])>],
    ) -> RadianceGrid {
        let area = self.cell_area(yarn);
        let mut entering = vec![CellPower::new(); self.nu * self.nv];
        let mut diffuse = vec![CellPower::new(); self.nu * self.nv];
        for ((cell, d), arriving) in entering.iter_mut().zip(&mut diffuse).zip(irradiance) {
            for &(incident, e) in arriving {
                let power = e.map(|x| x * area);
                add(cell, incident, power);
                add(d, self.diffuse_cell(), power);
            }
        }
        let energy = self.gather_exitance(&entering);
        let lobes = self.gather(&diffuse);
        let k = self.basis.len();
        let mut coefficients = lobes.coefficients().to_vec();
        for ((cell, exact), lobe) in coefficients
            .chunks_exact_mut(k)
            .zip(energy.values())
            .zip(lobes.values())
        {
            for c in 0..3 {
                let scale = if lobe[c] > 0.0 {
                    exact[c] / lobe[c]
                } else {
                    0.0
                };
                cell.iter_mut().for_each(|x| x[c] *= scale);
            }
        }
        RadianceGrid::with_basis(self.nu, self.nv, self.basis, coefficients)
            .expect("one coefficient set per cell")
    }

    /// The surface area of one L2 cell of `yarn`, mm².
    fn cell_area(&self, yarn: &YarnGeometry) -> f64 {
        yarn.perimeter() / self.nu as f64 * (yarn.length() / self.nv as f64)
    }

    /// `mirror.len()` values per cell of `kernel` (laid out as `k`) summed over the power
    /// entering the cells within reach; `mirror` is how a lobe of them mirrors
    /// ([`ExitBasis::mirror`]), for light entering a mirrored quarter of a flattened yarn.
    fn convolve(
        &self,
        incident: &[CellPower],
        kernel: &[[f32; 3]],
        mirror: &[(usize, f32)],
    ) -> Vec<[f32; 3]> {
        let nk = mirror.len();
        assert_eq!(incident.len(), self.nu * self.nv, "one power list per cell");
        let span = 2 * self.reach + 1;
        let cells = self.theta_l * self.phi_l + 1;
        (0..self.nu * self.nv)
            .into_par_iter()
            .flat_map_iter(|p| {
                let (iu_p, iv_p) = (p % self.nu, p / self.nu);
                let lo = iv_p.saturating_sub(self.reach);
                let hi = (iv_p + self.reach).min(self.nv - 1);
                // f32 sums of a few hundred positive terms in a fixed order: relative error
                // ~10⁻⁵, far below the file's f16, and vectorisable.
                let mut m = vec![[0.0f32; 3]; nk];
                for iv_q in lo..=hi {
                    let jv = iv_p + self.reach - iv_q;
                    for iu_q in 0..self.nu {
                        let ku = (iu_p + self.nu - iu_q) % self.nu;
                        let (slice, mirrored) = self.slice_of(iu_q);
                        let slice = slice * cells;
                        for (cell, power) in &incident[iv_q * self.nu + iu_q] {
                            let cell = usize::from(*cell);
                            if !mirrored {
                                let at = (((slice + cell) * self.nu + ku) * span + jv) * nk;
                                for (m, k) in m.iter_mut().zip(&kernel[at..at + nk]) {
                                    for c in 0..3 {
                                        m[c] += power[c] * k[c];
                                    }
                                }
                                continue;
                            }
                            // The mirror image: the incident direction, the offset around and
                            // the exit lobe reversed.
                            let ku = (self.nu - ku) % self.nu;
                            let cell = self.mirrored_cell(cell);
                            let at = (((slice + cell) * self.nu + ku) * span + jv) * nk;
                            let k = &kernel[at..at + nk];
                            for (m, &(source, sign)) in m.iter_mut().zip(mirror) {
                                for c in 0..3 {
                                    m[c] += power[c] * sign * k[source][c];
                                }
                            }
                        }
                    }
                }
                m.into_iter()
            })
            .collect()
    }

    /// The sun's power entering each L2 cell of `yarn`: `E · S · cos θ_l · ΔA` of every fine
    /// grid point, kept apart by F's incident cell.
    pub fn sun_power(
        &self,
        yarn: &YarnGeometry,
        mask: &ShadowMask,
        to_sun: DVec3,
        irradiance: [f64; 3],
    ) -> Vec<CellPower> {
        let mut cells = vec![CellPower::new(); self.nu * self.nv];
        let length = yarn.length();
        for p in yarn.grid().points() {
            let cos = p.frame.z.dot(to_sun);
            let s = f64::from(mask.get(p.iu, p.iv));
            if cos <= 0.0 || s <= 0.0 {
                continue;
            }
            let w = s * cos * p.area_mm2;
            let incident = self.incident_cell(p.frame.to_local(to_sun));
            add(
                &mut cells[self.cell_of(p.u, p.v, length)],
                incident,
                irradiance.map(|e| e * w),
            );
        }
        cells
    }
}

/// Adds `power` to the entry of incident cell `cell`.
pub fn add(list: &mut CellPower, cell: u16, power: [f64; 3]) {
    let power = power.map(|x| x as f32);
    match list.iter_mut().find(|(c, _)| *c == cell) {
        Some((_, p)) => (0..3).for_each(|k| p[k] += power[k]),
        None => list.push((cell, power)),
    }
}

/// `C[cell][Δu][Δv][k][c] = Σ_exit bins W[k][bin] · F`, 1/(mm² sr): F's exit bins (`values` of
/// one entry, of dimensions `d`) projected on the basis whose projection is `projection`, for
/// each incident cell and, as cell `θ_l · φ_l`, for Lambertian incidence (incident cells
/// weighted by `weights`).
fn exit_coefficients(
    values: &[f32],
    d: [usize; 7],
    projection: &[Vec<f64>],
    weights: &[f64],
) -> Vec<f64> {
    let (cells, exit_bins, nk) = (d[0] * d[1], d[2] * d[3], projection.len());
    // F is `[cell][exit bin][Δu][Δv][c]`: one contiguous block per (cell, exit bin).
    let block = d[4] * d[5] * 3;
    let per_cell = block * nk;
    let mut r = vec![0.0; (cells + 1) * per_cell];
    for (cell, out) in r.chunks_exact_mut(per_cell).take(cells).enumerate() {
        for ab in 0..exit_bins {
            let values = &values[(cell * exit_bins + ab) * block..][..block];
            for (i, &v) in values.iter().enumerate() {
                // Much of F's support is empty at a given exit direction.
                if v == 0.0 {
                    continue;
                }
                let (position, c) = (i / 3, i % 3);
                let at = position * nk * 3 + c;
                for (k, w) in projection.iter().enumerate() {
                    out[at + 3 * k] += w[ab] * f64::from(v);
                }
            }
        }
    }
    let (head, diffuse) = r.split_at_mut(cells * per_cell);
    for (cell, w) in weights.iter().enumerate() {
        for (d, x) in diffuse.iter_mut().zip(&head[cell * per_cell..][..per_cell]) {
            *d += w * x;
        }
    }
    r
}

/// How far F's exit directions are from Lambertian: `Σ |F − F̄| cos θ_v dω / Σ F cos θ_v dω`, with
/// F summed over Δv (to keep Monte Carlo noise out of the measure) and `F̄` the cosine-weighted
/// mean over exit directions of each (incident cell, Δu, channel). 0 for a perfectly Lambertian
/// exit; the mean relative error of the stored radiance over exit directions. Noise still adds to
/// it at few photons: measure with many.
pub fn exit_anisotropy(f: &BssrdfGrid) -> f64 {
    let d = f.dims();
    let axes = f.axes();
    let proj: Vec<f64> = (0..d[2] * d[3])
        .map(|ab| {
            let (a, b) = (ab / d[3], ab % d[3]);
            projected_solid_angle(
                [axes.theta_v[a], axes.theta_v[a + 1]],
                [axes.phi_v[b], axes.phi_v[b + 1]],
            )
        })
        .collect();
    let total_proj: f64 = proj.iter().sum();
    let (mut dev, mut sum) = (0.0, 0.0);
    for it in 0..d[0] {
        for ip in 0..d[1] {
            for bu in 0..d[4] {
                for c in 0..3 {
                    let at = |ab: usize| {
                        (0..d[5])
                            .map(|bv| {
                                f64::from(f.f[f.index([it, ip, ab / d[3], ab % d[3], bu, bv, c])])
                            })
                            .sum::<f64>()
                    };
                    let integral: f64 = (0..proj.len()).map(|ab| at(ab) * proj[ab]).sum();
                    let mean = integral / total_proj;
                    dev += (0..proj.len())
                        .map(|ab| (at(ab) - mean).abs() * proj[ab])
                        .sum::<f64>();
                    sum += integral;
                }
            }
        }
    }
    if sum > 0.0 { dev / sum } else { 0.0 }
}

/// `(bin, fraction of the interval)` for every bin of `edges` that the interval of `width`
/// centred on `centre` overlaps.
fn overlaps(centre: f64, width: f64, edges: &[f64]) -> Vec<(usize, f64)> {
    let (lo, hi) = (centre - 0.5 * width, centre + 0.5 * width);
    (0..edges.len() - 1)
        .filter_map(|b| {
            let overlap = (hi.min(edges[b + 1]) - lo.max(edges[b])).max(0.0);
            (overlap > 0.0).then_some((b, overlap / width))
        })
        .collect()
}
