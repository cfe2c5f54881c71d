//! The volumetric reference: brute-force path tracing of the scene the baked renderer draws,
//! with no tables — the truth that L1 + L2 + L3 from a bake approximate, and what the chart
//! measures the bake against.
//!
//! It solves the bake's model (`docs/METHOD.md`: homogeneous medium behind an index-matched
//! boundary, Phong surface term, directional sun and, when given, the analytic sky; no
//! ground, and a black background for camera rays that miss the fabric). A
//! camera sample traces to the first yarn surface, adds the surface term (exactly the bake's
//! L1, [`Phong`] in the round tube's `(u, v)` frame), then enters the medium with its whole
//! weight and random-walks it with a next-event estimate towards the sun at every scattering
//! vertex (`attenuation_length` with no yarn skipped). Where the walk leaves its yarn, and by
//! one cosine-weighted Phong bounce per surface event, it follows the ray through the air to
//! the next yarn: these **air hops** are limited by `max_bounces`. Its default,
//! [`DEFAULT_MAX_BOUNCES`], is full transport: enough hops that more change the image's mean
//! by less than 0.1 %, so the default image is the truth every accuracy figure is taken
//! against.
//!
//! **Sky.** Every ray through the air that leaves the fabric — a surface bounce, or a walk's exit,
//! at any hop — picks up the sky's radiance in its direction, times the path's throughput: the sky
//! is an environment light reached by escaping paths, seen through the yarns as far as walks pass
//! through them. A ray that escapes does not count as an air hop, so even the last hop's surface
//! and exits see the sky. `max_bounces = 1` is what the bake models (L3 is one bounce): the
//! reference then converges to the baked method's limit as its grids and photon counts are refined,
//! and the gap between the two measures the one-bounce truncation. The surface bounce is followed
//! by Russian roulette on its weight; the cost hardly grows with `max_bounces`
//! (`docs/bench/reference.md`).
//!
//! Where the reference and the bake differ (errors the chart measures, not choices to copy):
//! - light leaves the medium in the walk's directions; the bake stores L2's exit dependence on a
//!   truncated basis (`light::subsurface::DEFAULT_EXIT_BASIS`) and L3 as Lambertian;
//! - the walk may return to the yarn it left, and every bounce reflects the whole Phong lobe;
//!   the bake's L3 skips a yarn's view of itself, and its bounces after the first pass on
//!   Lambertian light;
//! - yarns are the backend's solid with their real curvature; F assumes a straight cylinder.
//!
//! **Colour.** All materials share one τ (the ray backends report one length inside yarns; the
//! bake refuses mixed τ too), so one path carries an RGB throughput, multiplied by the albedo
//! per channel; Russian roulette on the largest channel ends long walks without bias.
//!
//! **Layers**, as the baked renderer's ([`integrator`](super::integrator)), split by path type:
//! `L1` = the surface term at the first hit; `L2` = paths that entered the first-hit yarn and
//! reached the sun from inside it without crossing air again; `L3` = every path with an air hop
//! or passing from one yarn's medium into another where tubes overlap. `yarn_id`, `depth` and
//! `normal` come from the first sample; `stderr.R/G/B` is the standard error of each pixel's
//! mean.
//!
//! **Geometry of the walk.** The walk asks the same [`RayBackend`] that found the camera hit for
//! its boundary and for the next yarn, so a photon meets the very solid the camera saw and
//! cannot slip through a gap between two solids. A walk that finds no surface ahead has left
//! (its exit lay within Embree's self-intersection epsilon). A walk stopped by the safety
//! limits (a million events, 64 boundary crossings) is counted in
//! [`ReferenceImage::lost_paths`].
//!
//! **Standard error.** A pixel's samples are [`STDERR_BATCHES`] independent sets of stratified
//! sub-pixel positions ([`pixel_sample_batches`]; fewer where the sample count needs it,
//! [`batches`]), and its standard error is the scatter of the sets' means. The spread of single
//! samples would overstate it, stratification making their mean steadier than independent
//! samples' (by 14–25 % on the paper's scene, `docs/bench/reference.md`).
//!
//! **Determinism.** Every pixel draws from its own random stream (seed, pixel index) and its
//! sub-pixel offsets from [`pixel_sample_batches`]; sums run in a fixed order, so the image is the
//! same bytes whatever the number of threads.

