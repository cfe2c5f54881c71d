//! The grid function F: energy, reciprocity, determinism and its Δv support.

mod common;

use weavelight::optics::grid::{bake_incident_cell, dv_max_mm, projected_solid_angle};
use weavelight::optics::{BssrdfGrid, BssrdfParams, GridSpec, Medium};

/// A small grid whose exit-direction cells equal its incident cells (so F is reciprocal).
fn small(photons: u64, medium: Medium) -> BssrdfParams {
    BssrdfParams {
        medium,
        radius_mm: 0.2,
        section: None,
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
        multiple_only: false,
    }
}

fn bake(params: &BssrdfParams) -> BssrdfGrid {
    BssrdfGrid::bake(params, || {}).unwrap().0
}

/// F of `params` baked on pools of 1, 2 and 8 threads.
fn bake_on_1_2_8_threads(params: &BssrdfParams) -> Vec<BssrdfGrid> {
    [1, 2, 8]
        .iter()
        .map(|&threads| common::on_threads(threads, || bake(params)))
        .collect()
}

/// z = difference / combined standard error of pairs of F values that should agree, over the
/// pairs whose bins are well measured (both non-zero, relative SE < 10 %, so that z is near
/// normal).
#[derive(Default)]
struct ZScores {
    n: usize,
    chi2: f64,
    beyond4: usize,
}

impl ZScores {
    fn add(&mut self, (fi, si): (f64, f64), (fj, sj): (f64, f64)) {
        if fi == 0.0 || fj == 0.0 || si > 0.1 * fi || sj > 0.1 * fj {
            return;
        }
        let z = (fi - fj) / (si * si + sj * sj).sqrt();
        self.n += 1;
        self.chi2 += z * z;
        self.beyond4 += usize::from(z.abs() > 4.0);
    }

