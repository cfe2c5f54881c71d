//! Direct sunlight and the render loop against closed-form answers on hand-built fabrics.

use glam::DVec3;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::Sun;
use weavelight::light::{SurfacePoint, SurfaceRadiance};
use weavelight::rays::select;
use weavelight::render::camera::{Camera, Projection};
use weavelight::render::direct::DirectSunLight;
use weavelight::render::integrator::{self, RenderSettings, Translucency};
use weavelight::weave::{Fabric, Material, YarnPath, YarnSet};

const RADIUS: f64 = 0.2;
const TAU: f64 = 5.0;
const KD: [f64; 3] = [0.09, 0.02, 0.03];
const KS: f64 = 0.04;

const EXPONENT: f64 = 10.0;

/// The energy-normalised Phong BRDF × cos θ_l the renderer uses, for `cos_l` = n·l and
/// `lobe` = r·v: `(K_d/π + K_s (c+2)/2π lobe^c) cos_l`.
fn phong(kd: f64, cos_l: f64, lobe: f64) -> f64 {
    use std::f64::consts::PI;
    (kd / PI + KS * (EXPONENT + 2.0) / (2.0 * PI) * lobe.powf(EXPONENT)) * cos_l
}

fn material(name: &str) -> Material {
    Material {
        name: name.into(),
        tau_per_mm: TAU,
        albedo: [0.9, 0.2, 0.3],
        kd: KD,
        ks: KS,
        phong_exponent: EXPONENT,
        hg_g: 0.0,
        ior: None,
    }
}

fn straight(set: YarnSet, index: usize, from: DVec3, to: DVec3) -> YarnPath {
    YarnPath {
        set,
        index,
        section: weavelight::weave::Section::circle(RADIUS),
        material: 0,
        control_points: vec![from, 0.5 * (from + to), to],
        periodic: false,
    }
}

/// A straight warp yarn along x in z = 0 and, if `with_cover`, a weft yarn along y crossing
/// above it at z = 1 mm.
fn fabric(with_cover: bool) -> Fabric {
    let mut yarns = vec![straight(
        YarnSet::Warp,
        0,
        DVec3::new(-3.0, 0.0, 0.0),
        DVec3::new(3.0, 0.0, 0.0),
    )];
    if with_cover {
        yarns.push(straight(
            YarnSet::Weft,
            0,
            DVec3::new(0.0, -3.0, 1.0),
            DVec3::new(0.0, 3.0, 1.0),
        ));
    }
    Fabric {
        name: "test".into(),
        materials: vec![material("red")],
        yarns,
        repeat: None,
    }
}

/// A sun in the zenith with white light of 1000 W/m² per channel.
fn zenith_sun() -> Sun {
    Sun {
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
    }
}

/// The point of yarn 0 at `(u, v)`, as the renderer builds it.
fn point(geometry: &FabricGeometry, u: f64, v: f64) -> SurfacePoint {
    let surface = geometry.yarns()[0].surface();
    SurfacePoint {
        yarn: 0,
        u,
        v,
        position: surface.point(u, v),
        frame: surface.frame(u, v),
    }
}

#[test]
fn lit_top_of_a_yarn_gives_the_phong_formula() {
    let fabric = fabric(false);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend = select::backends(geometry.tubes(), &["obvhs-segments"]).unwrap();
    let light =
        DirectSunLight::new(&fabric, &geometry, backend[0].as_ref(), &zenith_sun()).unwrap();
    // u = 0 faces +z: normal, light and view all along +z, so the mirror term is K_s.
    let top = point(&geometry, 0.0, 1.0);
    assert!((top.frame.z - DVec3::Z).length() < 1e-9);
    let c = light.radiance(&top, DVec3::Z);
    for (k, kd) in KD.iter().enumerate() {
        let want = 1000.0 * phong(*kd, 1.0, 1.0);
        assert!(
            (f64::from(c.l1[k]) - want).abs() < 1e-3 * want,
            "{k}: {} vs {want}",
            c.l1[k]
        );
    }
    assert_eq!(c.l2, glam::Vec3::ZERO);
    assert_eq!(c.l3, glam::Vec3::ZERO);
    // 60° round the yarn the normal is tilted 60°: diffuse halves, and seen from the mirror
    // direction of the sun the glossy lobe is at its peak again.
    let side = point(&geometry, 1.0 / 6.0, 1.0);
    let n = side.frame.z;
    assert!((n.z - 0.5).abs() < 1e-9);
    let mirror = 2.0 * n.z * n - DVec3::Z;
    let c = light.radiance(&side, mirror);
    let want = 1000.0 * phong(KD[0], 0.5, 1.0);
    assert!((f64::from(c.l1[0]) - want).abs() < 1e-3 * want);
    // The underside faces away from the sun.
    let under = point(&geometry, 0.5, 1.0);
    assert_eq!(light.radiance(&under, -DVec3::Z).l1, glam::Vec3::ZERO);
}

