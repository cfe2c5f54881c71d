//! Flattened yarns (elliptical and lens sections) through geometry, the exact solids, every
//! backend that takes them, the interpenetration check and the top view's cover, each against
//! its closed form.

use glam::{DVec2, DVec3, Vec3};
use weavelight::geometry::section::Profile;
use weavelight::geometry::{FabricGeometry, GeometryOptions, YarnTube, tube};
use weavelight::rays::{Ray, select};
use weavelight::weave::{Fabric, Material, Section, YarnPath, YarnSet};

fn ellipse() -> Section {
    Section::Ellipse {
        width_mm: 0.5,
        height_mm: 0.2,
    }
}
fn lens() -> Section {
    Section::Lens {
        width_mm: 0.5,
        height_mm: 0.16,
    }
}

fn material() -> Material {
    Material {
        name: "m".into(),
        tau_per_mm: 5.0,
        albedo: [0.8; 3],
        kd: [0.05; 3],
        ks: 0.0,
        phong_exponent: 1.0,
        hg_g: 0.0,
        ior: None,
    }
}

fn straight(set: YarnSet, section: Section, from: DVec3, to: DVec3) -> YarnPath {
    YarnPath {
        set,
        index: 0,
        section,
        material: 0,
        control_points: vec![from, 0.5 * (from + to), to],
        periodic: false,
    }
}

fn fabric(yarns: Vec<YarnPath>) -> Fabric {
    Fabric {
        name: "sections".into(),
        materials: vec![material()],
        yarns,
        repeat: None,
    }
}

/// A gently waving yarn along x in the x-z plane (as a weave's yarns lie).
fn wavy(section: Section) -> YarnPath {
    YarnPath {
        set: YarnSet::Warp,
        index: 0,
        section,
        material: 0,
        control_points: (0..=8)
            .map(|k| DVec3::new(0.5 * k as f64, 0.0, if k % 2 == 0 { 0.1 } else { -0.1 }))
            .collect(),
        periodic: false,
    }
}

#[test]
fn the_surface_is_the_section_swept_with_u_by_arc_length() {
    for section in [ellipse(), lens()] {
        let f = fabric(vec![wavy(section)]);
        let g = FabricGeometry::build(&f, &GeometryOptions::default()).unwrap();
        let y = &g.yarns()[0];
        let s = y.surface();
        let profile = Profile::new(&section);
        assert_eq!(y.perimeter(), profile.perimeter());
        let mut worst: f64 = 0.0;
        for i in 0..40 {
            for j in 1..20 {
                let (u, v) = ((i as f64 + 0.3) / 40.0, y.length() * j as f64 / 20.0);
                let p = s.point(u, v);
                let q = s.uv_of(p, None);
                let du = (q.u - u).abs().min(1.0 - (q.u - u).abs());
                worst = worst.max(du * y.perimeter()).max((q.v - v).abs());
                // The frame's z is the section's normal placed across the axis: perpendicular
                // to the tangent and to the surface's u direction.
                let frame = s.frame(u, v);
                let along_u = (s.point(u + 1e-6, v) - s.point(u - 1e-6, v)).normalize();
                assert!(frame.z.dot(along_u).abs() < 1e-5, "{section} u {u}");
                assert!(frame.z.dot(frame.x).abs() < 1e-12);
            }
        }
        assert!(
            worst < 1e-9,
            "{section}: (u,v) round trip off by {worst} mm"
        );
        // The section's height lies in the yarn's vertical plane, u = 0 on top; its width
        // (u = ¼) across the plane, horizontal.
        for j in 0..20 {
            let v = y.length() * j as f64 / 19.0;
            let t = s.parameter_at_v(v);
            let centre = s.spline().position(t);
            let top = s.point(0.0, v) - centre;
            let side = s.point(0.25, v) - centre;
            assert!((top.length() - section.half_height()).abs() < 1e-9);
            assert!(top.y.abs() < 1e-9 && top.z > 0.0, "{top}");
            assert!((side.length() - section.half_width()).abs() < 1e-9);
            assert!(side.x.abs() < 1e-9 && side.z.abs() < 1e-9, "{side}");
        }
        // Cells: their areas sum to perimeter × length (the bend term integrates to zero over
        // a section symmetric about its axis).
        let grid = y.grid();
        let area: f64 = grid.points().map(|p| p.area_mm2).sum();
        let exact = profile.perimeter() * y.length();
        assert!(
            (area - exact).abs() < 1e-6 * exact,
            "{section}: {area} vs {exact}"
        );
    }
}

