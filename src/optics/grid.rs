//! The grid function F: the yarn's BSSRDF tabulated by a photon walk in the straight cylinder
//! (`docs/METHOD.md`, items 4 and "Normalisation of `F`").
//!
//! # Layout
//!
//! `F[e][θ_l][φ_l][θ_v][φ_v][Δu][Δv][c]`, row-major, `f32`, 1/(mm² sr), with
//!
//! - e: where light enters around the section. A round yarn is alike seen from every point of
//!   its surface, so it has one entry cell (and its F is the 7-D one of the paper). A flattened
//!   yarn (ellipse or lens) is not: its F has `du / 4` entry cells, the cells
//!   `[e/du, (e+1)/du)` of the quarter `u ∈ [0, ¼)` of the perimeter from the top to a side
//!   (L2's cells there). The section's two mirror lines give the rest ([`entry_symmetry`]): turning it half round (`u + ½`) changes nothing in the
//!   entry and exit frames, and mirroring it across its height (`−u`) flips φ_l, φ_v and Δu.
//! - θ_l, φ_l: the incident direction ω_l (toward the light) in the entry point's frame, as
//!   cells: θ_l ∈ [0, 90°] in `theta_l` equal steps, φ_l ∈ [0°, 360°) from the axis x toward y
//!   in `phi_l` equal steps. Photons of a cell arrive cosine-weighted over the cell, so F holds
//!   the cell's average, and the grid is reciprocal when the exit-direction cells are the same.
//! - θ_v, φ_v: the exit direction in the exit point's frame, cells as for ω_l.
//! - Δu: the exit point's angle about the axis from the entry point, as a fraction of the
//!   circumference (increasing along x × z, the geometry module's u), in `du` cells of width
//!   `h = 1/du` **centred** on the offsets `k h`, `k = −du/2 … du/2 − 1` (periodic). F at offset
//!   `k` is not the mean over the offsets in its cell but the mean from an entry cell of width
//!   `h` to the exit cell `k` cells around it: each exit is tallied at the two offsets either
//!   side of its Δu with weights linear in the distance (a tent of half-width `h`, the
//!   distribution of the offset between two points drawn uniformly from cells `k` apart). That
//!   is the kernel between L2's cells exactly ([`crate::light::subsurface`]), where a histogram
//!   of Δu is exact only for a density flat within each bin: F peaks at Δu = 0 in a width
//!   below one cell, and its histogram made L2 5–8 % too dark on a straight yarn
//!   (`docs/bench/bias.md`). A flattened yarn's entries are drawn uniformly in their entry
//!   cell, so its exits are tallied by the exit's own cell, which is the same mean.
//! - Δv ∈ [−V, V] mm along the axis, `dv` equal steps. V is the |Δv| within which all but
//!   `dv_energy_tail` (default 10⁻³) of the light leaving under Lambertian incidence exits,
//!   found by a pilot walk; what leaves beyond V is tallied per incident cell as
//!   `outside_support`.
//! - c: RGB channel.
//!
//! Light that crosses the yarn without scattering is not in F: it is the incident beam going
//! on (a delta in direction that bins would smear into a diffuse glow), which the renderer
//! already carries as the `exp(−τL)` of the shadow rays behind it. It is tallied per incident
//! cell as `unscattered`; counting it in F made the bake 17–62 % brighter than the volumetric
//! reference (`CHANGELOG.md`).
//!
//! Bins are normalised by their exact measure: area 2πr ΔU ΔV mm² times the projected solid
//! angle ½ Δφ (sin²θ₁ − sin²θ₀) of the exit cell. Per incident cell, the binned energy plus
//! `outside_support`, `unscattered`, `specular` and `absorbed` is 1 (a test, not an assumption).

use super::medium::Medium;
use super::shape::{Shape, ShapeError};
use super::walker::{Launch, Walker, add_scaled, stream_rng};
use crate::weave::Section;
use glam::DVec3;
use rand::Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::f64::consts::{FRAC_PI_2, TAU};
use thiserror::Error;

/// Grid sizes of F and the tail that sets its Δv range.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct GridSpec {
    /// Incident polar cells θ_l over `[0, π/2)`.
    pub theta_l: usize,
    /// Incident azimuth cells φ_l over `[0, 2π)`.
    pub phi_l: usize,
    /// Exit polar cells θ_v over `[0, π/2)`.
    pub theta_v: usize,
    /// Exit azimuth cells φ_v over `[0, 2π)`.
    pub phi_v: usize,
    /// Cells of Δu around the circumference.
    pub du: usize,
    /// Cells of Δv along the axis, over `[−V, V]`.
    pub dv: usize,
    /// Fraction of the exiting energy allowed to fall beyond ±V along the axis.
    pub dv_energy_tail: f64,
}

impl Default for GridSpec {
    /// The paper's 16 × 16 incident directions; exit directions 4 × 8 and positions 16 × 16.
    fn default() -> Self {
        Self {
            theta_l: 16,
            phi_l: 16,
            theta_v: 4,
            phi_v: 8,
            du: 16,
            dv: 16,
            dv_energy_tail: 1e-3,
        }
    }
}

