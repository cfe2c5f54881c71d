//! L1, L2 and L3 on hand-made scenes: energy balance, the absorbing limit, a single yarn's
//! empty inter-reflection, colour bleeding, and thread-count independence.

mod common;

use glam::DVec3;
use std::f64::consts::{PI, TAU};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::exit_basis::ExitBasis;
use weavelight::light::interreflection::{self, InterreflectionParams, LitYarn};
use weavelight::light::radiance::{BakedLighting, Phong, RadianceGrid, YarnLighting};
use weavelight::light::shadow::ShadowMask;
use weavelight::light::subsurface::{
    self, CellPower, DEFAULT_EXIT_BASIS, SubsurfaceKernel, exit_anisotropy,
};
use weavelight::light::{SurfacePoint, SurfaceRadiance};
use weavelight::optics::{BssrdfGrid, BssrdfParams};
use weavelight::rays::{RayBackend, select};
use weavelight::weave::{Fabric, Material, Section, YarnPath, YarnSet};

const R: f64 = 0.2;
const PHOTONS: u64 = 1 << 11;
const E: [f64; 3] = [800.0, 800.0, 800.0];

fn material(tau: f64, albedo: [f64; 3], kd: [f64; 3]) -> Material {
    Material {
        name: "m".into(),
        tau_per_mm: tau,
        albedo,
        kd,
        ks: 0.04,
        phong_exponent: 10.0,
        hg_g: 0.0,
        ior: None,
    }
}

/// Straight yarns along x from x = −len/2 to len/2, at the given (y, z) and materials.
fn scene(materials: Vec<Material>, yarns: &[(f64, f64, usize)], len: f64) -> FabricGeometry {
    scene_of(Section::circle(R), materials, yarns, len)
}

/// [`scene`] with yarns of `section`.
fn scene_of(
    section: Section,
    materials: Vec<Material>,
    yarns: &[(f64, f64, usize)],
    len: f64,
) -> FabricGeometry {
    let yarns = yarns
        .iter()
        .enumerate()
        .map(|(i, &(y, z, material))| YarnPath {
            set: YarnSet::Warp,
            index: i,
            section,
            material,
            control_points: (0..=8)
                .map(|k| DVec3::new(len * (k as f64 / 8.0 - 0.5), y, z))
                .collect(),
            periodic: false,
        })
        .collect();
    let fabric = Fabric {
        name: "test".into(),
        materials,
        yarns,
        repeat: None,
    };
    let options = GeometryOptions {
        uv_spacing_mm: 0.02,
        ..GeometryOptions::default()
    };
    FabricGeometry::build(&fabric, &options).unwrap()
}

fn bake_f(m: &Material) -> BssrdfGrid {
    bake_f_of(m, &Section::circle(R))
}

fn bake_f_of(m: &Material, section: &Section) -> BssrdfGrid {
    let params = BssrdfParams {
        photons_per_direction: PHOTONS,
        ..BssrdfParams::for_section(m, section).unwrap()
    };
    BssrdfGrid::bake(&params, || {}).unwrap().0
}

struct Lit {
    masks: Vec<ShadowMask>,
    kernels: Vec<SubsurfaceKernel>,
    l2: Vec<RadianceGrid>,
    /// Power entering each yarn, per channel, W/m² · mm² …
    incident: Vec<[f64; 3]>,
    /// … and the part of it that crosses unscattered (F's `unscattered`, not L2).
    unscattered: Vec<[f64; 3]>,
    /// The yarns' extinction τ, 1/mm.
    tau: f64,
}

fn light(
    g: &FabricGeometry,
    backend: &dyn RayBackend,
    fs: &[BssrdfGrid],
    tau: f64,
    sun: DVec3,
) -> Lit {
    let (mut masks, mut kernels, mut l2, mut incident, mut unscattered) =
        (vec![], vec![], vec![], vec![], vec![]);
    for (i, y) in g.yarns().iter().enumerate() {
        let mask = ShadowMask::compute(g, backend, i, sun, tau).unwrap();
        let k = SubsurfaceKernel::new(&fs[y.material()], y.length());
        let power = k.sun_power(y, &mask, sun, E);
        let f = &fs[y.material()];
        let (mut total, mut beam) = ([0.0; 3], [0.0; 3]);
        let nu = k.shape().0;
        for (at, cell) in power.iter().enumerate() {
            // The L2 cell's centre around the yarn: where F's entry cell is looked up.
            let u = ((at % nu) as f64 + 0.5) / nu as f64;
            for (incident_cell, p) in cell {
                let tally = f.tally_cell(u, usize::from(*incident_cell));
                for c in 0..3 {
                    total[c] += f64::from(p[c]);
                    beam[c] += f64::from(p[c]) * f.unscattered[tally * 3 + c];
                }
            }
        }
        l2.push(k.gather(&power));
        incident.push(total);
        unscattered.push(beam);
        masks.push(mask);
        kernels.push(k);
    }
    Lit {
        masks,
        kernels,
        l2,
        incident,
        unscattered,
        tau,
    }
}

/// Power leaving a yarn as L2, W/m² · mm²: Σ π L2 · cell area.
fn exiting(g: &FabricGeometry, yarn: usize, l2: &RadianceGrid) -> [f64; 3] {
    let y = &g.yarns()[yarn];
    let area = y.perimeter() / l2.nu() as f64 * y.length() / l2.nv() as f64;
    let mut out = [0.0; 3];
    for v in l2.values() {
        (0..3).for_each(|c| out[c] += PI * f64::from(v[c]) * area);
    }
    out
}