    fn mean_chi2(&self) -> f64 {
        self.chi2 / self.n as f64
    }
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
                let totals = grid.energy_at(0, it, ip);
                for (c, &total) in totals.iter().enumerate() {
                    let k = cell * 3 + c;
                    let left = grid.reflected[k] + grid.transmitted[k];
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

/// Reciprocity: F(A → Δ, B) = F(B → −Δ, A) for direction cells A, B and position cells Δ
/// (around the yarn the offset `k` mirrors to `−k`, along it bin `q` to `dv − 1 − q`), within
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
    let (mut z, mut compared) = (ZScores::default(), 0usize);
    for a in 0..d[0] {
        for b in 0..d[1] {
            for a2 in 0..d[2] {
                for b2 in 0..d[3] {
                    for p in 0..d[4] {
                        for q in 0..d[5] {
                            for c in 0..3 {
                                let i = grid.index([a, b, a2, b2, p, q, c]);
                                let mirrored_p = (d[4] - p) % d[4];
                                let j = grid.index([a2, b2, a, b, mirrored_p, d[5] - 1 - q, c]);
                                if i >= j {
                                    continue; // each pair once, and not a bin with itself
                                }
                                compared += 1;
                                z.add(
                                    (f64::from(grid.f[i]), f64::from(grid.f_se[i])),
                                    (f64::from(grid.f[j]), f64::from(grid.f_se[j])),
                                );
                            }
                        }
                    }
                }
            }
        }
    }
    let (n, mean_chi2, beyond4) = (z.n, z.mean_chi2(), z.beyond4);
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
    let bakes = bake_on_1_2_8_threads(&params);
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
    // θ 0, φ 0 (φ of the normal is 0), Δu cell 4 of 8 (offset 0), Δv middle bin 3 of 6.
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

/// `small`'s grid for a flattened yarn of `section` (du 8: two entry cells).
fn flat(photons: u64, medium: Medium, section: weavelight::weave::Section) -> BssrdfParams {
    small(photons, medium).with_section(section)
}

fn ellipse() -> weavelight::weave::Section {
    weavelight::weave::Section::Ellipse {
        width_mm: 0.5,
        height_mm: 0.25,
    }
}

fn lens() -> weavelight::weave::Section {
    weavelight::weave::Section::Lens {
        width_mm: 0.42,
        height_mm: 0.09,
    }
}

/// A flattened yarn's F has an entry axis, and each entry cell balances its energy as the
/// round F does (F's integral, what left beyond the support or unscattered, was reflected or
/// absorbed: 1); a thin lens lets much more light through unscattered than the circle of its
/// perimeter.
#[test]
fn flattened_f_conserves_energy_at_every_entry() {
    let medium = Medium::new(4.0, [0.9, 0.5, 0.0], 0.0, Some(1.4)).unwrap();
    for section in [ellipse(), lens()] {
        let params = flat(20_000, medium, section);
        let grid = bake(&params);
        assert_eq!(grid.entry_cells(), 2);
        assert_eq!(grid.f.len(), 2 * grid.dims().iter().product::<usize>());
        let cells = 3 * 4;
        for e in 0..2 {
            for it in 0..3 {
                for ip in 0..4 {
                    let cell = (e * 3 + it) * 4 + ip;
                    for total in grid.energy_at(e, it, ip) {
                        assert!(
                            (total - 1.0).abs() < 1e-5,
                            "{section:?} entry {e} cell {cell}: {total}"
                        );
                    }
                }
            }
        }
        assert_eq!(grid.specular.len(), 2 * cells);
    }
    let unscattered = |p: &BssrdfParams| {
        let g = bake(p);
        g.unscattered.iter().sum::<f64>() / g.unscattered.len() as f64
    };
    let thin = flat(20_000, medium, lens());
    let round = BssrdfParams {
        radius_mm: thin.radius_mm,
        section: None,
        ..thin
    };
    let (u_lens, u_round) = (unscattered(&thin), unscattered(&round));
    assert!(
        u_lens > 1.5 * u_round,
        "lens {u_lens} against round {u_round}"
    );
}

/// An ellipse that is nearly a circle has, at every entry, the round F of its radius within
/// the Monte Carlo error: the entry frames, the exit's Δu from the entry and the bins' areas
/// are those of the round cylinder.
#[test]
fn a_nearly_round_ellipse_has_the_round_f_at_every_entry() {
    let medium = Medium::new(4.0, [0.95, 0.6, 0.2], 0.0, None).unwrap();
    let ellipse = weavelight::weave::Section::Ellipse {
        width_mm: 0.4,
        height_mm: 0.4 * (1.0 - 1e-6),
    };
    let flat_params = flat(100_000, medium, ellipse);
    let round_params = BssrdfParams {
        section: None,
        radius_mm: 0.2,
        ..flat_params
    };
    let (flat, round) = (bake(&flat_params), bake(&round_params));
    let per_entry = round.f.len();
    let (mut n, mut chi2) = (0usize, 0.0);
    for e in 0..flat.entry_cells() {
        for i in 0..per_entry {
            let (a, b) = (f64::from(flat.f[e * per_entry + i]), f64::from(round.f[i]));
            let (sa, sb) = (
                f64::from(flat.f_se[e * per_entry + i]),
                f64::from(round.f_se[i]),
            );
            if a == 0.0 || b == 0.0 || sa > 0.1 * a || sb > 0.1 * b {
                continue;
            }
            let z = (a - b) / (sa * sa + sb * sb).sqrt();
            n += 1;
            chi2 += z * z;
        }
    }
    let mean_chi2 = chi2 / n as f64;
    eprintln!("nearly round ellipse: {n} bins, mean z² {mean_chi2:.3}");
    assert!(
        n > 1000 && (mean_chi2 - 1.0).abs() < 0.15,
        "mean z² {mean_chi2} over {n}"
    );
}

/// Reciprocity on a flattened yarn, where the reverse path enters elsewhere: light entering
/// cell e along A and leaving by the cell k around along B against light entering that cell
/// along B and leaving by cell e along A (`lookup_at`, which maps every entry onto F's stored
/// quarter by the section's symmetry). F around the yarn is the mean from one cell to another,
/// so the pairing is exact at any du. z = difference / combined standard error behaves like a
/// unit normal.
///
/// (A histogram of the offset from the entry point, F's tally before its cells, paired its
/// bins exactly only where F did not change within an entry cell: on this ellipse mean z² was
/// 13.3, 2.87 and 1.13 at du = 8, 16 and 32.)
#[test]
fn flattened_f_is_reciprocal() {
    let medium = Medium::new(4.0, [0.95, 0.6, 0.2], 0.0, None).unwrap();
    let params = BssrdfParams {
        grid: GridSpec {
            du: 16,
            ..small(1, medium).grid
        },
        ..flat(
            200_000,
            medium,
            weavelight::weave::Section::Ellipse {
                width_mm: 0.5,
                height_mm: 0.3,
            },
        )
    };
    let grid = bake(&params);
    let d = grid.dims();
    let axes = grid.axes();
    let centre = |edges: &[f64], i: usize| 0.5 * (edges[i] + edges[i + 1]);
    let dir = |theta: f64, phi: f64| weavelight::optics::walker::direction(theta, phi);
    // The standard error of the bin `lookup_at` reads: the same cell of F_se.
    let se_grid = BssrdfGrid {
        f: grid.f_se.clone(),
        ..grid.clone()
    };
    let se_at =
        |u: f64, a: glam::DVec3, delta: [f64; 2], b: glam::DVec3| se_grid.lookup_at(u, a, delta, b);
    let mut z = ZScores::default();
    let w = 1.0 / d[4] as f64;
    for e in 0..grid.entry_cells() {
        let u_forward = (e as f64 + 0.5) * w;
        for (ta, pa, tb, pb) in (0..d[0]).flat_map(|ta| {
            (0..d[1]).flat_map(move |pa| {
                (0..d[2]).flat_map(move |tb| (0..d[3]).map(move |pb| (ta, pa, tb, pb)))
            })
        }) {
            let a = dir(centre(&axes.theta_l, ta), centre(&axes.phi_l, pa));
            let b = dir(centre(&axes.theta_v, tb), centre(&axes.phi_v, pb));
            for p in 0..d[4] {
                for q in 0..d[5] {
                    let delta = [centre(&axes.du, p), centre(&axes.dv, q)];
                    let fwd = grid.lookup_at(u_forward, a, delta, b);
                    let fwd_se = se_at(u_forward, a, delta, b);
                    // The centre of the exit cell, `delta[0]` (a whole number of cells) on.
                    let u_exit = u_forward + delta[0];
                    let reverse = [-delta[0], -delta[1]];
                    let back = grid.lookup_at(u_exit, b, reverse, a);
                    let back_se = se_at(u_exit, b, reverse, a);
                    for c in 0..3 {
                        z.add(
                            (f64::from(fwd[c]), f64::from(fwd_se[c])),
                            (f64::from(back[c]), f64::from(back_se[c])),
                        );
                    }
                }
            }
        }
    }
    let (n, mean_chi2, beyond4) = (z.n, z.mean_chi2(), z.beyond4);
    eprintln!("flattened reciprocity: {n} pairs, mean z² {mean_chi2:.3}, {beyond4} beyond 4σ");
    assert!(n > 1000, "only {n} pairs had well-measured bins");
    assert!(
        (mean_chi2 - 1.0).abs() < 0.25,
        "mean z² = {mean_chi2} over {n} pairs"
    );
    assert!(beyond4 <= n / 500 + 1, "{beyond4} of {n} pairs beyond 4σ");
}

/// A flattened yarn's F is bit-identical for 1, 2 and 8 threads, survives its file, and its
/// lookup honours the section's symmetry: an entry half round is the same entry, its mirror
/// image across the height the mirrored directions and Δu.
#[test]
fn flattened_f_is_identical_for_any_thread_count_and_symmetric() {
    let params = flat(
        5_000,
        Medium::new(4.0, [0.9, 0.5, 0.2], 0.3, Some(1.3)).unwrap(),
        lens(),
    );
    let bakes = bake_on_1_2_8_threads(&params);
    assert_eq!(bakes[0], bakes[1]);
    assert_eq!(bakes[0], bakes[2]);
    let g = &bakes[0];
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("lens.safetensors");
    weavelight::optics::store::save(&path, g).unwrap();
    assert_eq!(
        &weavelight::optics::store::load_expecting(&path, &params).unwrap(),
        g
    );
    let a = glam::DVec3::new(0.3, 0.5, 0.8).normalize();
    let b = glam::DVec3::new(-0.4, 0.2, 0.9).normalize();
    let m = |d: glam::DVec3| glam::DVec3::new(d.x, -d.y, d.z);
    let mut lit = 0;
    for u in [0.02, 0.1, 0.2] {
        for delta in [[0.0, 0.0], [0.07, 0.02], [-0.2, 0.1], [0.4, -0.05]] {
            let f = g.lookup_at(u, a, delta, b);
            lit += usize::from(f.iter().any(|&x| x > 0.0));
            assert_eq!(g.lookup_at(u + 0.5, a, delta, b), f);
            assert_eq!(g.lookup_at(1.0 - u, m(a), [-delta[0], delta[1]], m(b)), f);
            assert_eq!(g.lookup_at(0.5 - u, m(a), [-delta[0], delta[1]], m(b)), f);
        }
    }
    assert!(lit >= 6, "only {lit} of 12 lookups found light");
    // The two entry cells differ: the lens is not the same seen from its top and its side.
    assert_ne!(g.entry_values(0), g.entry_values(1));
}

/// F without single scattering is F with the exits after one event left out: from the same
/// photons, never above F in any bin, below it by the once-scattered light (the larger part at
/// a low albedo), and on the same support along the yarn (the pilot walk is the same).
#[test]
fn f_without_single_scattering_is_f_less_its_once_scattered_exits() {
    let params = small(4000, Medium::new(5.0, [0.9, 0.5, 0.2], 0.0, None).unwrap());
    let all = bake(&params);
    let multiple = bake(&BssrdfParams {
        multiple_only: true,
        ..params
    });
    assert_eq!(all.dv_max_mm, multiple.dv_max_mm);
    assert_eq!(all.f.len(), multiple.f.len());
    let (mut sum_all, mut sum_multiple) = ([0.0f64; 3], [0.0f64; 3]);
    for (i, (&a, &m)) in all.f.iter().zip(&multiple.f).enumerate() {
        assert!(m <= a, "bin {i}: {m} above F's {a}");
        sum_all[i % 3] += f64::from(a);
        sum_multiple[i % 3] += f64::from(m);
    }
    let single: Vec<f64> = (0..3).map(|c| 1.0 - sum_multiple[c] / sum_all[c]).collect();
    // The channel of albedo 0.9 scatters on most; the one of 0.2 leaves mostly after one.
    assert!(
        single[0] > 0.2 && single[0] < single[1] && single[1] < single[2] && single[2] < 0.98,
        "{single:?}"
    );
}