use super::camera::{Camera, pixel_sample_batches};
use super::direct::{DirectError, sun_transmittance, sunlit_yarn_materials};
use super::image::{ImageError, LinearImage};
use super::integrator::{BACKGROUND, surface_point};
use crate::geometry::FabricGeometry;
use crate::light::SurfacePoint;
use crate::light::radiance::Phong;
use crate::light::sky::Sky;
use crate::light::sun::Sun;
use crate::optics::phase::Phase;
use crate::optics::walker::stream_rng;
use crate::rays::select::{self, TubeShape};
use crate::rays::{Hit, Ray, RayBackend};
use crate::weave::Fabric;
use glam::{DVec3, Vec3};
use rand::Rng;
use rand_pcg::Pcg64Mcg;
use rayon::prelude::*;
use std::f64::consts::{PI, TAU};
use std::time::Instant;
use thiserror::Error;

/// Camera paths per pixel by default.
pub const DEFAULT_SAMPLES_PER_PIXEL: usize = 16;

/// Independent sets of stratified sub-pixel samples a pixel's standard error is taken from
/// (module docs): 7 degrees of freedom per pixel, while each set of `spp / 8` keeps most of
/// stratification's gain at the silhouettes.
pub const STDERR_BATCHES: usize = 8;

/// The sets a pixel of `spp` samples is drawn in: the largest divisor of `spp` up to
/// [`STDERR_BATCHES`], so that the sets are equal; `spp` sets of one sample (independent
/// samples, stratified in no set) where `spp` has no divisor from 2 to that; 1 for one sample.
pub fn batches(spp: usize) -> usize {
    match (2..=STDERR_BATCHES.min(spp)).rev().find(|b| spp % b == 0) {
        Some(b) => b,
        None => spp.max(1),
    }
}

/// Air hops by default: full transport. On the paper's scene, 16 hops against 64 change the
/// image mean by less than 0.1 % in every channel (`docs/bench/reference.md`); light that
/// needs more hops than that is the part a fabric's albedo leaves after 16 inter-reflections.
pub const DEFAULT_MAX_BOUNCES: u32 = 16;

/// Rays leaving a surface start this far along their direction (or the normal), mm: well
/// above f32 rounding at the scale of a fabric sample (1e-5 mm at 20 mm), well below a yarn's
/// radius. The same as the baked renderer's shadow-ray offset.
const SURFACE_OFFSET_MM: f64 = 1e-3;

/// Walk throughput below which Russian roulette plays (largest channel).
const ROULETTE_BELOW: f64 = 0.02;

/// Least probability of following a surface bounce (see `surface_bounce`).
const BOUNCE_SURVIVAL_MIN: f64 = 0.05;

/// A walk longer than this many events is ended and counted as lost: only an albedo of 1 in a
/// huge optically thick yarn could get there.
const MAX_EVENTS: u32 = 1_000_000;

/// Boundaries crossed in one walk beyond which it is ended as lost (a backend returning the
/// same surface again and again).
const MAX_CROSSINGS: u32 = 64;

/// The scene as the baked renderer sees it.
#[derive(Clone, Copy)]
pub struct ReferenceScene<'a> {
    /// The fabric, for the yarns' materials.
    pub fabric: &'a Fabric,
    /// Built from `fabric`.
    pub geometry: &'a FabricGeometry,
    /// Built on `geometry.tubes()`: camera rays, the walk's boundaries and the sun rays.
    pub backend: &'a dyn RayBackend,
    /// The camera the image is seen through.
    pub camera: &'a Camera,
    /// The sun lighting the scene.
    pub sun: &'a Sun,
    /// The sky over it, if any.
    pub sky: Option<&'a Sky>,
}

/// How the reference samples the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub struct ReferenceSettings {
    /// Camera paths per pixel (at least 1; at least 2 for a standard error).
    pub samples_per_pixel: usize,
    /// Seed of the camera paths' random streams.
    pub seed: u64,
    /// Air hops between surface events (see the module docs); 1 matches the bake, the
    /// default is full transport.
    pub max_bounces: u32,
}

impl Default for ReferenceSettings {
    fn default() -> Self {
        Self {
            samples_per_pixel: DEFAULT_SAMPLES_PER_PIXEL,
            seed: 1,
            max_bounces: DEFAULT_MAX_BOUNCES,
        }
    }
}