/// Round and flattened (a lens, whose F and L2 kernel have entry cells) alike.
#[test]
fn a_white_non_absorbing_yarn_never_returns_more_light_than_reaches_it() {
    for section in [
        Section::circle(R),
        Section::Lens {
            width_mm: 0.42,
            height_mm: 0.09,
        },
    ] {
        white_yarn_balance(section);
    }
}

fn white_yarn_balance(section: Section) {
    let m = material(5.0, [1.0; 3], [0.0; 3]);
    let f = bake_f_of(&m, &section);
    let g = scene_of(section, vec![m], &[(0.0, 0.0, 0)], 8.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.3, 0.4, 1.0).normalize();
    let lit = light(&g, backend.as_ref(), std::slice::from_ref(&f), 5.0, sun);
    let (out, inc) = (exiting(&g, 0, &lit.l2[0]), lit.incident[0]);
    // The escape fraction of one incident cell has a standard error below ½/√N; the L2 sum is
    // an average over cells, so 3 such errors bound its noise.
    let se = 0.5 / (PHOTONS as f64).sqrt();
    // The beam that crosses the yarn unscattered is not L2 (F leaves it out: it goes on as
    // the sun's beam): subtract its share, summed from F's `unscattered` per incident cell.
    for c in 0..3 {
        let ratio = out[c] / inc[c];
        let beam = lit.unscattered[0][c] / inc[c];
        eprintln!("{section:?} channel {c}: out/in {ratio:.4}, unscattered {beam:.4}");
        assert!(
            beam > 0.05 && beam < 0.8,
            "channel {c}: unscattered share {beam}"
        );
        assert!(
            ratio <= 1.0 - beam + 3.0 * se,
            "channel {c}: out/in = {ratio}, unscattered {beam}"
        );
        // Nothing is absorbed: all but the beam, F's support tail and the yarn's ends comes
        // back.
        assert!(
            ratio > 0.9 * (1.0 - beam),
            "channel {c}: out/in = {ratio}, unscattered {beam}"
        );
    }
    // The Lambertian-exit storage is measured, not assumed.
    let a = exit_anisotropy(&f);
    assert!(a.is_finite() && a >= 0.0, "anisotropy {a}");
}

/// A flattened yarn's L2 has its section's symmetry: light entering its mirror image (cells
/// `nu − 1 − iu`, incident directions `φ → −φ`) leaves as the mirror image (the same exitance,
/// exit lobes mirrored), and light entering half a turn on (`iu + nu / 2`, the same
/// directions) leaves half a turn on. The kernel stores one quarter of the entries and mirrors
/// or turns the others at the gather, so this checks those against the cells it stores. The
/// entering light is laid out by hand, uneven around and along the yarn.
#[test]
fn a_flattened_yarns_l2_has_its_sections_symmetry() {
    let section = Section::Lens {
        width_mm: 0.42,
        height_mm: 0.09,
    };
    let m = material(6.0, [0.95, 0.4, 0.3], [0.0; 3]);
    let f = bake_f_of(&m, &section);
    let g = scene_of(section, vec![m], &[(0.0, 0.0, 0)], 4.0);
    let y = &g.yarns()[0];
    let kernel = SubsurfaceKernel::new(&f, y.length());
    let (nu, nv) = kernel.shape();
    let (phi_l, cells) = (f.dims()[1], f.dims()[0] * f.dims()[1]);
    let mirrored_cell = |c: u16| {
        let c = usize::from(c);
        if c == cells {
            c as u16
        } else {
            (c / phi_l * phi_l + phi_l - 1 - c % phi_l) as u16
        }
    };
    // Light entering the half `iu < nu / 2`, from a few directions and diffusely.
    let mut half = vec![CellPower::new(); nu * nv];
    for iv in 0..nv {
        for iu in 0..nu / 2 {
            let w = 1.0 + ((iu * 5 + iv * 3) % 7) as f64;
            let cell = &mut half[iv * nu + iu];
            subsurface::add(cell, ((iu * 37 + iv) % cells) as u16, [w, 0.5 * w, 0.2 * w]);
            if iv % 3 == 0 {
                subsurface::add(cell, cells as u16, [0.3 * w; 3]);
            }
        }
    }
    let image = |map: &dyn Fn(usize, u16) -> (usize, u16)| {
        let mut out = vec![CellPower::new(); nu * nv];
        for iv in 0..nv {
            for iu in 0..nu {
                for &(c, p) in &half[iv * nu + iu] {
                    let (ju, c) = map(iu, c);
                    out[iv * nu + ju].push((c, p));
                }
            }
        }
        out
    };
    let mirrored = image(&|iu, c| (nu - 1 - iu, mirrored_cell(c)));
    let turned = image(&|iu, c| ((iu + nu / 2) % nu, c));
    let (l2, l2_mirrored, l2_turned) = (
        kernel.gather(&half),
        kernel.gather(&mirrored),
        kernel.gather(&turned),
    );
    let nk = l2.basis().len();
    let mirror = l2.basis().mirror();
    let peak = l2.values().iter().map(|v| v[0]).fold(0.0f32, f32::max);
    let (mut worst_mirror, mut worst_turn) = (0.0f32, 0.0f32);
    for iv in 0..nv {
        for iu in 0..nu {
            let at = |ju: usize| (iv * nu + ju) * nk;
            let (a, b, t) = (
                &l2.coefficients()[at(iu)..][..nk],
                &l2_mirrored.coefficients()[at(nu - 1 - iu)..][..nk],
                &l2_turned.coefficients()[at((iu + nu / 2) % nu)..][..nk],
            );
            for c in 0..3 {
                for (k, &(source, sign)) in mirror.iter().enumerate() {
                    worst_mirror = worst_mirror.max((a[k][c] - sign * b[source][c]).abs() / peak);
                    worst_turn = worst_turn.max((a[k][c] - t[k][c]).abs() / peak);
                }
            }
        }
    }
    eprintln!(
        "worst asymmetry {worst_mirror:.2e} (mirror), {worst_turn:.2e} (half turn) of the peak"
    );
    assert!(peak > 0.0);
    assert!(
        worst_mirror < 1e-5 && worst_turn < 1e-5,
        "{worst_mirror}, {worst_turn}"
    );
}

