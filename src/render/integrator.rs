//! The render loop: one camera ray per sample through a [`RayBackend`], the hit mapped to the
//! yarn's `(u, v)` and local frame, radiance from a [`SurfaceRadiance`], written to a
//! [`LinearImage`] with its layers.
//!
//! Layers (EXR channel names):
//! - `R`, `G`, `B`: `L1 + L2 + L3`, linear sRGB, W/(m² sr), averaged over the pixel's samples
//!   (plus [`BACKGROUND`] for the samples that missed);
//! - `L1.*`, `L2.*`, `L3.*`: the three components, averaged the same way (with a black
//!   background they sum to RGB); `L3` holds all light from other yarns: their
//!   inter-reflection and, seen through the yarn in front, their own radiance;
//! - `yarn_id.Y`: index of the yarn seen, `−1` where no yarn is;
//! - `depth.Z`: distance from the eye along the ray to the hit, mm; `+∞` where no yarn is
//!   (the OpenEXR convention for empty depth);
//! - `normal.X/Y/Z`: the shading normal (the round tube's outward normal), world frame; zero
//!   where no yarn is.
//!
//! Ids, depth and normals cannot be averaged meaningfully, so they come from the pixel's
//! centre.
//!
//! **Pixels are integrated** ([`PixelIntegration`]): every pixel's centre is traced first; the
//! pixels on a silhouette (by default) or every pixel then get `samples_per_pixel` stratified
//! samples ([`pixel_samples`]) and are their mean, a box filter over the pixel's area.
//!
//! **Yarns are translucent** ([`Translucency::SeeThrough`], the default): a yarn of extinction τ
//! lets `exp(−τ L)` of what lies behind it through unscattered, `L` the camera ray's chord
//! through it — a quarter of the light at the paper's τ d = 2, seen where one yarn passes over
//! another and at every silhouette, where chords are short. F holds only light that scattered,
//! so the camera ray goes on: past the first surface through the yarn, to the next surface it
//! reaches from the air, whose radiance (its L1 + L2 + L3 from the same tables) is added times
//! the transmittance, and so on while more than [`MIN_SEE_THROUGH`] gets through. This is
//! what the reference's paths do when they cross a yarn unscattered (`docs/METHOD.md`).
//!
//! **Mirrored yarns** ([`RenderSettings::mirror_yarns`], on by default): a yarn's glossy lobe
//! reflects what lies in it, and where that is another yarn — a flank beside its neighbour's
//! sunlit flank, the weft where it climbs out from under the warp — the bake cannot hold it,
//! since L3 is stored as one radiance for every exit direction and a glossy reflection follows
//! the eye. So each sample's hit sends one ray in the view's mirror direction; the yarn it meets
//! adds its radiance towards the hit (L1 + L2 in that direction + L3, from the same tables)
//! times the lobe's reflectance `K_s cos θ_v (c + 2)/(c + 1)` to L3, the same mirror-direction
//! lookup that reflects the sky in L1 (`light::sky_exposure::mirrored_sky`). On two yarns side
//! by side this was most of what L3 lacked (`docs/bench/bias.md`).
//!
//! Background: rays that miss every yarn see [`BACKGROUND`], black — the fabric sample is
//! shown alone, as if in front of a black velvet, so that no light is added that the method
//! did not compute.
//!
//! **Traced once, shaded per sun** ([`ViewSamples`]): what the camera's samples meet — the
//! hits, their `(u, v)` and frames, the surfaces seen through them and the transmittances —
//! does not depend on the light, so a render is a trace and then a shade, and a day's frames
//! of one view share the trace (bit for bit the frames rendered one by one).
//!
//! Pixels are independent and their samples depend only on the seed and the pixel's index
//! ([`pixel_samples`]), so the image is the same whatever the number of threads.

use super::camera::{Camera, pixel_samples};
use super::image::{ImageError, LinearImage};
use crate::geometry::FabricGeometry;
use crate::geometry::tube::segment_of_triangle;
use crate::geometry::uv::SurfaceFrame;
use crate::light::{RadianceComponents, SurfacePoint, SurfaceRadiance};
use crate::rays::behind::SurfacesBehind;
use crate::rays::select::{self, TubeShape};
use crate::rays::{Hit, Ray, RayBackend};
use glam::Vec3;
use rayon::prelude::*;