/// A reference render and its error estimate.
#[derive(Clone, Debug)]
pub struct ReferenceImage {
    /// RGB, L1/L2/L3, yarn_id, depth, normal and stderr.R/G/B layers, with metadata.
    pub image: LinearImage,
    /// Variance of each pixel's mean (per channel), (W/(m² sr))²; NaN with one sample.
    pub variance: Vec<[f32; 3]>,
    /// Camera paths per pixel.
    pub samples_per_pixel: usize,
    /// Mean RGB over all pixels (background included).
    pub mean_rgb: [f64; 3],
    /// Standard error of [`mean_rgb`](Self::mean_rgb), from the pixels' variances.
    pub mean_stderr: [f64; 3],
    /// Walks stopped by the safety limits (see the module docs); 0 in every scene tested.
    pub lost_paths: u64,
    /// Wall time of the render, s.
    pub wall_s: f64,
}

/// Why the reference image could not be rendered.
#[derive(Debug, Error)]
pub enum ReferenceError {
    /// The sun is down, or the geometry and the fabric disagree: the same checks, and
    /// messages, as the baked renderer's direct light.
    #[error(transparent)]
    Scene(#[from] DirectError),
    /// Samples per pixel is 0.
    #[error("samples per pixel must be at least 1")]
    Samples,
    /// A material cannot be used as a scattering medium.
    #[error("material {name}: {reason}")]
    Medium {
        /// The material's name.
        name: String,
        /// Why it is refused.
        reason: String,
    },
    /// A material has a refractive boundary, which the reference cannot trace.
    #[error(
        "material {name} has a refractive boundary (ior {ior}): the reference traces index-matched \
         yarns only — a directional sun cannot be reached from inside through a refracting \
         surface by next-event estimation"
    )]
    Refractive {
        /// The material's name.
        name: String,
        /// Its refractive index.
        ior: f64,
    },
    /// The materials differ in extinction τ (listed, for the message): one path length cannot
    /// attenuate the sun.
    #[error(
        "materials differ in extinction τ ({0}): the ray backends report one path length \
         through all yarns, so the sun's transmittance needs one τ"
    )]
    MixedTau(String),
    /// The image could not be made.
    #[error(transparent)]
    Image(#[from] ImageError),
}

/// Renders the reference image of `scene`. `on_row` is called once per finished row.
pub fn render_reference(
    scene: &ReferenceScene<'_>,
    settings: &ReferenceSettings,
    on_row: &(dyn Fn() + Sync),
) -> Result<ReferenceImage, ReferenceError> {
    let start = Instant::now();
    if settings.samples_per_pixel == 0 {
        return Err(ReferenceError::Samples);
    }
    let tracer = Tracer::new(scene, settings.max_bounces)?;
    let camera = scene.camera;
    let (width, height) = (camera.width(), camera.height());
    let spp = settings.samples_per_pixel;
    let sets = batches(spp);
    let per_set = spp / sets;

    let rows: Vec<Vec<Pixel>> = (0..height)
        .into_par_iter()
        .map(|py| {
            let row = (0..width)
                .map(|px| {
                    let index = (py * width + px) as u64;
                    let mut rng = stream_rng(settings.seed, index);
                    let mut pixel = Pixel::default();
                    // One sample is the pixel's centre, as in the baked renderer.
                    let offsets = pixel_sample_batches(sets, per_set, settings.seed, index);
                    for (i, offset) in offsets.into_iter().enumerate() {
                        let ray = camera.ray(px, py, offset);
                        let sample = tracer.camera_sample(&ray, &mut rng);
                        pixel.add(&sample, i == 0);
                        if (i + 1) % per_set == 0 {
                            pixel.end_batch(per_set);
                        }
                    }
                    pixel
                })
                .collect();
            on_row();
            row
        })
        .collect();
    let pixels: Vec<Pixel> = rows.into_iter().flatten().collect();
    finish(&pixels, (width, height), settings, start)
}

