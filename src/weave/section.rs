//! A yarn's cross-section as a weave describes it: round, elliptical or lenticular, with its
//! size. This is the description only (shape, width, height and the closed-form measures a
//! weave needs to place and check its yarns); `geometry::section` turns it into the curve the
//! tubes are swept along, with `u` by arc length.
//!
//! Orientation: a section's *height* lies along the yarn frame's normal (`u = 0`, the fabric's
//! `+z` where the yarn is level) and its *width* along the binormal, across the cloth. Yarns
//! flatten in cloth: wider than high.
//!
//! The two flattened shapes, and why both:
//! - **Ellipse** (`width × height`): smooth, the section TexGen and most yarn models start from.
//! - **Lens** (lenticular): two equal circular arcs meeting in points at the width's ends, the
//!   shape yarns pressed between their crossing neighbours take (Kemp's and Hearle's lenticular
//!   yarns; TexGen's `CSectionLenticular`). Every quantity of it is closed-form — arc length,
//!   normal, a line's chord (the overlap of two circles' chords) — so the exact solids of the ray
//!   backends need no iteration. A power ellipse has no closed-form chord, so it is not offered.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;

/// A yarn's cross-section (lengths in mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "lowercase")]
pub enum Section {
    /// A circle of `radius_mm`: the paper's yarn, and the default.
    Circle {
        /// Radius, mm.
        radius_mm: f64,
    },
    /// An ellipse `width_mm` across and `height_mm` high.
    Ellipse {
        /// Full width across the yarn (along the binormal), mm.
        width_mm: f64,
        /// Full height (along the normal), mm.
        height_mm: f64,
    },
    /// Two circular arcs meeting at the ends of the width, `width_mm` across and `height_mm`
    /// high (`height ≤ width`).
    Lens {
        /// Full width across the yarn (along the binormal), tip to tip, mm.
        width_mm: f64,
        /// Full height (along the normal), mm.
        height_mm: f64,
    },
}

/// Why a section was refused.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum SectionError {
    /// A size is not a finite number > 0.
    #[error("{field} must be a positive number, got {value}")]
    NotPositive {
        /// Which size (`radius_mm`, `width_mm`, `height_mm`).
        field: &'static str,
        /// Its value.
        value: f64,
    },
    /// A lens higher than wide.
    #[error(
        "a lens is a flattened yarn: height_mm ({height_mm}) must not exceed width_mm ({width_mm}); use section = \"ellipse\" for an upright yarn"
    )]
    UprightLens {
        /// The width given, mm.
        width_mm: f64,
        /// The height given, mm.
        height_mm: f64,
    },
}

impl Section {
    /// A circle of `radius_mm`.
    pub fn circle(radius_mm: f64) -> Self {
        Self::Circle { radius_mm }
    }

    /// Refuses non-positive or non-finite sizes and an upright lens.
    pub fn validate(&self) -> Result<(), SectionError> {
        let positive = |field, value: f64| {
            if value.is_finite() && value > 0.0 {
                Ok(())
            } else {
                Err(SectionError::NotPositive { field, value })
            }
        };
        match *self {
            Self::Circle { radius_mm } => positive("radius_mm", radius_mm),
            Self::Ellipse {
                width_mm,
                height_mm,
            } => positive("width_mm", width_mm).and(positive("height_mm", height_mm)),
            Self::Lens {
                width_mm,
                height_mm,
            } => {
                positive("width_mm", width_mm)?;
                positive("height_mm", height_mm)?;
                if height_mm > width_mm {
                    return Err(SectionError::UprightLens {
                        width_mm,
                        height_mm,
                    });
                }
                Ok(())
            }
        }
    }

    /// Half the width, mm: the section's reach across the cloth from the axis.
    pub fn half_width(&self) -> f64 {
        match *self {
            Self::Circle { radius_mm } => radius_mm,
            Self::Ellipse { width_mm, .. } | Self::Lens { width_mm, .. } => 0.5 * width_mm,
        }
    }

    /// Half the height, mm: the section's reach above and below the axis.
    pub fn half_height(&self) -> f64 {
        match *self {
            Self::Circle { radius_mm } => radius_mm,
            Self::Ellipse { height_mm, .. } | Self::Lens { height_mm, .. } => 0.5 * height_mm,
        }
    }