/// The most cells on any one axis of F: 64× the paper's 16, and a bound a file's header
/// cannot exceed, so that no allocation follows from a forged size.
pub const MAX_AXIS_CELLS: usize = 1024;

/// The most bins of F (all axes and the 3 channels): 10× the default grid's 6.3 M; F and its
/// standard error then take at most 512 MiB.
pub const MAX_GRID_BINS: u64 = 1 << 26;

/// Everything that determines a baked F: a file made with other parameters is another F.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct BssrdfParams {
    /// The yarn's scattering medium.
    pub medium: Medium,
    /// Yarn (cylinder) radius, mm; for a flattened section, the radius of the circle of its
    /// perimeter (F's Δu is a fraction of the perimeter, and its bins' areas follow from it).
    pub radius_mm: f64,
    /// The section of a flattened yarn (an ellipse or a lens); `None` for the round cylinder
    /// of `radius_mm`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub section: Option<Section>,
    /// F's grid sizes.
    pub grid: GridSpec,
    /// Photons launched per incident cell.
    pub photons_per_direction: u64,
    /// Seed of the photons' random streams.
    pub seed: u64,
    /// F leaves out the light that scattered exactly once (it holds the light of two events
    /// or more): the bake computes the sun's single scattering in each yarn's own bent
    /// geometry instead (`light::single_scatter`) and gathers only the rest with F. `false`
    /// (F holds every scattered exit) is left out of the serialised parameters, so the files
    /// of every F from before keep their keys.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub multiple_only: bool,
}

/// Why F could not be baked.
#[derive(Debug, Error, PartialEq)]
pub enum GridError {
    /// The yarn radius (held, mm) is not a finite number > 0.
    #[error("yarn radius must be a finite number > 0 mm, got {0}")]
    Radius(f64),
    /// A grid axis has fewer cells than it needs.
    #[error("grid size {axis} must be at least {min}, got {got}")]
    Size {
        /// The axis's name.
        axis: &'static str,
        /// The fewest cells it needs.
        min: usize,
        /// The cells given.
        got: usize,
    },
    /// A grid axis has more cells than any F needs.
    #[error("grid size {axis} is {got}, above the limit of {max}")]
    AxisTooLarge {
        /// The axis's name.
        axis: &'static str,
        /// The most cells it may have.
        max: usize,
        /// The cells given.
        got: usize,
    },
    /// The grid would have more bins (the count held) than [`MAX_GRID_BINS`].
    #[error("grid of {0} bins is too large (the limit is {MAX_GRID_BINS})")]
    TooLarge(u128),
    /// The Δv energy tail (held) is outside (0, 1).
    #[error("Δv energy tail must lie in (0, 1), got {0}")]
    Tail(f64),
    /// Fewer than 2 photons per direction (the count held): no standard error.
    #[error("photons per direction must be at least 2 (for a standard error), got {0}")]
    Photons(u64),
    /// The flattened section is not a body F can be baked in.
    #[error("yarn section: {0}")]
    Section(#[from] ShapeError),
    /// The flattened section's perimeter is not `2π · radius_mm` (perimeter and radius held).
    #[error("radius_mm {1} is not the flattened section's perimeter {0} mm over 2π")]
    Perimeter(f64, f64),
    /// A flattened section's Δu cells (held) are not a multiple of 4, so its entry cells
    /// (the cells around the yarn in a quarter of the perimeter) are not whole cells.
    #[error("a flattened yarn's du must be a multiple of 4, got {0}")]
    EntryCells(usize),
}

/// Photons per incident cell of the default bake: the knee of the error chart in
/// `docs/bench/optics.md` — below it the bake's time is mostly fixed cost, above it time grows
/// with the photons while the error falls only as their square root.
pub const DEFAULT_PHOTONS_PER_DIRECTION: u64 = 1 << 14;

/// Photons of the pilot walk that sets the Δv range.
pub const PILOT_PHOTONS: u64 = 1 << 16;

impl BssrdfParams {
    /// The paper's yarn as this project models it: radius 0.2 mm, τ = 4 /mm (optical radius
    /// 0.8), isotropic, index-matched, a red yarn's albedo.
    pub fn paper_yarn() -> Self {
        Self {
            medium: Medium::new(4.0, [0.95, 0.4, 0.3], 0.0, None).expect("valid constants"),
            radius_mm: 0.2,
            section: None,
            grid: GridSpec::default(),
            photons_per_direction: DEFAULT_PHOTONS_PER_DIRECTION,
            seed: 1,
            multiple_only: false,
        }
    }

    /// The defaults for a yarn of `material` and radius `radius_mm`.
    pub fn for_material(
        material: &crate::weave::Material,
        radius_mm: f64,
    ) -> Result<Self, super::MediumError> {
        Ok(Self {
            medium: Medium::try_from(material)?,
            radius_mm,
            ..Self::paper_yarn()
        })
    }