/// The exit-direction representation only redistributes L2 over exit directions: integrated
/// over the exit hemisphere (`cos θ dω`) it gives the Lambertian value stored before, for
/// Zernike order 1, the default order and F's own exit bins alike; and the Lambertian-only
/// gather L3 uses gives the same values.
#[test]
fn l2_over_the_exit_hemisphere_equals_the_lambertian_value() {
    let m = material(4.0, [0.95, 0.4, 0.3], [0.0; 3]);
    let f = bake_f(&m);
    let g = scene(vec![m], &[(0.0, 0.0, 0)], 4.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.5, -0.3, 0.8).normalize();
    let y = &g.yarns()[0];
    let mask = ShadowMask::compute(&g, backend.as_ref(), 0, sun, 4.0).unwrap();
    let kernel = |basis| SubsurfaceKernel::with_basis(&f, y.length(), basis).unwrap();
    let lambertian = kernel(ExitBasis::LAMBERTIAN);
    let power = lambertian.sun_power(y, &mask, sun, E);
    let before = lambertian.gather(&power);
    // Exit directions of equal projected solid angle (sin²θ and φ stratified): each π / N.
    let (nt, np) = (32, 64);
    let dirs: Vec<DVec3> = (0..nt * np)
        .map(|k| {
            let s = ((k / np) as f64 + 0.5) / nt as f64;
            let phi = TAU * ((k % np) as f64 + 0.5) / np as f64;
            DVec3::new(s.sqrt() * phi.cos(), s.sqrt() * phi.sin(), (1.0 - s).sqrt())
        })
        .collect();
    let order_1 = ExitBasis::Zernike { order: 1 };
    assert!(matches!(DEFAULT_EXIT_BASIS, ExitBasis::Zernike { .. }));
    for basis in [
        order_1,
        DEFAULT_EXIT_BASIS,
        ExitBasis::Bins { theta: 4, phi: 8 },
    ] {
        let after = kernel(basis).gather(&power);
        assert_eq!(after.basis(), basis);
        // What L3's gathers keep, the Lambertian value alone, is the full gather's.
        let exitance = kernel(basis).gather_exitance(&power);
        for (e, v) in exitance.values().iter().zip(after.values()) {
            for c in 0..3 {
                assert!(
                    (e[c] - v[c]).abs() <= 1e-5 * v[c].abs() + 1e-12,
                    "{basis:?}"
                );
            }
        }
        let nk = basis.len();
        let mut weights = vec![0.0; nk];
        // Σ over cells and channels of |∫ L cos θ dω / π − L_lambertian|, of the expansion
        // itself and of the radiance the renderer evaluates (clamped at zero), and Σ L_lamb.
        let (mut expansion, mut rendered, mut total) = (0.0f64, 0.0f64, 0.0f64);
        for iv in 0..after.nv() {
            for iu in 0..after.nu() {
                let cell = iv * after.nu() + iu;
                let (u, t) = (
                    (iu as f64 + 0.5) / 16.0,
                    (iv as f64 + 0.5) / after.nv() as f64,
                );
                let lamb = before.get(iu, iv);
                // The stored hemispherical mean is the Lambertian value, to f32 rounding.
                let mean = after.get(iu, iv);
                let coefficients = &after.coefficients()[cell * nk..][..nk];
                let (mut raw, mut clamped) = ([0.0f64; 3], [0.0f64; 3]);
                for &d in &dirs {
                    basis.evaluate(d.to_array(), &mut weights);
                    let r = after.towards(u, t, d);
                    for c in 0..3 {
                        raw[c] += coefficients
                            .iter()
                            .zip(&weights)
                            .map(|(k, w)| f64::from(k[c]) * w)
                            .sum::<f64>();
                        clamped[c] += f64::from(r[c]);
                    }
                }
                for c in 0..3 {
                    let l = f64::from(lamb[c]);
                    assert!(
                        (f64::from(mean[c]) - l).abs() <= 1e-5 * l + 1e-12,
                        "{basis:?}"
                    );
                    expansion += (raw[c] / dirs.len() as f64 - l).abs();
                    rendered += (clamped[c] / dirs.len() as f64 - l).abs();
                    total += l;
                }
            }
        }
        let (expansion, rendered) = (expansion / total, rendered / total);
        eprintln!("{basis:?}: expansion {expansion:.2e}, rendered {rendered:.2e} of Σ L");
        // The expansion integrates to the Lambertian value up to the quadrature's error: none
        // for order 1 (linear on the disk, which the strata's midpoints integrate exactly),
        // the midpoint rule's for a quartic at order 4, more for F's bins, whose edges lie
        // inside the strata.
        let quadrature = match basis {
            b if b == order_1 => 1e-9,
            ExitBasis::Zernike { .. } => 2e-4,
            _ => 3e-2,
        };
        assert!(expansion < quadrature, "{basis:?}: {expansion}");
        // Order 1 is kept non-negative, so what the renderer evaluates is the expansion;
        // higher orders may dip below zero near grazing exit where the radiance is small, and
        // the renderer's clamp adds that back (measured: 4 × 10⁻⁷ of Σ L at order 4).
        let clamp = if basis == order_1 { 1e-6 } else { 1e-4 };
        assert!(rendered < quadrature + clamp, "{basis:?}: {rendered}");
    }
}