/// Radiance of rays that meet no yarn, linear sRGB, W/(m² sr).
pub const BACKGROUND: [f32; 3] = [0.0; 3];

/// Samples per integrated pixel by default, stratified over the pixel so that its value is the
/// mean of what it covers (a box filter), not a point sample of its centre. 16 is the knee of
/// the chart's `pixel-samples` sweep (`docs/bench/chart.md`): fewer leave most of the per-pixel
/// error in the yarns' silhouettes; more cost time for little.
pub const DEFAULT_SAMPLES_PER_PIXEL: usize = 16;

/// Which pixels are integrated over their area.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum PixelIntegration {
    /// Pixels on a silhouette: those whose 3 × 3 neighbourhood's centre samples see more than
    /// one yarn, or a yarn and the background. The others keep their centre sample. At
    /// 1024 × 1024 on the paper's scene 10–13 % of the pixels are such, so a frame costs a few
    /// times a point-sampled one instead of 17 × (`docs/bench/render.md`); inside a yarn the
    /// radiance changes little across a pixel of that size.
    #[default]
    Silhouettes,
    /// Every pixel.
    Everywhere,
}

/// What a camera ray does at the yarn it meets.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum Translucency {
    /// The yarns are the medium they were baked as: past the surface it meets, a camera ray
    /// goes on through the yarn, and the radiance of the next surface it reaches from the air
    /// is added times `exp(−τ L)`, `L` the length of yarn crossed (then that surface's own
    /// behind, until less than [`MIN_SEE_THROUGH`] of the light gets through). This is the
    /// light that crosses a yarn unscattered towards the eye; F leaves it out (it is no
    /// scattering), so nothing else in the model holds it.
    #[default]
    SeeThrough,
    /// The ray ends at the first surface, as in the paper's renderer: opaque tubes.
    Opaque,
}

impl Translucency {
    /// The name `--translucency` takes, also written in the EXR's metadata.
    pub fn name(self) -> &'static str {
        match self {
            Translucency::SeeThrough => "see-through",
            Translucency::Opaque => "opaque",
        }
    }
}

/// How to sample the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct RenderSettings {
    /// Samples per integrated pixel (at least 1; 1 traces every pixel's centre only).
    pub samples_per_pixel: usize,
    /// Seed of the sub-pixel pattern.
    pub seed: u64,
    /// Which pixels get `samples_per_pixel` samples (the others their centre).
    pub integration: PixelIntegration,
    /// Whether camera rays see through the yarns.
    pub translucency: Translucency,
    /// Whether the hits' glossy lobes mirror the other yarns (one ray per sample).
    pub mirror_yarns: bool,
}

impl Default for RenderSettings {
    fn default() -> Self {
        Self {
            samples_per_pixel: DEFAULT_SAMPLES_PER_PIXEL,
            seed: 1,
            integration: PixelIntegration::default(),
            translucency: Translucency::default(),
            mirror_yarns: true,
        }
    }
}

impl RenderSettings {
    /// One sample at each pixel's centre: a point sample, what the benchmarks time per ray
    /// and the tests that check one hit's radiance use.
    pub fn pixel_centres() -> Self {
        Self {
            samples_per_pixel: 1,
            ..Self::default()
        }
    }

    /// `samples_per_pixel` stratified samples in every pixel, on sub-pixel pattern `seed`.
    pub fn everywhere(samples_per_pixel: usize, seed: u64) -> Self {
        Self {
            samples_per_pixel,
            seed,
            integration: PixelIntegration::Everywhere,
            ..Self::default()
        }
    }
}

pub use crate::rays::behind::MIN_SEE_THROUGH;

/// A mirror ray leaves this far above its hit, mm (as L3's gather rays).
const MIRROR_OFFSET_MM: f64 = 1e-4;

