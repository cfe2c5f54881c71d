//! `weavelight render`: the fabric in sunlight, as linear EXR (with L1, L2, L3, yarn id,
//! depth and normal layers) and an sRGB PNG preview, for one or more times of day and views.
//!
//! Light is the bake's (L1 Phong shadowed, L2 subsurface, L3 one bounce between yarns): a
//! WEAVE is baked in memory first (one `bake::bake` for all times, the same defaults as
//! `weavelight bake`); a BAKE file is loaded and checked against its weave file, and a stale
//! one is refused. `--direct-only` skips the bake and shades L1 alone, for quick looks.
//! `--method reference` path-traces the same scene without tables instead
//! (`super::render_reference`). The rendering is [`weavelight::pipeline::baked`]; flags are
//! in `super::render_common`.

use super::render_common::{self, ImageReport, Method, RenderArgs};
use super::{GlobalArgs, day};
use anyhow::{Context, bail};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::{Path, PathBuf};
use std::time::Instant;
use weavelight::bake::{self, BakeParams, store};
use weavelight::light::interreflection::InterreflectionParams;
use weavelight::light::sun::SunParams;
use weavelight::pipeline::Provenance;
use weavelight::pipeline::baked::{self, Lighting};
use weavelight::render::image::LinearImage;
use weavelight::render::integrator::RenderSettings;
use weavelight::scene::Scene;
use weavelight::timing::seconds_since;

#[derive(Serialize)]
struct Report {
    #[serde(flatten)]
    run: render_common::RunReport,
    light: &'static str,
    load_s: f64,
    bake_s: f64,
    bake_params: Option<BakeParams>,
    images: Vec<ImageReport>,
}

/// What the command renders from, by the file's extension.
enum InputKind {
    Weave,
    Bake,
}

fn input_kind(path: &Path) -> anyhow::Result<InputKind> {
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase());
    match ext.as_deref() {
        Some("toml" | "wif") => Ok(InputKind::Weave),
        Some("safetensors" | "bake") => Ok(InputKind::Bake),
        _ => bail!(
            "{}: expected a weave file (.toml, .wif) or a bake (.safetensors, .bake)",
            path.display()
        ),
    }
}

/// The light of a render, where its weave file is, and the seconds spent loading and baking.
struct Light {
    lighting: Lighting,
    weave_path: PathBuf,
    load_s: f64,
    bake_s: f64,
    /// What a bake in this process lit the weave on, with the weave's warnings: the scene to
    /// render on (the bake was made with the render's own flags, so its backend).
    prebuilt: Option<(Scene, Vec<String>)>,
}

/// The times `args` asks of a bake (`None`: every baked time).
fn wanted_times(args: &RenderArgs) -> Option<Vec<weavelight::light::sun::LocalTime>> {
    match (&args.times, args.time) {
        (Some(times), _) => Some(times.clone()),
        (None, Some(time)) => Some(vec![time]),
        (None, None) => None,
    }
}

/// A BAKE loaded and checked against its weave file.
fn load_bake(args: &RenderArgs) -> anyhow::Result<Light> {
    anyhow::ensure!(
        !args.direct_only,
        "--direct-only renders a WEAVE without baking; {} is a bake",
        args.input.display()
    );
    if let Some(flag) = args
        .given
        .iter()
        .find(|id| render_common::BAKE_TIME_FLAGS.contains(&id.as_str()))
    {
        bail!(
            "--{} does not apply to {}: a bake's sun positions and tables were fixed when it \
             was baked (bake again with --{0}, or render the weave file)",
            flag.replace('_', "-"),
            args.input.display()
        );
    }
    let t = Instant::now();
    let bake = store::load(&args.input)?;
    let weave_path = PathBuf::from(&bake.weave);
    store::check_weave(&bake, &args.input, &weave_path)
        .with_context(|| format!("refusing {}", args.input.display()))?;
    let load_s = seconds_since(t);
    // A day's sequence from a bake: its times at the bake's own date and place.
    let first = bake.times.first().map(|t| t.sun.params);
    let day = match first {
        Some(params) => args.day.times(|time| SunParams { time, ..params })?,
        None => None,
    };
    let wanted = day.or_else(|| wanted_times(args));
    Ok(Light {
        lighting: Lighting::baked(bake, wanted.as_deref())?,
        weave_path,
        load_s,
        bake_s: 0.0,
        prebuilt: None,
    })
}