#[test]
fn l2_vanishes_as_the_yarn_becomes_absorbing_and_opaque() {
    // Channels are three albedos; τ = 50/mm makes the yarn opaque (e^(−20) ballistic).
    let albedo = [0.5, 0.1, 0.01];
    let m = material(50.0, albedo, [0.0; 3]);
    let f = bake_f(&m);
    let g = scene(vec![m.clone()], &[(0.0, 0.0, 0)], 4.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let lit = light(
        &g,
        backend.as_ref(),
        std::slice::from_ref(&f),
        50.0,
        DVec3::Z,
    );
    let (out, inc) = (exiting(&g, 0, &lit.l2[0]), lit.incident[0]);
    let ratio: Vec<f64> = (0..3).map(|c| out[c] / inc[c]).collect();
    let se = 0.5 / (PHOTONS as f64).sqrt();
    for c in 0..3 {
        // Only light scattered at least once leaves: at most the albedo of it.
        assert!(
            ratio[c] <= albedo[c] + 3.0 * se * albedo[c].sqrt(),
            "{ratio:?}"
        );
    }
    assert!(ratio[0] > ratio[1] && ratio[1] > ratio[2], "{ratio:?}");
    assert!(ratio[2] < 0.01, "{ratio:?}");
    // And the kernel's reach shrinks with the mean free path.
    let thin = bake_f(&material(5.0, albedo, [0.0; 3]));
    assert!(
        f.dv_max_mm < thin.dv_max_mm / 4.0,
        "{} vs {}",
        f.dv_max_mm,
        thin.dv_max_mm
    );
}

/// Light that leaves an optically thick yarn leaves where it entered, so the L2 kernel keeps it
/// in the cell it entered: τ = 400/mm (a mean free path of 2.5 µm against cells 79 µm round)
/// leaves at most a few per cent of a cell's light in the cells beside it, the same on either
/// side. F around the yarn is the mean from one cell to another (`optics::grid`); a histogram
/// of the offset from the entry point, averaged over cells, kept half of it in the cell and
/// sent a quarter to each neighbour, whatever τ: the straight yarn's L2 5–8 % too dark of
/// `docs/bench/bias.md`.
#[test]
fn an_optically_thick_yarns_light_leaves_the_cell_it_entered() {
    let m = material(400.0, [0.6, 0.6, 0.6], [0.0; 3]);
    let f = bake_f(&m);
    let g = scene(vec![m], &[(0.0, 0.0, 0)], 4.0);
    let yarn = &g.yarns()[0];
    let k = SubsurfaceKernel::new(&f, yarn.length());
    let (nu, nv) = k.shape();
    let (iu, iv) = (3, nv / 2);
    let mut entering = vec![CellPower::new(); nu * nv];
    subsurface::add(&mut entering[iv * nu + iu], k.diffuse_cell(), [1.0; 3]);
    let out = k.gather_exitance(&entering);
    // Exitance summed along the yarn, per cell around it.
    let around: Vec<f64> = (0..nu)
        .map(|u| (0..nv).map(|v| f64::from(out.get(u, v)[0])).sum())
        .collect();
    let total: f64 = around.iter().sum();
    let (own, left, right) = (
        around[iu] / total,
        around[iu - 1] / total,
        around[iu + 1] / total,
    );
    eprintln!("share in the entry cell {own:.4}, beside it {left:.4} and {right:.4}");
    assert!(own > 0.9, "{own} of the light stays in its cell");
    assert!(
        (left - right).abs() < 0.01 && left + right > 1.0 - own - 1e-3,
        "{left} and {right} beside it, {own} in it"
    );
}

fn lighting(
    g: &FabricGeometry,
    lit: &Lit,
    l3: Vec<RadianceGrid>,
    phong: &[Phong],
    sun: DVec3,
) -> BakedLighting {
    BakedLighting {
        to_sun: sun,
        irradiance: E,
        sky: None,
        yarns: (0..g.yarns().len())
            .map(|i| YarnLighting {
                length_mm: g.yarns()[i].length(),
                phong: phong[g.yarns()[i].material()],
                shadow: std::sync::Arc::new(lit.masks[i].clone()),
                l2: std::sync::Arc::new(lit.l2[i].clone()),
                l3: std::sync::Arc::new(l3[i].clone()),
                sky: None,
            })
            .collect(),
    }
}

#[test]
fn l1_is_phong_times_the_mask_and_zero_facing_away() {
    let m = material(5.0, [0.9; 3], [0.1, 0.2, 0.3]);
    let phong = Phong::from_material(&m);
    let f = bake_f(&m);
    let g = scene(vec![m], &[(0.0, 0.0, 0)], 4.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.0, 0.6, 0.8);
    let lit = light(&g, backend.as_ref(), &[f], 5.0, sun);
    let (nu, nv) = lit.kernels[0].shape();
    let baked = lighting(&g, &lit, vec![RadianceGrid::zeros(nu, nv)], &[phong], sun);
    let surface = g.yarns()[0].surface();
    let viewer = DVec3::new(0.0, -0.3, 1.0).normalize();
    for k in 0..32 {
        let (u, v) = (k as f64 / 32.0, 2.0);
        let frame = surface.frame(u, v);
        let point = SurfacePoint {
            yarn: 0,
            u,
            v,
            position: surface.point(u, v),
            frame,
        };
        let l1 = baked.radiance(&point, viewer).l1;
        let cos = frame.z.dot(sun);
        if cos <= 0.0 {
            assert_eq!(l1, glam::Vec3::ZERO, "u = {u}");
        } else {
            // Unshadowed single yarn: S = 1 wherever the interpolation stays on the lit side.
            let want = phong.reflect(frame.z, sun, viewer);
            let s = baked.yarns[0].shadow.at(u, v, baked.yarns[0].length_mm);
            for c in 0..3 {
                let expect = (E[c] * f64::from(s) * want[c]) as f32;
                assert!((l1[c] - expect).abs() <= 1e-4 * expect.max(1.0), "u = {u}");
            }
            if cos > 0.2 {
                assert_eq!(s, 1.0, "u = {u}");
            }
        }
    }
}

fn lit_yarns<'a>(g: &FabricGeometry, lit: &'a Lit, phong: &[Phong]) -> Vec<LitYarn<'a>> {
    (0..g.yarns().len())
        .map(|i| LitYarn {
            phong: phong[g.yarns()[i].material()],
            shadow: &lit.masks[i],
            kernel: &lit.kernels[i],
            l2: &lit.l2[i],
            sky: None,
            tau_per_mm: lit.tau,
        })
        .collect()
}