/// What one camera sample found.
#[derive(Clone, Copy, Debug, Default)]
struct Sample {
    radiance: RadianceComponents,
    /// Whether a yarn was hit.
    hit: bool,
}

/// The surface point of a camera hit on `geometry`, `(u, v)` and frame from the exact tube (not the backend's tessellation), found near the hit's primitive.
pub fn surface_point(geometry: &FabricGeometry, shape: TubeShape, hit: &Hit) -> SurfacePoint {
    let yarn = &geometry.yarns()[hit.yarn as usize];
    let surface = yarn.surface();
    let segments = surface.samples().len() - 1;
    let hint = match shape {
        TubeShape::Polygon(sides) => segment_of_triangle(hit.primitive as usize, sides, segments),
        _ => hit.primitive as usize,
    };
    // The axis point and frame the hit was measured from give both the surface point and its
    // frame without inverting the arc length again.
    let at = surface.locate(hit.point.as_dvec3(), Some(hint));
    let (uv, axis) = (at.uv, at.axis_frame);
    let (offset, outward) = surface.profile().placed(&axis, uv.u);
    SurfacePoint {
        yarn: hit.yarn,
        u: uv.u,
        v: uv.v,
        position: at.axis_point + offset,
        frame: SurfaceFrame {
            x: axis.tangent,
            y: outward.cross(axis.tangent),
            z: outward,
        },
    }
}

/// Renders `geometry` seen by `camera`, hits from `backend` (built on `geometry.tubes()`),
/// light from `light`; `tau_per_mm` is the yarns' extinction, for [`Translucency::SeeThrough`]
/// (the τ the light's shadow masks were made with). `on_row` is called once per finished row
/// (for progress bars). The same as [`ViewSamples::trace`] then [`ViewSamples::shade`].
pub fn render(
    camera: &Camera,
    geometry: &FabricGeometry,
    backend: &dyn RayBackend,
    light: &dyn SurfaceRadiance,
    tau_per_mm: f64,
    settings: &RenderSettings,
    on_row: &(dyn Fn() + Sync),
) -> Result<LinearImage, ImageError> {
    ViewSamples::trace(camera, geometry, backend, tau_per_mm, settings, on_row).shade(light)
}

/// What every camera sample of one view sees, before any light: the surfaces each sample
/// meets (the first, and those seen through it with their transmittance) and the pixels'
/// layers. Nothing here depends on the sun, so a day's frames of one view trace it once and
/// [`shade`](Self::shade) it under each sun: the rays, the `(u, v)` of their hits and the
/// walks through the yarns are most of a frame's time, the tables' lookups the rest.
pub struct ViewSamples {
    width: usize,
    height: usize,
    /// The surfaces the samples see, each sample's in a run: its hit, then what lies behind.
    seen: Vec<Seen>,
    /// The yarns the samples' mirror rays meet, each sample's (none or one) in a run.
    mirrored: Vec<Mirrored>,
    /// Every sample, pixel by pixel in row order: a centre for a pixel that is not
    /// integrated, else its stratified samples.
    samples: Vec<SampleSeen>,
    /// Per pixel, its first sample in `samples` (and one past the last pixel's last): one
    /// sample is the centre alone, more are an integrated pixel's stratified samples (at
    /// least two: a single sample per pixel integrates nothing).
    pixel_start: Vec<usize>,
    /// Per pixel, what its centre hit.
    surfaces: Vec<CentreSurface>,
}

/// What `(yarn, distance mm, normal)` a pixel's centre hit, if any: the id, depth and normal
/// layers.
type CentreSurface = Option<(u32, f32, Vec3)>;

/// A pixel's centre sample.
struct Centre {
    /// The surfaces it sees: its hit, then what lies behind.
    seen: Vec<Seen>,
    /// The yarn its hit mirrors, if any.
    mirrored: Vec<Mirrored>,
    /// Its direction towards the eye.
    to_viewer: Vec3,
    /// What it hit.
    surface: CentreSurface,
}

/// One surface a sample sees.
#[derive(Clone, Copy, Debug)]
struct Seen {
    point: SurfacePoint,
    /// 1 for the hit; for a surface behind it, the transmittance of the yarns in between.
    transmittance: f64,
}