    /// The defaults for a yarn of `material` and cross-section `section`: the round F of a
    /// circle, the F of the flattened cylinder otherwise.
    pub fn for_section(
        material: &crate::weave::Material,
        section: &Section,
    ) -> Result<Self, super::MediumError> {
        // A circle keeps its radius exactly (2πr / 2π need not give r back to the bit).
        Ok(Self::for_material(material, section.half_width())?.with_section(*section))
    }

    /// `self` for the flattened `section`, its radius that of the circle of its perimeter.
    pub fn with_section(self, section: Section) -> Self {
        let perimeter = crate::geometry::section::Profile::new(&section).perimeter();
        Self {
            radius_mm: section.round_radius().unwrap_or(perimeter / TAU),
            section: section.round_radius().is_none().then_some(section),
            ..self
        }
    }

    /// The body the photons walk in.
    pub fn shape(&self) -> Result<Shape, GridError> {
        match &self.section {
            None => Shape::cylinder(self.radius_mm).map_err(|_| GridError::Radius(self.radius_mm)),
            Some(section) => Ok(Shape::flattened(section)?),
        }
    }

    /// Entry cells of F: 1 for a round yarn, the `du / 4` cells around a quarter of the
    /// perimeter for a flattened one (module docs).
    pub fn entry_cells(&self) -> usize {
        if self.section.is_some() {
            self.grid.du / 4
        } else {
            1
        }
    }

    /// How many values F of these parameters holds (every cell of every axis, and the three
    /// channels), without overflow for any sizes.
    pub fn values(&self) -> u128 {
        let g = &self.grid;
        [
            self.entry_cells(),
            g.theta_l,
            g.phi_l,
            g.theta_v,
            g.phi_v,
            g.du,
            g.dv,
            3,
        ]
        .iter()
        .map(|&n| n as u128)
        .product()
    }

    /// Refuses sizes that cannot make a grid.
    pub fn validate(&self) -> Result<(), GridError> {
        if !(self.radius_mm.is_finite() && self.radius_mm > 0.0) {
            return Err(GridError::Radius(self.radius_mm));
        }
        if let Some(section) = &self.section {
            let perimeter = self.shape()?.perimeter_mm().expect("a cylinder");
            if (perimeter - TAU * self.radius_mm).abs() > 1e-9 * perimeter {
                return Err(GridError::Perimeter(perimeter, self.radius_mm));
            }
            if self.grid.du % 4 != 0 {
                return Err(GridError::EntryCells(self.grid.du));
            }
            debug_assert!(section.round_radius().is_none());
        }
        let g = &self.grid;
        // Δu needs an even count so its bin edges mirror about 0 (reciprocity maps Δ to −Δ).
        for (axis, min, got) in [
            ("theta_l", 1, g.theta_l),
            ("phi_l", 1, g.phi_l),
            ("theta_v", 1, g.theta_v),
            ("phi_v", 1, g.phi_v),
            ("du", 2, g.du),
            ("dv", 1, g.dv),
        ] {
            if got < min {
                return Err(GridError::Size { axis, min, got });
            }
            if got > MAX_AXIS_CELLS {
                let max = MAX_AXIS_CELLS;
                return Err(GridError::AxisTooLarge { axis, max, got });
            }
        }
        let bins = self.values();
        if bins > MAX_GRID_BINS as u128 {
            return Err(GridError::TooLarge(bins));
        }
        if !(g.dv_energy_tail > 0.0 && g.dv_energy_tail < 1.0) {
            return Err(GridError::Tail(g.dv_energy_tail));
        }
        if self.photons_per_direction < 2 {
            return Err(GridError::Photons(self.photons_per_direction));
        }
        Ok(())
    }
}

#[cfg(test)]
impl BssrdfParams {
    /// The smallest valid F (one incident and one exit direction, 2 × 2 positions, 10 photons):
    /// for tests of what holds or stores F, not of F itself.
    pub(crate) fn smallest(seed: u64) -> Self {
        Self {
            medium: crate::optics::Medium::new(4.0, [0.9, 0.5, 0.2], 0.0, Some(1.4)).unwrap(),
            radius_mm: 0.2,
            section: None,
            grid: GridSpec {
                theta_l: 1,
                phi_l: 1,
                theta_v: 1,
                phi_v: 1,
                du: 2,
                dv: 2,
                dv_energy_tail: 1e-3,
            },
            photons_per_direction: 10,
            seed,
            multiple_only: false,
        }
    }
}

/// Bin edges of F's axes (radians, fractions of the circumference, mm).
#[derive(Clone, Debug, PartialEq)]
pub struct Axes {
    /// θ_l edges, radians.
    pub theta_l: Vec<f64>,
    /// φ_l edges, radians.
    pub phi_l: Vec<f64>,
    /// θ_v edges, radians.
    pub theta_v: Vec<f64>,
    /// φ_v edges, radians.
    pub phi_v: Vec<f64>,
    /// Δu edges, fractions of the circumference.
    pub du: Vec<f64>,
    /// Δv edges, mm.
    pub dv: Vec<f64>,
}

fn edges(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..=n)
        .map(|i| lo + (hi - lo) * i as f64 / n as f64)
        .collect()
}