/// The layers, standard errors and summary of finished pixels.
fn finish(
    pixels: &[Pixel],
    (width, height): (usize, usize),
    settings: &ReferenceSettings,
    start: Instant,
) -> Result<ReferenceImage, ReferenceError> {
    let spp = settings.samples_per_pixel;
    let n = spp as f64;
    let background = DVec3::from_array(BACKGROUND.map(f64::from));
    let mean_of = |p: &Pixel| p.sum.iter().copied().sum::<DVec3>() / n + background * p.misses / n;
    let sets = batches(spp) as f64;
    let variance: Vec<[f32; 3]> = pixels
        .iter()
        .map(|p| {
            if spp < 2 {
                return [f32::NAN; 3];
            }
            // `batch_sq` holds the square of every set's mean total (the background's for a
            // miss): the unbiased variance of the sets' means, divided by their count for the
            // variance of the pixel's mean (equal sets: the mean of theirs).
            let mean = mean_of(p);
            let var =
                ((p.batch_sq / sets - mean * mean) * sets / (sets - 1.0)).max(DVec3::ZERO) / sets;
            var.as_vec3().to_array()
        })
        .collect();
    let rgb: Vec<[f32; 3]> = pixels
        .iter()
        .map(|p| mean_of(p).as_vec3().to_array())
        .collect();
    let mut image = LinearImage::from_rgb(width, height, rgb)?;
    for (k, name) in ["L1", "L2", "L3"].into_iter().enumerate() {
        let layer: Vec<[f32; 3]> = pixels
            .iter()
            .map(|p| (p.sum[k] / n).as_vec3().to_array())
            .collect();
        image.add_rgb_layer(name, &layer)?;
    }
    let surfaces: Vec<_> = pixels.iter().map(|p| p.surface).collect();
    super::integrator::add_surface_layers(&mut image, &surfaces)?;
    let stderr: Vec<[f32; 3]> = variance.iter().map(|v| v.map(f32::sqrt)).collect();
    image.add_rgb_layer("stderr", &stderr)?;

    // Pixels are independent: the variance of the image mean is the sum of the pixels'
    // variances over the pixel count squared.
    let count = pixels.len() as f64;
    let mean_rgb = (pixels.iter().map(mean_of).sum::<DVec3>() / count).to_array();
    let var_sum = variance.iter().fold([0.0; 3], |acc, v| {
        std::array::from_fn(|c| acc[c] + f64::from(v[c]))
    });
    let mean_stderr = var_sum.map(|v| v.sqrt() / count);
    let lost_paths: u64 = pixels.iter().map(|p| p.lost).sum();
    let fmt3 = |a: [f64; 3]| format!("{} {} {}", a[0], a[1], a[2]);
    for (key, value) in [
        ("weavelight/method", "reference".to_owned()),
        ("weavelight/max_bounces", settings.max_bounces.to_string()),
        ("weavelight/mean_rgb", fmt3(mean_rgb)),
        ("weavelight/mean_stderr", fmt3(mean_stderr)),
        ("weavelight/stderr_batches", batches(spp).to_string()),
        ("weavelight/lost_paths", lost_paths.to_string()),
    ] {
        image.set_metadata(key, &value)?;
    }
    Ok(ReferenceImage {
        image,
        variance,
        samples_per_pixel: spp,
        mean_rgb,
        mean_stderr,
        lost_paths,
        wall_s: crate::timing::seconds_since(start),
    })
}

/// Index of the three radiance layers.
const L1: usize = 0;
const L2: usize = 1;
const L3: usize = 2;

/// What one camera path gathered.
#[derive(Clone, Copy, Debug, Default)]
struct PathSample {
    /// Radiance per layer, W/(m² sr).
    layers: [DVec3; 3],
    /// `(yarn, distance mm, normal)` of the first hit.
    surface: Option<(u32, f32, Vec3)>,
    lost: u64,
}

/// A pixel's running sums.
#[derive(Clone, Copy, Debug, Default)]
struct Pixel {
    sum: [DVec3; 3],
    /// Sum of the current set's sample totals, per channel.
    batch_sum: DVec3,
    /// Sum of the squares of the finished sets' mean totals, per channel.
    batch_sq: DVec3,
    misses: f64,
    surface: Option<(u32, f32, Vec3)>,
    lost: u64,
}

impl Pixel {
    fn add(&mut self, s: &PathSample, first: bool) {
        let background = DVec3::from_array(BACKGROUND.map(f64::from));
        let total = if s.surface.is_some() {
            s.layers.iter().copied().sum::<DVec3>()
        } else {
            self.misses += 1.0;
            background
        };
        for k in 0..3 {
            self.sum[k] += s.layers[k];
        }
        self.batch_sum += total;
        self.lost += s.lost;
        if first {
            self.surface = s.surface;
        }
    }