/// The surface a sample's hit mirrors: the first yarn its mirror ray meets from the air.
#[derive(Clone, Copy, Debug)]
struct Mirrored {
    point: SurfacePoint,
    /// Unit direction from it back towards the hit.
    to_hit: Vec3,
}

/// One camera sample: its run of [`Seen`] surfaces (none: it missed every yarn) and of
/// [`Mirrored`] ones.
#[derive(Clone, Copy, Debug)]
struct SampleSeen {
    first: usize,
    count: u32,
    mirrored_first: usize,
    mirrored_count: u32,
    to_viewer: Vec3,
}

impl ViewSamples {
    /// Traces every pixel's centre, then `settings.samples_per_pixel` stratified samples in
    /// the pixels [`settings.integration`](RenderSettings::integration) integrates;
    /// `on_row` is called once per finished row.
    pub fn trace(
        camera: &Camera,
        geometry: &FabricGeometry,
        backend: &dyn RayBackend,
        tau_per_mm: f64,
        settings: &RenderSettings,
        on_row: &(dyn Fn() + Sync),
    ) -> Self {
        let (width, height) = (camera.width(), camera.height());
        // A backend not in the table (e.g. a test's own) gets segment-index hints.
        let shape = select::info(backend.name()).map_or(TubeShape::MitredCylinders, |i| i.shape);
        let spp = settings.samples_per_pixel.max(1);

        let yarns = geometry.yarns().len();
        // The surfaces one sample sees, appended to `out`, and the one its hit mirrors, to
        // `mirrored`; and its hit's `(yarn, t, normal)`.
        let trace = |px: usize,
                     py: usize,
                     offset: [f64; 2],
                     out: &mut Vec<Seen>,
                     mirrored: &mut Vec<Mirrored>| {
            let ray = camera.ray(px, py, offset);
            let to_viewer = -ray.dir();
            let hit = backend
                .closest_hit(&ray)
                .filter(|hit| (hit.yarn as usize) < geometry.yarns().len());
            let Some(hit) = hit else {
                return (to_viewer, None);
            };
            let point = surface_point(geometry, shape, &hit);
            let surface = (hit.yarn, hit.t, point.frame.z.as_vec3());
            out.push(Seen {
                point,
                transmittance: 1.0,
            });
            if settings.translucency == Translucency::SeeThrough {
                // What lies behind, seen through the yarns in front.
                let behind = SurfacesBehind::new(
                    backend,
                    yarns,
                    hit,
                    ray.dir(),
                    hit.is_entry(&ray),
                    tau_per_mm,
                );
                out.extend(behind.map(|(next, transmittance)| Seen {
                    point: surface_point(geometry, shape, &next),
                    transmittance,
                }));
            }
            let (n, v) = (point.frame.z, to_viewer.as_dvec3());
            let cos_v = n.dot(v);
            if settings.mirror_yarns && hit.is_entry(&ray) && cos_v > 0.0 {
                // The yarn in the mirror direction, if any (the sky there is L1's).
                let mirror = (2.0 * cos_v * n - v).normalize().as_vec3();
                let origin = (point.position + MIRROR_OFFSET_MM * n).as_vec3();
                if let Ok(ray) = Ray::infinite(origin, mirror)
                    && let Some(next) = backend
                        .closest_hit(&ray)
                        .filter(|h| (h.yarn as usize) < yarns && h.is_entry(&ray))
                {
                    mirrored.push(Mirrored {
                        point: surface_point(geometry, shape, &next),
                        to_hit: -mirror,
                    });
                }
            }
            (to_viewer, Some(surface))
        };

        // Pass 1: every pixel's centre, which also gives the id, depth and normal layers.
        let centres: Vec<Centre> = (0..width * height)
            .into_par_iter()
            .map(|i| {
                let (mut seen, mut mirrored) = (Vec::new(), Vec::new());
                let (to_viewer, surface) =
                    trace(i % width, i / width, [0.5, 0.5], &mut seen, &mut mirrored);
                Centre {
                    seen,
                    mirrored,
                    to_viewer,
                    surface,
                }
            })
            .collect();
        let id = |x: usize, y: usize| centres[y * width + x].surface.map(|s| s.0);
        let integrated = |px: usize, py: usize| -> bool {
            match settings.integration {
                _ if spp == 1 => false,
                PixelIntegration::Everywhere => true,
                PixelIntegration::Silhouettes => {
                    let here = id(px, py);
                    let (x0, x1) = (px.saturating_sub(1), (px + 1).min(width - 1));
                    let (y0, y1) = (py.saturating_sub(1), (py + 1).min(height - 1));
                    (y0..=y1).any(|y| (x0..=x1).any(|x| id(x, y) != here))
                }
            }
        };

        // Pass 2: the integrated pixels' stratified samples, row by row.
        // A row's surfaces seen and mirrored, its samples' `(surfaces, mirrored, to_viewer)`
        // and its pixels' sample counts.
        type Row = (Vec<Seen>, Vec<Mirrored>, Vec<(u32, u32, Vec3)>, Vec<u32>);
        let rows: Vec<Row> = (0..height)
            .into_par_iter()
            .map(|py| {
                let (mut seen, mut mirrored) = (Vec::new(), Vec::new());
                let (mut samples, mut per_pixel) = (Vec::new(), Vec::new());
                for px in 0..width {
                    let centre = &centres[py * width + px];
                    if !integrated(px, py) {
                        seen.extend_from_slice(&centre.seen);
                        mirrored.extend_from_slice(&centre.mirrored);
                        samples.push((
                            centre.seen.len() as u32,
                            centre.mirrored.len() as u32,
                            centre.to_viewer,
                        ));
                        per_pixel.push(1);
                        continue;
                    }
                    let index = (py * width + px) as u64;
                    let offsets = pixel_samples(spp, settings.seed, index);
                    for &offset in &offsets {
                        let (before, before_mirrored) = (seen.len(), mirrored.len());
                        let (to_viewer, _) = trace(px, py, offset, &mut seen, &mut mirrored);
                        samples.push((
                            (seen.len() - before) as u32,
                            (mirrored.len() - before_mirrored) as u32,
                            to_viewer,
                        ));
                    }
                    per_pixel.push(offsets.len() as u32);
                }
                on_row();
                (seen, mirrored, samples, per_pixel)
            })
            .collect();

        let surfaces = centres.iter().map(|c| c.surface).collect();
        drop(centres);
        let mut view = Self {
            width,
            height,
            seen: Vec::with_capacity(rows.iter().map(|r| r.0.len()).sum()),
            mirrored: Vec::with_capacity(rows.iter().map(|r| r.1.len()).sum()),
            samples: Vec::with_capacity(rows.iter().map(|r| r.2.len()).sum()),
            pixel_start: Vec::with_capacity(width * height + 1),
            surfaces,
        };
        for (seen, mirrored, samples, per_pixel) in rows {
            let (mut first, mut mirrored_first) = (view.seen.len(), view.mirrored.len());
            let mut samples = samples.into_iter();
            for count in per_pixel {
                view.pixel_start.push(view.samples.len());
                for (n, m, to_viewer) in samples.by_ref().take(count as usize) {
                    view.samples.push(SampleSeen {
                        first,
                        count: n,
                        mirrored_first,
                        mirrored_count: m,
                        to_viewer,
                    });
                    first += n as usize;
                    mirrored_first += m as usize;
                }
            }
            view.seen.extend(seen);
            view.mirrored.extend(mirrored);
        }
        view.pixel_start.push(view.samples.len());
        view
    }