/// The Δu cells' edges: `du` cells of width `1/du` centred on the offsets `k/du` (module docs).
fn du_edges(du: usize) -> Vec<f64> {
    let half = 0.5 / du as f64;
    edges(-0.5 - half, 0.5 - half, du)
}

/// F's Δu cell of the offset of `offset` cells around the yarn (`round(Δu · du)`, periodic), as
/// an index `0..du` (offset `−du/2` first): where F holds the kernel between two of L2's cells
/// that far apart.
#[inline]
pub fn du_cell(offset: i64, du: usize) -> usize {
    (offset + du as i64 / 2).rem_euclid(du as i64) as usize
}

/// The two Δu cells a scattered exit at `delta_u` is tallied in and their weights: the tent
/// of half-width one cell about each offset `k/du` (module docs).
#[inline]
fn du_tent(delta_u: f64, du: usize) -> [(usize, f64); 2] {
    let t = delta_u * du as f64;
    let below = t.floor();
    let w = t - below;
    [
        (du_cell(below as i64, du), 1.0 - w),
        (du_cell(below as i64 + 1, du), w),
    ]
}

/// The Δu cells a scattered exit `delta_u` from its entry is tallied in, with their shares
/// (module docs): for a flattened yarn, entering at `u` in its entry cell `cell`, the exit's
/// own cell (the second share is 0); for a round one (`entry` none), the tent about the
/// offsets either side.
#[inline]
fn du_shares(entry: Option<(usize, f64)>, delta_u: f64, du: usize) -> [(usize, f64); 2] {
    match entry {
        Some((cell, u)) => {
            let exit = ((u + delta_u) * du as f64).floor() as i64;
            let around = du_cell(exit - cell as i64, du);
            [(around, 1.0), (around, 0.0)]
        }
        None => du_tent(delta_u, du),
    }
}

impl Axes {
    /// The bin edges of `grid`, with Δv over `[−dv_max_mm, dv_max_mm]`.
    pub fn new(grid: &GridSpec, dv_max_mm: f64) -> Self {
        Self {
            theta_l: edges(0.0, FRAC_PI_2, grid.theta_l),
            phi_l: edges(0.0, TAU, grid.phi_l),
            theta_v: edges(0.0, FRAC_PI_2, grid.theta_v),
            phi_v: edges(0.0, TAU, grid.phi_v),
            du: du_edges(grid.du),
            dv: edges(-dv_max_mm, dv_max_mm, grid.dv),
        }
    }
}

/// Projected solid angle ∫cos θ dω of the direction cell [θ0, θ1] × [φ0, φ1].
pub fn projected_solid_angle(theta: [f64; 2], phi: [f64; 2]) -> f64 {
    0.5 * (phi[1] - phi[0]) * (theta[1].sin().powi(2) - theta[0].sin().powi(2))
}

/// F and what else each incident cell's photons did.
#[derive(Clone, Debug, PartialEq)]
pub struct BssrdfGrid {
    /// The parameters F was baked with.
    pub params: BssrdfParams,
    /// Half-width V of the Δv range, mm.
    pub dv_max_mm: f64,
    /// F, laid out as the module docs say, 1/(mm² sr).
    pub f: Vec<f32>,
    /// Standard error of each F value.
    pub f_se: Vec<f32>,
    /// Per incident cell `[e][θ_l][φ_l][c]`: light leaving by the lit half (|Δu| ≤ ¼) …
    pub reflected: Vec<f64>,
    /// … and by the far half (|Δu| > ¼) of the circumference, both in or beyond the support.
    pub transmitted: Vec<f64>,
    /// Light absorbed inside the yarn, per incident cell.
    pub absorbed: Vec<f64>,
    /// Light leaving beyond ±V after scattering (part of reflected + transmitted, not in F).
    pub outside_support: Vec<f64>,
    /// Light leaving without a scattering event, anywhere (part of reflected + transmitted,
    /// not in F: see the module docs).
    pub unscattered: Vec<f64>,
    /// Per incident cell `[e][θ_l][φ_l]`: reflected specularly at entry (refractive boundary).
    pub specular: Vec<f64>,
}

/// Per-cell results of the bake, before they are laid into the grid.
struct CellResult {
    f: Vec<f32>,
    f_se: Vec<f32>,
    reflected: [f64; 3],
    transmitted: [f64; 3],
    absorbed: [f64; 3],
    outside: [f64; 3],
    unscattered: [f64; 3],
    specular: f64,
    simulated_events: u64,
}

/// What a bake cost.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BakeStats {
    /// Photons walked, the pilot included.
    pub photons: u64,
    /// Scattering events simulated, the pilot included.
    pub simulated_events: u64,
}

impl BssrdfGrid {
    /// Dimensions of F at one entry cell: `[θ_l, φ_l, θ_v, φ_v, Δu, Δv, channel]`.
    pub fn dims(&self) -> [usize; 7] {
        dims(&self.params.grid)
    }

    /// Entry cells of F ([`BssrdfParams::entry_cells`]).
    pub fn entry_cells(&self) -> usize {
        self.params.entry_cells()
    }

