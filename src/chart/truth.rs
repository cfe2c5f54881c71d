//! The truth a chart measures against: the reference renderer's image of the chart's scene at full
//! transport and high spp, with the variance of each pixel's mean, cached on disk so that a re-run
//! reuses it.
//!
//! The cache file is an EXR beside the chart (`reference-….exr`: RGB, `stderr.R/G/B` — the
//! standard error of each pixel's mean — and `yarn_id.Y`), named by the settings that select
//! it and carrying in its metadata a fingerprint of everything that determines it (the weave
//! file's bytes, the sun, view, size, samples, seed, renderer). A file whose fingerprint
//! differs — the weave file was edited, or an older renderer wrote it — is refused: it is
//! rendered again and replaced.

use super::ChartError;
use super::scene::ChartScene;
use crate::geometry::{FabricGeometry, GeometryOptions};
use crate::rays::select;
use crate::render::image::{LinearImage, read_exr, write_exr};
use crate::render::reference::{self, ReferenceScene, ReferenceSettings};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// An image of the chart's scene by the reference renderer, with its noise: the truth at high
/// spp, a point of the reference's convergence curve at low spp.
#[derive(Clone, Debug)]
pub struct VolumetricImage {
    /// The rendered image (the mean of each pixel's samples).
    pub image: LinearImage,
    /// Variance of each pixel's mean (the square of its standard error), per channel.
    pub variance: Vec<[f32; 3]>,
    /// Samples per pixel.
    pub spp: usize,
    /// Wall time of the render, s (of the original render, for a cached one).
    pub seconds: f64,
}

/// Whether [`cached_truth`] rendered the image or found it.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum CacheState {
    /// Read from the cache file.
    Reused,
    /// Rendered: there was no cache file.
    Rendered,
    /// Rendered: the cache file's fingerprint differed (stale), and it was replaced.
    ReplacedStale,
}

/// Air hops of the truth's paths: the reference's default, full transport (more change its
/// mean by < 0.1 %), never the one bounce the bake models: a truth that shares the model's
/// simplification would hide its error.
pub const TRUTH_MAX_BOUNCES: u32 = reference::DEFAULT_MAX_BOUNCES;

/// Renders `scene` with the reference renderer at `spp` samples per pixel on random streams
/// `seed`: [`render::reference`](crate::render::reference) at full transport
/// ([`TRUTH_MAX_BOUNCES`]) on the default backend and geometry, the camera framed as for the
/// baked images.
pub fn render_volumetric(
    scene: &ChartScene,
    spp: usize,
    seed: u64,
) -> Result<VolumetricImage, ChartError> {
    if spp < 2 {
        return Err(ChartError::Setting {
            name: "reference samples per pixel",
            reason: format!("{spp}: a standard error needs at least 2"),
        });
    }
    let t = Instant::now();
    let fabric = crate::weave::load(&scene.weave)?;
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default())?;
    let backend = select::backend(geometry.tubes(), crate::bake::default_backend())?;
    let camera = scene.camera(&geometry)?;
    let sky = scene
        .sky
        .map(|p| crate::light::sky::Sky::new(&scene.sun.sun, scene.sun.params.turbidity, &p))
        .transpose()
        .map_err(|e| ChartError::Setting {
            name: "sky",
            reason: e.to_string(),
        })?;
    let settings = ReferenceSettings {
        samples_per_pixel: spp,
        seed,
        max_bounces: TRUTH_MAX_BOUNCES,
    };
    let rendered = reference::render_reference(
        &ReferenceScene {
            fabric: &fabric,
            geometry: &geometry,
            backend: backend.as_ref(),
            camera: &camera,
            sun: &scene.sun.sun,
            sky: sky.as_ref(),
        },
        &settings,
        &|| {},
    )?;
    Ok(VolumetricImage {
        image: rendered.image,
        variance: rendered.variance,
        spp,
        // Geometry and backend included: what such an image costs from the weave file.
        seconds: crate::timing::seconds_since(t),
    })
}