#[test]
fn shadow_of_a_crossing_yarn_is_exp_of_minus_tau_times_its_chord() {
    let fabric = fabric(true);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    for name in ["obvhs-segments", "analytic"] {
        let backend = select::backends(geometry.tubes(), &[name]).unwrap();
        let light =
            DirectSunLight::new(&fabric, &geometry, backend[0].as_ref(), &zenith_sun()).unwrap();
        // Yarn 0's top at x = 0 lies right under the axis of yarn 1: the sun's ray crosses
        // it along a diameter.
        let v_under = 3.0;
        let under = point(&geometry, 0.0, v_under);
        assert!(under.position.x.abs() < 1e-9, "{}", under.position);
        let g = light.transmittance(&under);
        let want = (-TAU * 2.0 * RADIUS).exp();
        assert!((g - want).abs() < 1e-4, "{name}: G = {g}, want {want}");
        let c = light.radiance(&under, DVec3::Z);
        let lit = 1000.0 * phong(KD[0], 1.0, 1.0);
        assert!((f64::from(c.l1[0]) - lit * want).abs() < 1e-3 * lit);
        // Off to the side of the cover (|x| > r) the sun is unobstructed.
        assert_eq!(
            light.transmittance(&point(&geometry, 0.0, v_under + 0.5)),
            1.0
        );
    }
}

#[test]
fn rendered_pixels_agree_with_the_radiance_of_their_hit() {
    let fabric = fabric(true);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend = select::backends(geometry.tubes(), &["obvhs-segments"]).unwrap();
    let backend = backend[0].as_ref();
    let light = DirectSunLight::new(&fabric, &geometry, backend, &zenith_sun()).unwrap();
    let camera = Camera::look_at(
        DVec3::new(0.0, 0.0, 10.0),
        DVec3::ZERO,
        DVec3::Y,
        Projection::Orthographic { height_mm: 2.0 },
        41,
        41,
    )
    .unwrap();
    let image = integrator::render(
        &camera,
        &geometry,
        backend,
        &light,
        TAU,
        // The radiance of each pixel's hit alone: the yarn below does not show through.
        &RenderSettings {
            translucency: Translucency::Opaque,
            ..RenderSettings::pixel_centres()
        },
        &|| {},
    )
    .unwrap();
    let ids = image.channel("yarn_id.Y").unwrap();
    let depth = image.channel("depth.Z").unwrap();
    let nz = image.channel("normal.Z").unwrap();
    let centre = 20 * 41 + 20;
    // Straight down onto the crossing: the top of yarn 1 (z = 1.2) at 8.8 mm, normal +z, lit
    // fully: E (K_d/π + K_s (c+2)/2π).
    assert_eq!(ids[centre], 1.0);
    assert!((depth[centre] - 8.8).abs() < 1e-4, "{}", depth[centre]);
    assert!((nz[centre] - 1.0).abs() < 1e-6);
    let want = 1000.0 * phong(KD[0], 1.0, 1.0);
    assert!((f64::from(image.rgb()[centre][0]) - want).abs() < 1e-3 * want);
    // Along yarn 0 away from the crossing (x = ±0.5 .. ±1 mm): yarn 0, unshadowed.
    let right = 20 * 41 + 38;
    assert_eq!(ids[right], 0.0);
    assert!((f64::from(image.rgb()[right][0]) - want).abs() < 2e-2 * want);
    // Corners see neither yarn: background black, infinite depth.
    assert_eq!(ids[0], -1.0);
    assert!(depth[0].is_infinite());
    assert_eq!(image.rgb()[0], [0.0; 3]);
    // RGB is the sum of the layers.
    let l1 = image.channel("L1.G").unwrap();
    for (i, p) in image.rgb().iter().enumerate() {
        assert_eq!(p[1], l1[i]);
    }
}