    /// F's values at entry cell `entry`, laid out `[θ_l][φ_l][θ_v][φ_v][Δu][Δv][c]`.
    pub fn entry_values(&self, entry: usize) -> &[f32] {
        let n = self.dims().iter().product::<usize>();
        &self.f[entry * n..(entry + 1) * n]
    }

    /// F's bin edges.
    pub fn axes(&self) -> Axes {
        Axes::new(&self.params.grid, self.dv_max_mm)
    }

    /// Flat index of F's value at the given cell indices (of entry cell 0).
    pub fn index(&self, cell: [usize; 7]) -> usize {
        self.index_at(0, cell)
    }

    /// Flat index of F's value at entry cell `entry` and the given cell indices.
    pub fn index_at(&self, entry: usize, cell: [usize; 7]) -> usize {
        let d = self.dims();
        debug_assert!(entry < self.entry_cells());
        cell.iter().zip(d).fold(entry, |acc, (&i, n)| {
            debug_assert!(i < n);
            acc * n + i
        })
    }

    /// ∫ F cos θ_v dA dω over the exit bins of incident cell (θ_l, φ_l), per channel (entry
    /// cell 0).
    pub fn exit_integral(&self, theta_l: usize, phi_l: usize) -> [f64; 3] {
        self.exit_integral_at(0, theta_l, phi_l)
    }

    /// [`exit_integral`](Self::exit_integral) at entry cell `entry`.
    pub fn exit_integral_at(&self, entry: usize, theta_l: usize, phi_l: usize) -> [f64; 3] {
        let axes = self.axes();
        let d = self.dims();
        let area = self.bin_area_mm2();
        let mut total = [0.0; 3];
        for a in 0..d[2] {
            for b in 0..d[3] {
                let proj = projected_solid_angle(
                    [axes.theta_v[a], axes.theta_v[a + 1]],
                    [axes.phi_v[b], axes.phi_v[b + 1]],
                );
                for p in 0..d[4] {
                    for q in 0..d[5] {
                        for (c, t) in total.iter_mut().enumerate() {
                            let v = self.f[self.index_at(entry, [theta_l, phi_l, a, b, p, q, c])];
                            *t += f64::from(v) * area * proj;
                        }
                    }
                }
            }
        }
        total
    }

    /// What became of the light entering entry cell `entry` through incident cell
    /// `(theta_l, phi_l)`, per channel: [`exit_integral_at`](Self::exit_integral_at) plus what
    /// left beyond the support or unscattered, was absorbed or reflected at entry. Energy
    /// conservation makes it 1, up to F's `f32` rounding.
    pub fn energy_at(&self, entry: usize, theta_l: usize, phi_l: usize) -> [f64; 3] {
        let g = &self.params.grid;
        let cell = (entry * g.theta_l + theta_l) * g.phi_l + phi_l;
        let integral = self.exit_integral_at(entry, theta_l, phi_l);
        std::array::from_fn(|c| {
            let k = cell * 3 + c;
            integral[c]
                + self.outside_support[k]
                + self.unscattered[k]
                + self.absorbed[k]
                + self.specular[cell]
        })
    }

    /// F, 1/(mm² sr) per channel, of the cells holding incident direction `omega_l` (entry
    /// frame), exit position `delta` = (Δu, Δv) and exit direction `omega_v` (exit frame), both
    /// directions unit and outward; zero beyond the Δv support. Nearest cell, no interpolation.
    /// Light enters at `u = 0` (on a round yarn every entry is alike).
    pub fn lookup(&self, omega_l: DVec3, delta: [f64; 2], omega_v: DVec3) -> [f32; 3] {
        self.lookup_at(0.0, omega_l, delta, omega_v)
    }

    /// [`lookup`](Self::lookup) for light entering at `u_entry` around the section.
    pub fn lookup_at(
        &self,
        u_entry: f64,
        omega_l: DVec3,
        delta: [f64; 2],
        omega_v: DVec3,
    ) -> [f32; 3] {
        let g = &self.params.grid;
        if delta[1].abs() > self.dv_max_mm || omega_l.z <= 0.0 || omega_v.z <= 0.0 {
            return [0.0; 3];
        }
        let (entry, mirrored) = self.entry_cell(u_entry);
        let flip = |d: DVec3| {
            if mirrored {
                DVec3::new(d.x, -d.y, d.z)
            } else {
                d
            }
        };
        let (tl, pl) = polar_azimuth(flip(omega_l));
        let (tv, pv) = polar_azimuth(flip(omega_v));
        // Δu is periodic: the nearest offset's cell.
        let du = if mirrored { -delta[0] } else { delta[0] };
        let cell = [
            bin(tl, 0.0, FRAC_PI_2, g.theta_l),
            bin(pl, 0.0, TAU, g.phi_l),
            bin(tv, 0.0, FRAC_PI_2, g.theta_v),
            bin(pv, 0.0, TAU, g.phi_v),
            du_cell((du * g.du as f64).round() as i64, g.du),
            bin(delta[1], -self.dv_max_mm, self.dv_max_mm, g.dv),
            0,
        ];
        let k = self.index_at(entry, cell);
        [self.f[k], self.f[k + 1], self.f[k + 2]]
    }

