//! `weavelight render WEAVE --method reference`: the volumetric reference
//! ([`weavelight::pipeline::reference`]) under the same suns, views and EXR layout as the
//! baked renderer, plus a per-pixel standard-error layer (`stderr.R/G/B`) and the image mean's
//! standard error in the metadata and the `--json` report.

use super::GlobalArgs;
use super::render_common::{self, RenderArgs};
use anyhow::Context;
use serde::Serialize;
use std::time::Instant;
use weavelight::bake::SunPosition;
use weavelight::geometry::GeometryOptions;
use weavelight::pipeline::{self, Provenance};
use weavelight::render::reference::ReferenceSettings;
use weavelight::scene::Scene;

#[derive(Serialize)]
struct Report {
    #[serde(flatten)]
    run: render_common::RunReport,
    method: &'static str,
    max_bounces: u32,
    seed: u64,
    images: Vec<ImageReport>,
}

#[derive(Serialize)]
struct ImageReport {
    /// What the baked renderer reports of an image …
    #[serde(flatten)]
    image: render_common::ImageReport,
    /// … and the reference's mean RGB over the image, W/(m² sr),
    mean_rgb: [f64; 3],
    /// its standard error (null with one sample per pixel),
    mean_stderr: [f64; 3],
    /// and the walks stopped by its safety limits.
    lost_paths: u64,
}

/// Runs the reference for a WEAVE input (the caller has checked the input kind).
pub fn run(args: &RenderArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    anyhow::ensure!(
        !args.direct_only,
        "--direct-only is a baked-method shortcut; --method reference computes every term"
    );
    if args.samples_per_pixel() < 2 && !global.quiet {
        eprintln!(
            "warning: --spp {}: one path per pixel gives no standard error (null in --json); \
             the reference needs many, e.g. --spp 64",
            args.samples_per_pixel()
        );
    }
    let suns = args.weave_suns()?;
    let fabric = super::load_fabric(&args.input.to_string_lossy(), global.quiet)?;
    let scene = render_common::build_scene(
        fabric,
        GeometryOptions::default(),
        &args.backend_name(None),
        &args.input,
    )?;
    let images = render_suns(args, &scene, &suns, global.quiet || args.json)?;
    if args.json {
        render_common::print_json(&Report {
            run: render_common::RunReport::new(args, &scene, start),
            method: "reference",
            max_bounces: args.max_bounces,
            seed: args.seed,
            images,
        })?;
    }
    Ok(())
}

/// Renders and writes the reference of every sun × view, printing a line per image.
fn render_suns(
    args: &RenderArgs,
    scene: &Scene,
    suns: &[SunPosition],
    hidden: bool,
) -> anyhow::Result<Vec<ImageReport>> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let settings = ReferenceSettings {
        samples_per_pixel: args.samples_per_pixel(),
        seed: args.seed,
        max_bounces: args.max_bounces,
    };
    let provenance = Provenance {
        input: args.input.clone(),
        weave_file: args.input.clone(),
    };
    let weave_name = RenderArgs::weave_name(&args.input);
    let sky = args.sky.sky_params();
    let mut images = Vec::new();
    for sun in suns {
        for shot in args.shots() {
            let progress = render_common::row_progress(
                hidden,
                args.height,
                "{msg:>14} {bar:30} {pos}/{len} rows {elapsed} (eta {eta})",
                format!("reference {} {}", sun.params.time, shot.view.name()),
            );
            let rendered = pipeline::reference::render(
                scene,
                sun,
                sky.as_ref(),
                &shot,
                &settings,
                &provenance,
                &|| progress.inc(1),
            )?;
            progress.finish_and_clear();
            let t = Instant::now();
            let reference = &rendered.reference;
            let stem = render_common::image_stem(&weave_name, &rendered.metadata, "-reference");
            let image = render_common::write_image(
                &reference.image,
                &rendered.metadata,
                (&args.out, &stem),
                args.exposure,
                reference.wall_s,
                t,
            )?;
            if !hidden {
                print_image(&image, reference);
            }
            images.push(ImageReport {
                image,
                mean_rgb: reference.mean_rgb,
                mean_stderr: reference.mean_stderr,
                lost_paths: reference.lost_paths,
            });
        }
    }
    Ok(images)
}

/// The text line of one reference image, and a warning if walks were cut short.
fn print_image(
    image: &render_common::ImageReport,
    reference: &weavelight::render::reference::ReferenceImage,
) {
    let [r, g, b] = reference.mean_rgb;
    let [sr, sg, sb] = reference.mean_stderr;
    println!(
        "{}  sun {:.1}° up, azimuth {:.1}°  {:.2} s  mean \
         ({r:.4} ± {sr:.4}, {g:.4} ± {sg:.4}, {b:.4} ± {sb:.4}) W/(m² sr)",
        image.exr.display(),
        image.sun_elevation_deg,
        image.sun_azimuth_deg,
        reference.wall_s,
    );
    if reference.lost_paths > 0 {
        eprintln!(
            "warning: {} walks stopped by the safety limits (see render::reference)",
            reference.lost_paths
        );
    }
}
