//! The volumetric reference (`render::reference`) against answers known without it: limit
//! cases of the medium, energy conservation, the 1/√spp law of its error estimate, its
//! determinism, the geometry questions its walk asks of Embree, and the baked method on the
//! paper's scene.

mod common;

use common::scene::Scene;
use glam::{DVec3, Vec3};
use weavelight::bake::{self, BakeParams};
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{Sun, SunParams};
use weavelight::rays::{Ray, select};
use weavelight::render::camera::{Camera, Projection, View};
use weavelight::render::direct::DirectSunLight;
use weavelight::render::integrator::{self, RenderSettings, Translucency};
use weavelight::render::reference::{
    ReferenceImage, ReferenceScene, ReferenceSettings, render_reference,
};
use weavelight::weave::{self, Fabric, Material, YarnPath, YarnSet};

const RADIUS: f64 = 0.2;

fn material(tau: f64, albedo: [f64; 3], kd: [f64; 3], ks: f64) -> Material {
    Material {
        name: "test".into(),
        tau_per_mm: tau,
        albedo,
        kd,
        ks,
        phong_exponent: 10.0,
        hg_g: 0.0,
        ior: None,
    }
}

fn straight(set: YarnSet, from: DVec3, to: DVec3) -> YarnPath {
    YarnPath {
        set,
        index: 0,
        section: weavelight::weave::Section::circle(RADIUS),
        material: 0,
        control_points: vec![from, 0.5 * (from + to), to],
        periodic: false,
    }
}

/// One straight yarn along x from −1 to 1 mm in z = 0.
fn single_yarn(m: Material) -> Fabric {
    Fabric {
        name: "single".into(),
        materials: vec![m],
        yarns: vec![straight(
            YarnSet::Warp,
            DVec3::new(-1.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
        )],
        repeat: None,
    }
}

/// The paper's scene with every material's medium replaced by `tau` and `albedo` and its
/// surface by `kd`, `ks` (None keeps the file's).
fn paper_with(
    tau: Option<f64>,
    albedo: Option<[f64; 3]>,
    surface: Option<([f64; 3], f64)>,
) -> Fabric {
    let mut fabric = weave::load(std::path::Path::new(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/weaves/paper.toml"
    )))
    .unwrap();
    for m in &mut fabric.materials {
        if let Some(t) = tau {
            m.tau_per_mm = t;
        }
        if let Some(a) = albedo {
            m.albedo = a;
        }
        if let Some((kd, ks)) = surface {
            m.kd = kd;
            m.ks = ks;
        }
    }
    fabric
}

/// The sun at 12:00 in Moscow on 21 June (the renderer's default).
fn noon() -> Sun {
    Sun::lighting(&SunParams::default()).unwrap()
}

/// A white sun of 1000 W/m² per channel towards `to_sun` (unit).
fn white_sun(to_sun: DVec3) -> Sun {
    let elevation = to_sun.z.asin().to_degrees();
    Sun {
        elevation_deg: elevation,
        apparent_elevation_deg: elevation,
        azimuth_deg: to_sun.x.atan2(to_sun.y).to_degrees().rem_euclid(360.0),
        zenith_deg: 90.0 - elevation,
        air_mass: Some(1.0),
        declination_deg: 0.0,
        distance_au: 1.0,
        irradiance_w_m2: 1000.0,
        illuminance_lux: 1.0e5,
        rgb: [1000.0; 3],
        above_horizon: true,
    }
}

impl Scene {
    fn camera(&self, view: View, size: usize) -> Camera {
        let (lo, hi) = self.geometry.bounds();
        Camera::framing(view, (lo.as_dvec3(), hi.as_dvec3()), false, size, size).unwrap()
    }

    fn reference(&self, camera: &Camera, sun: &Sun, settings: ReferenceSettings) -> ReferenceImage {
        self.reference_under(camera, sun, None, settings)
    }

    /// The reference under the sun and, where given, the sky.
    fn reference_under(
        &self,
        camera: &Camera,
        sun: &Sun,
        sky: Option<&weavelight::light::sky::Sky>,
        settings: ReferenceSettings,
    ) -> ReferenceImage {
        let scene = ReferenceScene {
            fabric: &self.fabric,
            geometry: &self.geometry,
            backend: self.backend.as_ref(),
            camera,
            sun,
            sky,
        };
        render_reference(&scene, &settings, &|| {}).unwrap()
    }
}