    /// F's stored entry cell of light entering at `u_entry`, and whether that entry is the
    /// mirror image of `u_entry`'s ([`entry_symmetry`]); `(0, false)` on a round yarn.
    fn entry_cell(&self, u_entry: f64) -> (usize, bool) {
        if self.entry_cells() == 1 {
            return (0, false);
        }
        let EntrySymmetry {
            quarter_u,
            mirrored,
        } = entry_symmetry(u_entry);
        let e = (quarter_u * self.params.grid.du as f64) as usize;
        (e.min(self.entry_cells() - 1), mirrored)
    }

    /// Index into the per-cell tallies (`unscattered`, `absorbed`, …: `[e][θ_l][φ_l]`, times 3
    /// for the per-channel ones) of light entering at `u_entry` around the section through
    /// incident cell `incident` (θ_l index × φ_l cells + φ_l index, in the entry's own frame),
    /// mapped onto F's stored quarter by the section's symmetry.
    pub fn tally_cell(&self, u_entry: f64, incident: usize) -> usize {
        let g = &self.params.grid;
        if self.entry_cells() == 1 {
            return incident;
        }
        let (e, mirrored) = self.entry_cell(u_entry);
        let (it, ip) = (incident / g.phi_l, incident % g.phi_l);
        let ip = if mirrored { g.phi_l - 1 - ip } else { ip };
        (e * g.theta_l + it) * g.phi_l + ip
    }

    /// Surface area of one (Δu, Δv) bin, mm².
    pub fn bin_area_mm2(&self) -> f64 {
        let g = &self.params.grid;
        TAU * self.params.radius_mm / g.du as f64 * (2.0 * self.dv_max_mm / g.dv as f64)
    }

    /// Bakes F for `params`, calling `progress` once per finished incident cell. Cells run in
    /// parallel on the current rayon pool, each on its own random streams, so the result is
    /// bit-identical for any thread count.
    pub fn bake(
        params: &BssrdfParams,
        progress: impl Fn() + Sync,
    ) -> Result<(Self, BakeStats), GridError> {
        params.validate()?;
        let walker = Walker::new(params.shape()?, params.medium);
        let (dv_max_mm, pilot_events) = dv_support(&walker, params);
        let axes = Axes::new(&params.grid, dv_max_mm);
        let g = params.grid;
        let cells: Vec<CellResult> = (0..params.entry_cells() * g.theta_l * g.phi_l)
            .into_par_iter()
            .map(|cell| {
                let r = bake_cell(&walker, params, &axes, cell);
                progress();
                r
            })
            .collect();
        let mut grid = BssrdfGrid {
            params: *params,
            dv_max_mm,
            f: Vec::with_capacity(cells.len() * cells[0].f.len()),
            f_se: Vec::with_capacity(cells.len() * cells[0].f.len()),
            reflected: Vec::new(),
            transmitted: Vec::new(),
            absorbed: Vec::new(),
            outside_support: Vec::new(),
            unscattered: Vec::new(),
            specular: Vec::new(),
        };
        let mut stats = BakeStats {
            photons: PILOT_PHOTONS + params.photons_per_direction * cells.len() as u64,
            simulated_events: pilot_events,
        };
        for c in cells {
            stats.simulated_events += c.simulated_events;
            grid.f.extend_from_slice(&c.f);
            grid.f_se.extend_from_slice(&c.f_se);
            grid.reflected.extend_from_slice(&c.reflected);
            grid.transmitted.extend_from_slice(&c.transmitted);
            grid.absorbed.extend_from_slice(&c.absorbed);
            grid.outside_support.extend_from_slice(&c.outside);
            grid.unscattered.extend_from_slice(&c.unscattered);
            grid.specular.push(c.specular);
        }
        Ok((grid, stats))
    }
}

/// The Δv half-width V, mm, that [`BssrdfGrid::bake`] picks for `params` by its pilot walk.
pub fn dv_max_mm(params: &BssrdfParams) -> Result<f64, GridError> {
    params.validate()?;
    Ok(dv_support(&Walker::new(params.shape()?, params.medium), params).0)
}

/// F of incident cell `cell` (= (entry cell × θ_l cells + θ_l index) × φ_l cells + φ_l index)
/// alone, laid out
/// `[θ_v][φ_v][Δu][Δv][c]`, bit for bit what [`BssrdfGrid::bake`] stores for it: for
/// convergence studies that need many photons in a few cells.
pub fn bake_incident_cell(
    params: &BssrdfParams,
    dv_max_mm: f64,
    cell: usize,
) -> Result<Vec<f32>, GridError> {
    params.validate()?;
    let walker = Walker::new(params.shape()?, params.medium);
    let axes = Axes::new(&params.grid, dv_max_mm);
    Ok(bake_cell(&walker, params, &axes, cell).f)
}