/// A WEAVE's light: the direct sun alone, or baked here in memory.
fn bake_weave(args: &RenderArgs, hidden: bool) -> anyhow::Result<Light> {
    let suns = args.weave_suns()?;
    let weave_path = args.input.clone();
    if args.direct_only {
        let lighting = Lighting::DirectSun(suns);
        return Ok(Light {
            lighting,
            weave_path,
            load_s: 0.0,
            bake_s: 0.0,
            prebuilt: None,
        });
    }
    let params = super::bake::bake_params(
        args.uv_spacing,
        args.photons,
        InterreflectionParams {
            rays_per_cell: args.l3_rays,
            seed: args.l3_seed,
            bounces: args.l3_bounces,
        },
        args.backend.as_deref(),
        (&args.repeat, &args.sky, &args.subsurface),
    );
    let bar = if hidden {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(suns.len() as u64).with_style(
            ProgressStyle::with_template("{msg:>14} {bar:30} {pos}/{len} sun positions {elapsed}")
                .expect("valid template"),
        )
    };
    bar.set_message("bake: F");
    let progress = |stage: bake::Stage| match stage {
        bake::Stage::Bssrdf { .. } => bar.set_message("bake: lighting"),
        bake::Stage::SunPosition => bar.inc(1),
    };
    let t = Instant::now();
    let baked = bake::bake_with_scene(
        &args.input,
        &suns,
        &params,
        args.cache.cache().as_ref(),
        &progress,
    )
    .with_context(|| format!("baking {}", args.input.display()))?;
    bar.finish_and_clear();
    let bake_s = seconds_since(t);
    Ok(Light {
        lighting: Lighting::baked(baked.baked.bake, None)?,
        weave_path,
        load_s: 0.0,
        bake_s,
        prebuilt: Some((baked.scene, baked.warnings)),
    })
}

pub fn run(args: RenderArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    anyhow::ensure!(args.samples_per_pixel() >= 1, "--spp must be at least 1");
    args.check_distinct_outputs()?;
    let kind = input_kind(&args.input)?;
    if args.method == Method::Reference {
        anyhow::ensure!(
            matches!(kind, InputKind::Weave),
            "--method reference path-traces a WEAVE file (.toml, .wif) without tables; {} is a \
             bake, whose tables are the baked method's",
            args.input.display()
        );
        return super::render_reference::run(&args, global);
    }
    let hidden = global.quiet || args.json;
    let mut light = match kind {
        InputKind::Bake => load_bake(&args)?,
        InputKind::Weave => bake_weave(&args, hidden)?,
    };
    let t = Instant::now();
    // The render's geometry and backend are the bake's: the grid the tables were made on.
    let backend = args.backend_name(light.lighting.backend());
    let scene = match light.prebuilt.take() {
        Some((scene, warnings)) => {
            // The weave-level warnings (yarns scaled to fit, defaults assumed) as `weave info`
            // gives them.
            if !global.quiet {
                for w in &warnings {
                    eprintln!("warning: {}: {w}", light.weave_path.display());
                }
            }
            // Baked here with the render's own flags, so with the backend asked for.
            debug_assert_eq!(light.lighting.backend(), Some(backend.as_str()));
            scene
        }
        None => {
            let fabric = super::load_fabric(&light.weave_path.to_string_lossy(), global.quiet)?;
            render_common::build_scene(
                fabric,
                light.lighting.geometry_options(),
                &backend,
                &light.weave_path,
            )?
        }
    };
    let load_s = light.load_s + seconds_since(t);
    let lighting = &light.lighting;
    let images = render_frames(&args, &scene, &light, hidden)?;
    if args.json {
        render_common::print_json(&Report {
            run: render_common::RunReport::new(&args, &scene, start),
            light: if lighting.bake().is_some() {
                "baked"
            } else {
                "direct-sun"
            },
            load_s,
            bake_s: light.bake_s,
            bake_params: lighting.bake().map(|b| b.params.clone()),
            images,
        })?;
    }
    Ok(())
}