fn settings(spp: usize, seed: u64, max_bounces: u32) -> ReferenceSettings {
    ReferenceSettings {
        samples_per_pixel: spp,
        seed,
        max_bounces,
    }
}

fn layer(image: &ReferenceImage, name: &str) -> Vec<[f32; 3]> {
    let c = |s: &str| {
        image
            .image
            .channel(&format!("{name}.{s}"))
            .unwrap()
            .to_vec()
    };
    let (r, g, b) = (c("R"), c("G"), c("B"));
    (0..r.len()).map(|i| [r[i], g[i], b[i]]).collect()
}

/// Albedo 0 and no air hops: nothing scatters, so the reference is its surface term alone —
/// and that is the `--direct-only` renderer's L1 pixel for pixel (both use the bake's
/// energy-normalised Phong).
#[test]
fn opaque_black_medium_is_the_surface_term_alone() {
    let s = Scene::new(paper_with(
        None,
        Some([0.0; 3]),
        Some(([0.09, 0.05, 0.02], 0.0)),
    ));
    let sun = noon();
    let camera = s.camera(View::Oblique, 96);
    // One sample, the pixel's centre in both.
    let reference = s.reference(&camera, &sun, settings(1, 3, 0));
    let direct = DirectSunLight::new(&s.fabric, &s.geometry, s.backend.as_ref(), &sun).unwrap();
    let baked_l1 = integrator::render(
        &camera,
        &s.geometry,
        s.backend.as_ref(),
        &direct,
        s.fabric.largest_tau_per_mm(),
        // The reference with no air hop sees nothing behind the first surface.
        &RenderSettings {
            translucency: Translucency::Opaque,
            ..RenderSettings::everywhere(1, 3)
        },
        &|| {},
    )
    .unwrap();
    let mut lit = 0;
    for (i, (r, d)) in reference.image.rgb().iter().zip(baked_l1.rgb()).enumerate() {
        for c in 0..3 {
            let want = d[c];
            assert!(
                (r[c] - want).abs() <= 1e-5 * want.abs().max(1.0),
                "pixel {i} channel {c}: reference {} vs L1 {want}",
                r[c]
            );
        }
        lit += usize::from(d[1] > 0.0);
    }
    assert!(lit > 200, "only {lit} lit pixels");
    assert!(layer(&reference, "L2").iter().flatten().all(|&x| x == 0.0));
    assert!(layer(&reference, "L3").iter().flatten().all(|&x| x == 0.0));
}

/// τ = 0: the medium is transparent, nothing scatters inside; with no air hops the image is
/// L1 alone and L2 is exactly zero. At a small τ single scattering bounds L2: its
/// expectation per pixel is at most `α E τ ℓ / 4π`, ℓ the chord through the yarn (below
/// 3 · 2r for these gently crimped yarns seen from the top), so the mean over yarn pixels is
/// below that too; and it is not zero.
#[test]
fn transparent_medium_leaves_only_the_surface_term() {
    let sun = noon();
    let s = Scene::new(paper_with(Some(0.0), None, None));
    let camera = s.camera(View::Top, 32);
    let r = s.reference(&camera, &sun, settings(2, 1, 0));
    for (rgb, l1) in r.image.rgb().iter().zip(layer(&r, "L1")) {
        assert_eq!(*rgb, l1);
    }
    assert!(layer(&r, "L2").iter().flatten().all(|&x| x == 0.0));

    let tau = 0.01;
    let s = Scene::new(paper_with(Some(tau), None, None));
    let r = s.reference(&camera, &sun, settings(8, 1, 0));
    let e = sun.rgb.iter().copied().fold(0.0, f64::max);
    let bound = 0.9 * e * tau * 3.0 * 2.0 * RADIUS / (4.0 * std::f64::consts::PI);
    let ids = r.image.channel("yarn_id.Y").unwrap();
    let yarn_l2: Vec<f64> = layer(&r, "L2")
        .iter()
        .zip(ids)
        .filter(|(_, id)| **id >= 0.0)
        .map(|(p, _)| f64::from(p[0]))
        .collect();
    let mean = yarn_l2.iter().sum::<f64>() / yarn_l2.len() as f64;
    assert!(
        mean > 0.0 && mean <= bound,
        "mean red L2 {mean} vs bound {bound}"
    );
}

