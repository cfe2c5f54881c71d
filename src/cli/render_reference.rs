//! `weavelight render WEAVE --method reference`: the volumetric reference
//! ([`render_reference`]) under the same suns, views and EXR layout as the baked renderer,
//! plus a per-pixel standard-error layer (`stderr.R/G/B`) and the image mean's standard error
//! in the metadata and the `--json` report.

use super::GlobalArgs;
use super::render::{RenderArgs, auto_exposure_stops, weave_suns};
use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;
use std::path::PathBuf;
use std::time::Instant;
use weavelight::bake;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::rays::{RayBackend, select};
use weavelight::render::camera::{Camera, View};
use weavelight::render::image::{write_exr, write_png_preview};
use weavelight::render::reference::{ReferenceScene, ReferenceSettings, render_reference};
use weavelight::weave;

#[derive(Serialize)]
struct Report {
    input: PathBuf,
    weave: String,
    method: &'static str,
    backend: &'static str,
    width: usize,
    height: usize,
    samples_per_pixel: usize,
    max_bounces: u32,
    seed: u64,
    threads: usize,
    geometry_s: f64,
    backend_build_s: f64,
    images: Vec<ImageReport>,
    total_s: f64,
}

#[derive(Serialize)]
struct ImageReport {
    /// What the baked renderer reports of an image …
    #[serde(flatten)]
    image: super::render::ImageReport,
    /// … and the reference's mean RGB over the image, W/(m² sr),
    mean_rgb: [f64; 3],
    /// its standard error (null with one sample per pixel),
    mean_stderr: [f64; 3],
    /// and the walks stopped by its safety limits.
    lost_paths: u64,
}

fn seconds(since: Instant) -> f64 {
    since.elapsed().as_secs_f64()
}