/// Where an entry at `u` falls in F's stored quarter, by the section's symmetry.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EntrySymmetry {
    /// The equivalent entry's `u`, in `[0, ¼]`.
    pub quarter_u: f64,
    /// Whether the equivalent entry is the mirror image (across the section's height) of
    /// `u`'s: then φ_l, φ_v and Δu change sign.
    pub mirrored: bool,
}

/// The entry in `[0, ¼]` equivalent to one at `u` on a section symmetric about both its axes:
/// `u + ½` is the same entry turned half round (a rotation, so frames and Δu are unchanged);
/// `½ − u` its mirror image across the width and `−u` across the height (both reflections:
/// y of every frame and Δu flip).
pub fn entry_symmetry(u: f64) -> EntrySymmetry {
    let half = u.rem_euclid(0.5);
    if half <= 0.25 {
        EntrySymmetry {
            quarter_u: half,
            mirrored: false,
        }
    } else {
        EntrySymmetry {
            quarter_u: 0.5 - half,
            mirrored: true,
        }
    }
}

fn dims(g: &GridSpec) -> [usize; 7] {
    [g.theta_l, g.phi_l, g.theta_v, g.phi_v, g.du, g.dv, 3]
}

/// Random stream of chunk `chunk` of incident cell `cell`; the pilot uses cell index u32::MAX.
fn cell_stream(cell: usize, chunk: u64) -> u64 {
    ((cell as u64) << 32) | chunk
}

/// V: the |Δv| within which all but `dv_energy_tail` of the scattered light leaving under
/// Lambertian incidence exits (channels summed; unscattered light is not in F), from a pilot walk on its own random stream; and the
/// scattering events the pilot simulated.
fn dv_support(walker: &Walker, params: &BssrdfParams) -> (f64, u64) {
    let mut events = 0u64;
    let mut exits: Vec<(f64, f64)> = Vec::new();
    let mut rng = stream_rng(params.seed, cell_stream(u32::MAX as usize, 0));
    let launch = Launch::lambertian();
    let flattened = params.section.is_some();
    for _ in 0..PILOT_PHOTONS {
        // A flattened yarn's entries spread over the stored quarter of its perimeter.
        let entry = walker.shape().entry_at(if flattened {
            0.25 * rng.random::<f64>()
        } else {
            0.0
        });
        let omega = launch.sample(&mut rng);
        let fate = walker.walk_from(&entry, omega, &mut rng, |e| {
            if e.events > 0 {
                exits.push((e.delta[1].abs(), e.weight.iter().sum()));
            }
        });
        events += u64::from(fate.simulated_events);
    }
    exits.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = exits.iter().map(|e| e.1).sum();
    let fallback = params.radius_mm;
    if total <= 0.0 {
        return (fallback, events);
    }
    let keep = (1.0 - params.grid.dv_energy_tail) * total;
    let mut cumulative = 0.0;
    for &(dv, w) in &exits {
        cumulative += w;
        if cumulative >= keep {
            // A support narrower than a hundredth of the radius would make bins of no width.
            return (dv.max(0.01 * params.radius_mm), events);
        }
    }
    (
        exits
            .last()
            .map_or(fallback, |e| e.0.max(0.01 * params.radius_mm)),
        events,
    )
}

/// Polar angle from z and azimuth in [0, 2π) from x toward y of unit `d`.
#[inline]
fn polar_azimuth(d: DVec3) -> (f64, f64) {
    (d.x.hypot(d.y).atan2(d.z), d.y.atan2(d.x).rem_euclid(TAU))
}

/// Index of `x` among equal bins of [lo, hi) (`n` of them), clamped into range.
#[inline]
fn bin(x: f64, lo: f64, hi: f64, n: usize) -> usize {
    let i = ((x - lo) / (hi - lo) * n as f64) as isize;
    i.clamp(0, n as isize - 1) as usize
}