/// A white medium (albedo 1) behind a black surface (K_d = K_s = 0) on one isolated yarn absorbs
/// nothing and adds nothing: all the sunlight that scatters in it leaves it. Of the beam entering
/// (power `E · 2r · length` for a sun perpendicular to the yarn), the part crossing unscattered,
/// `exp(−τ · 2√(r² − d²))` at distance `d` from the axis, goes on as the sun's own beam (no camera
/// sees it); the rest must come out as the radiance the reference computes. That power is `∫ I(ω)
/// dω` over the sphere of view directions, `I(ω)` the sum of radiance × pixel area of an
/// orthographic image from ω covering the yarn, estimated from uniformly random ω with its standard
/// error.
#[test]
fn white_medium_conserves_energy() {
    let tau = 5.0;
    let s = Scene::new(single_yarn(material(tau, [1.0; 3], [0.0; 3], 0.0)));
    let sun = white_sun(DVec3::new(0.0, 0.05, 1.0).normalize());
    let (out, se) = power_leaving(&s, &sun, 96);
    let length = s.geometry.yarns()[0].length();
    // Midpoint rule over d: its error (~1e-6) is far below the Monte Carlo error.
    let steps = 100_000;
    let ballistic = (0..steps)
        .map(|i| {
            let d = RADIUS * (-1.0 + 2.0 * (i as f64 + 0.5) / steps as f64);
            (-tau * 2.0 * (RADIUS * RADIUS - d * d).sqrt()).exp()
        })
        .sum::<f64>()
        / steps as f64;
    let incoming = 1000.0 * 2.0 * RADIUS * length;
    let scattered = incoming * (1.0 - ballistic);
    println!(
        "power out {:.2} ± {:.2}, scattered in {scattered:.2} of {incoming:.2} entering \
         (W/m² · mm²)",
        out[0], se[0]
    );
    assert!(
        (out[0] - scattered).abs() < 4.0 * se[0],
        "power out {} ± {} vs scattered in {scattered}",
        out[0],
        se[0]
    );
}

/// An absorbing, coloured medium: the power leaving the isolated yarn in all directions equals what
/// the photon walker (`optics::walker`, the code the bake's F comes from, but no table) says leaves
/// a straight cylinder — per unit length `E r ∫ cos ψ [R(ψ) − exp(−2τr cos ψ)] dψ` over the lit
/// half, `R(ψ)` the walker's total reflectance for light arriving at `ψ` from the normal in the
/// cross-section plane, less the unscattered beam — channel by channel, within the two standard
/// errors combined.
#[test]
fn absorbing_medium_returns_what_the_photon_walker_says() {
    use weavelight::optics::{Launch, Medium, Shape, Walker};
    let (tau, albedo) = (5.0, [0.9, 0.5, 0.2]);
    let s = Scene::new(single_yarn(material(tau, albedo, [0.0; 3], 0.0)));
    let sun = white_sun(DVec3::new(0.0, 0.05, 1.0).normalize());
    let (out, se) = power_leaving(&s, &sun, 128);
    let walker = Walker::new(
        Shape::cylinder(RADIUS).unwrap(),
        Medium::new(tau, albedo, 0.0, None).unwrap(),
    );
    // Midpoint rule over ψ ∈ [0, π/2), doubled by symmetry.
    let nodes = 32;
    let h = std::f64::consts::FRAC_PI_2 / nodes as f64;
    let length = s.geometry.yarns()[0].length();
    let scale = 1000.0 * RADIUS * length * 2.0 * h;
    let (mut want, mut want_var) = ([0.0; 3], [0.0; 3]);
    for k in 0..nodes {
        let psi = (k as f64 + 0.5) * h;
        let omega = DVec3::new(0.0, psi.sin(), psi.cos());
        let summary = walker.run(Launch::Direction(omega), 40_000, 100 + k as u64);
        let ballistic = (-2.0 * tau * RADIUS * psi.cos()).exp();
        for c in 0..3 {
            want[c] += scale * psi.cos() * (summary.reflectance.mean[c] - ballistic);
            want_var[c] += (scale * psi.cos() * summary.reflectance.se[c]).powi(2);
        }
    }
    for c in 0..3 {
        let tolerance = 4.0 * se[c].hypot(want_var[c].sqrt());
        println!(
            "channel {c}: reference {:.2} ± {:.2}, walker {:.2} ± {:.2}",
            out[c],
            se[c],
            want[c],
            want_var[c].sqrt()
        );
        assert!(
            (out[c] - want[c]).abs() < tolerance,
            "channel {c}: reference {} vs walker {} (tolerance {tolerance})",
            out[c],
            want[c]
        );
    }
}