    /// The farthest any point of the section lies from the axis, mm: the radius of the
    /// smallest circle about the axis holding it.
    pub fn bounding_radius(&self) -> f64 {
        self.half_width().max(self.half_height())
    }

    /// The radius, for a round section.
    pub fn round_radius(&self) -> Option<f64> {
        match *self {
            Self::Circle { radius_mm } => Some(radius_mm),
            _ => None,
        }
    }

    /// The section's area, mm².
    pub fn area_mm2(&self) -> f64 {
        let (a, b) = (self.half_width(), self.half_height());
        match self {
            Self::Circle { .. } | Self::Ellipse { .. } => PI * a * b,
            Self::Lens { .. } => {
                let (r, half_angle) = lens_arc(a, b);
                // Two circular segments of half angle φ₀: r²(φ₀ − sin φ₀ cos φ₀) each.
                2.0 * r * r * (half_angle - half_angle.sin() * half_angle.cos())
            }
        }
    }

    /// The same shape scaled by `factor` (both width and height).
    pub fn scaled(&self, factor: f64) -> Self {
        match *self {
            Self::Circle { radius_mm } => Self::Circle {
                radius_mm: radius_mm * factor,
            },
            Self::Ellipse {
                width_mm,
                height_mm,
            } => Self::Ellipse {
                width_mm: width_mm * factor,
                height_mm: height_mm * factor,
            },
            Self::Lens {
                width_mm,
                height_mm,
            } => Self::Lens {
                width_mm: width_mm * factor,
                height_mm: height_mm * factor,
            },
        }
    }

    /// Whether the point `(h, w)` of the section's plane (height along the normal, width along
    /// the binormal, from the axis) lies inside the section or on its boundary.
    pub fn contains(&self, h: f64, w: f64) -> bool {
        let (a, b) = (self.half_width(), self.half_height());
        match self {
            Self::Circle { .. } => h * h + w * w <= a * a,
            Self::Ellipse { .. } => (h / b).powi(2) + (w / a).powi(2) <= 1.0,
            Self::Lens { .. } => {
                let (r, _) = lens_arc(a, b);
                let off = r - b;
                (h + off).powi(2) + w * w <= r * r && (h - off).powi(2) + w * w <= r * r
            }
        }
    }

    /// The interval of `t` in which the line `origin + t dir` of the section's plane (`(h, w)`
    /// coordinates as for [`contains`](Self::contains)) lies inside the section; `None` if it
    /// misses. `dir` need not be unit length, and must not be zero.
    pub fn line_interval(&self, origin: (f64, f64), dir: (f64, f64)) -> Option<(f64, f64)> {
        let (a, b) = (self.half_width(), self.half_height());
        // Inside the circle of `radius` about `(ch, 0)`, in coordinates scaled by (sh, sw).
        let disc = |ch: f64, radius: f64, sh: f64, sw: f64| {
            let (ph, pw) = ((origin.0 - ch) / sh, origin.1 / sw);
            let (dh, dw) = (dir.0 / sh, dir.1 / sw);
            crate::quadratic::roots(
                dh * dh + dw * dw,
                ph * dh + pw * dw,
                ph * ph + pw * pw - radius * radius,
            )
        };
        match self {
            Self::Circle { .. } => disc(0.0, a, 1.0, 1.0),
            Self::Ellipse { .. } => disc(0.0, 1.0, b, a),
            Self::Lens { .. } => {
                let (r, _) = lens_arc(a, b);
                let off = r - b;
                let (u0, u1) = disc(-off, r, 1.0, 1.0)?;
                let (l0, l1) = disc(off, r, 1.0, 1.0)?;
                let (lo, hi) = (u0.max(l0), u1.min(l1));
                (lo <= hi).then_some((lo, hi))
            }
        }
    }

    /// The shape's name as weave files spell it (`circle`, `ellipse`, `lens`).
    pub fn shape_name(&self) -> &'static str {
        match self {
            Self::Circle { .. } => "circle",
            Self::Ellipse { .. } => "ellipse",
            Self::Lens { .. } => "lens",
        }
    }

    /// Bit patterns of the shape and sizes: two sections are the same solid exactly when these
    /// are equal (repeat detection compares yarns by them).
    pub fn key(&self) -> (u8, u64, u64) {
        match *self {
            Self::Circle { radius_mm } => (0, radius_mm.to_bits(), radius_mm.to_bits()),
            Self::Ellipse {
                width_mm,
                height_mm,
            } => (1, width_mm.to_bits(), height_mm.to_bits()),
            Self::Lens {
                width_mm,
                height_mm,
            } => (2, width_mm.to_bits(), height_mm.to_bits()),
        }
    }
}