    /// Closes a set of `size` samples (see [`batches`]).
    fn end_batch(&mut self, size: usize) {
        let mean = self.batch_sum / size as f64;
        self.batch_sq += mean * mean;
        self.batch_sum = DVec3::ZERO;
    }
}

/// The medium and surface of one yarn.
#[derive(Clone, Copy, Debug)]
struct YarnOptics {
    phong: Phong,
    albedo: DVec3,
    phase: Phase,
}

/// Everything a path needs, fixed for one render.
struct Tracer<'a> {
    geometry: &'a FabricGeometry,
    backend: &'a dyn RayBackend,
    shape: TubeShape,
    yarns: Vec<YarnOptics>,
    tau: f64,
    to_sun: DVec3,
    sun_rgb: DVec3,
    sky: Option<Sky>,
    max_bounces: u32,
}

impl<'a> Tracer<'a> {
    fn new(scene: &ReferenceScene<'a>, max_bounces: u32) -> Result<Self, ReferenceError> {
        let (fabric, geometry) = (scene.fabric, scene.geometry);
        let materials = sunlit_yarn_materials(fabric, geometry, scene.sun)?;
        let tau = fabric
            .common_tau_per_mm()
            .map_err(ReferenceError::MixedTau)?;
        let yarns = materials
            .into_iter()
            .map(|m| {
                let medium =
                    crate::optics::Medium::try_from(m).map_err(|e| ReferenceError::Medium {
                        name: m.name.clone(),
                        reason: e.to_string(),
                    })?;
                if let Some(ior) = medium.ior() {
                    return Err(ReferenceError::Refractive {
                        name: m.name.clone(),
                        ior,
                    });
                }
                Ok(YarnOptics {
                    phong: Phong::from_material(m),
                    albedo: DVec3::from_array(medium.albedo()),
                    phase: Phase::from_g(medium.g()),
                })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            geometry,
            backend: scene.backend,
            shape: select::info(scene.backend.name())
                .map_or(TubeShape::MitredCylinders, |i| i.shape),
            yarns,
            tau,
            to_sun: scene.sun.direction(),
            sun_rgb: DVec3::from_array(scene.sun.rgb),
            sky: scene.sky.cloned(),
            max_bounces,
        })
    }

    /// The nearest surface along `ray` of a yarn the geometry knows: an entry or an exit.
    fn next_surface(&self, ray: &Ray) -> Option<Hit> {
        self.backend
            .closest_hit(ray)
            .filter(|h| (h.yarn as usize) < self.yarns.len())
    }

    fn camera_sample(&self, ray: &Ray, rng: &mut Pcg64Mcg) -> PathSample {
        let mut sample = PathSample::default();
        let Some(hit) = self.next_surface(ray) else {
            return sample;
        };
        let point = surface_point(self.geometry, self.shape, &hit);
        sample.surface = Some((hit.yarn, hit.t, point.frame.z.as_vec3()));
        let leg = Leg {
            throughput: DVec3::ONE,
            hops: 0,
            other_medium: false,
        };
        self.surface_event(&hit, &point, ray.dir().as_dvec3(), leg, rng, &mut sample);
        sample
    }

    /// A path arriving along `dir` at the surface `hit` (at `point` on the exact round tube):
    /// the surface term, the surface bounce and the walk inside.
    fn surface_event(
        &self,
        hit: &Hit,
        point: &SurfacePoint,
        dir: DVec3,
        leg: Leg,
        rng: &mut Pcg64Mcg,
        out: &mut PathSample,
    ) {
        let optics = self.yarns[hit.yarn as usize];
        let n = point.frame.z;
        let to_viewer = -dir;
        if n.dot(to_viewer) > 0.0 {
            let f = DVec3::from_array(optics.phong.reflect(n, self.to_sun, to_viewer));
            if f != DVec3::ZERO {
                let g = self.surface_transmittance(point.position, n, hit.yarn);
                let slot = if leg.hops == 0 { L1 } else { L3 };
                out.layers[slot] += leg.throughput * self.sun_rgb * f * g;
            }
            // The last hop's surface still reflects the sky (an escape is not a hop).
            if leg.hops < self.max_bounces || self.sky.is_some() {
                self.surface_bounce(point, to_viewer, optics.phong, leg, rng, out);
            }
        }
        self.walk(hit.yarn, hit.point.as_dvec3(), dir, leg, rng, out);
    }