/// The phase function is applied the right way round: in the single-scattering limit the radiance
/// an optically thin yarn sends towards the eye is `α E τ ℓ p(cos θ)`, θ the angle between the
/// sunlight's direction of travel and the direction to the eye. With the sun overhead, an eye below
/// looks along the forward lobe and one above along the backward one: the ratio of the two images
/// is `p(1)/p(−1) = ((1 + g)/(1 − g))³` (6.4 for g = 0.3; the wrong way round would give its
/// inverse). τr = 0.01, so attenuation and multiple scattering shift it by about a percent; Monte
/// Carlo noise is a few percent.
#[test]
fn forward_scattering_sends_light_on_not_back() {
    let g = 0.3;
    let mut m = material(0.05, [1.0; 3], [0.0; 3], 0.0);
    m.hg_g = g;
    let s = Scene::new(single_yarn(m));
    // Tilted off the exact vertical, where Embree reports a straight yarn's hits many times.
    let sun = white_sun(DVec3::new(0.0, 0.01, 1.0).normalize());
    let image_sum = |to_eye: DVec3| -> f64 {
        let camera = Camera::look_at(
            3.0 * to_eye,
            DVec3::ZERO,
            DVec3::X,
            Projection::Orthographic { height_mm: 0.3 },
            12,
            12,
        )
        .unwrap();
        let r = s.reference(&camera, &sun, settings(512, 3, 0));
        r.image.rgb().iter().map(|p| f64::from(p[0])).sum()
    };
    let below = image_sum(DVec3::new(0.0, -0.01, -1.0).normalize());
    let above = image_sum(DVec3::new(0.0, 0.01, 1.0).normalize());
    let want = ((1.0 + g) / (1.0 - g)).powi(3);
    let ratio = below / above;
    println!("below/above {ratio:.3}, single scattering {want:.3}");
    assert!(
        (ratio / want - 1.0).abs() < 0.15,
        "below/above {ratio}, single scattering says {want}"
    );
}

/// The power leaving the single yarn of `s` under `sun`, `∫ I(ω) dω` over the sphere, from
/// orthographic images in `directions` uniformly random directions: mean and standard error
/// per channel, W/m² · mm².
fn power_leaving(s: &Scene, sun: &Sun, directions: usize) -> ([f64; 3], [f64; 3]) {
    use rand::Rng;
    let size = 24;
    let height_mm = 2.6;
    let pixel_area = (height_mm / size as f64).powi(2);
    let mut rng = weavelight::optics::walker::stream_rng(5, 0);
    let intensities: Vec<[f64; 3]> = (0..directions)
        .map(|k| {
            let z: f64 = 2.0 * rng.random::<f64>() - 1.0;
            let phi = std::f64::consts::TAU * rng.random::<f64>();
            let rho = (1.0 - z * z).sqrt();
            let to_eye = DVec3::new(rho * phi.cos(), rho * phi.sin(), z);
            let up = if z.abs() < 0.9 { DVec3::Z } else { DVec3::Y };
            let camera = Camera::look_at(
                3.0 * to_eye,
                DVec3::ZERO,
                up,
                Projection::Orthographic { height_mm },
                size,
                size,
            )
            .unwrap();
            let r = s.reference(&camera, sun, settings(2, k as u64, 1));
            assert_eq!(r.lost_paths, 0, "view {to_eye}");
            let mut sum = [0.0; 3];
            for p in r.image.rgb() {
                for c in 0..3 {
                    sum[c] += f64::from(p[c]) * pixel_area;
                }
            }
            sum
        })
        .collect();
    let n = directions as f64;
    let four_pi = 4.0 * std::f64::consts::PI;
    let (mut mean, mut se) = ([0.0; 3], [0.0; 3]);
    for c in 0..3 {
        let m = intensities.iter().map(|i| i[c]).sum::<f64>() / n;
        let var = intensities.iter().map(|i| (i[c] - m).powi(2)).sum::<f64>() / (n - 1.0);
        mean[c] = four_pi * m;
        se[c] = four_pi * (var / n).sqrt();
    }
    (mean, se)
}