impl std::fmt::Display for Section {
    /// `circle r 0.2 mm`, `lens 0.42 × 0.09 mm`: sizes to 0.1 µm.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let mm = |x: f64| {
            let s = format!("{x:.4}");
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        };
        match *self {
            Self::Circle { radius_mm } => write!(f, "circle r {} mm", mm(radius_mm)),
            Self::Ellipse {
                width_mm,
                height_mm,
            } => write!(f, "ellipse {} × {} mm", mm(width_mm), mm(height_mm)),
            Self::Lens {
                width_mm,
                height_mm,
            } => write!(f, "lens {} × {} mm", mm(width_mm), mm(height_mm)),
        }
    }
}

/// The radius `r` of a lens's arcs and their half angle `φ₀` (about each arc's centre, from the
/// height axis to a tip), for half-width `a` and half-height `b ≤ a`: the circle through the
/// top `(b, 0)` and the tips `(0, ±a)` has `r = (a² + b²) / 2b`, centre `b − r` on the height
/// axis.
pub fn lens_arc(half_width: f64, half_height: f64) -> (f64, f64) {
    let (a, b) = (half_width, half_height);
    let r = (a * a + b * b) / (2.0 * b);
    (r, a.atan2(r - b))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn areas_are_the_closed_forms() {
        assert!((Section::circle(0.2).area_mm2() - PI * 0.04).abs() < 1e-15);
        let e = Section::Ellipse {
            width_mm: 0.6,
            height_mm: 0.2,
        };
        assert!((e.area_mm2() - PI * 0.3 * 0.1).abs() < 1e-15);
        // A lens as wide as high is the circle.
        let round = Section::Lens {
            width_mm: 0.4,
            height_mm: 0.4,
        };
        assert!((round.area_mm2() - PI * 0.04).abs() < 1e-14);
        // A flat lens: the area by integrating its height over the width.
        let lens = Section::Lens {
            width_mm: 0.6,
            height_mm: 0.2,
        };
        let (r, _) = lens_arc(0.3, 0.1);
        let n = 200_000;
        let area: f64 = (0..n)
            .map(|k| {
                let w = -0.3 + 0.6 * (k as f64 + 0.5) / n as f64;
                // Upper arc height above the axis, doubled.
                2.0 * ((r * r - w * w).sqrt() - (r - 0.1))
            })
            .sum::<f64>()
            * 0.6
            / n as f64;
        assert!(
            (lens.area_mm2() - area).abs() < 1e-9,
            "{} vs {area}",
            lens.area_mm2()
        );
    }

    #[test]
    fn line_intervals_agree_with_containment() {
        let sections = [
            Section::circle(0.2),
            Section::Ellipse {
                width_mm: 0.6,
                height_mm: 0.2,
            },
            Section::Lens {
                width_mm: 0.6,
                height_mm: 0.2,
            },
        ];
        let mut state = 12345u64;
        let mut rnd = move || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        for s in sections {
            for _ in 0..2000 {
                let origin = (rnd(), rnd());
                let dir = (rnd(), rnd());
                let interval = s.line_interval(origin, dir);
                for k in 0..200 {
                    let t = -3.0 + 6.0 * k as f64 / 200.0;
                    let (h, w) = (origin.0 + t * dir.0, origin.1 + t * dir.1);
                    let inside = interval.is_some_and(|(lo, hi)| t >= lo && t <= hi);
                    // Away from the boundary the two must agree.
                    let near = interval
                        .is_some_and(|(lo, hi)| (t - lo).abs() < 1e-9 || (t - hi).abs() < 1e-9);
                    assert!(near || inside == s.contains(h, w), "{s} at t {t}");
                }
            }
        }
    }

    #[test]
    fn refuses_impossible_sections() {
        assert!(Section::circle(-0.1).validate().is_err());
        assert!(
            Section::Ellipse {
                width_mm: f64::NAN,
                height_mm: 0.1
            }
            .validate()
            .is_err()
        );
        let upright = Section::Lens {
            width_mm: 0.1,
            height_mm: 0.2,
        };
        assert!(matches!(
            upright.validate(),
            Err(SectionError::UprightLens { .. })
        ));
    }
}
