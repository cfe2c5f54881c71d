//! The grid function F: energy, reciprocity, determinism and its Δv support.

use weavelight::optics::grid::{bake_incident_cell, dv_max_mm, projected_solid_angle};
use weavelight::optics::{BssrdfGrid, BssrdfParams, GridSpec, Medium};

/// A small grid whose exit-direction cells equal its incident cells (so F is reciprocal).
fn small(photons: u64, medium: Medium) -> BssrdfParams {
    BssrdfParams {
        medium,
        radius_mm: 0.2,
        grid: GridSpec {
            theta_l: 3,
            phi_l: 4,
            theta_v: 3,
            phi_v: 4,
            du: 8,
            dv: 6,
            dv_energy_tail: 1e-3,
        },
        photons_per_direction: photons,
        seed: 5,
    }
}

fn bake(params: &BssrdfParams) -> BssrdfGrid {
    BssrdfGrid::bake(params, || {}).unwrap().0
}

/// ∫ F cos θ_v dA dω + outside support + unscattered + specular + absorbed = 1 per incident cell
/// and channel;
/// albedo 1 absorbs nothing; the reflected/transmitted split covers all that left.
#[test]
fn f_conserves_energy_per_incident_direction() {
    for (albedo, n) in [([0.9, 0.5, 0.0], None), ([1.0, 1.0, 1.0], Some(1.5))] {
        let params = small(20_000, Medium::new(4.0, albedo, 0.0, n).unwrap());
        let grid = bake(&params);
        for it in 0..3 {
            for ip in 0..4 {
                let cell = it * 4 + ip;
                let integral = grid.exit_integral(it, ip);
                for c in 0..3 {
                    let k = cell * 3 + c;
                    let left = grid.reflected[k] + grid.transmitted[k];
                    let total = integral[c]
                        + grid.outside_support[k]
                        + grid.unscattered[k]
                        + grid.absorbed[k]
                        + grid.specular[cell];
                    // F is stored as f32: its integral carries rounding of ~1e-7 per bin.
                    assert!(
                        (total - 1.0).abs() < 1e-5,
                        "cell {cell} channel {c}: {total}"
                    );
                    assert!((left + grid.absorbed[k] + grid.specular[cell] - 1.0).abs() < 1e-12);
                    assert!(
                        (integral[c] + grid.outside_support[k] + grid.unscattered[k] - left).abs()
                            < 1e-5
                    );
                    if albedo[c] == 1.0 {
                        assert_eq!(grid.absorbed[k], 0.0);
                    }
                }
            }
        }
    }
}

/// Reciprocity: F(A → Δ, B) = F(B → −Δ, A) for direction cells A, B and position bins Δ, within
/// the Monte Carlo error — z = difference / combined standard error behaves like a unit normal.
#[test]
fn f_is_reciprocal() {
    assert_reciprocal(Medium::new(4.0, [0.95, 0.6, 0.2], 0.0, None).unwrap());
}

/// With a refractive boundary (Fresnel at entry and exit) and forward scattering too.
#[test]
fn f_is_reciprocal_with_fresnel_boundary() {
    assert_reciprocal(Medium::new(4.0, [0.95, 0.6, 0.2], 0.5, Some(1.5)).unwrap());
}

