//! The baked render: each camera hit shaded from a bake's tables (L1 + L2 + L3), or from the
//! direct sun alone (L1, shadowed) when no bake is wanted. [`Lighting`] holds either, turns
//! into one [`Frame`] per sun position, and [`render`] makes one image of a frame.

use super::{BakeStamp, ImageMetadata, PipelineError, PlaceText, Provenance, Shot};
use crate::bake::SunPosition;
use crate::bake::store::Bake;
use crate::geometry::GeometryOptions;
use crate::light::SurfaceRadiance;
use crate::light::radiance::BakedLighting;
use crate::light::sun::LocalTime;
use crate::render::direct::DirectSunLight;
use crate::render::image::LinearImage;
use crate::render::integrator::{self, RenderSettings};
use crate::scene::Scene;
use crate::timing::seconds_since;
use std::time::Instant;

/// Where a baked render's light comes from.
pub enum Lighting {
    /// A bake's tables, at the bake's times listed by index (in the order to render).
    Baked {
        /// The bake (loaded from a file, or baked in memory).
        bake: Box<Bake>,
        /// Indices into `bake.times`.
        times: Vec<usize>,
    },
    /// The direct sun alone (L1, shadowed; L2 = L3 = 0) under each of these sun positions.
    DirectSun(Vec<SunPosition>),
}

impl Lighting {
    /// The tables of `bake` at the local times `wanted` (every baked time when `None`); a time
    /// that is not baked is refused with the list of those that are.
    pub fn baked(bake: Bake, wanted: Option<&[LocalTime]>) -> Result<Self, PipelineError> {
        let times = match wanted {
            None => (0..bake.times.len()).collect(),
            Some(wanted) => {
                let parsed = |label: &str| label.trim().parse::<LocalTime>().ok();
                wanted
                    .iter()
                    .map(|&w| {
                        bake.times
                            .iter()
                            .position(|t| parsed(&t.label) == Some(w))
                            .ok_or_else(|| PipelineError::TimeNotBaked {
                                time: w,
                                baked: bake
                                    .times
                                    .iter()
                                    .map(|t| t.label.as_str())
                                    .collect::<Vec<_>>()
                                    .join(", "),
                            })
                    })
                    .collect::<Result<_, _>>()?
            }
        };
        Ok(Self::Baked {
            bake: Box::new(bake),
            times,
        })
    }

    /// The bake, if the light is baked.
    pub fn bake(&self) -> Option<&Bake> {
        match self {
            Self::Baked { bake, .. } => Some(bake),
            Self::DirectSun(_) => None,
        }
    }

    /// The geometry the light is computed on: the bake's grid (the lighting tables are made
    /// on it), else the default.
    pub fn geometry_options(&self) -> GeometryOptions {
        GeometryOptions {
            uv_spacing_mm: self
                .bake()
                .map_or(GeometryOptions::default().uv_spacing_mm, |b| {
                    b.params.uv_spacing_mm
                }),
            ..GeometryOptions::default()
        }
    }

    /// The bake's ray backend, if the light is baked.
    pub fn backend(&self) -> Option<&str> {
        self.bake().map(|b| b.params.backend.as_str())
    }

    /// What the light is, in words (the `weavelight/light` attribute).
    pub fn description(&self) -> &'static str {
        match self {
            Self::Baked { .. } => "L1 + L2 + L3 (bake)",
            Self::DirectSun(_) => "direct sun (L1 only; L2 = L3 = 0)",
        }
    }

    /// One frame per time to render, lit on `scene` (which must be built from the fabric and,
    /// for a bake, with [`geometry_options`](Self::geometry_options)).
    pub fn frames<'a>(&'a self, scene: &'a Scene) -> Result<Vec<Frame<'a>>, PipelineError> {
        match self {
            Self::Baked { bake, times } => times
                .iter()
                .map(|&i| {
                    let t = &bake.times[i];
                    Ok(Frame {
                        time: t.label.trim().parse().map_err(|source| {
                            PipelineError::BakedTime {
                                label: t.label.clone(),
                                source,
                            }
                        })?,
                        sun: &t.sun,
                        light: FrameLight::Baked(&t.lighting),
                    })
                })
                .collect(),
            Self::DirectSun(suns) => suns
                .iter()
                .map(|s| {
                    Ok(Frame {
                        time: s.params.time,
                        sun: s,
                        light: FrameLight::Direct(DirectSunLight::new(
                            &scene.fabric,
                            &scene.geometry,
                            scene.backend.as_ref(),
                            &s.sun,
                        )?),
                    })
                })
                .collect(),
        }
    }
}