/// The image mean's standard error falls as 1/√spp (ratio ½ from spp to 4 spp, within the
/// error of the variance estimates over a thousand pixels), and it is honest: the means of
/// independent seeds scatter by it.
#[test]
fn standard_error_falls_as_one_over_root_spp_and_is_honest() {
    let s = Scene::new(paper_with(None, None, None));
    let sun = noon();
    let camera = s.camera(View::Top, 32);
    let low = s.reference(&camera, &sun, settings(4, 1, 1));
    let high = s.reference(&camera, &sun, settings(16, 2, 1));
    for c in 0..3 {
        let ratio = high.mean_stderr[c] / low.mean_stderr[c];
        assert!((0.4..0.6).contains(&ratio), "channel {c}: SE ratio {ratio}");
        let gap = (high.mean_rgb[c] - low.mean_rgb[c]).abs();
        let se = low.mean_stderr[c].hypot(high.mean_stderr[c]);
        assert!(
            gap < 4.0 * se,
            "channel {c}: means differ by {gap}, SE {se}"
        );
    }
    // Twelve seeds at 4 spp: the spread of their means against the SE each one claims.
    let runs: Vec<ReferenceImage> = (10..22)
        .map(|seed| s.reference(&camera, &sun, settings(4, seed, 1)))
        .collect();
    let m: Vec<f64> = runs.iter().map(|r| r.mean_rgb[0]).collect();
    let mean = m.iter().sum::<f64>() / m.len() as f64;
    let spread = (m.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (m.len() - 1) as f64).sqrt();
    let claimed = runs.iter().map(|r| r.mean_stderr[0]).sum::<f64>() / runs.len() as f64;
    // With 11 degrees of freedom the sample spread lies within [0.43, 1.71] × σ at 99.9 %
    // (χ²₁₁ quantiles 2.0 and 32.3).
    assert!(
        (0.43..1.71).contains(&(spread / claimed)),
        "spread {spread} vs claimed SE {claimed}"
    );
}

/// Each pixel's standard error is honest: two seeds' images differ, pixel by pixel, by what
/// their standard errors say. Samples stratified over the pixel scatter more than their mean
/// does, so their spread alone claimed 14–25 % too much noise (the ratio below was 0.64–0.78).
#[test]
fn per_pixel_standard_error_is_the_scatter_between_seeds() {
    let s = Scene::new(paper_with(None, None, None));
    let sun = noon();
    let camera = s.camera(View::Oblique, 96);
    let a = s.reference(&camera, &sun, settings(16, 3, 1));
    let b = s.reference(&camera, &sun, settings(16, 4, 1));
    let (mut observed, mut claimed) = (0.0, 0.0);
    for i in 0..a.variance.len() {
        let (x, y) = (a.image.rgb()[i], b.image.rgb()[i]);
        if x == [0.0; 3] && y == [0.0; 3] {
            continue;
        }
        for c in 0..3 {
            observed += f64::from(x[c] - y[c]).powi(2);
            claimed += f64::from(a.variance[i][c] + b.variance[i][c]);
        }
    }
    let ratio = observed / claimed;
    assert!(
        (0.85..1.15).contains(&ratio),
        "squared difference / claimed variance {ratio}"
    );
}

/// Same seed, 1 or 2 threads: the same image, bit for bit, every layer.
#[test]
fn one_or_two_threads_give_identical_images() {
    let s = Scene::new(paper_with(None, None, None));
    let sun = noon();
    let camera = s.camera(View::Oblique, 24);
    let render = |threads: usize| {
        common::on_threads(threads, || s.reference(&camera, &sun, settings(3, 9, 1)))
    };
    let (one, two) = (render(1), render(2));
    assert_eq!(one.image.rgb(), two.image.rgb());
    for name in one.image.channel_names() {
        let (a, b) = (
            one.image.channel(name).unwrap(),
            two.image.channel(name).unwrap(),
        );
        assert!(
            a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits()),
            "channel {name}"
        );
    }
    assert_eq!(one.mean_stderr, two.mean_stderr);
}

