//! F's own error against photons and time: F of the scene's first yarn, baked whole
//! with N photons per incident direction, against a reference F of 100× the default photons on
//! a few incident cells.
//!
//! # The norm
//!
//! Bins are weighted by their measure, `w = bin area × projected solid angle` of the exit cell,
//! so that `F·w` is the fraction of the entering light the bin holds (METHOD.md's
//! normalisation): the relative L2 error `√(Σ w (F − F_ref)²) / √(Σ w F_ref²)` weighs a bin by
//! the energy it carries, not by how many bins the grid happens to have in a region; the L1
//! error `Σ w |F − F_ref| / Σ w F_ref` is the fraction of the exiting energy put in wrong bins.
//!
//! # The reference's noise
//!
//! The reference is baked as two halves on independent seeds, `a` and `b`, each with half the
//! reference's photons; `F_ref = (a + b)/2` and the variance of each of its bins is estimated
//! by `(a − b)²/4`. Its sum sets the floor of the L2 error, as for the image errors.

use super::ChartError;
use super::sweep::BssrdfPlan;
use crate::optics::grid::{self, BssrdfGrid, BssrdfParams, projected_solid_angle};
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;
use std::time::Instant;

/// One photon count of the sweep.
#[derive(Clone, Debug, Serialize)]
pub struct BssrdfPoint {
    /// Photons per incident direction of this F.
    pub photons: u64,
    /// Wall time of baking the whole F (every incident cell and the Δv pilot), s.
    pub bake_s: f64,
    /// Relative L2 error against the reference F, measure-weighted (module docs).
    pub rel_l2: f64,
    /// The L2 error a perfect F would show against the noisy reference.
    pub rel_l2_floor: f64,
    /// Relative L1 error against the reference F: the fraction of exiting energy in wrong bins.
    pub rel_l1: f64,
    /// This is `bake::DEFAULT_BAKE_PHOTONS`, the default of `bake` and `render`.
    pub is_bake_default: bool,
    /// This is `optics::grid::DEFAULT_PHOTONS_PER_DIRECTION`, the default of `bake-bssrdf`.
    pub is_bssrdf_default: bool,
}

/// The whole sweep.
#[derive(Clone, Debug, Serialize)]
pub struct BssrdfReport {
    /// The material F was baked for (the first yarn's).
    pub material: String,
    /// Yarn radius F was baked for, mm.
    pub radius_mm: f64,
    /// Photons per direction of the reference F.
    pub reference_photons: u64,
    /// The incident cells compared (θ_l index × φ_l cells + φ_l index).
    pub cells: Vec<usize>,
    /// Wall time of the reference cells, s.
    pub reference_s: f64,
    /// One point per photon count, in the plan's order.
    pub points: Vec<BssrdfPoint>,
}

/// Runs the F sweep of `plan` for the first yarn of the weave at `weave`, with random streams
/// from `seed` (the reference on two other seeds). `on_point` is called after each count.
pub fn sweep(
    weave: &Path,
    plan: &BssrdfPlan,
    seed: u64,
    on_point: &dyn Fn(),
) -> Result<BssrdfReport, ChartError> {
    let fabric = crate::weave::load(weave)?;
    let yarn = fabric.yarns.first().ok_or(ChartError::Setting {
        name: "weave",
        reason: "has no yarns".into(),
    })?;
    let material = &fabric.materials[yarn.material];
    let base = BssrdfParams {
        seed,
        ..BssrdfParams::for_section(material, &yarn.section).map_err(|e| ChartError::Setting {
            name: "material",
            reason: format!("{}: {e}", material.name),
        })?
    };
    let cells_total = base.entry_cells() * base.grid.theta_l * base.grid.phi_l;
    if let Some(&bad) = plan.cells.iter().find(|&&c| c >= cells_total) {
        return Err(ChartError::Setting {
            name: "bssrdf cells",
            reason: format!("cell {bad} is beyond F's {cells_total} incident cells"),
        });
    }
    let dv_max = grid::dv_max_mm(&base)?;
    let t = Instant::now();
    let half = |salt: u64| -> Result<Vec<Vec<f32>>, ChartError> {
        let params = BssrdfParams {
            photons_per_direction: (plan.reference_photons / 2).max(2),
            seed: seed.wrapping_add(salt),
            ..base
        };
        plan.cells
            .par_iter()
            .map(|&cell| Ok(grid::bake_incident_cell(&params, dv_max, cell)?))
            .collect()
    };
    let (a, b) = (half(1_000_003)?, half(2_000_003)?);
    let reference_s = crate::timing::seconds_since(t);
    let weights = bin_weights(&base, dv_max);

    let mut points = Vec::new();
    for &photons in &plan.photons {
        let params = BssrdfParams {
            photons_per_direction: photons,
            ..base
        };
        let t = Instant::now();
        let (f, _) = BssrdfGrid::bake(&params, || {})?;
        let bake_s = crate::timing::seconds_since(t);
        debug_assert_eq!(f.dv_max_mm, dv_max, "one pilot, one Δv range");
        let per_cell = weights.len();
        let (mut d2, mut r2, mut var, mut d1, mut r1) = (0.0, 0.0, 0.0, 0.0, 0.0);
        for (k, &cell) in plan.cells.iter().enumerate() {
            let values = &f.f[cell * per_cell..(cell + 1) * per_cell];
            for (i, &w) in weights.iter().enumerate() {
                let (ai, bi) = (f64::from(a[k][i]), f64::from(b[k][i]));
                let r = 0.5 * (ai + bi);
                let d = f64::from(values[i]) - r;
                d2 += w * d * d;
                r2 += w * r * r;
                var += w * 0.25 * (ai - bi).powi(2);
                d1 += w * d.abs();
                r1 += w * r;
            }
        }
        points.push(BssrdfPoint {
            photons,
            bake_s,
            rel_l2: (d2 / r2).sqrt(),
            rel_l2_floor: (var / r2).sqrt(),
            rel_l1: d1 / r1,
            is_bake_default: photons == crate::bake::DEFAULT_BAKE_PHOTONS,
            is_bssrdf_default: photons == grid::DEFAULT_PHOTONS_PER_DIRECTION,
        });
        on_point();
    }
    Ok(BssrdfReport {
        material: material.name.clone(),
        radius_mm: base.radius_mm,
        reference_photons: plan.reference_photons,
        cells: plan.cells.clone(),
        reference_s,
        points,
    })
}

/// Measure of each bin of one incident cell, `[θ_v][φ_v][Δu][Δv][c]`: the projected solid
/// angle of its exit cell (the bin area is the same for all and cancels in relative norms).
fn bin_weights(params: &BssrdfParams, dv_max_mm: f64) -> Vec<f64> {
    let g = params.grid;
    let axes = grid::Axes::new(&g, dv_max_mm);
    let mut w = Vec::with_capacity(g.theta_v * g.phi_v * g.du * g.dv * 3);
    for a in 0..g.theta_v {
        for b in 0..g.phi_v {
            let proj = projected_solid_angle(
                [axes.theta_v[a], axes.theta_v[a + 1]],
                [axes.phi_v[b], axes.phi_v[b + 1]],
            );
            w.extend(std::iter::repeat_n(proj, g.du * g.dv * 3));
        }
    }
    w
}