/// Runs the reference for a WEAVE input (the caller has checked the input kind).
pub fn run(args: &RenderArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let start = Instant::now();
    anyhow::ensure!(
        !args.direct_only,
        "--direct-only is a baked-method shortcut; --method reference computes every term"
    );
    let hidden = global.quiet || args.json;
    if args.spp < 2 && !global.quiet {
        eprintln!(
            "warning: --spp {}: one path per pixel gives no standard error (null in --json); \
             the reference needs many, e.g. --spp 64",
            args.spp
        );
    }
    let suns = weave_suns(args)?;
    let fabric = weave::load(&args.input)?;
    let weave_name = args
        .input
        .file_stem()
        .map_or_else(|| "fabric".to_owned(), |s| s.to_string_lossy().into_owned());

    let t = Instant::now();
    let options = GeometryOptions::default();
    let geometry = FabricGeometry::build(&fabric, &options)
        .with_context(|| format!("building the geometry of {}", args.input.display()))?;
    let geometry_s = seconds(t);
    let t = Instant::now();
    let backend_name = args
        .backend
        .clone()
        .unwrap_or_else(|| bake::default_backend().to_owned());
    let backend: Box<dyn RayBackend> = select::backends(geometry.tubes(), &[&backend_name])?
        .pop()
        .expect("one backend asked for");
    let backend_build_s = seconds(t);

    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let (lo, hi) = geometry.bounds();
    let bounds = (lo.as_dvec3(), hi.as_dvec3());
    let settings = ReferenceSettings {
        samples_per_pixel: args.spp,
        seed: args.seed,
        max_bounces: args.max_bounces,
    };
    let mut images = Vec::new();
    for s in &suns {
        let time = s.params.time;
        let (elevation, azimuth) = (s.sun.apparent_elevation_deg, s.sun.azimuth_deg);
        for &view in &args.view {
            let view = View::from(view);
            let camera = Camera::framing(view, bounds, args.orthographic, args.width, args.height)?;
            let progress = if hidden {
                ProgressBar::hidden()
            } else {
                ProgressBar::new(args.height as u64).with_style(
                    ProgressStyle::with_template(
                        "{msg:>14} {bar:30} {pos}/{len} rows {elapsed} (eta {eta})",
                    )
                    .expect("valid template"),
                )
            };
            progress.set_message(format!("reference {time} {}", view.name()));
            let scene = ReferenceScene {
                fabric: &fabric,
                geometry: &geometry,
                backend: backend.as_ref(),
                camera: &camera,
                sun: &s.sun,
            };
            let mut rendered = render_reference(&scene, &settings, &|| progress.inc(1))
                .with_context(|| format!("reference render of {}", args.input.display()))?;
            progress.finish_and_clear();

            let t = Instant::now();
            let image = &mut rendered.image;
            let metadata = [
                ("weavelight/weave", fabric.name.clone()),
                ("weavelight/weave_file", args.input.display().to_string()),
                ("weavelight/input", args.input.display().to_string()),
                ("weavelight/date", s.params.date.to_string()),
                ("weavelight/time", time.to_string()),
                ("weavelight/utc_offset_h", s.params.utc_offset_h.to_string()),
                ("weavelight/latitude_deg", s.params.latitude_deg.to_string()),
                (
                    "weavelight/longitude_deg",
                    s.params.longitude_deg.to_string(),
                ),
                ("weavelight/sun_elevation_deg", elevation.to_string()),
                ("weavelight/sun_azimuth_deg", azimuth.to_string()),
                (
                    "weavelight/sun_irradiance_w_m2",
                    s.sun.irradiance_w_m2.to_string(),
                ),
                ("weavelight/view", view.name().to_owned()),
                (
                    "weavelight/light",
                    "L1 + L2 + L3 (volumetric reference)".to_owned(),
                ),
                ("weavelight/backend", backend.name().to_owned()),
                ("weavelight/samples_per_pixel", args.spp.to_string()),
                ("weavelight/seed", args.seed.to_string()),
                ("weavelight/geometry", format!("{options:?}")),
                (
                    "weavelight/units",
                    "W/(m² sr), linear sRGB (Rec. 709, D65)".to_owned(),
                ),
            ];
            for (key, value) in &metadata {
                image.set_metadata(key, value)?;
            }
            let stem = format!(
                "{weave_name}-{:02}{:02}-{}-reference",
                time.hour,
                time.minute,
                view.name()
            );
            let exr = args.out.join(format!("{stem}.exr"));
            let png = args.out.join(format!("{stem}.png"));
            write_exr(&exr, image)?;
            let exposure_stops = args.exposure.unwrap_or_else(|| auto_exposure_stops(image));
            write_png_preview(&png, image, exposure_stops)?;
            let write_s = seconds(t);
            let [r, g, b] = rendered.mean_rgb;
            let [sr, sg, sb] = rendered.mean_stderr;
            if !hidden {
                println!(
                    "{}  sun {elevation:.1}° up, azimuth {azimuth:.1}°  {:.2} s  mean \
                     ({r:.4} ± {sr:.4}, {g:.4} ± {sg:.4}, {b:.4} ± {sb:.4}) W/(m² sr)",
                    exr.display(),
                    rendered.wall_s,
                );
                if rendered.lost_paths > 0 {
                    eprintln!(
                        "warning: {} walks stopped by the safety limits (see render::reference)",
                        rendered.lost_paths
                    );
                }
            }
            images.push(ImageReport {
                image: super::render::ImageReport {
                    exr,
                    png,
                    date: s.params.date.to_string(),
                    time: time.to_string(),
                    view: view.name(),
                    sun_elevation_deg: elevation,
                    sun_azimuth_deg: azimuth,
                    exposure_stops,
                    render_s: rendered.wall_s,
                    write_s,
                },
                mean_rgb: rendered.mean_rgb,
                mean_stderr: rendered.mean_stderr,
                lost_paths: rendered.lost_paths,
            });
        }
    }
    if args.json {
        let report = Report {
            input: args.input.clone(),
            weave: fabric.name.clone(),
            method: "reference",
            backend: backend.name(),
            width: args.width,
            height: args.height,
            samples_per_pixel: args.spp,
            max_bounces: args.max_bounces,
            seed: args.seed,
            threads: rayon::current_num_threads(),
            geometry_s,
            backend_build_s,
            images,
            total_s: seconds(start),
        };
        println!(
            "{}",
            serde_json::to_string(&report).context("writing JSON")?
        );
    }
    Ok(())
}
