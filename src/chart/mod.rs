//! `weavelight chart`: every approximation of the baked method as a point of error against
//! time, measured against the truth it approximates: the reference renderer's (volumetric path
//! tracing) image at high spp.
//!
//! A run ([`run`]) renders one scene ([`scene::ChartScene`]): the truth once (cached on disk,
//! [`truth`]), then each point of each sweep ([`sweep`]) as a baked render whose wall time,
//! memory and error against the truth ([`measure`]) it records; the reference renderer's own
//! convergence (low-spp renders against the truth) is one more curve, and F's error against
//! photons ([`bssrdf`]) its own chart. Results go to `chart.csv` and `bssrdf.csv` and to
//! log–log charts ([`plot`]) as PNG and SVG.
//!
//! Points with the same bake (the default appears in several sweeps) are measured once.

pub mod bssrdf;
pub mod measure;
pub mod plot;
pub mod scene;
pub mod sweep;
pub mod truth;

use crate::bake::cache::BssrdfCache;
use crate::bake::{BakeError, BakeParams};
use crate::light::sun::SunParams;
use crate::render::camera::View;
use measure::{Accuracy, PeakRss, Truth};
use plot::{Panel, PlotPoint, Series};
use scene::{ChartScene, ModelBytes};
use serde::Serialize;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use sweep::{Plan, PointSpec, Sweep};
use thiserror::Error;

