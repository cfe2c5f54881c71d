//! Shadow masks against the chord of a cylinder and the backends' attenuation lengths.

use glam::DVec3;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::shadow::ShadowMask;
use weavelight::rays::{Ray, select};
use weavelight::weave::{Fabric, Material, YarnPath, YarnSet};

const R: f64 = 0.2;
const TAU: f64 = 5.0;

fn material() -> Material {
    Material {
        name: "white".into(),
        tau_per_mm: TAU,
        albedo: [0.9; 3],
        kd: [0.1; 3],
        ks: 0.04,
        phong_exponent: 10.0,
        hg_g: 0.0,
        ior: None,
    }
}

fn straight(set: YarnSet, from: DVec3, to: DVec3) -> YarnPath {
    YarnPath {
        set,
        index: 0,
        section: weavelight::weave::Section::circle(R),
        material: 0,
        control_points: (0..=8).map(|k| from.lerp(to, k as f64 / 8.0)).collect(),
        periodic: false,
    }
}

/// Yarn 0 along x in z = 0; with `cover`, yarn 1 along y at height 0.6 mm above it.
fn scene(cover: bool) -> FabricGeometry {
    let mut yarns = vec![straight(
        YarnSet::Warp,
        DVec3::new(-2.0, 0.0, 0.0),
        DVec3::new(2.0, 0.0, 0.0),
    )];
    if cover {
        yarns.push(straight(
            YarnSet::Weft,
            DVec3::new(0.0, -2.0, 0.6),
            DVec3::new(0.0, 2.0, 0.6),
        ));
    }
    let fabric = Fabric {
        name: "test".into(),
        materials: vec![material()],
        yarns,
        repeat: None,
    };
    FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap()
}

#[test]
fn a_single_yarn_is_fully_lit_on_its_sunlit_side_and_dark_behind() {
    let g = scene(false);
    let sun = DVec3::new(0.3, -0.2, 1.0).normalize();
    for name in ["analytic", "obvhs-segments"] {
        let backend = select::backends(g.tubes(), &[name]).unwrap().remove(0);
        let mask = ShadowMask::compute(&g, backend.as_ref(), 0, sun, TAU).unwrap();
        let grid = g.yarns()[0].grid();
        for p in grid.points() {
            let s = mask.get(p.iu, p.iv);
            let expected = if p.frame.z.dot(sun) > 0.0 { 1.0 } else { 0.0 };
            assert_eq!(s, expected, "{name}: S at ({}, {})", p.iu, p.iv);
        }
    }
}

#[test]
fn a_yarn_under_another_is_shadowed_by_the_chord_through_it() {
    let g = scene(true);
    let sun = DVec3::Z;
    let grid = g.yarns()[0].grid();
    for name in ["analytic", "obvhs-segments"] {
        let backend = select::backends(g.tubes(), &[name]).unwrap().remove(0);
        let mask = ShadowMask::compute(&g, backend.as_ref(), 0, sun, TAU).unwrap();
        let mut shadowed = 0;
        for p in grid.points().filter(|p| p.frame.z.z > 0.0) {
            let s = f64::from(mask.get(p.iu, p.iv));
            // The vertical ray from (x, y, z) crosses the upper yarn at distance |x| from its
            // axis (which runs along y at x = 0): chord 2√(r² − x²).
            let d = p.position.x.abs();
            let chord = if d < R {
                2.0 * (R * R - d * d).sqrt()
            } else {
                0.0
            };
            // The mask is exactly exp(−τ L) of the backend's own attenuation length …
            let ray = Ray::infinite(p.position.as_vec3(), sun.as_vec3()).unwrap();
            let l = f64::from(backend.attenuation_length(&ray, Some(0)));
            assert!(
                (s - (-TAU * l).exp()).abs() < 1e-6,
                "{name}: S {s} vs L {l}"
            );
            // … and that length is the chord, to f32 precision (and the 1 µm chord tolerance
            // of the sampled axis, which is straight here).
            assert!(
                (l - chord).abs() < 2e-4 || (d - R).abs() < 1e-3,
                "{name}: x = {}: L = {l}, chord {chord}",
                p.position.x
            );
            if chord > 0.1 {
                shadowed += 1;
                assert!(s < 0.61, "{name}: a point under the yarn has S = {s}");
            }
        }
        assert!(
            shadowed > 100,
            "{name}: only {shadowed} points under the cover"
        );
    }
}