#[test]
fn a_sun_below_the_horizon_is_refused() {
    let fabric = fabric(false);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend = select::backends(geometry.tubes(), &["obvhs-segments"]).unwrap();
    let mut sun = zenith_sun();
    sun.above_horizon = false;
    assert!(DirectSunLight::new(&fabric, &geometry, backend[0].as_ref(), &sun).is_err());
}

/// A pixel integrates what it covers: its value is the mean of the radiance of its sub-pixel
/// samples (the stratified offsets of `camera::pixel_samples`, traced one by one here), misses
/// counting as the black background. With every pixel integrated that holds everywhere; by
/// default (silhouettes) it holds where the 3 × 3 neighbourhood's centres see more than one
/// yarn or the background, and the other pixels are their centre's sample.
#[test]
fn a_pixel_is_the_mean_of_its_sub_pixel_samples() {
    use weavelight::rays::RayBackend;
    use weavelight::render::camera::pixel_samples;
    use weavelight::render::integrator::PixelIntegration;
    let fabric = fabric(true);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let backend = select::backends(geometry.tubes(), &["obvhs-segments"]).unwrap();
    let backend: &dyn RayBackend = backend[0].as_ref();
    let light = DirectSunLight::new(&fabric, &geometry, backend, &zenith_sun()).unwrap();
    let (w, h) = (23, 17);
    let camera = Camera::look_at(
        DVec3::new(0.3, -0.2, 10.0),
        DVec3::new(0.3, -0.2, 0.0),
        DVec3::Y,
        Projection::Orthographic { height_mm: 1.7 },
        w,
        h,
    )
    .unwrap();
    let shape = select::info(backend.name()).unwrap().shape;
    // The radiance and yarn of one camera sample.
    let sample = |px: usize, py: usize, offset: [f64; 2]| -> ([f64; 3], Option<u32>) {
        let ray = camera.ray(px, py, offset);
        match backend.closest_hit(&ray) {
            Some(hit) => {
                let point = integrator::surface_point(&geometry, shape, &hit);
                let r = light.radiance(&point, -ray.dir().as_dvec3()).total();
                ([r.x, r.y, r.z].map(f64::from), Some(hit.yarn))
            }
            None => ([0.0; 3], None),
        }
    };
    let centre_id = |px: usize, py: usize| sample(px, py, [0.5, 0.5]).1;
    let on_silhouette = |px: usize, py: usize| {
        let here = centre_id(px, py);
        (py.saturating_sub(1)..=(py + 1).min(h - 1))
            .any(|y| (px.saturating_sub(1)..=(px + 1).min(w - 1)).any(|x| centre_id(x, y) != here))
    };
    let default = RenderSettings::default();
    assert_eq!(
        default.samples_per_pixel,
        integrator::DEFAULT_SAMPLES_PER_PIXEL
    );
    assert_eq!(default.integration, PixelIntegration::Silhouettes);
    // Each sample is its first hit's radiance here (what lies behind has a test of its own).
    let opaque = |s: RenderSettings| RenderSettings {
        translucency: Translucency::Opaque,
        ..s
    };
    for settings in [opaque(default), opaque(RenderSettings::everywhere(16, 7))] {
        let image = integrator::render(&camera, &geometry, backend, &light, TAU, &settings, &|| {})
            .unwrap();
        let (mut integrated, mut partial) = (0, 0);
        for py in 0..h {
            for px in 0..w {
                let want = if settings.integration == PixelIntegration::Everywhere
                    || on_silhouette(px, py)
                {
                    integrated += 1;
                    let offsets = pixel_samples(
                        settings.samples_per_pixel,
                        settings.seed,
                        (py * w + px) as u64,
                    );
                    assert_eq!(offsets.len(), settings.samples_per_pixel);
                    let samples: Vec<_> = offsets.iter().map(|&o| sample(px, py, o)).collect();
                    let hits = samples.iter().filter(|s| s.1.is_some()).count();
                    partial += usize::from(hits > 0 && hits < samples.len());
                    std::array::from_fn(|c| {
                        samples.iter().map(|s| s.0[c]).sum::<f64>() / samples.len() as f64
                    })
                } else {
                    sample(px, py, [0.5, 0.5]).0
                };
                for (c, want) in want.iter().enumerate() {
                    let got = f64::from(image.rgb()[py * w + px][c]);
                    assert!(
                        (got - want).abs() <= 1e-5 * want.max(1.0),
                        "{:?}: pixel ({px}, {py}) channel {c}: {got} against {want}",
                        settings.integration,
                    );
                }
            }
        }
        assert!(partial > 0, "the frame holds silhouette pixels");
        if settings.integration == PixelIntegration::Silhouettes {
            assert!(integrated < w * h, "not every pixel is on a silhouette");
        }
    }
}