#[test]
fn the_mesh_is_watertight_and_holds_the_polygon_of_the_section() {
    for section in [ellipse(), lens()] {
        let axis: Vec<Vec3> = (0..=10)
            .map(|k| Vec3::new(0.3 * k as f32, 0.0, 0.0))
            .collect();
        let tube = YarnTube {
            axis: axis.into(),
            section,
        };
        let sides = 6;
        let m = tube::mesh(&tube, sides);
        assert_eq!(m.open_edges(), 0);
        // The polygon's vertices at u = ¼ + k/6 on the section; its area by the shoelace rule.
        let profile = Profile::new(&section);
        let poly: Vec<DVec2> = (0..sides)
            .map(|k| profile.point(0.25 + k as f64 / sides as f64))
            .collect();
        let area: f64 = 0.5
            * (0..sides)
                .map(|k| {
                    let (a, b) = (poly[k], poly[(k + 1) % sides]);
                    a.x * b.y - a.y * b.x
                })
                .sum::<f64>();
        let expect = area.abs() * 3.0;
        assert!(
            (m.signed_volume() - expect).abs() < 1e-5 * expect,
            "{section}: {} vs {expect}",
            m.signed_volume()
        );
        // As wide as the yarn: the tips are vertices.
        let width = m.positions.iter().map(|p| p.y).fold(0.0f32, f32::max)
            - m.positions.iter().map(|p| p.y).fold(0.0f32, f32::min);
        assert!((f64::from(width) - 2.0 * section.half_width()).abs() < 1e-6);
    }
}

/// Rays across a straight flattened yarn along x: the chord of each is the section's own 2-D
/// chord (the yarn is a prism), for every backend tracing the exact solid.
#[test]
fn exact_backends_give_the_prism_chord() {
    for section in [ellipse(), lens()] {
        let f = fabric(vec![straight(
            YarnSet::Warp,
            section,
            DVec3::new(-2.0, 0.0, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
        )]);
        let g = FabricGeometry::build(&f, &GeometryOptions::default()).unwrap();
        let mut names = vec!["analytic", "obvhs-segments"];
        if select::info("embree-segments").is_ok() {
            names.push("embree-segments");
        }
        for name in names {
            let backend = select::backend(g.tubes(), name).unwrap();
            let mut worst: f64 = 0.0;
            for k in 0..200 {
                // Lines in the y-z plane at x = 0.37, through points near the section.
                let phi = std::f64::consts::TAU * k as f64 / 200.0;
                let dir = DVec3::new(0.13, phi.cos(), phi.sin());
                let offset = DVec2::new(0.05 * (k % 7) as f64 - 0.15, 0.03 * (k % 5) as f64);
                // The section's height is +z, its width along x × z = −y; the section is
                // symmetric, so (h, w) = (z, y) gives the same chord.
                let origin = DVec3::new(0.37, offset.y, offset.x) - 2.0 * dir;
                let ray = Ray::infinite(origin.as_vec3(), dir.as_vec3()).unwrap();
                let length = f64::from(backend.attenuation_length(&ray, None));
                let exact = section
                    .line_interval((origin.z, origin.y), (dir.z, dir.y))
                    .map_or(0.0, |(lo, hi)| (hi - lo) * dir.length());
                worst = worst.max((length - exact).abs());
                let hit = backend.closest_hit(&ray);
                assert_eq!(hit.is_some(), exact > 1e-6, "{name} {section} ray {k}");
            }
            assert!(worst < 2e-5, "{name} {section}: chord off by {worst} mm");
        }
    }
}

#[test]
fn round_only_backends_refuse_flattened_yarns_and_the_default_traces_segments() {
    let f = fabric(vec![wavy(lens())]);
    let g = FabricGeometry::build(&f, &GeometryOptions::default()).unwrap();
    let err = select::backend(g.tubes(), "analytic-capsules")
        .err()
        .unwrap()
        .to_string();
    assert!(
        err.contains("lens section") && err.contains("obvhs-segments"),
        "{err}"
    );
    if select::info("embree-curve").is_ok() {
        let b = select::backend(g.tubes(), "embree-curve").unwrap();
        assert_eq!(b.name(), "embree-segments");
        let err = select::backend(g.tubes(), "embree-linear")
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("round curves"), "{err}");
    }
    for name in ["obvhs-mesh", "analytic-mesh"] {
        assert!(select::backend(g.tubes(), name).is_ok(), "{name}");
    }
}