/// Why a chart run failed.
#[derive(Debug, Error)]
pub enum ChartError {
    /// A file could not be read.
    #[error("{path}: {error}")]
    Read {
        /// The file.
        path: PathBuf,
        /// What reading it reported.
        error: std::io::Error,
    },
    /// A file could not be written.
    #[error("writing {path}: {error}")]
    Write {
        /// The file.
        path: PathBuf,
        /// What writing it reported.
        error: std::io::Error,
    },
    /// A chart setting is invalid.
    #[error("{name}: {reason}")]
    Setting {
        /// The setting's name.
        name: &'static str,
        /// Why it is refused.
        reason: String,
    },
    /// A bake failed.
    #[error(transparent)]
    Bake(#[from] BakeError),
    /// The weave file could not be read.
    #[error(transparent)]
    Weave(#[from] crate::weave::WeaveError),
    /// The geometry could not be built.
    #[error(transparent)]
    Geometry(#[from] crate::geometry::GeometryError),
    /// No ray backend could be set up.
    #[error(transparent)]
    Backend(#[from] crate::rays::select::SelectError),
    /// The camera could not be placed.
    #[error(transparent)]
    Camera(#[from] crate::render::camera::CameraError),
    /// An image could not be made or written.
    #[error(transparent)]
    Image(#[from] crate::render::image::ImageError),
    /// F could not be baked for the F sweep.
    #[error("F: {0}")]
    Bssrdf(#[from] crate::optics::grid::GridError),
    /// The reference (truth) render failed.
    #[error("reference: {0}")]
    Reference(#[from] crate::render::reference::ReferenceError),
    /// A chart could not be drawn.
    #[error("chart: {0}")]
    Plot(String),
    /// A CSV file could not be written.
    #[error("CSV: {0}")]
    Csv(String),
}

/// What to chart.
#[derive(Clone, Debug)]
pub struct ChartOptions {
    /// The weave file every point renders.
    pub weave: PathBuf,
    /// The sun position every point renders under.
    pub sun: SunParams,
    /// Where the camera looks from.
    pub view: View,
    /// The points to measure and the images' sizes and samples.
    pub plan: Plan,
    /// Seed of the baked images' sub-pixel pattern, L3, the truth image and F's sweep.
    pub seed: u64,
    /// Directory for the CSV files, the charts and the cached truth image.
    pub out: PathBuf,
}

/// One measured point.
#[derive(Clone, Debug, Serialize)]
pub struct PointResult {
    /// The parameter this point sweeps.
    pub sweep: Sweep,
    /// The curve it belongs to on the chart.
    pub series: String,
    /// What makes it this point, e.g. `4096 photons`.
    pub label: String,
    /// The swept parameter's value.
    pub value: f64,
    /// The bake (baked points only).
    pub params: Option<BakeParams>,
    /// Samples per pixel of the image.
    pub spp: usize,
    /// F was baked for this point rather than read from the cache.
    pub f_recomputed: bool,
    /// The point is the chart's default bake.
    pub is_default: bool,
    /// Bake + render (baked points) or render (reference points), s.
    pub wall_s: f64,
    /// Wall time of the bake, s (0 for reference points).
    pub bake_s: f64,
    /// Wall time of the render, s.
    pub render_s: f64,
    /// Bytes of the model the point rendered from.
    pub model_bytes: ModelBytes,
    /// Peak resident memory of the whole process while the point ran (the truth image and the
    /// chart's own data included), bytes.
    pub peak_rss_bytes: Option<u64>,
    /// The image's errors against the truth.
    pub accuracy: Accuracy,
    /// The knee of its curve (see [`knee`]).
    pub is_knee: bool,
    /// Time the reference renderer needs for the same relative RMSE (from its convergence
    /// curve), s.
    pub reference_s_same_error: Option<f64>,
}

/// The truth image of a run: the reference renderer's at high spp.
#[derive(Clone, Debug, Serialize)]
pub struct TruthSummary {
    /// Samples per pixel.
    pub spp: usize,
    /// Wall time of the render, s (of the original render, for a cached one).
    pub seconds: f64,
    /// Whether it was read from the cache or rendered.
    pub cache: truth::CacheState,
    /// The cache file it was read from or written to.
    pub cache_file: PathBuf,
    /// Air hops its paths take at most (enough that more change its mean by < 0.1 %).
    pub max_bounces: u32,
    /// Pixels that show fabric in it.
    pub fabric_pixels: usize,
    /// Its noise on the per-pixel relative RMSE's scale: the raw error of a perfect image.
    pub pixel_rmse_floor: f64,
    /// Standard error of its mean per channel, relative to it: the mean errors' floors.
    pub mean_error_floor_rgb: [f64; 3],
    /// Its mean colour over the fabric's pixels, linear RGB, W/(m² sr).
    pub mean_rgb: [f64; 3],
}

/// The reference renderer's convergence fitted as `pixel_rmse = a · t^b` (its own noise,
/// the truth's removed).
#[derive(Clone, Copy, Debug, Serialize)]
pub struct ConvergenceFit {
    /// Scale: the per-pixel relative RMSE at 1 s.
    pub a: f64,
    /// Exponent of time (about −0.5 for a Monte Carlo renderer).
    pub b: f64,
}

impl ConvergenceFit {
    /// Time for the reference renderer to reach per-pixel relative RMSE `e`, s.
    pub fn time_for(&self, e: f64) -> f64 {
        (e / self.a).powf(1.0 / self.b)
    }
}

/// Everything a run measured and wrote.
#[derive(Clone, Debug, Serialize)]
pub struct ChartReport {
    /// Directory the CSV files, charts and cached truth image were written to.
    pub out: PathBuf,
    /// Width of every image, pixels.
    pub width: usize,
    /// Height of every image, pixels.
    pub height: usize,
    /// Worker threads the run used.
    pub threads: usize,
    /// The truth image (the JSON key `reference` is what scripts read).
    pub reference: TruthSummary,
    /// Every point measured, in the plan's order.
    pub points: Vec<PointResult>,
    /// The reference renderer's convergence fit (`None` with fewer than two convergence points).
    pub reference_fit: Option<ConvergenceFit>,
    /// F's error sweep (`None` when the plan has none).
    pub bssrdf: Option<bssrdf::BssrdfReport>,
    /// Every file written.
    pub files: Vec<PathBuf>,
}

/// Runs the chart; `on_point` is called after each point (baked, reference or F) with its
/// label.
pub fn run(options: &ChartOptions, on_point: &dyn Fn(&str)) -> Result<ChartReport, ChartError> {
    let plan = &options.plan;
    std::fs::create_dir_all(&options.out).map_err(|error| ChartError::Write {
        path: options.out.clone(),
        error,
    })?;
    let scene = ChartScene::new(
        &options.weave,
        options.sun,
        plan.base.sky.map(|s| s.sky),
        options.view,
        (plan.width, plan.height),
        plan.baked_spp,
        options.seed,
    )?;

    let (truth_image, cache) =
        truth::cached_truth(&scene, plan.reference_spp, options.seed, &options.out)?;
    let truth = Truth::new(&truth_image.image, &truth_image.variance);
    let summary = TruthSummary::new(&truth_image, &truth, cache, options, &scene);
    on_point("reference");

    // The chart's own F files, beside its CSVs: every point's F, never evicted mid-chart.
    let f_cache = BssrdfCache::new(options.out.join("f-cache"), u64::MAX);
    warm_f_cache(&scene, plan, &f_cache)?;
    let mut points = baked_points(&scene, plan, &truth, &f_cache, on_point)?;
    points.extend(convergence_points(
        &scene,
        plan,
        options.seed,
        &truth,
        on_point,
    )?);
    mark_knees(&mut points);
    let fit = fit_convergence(&points);
    if let Some(fit) = fit {
        for p in points.iter_mut().filter(|p| p.sweep.is_baked()) {
            p.reference_s_same_error = Some(fit.time_for(p.accuracy.pixel_rmse));
        }
    }

    let bssrdf = if plan.bssrdf.photons.is_empty() {
        None
    } else {
        Some(bssrdf::sweep(
            &options.weave,
            &plan.bssrdf,
            options.seed,
            &|| on_point("F"),
        )?)
    };
    let files = write_outputs(&options.out, &points, &summary, bssrdf.as_ref())?;
    Ok(ChartReport {
        out: options.out.clone(),
        width: plan.width,
        height: plan.height,
        threads: rayon::current_num_threads(),
        reference: summary,
        points,
        reference_fit: fit,
        bssrdf,
        files,
    })
}

impl TruthSummary {
    /// The summary of `image`, the truth of `scene` (`truth` made from it), found in the
    /// cache as `cache` says.
    fn new(
        image: &truth::VolumetricImage,
        truth: &Truth<'_>,
        cache: truth::CacheState,
        options: &ChartOptions,
        scene: &ChartScene,
    ) -> Self {
        let perfect = truth.compare(&image.image);
        let plan = &options.plan;
        Self {
            spp: image.spp,
            seconds: image.seconds,
            cache,
            cache_file: truth::cache_path(scene, plan.reference_spp, options.seed, &options.out),
            max_bounces: truth::TRUTH_MAX_BOUNCES,
            fabric_pixels: truth.fabric_pixels(),
            pixel_rmse_floor: perfect.pixel_rmse_floor,
            mean_error_floor_rgb: perfect.mean_error_floor_rgb,
            mean_rgb: perfect.mean_rgb,
        }
    }
}

/// Bakes F for the points that read it from the cache before any is timed: one cheap bake
/// (coarse cells, no L3) per distinct F among them, into `f_cache`.
fn warm_f_cache(scene: &ChartScene, plan: &Plan, f_cache: &BssrdfCache) -> Result<(), ChartError> {
    let mut warmed: Vec<(u64, Option<[usize; 2]>)> = Vec::new();
    for p in plan.points.iter().filter(|p| !p.recompute_f) {
        let f = (p.params.photons_per_direction, p.params.incident_cells);
        if warmed.contains(&f) {
            continue;
        }
        warmed.push(f);
        let warm = BakeParams {
            uv_spacing_mm: 0.5,
            interreflection: crate::light::interreflection::InterreflectionParams {
                rays_per_cell: 0,
                ..p.params.interreflection
            },
            ..p.params.clone()
        };
        crate::bake::bake(
            &scene.weave,
            std::slice::from_ref(&scene.sun),
            &warm,
            Some(f_cache),
            &|_| {},
        )?;
    }
    Ok(())
}

/// Every baked point of `plan`, measured against `truth`, in the plan's order; points with
/// the same bake (the default appears in several sweeps) are rendered once.
fn baked_points(
    scene: &ChartScene,
    plan: &Plan,
    truth: &Truth<'_>,
    f_cache: &BssrdfCache,
    on_point: &dyn Fn(&str),
) -> Result<Vec<PointResult>, ChartError> {
    let mut points = Vec::new();
    let mut measured: HashMap<String, PointResult> = HashMap::new();
    for spec in &plan.points {
        let key = format!(
            "{}|{}|{}",
            serde_json::to_string(&spec.params).expect("params serialise"),
            spec.recompute_f,
            spec.spp
        );
        let result = match measured.get(&key) {
            Some(done) => done.clone(),
            None => {
                let result = measure_baked(scene, spec, truth, f_cache)?;
                measured.insert(key, result.clone());
                result
            }
        };
        points.push(PointResult {
            sweep: spec.sweep,
            series: spec.series.clone(),
            label: spec.label.clone(),
            value: spec.value,
            is_default: spec.is_default,
            ..result
        });
        on_point(&spec.label);
    }
    Ok(points)
}

/// Bakes and renders the point `spec` and measures it against `truth`.
fn measure_baked(
    scene: &ChartScene,
    spec: &PointSpec,
    truth: &Truth<'_>,
    f_cache: &BssrdfCache,
) -> Result<PointResult, ChartError> {
    let reset = PeakRss::reset();
    let cache = (!spec.recompute_f).then_some(f_cache);
    let run = scene::render_baked(scene, &spec.params, spec.spp, cache)?;
    // Without a reset the peak would be the whole run's, not the point's.
    let peak = reset.then(PeakRss::read).flatten();
    Ok(PointResult {
        sweep: spec.sweep,
        series: spec.series.clone(),
        label: spec.label.clone(),
        value: spec.value,
        params: Some(spec.params.clone()),
        spp: spec.spp,
        f_recomputed: !run.f_cached,
        is_default: spec.is_default,
        wall_s: run.bake_s + run.render_s,
        bake_s: run.bake_s,
        render_s: run.render_s,
        model_bytes: run.bytes,
        peak_rss_bytes: peak,
        accuracy: truth.compare(&run.image),
        is_knee: false,
        reference_s_same_error: None,
    })
}

/// The reference renderer's convergence: one point per `plan.convergence_spp`, each on its
/// own seed after `seed`, measured against `truth`.
fn convergence_points(
    scene: &ChartScene,
    plan: &Plan,
    seed: u64,
    truth: &Truth<'_>,
    on_point: &dyn Fn(&str),
) -> Result<Vec<PointResult>, ChartError> {
    let mut points = Vec::new();
    let reference_geometry = reference_geometry_bytes(scene)?;
    for (i, &spp) in plan.convergence_spp.iter().enumerate() {
        let reset = PeakRss::reset();
        let low = truth::render_volumetric(scene, spp, seed + 1 + i as u64)?;
        let peak = reset.then(PeakRss::read).flatten();
        points.push(PointResult {
            sweep: Sweep::Reference,
            series: "reference (volumetric path tracing)".into(),
            label: format!("reference {spp} spp"),
            value: spp as f64,
            params: None,
            spp,
            f_recomputed: false,
            is_default: false,
            wall_s: low.seconds,
            bake_s: 0.0,
            render_s: low.seconds,
            model_bytes: ModelBytes {
                geometry: reference_geometry,
                ..ModelBytes::default()
            },
            peak_rss_bytes: peak,
            accuracy: truth.compare(&low.image),
            is_knee: false,
            reference_s_same_error: None,
        });
        on_point(&format!("reference {spp} spp"));
    }
    Ok(points)
}

/// Writes `chart.csv` and the image chart, and `bssrdf.csv` and F's chart when F was swept,
/// under `out`; returns the files written.
fn write_outputs(
    out: &Path,
    points: &[PointResult],
    summary: &TruthSummary,
    bssrdf: Option<&bssrdf::BssrdfReport>,
) -> Result<Vec<PathBuf>, ChartError> {
    let mut files = Vec::new();
    let csv_path = out.join("chart.csv");
    write_points_csv(&csv_path, points)?;
    files.push(csv_path);
    let (png, svg) = plot::write_chart(&out.join("chart"), &image_panels(points, summary))?;
    files.extend([png, svg]);
    if let Some(report) = bssrdf {
        let path = out.join("bssrdf.csv");
        write_bssrdf_csv(&path, report)?;
        files.push(path);
        let (png, svg) = plot::write_chart(&out.join("bssrdf"), &bssrdf_panels(report))?;
        files.extend([png, svg]);
    }
    Ok(files)
}

/// Bytes of the round tubes the reference traces (its whole model: it has no tables).
fn reference_geometry_bytes(scene: &ChartScene) -> Result<usize, ChartError> {
    let fabric = crate::weave::load(&scene.weave)?;
    let geometry = crate::geometry::FabricGeometry::build(
        &fabric,
        &crate::geometry::GeometryOptions::default(),
    )?;
    Ok(measure::geometry_bytes(
        geometry.tubes(),
        crate::rays::select::TubeShape::SmoothCurve,
    ))
}

/// Index of the knee of a decreasing curve `(x, y)` sorted by `x`, on log–log axes: the point
/// farthest below the chord from the first point to the last (after scaling both axes to
/// [0, 1]) — where the curve stops falling steeply and starts to flatten. `None` with fewer
/// than three points or no point below the chord.
pub fn knee(points: &[(f64, f64)]) -> Option<usize> {
    if points.len() < 3 {
        return None;
    }
    let logs: Vec<(f64, f64)> = points.iter().map(|&(x, y)| (x.ln(), y.ln())).collect();
    if logs.iter().any(|(x, y)| !x.is_finite() || !y.is_finite()) {
        return None;
    }
    let (x0, y0) = logs[0];
    let (x1, y1) = logs[logs.len() - 1];
    let (sx, sy) = ((x1 - x0).abs().max(1e-12), (y1 - y0).abs().max(1e-12));
    logs.iter()
        .enumerate()
        .map(|(i, &(x, y))| {
            let (u, v) = ((x - x0) / sx, (y - y0) / sy);
            // The chord runs from (0, 0) to (±1, ±1); distance below it in scaled units.
            let chord_v = u * (y1 - y0) / sy / ((x1 - x0) / sx);
            (i, chord_v - v)
        })
        .filter(|&(_, below)| below > 1e-9)
        .max_by(|a, b| a.1.total_cmp(&b.1))
        .map(|(i, _)| i)
}

/// Marks the knee of every connected curve (ordered sweeps) by wall time and relative RMSE.
fn mark_knees(points: &mut [PointResult]) {
    let mut series: Vec<String> = points.iter().map(|p| p.series.clone()).collect();
    series.sort();
    series.dedup();
    for name in series {
        let mut idx: Vec<usize> = (0..points.len())
            .filter(|&i| points[i].series == name && is_ordered(points[i].sweep))
            .collect();
        idx.sort_by(|&a, &b| points[a].wall_s.total_cmp(&points[b].wall_s));
        idx.dedup_by(|a, b| points[*a].label == points[*b].label);
        let curve: Vec<(f64, f64)> = idx
            .iter()
            .map(|&i| (points[i].wall_s, points[i].accuracy.pixel_rmse_raw))
            .collect();
        if let Some(k) = knee(&curve) {
            let label = points[idx[k]].label.clone();
            for p in points
                .iter_mut()
                .filter(|p| p.series == name && p.label == label)
            {
                p.is_knee = true;
            }
        }
    }
}

/// Sweeps whose points lie along one parameter (a curve), not a set of alternatives.
fn is_ordered(sweep: Sweep) -> bool {
    !matches!(sweep, Sweep::Backend)
}

/// Least-squares fit of `ln e = ln a + b ln t` over the reference-convergence points.
fn fit_convergence(points: &[PointResult]) -> Option<ConvergenceFit> {
    let xy: Vec<(f64, f64)> = points
        .iter()
        .filter(|p| p.sweep == Sweep::Reference)
        .map(|p| (p.wall_s.ln(), p.accuracy.pixel_rmse.ln()))
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if xy.len() < 2 {
        return None;
    }
    let n = xy.len() as f64;
    let (mx, my) = (
        xy.iter().map(|p| p.0).sum::<f64>() / n,
        xy.iter().map(|p| p.1).sum::<f64>() / n,
    );
    let sxx: f64 = xy.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let b = sxy / sxx;
    // Only a falling error can be extrapolated to a time.
    (b < 0.0).then(|| ConvergenceFit {
        a: (my - b * mx).exp(),
        b,
    })
}

/// One curve per series, in the order of first appearance.
fn series_of(points: &[PointResult], y: impl Fn(&PointResult) -> (f64, bool)) -> Vec<Series> {
    let mut out: Vec<Series> = Vec::new();
    for p in points {
        let (value, resolved) = y(p);
        let point = PlotPoint {
            x: p.wall_s,
            y: value,
            resolved,
            is_default: p.is_default,
            is_knee: p.is_knee,
        };
        match out.iter_mut().find(|s| s.name == p.series) {
            Some(s) if !s.points.contains(&point) => s.points.push(point),
            Some(_) => {}
            None => out.push(Series {
                name: p.series.clone(),
                points: vec![point],
                connect: is_ordered(p.sweep) && p.series != "round (embree-curve)",
            }),
        }
    }
    out
}

fn image_panels(points: &[PointResult], truth: &TruthSummary) -> Vec<Panel> {
    vec![
        Panel {
            title: "per-pixel error against full transport".into(),
            x_label: "wall time, s (bake + render)".into(),
            y_label: "per-pixel relative RMSE (raw; dashed: truth's noise)".into(),
            series: series_of(points, |p| {
                (p.accuracy.pixel_rmse_raw, p.accuracy.pixel_rmse_resolved())
            }),
            floor: Some(truth.pixel_rmse_floor),
        },
        Panel {
            title: "error of the fabric's mean, worst channel".into(),
            x_label: "wall time, s (bake + render)".into(),
            y_label: "max over R, G, B of |mean − truth mean| / truth mean".into(),
            series: series_of(points, |p| {
                (
                    p.accuracy.mean_error_max(),
                    p.accuracy.mean_error_resolved(),
                )
            }),
            floor: Some(
                truth
                    .mean_error_floor_rgb
                    .iter()
                    .copied()
                    .fold(0.0, f64::max),
            ),
        },
    ]
}

fn bssrdf_panels(report: &bssrdf::BssrdfReport) -> Vec<Panel> {
    let curve: Vec<(f64, f64)> = report.points.iter().map(|p| (p.bake_s, p.rel_l2)).collect();
    let knee_at = knee(&curve);
    let series = |x: &dyn Fn(&bssrdf::BssrdfPoint) -> f64| {
        let points = |y: &dyn Fn(&bssrdf::BssrdfPoint) -> f64, floor: bool| {
            report
                .points
                .iter()
                .enumerate()
                .map(|(i, p)| PlotPoint {
                    x: x(p),
                    y: y(p),
                    resolved: !floor || p.rel_l2 * p.rel_l2 > 2.0 * p.rel_l2_floor * p.rel_l2_floor,
                    is_default: p.is_bake_default || p.is_bssrdf_default,
                    is_knee: knee_at == Some(i),
                })
                .collect()
        };
        vec![
            Series {
                name: "relative L2 (energy-weighted)".into(),
                points: points(&|p| p.rel_l2, true),
                connect: true,
            },
            Series {
                name: "relative L1 (energy in wrong bins)".into(),
                points: points(&|p| p.rel_l1, false),
                connect: true,
            },
        ]
    };
    let floor = report
        .points
        .iter()
        .map(|p| p.rel_l2_floor)
        .reduce(f64::max);
    let title = format!(
        "F of {} against {} photons per direction",
        report.material, report.reference_photons
    );
    vec![
        Panel {
            title: title.clone(),
            x_label: "photons per incident direction".into(),
            y_label: "relative error of F".into(),
            series: series(&|p| p.photons as f64),
            floor,
        },
        Panel {
            title,
            x_label: "wall time of the whole F, s".into(),
            y_label: "relative error of F".into(),
            series: series(&|p| p.bake_s),
            floor,
        },
    ]
}

/// One row of `chart.csv`.
#[derive(Serialize)]
struct CsvRow<'a> {
    sweep: Sweep,
    series: &'a str,
    label: &'a str,
    value: f64,
    backend: &'a str,
    photons_per_direction: Option<u64>,
    incident_cells: Option<String>,
    uv_spacing_mm: Option<f64>,
    l3_rays_per_cell: Option<u32>,
    spp: usize,
    f_recomputed: bool,
    is_default: bool,
    is_knee: bool,
    wall_s: f64,
    bake_s: f64,
    render_s: f64,
    model_bytes_f: usize,
    model_bytes_bake_tables: usize,
    model_bytes_geometry_primitives: usize,
    model_bytes_total: usize,
    process_peak_rss_bytes: Option<u64>,
    fabric_pixels: usize,
    pixel_rmse: f64,
    pixel_rmse_raw: f64,
    pixel_rmse_floor: f64,
    pixel_rmse_resolved: bool,
    pixel_rmse_r: f64,
    pixel_rmse_g: f64,
    pixel_rmse_b: f64,
    mean_error_r: f64,
    mean_error_g: f64,
    mean_error_b: f64,
    mean_error_floor_max: f64,
    mean_error_resolved: bool,
    mean_r: f64,
    mean_g: f64,
    mean_b: f64,
    reference_s_same_error: Option<f64>,
}

fn csv_error(e: impl std::fmt::Display) -> ChartError {
    ChartError::Csv(e.to_string())
}

fn write_points_csv(path: &Path, points: &[PointResult]) -> Result<(), ChartError> {
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in points {
        let a = &p.accuracy;
        let params = p.params.as_ref();
        w.serialize(CsvRow {
            sweep: p.sweep,
            series: &p.series,
            label: &p.label,
            value: p.value,
            backend: params.map_or("reference", |b| b.backend.as_str()),
            photons_per_direction: params.map(|b| b.photons_per_direction),
            incident_cells: params.map(|b| {
                b.incident_cells
                    .map_or_else(|| "default".into(), |[t, f]| format!("{t}x{f}"))
            }),
            uv_spacing_mm: params.map(|b| b.uv_spacing_mm),
            l3_rays_per_cell: params.map(|b| b.interreflection.rays_per_cell),
            spp: p.spp,
            f_recomputed: p.f_recomputed,
            is_default: p.is_default,
            is_knee: p.is_knee,
            wall_s: p.wall_s,
            bake_s: p.bake_s,
            render_s: p.render_s,
            model_bytes_f: p.model_bytes.f,
            model_bytes_bake_tables: p.model_bytes.bake,
            model_bytes_geometry_primitives: p.model_bytes.geometry,
            model_bytes_total: p.model_bytes.total(),
            process_peak_rss_bytes: p.peak_rss_bytes,
            fabric_pixels: a.fabric_pixels,
            pixel_rmse: a.pixel_rmse,
            pixel_rmse_raw: a.pixel_rmse_raw,
            pixel_rmse_floor: a.pixel_rmse_floor,
            pixel_rmse_resolved: a.pixel_rmse_resolved(),
            pixel_rmse_r: a.pixel_rmse_rgb[0],
            pixel_rmse_g: a.pixel_rmse_rgb[1],
            pixel_rmse_b: a.pixel_rmse_rgb[2],
            mean_error_r: a.mean_error_rgb[0],
            mean_error_g: a.mean_error_rgb[1],
            mean_error_b: a.mean_error_rgb[2],
            mean_error_floor_max: a.mean_error_floor_max(),
            mean_error_resolved: a.mean_error_resolved(),
            mean_r: a.mean_rgb[0],
            mean_g: a.mean_rgb[1],
            mean_b: a.mean_rgb[2],
            reference_s_same_error: p.reference_s_same_error,
        })
        .map_err(csv_error)?;
    }
    let bytes = w.into_inner().map_err(csv_error)?;
    crate::io::write_bytes_atomically(path, &bytes).map_err(|error| ChartError::Write {
        path: path.to_owned(),
        error,
    })
}

fn write_bssrdf_csv(path: &Path, report: &bssrdf::BssrdfReport) -> Result<(), ChartError> {
    #[derive(Serialize)]
    struct Row<'a> {
        material: &'a str,
        photons_per_direction: u64,
        reference_photons_per_direction: u64,
        cells_compared: usize,
        bake_s_whole_f: f64,
        rel_l2: f64,
        rel_l2_noise_floor: f64,
        rel_l1: f64,
        is_bake_default: bool,
        is_bssrdf_default: bool,
    }
    let mut w = csv::Writer::from_writer(Vec::new());
    for p in &report.points {
        w.serialize(Row {
            material: &report.material,
            photons_per_direction: p.photons,
            reference_photons_per_direction: report.reference_photons,
            cells_compared: report.cells.len(),
            bake_s_whole_f: p.bake_s,
            rel_l2: p.rel_l2,
            rel_l2_noise_floor: p.rel_l2_floor,
            rel_l1: p.rel_l1,
            is_bake_default: p.is_bake_default,
            is_bssrdf_default: p.is_bssrdf_default,
        })
        .map_err(csv_error)?;
    }
    let bytes = w.into_inner().map_err(csv_error)?;
    crate::io::write_bytes_atomically(path, &bytes).map_err(|error| ChartError::Write {
        path: path.to_owned(),
        error,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_knee_is_where_a_steep_fall_turns_flat() {
        // Falls a decade per decade, then flat: the knee is the corner.
        let curve = [(1.0, 1.0), (10.0, 0.1), (100.0, 0.09), (1000.0, 0.085)];
        assert_eq!(knee(&curve), Some(1));
        // A straight power law has no knee.
        let straight = [(1.0, 1.0), (10.0, 0.1), (100.0, 0.01)];
        assert_eq!(knee(&straight), None);
        assert_eq!(knee(&curve[..2]), None);
    }

    #[test]
    fn the_convergence_fit_recovers_a_power_law() {
        let point = |t: f64| PointResult {
            sweep: Sweep::Reference,
            series: "reference".into(),
            label: format!("{t}"),
            value: t,
            params: None,
            spp: 1,
            f_recomputed: false,
            is_default: false,
            wall_s: t,
            bake_s: 0.0,
            render_s: t,
            model_bytes: ModelBytes::default(),
            peak_rss_bytes: None,
            accuracy: Accuracy {
                fabric_pixels: 1,
                pixel_rmse: 0.3 * t.powf(-0.5),
                pixel_rmse_raw: 0.3 * t.powf(-0.5),
                pixel_rmse_floor: 0.0,
                pixel_rmse_rgb: [0.0; 3],
                mean_error_rgb: [0.0; 3],
                mean_error_floor_rgb: [0.0; 3],
                mean_rgb: [0.0; 3],
            },
            is_knee: false,
            reference_s_same_error: None,
        };
        let fit = fit_convergence(&[point(1.0), point(4.0), point(16.0)]).unwrap();
        assert!((fit.b + 0.5).abs() < 1e-12 && (fit.a - 0.3).abs() < 1e-12);
        assert!((fit.time_for(0.03) - 100.0).abs() < 1e-9);
    }
}