fn l3_of(
    g: &FabricGeometry,
    backend: &dyn RayBackend,
    lit: &Lit,
    phong: &[Phong],
    sun: DVec3,
) -> Vec<RadianceGrid> {
    let params = InterreflectionParams {
        rays_per_cell: 16,
        seed: 7,
        bounces: 1,
    };
    interreflection::one_bounce(g, backend, &lit_yarns(g, lit, phong), sun, E, &params)
}

/// L3's gather rays see through the yarns they meet, as the camera does: a black yarn (no
/// surface reflection, no scattering) of a nearly transparent medium (transmittance 0.9996
/// across it) between a target yarn and a white-surfaced lit one leaves the target's L3 as it
/// is without that yarn in the scene, ray for ray; taken as opaque, the same yarn hides most of
/// the lit one.
#[test]
fn l3_sees_through_a_transparent_yarn_as_if_it_were_not_there() {
    let tau = 1e-3;
    let target = material(tau, [0.0; 3], [0.5; 3]);
    let black = Material {
        ks: 0.0,
        ..material(tau, [0.0; 3], [0.0; 3])
    };
    let white = material(tau, [0.0; 3], [0.8; 3]);
    let phong = [
        Phong::from_material(&target),
        Phong::from_material(&black),
        Phong::from_material(&white),
    ];
    let fs = [bake_f(&target), bake_f(&black), bake_f(&white)];
    let sun = DVec3::new(0.1, 0.2, 1.0).normalize();
    // The target first in both scenes, so its gather rays are the same; 0.1 mm gaps.
    let (a, b, c) = ((-0.5, 0.0, 0), (0.0, 0.0, 1), (0.5, 0.0, 2));
    let materials = || vec![target.clone(), black.clone(), white.clone()];
    let l3_of_target = |yarns: &[(f64, f64, usize)], opaque_between: bool| -> f64 {
        let g = scene(materials(), yarns, 4.0);
        let backend = select::backends(g.tubes(), &["obvhs-segments"])
            .unwrap()
            .remove(0);
        let lit = light(&g, backend.as_ref(), &fs, tau, sun);
        let mut lit_yarns = lit_yarns(&g, &lit, &phong);
        if opaque_between {
            lit_yarns[1].tau_per_mm = 1e6;
        }
        let params = InterreflectionParams {
            rays_per_cell: 16,
            seed: 7,
            bounces: 1,
        };
        let l3 = interreflection::one_bounce(&g, backend.as_ref(), &lit_yarns, sun, E, &params);
        l3[0].values().iter().map(|v| f64::from(v[0])).sum()
    };
    let alone = l3_of_target(&[a, c], false);
    let through = l3_of_target(&[a, b, c], false);
    let blocked = l3_of_target(&[a, b, c], true);
    assert!(alone > 0.0);
    assert!(
        (0.995..=1.0001).contains(&(through / alone)),
        "through a transparent yarn {through}, without it {alone}"
    );
    assert!(
        blocked < 0.5 * alone,
        "behind an opaque yarn {blocked}, without it {alone}"
    );
}

