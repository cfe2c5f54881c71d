//! `weavelight compare IMAGE TRUTH`: an image's error against a truth image, by the metric of
//! every accuracy figure weavelight reports (`chart::measure`): per-pixel relative RMSE, pooled
//! and per channel, and the mean error per channel, over the pixels where either image shows
//! fabric, with the truth's noise (its `stderr` layer) removed.

use super::GlobalArgs;
use anyhow::Context;
use clap::Args;
use serde::Serialize;
use std::path::{Path, PathBuf};
use weavelight::chart::measure::{Accuracy, Truth};
use weavelight::chart::truth::stderr_variance;
use weavelight::render::image::read_exr;

#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The image to measure (EXR, linear RGB).
    pub image: PathBuf,
    /// The truth (EXR): a reference render, whose `stderr.R/G/B` layer gives its noise.
    pub truth: PathBuf,
    /// Take a truth without a `stderr` layer as noiseless (otherwise refused: its noise would
    /// be counted as the image's error).
    #[arg(long)]
    pub noiseless_truth: bool,
    /// Print one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct CompareReport<'a> {
    image: &'a Path,
    truth: &'a Path,
    width: usize,
    height: usize,
    /// Whether the truth's noise came from its `stderr` layer (false: taken as noiseless).
    truth_noise_from_stderr: bool,
    #[serde(flatten)]
    accuracy: Accuracy,
    pixel_rmse_resolved: bool,
    mean_error_resolved: bool,
}

pub fn run(args: CompareArgs, global: &GlobalArgs) -> anyhow::Result<()> {
    let image = read_exr(&args.image)?;
    let truth_image = read_exr(&args.truth)?;
    anyhow::ensure!(
        (image.width(), image.height()) == (truth_image.width(), truth_image.height()),
        "{} is {} × {}, {} is {} × {}: images of one size are compared",
        args.image.display(),
        image.width(),
        image.height(),
        args.truth.display(),
        truth_image.width(),
        truth_image.height()
    );
    let stderr = stderr_variance(&truth_image);
    let truth_noise_from_stderr = stderr.is_some();
    let variance = match stderr {
        Some(v) => v,
        None if args.noiseless_truth => vec![[0.0; 3]; truth_image.rgb().len()],
        None => anyhow::bail!(
            "{} has no stderr.R/G/B layer, so its noise cannot be removed from the error \
             (a `render --method reference` image has one; --noiseless-truth takes it as exact)",
            args.truth.display()
        ),
    };
    let truth = Truth::new(&truth_image, &variance);
    let accuracy = truth.compare(&image);
    anyhow::ensure!(
        accuracy.fabric_pixels > 0,
        "neither image shows anything: there is no fabric to compare"
    );
    let report = CompareReport {
        image: &args.image,
        truth: &args.truth,
        width: image.width(),
        height: image.height(),
        truth_noise_from_stderr,
        accuracy,
        pixel_rmse_resolved: accuracy.pixel_rmse_resolved(),
        mean_error_resolved: accuracy.mean_error_resolved(),
    };
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).context("writing JSON")?
        );
    } else if !global.quiet {
        print_text(&report);
    }
    Ok(())
}

fn print_text(r: &CompareReport<'_>) {
    let a = &r.accuracy;
    let mark = |resolved: bool| {
        if resolved {
            ""
        } else {
            " (within the truth's noise)"
        }
    };
    let percent = |v: [f64; 3]| v.map(|e| format!("{:+.2} %", 100.0 * e)).join(", ");
    println!(
        "{} against {} ({} × {}, {} fabric pixels)",
        r.image.display(),
        r.truth.display(),
        r.width,
        r.height,
        a.fabric_pixels
    );
    println!(
        "per-pixel relative RMSE: {:.4}{} (raw {:.4}, truth's noise {:.4}); R {:.4}, G {:.4}, B {:.4}",
        a.pixel_rmse,
        mark(r.pixel_rmse_resolved),
        a.pixel_rmse_raw,
        a.pixel_rmse_floor,
        a.pixel_rmse_rgb[0],
        a.pixel_rmse_rgb[1],
        a.pixel_rmse_rgb[2]
    );
    println!(
        "mean error R, G, B: {}{} (truth's standard error {})",
        percent(a.mean_error_rgb),
        mark(r.mean_error_resolved),
        a.mean_error_floor_rgb
            .map(|e| format!("{:.2} %", 100.0 * e))
            .join(", ")
    );
}