/// One time of day to render: its sun and the light on the yarns.
pub struct Frame<'a> {
    /// The local time (a bake's label, parsed).
    pub time: LocalTime,
    /// The sun position.
    pub sun: &'a SunPosition,
    light: FrameLight<'a>,
}

enum FrameLight<'a> {
    Baked(&'a BakedLighting),
    Direct(DirectSunLight<'a>),
}

impl Frame<'_> {
    fn radiance(&self) -> &dyn SurfaceRadiance {
        match &self.light {
            FrameLight::Baked(light) => *light,
            FrameLight::Direct(light) => light,
        }
    }
}

/// A rendered image, its metadata set on it, and what it took.
pub struct Rendered {
    /// The image, with [`ImageMetadata::exr_attributes`] set.
    pub image: LinearImage,
    /// What the image's metadata says.
    pub metadata: ImageMetadata,
    /// Wall time of the render, s.
    pub render_s: f64,
}

/// Renders `frame` of `lighting` on `scene` for `shot`; `on_row` is called once per finished
/// row. The same as [`trace`] then [`shade`].
pub fn render(
    scene: &Scene,
    lighting: &Lighting,
    frame: &Frame<'_>,
    shot: &Shot,
    settings: &RenderSettings,
    provenance: &Provenance,
    on_row: &(dyn Fn() + Sync),
) -> Result<Rendered, PipelineError> {
    let t = Instant::now();
    let view = trace(scene, shot, settings, on_row)?;
    let mut rendered = shade(scene, lighting, frame, &view, settings, provenance)?;
    rendered.render_s = seconds_since(t);
    Ok(rendered)
}

/// What `shot`'s camera sees of `scene`, before any light: one trace serves every frame of a
/// day ([`integrator::ViewSamples`]).
pub struct TracedShot {
    shot: Shot,
    camera: crate::render::camera::Camera,
    samples: integrator::ViewSamples,
}

/// Traces `shot` of `scene` ([`integrator::ViewSamples::trace`]); `on_row` is called once per
/// finished row.
pub fn trace(
    scene: &Scene,
    shot: &Shot,
    settings: &RenderSettings,
    on_row: &(dyn Fn() + Sync),
) -> Result<TracedShot, PipelineError> {
    let camera = shot.camera(scene)?;
    let samples = integrator::ViewSamples::trace(
        &camera,
        &scene.geometry,
        scene.backend.as_ref(),
        scene.fabric.largest_tau_per_mm(),
        settings,
        on_row,
    );
    Ok(TracedShot {
        shot: *shot,
        camera,
        samples,
    })
}

/// The image of the traced shot `view` under `frame` of `lighting`, its metadata set;
/// `render_s` is the shading's time.
pub fn shade(
    scene: &Scene,
    lighting: &Lighting,
    frame: &Frame<'_>,
    view: &TracedShot,
    settings: &RenderSettings,
    provenance: &Provenance,
) -> Result<Rendered, PipelineError> {
    let t = Instant::now();
    let mut image = view.samples.shade(frame.radiance())?;
    let render_s = seconds_since(t);
    let shot = &view.shot;
    let metadata = ImageMetadata {
        weave: scene.fabric.name.clone(),
        provenance: provenance.clone(),
        sun: frame.sun.clone(),
        time: frame.time,
        view: shot.view,
        region: shot.region,
        light: lighting.description(),
        sky: lighting.bake().and_then(|b| b.params.sky.map(|s| s.sky)),
        backend: scene.backend.name(),
        samples_per_pixel: settings.samples_per_pixel,
        seed: settings.seed,
        translucency: settings.translucency,
        geometry: scene.options.clone(),
        bake: lighting.bake().map(BakeStamp::of),
        place_text: PlaceText::Json,
        camera: view.camera.clone(),
    };
    metadata.write_to(&mut image)?;
    Ok(Rendered {
        image,
        metadata,
        render_s,
    })
}