#[test]
fn a_single_yarn_has_no_inter_reflection() {
    let m = material(5.0, [0.9; 3], [0.1; 3]);
    let phong = [Phong::from_material(&m)];
    let f = bake_f(&m);
    let g = scene(vec![m], &[(0.0, 0.0, 0)], 4.0);
    let backend = select::backends(g.tubes(), &["obvhs-segments"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.2, 0.3, 1.0).normalize();
    let lit = light(&g, backend.as_ref(), &[f], 5.0, sun);
    let l3 = l3_of(&g, backend.as_ref(), &lit, &phong, sun);
    assert!(l3[0].values().iter().all(|v| *v == [0.0; 3]));
}

#[test]
fn red_next_to_green_bleeds_green_into_red_whatever_the_thread_count() {
    let red = material(5.0, [0.9, 0.2, 0.2], [0.09, 0.02, 0.02]);
    let green = material(5.0, [0.2, 0.85, 0.25], [0.02, 0.085, 0.025]);
    let phong = [Phong::from_material(&red), Phong::from_material(&green)];
    let fs = [bake_f(&red), bake_f(&green)];
    // Two parallel yarns 0.1 mm apart.
    let g = scene(vec![red, green], &[(-0.25, 0.0, 0), (0.25, 0.0, 1)], 4.0);
    let backend = select::backends(g.tubes(), &["obvhs-segments"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.1, 0.2, 1.0).normalize();
    let lit = light(&g, backend.as_ref(), &fs, 5.0, sun);
    let run = |threads: usize| {
        common::on_threads(threads, || l3_of(&g, backend.as_ref(), &lit, &phong, sun))
    };
    let l3 = run(1);
    assert_eq!(l3, run(2), "L3 depends on the thread count");
    let sum = |grid: &RadianceGrid| {
        grid.values().iter().fold([0.0f64; 3], |mut a, v| {
            (0..3).for_each(|c| a[c] += f64::from(v[c]));
            a
        })
    };
    let (own, bled) = (sum(&lit.l2[0]), sum(&l3[0]));
    assert!(bled.iter().all(|&x| x > 0.0), "L3 of the red yarn {bled:?}");
    // The red yarn's own light is red; what it gets from its neighbour is greener (measured
    // 0.35 of L3 against 0.21 of L2: the red yarn's own response filters the green light).
    let green_share = |x: [f64; 3]| x[1] / (x[0] + x[1] + x[2]);
    assert!(
        green_share(bled) > 1.5 * green_share(own),
        "own {own:?}, bled {bled:?}"
    );
    // And L3 is a fraction of the direct light.
    assert!(bled[0] < own[0], "own {own:?}, bled {bled:?}");
}

/// L3 of `bounces` bounces on the yarns `targets` of `g` (every yarn its own table).
fn l3_bounces(
    g: &FabricGeometry,
    backend: &dyn RayBackend,
    lit: &Lit,
    phong: &[Phong],
    sun: DVec3,
    (bounces, targets): (u32, &[usize]),
) -> Vec<RadianceGrid> {
    let params = InterreflectionParams {
        rays_per_cell: 16,
        seed: 7,
        bounces,
    };
    let all: Vec<usize> = (0..g.yarns().len()).collect();
    let yarns = lit_yarns(g, lit, phong);
    let paths = interreflection::GatherPaths::unkept();
    interreflection::bounces_of(
        g, backend, &yarns, &all, &all, targets, sun, E, &params, &paths,
    )
}

/// L3's gather rays kept from one sun to the next (`GatherPaths`, as a bake of many suns keeps
/// them) give, bit for bit, the L3 that tracing them again gives, under a second sun whose
/// light is not the first's; a second sun traces nothing more, and paths without room to keep
/// them give the same L3 too. On Embree and on obvhs.
#[test]
fn a_kept_gather_is_the_gather_traced_again() {
    let red = material(5.0, [0.9, 0.2, 0.2], [0.09, 0.02, 0.02]);
    let green = material(5.0, [0.2, 0.85, 0.25], [0.02, 0.085, 0.025]);
    let phong = [Phong::from_material(&red), Phong::from_material(&green)];
    let fs = [bake_f(&red), bake_f(&green)];
    let g = scene(vec![red, green], &[(-0.25, 0.0, 0), (0.25, 0.0, 1)], 4.0);
    let params = InterreflectionParams {
        rays_per_cell: 16,
        seed: 7,
        bounces: 3,
    };
    let all = [0, 1];
    let suns = [
        DVec3::new(0.1, 0.2, 1.0).normalize(),
        DVec3::new(-0.7, 0.3, 0.35).normalize(),
    ];
    for backend in select::backends(g.tubes(), &["embree-curve", "obvhs-segments"]).unwrap() {
        let backend = backend.as_ref();
        let kept = interreflection::GatherPaths::new(2, 3, usize::MAX);
        let no_room = interreflection::GatherPaths::new(2, 3, 0);
        let mut surfaces = Vec::new();
        for sun in suns {
            let lit = light(&g, backend, &fs, 5.0, sun);
            let yarns = lit_yarns(&g, &lit, &phong);
            let l3 = |paths: &interreflection::GatherPaths| {
                interreflection::bounces_of(
                    &g, backend, &yarns, &all, &all, &all, sun, E, &params, paths,
                )
            };
            let traced = l3(&interreflection::GatherPaths::unkept());
            assert!(traced[0].values().iter().any(|v| v[0] > 0.0), "no L3");
            assert_eq!(
                l3(&kept),
                traced,
                "{}: the kept gather differs",
                backend.name()
            );
            assert_eq!(l3(&no_room), traced, "{}", backend.name());
            surfaces.push(kept.kept_surfaces());
        }
        assert!(surfaces[0] > 0, "{}: nothing kept", backend.name());
        assert_eq!(surfaces[0], surfaces[1], "{}: traced again", backend.name());
        assert_eq!(no_room.kept_surfaces(), 0);
    }
}

/// Multi-bounce L3 on two white, non-absorbing yarns side by side, 0.1 mm apart. A white yarn gives
/// back at most what enters it, so each bounce can pass on at most the largest share of a point's
/// diffuse exitance that reaches the other yarn: for the point facing it, the other cylinder
/// subtends ±asin(r / (2r + gap)) in the cross-section, a view factor of `r / (2r + gap)` = 0.4
/// here (less for yarns of finite length). Exitance spread evenly over the yarn passes on the
/// cylinder-to-cylinder view factor, `(√(X² − 1) + asin(1/X) − X) / π` with `X = 1 + gap / 2r`
/// (Howell's catalogue, C-91; 0.136 here): the first bounce, which gathers the L2 of the whole lit
/// yarn, is near that. So L3 never creates light, and the sum over bounces converges geometrically.
/// It is also the same for any thread count, and a yarn range (targets fewer than the tables) gets
/// the same L3 as the whole.
#[test]
fn multi_bounce_l3_conserves_energy_and_converges_between_white_yarns() {
    let m = material(5.0, [1.0; 3], [0.0; 3]);
    let phong = [Phong::from_material(&m)];
    let f = bake_f(&m);
    let gap = 0.1;
    let g = scene(
        vec![m],
        &[(-(R + gap / 2.0), 0.0, 0), (R + gap / 2.0, 0.0, 0)],
        4.0,
    );
    let backend = select::backends(g.tubes(), &["obvhs-segments"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.1, 0.2, 1.0).normalize();
    let lit = light(&g, backend.as_ref(), std::slice::from_ref(&f), 5.0, sun);
    let power = |grids: &[RadianceGrid]| -> f64 {
        (0..2)
            .map(|y| exiting(&g, y, &grids[y]).iter().sum::<f64>())
            .sum()
    };
    let x = 1.0 + gap / (2.0 * R);
    let view_factor = ((x * x - 1.0).sqrt() + (1.0 / x).asin() - x) / PI;
    assert!((view_factor - 0.136).abs() < 1e-3, "{view_factor}");
    let facing = R / (2.0 * R + gap);
    // What the first bounce gathers: the yarns' L2 (no L1: K_d = 0).
    let mut previous = lit.l2.clone();
    let (mut last_total, mut last_grids) = (0.0, None::<Vec<RadianceGrid>>);
    let mut ratios = Vec::new();
    let both: &[usize] = &[0, 1];
    for bounces in 1..=6 {
        let grids = l3_bounces(&g, backend.as_ref(), &lit, &phong, sun, (bounces, both));
        let total = power(&grids);
        let this_bounce = total - last_total;
        let ratio = this_bounce / power(&previous);
        ratios.push(ratio);
        let bound = if bounces == 1 { view_factor } else { facing };
        assert!(
            this_bounce > 0.0 && ratio <= bound * 1.05,
            "bounce {bounces}: passed on {ratio} of the last, at most {bound}"
        );
        last_total = total;
        // The light bounce `bounces` left, for the next ratio: this sum less the last one.
        previous = match &last_grids {
            None => grids.clone(),
            Some(before) => grids
                .iter()
                .zip(before)
                .map(|(a, b): (&RadianceGrid, &RadianceGrid)| {
                    let rgb = a
                        .values()
                        .iter()
                        .zip(b.values())
                        .map(|(v, w)| std::array::from_fn(|c| v[c] - w[c]))
                        .collect();
                    RadianceGrid::new(a.nu(), a.nv(), rgb).unwrap()
                })
                .collect(),
        };
        last_grids = Some(grids);
    }
    // A white yarn passes on most of the diffuse light it takes in (the unscattered share
    // and F's support tail are lost): every bounce is well above nothing, and the last adds
    // less than 10⁻³ of the sum.
    assert!(ratios.iter().all(|&r| r > 0.4 * view_factor), "{ratios:?}");
    eprintln!("share of the last bounce's light passed on, bounces 1–6: {ratios:.3?}");
    let sixth = power(&previous);
    assert!(
        sixth < 1e-3 * last_total,
        "sixth bounce {sixth} of {last_total}"
    );
    // Any thread count, the same bytes; a range of one yarn, the whole's L3 of that yarn.
    let run = |threads: usize| {
        common::on_threads(threads, || {
            l3_bounces(&g, backend.as_ref(), &lit, &phong, sun, (3, both))
        })
    };
    let whole = run(1);
    assert_eq!(whole, run(2), "multi-bounce L3 depends on the thread count");
    let range = l3_bounces(&g, backend.as_ref(), &lit, &phong, sun, (3, &[1]));
    assert_eq!(range[0], whole[1]);
}

/// On a straight yarn, F's own case, the single scattering computed in the yarn's shape
/// (`light::single_scatter`) is what F's photons say of it: the light F holds less when it
/// leaves single scattering out (`multiple_only`) comes back, in total and where it leaves
/// around the yarn, under a sun from the side that lights one flank and leaves the other dark.
#[test]
fn single_scattering_in_the_yarns_shape_is_fs_own_on_a_straight_yarn() {
    use weavelight::light::single_scatter::{
        ExitDirections, YarnSunlight, applies, sun_single_scatter,
    };
    use weavelight::optics::Medium;
    let m = material(5.0, [0.9, 0.5, 0.2], [0.0; 3]);
    let params = BssrdfParams {
        photons_per_direction: 1 << 13,
        ..BssrdfParams::for_section(&m, &Section::circle(R)).unwrap()
    };
    let all = BssrdfGrid::bake(&params, || {}).unwrap().0;
    let multiple = BssrdfGrid::bake(
        &BssrdfParams {
            multiple_only: true,
            ..params
        },
        || {},
    )
    .unwrap()
    .0;
    let g = scene(vec![m.clone()], &[(0.0, 0.0, 0)], 6.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let sun = DVec3::new(0.2, -0.6, 0.75).normalize();
    let y = &g.yarns()[0];
    let medium = Medium::try_from(&m).unwrap();
    assert!(applies(y, &medium));
    let mask = ShadowMask::compute(&g, backend.as_ref(), 0, sun, 5.0).unwrap();
    let (k_all, k_multiple) = (
        SubsurfaceKernel::new(&all, y.length()),
        SubsurfaceKernel::new(&multiple, y.length()),
    );
    let power = k_all.sun_power(y, &mask, sun, E);
    let (from_all, from_multiple) = (k_all.gather(&power), k_multiple.gather(&power));
    let directions = ExitDirections::new(&multiple.axes(), DEFAULT_EXIT_BASIS);
    let light = YarnSunlight {
        to_sun: sun,
        irradiance: E,
        mask: &mask,
    };
    let exact = sun_single_scatter(y, &medium, k_all.shape(), &directions, light);
    let (nu, nv) = k_all.shape();
    // Per channel and cell around the yarn, the mean over the yarn's middle third (its ends
    // lose light F's infinite cylinder keeps).
    let profile = |grid: &RadianceGrid| {
        let mut p = vec![[0.0f64; 3]; nu];
        for iv in nv / 3..2 * nv / 3 {
            for (iu, p) in p.iter_mut().enumerate() {
                let v = grid.get(iu, iv);
                (0..3).for_each(|c| p[c] += f64::from(v[c]));
            }
        }
        p
    };
    let (pa, pm, pe) = (profile(&from_all), profile(&from_multiple), profile(&exact));
    for c in 0..3 {
        let f_single: Vec<f64> = (0..nu).map(|iu| pa[iu][c] - pm[iu][c]).collect();
        let computed: Vec<f64> = (0..nu).map(|iu| pe[iu][c]).collect();
        let (sf, sc): (f64, f64) = (f_single.iter().sum(), computed.iter().sum());
        let share = sf / pa.iter().map(|p| p[c]).sum::<f64>();
        eprintln!("channel {c}: single scattering F {sf:.4}, computed {sc:.4}, share {share:.3}");
        // Single scattering is a large part of what leaves an optically thin yarn …
        assert!(share > 0.3, "channel {c}: single-scattering share {share}");
        // … and the two agree within F's binning and noise.
        assert!(
            (sc / sf - 1.0).abs() < 0.03,
            "channel {c}: {sc} against {sf}"
        );
        let peak = f_single.iter().cloned().fold(0.0, f64::max);
        let worst = (0..nu)
            .map(|iu| (computed[iu] - f_single[iu]).abs() / peak)
            .fold(0.0, f64::max);
        eprintln!("channel {c}: largest difference around the yarn {worst:.3} of the peak");
        for iu in 0..nu {
            assert!(
                (computed[iu] - f_single[iu]).abs() < 0.06 * peak,
                "channel {c}, cell {iu} around: {} against {}",
                computed[iu],
                f_single[iu]
            );
        }
    }
}

/// Under the sky, what an L3 gather ray finds on the yarn it meets includes that yarn's glossy
/// lobe mirroring the sky, as L1 has it for the eye: two yarns side by side of a black medium
/// (no L2), no sun, a uniform view of the sky on every cell. Their L3 is their diffuse
/// response to each other's diffuse and glossy reflection of the sky, so it grows with `K_s`,
/// linearly (L3's response is diffuse: `K_s` enters only through the light it is sent).
#[test]
fn l3_carries_the_sky_a_neighbours_glossy_lobe_mirrors() {
    use weavelight::light::interreflection::SkySeen;
    use weavelight::light::sky::{Sky, SkyParams};
    use weavelight::light::sky_exposure::SkyExposure;
    use weavelight::light::sun::SunParams;
    let m = material(5.0, [0.0; 3], [0.0; 3]);
    let f = bake_f(&m);
    let g = scene(vec![m], &[(-0.25, 0.0, 0), (0.25, 0.0, 0)], 3.0);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    let position = weavelight::bake::sun_positions(&[SunParams::default()])
        .unwrap()
        .remove(0);
    let sky = Sky::new(
        &position.sun,
        position.params.turbidity,
        &SkyParams::default(),
    )
    .unwrap();
    let sun = position.sun.direction();
    let lit = light(&g, backend.as_ref(), std::slice::from_ref(&f), 5.0, sun);
    let exposures: Vec<SkyExposure> = lit
        .l2
        .iter()
        .map(|l2| {
            let cells = l2.nu() * l2.nv();
            SkyExposure::from_values(l2.nu(), l2.nv(), vec![[100.0; 3]; cells], vec![1.0; cells])
                .unwrap()
        })
        .collect();
    let params = InterreflectionParams {
        rays_per_cell: 16,
        seed: 7,
        bounces: 1,
    };
    let l3 = |ks: f64| -> f64 {
        let phong = Phong {
            kd: [0.5; 3],
            ks,
            exponent: 10.0,
        };
        let yarns: Vec<LitYarn<'_>> = (0..2)
            .map(|i| LitYarn {
                sky: Some(SkySeen {
                    exposure: &exposures[i],
                    sky: &sky,
                }),
                ..lit_yarns(&g, &lit, &[phong])[i]
            })
            .collect();
        // No sun: only the sky's light is passed on.
        let grids =
            interreflection::one_bounce(&g, backend.as_ref(), &yarns, sun, [0.0; 3], &params);
        grids
            .iter()
            .flat_map(|grid| grid.values())
            .map(|v| f64::from(v[0] + v[1] + v[2]))
            .sum()
    };
    let (none, one, two) = (l3(0.0), l3(0.04), l3(0.08));
    eprintln!("L3 summed over the cells at K_s 0, 0.04, 0.08: {none:.3} {one:.3} {two:.3}");
    assert!(
        none > 0.0 && one > 1.05 * none,
        "the glossy sky light adds too little"
    );
    let (first, second) = (one - none, two - one);
    assert!(
        (second / first - 1.0).abs() < 1e-3,
        "{second} against {first}"
    );
}