#[test]
fn the_interpenetration_check_measures_flattened_yarns_by_their_reach() {
    // Two straight lens yarns crossing at right angles, axes `gap` apart vertically: they
    // overlap by the sum of the half-heights minus the gap. Side by side, by the half-widths.
    let (a, b) = (lens().half_width(), lens().half_height());
    // The overlaps of two straight lens yarns, each given by its two ends.
    let overlaps = |first: [DVec3; 2], second: [DVec3; 2]| {
        let yarns = vec![
            straight(YarnSet::Warp, lens(), first[0], first[1]),
            straight(YarnSet::Weft, lens(), second[0], second[1]),
        ];
        FabricGeometry::build(&fabric(yarns), &GeometryOptions::default())
            .unwrap()
            .interpenetrations()
    };
    let along_x = |y: f64, z: f64| [DVec3::new(-2.0, y, z), DVec3::new(2.0, y, z)];
    let along_y = |z: f64| [DVec3::new(0.0, -2.0, z), DVec3::new(0.0, 2.0, z)];
    let gap = 0.12;
    let found = overlaps(along_x(0.0, 0.0), along_y(gap));
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        (found[0].depth_mm - (2.0 * b - gap)).abs() < 1e-9,
        "{found:?}"
    );
    let side = 0.4;
    let found = overlaps(along_x(0.0, 0.0), along_x(side, 0.0));
    assert_eq!(found.len(), 1, "{found:?}");
    assert!(
        (found[0].depth_mm - (2.0 * a - side)).abs() < 1e-9,
        "{found:?}"
    );
    // Round yarns of the lens's width would report the crossing 0.34 mm deep; the lenses clear
    // it when the gap is their height.
    assert!(overlaps(along_x(0.0, 0.0), along_y(2.0 * b)).is_empty());
}

/// The share of a top view's pixels showing a yarn (`yarn_id ≥ 0`) over a window of whole
/// pitches in the middle of `weave`, orthographic, one sample at each pixel's centre.
fn top_view_cover(weave: &str, centre: f64, span: f64) -> f64 {
    use weavelight::light::sun::Sun;
    use weavelight::render::camera::{Camera, Projection};
    use weavelight::render::direct::DirectSunLight;
    use weavelight::render::integrator::{self, RenderSettings, Translucency};
    let fabric = weavelight::weave::load(std::path::Path::new(weave)).unwrap();
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend = select::backend(geometry.tubes(), "obvhs-segments").unwrap();
    let sun = Sun {
        elevation_deg: 90.0,
        apparent_elevation_deg: 90.0,
        azimuth_deg: 0.0,
        zenith_deg: 0.0,
        air_mass: Some(1.0),
        declination_deg: 0.0,
        distance_au: 1.0,
        irradiance_w_m2: 1000.0,
        illuminance_lux: 1.0e5,
        rgb: [1000.0; 3],
        above_horizon: true,
    };
    let light = DirectSunLight::new(&fabric, &geometry, backend.as_ref(), &sun).unwrap();
    let pixels = 400;
    // Off the pitch's grid by a fraction of a pixel, so no yarn's edge falls on a row of pixel
    // centres (which would count it twice over).
    let centre = centre + 0.37 * span / pixels as f64;
    let camera = Camera::look_at(
        DVec3::new(centre, centre, 10.0),
        DVec3::new(centre, centre, 0.0),
        DVec3::Y,
        Projection::Orthographic { height_mm: span },
        pixels,
        pixels,
    )
    .unwrap();
    let settings = RenderSettings {
        translucency: Translucency::Opaque,
        ..RenderSettings::pixel_centres()
    };
    let image = integrator::render(
        &camera,
        &geometry,
        backend.as_ref(),
        &light,
        5.0,
        &settings,
        &|| {},
    )
    .unwrap();
    let ids = image.channel("yarn_id.Y").unwrap();
    ids.iter().filter(|&&id| id >= 0.0).count() as f64 / ids.len() as f64
}