/// The paper's weave at 50 µm cells.
fn paper_geometry() -> FabricGeometry {
    let fabric = weavelight::weave::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/weaves/paper.toml"
    )))
    .unwrap();
    let options = GeometryOptions {
        uv_spacing_mm: 0.05,
        ..GeometryOptions::default()
    };
    FabricGeometry::build(&fabric, &options).unwrap()
}

/// The unit direction to a sun `elevation_deg` above the horizon at azimuth `azimuth_deg`
/// (clockwise from north).
fn sun_at(elevation_deg: f64, azimuth_deg: f64) -> DVec3 {
    let (el, az) = (elevation_deg.to_radians(), azimuth_deg.to_radians());
    DVec3::new(az.sin() * el.cos(), az.cos() * el.cos(), el.sin())
}

#[test]
fn a_sun_half_a_degree_above_the_horizon_gives_finite_masks() {
    let g = paper_geometry();
    let backend = select::backends(g.tubes(), &["obvhs-segments"])
        .unwrap()
        .remove(0);
    let sun = sun_at(0.5, 250.0);
    let (mut lit, mut dark) = (0usize, 0usize);
    for yarn in [0, 7, 25] {
        let mask = ShadowMask::compute(&g, backend.as_ref(), yarn, sun, TAU).unwrap();
        for &s in mask.values() {
            assert!(s.is_finite() && (0.0..=1.0).contains(&s), "S = {s}");
            if s > 0.99 {
                lit += 1;
            } else if s < 0.01 {
                dark += 1;
            }
        }
    }
    // At grazing incidence the weave shadows most of itself, but the crowns stay lit.
    assert!(lit > 0 && dark > lit, "lit {lit}, dark {dark}");
}

#[test]
fn a_low_suns_mask_traced_in_legs_is_the_whole_rays_to_the_files_byte() {
    // At 1° the rays cross the whole patch; the mask stops a ray after its first leg where that
    // leg is already opaque. Against each point's whole ray from the backend: equal to rounding
    // where it is not dark, and where it is, both are 0 in the file's byte (S < 1/510).
    let g = paper_geometry();
    let sun = sun_at(1.0, 80.0);
    for name in ["embree-curve", "obvhs-segments"] {
        let backend = select::backends(g.tubes(), &[name]).unwrap().remove(0);
        let (mut dark, mut lit) = (0usize, 0usize);
        for yarn in [3, 12, 30] {
            let mask = ShadowMask::compute(&g, backend.as_ref(), yarn, sun, TAU).unwrap();
            let grid = g.yarns()[yarn].grid();
            for iv in 0..grid.nv() {
                for iu in 0..grid.nu() {
                    let p = grid.point(iu, iv);
                    if p.frame.z.dot(sun) <= 0.0 {
                        continue;
                    }
                    let ray = Ray::infinite(p.position.as_vec3(), sun.as_vec3()).unwrap();
                    let whole = backend.attenuation_length(&ray, Some(yarn as u32));
                    let expected = (-TAU * f64::from(whole)).exp() as f32;
                    let s = mask.get(iu, iv);
                    let byte = |s: f32| (s * 255.0).round() as u8;
                    if expected < 1.0 / 510.0 {
                        dark += 1;
                        assert_eq!(byte(s), 0, "{name} yarn {yarn} ({iu}, {iv}): S {s}");
                    } else {
                        lit += 1;
                        assert!(
                            (s - expected).abs() <= 1e-4 * expected.max(1e-2),
                            "{name} yarn {yarn} ({iu}, {iv}): S {s}, whole ray {expected}"
                        );
                    }
                }
            }
        }
        assert!(dark > 100 && lit > 10, "{name}: dark {dark}, lit {lit}");
    }
}

#[test]
fn bad_sun_directions_and_densities_are_refused() {
    let g = scene(false);
    let backend = select::backends(g.tubes(), &["analytic"])
        .unwrap()
        .remove(0);
    assert!(ShadowMask::compute(&g, backend.as_ref(), 0, DVec3::ZERO, TAU).is_err());
    assert!(ShadowMask::compute(&g, backend.as_ref(), 0, DVec3::Z, f64::NAN).is_err());
    assert!(ShadowMask::compute(&g, backend.as_ref(), 3, DVec3::Z, TAU).is_err());
}
