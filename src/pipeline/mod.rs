//! The render pipeline as library calls: a [`Scene`] and its light in, images with typed metadata
//! out. [`baked`] renders the paper's method (a bake's tables, or the direct sun alone);
//! [`reference`](mod@reference) path-traces the same scene without tables. Both frame the camera
//! the same way ([`Shot`]) and describe each image with one [`ImageMetadata`], which becomes the
//! EXR's `weavelight/*` attributes. Writing files and printing is the caller's (the CLI's
//! `render`); the physics is in `docs/METHOD.md`.

pub mod baked;
pub mod reference;

use crate::bake::SunPosition;
use crate::bake::store::Bake;
use crate::geometry::GeometryOptions;
use crate::light::sky::SkyParams;
use crate::light::sun::LocalTime;
use crate::light::sun::SunError;
use crate::render::camera::{Camera, CameraError, Region, Viewpoint};
use crate::render::direct::DirectError;
use crate::render::image::{ImageError, LinearImage, StandardAttributes};
use crate::render::integrator::Translucency;
use crate::render::reference::ReferenceError;
use crate::scene::Scene;
use std::path::PathBuf;
use thiserror::Error;

/// One image's viewpoint and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Shot {
    /// Where the camera looks from.
    pub view: Viewpoint,
    /// Parallel projection instead of the pinhole.
    pub orthographic: bool,
    /// Width the orthographic image spans, mm (default: the viewpoint's own framing).
    pub ortho_width_mm: Option<f64>,
    /// Image width, pixels.
    pub width: usize,
    /// Image height, pixels.
    pub height: usize,
    /// The part of the fabric a preset frames (default: all of it).
    pub region: Option<Region>,
}

impl Shot {
    /// The camera of this shot (a preset framed on `scene`'s bounds or on its region, or
    /// placed by hand).
    pub fn camera(&self, scene: &Scene) -> Result<Camera, CameraError> {
        let bounds = match self.region {
            Some(region) => region.frame(scene.bounds())?,
            None => scene.bounds(),
        };
        self.view.camera(
            bounds,
            self.orthographic,
            self.ortho_width_mm,
            self.width,
            self.height,
        )
    }
}

/// Where a scene came from, as the images' metadata names it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Provenance {
    /// The file the render was asked for (a weave file or a bake).
    pub input: PathBuf,
    /// The weave file the scene was loaded from (a bake's own weave file for a bake).
    pub weave_file: PathBuf,
}

/// How the place's numbers (UTC offset, latitude, longitude) are written in the metadata.
///
/// The baked renderer has always written them as the bake file's JSON does (`3.0`), the
/// reference as Rust prints an `f64` (`3`); kept apart so that existing EXR attributes stay
/// the same text.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlaceText {
    /// `serde_json`'s number text.
    Json,
    /// Rust's `Display` of `f64`.
    Display,
}

/// What the `bake_params` and `bake_fingerprint` attributes record of a bake.
#[derive(Clone, Debug, PartialEq)]
pub struct BakeStamp {
    /// The bake's parameters as JSON.
    pub params_json: String,
    /// The bake's fingerprint.
    pub fingerprint: String,
}

impl BakeStamp {
    /// The stamp of `bake`.
    pub fn of(bake: &Bake) -> Self {
        Self {
            params_json: serde_json::to_string(&bake.params).expect("bake parameters serialise"),
            fingerprint: bake.fingerprint.clone(),
        }
    }
}

/// Everything an image's metadata says about how it was made.
#[derive(Clone, Debug, PartialEq)]
pub struct ImageMetadata {
    /// The fabric's name.
    pub weave: String,
    /// The files the scene came from.
    pub provenance: Provenance,
    /// The sun position the image is lit by.
    pub sun: SunPosition,
    /// The local time the image is labelled with.
    pub time: LocalTime,
    /// The viewpoint.
    pub view: Viewpoint,
    /// The part of the fabric the viewpoint frames, if not all of it.
    pub region: Option<Region>,
    /// What light is computed, in words (`L1 + L2 + L3 (bake)`, …).
    pub light: &'static str,
    /// The sky lighting the image besides the sun, if any.
    pub sky: Option<SkyParams>,
    /// The ray backend's name.
    pub backend: &'static str,
    /// Samples per pixel.
    pub samples_per_pixel: usize,
    /// Seed of the sample pattern.
    pub seed: u64,
    /// Whether camera rays saw through the yarns (the reference's always do).
    pub translucency: Translucency,
    /// The options the geometry was built with.
    pub geometry: GeometryOptions,
    /// The bake the light came from, if any.
    pub bake: Option<BakeStamp>,
    /// How the place's numbers are written.
    pub place_text: PlaceText,
    /// The camera the image was seen through (for OpenEXR's `worldToCamera`, `worldToNDC`).
    pub camera: Camera,
}

/// What the EXR attribute `weavelight/units` says of the pixel values.
const UNITS: &str = "W/(m² sr), linear sRGB (Rec. 709, D65)";