/// The fingerprint a cache file for these settings must carry.
fn fingerprint(scene: &ChartScene, spp: usize, seed: u64) -> String {
    // What renders it: a cache written by another renderer or version is stale, and so is one
    // whose standard errors came from another sampling design.
    format!(
        "{};spp:{spp};seed:{seed};renderer:render::reference max_bounces {} stderr_batches {} \
         weavelight {}",
        scene.fingerprint(),
        TRUTH_MAX_BOUNCES,
        crate::render::reference::batches(spp),
        env!("CARGO_PKG_VERSION")
    )
}

/// Where the truth image for these settings is cached under `dir`.
pub fn cache_path(scene: &ChartScene, spp: usize, seed: u64, dir: &Path) -> PathBuf {
    let stem = scene
        .weave
        .file_stem()
        .map_or_else(|| "weave".into(), |s| s.to_string_lossy().into_owned());
    let t = scene.sun.params.time;
    dir.join(format!(
        "reference-{stem}-{:02}{:02}-{}-{}x{}-{spp}spp-seed{seed}.exr",
        t.hour,
        t.minute,
        scene.view.name(),
        scene.width,
        scene.height
    ))
}

// The cache file's metadata keys (and its name, `reference-…`) are those of the files already
// on disk: renaming them would turn every cache stale.
const FINGERPRINT_KEY: &str = "weavelight/chart_reference_fingerprint";
const SECONDS_KEY: &str = "weavelight/reference_seconds";

/// The truth image of `scene` from its cache file under `dir` if that file's fingerprint is
/// current, else rendered and written there.
pub fn cached_truth(
    scene: &ChartScene,
    spp: usize,
    seed: u64,
    dir: &Path,
) -> Result<(VolumetricImage, CacheState), ChartError> {
    let path = cache_path(scene, spp, seed, dir);
    let want = fingerprint(scene, spp, seed);
    let state = if path.exists() {
        let stored = read_exr(&path)?;
        if stored.metadata(FINGERPRINT_KEY) == Some(want.as_str()) {
            return Ok((from_cache(stored, spp)?, CacheState::Reused));
        }
        CacheState::ReplacedStale
    } else {
        CacheState::Rendered
    };
    let truth = render_volumetric(scene, spp, seed)?;
    let mut stored = truth.image.clone();
    let stderr: Vec<[f32; 3]> = truth.variance.iter().map(|v| v.map(f32::sqrt)).collect();
    if stored.channel("stderr.R").is_none() {
        stored.add_rgb_layer("stderr", &stderr)?;
    }
    stored.set_metadata(FINGERPRINT_KEY, &want)?;
    stored.set_metadata(SECONDS_KEY, &truth.seconds.to_string())?;
    std::fs::create_dir_all(dir).map_err(|error| ChartError::Read {
        path: dir.to_owned(),
        error,
    })?;
    write_exr(&path, &stored)?;
    Ok((truth, state))
}

/// The variance of each pixel's mean of a reference image, from its `stderr.R/G/B` layer
/// (the standard error of each pixel's mean); `None` when it has no such layer.
pub fn stderr_variance(image: &LinearImage) -> Option<Vec<[f32; 3]>> {
    let layer = |c: &str| image.channel(&format!("stderr.{c}"));
    let (r, g, b) = (layer("R")?, layer("G")?, layer("B")?);
    Some(
        (0..r.len())
            .map(|i| [r[i] * r[i], g[i] * g[i], b[i] * b[i]])
            .collect(),
    )
}

/// The truth image read back from its cache file (the variance from its `stderr` layer).
fn from_cache(stored: LinearImage, spp: usize) -> Result<VolumetricImage, ChartError> {
    let variance = stderr_variance(&stored).ok_or_else(|| ChartError::Setting {
        name: "cached reference",
        reason: "no stderr.R/G/B layer".into(),
    })?;
    let seconds = stored
        .metadata(SECONDS_KEY)
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    let mut image = LinearImage::from_rgb(stored.width(), stored.height(), stored.rgb().to_vec())?;
    if let Some(ids) = stored.channel("yarn_id.Y") {
        image.add_channel("yarn_id.Y", ids.to_vec())?;
    }
    Ok(VolumetricImage {
        image,
        variance,
        spp,
        seconds,
    })
}
