//! What a chart point measures: the image's error against the truth image, with the noise
//! the truth's own standard error puts under it removed; the bytes of the model; the
//! process's peak resident memory.
//!
//! # Errors (over the fabric's pixels)
//!
//! The fabric's pixels are the union of those where either image shows something: the
//! truth's `yarn_id.Y` is ≥ 0 or its colour is not black, or the image's colour is not black.
//! A silhouette drawn too wide or too narrow is error, counted on both sides; the black
//! background where both agree would only dilute it. With `I` the image, `R` the truth,
//! `σ²` the variance of the truth's pixel mean and `⟨·⟩` the mean over the fabric's pixels
//! (and, pooled, over the three channels as well):
//!
//! - **per-pixel relative RMSE** `e = √(⟨(I − R)²⟩ − ⟨σ²⟩) / ⟨R⟩`: the typical error of one
//!   pixel relative to the fabric's mean brightness, the truth's noise taken out (its
//!   expected contribution to `⟨(I − R)²⟩` is `⟨σ²⟩`; `e` is 0 where the difference is
//!   within it). Pooled over the channels ([`Accuracy::pixel_rmse`]) and per channel
//!   ([`Accuracy::pixel_rmse_rgb`]). The truth's noise on this scale is
//!   `e_floor = √⟨σ²⟩ / ⟨R⟩`; the error is *resolved* when the raw `⟨(I − R)²⟩` exceeds
//!   twice `⟨σ²⟩`, below which the truth cannot tell it from noise.
//! - **mean error per channel** `m_c = (Ī_c − R̄_c) / R̄_c` (signed: + is too bright), the
//!   colour a viewer sees from afar; its floor is the standard error of `R̄_c` (independent
//!   pixels), and it is resolved when `|m_c|` exceeds twice that.
//!
//! These are the definitions of every accuracy figure in the README ("Speed versus accuracy")
//! and `docs/bench/chart.md`; the `compare` command applies them to any two EXR files. The
//! physics the truth solves is in `docs/METHOD.md`.

use crate::geometry::YarnTube;
use crate::render::image::LinearImage;
use serde::Serialize;

/// The truth an image is compared with (the reference renderer's image at full transport,
/// [`super::truth`]): its pixels, the variance of each pixel's mean, and which pixels show
/// fabric in it.
pub struct Truth<'a> {
    image: &'a LinearImage,
    variance: &'a [[f32; 3]],
    fabric: Vec<bool>,
}

impl<'a> Truth<'a> {
    /// `variance` holds one RGB variance of the pixel mean per pixel of `image`.
    pub fn new(image: &'a LinearImage, variance: &'a [[f32; 3]]) -> Self {
        assert_eq!(
            variance.len(),
            image.rgb().len(),
            "one variance per truth pixel"
        );
        let lit = image.rgb().iter().map(|p| p.iter().any(|&c| c != 0.0));
        let fabric = match image.channel("yarn_id.Y") {
            Some(ids) => ids
                .iter()
                .zip(lit)
                .map(|(&id, lit)| id >= 0.0 || lit)
                .collect(),
            None => lit.collect(),
        };
        Self {
            image,
            variance,
            fabric,
        }
    }

    /// Pixels that show fabric in the truth (those of a compared image are added to them).
    pub fn fabric_pixels(&self) -> usize {
        self.fabric.iter().filter(|&&f| f).count()
    }

    /// The errors of `image` (same size as the truth) against it.
    pub fn compare(&self, image: &LinearImage) -> Accuracy {
        assert_eq!(
            (image.width(), image.height()),
            (self.image.width(), self.image.height()),
            "image and truth differ in size"
        );
        let mut sums = Sums::default();
        let pixels = image.rgb().iter().zip(self.image.rgb()).zip(self.variance);
        for (((i, r), v), &truth_fabric) in pixels.zip(&self.fabric) {
            if truth_fabric || i.iter().any(|&c| c != 0.0) {
                sums.add(i, r, v);
            }
        }
        sums.accuracy()
    }
}

/// Per-channel sums over the fabric's pixels.
#[derive(Default)]
struct Sums {
    n: usize,
    image: [f64; 3],
    truth: [f64; 3],
    diff2: [f64; 3],
    variance: [f64; 3],
}

impl Sums {
    fn add(&mut self, i: &[f32; 3], r: &[f32; 3], v: &[f32; 3]) {
        self.n += 1;
        for c in 0..3 {
            let (i, r, v) = (f64::from(i[c]), f64::from(r[c]), f64::from(v[c]));
            self.image[c] += i;
            self.truth[c] += r;
            self.diff2[c] += (i - r).powi(2);
            self.variance[c] += v;
        }
    }

