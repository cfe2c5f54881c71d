//! The truth a chart measures against: the volumetric reference render of the chart's scene,
//! with the variance of each pixel's mean, cached on disk so that a re-run reuses it.
//!
//! The cache file is an EXR beside the chart (`reference-….exr`: RGB, `stderr.R/G/B` — the
//! standard error of each pixel's mean — and `yarn_id.Y`), named by the settings that select
//! it and carrying in its metadata a fingerprint of everything that determines it (the weave
//! file's bytes, the sun, view, size, samples, seed, renderer). A file whose fingerprint
//! differs — the weave file was edited, or an older renderer wrote it — is refused: it is
//! rendered again and replaced.

use super::ChartError;
use super::scene::ChartScene;
use crate::render::image::{LinearImage, read_exr, write_exr};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What renders the reference, in the fingerprint: a cache written by another is stale.
pub const RENDERER: &str = "stand-in: baked method, batch means of 4 seeds";

/// A reference image and its noise.
#[derive(Clone, Debug)]
pub struct ReferenceImage {
    pub image: LinearImage,
    /// Variance of each pixel's mean (the square of its standard error), per channel.
    pub variance: Vec<[f32; 3]>,
    pub spp: usize,
    /// Wall time of the render, s (of the original render, for a cached one).
    pub seconds: f64,
}

/// Whether [`cached_reference`] rendered the image or found it.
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

/// Renders the reference of `scene` with `spp` samples per pixel on random streams `seed`.
pub fn render_reference(
    scene: &ChartScene,
    spp: usize,
    seed: u64,
) -> Result<ReferenceImage, ChartError> {
    if spp < 4 {
        return Err(ChartError::Setting {
            name: "reference samples per pixel",
            reason: format!("{spp}: the batch-means variance needs at least 4"),
        });
    }
    let t = Instant::now();
    // Stand-in until the volumetric reference is merged: the default bake, rendered in four
    // batches on independent seeds; the batch means give the variance of the pixel mean.
    let params = crate::bake::BakeParams::default();
    let batches = 4;
    let mut sum: Option<Vec<[f64; 3]>> = None;
    let mut sum2 = vec![[0.0f64; 3]; scene.width * scene.height];
    let mut first = None;
    for b in 0..batches {
        let mut batch_scene = scene.clone();
        batch_scene.baked_spp = spp / batches;
        batch_scene.seed = seed.wrapping_add(b as u64 * 0x9E37_79B9);
        let run = super::scene::render_baked(&batch_scene, &params, None)?;
        let s = sum.get_or_insert_with(|| vec![[0.0; 3]; run.image.rgb().len()]);
        for ((s, s2), p) in s.iter_mut().zip(&mut sum2).zip(run.image.rgb()) {
            for c in 0..3 {
                s[c] += f64::from(p[c]);
                s2[c] += f64::from(p[c]).powi(2);
            }
        }
        first.get_or_insert(run.image);
    }
    let sum = sum.expect("at least one batch");
    let n = batches as f64;
    let mean: Vec<[f32; 3]> = sum.iter().map(|s| s.map(|x| (x / n) as f32)).collect();
    let variance = sum
        .iter()
        .zip(&sum2)
        .map(|(s, s2)| {
            std::array::from_fn(|c| ((s2[c] - s[c] * s[c] / n) / (n - 1.0) / n).max(0.0) as f32)
        })
        .collect();
    let mut image = LinearImage::from_rgb(scene.width, scene.height, mean)?;
    let ids = first
        .as_ref()
        .and_then(|f| f.channel("yarn_id.Y"))
        .map(<[f32]>::to_vec)
        .unwrap_or_else(|| vec![-1.0; scene.width * scene.height]);
    image.add_channel("yarn_id.Y", ids)?;
    Ok(ReferenceImage {
        image,
        variance,
        spp,
        seconds: t.elapsed().as_secs_f64(),
    })
}

/// The fingerprint a cache file for these settings must carry.
fn fingerprint(scene: &ChartScene, spp: usize, seed: u64) -> String {
    format!(
        "{};spp:{spp};seed:{seed};renderer:{RENDERER}",
        scene.fingerprint()
    )
}

/// Where the reference for these settings is cached under `dir`.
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

const FINGERPRINT_KEY: &str = "weavelight/chart_reference_fingerprint";
const SECONDS_KEY: &str = "weavelight/reference_seconds";

/// The reference of `scene` from its cache file under `dir` if that file's fingerprint is
/// current, else rendered and written there.
pub fn cached_reference(
    scene: &ChartScene,
    spp: usize,
    seed: u64,
    dir: &Path,
) -> Result<(ReferenceImage, CacheState), ChartError> {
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
    let reference = render_reference(scene, spp, seed)?;
    let mut stored = reference.image.clone();
    let stderr: Vec<[f32; 3]> = reference
        .variance
        .iter()
        .map(|v| v.map(f32::sqrt))
        .collect();
    stored.add_rgb_layer("stderr", &stderr)?;
    stored.set_metadata(FINGERPRINT_KEY, &want)?;
    stored.set_metadata(SECONDS_KEY, &reference.seconds.to_string())?;
    std::fs::create_dir_all(dir).map_err(|error| ChartError::Read {
        path: dir.to_owned(),
        error,
    })?;
    write_exr(&path, &stored)?;
    Ok((reference, state))
}

fn from_cache(stored: LinearImage, spp: usize) -> Result<ReferenceImage, ChartError> {
    let layer = |c: &str| {
        stored
            .channel(&format!("stderr.{c}"))
            .map(<[f32]>::to_vec)
            .ok_or_else(|| ChartError::Setting {
                name: "cached reference",
                reason: format!("no stderr.{c} layer"),
            })
    };
    let (r, g, b) = (layer("R")?, layer("G")?, layer("B")?);
    let variance = (0..r.len())
        .map(|i| [r[i] * r[i], g[i] * g[i], b[i] * b[i]])
        .collect();
    let seconds = stored
        .metadata(SECONDS_KEY)
        .and_then(|s| s.parse().ok())
        .unwrap_or(f64::NAN);
    let mut image = LinearImage::from_rgb(stored.width(), stored.height(), stored.rgb().to_vec())?;
    if let Some(ids) = stored.channel("yarn_id.Y") {
        image.add_channel("yarn_id.Y", ids.to_vec())?;
    }
    Ok(ReferenceImage {
        image,
        variance,
        spp,
        seconds,
    })
}