impl ImageMetadata {
    /// The `weavelight/*` EXR attributes, in the order they are written.
    pub fn exr_attributes(&self) -> Vec<(&'static str, String)> {
        let place = |x: f64| match self.place_text {
            PlaceText::Json => serde_json::Value::from(x).to_string(),
            PlaceText::Display => x.to_string(),
        };
        let (params, sun) = (&self.sun.params, &self.sun.sun);
        let mut attributes = vec![
            ("weavelight/weave", self.weave.clone()),
            (
                "weavelight/weave_file",
                self.provenance.weave_file.display().to_string(),
            ),
            (
                "weavelight/input",
                self.provenance.input.display().to_string(),
            ),
            ("weavelight/date", params.date.to_string()),
            ("weavelight/time", self.time.to_string()),
            ("weavelight/utc_offset_h", place(params.utc_offset_h)),
            ("weavelight/latitude_deg", place(params.latitude_deg)),
            ("weavelight/longitude_deg", place(params.longitude_deg)),
            (
                "weavelight/sun_elevation_deg",
                sun.apparent_elevation_deg.to_string(),
            ),
            ("weavelight/sun_azimuth_deg", sun.azimuth_deg.to_string()),
            (
                "weavelight/sun_irradiance_w_m2",
                sun.irradiance_w_m2.to_string(),
            ),
            ("weavelight/view", self.view.name().to_owned()),
            ("weavelight/light", self.light.to_owned()),
            (
                "weavelight/sky",
                self.sky.as_ref().map_or_else(
                    || "null".to_owned(),
                    |sky| serde_json::to_string(sky).expect("sky serialises"),
                ),
            ),
            ("weavelight/backend", self.backend.to_owned()),
            (
                "weavelight/samples_per_pixel",
                self.samples_per_pixel.to_string(),
            ),
            ("weavelight/seed", self.seed.to_string()),
            (
                "weavelight/translucency",
                self.translucency.name().to_owned(),
            ),
            (
                "weavelight/geometry",
                serde_json::to_string(&self.geometry).expect("options serialise"),
            ),
            ("weavelight/units", UNITS.to_owned()),
        ];
        if let Some(region) = self.region {
            attributes.push(("weavelight/region_mm", region.to_string()));
        }
        if let Some(bake) = &self.bake {
            attributes.push(("weavelight/bake_params", bake.params_json.clone()));
            attributes.push(("weavelight/bake_fingerprint", bake.fingerprint.clone()));
        }
        attributes
    }

    /// OpenEXR's standard attributes of the image: the scene's local date and time, its UTC
    /// offset, place and height, the camera's matrices and a one-line description.
    pub fn standard_attributes(&self) -> StandardAttributes {
        let p = &self.sun.params;
        let matrix = |m: [[f64; 4]; 4]| m.map(|row| row.map(|x| x as f32));
        StandardAttributes {
            capture_date: Some(format!(
                "{:04}:{:02}:{:02} {:02}:{:02}:{:02}",
                p.date.year,
                p.date.month,
                p.date.day,
                self.time.hour,
                self.time.minute,
                self.time.second.floor() as u32
            )),
            // OpenEXR's sign: UTC = local time + utcOffset.
            utc_offset_s: Some((-p.utc_offset_h * 3600.0) as f32),
            latitude_deg: Some(p.latitude_deg as f32),
            longitude_deg: Some(p.longitude_deg as f32),
            altitude_m: Some(p.height_m as f32),
            world_to_camera: Some(matrix(self.camera.world_to_camera())),
            world_to_ndc: Some(matrix(self.camera.world_to_ndc())),
            owner: None,
            comments: Some(format!(
                "weavelight {}: {}{} of {}, {} view, {} {}; world in mm",
                env!("CARGO_PKG_VERSION"),
                self.light,
                match &self.sky {
                    Some(sky) => format!(", sun and {} sky", sky.model.name()),
                    None => ", sun alone".to_owned(),
                },
                self.weave,
                self.view.name(),
                p.date,
                self.time,
            )),
        }
    }

    /// Sets [`exr_attributes`](Self::exr_attributes) and the
    /// [`standard_attributes`](Self::standard_attributes) on `image`.
    pub fn write_to(&self, image: &mut LinearImage) -> Result<(), ImageError> {
        for (key, value) in &self.exr_attributes() {
            image.set_metadata(key, value)?;
        }
        image.standard = self.standard_attributes();
        Ok(())
    }
}

/// Why an image of the pipeline could not be made.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// The sky over a sun position could not be made.
    #[error("sky over {label}: {error}")]
    Sky {
        /// The sun position's label.
        label: String,
        /// What the sky model reported.
        error: crate::light::sky::SkyError,
    },
    /// A time asked for is not one of the bake's.
    #[error("time {time} is not in the bake (baked: {baked}); bake it with --times")]
    TimeNotBaked {
        /// The time asked for.
        time: LocalTime,
        /// The bake's time labels, comma-separated.
        baked: String,
    },
    /// A bake's time label does not parse as a local time.
    #[error("baked time {label:?}")]
    BakedTime {
        /// The label as stored.
        label: String,
        /// Why it does not parse.
        #[source]
        source: SunError,
    },
    /// The camera cannot be framed.
    #[error(transparent)]
    Camera(#[from] CameraError),
    /// The direct sun cannot light the scene.
    #[error(transparent)]
    Direct(#[from] DirectError),
    /// The reference renderer failed on the scene from `input`.
    #[error("reference render of {}", input.display())]
    Reference {
        /// The render's input file.
        input: PathBuf,
        /// Why.
        #[source]
        source: ReferenceError,
    },
    /// The image or its metadata could not be made.
    #[error(transparent)]
    Image(#[from] ImageError),
}