    /// `exp(−τ L)` of the sun ray from a surface point through the other yarns (the bake's S).
    fn surface_transmittance(&self, position: DVec3, n: DVec3, yarn: u32) -> f64 {
        sun_transmittance(self.backend, position, n, yarn, self.to_sun, self.tau)
    }

    /// One cosine-weighted direction off the surface, weighted by Phong's BRDF × π, to the
    /// next yarn.
    fn surface_bounce(
        &self,
        point: &SurfacePoint,
        to_viewer: DVec3,
        phong: Phong,
        leg: Leg,
        rng: &mut Pcg64Mcg,
        out: &mut PathSample,
    ) {
        let (r1, r2): (f64, f64) = (rng.random(), rng.random());
        let (sin_t, cos_t) = (r2.sqrt(), (1.0 - r2).sqrt());
        if cos_t <= 0.0 {
            return;
        }
        let (sp, cp) = (TAU * r1).sin_cos();
        let omega = point
            .frame
            .to_world(DVec3::new(sin_t * cp, sin_t * sp, cos_t));
        // BRDF · cos / (cos / π).
        let mut weight =
            DVec3::from_array(phong.reflect(point.frame.z, omega, to_viewer)) * PI / cos_t;
        // The bounce carries a small weight (K_d ≈ 0.1) but costs a whole walk at the next
        // yarn: follow it with probability ∝ its weight (at least BOUNCE_SURVIVAL_MIN), and
        // divide by that probability so the estimate stays unbiased.
        let survive = weight.max_element().clamp(BOUNCE_SURVIVAL_MIN, 1.0);
        if weight == DVec3::ZERO || rng.random::<f64>() >= survive {
            return;
        }
        weight /= survive;
        let origin = point.position + point.frame.z * SURFACE_OFFSET_MM;
        let Ok(ray) = Ray::infinite(origin.as_vec3(), omega.as_vec3()) else {
            return;
        };
        let throughput = leg.throughput * weight;
        match self.next_surface(&ray) {
            None => {
                let slot = if leg.hops == 0 { L1 } else { L3 };
                out.layers[slot] += throughput * self.sky_radiance(omega);
            }
            Some(next) if next.is_entry(&ray) && leg.hops < self.max_bounces => {
                let leg = Leg {
                    throughput,
                    hops: leg.hops + 1,
                    ..leg
                };
                let point = surface_point(self.geometry, self.shape, &next);
                self.surface_event(&next, &point, ray.dir().as_dvec3(), leg, rng, out);
            }
            Some(_) => {}
        }
    }

    /// The sky's radiance arriving from `dir` (black without a sky, and below the horizon).
    fn sky_radiance(&self, dir: DVec3) -> DVec3 {
        self.sky
            .as_ref()
            .map_or(DVec3::ZERO, |sky| DVec3::from_array(sky.radiance(dir)))
    }

    /// Next-event estimate towards the sun from a scattering vertex at `pos`, the path having
    /// arrived along `dir`: `E · p(dir·l) · exp(−τ L)`, `L` from `pos` through every yarn.
    fn sun_from_inside(&self, pos: DVec3, dir: DVec3, phase: Phase) -> DVec3 {
        let p = phase.density(dir.dot(self.to_sun));
        let Ok(ray) = Ray::infinite(pos.as_vec3(), self.to_sun.as_vec3()) else {
            return DVec3::ZERO;
        };
        let length = self.backend.attenuation_length(&ray, None);
        self.sun_rgb * (p * (-self.tau * f64::from(length)).exp())
    }