/// The most pixels a shot may have to be traced once for all the frames of a sequence: its
/// samples take ~0.5 KB a pixel at the default 16 samples on the silhouettes (300 MB at
/// 1024 × 1024 on the paper's weave) and the yarns they mirror ~0.25 KB more (a 1024² top
/// view's render peaks at 1.36 GB against 1.11 GB without them), so 2048 × 2048 keeps each
/// shot under ~3 GB.
const MAX_TRACED_PIXELS: usize = 2048 * 2048;

/// Renders and writes every frame × view of `light` on `scene`, printing a line per image.
fn render_frames(
    args: &RenderArgs,
    scene: &Scene,
    light: &Light,
    hidden: bool,
) -> anyhow::Result<Vec<ImageReport>> {
    let frames = light.lighting.frames(scene)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let settings = RenderSettings {
        samples_per_pixel: args.samples_per_pixel(),
        seed: args.seed,
        integration: args.antialias,
        translucency: args.translucency,
        // Only a bake's light holds the other yarns' radiance; under the direct sun alone the
        // mirror rays would be traced for nothing (`SurfaceRadiance::glossy_surface`).
        mirror_yarns: !args.no_mirrored_yarns && light.lighting.bake().is_some(),
    };
    let provenance = Provenance {
        input: args.input.clone(),
        weave_file: light.weave_path.clone(),
    };
    let weave_name = RenderArgs::weave_name(&light.weave_path);
    let mut images = Vec::new();
    let shots = args.shots();
    // Per shot, the day's thumbnails for its contact sheet (a day's sequence only).
    let mut thumbs: Vec<Vec<LinearImage>> = vec![Vec::new(); shots.len()];
    // Several frames: each shot is traced once and shaded under every sun (what the camera's
    // rays meet does not depend on the sun), while its samples fit in memory.
    let trace_once = frames.len() > 1 && args.width * args.height <= MAX_TRACED_PIXELS;
    let mut traced: Vec<Option<baked::TracedShot>> = shots.iter().map(|_| None).collect();
    for (index, frame) in frames.iter().enumerate() {
        for (s, shot) in shots.iter().enumerate() {
            let progress = render_common::row_progress(
                hidden,
                args.height,
                "{msg:>14} {bar:30} {pos}/{len} rows {elapsed}",
                format!("{} {}", frame.time, shot.view.name()),
            );
            // `baked::render`, with the trace kept for the shot's next frame where it fits.
            let t = Instant::now();
            let view = match &mut traced[s] {
                Some(view) => view,
                slot => slot.insert(baked::trace(scene, shot, &settings, &|| progress.inc(1))?),
            };
            let shaded = baked::shade(scene, &light.lighting, frame, view, &settings, &provenance)?;
            if !trace_once {
                traced[s] = None;
            }
            let rendered = baked::Rendered {
                render_s: seconds_since(t),
                ..shaded
            };
            progress.finish_and_clear();
            let t = Instant::now();
            let stem = if args.day.is_set() {
                thumbs[s].push(day::thumbnail(&rendered.image)?);
                day::frame_stem(&weave_name, shot.view.name(), index)
            } else {
                render_common::image_stem(&weave_name, &rendered.metadata, "")
            };
            let image = render_common::write_image(
                &rendered.image,
                &rendered.metadata,
                (&args.out, &stem),
                args.exposure,
                rendered.render_s,
                t,
            )?;
            if !hidden {
                println!(
                    "{}  sun {:.1}° up, azimuth {:.1}°  {:.2} s  (preview {:+.2} stops)",
                    image.exr.display(),
                    image.sun_elevation_deg,
                    image.sun_azimuth_deg,
                    image.render_s,
                    image.exposure_stops,
                );
            }
            images.push(image);
        }
    }
    if args.day.is_set() {
        // One exposure for the sheet: the brightest frame's (the least stops).
        let stops = images
            .iter()
            .map(|i| i.exposure_stops)
            .fold(f32::INFINITY, f32::min);
        for (shot, thumbs) in shots.iter().zip(&thumbs) {
            let sheet = args
                .out
                .join(format!("{weave_name}-{}-day.png", shot.view.name()));
            day::write_contact_sheet(&sheet, thumbs, stops)?;
            if !hidden {
                println!(
                    "{}  contact sheet of {} frames",
                    sheet.display(),
                    thumbs.len()
                );
            }
        }
    }
    Ok(images)
}