    /// The image of this view under `light`: each sample's radiance, that of the surfaces it
    /// sees through its first added to its L3 times their transmittance (light from other
    /// yarns, as in the reference, whose paths reach it by an air hop); a pixel the mean of
    /// its samples.
    pub fn shade(&self, light: &dyn SurfaceRadiance) -> Result<LinearImage, ImageError> {
        let radiance = |s: &SampleSeen| -> Sample {
            let Some((hit, behind)) = self.seen[s.first..s.first + s.count as usize].split_first()
            else {
                return Sample::default();
            };
            let to_viewer = s.to_viewer.as_dvec3();
            let mut radiance = light.radiance(&hit.point, to_viewer);
            for seen in behind {
                let l = light.radiance(&seen.point, to_viewer);
                radiance.l3 += l.total() * seen.transmittance as f32;
            }
            let mirrored = &self.mirrored[s.mirrored_first..][..s.mirrored_count as usize];
            if let (Some(phong), [m]) = (light.glossy_surface(hit.point.yarn), mirrored) {
                let reflectance = phong.mirror_reflectance(hit.point.frame.z.dot(to_viewer));
                let l = light.radiance(&m.point, m.to_hit.as_dvec3());
                radiance.l3 += l.total() * reflectance as f32;
            }
            Sample {
                radiance,
                hit: true,
            }
        };
        let pixels: Vec<Pixel> = (0..self.width * self.height)
            .into_par_iter()
            .map(|i| {
                let samples = &self.samples[self.pixel_start[i]..self.pixel_start[i + 1]];
                if let [centre] = samples {
                    let s = radiance(centre);
                    let r = s.radiance;
                    return Pixel {
                        components: [r.l1, r.l2, r.l3],
                        background: if s.hit { 0.0 } else { 1.0 },
                    };
                }
                let mut sum = [Vec3::ZERO; 3];
                let mut misses = 0usize;
                for sample in samples {
                    let s = radiance(sample);
                    let r = s.radiance;
                    sum[0] += r.l1;
                    sum[1] += r.l2;
                    sum[2] += r.l3;
                    misses += usize::from(!s.hit);
                }
                let scale = 1.0 / samples.len() as f32;
                Pixel {
                    components: sum.map(|c| c * scale),
                    background: misses as f32 * scale,
                }
            })
            .collect();

        let layer = |k: usize| -> Vec<[f32; 3]> {
            pixels.iter().map(|p| p.components[k].to_array()).collect()
        };
        let background = Vec3::from_array(BACKGROUND);
        let rgb: Vec<[f32; 3]> = pixels
            .iter()
            .map(|p| {
                let [l1, l2, l3] = p.components;
                (l1 + l2 + l3 + background * p.background).to_array()
            })
            .collect();
        let mut image = LinearImage::from_rgb(self.width, self.height, rgb)?;
        image.add_rgb_layer("L1", &layer(0))?;
        image.add_rgb_layer("L2", &layer(1))?;
        image.add_rgb_layer("L3", &layer(2))?;
        add_surface_layers(&mut image, &self.surfaces)?;
        Ok(image)
    }
}