    /// The random walk of a path entering yarn `yarn` at `entry` along `dir`, and whatever it
    /// meets after leaving.
    fn walk(
        &self,
        mut yarn: u32,
        entry: DVec3,
        mut dir: DVec3,
        mut leg: Leg,
        rng: &mut Pcg64Mcg,
        out: &mut PathSample,
    ) {
        let mut pos = entry;
        // A walk starting on a surface must not meet that surface again at t ≈ 0.
        let mut on_surface = true;
        let mut events = 0u32;
        let mut crossings = 0u32;
        let leave_at = loop {
            let t_min = if on_surface { SURFACE_OFFSET_MM } else { 0.0 } as f32;
            let Ok(ray) = Ray::new(pos.as_vec3(), dir.as_vec3(), t_min, f32::INFINITY) else {
                return;
            };
            let boundary = self.next_surface(&ray);
            let free_path = if self.tau > 0.0 {
                -(1.0 - rng.random::<f64>()).ln() / self.tau
            } else {
                f64::INFINITY
            };
            // No surface ahead at all: the exit lay within rounding of the start (a grazing
            // start within the offset, or a collision a few ulps inside the surface, which
            // Embree's self-intersection epsilon hides): the photon is outside.
            let Some(b) = boundary else {
                break pos;
            };
            if free_path < f64::from(b.t) {
                pos += dir * free_path;
                on_surface = false;
                let optics = self.yarns[yarn as usize];
                leg.throughput *= optics.albedo;
                out.layers[leg.medium_slot()] +=
                    leg.throughput * self.sun_from_inside(pos, dir, optics.phase);
                events += 1;
                let largest = leg.throughput.max_element();
                if largest < ROULETTE_BELOW {
                    let survive = largest / ROULETTE_BELOW;
                    if rng.random::<f64>() >= survive {
                        return;
                    }
                    leg.throughput /= survive;
                }
                if events > MAX_EVENTS {
                    out.lost += 1;
                    return;
                }
                dir = optics.phase.sample(dir, rng);
                continue;
            }
            crossings += 1;
            if crossings > MAX_CROSSINGS {
                out.lost += 1;
                return;
            }
            pos = b.point.as_dvec3();
            on_surface = true;
            match (b.yarn == yarn, b.is_entry(&ray)) {
                // The current yarn's exit.
                (true, false) => break pos,
                // Overlapping tubes: into another yarn's medium without crossing air.
                (false, true) => {
                    yarn = b.yarn;
                    leg.other_medium = true;
                }
                // Overlapping tubes: out of another yarn, still inside this one.
                (false, false) => {}
                // Entering the current yarn means the walk was outside it (a grazing entry
                // whose exit lay within the offset): it has left where it stood.
                (true, true) => break ray.origin().as_dvec3(),
            }
        };
        self.leave(yarn, leave_at, dir, leg, rng, out);
    }

    /// A path leaving yarn `yarn` at `pos` along `dir`: through the air to the next yarn, if
    /// any hop is left.
    fn leave(
        &self,
        yarn: u32,
        pos: DVec3,
        dir: DVec3,
        leg: Leg,
        rng: &mut Pcg64Mcg,
        out: &mut PathSample,
    ) {
        if self.sky.is_none() && leg.hops >= self.max_bounces {
            return;
        }
        let Ok(ray) = Ray::new(
            pos.as_vec3(),
            dir.as_vec3(),
            SURFACE_OFFSET_MM as f32,
            f32::INFINITY,
        ) else {
            return;
        };
        let Some(next) = self.next_surface(&ray) else {
            out.layers[leg.medium_slot()] += leg.throughput * self.sky_radiance(dir);
            return;
        };
        if next.is_entry(&ray) {
            if leg.hops >= self.max_bounces {
                return;
            }
            let leg = Leg {
                hops: leg.hops + 1,
                ..leg
            };
            let point = surface_point(self.geometry, self.shape, &next);
            self.surface_event(&next, &point, dir, leg, rng, out);
        } else if next.yarn != yarn {
            // Left this yarn inside another (overlapping tubes): walk on in that one.
            let leg = Leg {
                other_medium: true,
                ..leg
            };
            self.walk(next.yarn, pos, dir, leg, rng, out);
        }
    }
}

/// The state a path carries from one surface or medium to the next.
#[derive(Clone, Copy, Debug)]
struct Leg {
    /// Product of albedos, BRDF weights and roulette factors so far, per channel.
    throughput: DVec3,
    /// Air hops so far.
    hops: u32,
    /// Whether the path has passed from one yarn's medium into another's where tubes overlap.
    other_medium: bool,
}

impl Leg {
    /// The layer light reaching the sun from the medium on this leg belongs to.
    fn medium_slot(&self) -> usize {
        if self.hops == 0 && !self.other_medium {
            L2
        } else {
            L3
        }
    }
}
