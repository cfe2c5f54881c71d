//! Log–log charts of error against time (or photons), side by side panels, as SVG and PNG
//! from one drawing routine (plotters).
//!
//! Marks: a filled dot is a resolved point, a hollow one an error within the truth's
//! noise (not measurable); a larger ring marks the default, a square the knee of its curve.
//! The dashed grey line is the truth image's noise floor.
//!
//! Text needs a TrueType font (plotters' `ab_glyph` backend draws it without a system font
//! library): DejaVu Sans from the usual system places (Debian's `fonts-dejavu-core`), or the
//! file named by `WEAVELIGHT_FONT`.

use super::ChartError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// One point of a curve.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlotPoint {
    /// x value (drawn on a log scale, so > 0).
    pub x: f64,
    /// y value (drawn on a log scale, so > 0).
    pub y: f64,
    /// Above the noise floor (drawn filled).
    pub resolved: bool,
    /// The default setting (drawn ringed).
    pub is_default: bool,
    /// The knee of its curve (drawn boxed).
    pub is_knee: bool,
}

/// A named curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend name.
    pub name: String,
    /// The curve's points, in drawing order.
    pub points: Vec<PlotPoint>,
    /// Join the points by a line (a parameter sweep), or leave them apart (alternatives).
    pub connect: bool,
}

/// One log–log panel.
#[derive(Clone, Debug, PartialEq)]
pub struct Panel {
    /// Title above the panel.
    pub title: String,
    /// Label of the x axis.
    pub x_label: String,
    /// Label of the y axis.
    pub y_label: String,
    /// The curves drawn.
    pub series: Vec<Series>,
    /// Noise floor of the truth image, drawn as a dashed line.
    pub floor: Option<f64>,
}

/// Pixel size of one panel, and the width of the legend beside them.
const PANEL: (u32, u32) = (640, 520);
const LEGEND_WIDTH: u32 = 300;

/// Writes `panels` side by side to `stem.svg` and `stem.png`; returns both paths.
pub fn write_chart(stem: &Path, panels: &[Panel]) -> Result<(PathBuf, PathBuf), ChartError> {
    register_font()?;
    let size = (PANEL.0 * panels.len().max(1) as u32 + LEGEND_WIDTH, PANEL.1);
    let svg_path = stem.with_extension("svg");
    let png_path = stem.with_extension("png");

    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        draw(&root, panels).map_err(|e| ChartError::Plot(e.to_string()))?;
        root.present()
            .map_err(|e| ChartError::Plot(e.to_string()))?;
    }
    write(&svg_path, svg.as_bytes())?;

    let mut rgb = vec![0u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        draw(&root, panels).map_err(|e| ChartError::Plot(e.to_string()))?;
        root.present()
            .map_err(|e| ChartError::Plot(e.to_string()))?;
    }
    let image = image::RgbImage::from_raw(size.0, size.1, rgb)
        .ok_or_else(|| ChartError::Plot("bitmap size mismatch".into()))?;
    let mut png = std::io::Cursor::new(Vec::new());
    image
        .write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| ChartError::Plot(e.to_string()))?;
    write(&png_path, png.get_ref())?;
    Ok((png_path, svg_path))
}

fn write(path: &Path, bytes: &[u8]) -> Result<(), ChartError> {
    crate::io::write_bytes_atomically(path, bytes).map_err(|error| ChartError::Write {
        path: path.to_owned(),
        error,
    })
}

/// Fixed colours (Okabe–Ito and a few more), distinct enough for ten curves.
const COLOURS: [RGBColor; 10] = [
    RGBColor(0, 114, 178),
    RGBColor(213, 94, 0),
    RGBColor(0, 158, 115),
    RGBColor(204, 121, 167),
    RGBColor(230, 159, 0),
    RGBColor(86, 180, 233),
    RGBColor(120, 120, 120),
    RGBColor(0, 0, 0),
    RGBColor(150, 60, 200),
    RGBColor(180, 150, 0),
];

type DrawResult<E> = Result<(), DrawingAreaErrorKind<E>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    panels: &[Panel],
) -> DrawResult<DB::ErrorType> {
    root.fill(&WHITE)?;
    let (plots, legend) = root.split_horizontally(PANEL.0 * panels.len().max(1) as u32);
    let areas = plots.split_evenly((1, panels.len().max(1)));
    for (panel, area) in panels.iter().zip(&areas) {
        draw_panel(area, panel)?;
    }
    if let Some(first) = panels.first() {
        draw_legend(&legend, first)?;
    }
    Ok(())
}

/// The curves' names and colours (shared by all panels) and the key to the marks.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> DrawResult<DB::ErrorType> {
    let text = ("sans-serif", 14).into_font().color(&BLACK);
    let (x, mut y) = (8i32, 48i32);
    let step = 22;
    for (k, series) in panel.series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        area.draw(&PathElement::new(
            [(x, y), (x + 24, y)],
            colour.stroke_width(3),
        ))?;
        area.draw(&Circle::new((x + 12, y), 4, colour.filled()))?;
        area.draw(&Text::new(
            series.name.clone(),
            (x + 32, y - 8),
            text.clone(),
        ))?;
        y += step;
    }
    y += step / 2;
    let grey = RGBColor(150, 150, 150);
    if panel.floor.is_some() {
        area.draw(&PathElement::new(
            [(x, y), (x + 24, y)],
            grey.stroke_width(1),
        ))?;
        area.draw(&Text::new(
            "reference noise floor (dashed)",
            (x + 32, y - 8),
            text.clone(),
        ))?;
        y += step;
    }
    let keys: [(&str, u8); 4] = [
        ("measured above the noise", 0),
        ("within the reference's noise", 1),
        ("the default", 2),
        ("the knee of its curve", 3),
    ];
    for (label, mark) in keys {
        let at = (x + 12, y);
        match mark {
            0 => area.draw(&Circle::new(at, 4, BLACK.filled()))?,
            1 => area.draw(&Circle::new(at, 4, BLACK.stroke_width(2)))?,
            2 => area.draw(&Circle::new(at, 9, BLACK.stroke_width(2)))?,
            _ => area.draw(&Rectangle::new(
                [(at.0 - 7, at.1 - 7), (at.0 + 7, at.1 + 7)],
                BLACK.stroke_width(1),
            ))?,
        }
        area.draw(&Text::new(label, (x + 32, y - 8), text.clone()))?;
        y += step;
    }
    Ok(())
}