/// A dense draft renders as closed cloth: the top view's covered share matches the cover factor
/// computed from the widths and spacings, within 5 % — and so does an open one, so the test
/// is not passed by any image that is all yarn.
#[test]
fn the_top_view_covers_what_the_widths_and_spacings_say() {
    for (weave, centre, span) in [
        ("weaves/plain-lens.toml", 5.0, 5.0),
        ("weaves/paper.toml", 10.0, 10.0),
    ] {
        let fabric = weavelight::weave::load(std::path::Path::new(weave)).unwrap();
        let expected = fabric.cover_factor().unwrap().total;
        let seen = top_view_cover(weave, centre, span);
        eprintln!("{weave}: cover factor {expected:.4}, top view {seen:.4}");
        assert!(
            (seen - expected).abs() <= 0.05 * expected,
            "{weave}: the top view covers {seen:.4}, the widths and spacings say {expected:.4}"
        );
    }
    let dense = weavelight::weave::load(std::path::Path::new("weaves/plain-lens.toml")).unwrap();
    assert!(dense.cover_factor().unwrap().total > 0.95);
}

/// A dense WIF draft takes the packing rule's lenses by default, round yarns when its weave
/// file asks (`wif_sections = "round"`), and a misspelt rule is refused with its line.
#[test]
fn wif_drafts_flatten_unless_asked_to_stay_round() {
    let draft = std::fs::canonicalize("../shared/data/wif/good/two color liftplan.wif");
    let Ok(draft) = draft else {
        eprintln!("no shared WIF drafts here: skipped");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    let write = |name: &str, extra: &str| {
        let path = dir.path().join(name);
        std::fs::write(
            &path,
            format!("wif = {:?}\n{extra}", draft.to_str().unwrap()),
        )
        .unwrap();
        path
    };
    let packed = weavelight::weave::load(&write("packed.toml", "")).unwrap();
    assert!(matches!(packed.yarns[0].section, Section::Lens { .. }));
    let round =
        weavelight::weave::load(&write("round.toml", "wif_sections = \"round\"\n")).unwrap();
    assert!(round.yarns[0].section.round_radius().is_some());
    let (packed_cover, round_cover) = (
        packed.cover_factor().unwrap().total,
        round.cover_factor().unwrap().total,
    );
    assert!(
        packed_cover > round_cover + 0.1,
        "{packed_cover} vs {round_cover}"
    );
    // The lenses pass the real tubes' check as the round yarns do.
    for fabric in [&packed, &round] {
        let g = FabricGeometry::build(fabric, &GeometryOptions::default()).unwrap();
        let deepest = g
            .interpenetrations()
            .iter()
            .map(|i| i.depth_mm)
            .fold(0.0, f64::max);
        assert!(deepest < 1e-3, "{deepest} mm");
    }
    let err = weavelight::weave::load(&write("bad.toml", "wif_sections = \"flat\"\n"))
        .unwrap_err()
        .to_string();
    assert!(
        err.contains(":2: wif_sections: must be \"packed\" or \"round\""),
        "{err}"
    );
}