fn bake_cell(walker: &Walker, params: &BssrdfParams, axes: &Axes, cell: usize) -> CellResult {
    let g = params.grid;
    let (entry_cell, incident) = (cell / (g.theta_l * g.phi_l), cell % (g.theta_l * g.phi_l));
    let (it, ip) = (incident / g.phi_l, incident % g.phi_l);
    let flattened = params.section.is_some();
    // A round yarn's entries are all the one world-frame entry.
    let round_entry = walker.shape().entry_at(0.0);
    let launch = Launch::cosine_cell(
        [axes.theta_l[it], axes.theta_l[it + 1]],
        [axes.phi_l[ip], axes.phi_l[ip + 1]],
    );
    let bins = g.theta_v * g.phi_v * g.du * g.dv;
    let mut sum = vec![0.0f64; bins * 3];
    let mut sum_sq = vec![0.0f64; bins * 3];
    let (mut reflected, mut transmitted, mut absorbed, mut outside, mut unscattered) =
        ([0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3], [0.0; 3]);
    let mut specular = 0.0;
    let mut simulated_events = 0u64;
    let v = axes.dv[g.dv];
    let n = params.photons_per_direction;
    for chunk in 0..n.div_ceil(super::walker::CHUNK_PHOTONS) {
        let mut rng = stream_rng(params.seed, cell_stream(cell, chunk));
        let photons = super::walker::CHUNK_PHOTONS.min(n - chunk * super::walker::CHUNK_PHOTONS);
        for _ in 0..photons {
            // Entries uniform in arc length over the entry cell, so F holds the cell's mean.
            let u_entry =
                flattened.then(|| (entry_cell as f64 + rng.random::<f64>()) / g.du as f64);
            let entry = u_entry.map_or(round_entry, |u| walker.shape().entry_at(u));
            let omega = launch.sample(&mut rng);
            let fate = walker.walk_from(&entry, omega, &mut rng, |e| {
                let side = if e.delta[0].abs() <= 0.25 {
                    &mut reflected
                } else {
                    &mut transmitted
                };
                add_scaled(side, &e.weight, 1.0);
                if e.events == 0 {
                    add_scaled(&mut unscattered, &e.weight, 1.0);
                    return;
                }
                if e.events == 1 && params.multiple_only {
                    return;
                }
                if e.delta[1].abs() > v {
                    add_scaled(&mut outside, &e.weight, 1.0);
                    return;
                }
                let (theta, phi) = polar_azimuth(e.dir_local);
                let a = bin(theta, 0.0, FRAC_PI_2, g.theta_v);
                let b = bin(phi, 0.0, TAU, g.phi_v);
                let q = bin(e.delta[1], -v, v, g.dv);
                let entered = u_entry.map(|u| (entry_cell, u));
                for (p, share) in du_shares(entered, e.delta[0], g.du) {
                    if share == 0.0 {
                        continue;
                    }
                    let k = (((a * g.phi_v + b) * g.du + p) * g.dv + q) * 3;
                    for c in 0..3 {
                        let w = share * e.weight[c];
                        sum[k + c] += w;
                        sum_sq[k + c] += w * w;
                    }
                }
            });
            specular += fate.specular;
            simulated_events += u64::from(fate.simulated_events);
            add_scaled(&mut absorbed, &fate.absorbed, 1.0);
        }
    }
    let nf = n as f64;
    let area = TAU * params.radius_mm / g.du as f64 * (2.0 * v / g.dv as f64);
    let mut f = vec![0.0f32; bins * 3];
    let mut f_se = vec![0.0f32; bins * 3];
    for a in 0..g.theta_v {
        for b in 0..g.phi_v {
            let proj = projected_solid_angle(
                [axes.theta_v[a], axes.theta_v[a + 1]],
                [axes.phi_v[b], axes.phi_v[b + 1]],
            );
            let scale = 1.0 / (nf * area * proj);
            let start = (a * g.phi_v + b) * g.du * g.dv * 3;
            for k in start..start + g.du * g.dv * 3 {
                let mean = sum[k] / nf;
                let var = (sum_sq[k] / nf - mean * mean).max(0.0);
                f[k] = (sum[k] * scale) as f32;
                f_se[k] = ((var / (nf - 1.0)).sqrt() * nf * scale) as f32;
            }
        }
    }
    let per_photon = |x: [f64; 3]| x.map(|v| v / nf);
    CellResult {
        f,
        f_se,
        reflected: per_photon(reflected),
        transmitted: per_photon(transmitted),
        absorbed: per_photon(absorbed),
        outside: per_photon(outside),
        unscattered: per_photon(unscattered),
        specular: specular / nf,
        simulated_events,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The tent keeps an exit's weight and its mean offset: shares sum to 1 and average to
    /// Δu, an exit at an offset lands wholly in that offset's cell, one half-way between two
    /// offsets half in each, and Δu is periodic.
    #[test]
    fn the_tent_splits_an_exit_between_the_offsets_either_side() {
        let du = 16;
        let offset_of = |cell: usize| (cell as f64 - (du / 2) as f64) / du as f64;
        for delta_u in [-0.5, -0.31, -0.03125, 0.0, 0.01, 0.2, 0.4999] {
            let shares = du_tent(delta_u, du);
            assert!((shares[0].1 + shares[1].1 - 1.0).abs() < 1e-12);
            // The upper offset may wrap to −½: unwrap it to compare means.
            let offsets = shares.map(|(c, w)| {
                let o = offset_of(c);
                (if o < delta_u - 0.25 { o + 1.0 } else { o }, w)
            });
            let mean: f64 = offsets.iter().map(|(o, w)| o * w).sum();
            assert!((mean - delta_u).abs() < 1e-12, "{delta_u}: {shares:?}");
        }
        assert_eq!(du_tent(0.0, du)[0], (du / 2, 1.0));
        assert_eq!(du_tent(2.0 / 16.0, du)[0], (du / 2 + 2, 1.0));
        let half = du_tent(0.5 / 16.0, du);
        assert_eq!(half, [(du / 2, 0.5), (du / 2 + 1, 0.5)]);
        assert_eq!(du_tent(-0.5, du)[0], (0, 1.0));
        assert_eq!(du_tent(0.5, du)[0], (0, 1.0));
        assert_eq!(du_edges(4), vec![-0.625, -0.375, -0.125, 0.125, 0.375]);
    }
}
