//! The reference render: the volumetric path tracer of
//! [`render::reference`](crate::render::reference) on a [`Scene`], under the same suns, views and
//! metadata as the baked render, plus its own (`weavelight/method`, the image mean and its standard
//! error).

use super::{ImageMetadata, PipelineError, PlaceText, Provenance, Shot};
use crate::bake::SunPosition;
use crate::light::sky::{Sky, SkyParams};
use crate::render::integrator::Translucency;
use crate::render::reference::{self, ReferenceImage, ReferenceScene, ReferenceSettings};
use crate::scene::Scene;

/// What the `weavelight/light` attribute says of a reference image.
const LIGHT: &str = "L1 + L2 + L3 (volumetric reference)";

/// A reference image (its metadata set on it) and what its metadata says.
pub struct Rendered {
    /// The image, its error estimate and statistics.
    pub reference: ReferenceImage,
    /// What the image's metadata says (besides the reference's own attributes).
    pub metadata: ImageMetadata,
}

/// Path-traces `scene` under `sun` and, when `sky_params` are given, its sky, for `shot`;
/// `on_row` is called once per finished row.
pub fn render(
    scene: &Scene,
    sun: &SunPosition,
    sky_params: Option<&SkyParams>,
    shot: &Shot,
    settings: &ReferenceSettings,
    provenance: &Provenance,
    on_row: &(dyn Fn() + Sync),
) -> Result<Rendered, PipelineError> {
    let camera = shot.camera(scene)?;
    let sky = sky_params
        .map(|p| Sky::new(&sun.sun, sun.params.turbidity, p))
        .transpose()
        .map_err(|error| PipelineError::Sky {
            label: sun.label.clone(),
            error,
        })?;
    let reference_scene = ReferenceScene {
        fabric: &scene.fabric,
        geometry: &scene.geometry,
        backend: scene.backend.as_ref(),
        camera: &camera,
        sun: &sun.sun,
        sky: sky.as_ref(),
    };
    let mut reference =
        reference::render_reference(&reference_scene, settings, on_row).map_err(|source| {
            PipelineError::Reference {
                input: provenance.input.clone(),
                source,
            }
        })?;
    let metadata = ImageMetadata {
        weave: scene.fabric.name.clone(),
        provenance: provenance.clone(),
        sun: sun.clone(),
        time: sun.params.time,
        view: shot.view,
        region: shot.region,
        light: LIGHT,
        sky: sky_params.copied(),
        backend: scene.backend.name(),
        samples_per_pixel: settings.samples_per_pixel,
        seed: settings.seed,
        translucency: Translucency::SeeThrough,
        geometry: scene.options.clone(),
        bake: None,
        place_text: PlaceText::Display,
        camera: camera.clone(),
    };
    metadata.write_to(&mut reference.image)?;
    Ok(Rendered {
        reference,
        metadata,
    })
}
