//! [`YarnBox`], the `f64` box around a yarn (or a run of its segments) that lets the
//! brute-force solids skip what a ray cannot meet without changing any answer.

use glam::DVec3;

/// An axis-aligned box around a whole yarn: the analytic backends stay brute force over the
/// pieces of every yarn a ray can meet, but skip the yarns it cannot (exactly: the box holds
/// every piece, so culling changes no answer, only the time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct YarnBox {
    lo: DVec3,
    hi: DVec3,
}

impl YarnBox {
    pub(crate) fn hull(boxes: impl IntoIterator<Item = (DVec3, DVec3)>) -> Self {
        let (lo, hi) = boxes.into_iter().fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(lo, hi), (a, b)| (lo.min(a), hi.max(b)),
        );
        // A margin far above the slab test's f64 rounding, far below any geometry.
        let margin = DVec3::splat(1e-9 * (1.0 + lo.abs().max(hi.abs()).max_element()));
        Self {
            lo: lo - margin,
            hi: hi + margin,
        }
    }

    /// Whether `origin + t dir, t ∈ [t_min, t_max]` can meet the box (slab test).
    #[inline]
    pub(crate) fn meets(&self, origin: DVec3, dir: DVec3, t_min: f64, t_max: f64) -> bool {
        let (mut lo, mut hi) = (t_min, t_max);
        for k in 0..3 {
            let (o, d) = (origin[k], dir[k]);
            if d == 0.0 {
                if o < self.lo[k] || o > self.hi[k] {
                    return false;
                }
                continue;
            }
            let (a, b) = ((self.lo[k] - o) / d, (self.hi[k] - o) / d);
            lo = lo.max(a.min(b));
            hi = hi.min(a.max(b));
            if lo > hi {
                return false;
            }
        }
        true
    }
}