/// A surface radiance of one constant value per yarn, Lambertian, and the glossy lobe its
/// surfaces mirror other yarns with (if any): what a camera ray adds from each surface it sees
/// or mirrors is then known exactly.
struct ConstantPerYarn([f32; 2], Option<weavelight::light::radiance::Phong>);

impl SurfaceRadiance for ConstantPerYarn {
    fn radiance(
        &self,
        point: &SurfacePoint,
        _to_viewer: DVec3,
    ) -> weavelight::light::RadianceComponents {
        weavelight::light::RadianceComponents {
            l2: glam::Vec3::splat(self.0[point.yarn as usize]),
            ..Default::default()
        }
    }

    fn glossy_surface(&self, _yarn: u32) -> Option<weavelight::light::radiance::Phong> {
        self.1
    }
}

/// Seen through the weft yarn above it, the warp yarn's radiance arrives times `exp(−τ L)`, `L`
/// the chord through the weft: `2 √(r² − d²)` at a distance `d` from the weft's axis, looking
/// straight down (the weft runs along y, the warp along x below it). With the weft black and
/// the warp of radiance 1, a pixel is that transmittance; beside the weft it is 1, and opaque
/// yarns show nothing of the warp where the weft covers it. Checked on the exact round tubes
/// of both backends.
#[test]
fn a_yarn_behind_another_shows_through_it_by_the_chord_s_transmittance() {
    let fabric = fabric(true);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let light = ConstantPerYarn([1.0, 0.0], None);
    // One pixel row across the weft along x, at y = 0 over the warp's axis.
    let (w, h) = (41, 1);
    let width_mm = 0.8;
    let camera = Camera::look_at(
        DVec3::new(0.0, 0.0, 10.0),
        DVec3::ZERO,
        DVec3::Y,
        Projection::Orthographic {
            height_mm: width_mm * h as f64 / w as f64,
        },
        w,
        h,
    )
    .unwrap();
    for name in ["embree-curve", "obvhs-segments"] {
        let backend = select::backends(geometry.tubes(), &[name]).unwrap();
        let backend = backend[0].as_ref();
        let render = |translucency| {
            let settings = RenderSettings {
                translucency,
                ..RenderSettings::pixel_centres()
            };
            integrator::render(&camera, &geometry, backend, &light, TAU, &settings, &|| {}).unwrap()
        };
        let see_through = render(Translucency::SeeThrough);
        let opaque = render(Translucency::Opaque);
        let mut inside = 0;
        for px in 0..w {
            let x = (px as f64 + 0.5) / w as f64 * width_mm - 0.5 * width_mm;
            let chord = 2.0 * (RADIUS * RADIUS - x * x).max(0.0).sqrt();
            let want = (-TAU * chord).exp();
            let got = f64::from(see_through.rgb()[px][0]);
            assert!(
                (got - want).abs() < 2e-3 * want + 1e-6,
                "{name}: x = {x:.3} mm: {got} against exp(-τ·{chord:.4}) = {want}"
            );
            // Through the weft it is L3's; the L2 layer is the first surface's, black there.
            let l3 = see_through.channel("L3.R").unwrap()[px];
            let covered = chord > 0.0;
            if covered {
                inside += 1;
                assert_eq!(f64::from(l3), got, "{name}: x = {x:.3}");
                assert_eq!(opaque.rgb()[px][0], 0.0, "{name}: x = {x:.3}");
            } else {
                assert_eq!(opaque.rgb()[px][0], 1.0, "{name}: x = {x:.3}");
            }
        }
        assert!(inside > 15, "{name}: only {inside} pixels over the weft");
    }
}