    fn accuracy(&self) -> Accuracy {
        let n = self.n.max(1) as f64;
        let mean = |s: [f64; 3]| s.map(|x| x / n);
        let (image, truth, diff2, variance) = (
            mean(self.image),
            mean(self.truth),
            mean(self.diff2),
            mean(self.variance),
        );
        let pooled = |x: [f64; 3]| x.iter().sum::<f64>() / 3.0;
        // √(⟨d²⟩ − ⟨σ²⟩) / ⟨R⟩, and the raw and floor terms on the same scale.
        let rmse =
            |d2: f64, v: f64, r: f64| ((d2 - v).max(0.0).sqrt() / r, d2.sqrt() / r, v.sqrt() / r);
        let (pixel_rmse, pixel_rmse_raw, pixel_rmse_floor) =
            rmse(pooled(diff2), pooled(variance), pooled(truth));
        Accuracy {
            fabric_pixels: self.n,
            pixel_rmse,
            pixel_rmse_raw,
            pixel_rmse_floor,
            pixel_rmse_rgb: std::array::from_fn(|c| rmse(diff2[c], variance[c], truth[c]).0),
            mean_error_rgb: std::array::from_fn(|c| (image[c] - truth[c]) / truth[c]),
            // The truth mean's standard error: √(Σσ²)/n, relative to it.
            mean_error_floor_rgb: std::array::from_fn(|c| (self.variance[c].sqrt() / n) / truth[c]),
            mean_rgb: image,
        }
    }
}

/// An image's errors against the truth (module docs for the definitions).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Accuracy {
    /// Pixels where the image or the truth shows fabric; the errors are taken over these.
    pub fabric_pixels: usize,
    /// Per-pixel relative RMSE, the three channels pooled, the truth's noise removed.
    pub pixel_rmse: f64,
    /// The same before the truth's noise is removed, `√⟨(I − R)²⟩ / ⟨R⟩`.
    pub pixel_rmse_raw: f64,
    /// The truth's noise on the same scale, `√⟨σ²⟩ / ⟨R⟩`: the raw error of a perfect image.
    pub pixel_rmse_floor: f64,
    /// Per-pixel relative RMSE of each channel (R, G, B), the truth's noise removed.
    pub pixel_rmse_rgb: [f64; 3],
    /// `(Ī − R̄) / R̄` per channel, signed: + is too bright.
    pub mean_error_rgb: [f64; 3],
    /// Standard error of the truth's mean per channel, relative to it.
    pub mean_error_floor_rgb: [f64; 3],
    /// The image's mean colour over the fabric's pixels, linear RGB, W/(m² sr).
    pub mean_rgb: [f64; 3],
}

impl Accuracy {
    /// True when the per-pixel error stands out of the truth's noise.
    pub fn pixel_rmse_resolved(&self) -> bool {
        self.pixel_rmse_raw.powi(2) > 2.0 * self.pixel_rmse_floor.powi(2)
    }

    /// The largest of the channels' mean errors, in magnitude.
    pub fn mean_error_max(&self) -> f64 {
        self.mean_error_rgb.iter().fold(0.0, |m, e| m.max(e.abs()))
    }

    /// The largest of the channels' mean-error floors.
    pub fn mean_error_floor_max(&self) -> f64 {
        self.mean_error_floor_rgb
            .iter()
            .copied()
            .fold(0.0, f64::max)
    }

    /// True when some channel's mean error exceeds twice its standard error.
    pub fn mean_error_resolved(&self) -> bool {
        self.mean_error_rgb
            .iter()
            .zip(&self.mean_error_floor_rgb)
            .any(|(e, f)| e.abs() > 2.0 * f)
    }
}

/// Bytes of the primitive data a ray backend of `shape` is given for `tubes` (vertices and
/// indices of triangle tubes; axis points with radius of curves and segments), not counting
/// its acceleration structure, which no backend reports.
pub fn geometry_bytes(tubes: &[YarnTube], shape: crate::rays::select::TubeShape) -> usize {
    use crate::rays::select::TubeShape;
    tubes
        .iter()
        .map(|t| {
            let samples = t.axis.len();
            match shape {
                // f32 xyz per vertex, three u32 per triangle, two triangles per side and segment.
                TubeShape::Polygon(sides) => {
                    sides * samples * 12 + 2 * sides * samples.saturating_sub(1) * 12
                }
                // f32 xyz + radius per control point.
                _ => samples * 16,
            }
        })
        .sum()
}

/// The process's peak resident set size, which the kernel lets a process reset (writing 5 to
/// `/proc/self/clear_refs` sets `VmHWM` back to the current RSS). Linux only; elsewhere, or
/// where `/proc` is not writable, `None`.
pub struct PeakRss;

impl PeakRss {
    /// Starts a new peak from the current RSS; false if the kernel refused.
    pub fn reset() -> bool {
        std::fs::write("/proc/self/clear_refs", "5").is_ok()
    }