fn assert_reciprocal(medium: Medium) {
    let params = small(400_000, medium);
    let grid = bake(&params);
    let d = grid.dims();
    let (mut n, mut chi2, mut beyond4, mut compared) = (0usize, 0.0, 0usize, 0usize);
    for a in 0..d[0] {
        for b in 0..d[1] {
            for a2 in 0..d[2] {
                for b2 in 0..d[3] {
                    for p in 0..d[4] {
                        for q in 0..d[5] {
                            for c in 0..3 {
                                let i = grid.index([a, b, a2, b2, p, q, c]);
                                let j = grid.index([a2, b2, a, b, d[4] - 1 - p, d[5] - 1 - q, c]);
                                if i >= j {
                                    continue; // each pair once, and not a bin with itself
                                }
                                let (fi, fj) = (grid.f[i] as f64, grid.f[j] as f64);
                                let (si, sj) = (grid.f_se[i] as f64, grid.f_se[j] as f64);
                                compared += 1;
                                // Normal errors need enough photons per bin: relative SE < 10%.
                                if si > 0.1 * fi || sj > 0.1 * fj || fi == 0.0 || fj == 0.0 {
                                    continue;
                                }
                                let z = (fi - fj) / (si * si + sj * sj).sqrt();
                                n += 1;
                                chi2 += z * z;
                                beyond4 += usize::from(z.abs() > 4.0);
                            }
                        }
                    }
                }
            }
        }
    }
    let mean_chi2 = chi2 / n as f64;
    eprintln!("reciprocity: {n} of {compared} pairs, mean z² {mean_chi2:.3}, {beyond4} beyond 4σ");
    assert!(
        n > compared / 4,
        "only {n} of {compared} pairs had well-measured bins"
    );
    // For unit-normal z, mean z² is 1 ± √(2/n); the SE estimates themselves add some spread.
    assert!(
        (mean_chi2 - 1.0).abs() < 0.15,
        "mean z² = {mean_chi2} over {n} pairs"
    );
    assert!(beyond4 <= n / 1000 + 1, "{beyond4} of {n} pairs beyond 4σ");
}

/// A fixed seed gives a bit-identical F with 1, 2 and 8 threads.
#[test]
fn f_is_identical_for_any_thread_count() {
    let params = small(
        10_000,
        Medium::new(4.0, [0.9, 0.5, 0.2], 0.3, Some(1.3)).unwrap(),
    );
    let bakes: Vec<BssrdfGrid> = [1, 2, 8]
        .iter()
        .map(|&threads| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            pool.install(|| bake(&params))
        })
        .collect();
    let bits = |g: &BssrdfGrid| {
        g.f.iter()
            .chain(&g.f_se)
            .map(|x| x.to_bits())
            .collect::<Vec<_>>()
    };
    assert_eq!(bits(&bakes[0]), bits(&bakes[1]));
    assert_eq!(bits(&bakes[0]), bits(&bakes[2]));
    assert_eq!(bakes[0], bakes[2]);
    // Lookup finds the stored values: the cell of normal incidence and exit at Δ = 0 is
    // θ 0, φ 0 (φ of the normal is 0), Δu bin 4 of 8 (Δu = 0 starts it), Δv middle bin 3 of 6.
    let g = &bakes[0];
    let k = g.index([0, 0, 0, 0, 4, 3, 0]);
    let hit = g.lookup(glam::DVec3::Z, [0.0, 0.0], glam::DVec3::Z);
    assert_eq!(hit, [g.f[k], g.f[k + 1], g.f[k + 2]]);
    assert!(hit[0] > 0.0);
    assert_eq!(
        g.lookup(glam::DVec3::Z, [0.0, 2.0 * g.dv_max_mm], glam::DVec3::Z),
        [0.0; 3]
    );
    // Δu wraps around the circumference.
    let wrapped = g.lookup(glam::DVec3::Z, [0.9, 0.0], glam::DVec3::Z);
    assert_eq!(
        wrapped,
        g.lookup(glam::DVec3::Z, [-0.1, 0.0], glam::DVec3::Z)
    );
    // One incident cell baked alone is the same slice of F.
    let cell = 7;
    let alone = bake_incident_cell(&params, dv_max_mm(&params).unwrap(), cell).unwrap();
    let len = alone.len();
    assert_eq!(alone, bakes[0].f[cell * len..(cell + 1) * len]);
    // And another seed gives another F.
    let other = bake(&BssrdfParams { seed: 6, ..params });
    assert_ne!(bits(&bakes[0]), bits(&other));
}