/// Seen from straight above, the weft's flanks steeper than 45° mirror what lies below them:
/// over the warp (|y| < r) that is the warp, of radiance 1, so L3 there is the lobe's
/// reflectance `K_s cos θ_v (c + 2)/(c + 1)` and nothing else; the weft's top half mirrors
/// the sky (not this term), and the warp mirrors the black weft or nothing. Checked pixel by
/// pixel on both backends' exact round tubes, against the render without mirrored yarns.
#[test]
fn a_glossy_flank_mirrors_the_yarn_beside_it_by_the_lobe_s_reflectance() {
    let fabric = fabric(true);
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let phong = weavelight::light::radiance::Phong {
        kd: [0.0; 3],
        ks: 0.3,
        exponent: 10.0,
    };
    let light = ConstantPerYarn([1.0, 0.0], Some(phong));
    let (n, size_mm) = (81, 1.2);
    let camera = Camera::look_at(
        DVec3::new(0.0, 0.0, 10.0),
        DVec3::ZERO,
        DVec3::Y,
        Projection::Orthographic { height_mm: size_mm },
        n,
        n,
    )
    .unwrap();
    for name in ["embree-curve", "obvhs-segments"] {
        let backend = select::backends(geometry.tubes(), &[name]).unwrap();
        let backend = backend[0].as_ref();
        let render = |mirror_yarns| {
            let settings = RenderSettings {
                translucency: Translucency::Opaque,
                mirror_yarns,
                ..RenderSettings::pixel_centres()
            };
            integrator::render(&camera, &geometry, backend, &light, TAU, &settings, &|| {}).unwrap()
        };
        let (with, without) = (render(true), render(false));
        let (l3, l3_without) = (
            with.channel("L3.R").unwrap(),
            without.channel("L3.R").unwrap(),
        );
        let (ids, nz) = (
            with.channel("yarn_id.Y").unwrap(),
            with.channel("normal.Z").unwrap(),
        );
        let mut mirrored = 0;
        for py in 0..n {
            for px in 0..n {
                let i = py * n + px;
                assert_eq!(l3_without[i], 0.0, "{name}: nothing else adds to L3 here");
                let (x, y) = (
                    (px as f64 + 0.5) / n as f64 * size_mm - 0.5 * size_mm,
                    0.5 * size_mm - (py as f64 + 0.5) / n as f64 * size_mm,
                );
                let got = f64::from(l3[i]);
                if ids[i] != 1.0 {
                    assert_eq!(got, 0.0, "{name}: ({x:.3}, {y:.3}) is not on the weft");
                    continue;
                }
                let want = phong.mirror_reflectance(f64::from(nz[i]));
                if x.abs() > 0.8 * RADIUS && y.abs() < 0.8 * RADIUS {
                    // Steeper than 53°: the mirror ray goes down onto the warp.
                    assert!(
                        (got - want).abs() < 1e-5,
                        "{name}: ({x:.3}, {y:.3}): {got} against {want}"
                    );
                    mirrored += 1;
                } else if x.abs() < 0.6 * RADIUS || y.abs() > 1.2 * RADIUS {
                    // Gentler than 37°, or beside the warp: the mirror ray leaves upwards or
                    // misses the warp.
                    assert_eq!(got, 0.0, "{name}: ({x:.3}, {y:.3})");
                }
            }
        }
        assert!(
            mirrored > 40,
            "{name}: only {mirrored} pixels mirror the warp"
        );
    }
}