    /// `VmHWM` of `/proc/self/status`, bytes.
    pub fn read() -> Option<u64> {
        let status = std::fs::read_to_string("/proc/self/status").ok()?;
        let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
        let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
        Some(kb * 1024)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(rgb: Vec<[f32; 3]>, ids: Vec<f32>) -> LinearImage {
        let mut im = LinearImage::from_rgb(rgb.len(), 1, rgb).unwrap();
        im.add_channel("yarn_id.Y", ids).unwrap();
        im
    }

    #[test]
    fn errors_match_hand_values_over_the_union_of_both_images_fabric() {
        // Pixel 0 and 2 are fabric in the truth; pixel 1 is background in it but the image
        // draws fabric there (a silhouette too wide); pixel 3 is background in both.
        let truth_image = image(
            vec![[1.0, 2.0, 2.0], [0.0; 3], [3.0, 0.0, 4.0], [0.0; 3]],
            vec![0.0, -1.0, 1.0, -1.0],
        );
        let variance = vec![[0.01; 3], [9.0; 3], [0.01; 3], [5.0; 3]];
        let truth = Truth::new(&truth_image, &variance);
        assert_eq!(truth.fabric_pixels(), 2);
        let test = image(
            vec![[1.0, 2.0, 3.0], [0.5, 0.0, 0.0], [3.0, 0.0, 4.0], [0.0; 3]],
            vec![0.0; 4],
        );
        let a = truth.compare(&test);
        assert_eq!(a.fabric_pixels, 3);
        // Over pixels 0–2: Σd² per channel (0.25, 0, 1), Σσ² (9.02, 9.02, 9.02),
        // ΣR (4, 2, 6), ΣI (4.5, 2, 7); n = 3.
        let (d2, v, r) = ([0.25, 0.0, 1.0], 9.02, [4.0, 2.0, 6.0]);
        let pooled = |x: [f64; 3]| x.iter().sum::<f64>() / 9.0;
        let raw = pooled(d2).sqrt() / pooled(r);
        let floor = (v / 3.0f64).sqrt() / pooled(r);
        assert!((a.pixel_rmse_raw - raw).abs() < 1e-12);
        assert!((a.pixel_rmse_floor - floor).abs() < 1e-6);
        // The noise here dwarfs the difference: nothing is left once it is removed.
        assert_eq!(a.pixel_rmse, 0.0);
        assert!(!a.pixel_rmse_resolved());
        let expected_mean = [0.5 / 4.0, 0.0, 1.0 / 6.0];
        for c in 0..3 {
            assert!((a.mean_error_rgb[c] - expected_mean[c]).abs() < 1e-12);
            let se = (9.02f64.sqrt() / 3.0) / (r[c] / 3.0);
            assert!((a.mean_error_floor_rgb[c] - se).abs() < 1e-6);
        }
        assert!((a.mean_error_max() - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn the_truths_noise_is_removed_from_the_per_pixel_error() {
        // Two pixels, differences of 0.3 in every channel, truth variance 0.05 each.
        let truth_image = image(vec![[1.0; 3], [1.0; 3]], vec![0.0, 0.0]);
        let variance = vec![[0.05; 3]; 2];
        let truth = Truth::new(&truth_image, &variance);
        let a = truth.compare(&image(vec![[1.3; 3], [0.7; 3]], vec![0.0; 2]));
        let expected = (0.09f64 - 0.05).sqrt();
        assert!((a.pixel_rmse - expected).abs() < 1e-6, "{a:?}");
        for c in 0..3 {
            assert!((a.pixel_rmse_rgb[c] - expected).abs() < 1e-6);
            assert!(a.mean_error_rgb[c].abs() < 1e-6);
        }
        assert!(a.pixel_rmse_resolved() == (0.09 > 2.0 * 0.05));
    }

    #[test]
    fn the_truth_against_itself_has_no_error_and_is_unresolved() {
        let truth_image = image(vec![[1.0, 1.0, 1.0], [2.0, 1.0, 0.5]], vec![0.0, 0.0]);
        let variance = vec![[0.1; 3]; 2];
        let a = Truth::new(&truth_image, &variance).compare(&truth_image);
        assert_eq!((a.pixel_rmse, a.mean_error_max()), (0.0, 0.0));
        assert!(!a.pixel_rmse_resolved() && !a.mean_error_resolved());
    }

    #[test]
    fn mesh_primitives_grow_with_the_sides() {
        let tube = YarnTube::round(
            vec![glam::Vec3::ZERO, glam::Vec3::X, 2.0 * glam::Vec3::X],
            0.2,
        );
        use crate::rays::select::TubeShape;
        let six = geometry_bytes(std::slice::from_ref(&tube), TubeShape::Polygon(6));
        let twelve = geometry_bytes(std::slice::from_ref(&tube), TubeShape::Polygon(12));
        assert_eq!(six, 6 * 3 * 12 + 2 * 6 * 2 * 12);
        assert_eq!(twelve, 2 * six);
        assert_eq!(geometry_bytes(&[tube], TubeShape::SmoothCurve), 3 * 16);
    }

    #[test]
    fn peak_rss_is_read_where_proc_exists() {
        if std::path::Path::new("/proc/self/status").exists() {
            let peak = PeakRss::read().expect("VmHWM in /proc/self/status");
            assert!(peak > 0);
        }
    }
}