/// A log range around the finite positive values, padded by a fraction of a decade.
fn log_range(values: impl Iterator<Item = f64>) -> std::ops::Range<f64> {
    let (lo, hi) = values
        .filter(|v| v.is_finite() && *v > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
            (lo.min(v), hi.max(v))
        });
    if !lo.is_finite() {
        return 0.1..10.0;
    }
    // Whole decades around the values padded by a tenth of one, so that every axis has
    // labelled powers of ten.
    let pad = 10f64.powf(0.1);
    let decade = |v: f64, round: fn(f64) -> f64| 10f64.powf(round(v.log10()));
    decade(lo / pad, f64::floor)..decade(hi * pad, f64::ceil)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
) -> DrawResult<DB::ErrorType> {
    let points = || panel.series.iter().flat_map(|s| s.points.iter());
    let x_range = log_range(points().map(|p| p.x));
    let y_range = log_range(points().map(|p| p.y).chain(panel.floor));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(44)
        .y_label_area_size(64)
        .build_cartesian_2d(x_range.clone().log_scale(), y_range.log_scale())?;
    chart
        .configure_mesh()
        .x_desc(&panel.x_label)
        .y_desc(&panel.y_label)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .x_label_formatter(&|v| short(*v))
        .y_label_formatter(&|v| short(*v))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()?;
    if let Some(floor) = panel.floor.filter(|f| f.is_finite() && *f > 0.0) {
        let grey = RGBColor(150, 150, 150);
        chart.draw_series(DashedLineSeries::new(
            [(x_range.start, floor), (x_range.end, floor)],
            6,
            4,
            grey.stroke_width(1),
        ))?;
    }
    for (k, series) in panel.series.iter().enumerate() {
        let colour = COLOURS[k % COLOURS.len()];
        let drawn: Vec<PlotPoint> = series
            .points
            .iter()
            .copied()
            .filter(|p| p.x.is_finite() && p.x > 0.0 && p.y.is_finite() && p.y > 0.0)
            .collect();
        let mut line: Vec<(f64, f64)> = drawn.iter().map(|p| (p.x, p.y)).collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        if series.connect {
            chart.draw_series(LineSeries::new(line, colour.stroke_width(2)))?;
        }
        chart.draw_series(drawn.iter().map(|p| {
            Circle::new(
                (p.x, p.y),
                4,
                if p.resolved {
                    colour.filled()
                } else {
                    colour.stroke_width(2)
                },
            )
        }))?;
        chart.draw_series(
            drawn
                .iter()
                .filter(|p| p.is_default)
                .map(|p| Circle::new((p.x, p.y), 9, colour.stroke_width(2))),
        )?;
        chart.draw_series(drawn.iter().filter(|p| p.is_knee).map(|p| {
            EmptyElement::at((p.x, p.y)) + Rectangle::new([(-7, -7), (7, 7)], BLACK.stroke_width(1))
        }))?;
    }
    Ok(())
}

/// A tick label: plain for 0.01–9999, else as a power of ten.
fn short(v: f64) -> String {
    if (0.01..10_000.0).contains(&v.abs()) {
        let s = format!("{v:.3}");
        s.trim_end_matches('0').trim_end_matches('.').to_owned()
    } else {
        format!("{v:.0e}")
    }
}

/// Font files tried in order after `WEAVELIGHT_FONT`.
const FONT_PATHS: [&str; 4] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
];

/// Registers the chart font once per process.
fn register_font() -> Result<(), ChartError> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let candidates: Vec<PathBuf> = std::env::var_os("WEAVELIGHT_FONT")
                .map(PathBuf::from)
                .into_iter()
                .chain(FONT_PATHS.iter().map(PathBuf::from))
                .collect();
            let bytes = candidates
                .iter()
                .find_map(|p| std::fs::read(p).ok())
                .ok_or_else(|| {
                    format!(
                        "no TrueType font for the chart's text (tried WEAVELIGHT_FONT and {}): \
                         install fonts-dejavu-core",
                        FONT_PATHS.join(", ")
                    )
                })?;
            // plotters keeps fonts for the life of the process.
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
                .map_err(|_| "the chart font is not a readable TrueType file".to_owned())
        })
        .clone()
        .map_err(ChartError::Plot)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_short() {
        assert_eq!(short(0.5), "0.5");
        assert_eq!(short(100.0), "100");
        assert_eq!(short(0.001), "1e-3");
    }

    #[test]
    fn log_range_pads_and_ignores_non_positive_values() {
        let r = log_range([0.0, -1.0, 1.0, 100.0, f64::NAN].into_iter());
        assert_eq!(r, 0.1..1000.0);
        let narrow = log_range([2.0, 3.0].into_iter());
        assert_eq!(narrow, 1.0..10.0);
        assert_eq!(log_range(std::iter::empty()), 0.1..10.0);
    }
}