/// What the walk asks of the backend from inside a tube, on every round-tube backend the
/// reference may use: the first surface along a ray from an interior point is the yarn's exit
/// (outward normal, at the chord's far end), and the length inside yarns towards the sun
/// counts from the start point — the rest of its own yarn plus every other yarn crossed.
#[test]
fn rays_from_inside_a_tube_find_the_exit_and_count_from_the_start() {
    let mut fabric = single_yarn(material(5.0, [0.5; 3], [0.0; 3], 0.0));
    // A second yarn along y crossing 1 mm above the first at x = 0.
    fabric.yarns.push(straight(
        YarnSet::Weft,
        DVec3::new(0.0, -1.0, 1.0),
        DVec3::new(0.0, 1.0, 1.0),
    ));
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    for name in ["embree-curve", "embree-linear", "obvhs-segments"] {
        let backend = select::backends(geometry.tubes(), &[name])
            .unwrap()
            .remove(0);
        for (x, offset, dir) in [
            (0.37, 0.0, Vec3::Z),
            (0.41, 0.1, Vec3::Z),
            (0.53, 0.15, Vec3::new(0.0, 0.6, 0.8)),
            (0.61, -0.19, Vec3::new(0.3, 0.0, 1.0)),
            (0.0, 0.0, Vec3::Z),
        ] {
            let origin = Vec3::new(x, offset, 0.0);
            let ray = Ray::infinite(origin, dir).unwrap();
            let d = ray.dir().as_dvec3();
            // Exact exit distance from the cylinder y² + z² = r², origin on z = 0.
            let (a, b, c) = (
                d.y * d.y + d.z * d.z,
                2.0 * f64::from(offset) * d.y,
                f64::from(offset).powi(2) - RADIUS * RADIUS,
            );
            let t = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
            // Straight up from the first yarn's axis at x = 0 the ray also crosses the second
            // yarn along its diameter.
            let others = if x == 0.0 { 2.0 * RADIUS } else { 0.0 };
            let hit = backend.closest_hit(&ray).expect("the exit");
            assert!(!hit.is_entry(&ray), "{name}, offset {offset}: an entry");
            assert_eq!(hit.yarn, 0);
            assert!(
                (f64::from(hit.t) - t).abs() < 1e-4,
                "{name}: exit at {} vs {t}",
                hit.t
            );
            let inside = backend.attenuation_length(&ray, None);
            assert!(
                (f64::from(inside) - t - others).abs() < 1e-4,
                "{name}: length {inside} vs {}",
                t + others
            );
            let skipping = backend.attenuation_length(&ray, Some(0));
            assert!(
                (f64::from(skipping) - others).abs() < 1e-4,
                "{name}: {skipping}"
            );
        }
    }
}

/// Awkward cases stay finite and non-negative: a sun 0.5° above the horizon, camera rays
/// grazing a yarn's silhouette, and both on the paper's scene.
#[test]
fn grazing_rays_and_a_low_sun_stay_finite_and_non_negative() {
    let check = |r: &ReferenceImage| {
        for p in r.image.rgb() {
            assert!(p.iter().all(|x| x.is_finite() && *x >= 0.0), "{p:?}");
        }
        assert!(r.mean_stderr.iter().all(|x| x.is_finite()));
    };
    let low = white_sun(DVec3::new(
        0.0,
        -(0.5f64.to_radians().cos()),
        0.5f64.to_radians().sin(),
    ));
    let s = Scene::new(paper_with(None, None, None));
    let r = s.reference(&s.camera(View::Oblique, 24), &low, settings(4, 1, 1));
    check(&r);
    assert!(r.mean_rgb[0] > 0.0);
    // A 1 µm-wide image straddling the silhouette of a straight yarn, seen along −z.
    let s = Scene::new(single_yarn(material(5.0, [0.9; 3], [0.1; 3], 0.04)));
    for sun in [white_sun(DVec3::Z), low] {
        let camera = Camera::look_at(
            DVec3::new(0.0, RADIUS, 3.0),
            DVec3::new(0.0, RADIUS, 0.0),
            DVec3::Y,
            Projection::Orthographic { height_mm: 1e-3 },
            8,
            8,
        )
        .unwrap();
        let r = s.reference(&camera, &sun, settings(8, 2, 1));
        check(&r);
        assert_eq!(r.lost_paths, 0);
    }
}

