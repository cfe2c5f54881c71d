//! What a chart point measures: the image's error against the truth image, with the noise
//! floor the truth's own standard error puts under it; the bytes of the model; the
//! process's peak resident memory.
//!
//! # Errors (over the fabric's pixels)
//!
//! The fabric's pixels are those whose truth `yarn_id.Y` is ≥ 0 (the pixel's first sample
//! sees a yarn); the black background would only dilute the errors. With `I` the image, `R`
//! the truth and `σ²` the variance of the truth's pixel mean, summed over the fabric's
//! pixels and the three channels:
//!
//! - relative RMSE `e = √(Σ (I − R)² / Σ R²)`. The truth's noise adds `Σ σ²` to the
//!   numerator in expectation, so `e_floor = √(Σ σ² / Σ R²)` is the error of a perfect image,
//!   and `√(e² − e_floor²)` (`excess`) the image's own error. An error is *resolved* when its
//!   excess exceeds the floor (`e² > 2 e_floor²`); below that the truth cannot tell it
//!   from noise.
//! - mean-colour error `m = |Ī − R̄| / |R̄|` (RGB vectors of the means over the fabric's
//!   pixels): the colour a viewer sees from afar. Its floor is the standard error of `R̄`
//!   (independent pixels), `|σ_R̄| / |R̄|`; resolved when `m > 2 m_floor`.

use crate::geometry::YarnTube;
use crate::render::image::LinearImage;
use serde::Serialize;

/// The truth an image is compared with (the reference renderer's image, [`super::truth`]): its pixels, the variance of each pixel's mean,
/// and which pixels are fabric.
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
        let fabric = match image.channel("yarn_id.Y") {
            Some(ids) => ids.iter().map(|&id| id >= 0.0).collect(),
            // Without ids, the background is what is exactly black.
            None => image
                .rgb()
                .iter()
                .map(|p| p.iter().any(|&c| c != 0.0))
                .collect(),
        };
        Self {
            image,
            variance,
            fabric,
        }
    }

    /// Pixels counted as fabric.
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
        let (mut diff2, mut ref2, mut var) = (0.0f64, 0.0f64, 0.0f64);
        let (mut sum_i, mut sum_r, mut sum_var) = ([0.0f64; 3], [0.0f64; 3], [0.0f64; 3]);
        let mut n = 0usize;
        let pixels = image.rgb().iter().zip(self.image.rgb()).zip(self.variance);
        for ((i, r), v) in pixels
            .zip(&self.fabric)
            .filter_map(|(p, &f)| f.then_some(p))
        {
            n += 1;
            for c in 0..3 {
                let (i, r, v) = (f64::from(i[c]), f64::from(r[c]), f64::from(v[c]));
                diff2 += (i - r).powi(2);
                ref2 += r * r;
                var += v;
                sum_i[c] += i;
                sum_r[c] += r;
                sum_var[c] += v;
            }
        }
        let nf = n.max(1) as f64;
        let mean_i = sum_i.map(|s| s / nf);
        let mean_r = sum_r.map(|s| s / nf);
        let se_mean = sum_var.map(|s| s.sqrt() / nf);
        let norm = |v: [f64; 3]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mean_ref = norm(mean_r);
        Accuracy {
            fabric_pixels: n,
            rel_rmse: (diff2 / ref2).sqrt(),
            rel_rmse_floor: (var / ref2).sqrt(),
            mean_colour_error: norm(std::array::from_fn(|c| mean_i[c] - mean_r[c])) / mean_ref,
            mean_colour_floor: norm(se_mean) / mean_ref,
            mean_rgb: mean_i,
        }
    }
}

/// An image's errors against the truth (module docs for the definitions).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Accuracy {
    /// Pixels whose truth sees a yarn; the errors are taken over these.
    pub fabric_pixels: usize,
    /// Relative RMSE against the truth (module docs).
    pub rel_rmse: f64,
    /// The relative RMSE a perfect image would show: the truth's own noise.
    pub rel_rmse_floor: f64,
    /// Mean-colour error `|Ī − R̄| / |R̄|` against the truth.
    pub mean_colour_error: f64,
    /// Standard error of the truth's mean colour, relative to it.
    pub mean_colour_floor: f64,
    /// The image's mean colour over the fabric's pixels, linear RGB, W/(m² sr).
    pub mean_rgb: [f64; 3],
}

impl Accuracy {
    /// The image's own relative RMSE, the truth's noise taken out (0 when within it).
    pub fn rel_rmse_excess(&self) -> f64 {
        (self.rel_rmse.powi(2) - self.rel_rmse_floor.powi(2))
            .max(0.0)
            .sqrt()
    }

    /// True when the RMSE stands out of the truth's noise (its excess exceeds the floor).
    pub fn rel_rmse_resolved(&self) -> bool {
        self.rel_rmse.powi(2) > 2.0 * self.rel_rmse_floor.powi(2)
    }

    /// True when the mean-colour error exceeds twice its standard error.
    pub fn mean_colour_resolved(&self) -> bool {
        self.mean_colour_error > 2.0 * self.mean_colour_floor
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
    fn errors_count_fabric_pixels_only_and_match_hand_values() {
        let truth_image = image(
            vec![[1.0, 2.0, 2.0], [0.0; 3], [3.0, 0.0, 4.0]],
            vec![0.0, -1.0, 1.0],
        );
        let variance = vec![[0.01; 3], [9.0; 3], [0.01; 3]];
        let truth = Truth::new(&truth_image, &variance);
        assert_eq!(truth.fabric_pixels(), 2);
        // The background pixel differs hugely and must not count.
        let test = image(
            vec![[1.0, 2.0, 3.0], [50.0; 3], [3.0, 0.0, 4.0]],
            vec![0.0; 3],
        );
        let a = truth.compare(&test);
        // Σ R² = 9 + 25 = 34, Σ (I − R)² = 1, Σ σ² = 0.06.
        assert!((a.rel_rmse - (1.0f64 / 34.0).sqrt()).abs() < 1e-12);
        assert!((a.rel_rmse_floor - (0.06f64 / 34.0).sqrt()).abs() < 1e-9);
        // Means: I (2, 1, 3.5), R (2, 1, 3): |Δ| = 0.5, |R̄| = √14.
        assert!((a.mean_colour_error - 0.5 / 14f64.sqrt()).abs() < 1e-12);
        // σ of the mean per channel: √0.02 / 2.
        let se = (3.0 * 0.02f64).sqrt() / 2.0;
        assert!((a.mean_colour_floor - se / 14f64.sqrt()).abs() < 1e-9);
        assert!(a.rel_rmse_resolved() && a.mean_colour_resolved());
    }

    #[test]
    fn the_truth_against_itself_has_no_error_and_is_unresolved() {
        let truth_image = image(vec![[1.0, 1.0, 1.0], [2.0, 1.0, 0.5]], vec![0.0, 0.0]);
        let variance = vec![[0.1; 3]; 2];
        let a = Truth::new(&truth_image, &variance).compare(&truth_image);
        assert_eq!((a.rel_rmse, a.mean_colour_error), (0.0, 0.0));
        assert!(!a.rel_rmse_resolved() && !a.mean_colour_resolved());
        assert_eq!(a.rel_rmse_excess(), 0.0);
    }

    #[test]
    fn mesh_primitives_grow_with_the_sides() {
        let tube = YarnTube {
            axis: vec![glam::Vec3::ZERO, glam::Vec3::X, 2.0 * glam::Vec3::X],
            radius: 0.2,
        };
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