/// The Δv range comes from the medium: under Lambertian incidence about `dv_energy_tail` of
/// the exiting light falls beyond it, and a thinner medium spreads light further.
#[test]
fn dv_support_follows_the_medium() {
    let dense = bake(&small(
        20_000,
        Medium::new(8.0, [0.9; 3], 0.0, None).unwrap(),
    ));
    let thin = bake(&small(
        20_000,
        Medium::new(2.0, [0.9; 3], 0.0, None).unwrap(),
    ));
    assert!(
        thin.dv_max_mm > dense.dv_max_mm,
        "{} vs {}",
        thin.dv_max_mm,
        dense.dv_max_mm
    );
    for grid in [&dense, &thin] {
        // Lambertian weighting of the incident cells: their projected solid angles.
        let axes = grid.axes();
        let (mut outside, mut left) = (0.0, 0.0);
        for it in 0..3 {
            for ip in 0..4 {
                let w = projected_solid_angle(
                    [axes.theta_l[it], axes.theta_l[it + 1]],
                    [axes.phi_l[ip], axes.phi_l[ip + 1]],
                );
                let k = (it * 4 + ip) * 3;
                outside += w * grid.outside_support[k];
                left += w * (grid.reflected[k] + grid.transmitted[k] - grid.unscattered[k]);
            }
        }
        let tail = outside / left;
        // The pilot's quantile is itself a Monte Carlo estimate: a factor 2 either way.
        assert!(
            tail > 0.5e-3 && tail < 2e-3,
            "tail beyond ±{} mm: {tail}",
            grid.dv_max_mm
        );
    }
}

#[test]
fn impossible_grids_are_refused() {
    let mut params = small(100, Medium::new(4.0, [0.9; 3], 0.0, None).unwrap());
    params.grid.du = 1;
    assert!(
        BssrdfGrid::bake(&params, || {})
            .unwrap_err()
            .to_string()
            .contains("du")
    );
    params.grid.du = 8;
    params.radius_mm = -1.0;
    assert!(BssrdfGrid::bake(&params, || {}).is_err());
    params.radius_mm = 0.2;
    params.grid.dv_energy_tail = 0.0;
    assert!(BssrdfGrid::bake(&params, || {}).is_err());
}

/// The light that crosses the yarn without scattering is not in F but tallied apart, and it is
/// the analytic beam: for a direction ω (entry frame: x along the axis, z outward) the chord
/// from the entry point is 2r ω_z / (ω_y² + ω_z²), so each incident cell's unscattered
/// fraction is the cosine-weighted mean of exp(−τ · chord) over the cell (midpoint quadrature
/// here), within 4 binomial standard errors of the walk.
#[test]
fn unscattered_light_is_the_analytic_beam_and_not_in_f() {
    let photons = 20_000;
    let (tau, albedo) = (4.0, [0.9, 0.5, 0.0]);
    let params = small(photons, Medium::new(tau, albedo, 0.0, None).unwrap());
    let grid = bake(&params);
    let axes = grid.axes();
    let r = params.radius_mm;
    let steps = 200;
    for it in 0..3 {
        for ip in 0..4 {
            let (t0, t1) = (axes.theta_l[it], axes.theta_l[it + 1]);
            let (p0, p1) = (axes.phi_l[ip], axes.phi_l[ip + 1]);
            let (mut sum, mut weight) = (0.0, 0.0);
            for a in 0..steps {
                let theta = t0 + (t1 - t0) * (a as f64 + 0.5) / steps as f64;
                for b in 0..steps {
                    let phi = p0 + (p1 - p0) * (b as f64 + 0.5) / steps as f64;
                    let (wy, wz) = (theta.sin() * phi.sin(), theta.cos());
                    let chord = 2.0 * r * wz / (wy * wy + wz * wz);
                    let w = theta.cos() * theta.sin();
                    sum += w * (-tau * chord).exp();
                    weight += w;
                }
            }
            let expected = sum / weight;
            let se = (expected * (1.0 - expected) / photons as f64).sqrt();
            let k = (it * 4 + ip) * 3;
            for c in 0..3 {
                // No scattering event: no albedo factor, the same in every channel.
                let found = grid.unscattered[k + c];
                assert!(
                    (found - expected).abs() < 4.0 * se,
                    "cell ({it}, {ip}) channel {c}: {found} vs {expected} ± {se}"
                );
            }
        }
    }
    // A transparent medium: everything leaves unscattered and F is empty.
    let clear = bake(&small(2_000, Medium::new(0.0, albedo, 0.0, None).unwrap()));
    assert!(clear.f.iter().all(|&f| f == 0.0));
    assert!(clear.unscattered.iter().all(|&u| (u - 1.0).abs() < 1e-12));
}
