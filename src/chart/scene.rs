//! The one scene every point of a chart renders — weave, sun, camera, image size — and the
//! baked render of it under a point's parameters, timed and sized.

use super::ChartError;
use super::measure::geometry_bytes;
use crate::bake::{self, BakeParams, SunPosition};
use crate::geometry::{FabricGeometry, GeometryOptions};
use crate::light::sky::SkyParams;
use crate::light::sun::SunParams;
use crate::optics::grid::BssrdfParams;
use crate::rays::select;
use crate::render::camera::{Camera, View};
use crate::render::image::LinearImage;
use crate::render::integrator::{self, RenderSettings};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What every image of a chart shares.
#[derive(Clone, Debug)]
pub struct ChartScene {
    /// The weave file every image renders.
    pub weave: PathBuf,
    /// The weave file's bytes when the scene was set up (its CRC-32 goes into fingerprints).
    weave_crc32: u32,
    /// The sun position every image renders under.
    pub sun: SunPosition,
    /// Where the camera looks from.
    pub view: View,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// Samples per pixel of every baked image, stratified with `seed`: enough that the yarns'
    /// edges are antialiased like the truth image's, so that edge aliasing is not counted as the
    /// method's error.
    pub baked_spp: usize,
    /// Seed of the sub-pixel sample pattern and of the random streams.
    pub seed: u64,
    /// The sky over the sun, if any: the truth's, and the one every baked point bakes.
    pub sky: Option<SkyParams>,
}

impl ChartScene {
    /// The scene of `weave` under the sun of `sun` (labelled by its local time) and `sky`,
    /// seen from `view` at `width × height`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        weave: &Path,
        sun: SunParams,
        sky: Option<SkyParams>,
        view: View,
        (width, height): (usize, usize),
        baked_spp: usize,
        seed: u64,
    ) -> Result<Self, ChartError> {
        let bytes = std::fs::read(weave).map_err(|error| ChartError::Read {
            path: weave.to_owned(),
            error,
        })?;
        if width == 0 || height == 0 || baked_spp == 0 {
            return Err(ChartError::Setting {
                name: "image size and samples per pixel",
                reason: format!("{width} × {height} at {baked_spp} spp: all must be at least 1"),
            });
        }
        let sun = bake::sun_positions(&[sun])?.remove(0);
        Ok(Self {
            weave: weave.to_owned(),
            weave_crc32: crc32fast::hash(&bytes),
            sun,
            view,
            width,
            height,
            baked_spp,
            seed,
            sky,
        })
    }

    /// A string that changes with the weave file's bytes and every setting of the scene.
    pub fn fingerprint(&self) -> String {
        format!(
            "weave-crc32:{:08x};sun:{};sky:{};view:{};size:{}x{}",
            self.weave_crc32,
            serde_json::to_string(&self.sun.params).expect("sun parameters serialise"),
            serde_json::to_string(&self.sky).expect("sky parameters serialise"),
            self.view.name(),
            self.width,
            self.height
        )
    }

    /// The camera on `geometry`, framed as `weavelight render` frames it.
    pub fn camera(&self, geometry: &FabricGeometry) -> Result<Camera, ChartError> {
        let (lo, hi) = geometry.bounds();
        Ok(Camera::framing(
            self.view,
            (lo.as_dvec3(), hi.as_dvec3()),
            false,
            self.width,
            self.height,
        )?)
    }
}

/// Bytes of what a baked point's model holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
pub struct ModelBytes {
    /// F of every distinct yarn material (f32 values; the standard errors are not needed to
    /// render).
    pub f: usize,
    /// The bake's tables as stored in its file (shadow masks, L2, L3).
    pub bake: usize,
    /// The primitives given to the ray backend ([`geometry_bytes`]).
    pub geometry: usize,
}

impl ModelBytes {
    /// Bytes of the whole model (F, bake and geometry).
    pub fn total(&self) -> usize {
        self.f + self.bake + self.geometry
    }
}

/// One baked render, timed.
pub struct BakedRun {
    /// The rendered image, linear RGB.
    pub image: LinearImage,
    /// Wall time of `bake::bake` (F read from the cache or baked, shadow masks, L2, L3).
    pub bake_s: f64,
    /// Wall time of the render: geometry, ray backend, camera rays and shading.
    pub render_s: f64,
    /// Whether F came from the cache directory.
    pub f_cached: bool,
    /// Bytes of the model the image rendered from.
    pub bytes: ModelBytes,
}

/// Bakes and renders `scene` with `params` at `spp` samples per pixel; F is read from (and
/// written to) `f_cache` when given, else baked afresh.
pub fn render_baked(
    scene: &ChartScene,
    params: &BakeParams,
    spp: usize,
    f_cache: Option<&crate::bake::cache::BssrdfCache>,
) -> Result<BakedRun, ChartError> {
    let t = Instant::now();
    let mut run = bake::bake_weaves(
        &[scene.weave.as_path()],
        std::slice::from_ref(&scene.sun),
        params,
        f_cache,
        &|_| {},
    )?;
    let bake_s = crate::timing::seconds_since(t);
    let f_cached = run.bssrdf.iter().all(|f| f.cached);
    let baked = run.weaves.remove(0);

    // As `weavelight render` does with a bake: the bake's grid, the bake's backend.
    let t = Instant::now();
    let fabric = crate::weave::load(&scene.weave)?;
    let options = GeometryOptions {
        uv_spacing_mm: params.uv_spacing_mm,
        ..GeometryOptions::default()
    };
    let geometry = FabricGeometry::build(&fabric, &options)?;
    let backend = select::backend(geometry.tubes(), &params.backend)?;
    let camera = scene.camera(&geometry)?;
    // The renderer's default integration: the error and time a user's render has.
    let settings = RenderSettings {
        samples_per_pixel: spp,
        seed: scene.seed,
        ..RenderSettings::default()
    };
    let image = integrator::render(
        &camera,
        &geometry,
        backend.as_ref(),
        &baked.bake.times[0].lighting,
        fabric.largest_tau_per_mm(),
        &settings,
        &|| {},
    )?;
    let render_s = crate::timing::seconds_since(t);

    let shape = select::info(&params.backend)?.shape;
    let bytes = ModelBytes {
        f: f_bytes(&fabric, &geometry, params)?,
        bake: baked.bake.tensor_bytes(),
        geometry: geometry_bytes(geometry.tubes(), shape),
    };
    Ok(BakedRun {
        image,
        bake_s,
        render_s,
        f_cached,
        bytes,
    })
}

/// Bytes of the F values of the distinct F (material and section) of `geometry`'s yarns.
fn f_bytes(
    fabric: &crate::weave::Fabric,
    geometry: &FabricGeometry,
    params: &BakeParams,
) -> Result<usize, ChartError> {
    let mut distinct: Vec<BssrdfParams> = Vec::new();
    for y in geometry.yarns() {
        let mut f = BssrdfParams::for_section(&fabric.materials[y.material()], y.section())
            .map_err(|e| ChartError::Setting {
                name: "material",
                reason: e.to_string(),
            })?;
        if let Some([theta_l, phi_l]) = params.incident_cells {
            (f.grid.theta_l, f.grid.phi_l) = (theta_l, phi_l);
        }
        if !distinct.contains(&f) {
            distinct.push(f);
        }
    }
    Ok(distinct
        .iter()
        .map(|f| f.values() as usize * std::mem::size_of::<f32>())
        .sum())
}