/// Refused inputs name the reason.
#[test]
fn refractive_and_mixed_tau_materials_are_refused() {
    let sun = noon();
    let mut m = material(5.0, [0.5; 3], [0.1; 3], 0.0);
    m.ior = Some(1.5);
    let s = Scene::new(single_yarn(m));
    let camera = s.camera(View::Top, 4);
    let scene = ReferenceScene {
        fabric: &s.fabric,
        geometry: &s.geometry,
        backend: s.backend.as_ref(),
        camera: &camera,
        sun: &sun,
        sky: None,
    };
    let err = render_reference(&scene, &settings(1, 1, 1), &|| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("ior 1.5") && err.contains("index-matched"),
        "{err}"
    );
    let err = render_reference(&scene, &settings(0, 1, 1), &|| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("at least 1"), "{err}");
    let mut down = sun;
    down.above_horizon = false;
    let scene = ReferenceScene {
        sun: &down,
        sky: None,
        ..scene
    };
    let err = render_reference(&scene, &settings(1, 1, 1), &|| {})
        .unwrap_err()
        .to_string();
    assert!(err.contains("below the horizon"), "{err}");

    let mut fabric = single_yarn(material(5.0, [0.5; 3], [0.1; 3], 0.0));
    fabric.materials.push(Material {
        name: "dense".into(),
        ..material(8.0, [0.5; 3], [0.1; 3], 0.0)
    });
    let s = self::Scene::new(fabric);
    let scene = ReferenceScene {
        fabric: &s.fabric,
        geometry: &s.geometry,
        backend: s.backend.as_ref(),
        camera: &camera,
        sun: &sun,
        sky: None,
    };
    let err = render_reference(&scene, &settings(1, 1, 1), &|| {})
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("differ in extinction") && err.contains("dense 8/mm"),
        "{err}"
    );
}

/// The baked method against the truth (the reference at full transport) on the paper's scene
/// at low resolution, by the metric of every accuracy figure (`chart::measure`): per-pixel
/// relative RMSE and the mean error per channel are printed (the chart states them at its
/// size); the assertion is a loose sanity bound — mean within 50 % per channel — that a
/// normalisation error (a lost π or 4π, a factor 2) or a missing term would break. The gap that
/// remains is the baked model's own bias, charted in `docs/bench/chart.md`.
#[test]
fn baked_method_is_near_the_reference_on_the_paper_scene() {
    let path = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml"));
    let s = Scene::new(weave::load(path).unwrap());
    let suns = bake::sun_positions(&[SunParams::default()]).unwrap();
    let cache = tempfile::tempdir().unwrap();
    let baked = bake::bake(
        path,
        &suns,
        &BakeParams::default(),
        Some(&bake::cache::BssrdfCache::new(cache.path(), u64::MAX)),
        &|_| {},
    )
    .unwrap();
    let lighting = &baked.bake.times[0].lighting;
    let camera = s.camera(View::Top, 48);
    let b = integrator::render(
        &camera,
        &s.geometry,
        s.backend.as_ref(),
        lighting,
        s.fabric.largest_tau_per_mm(),
        &RenderSettings::everywhere(4, 1),
        &|| {},
    )
    .unwrap();
    // The default bake holds the sky's light, so the truth is lit by the same sky.
    let sky = BakeParams::default()
        .sky
        .expect("the default bake has a sky")
        .over(&suns[0])
        .unwrap();
    let r = s.reference_under(
        &camera,
        &suns[0].sun,
        Some(&sky),
        settings(16, 1, weavelight::render::reference::DEFAULT_MAX_BOUNCES),
    );
    let mean = |img: &[[f32; 3]]| -> [f64; 3] {
        let mut m = [0.0; 3];
        for p in img {
            for c in 0..3 {
                m[c] += f64::from(p[c]) / img.len() as f64;
            }
        }
        m
    };
    let accuracy = weavelight::chart::measure::Truth::new(&r.image, &r.variance).compare(&b);
    let mb = mean(b.rgb());
    for layer_name in ["L1", "L2", "L3"] {
        let lb = {
            let c = |s: &str| b.channel(&format!("{layer_name}.{s}")).unwrap().to_vec();
            let (x, y, z) = (c("R"), c("G"), c("B"));
            (0..x.len()).map(|i| [x[i], y[i], z[i]]).collect::<Vec<_>>()
        };
        println!(
            "{layer_name}: baked {:?} reference {:?}",
            mean(&lb),
            mean(&layer(&r, layer_name))
        );
    }
    println!(
        "baked mean {mb:?}, truth mean {:?} ± {:?}; {accuracy:?}",
        r.mean_rgb, r.mean_stderr
    );
    for (c, err) in accuracy.mean_error_rgb.iter().enumerate() {
        assert!(
            err.abs() < 0.5,
            "channel {c}: mean off by {:.1} %",
            100.0 * err
        );
    }
}