/// Adds the layers of what each pixel's first sample hit, `(yarn, depth mm, normal)` or
/// `None` for the background: `yarn_id.Y` (−1 for none), `depth.Z` (∞) and `normal.XYZ` (0).
/// Shared by the baked and the reference renderer, so their EXRs have the same layout.
pub fn add_surface_layers(
    image: &mut LinearImage,
    surfaces: &[Option<(u32, f32, Vec3)>],
) -> Result<(), ImageError> {
    let of_surface = |f: &dyn Fn(&(u32, f32, Vec3)) -> f32, empty: f32| -> Vec<f32> {
        surfaces
            .iter()
            .map(|s| s.as_ref().map_or(empty, f))
            .collect()
    };
    image.add_channel("yarn_id.Y", of_surface(&|s| s.0 as f32, -1.0))?;
    image.add_channel("depth.Z", of_surface(&|s| s.1, f32::INFINITY))?;
    for (c, name) in ["normal.X", "normal.Y", "normal.Z"].into_iter().enumerate() {
        image.add_channel(name, of_surface(&|s| s.2[c], 0.0))?;
    }
    Ok(())
}

/// One finished pixel: the mean of each component over its samples.
#[derive(Clone, Copy, Debug)]
struct Pixel {
    components: [Vec3; 3],
    /// Fraction of the samples that missed every yarn.
    background: f32,
}
