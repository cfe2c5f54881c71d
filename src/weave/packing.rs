//! The packing rule: the cross-sections a WIF draft's threads take in cloth, from the
//! thickness and spacing the draft gives (drafting programs give the yarn's free diameter; in
//! dense cloth it flattens). The rule and its figures are in `docs/weave-files.md`.
//!
//! 1. **Open drafts stay round.** Where round yarns of the given thickness fit — neighbours side
//!    by side, every side change clear of the yarns it crosses, no bend folding a tube
//!    ([`pattern::check`]) — nothing presses them flat: each yarn is the circle of its thickness.
//! 2. **Dense drafts flatten.** Otherwise every yarn becomes a lens (the section of a yarn
//!    pressed between its crossing neighbours), all of one aspect `α = height / width`:
//!    - its area is the free yarn's (`π t² / 4`), so its width is `√(A / g(α))` (`g(α)` the area
//!      of the lens of width 1 and height α) —
//!    - but no wider than its spacing (neighbours of a set touch, they do not overlap);
//!    - then the whole set is scaled by the one factor `λ ≤ 1` at which the check passes: the
//!      crossing heights come from the half-heights, so crossing yarns touch, and every side
//!      change clears the lenses it passes between (the band-and-section test).
//!
//!    Of the aspects 0.10, 0.15, …, 1.00 (and the round yarns scaled as before, the old rule)
//!    the rule takes the one that keeps the whole area if any does (the largest cover × kept
//!    area among those), and otherwise the one with the largest cover × kept area. Cover alone
//!    would choose ribbons (at aspect 0.10 the 641 × 641 drafts cover 0.977 of the cloth with
//!    6 % of the yarns' area), area alone the scaled round yarns again (cover 0.682, 19 %); the
//!    product is the draft's most yarn spread over the most cloth. A thread thicker than its
//!    spacing cannot keep its area in a lens no higher than wide and no wider than the spacing,
//!    so the report says how much of it is left.

use super::Section;
use super::pattern::{self, Interlacing, ThreadSet};
use rayon::prelude::*;

/// Which sections a WIF draft's threads get: the weave file key `wif_sections`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SectionRule {
    /// The packing rule (the default).
    #[default]
    Packed,
    /// Round yarns of the thickness, scaled together where they do not fit.
    Round,
}

/// The aspects (height / width) the rule tries for a dense draft.
const ASPECTS: [f64; 19] = [
    0.10, 0.15, 0.20, 0.25, 0.30, 0.35, 0.40, 0.45, 0.50, 0.55, 0.60, 0.65, 0.70, 0.75, 0.80, 0.85,
    0.90, 0.95, 1.00,
];

/// What the rule chose, for the import's report.
#[derive(Clone, Debug, PartialEq)]
pub struct Packing {
    /// The shape taken: round (`false`: the draft is open, or the scaled round yarns won) or a
    /// lens.
    pub flattened: bool,
    /// Height / width of the lenses (1 for round yarns).
    pub aspect: f64,
    /// The scale the chosen shapes needed to clear (1: none).
    pub scale: f64,
    /// The geometric cover factor of the result.
    pub cover: f64,
    /// The cover factor round yarns scaled to fit would have had.
    pub round_cover: f64,
    /// The round yarns' scale.
    pub round_scale: f64,
    /// The share of the free yarns' area the sections keep.
    pub area_kept: f64,
}

/// One candidate: the sets, their scale, cover and kept area.
struct Candidate {
    warp: ThreadSet,
    weft: ThreadSet,
    aspect: f64,
    scale: f64,
    cover: f64,
    area_kept: f64,
    flattened: bool,
}

/// The sections of a draft's threads by the packing rule. `warp` and `weft` hold each thread's
/// free section (the circle of its thickness); the result is scaled to fit.
pub fn pack(
    interlacing: &Interlacing,
    warp: &ThreadSet,
    weft: &ThreadSet,
    rule: SectionRule,
) -> (ThreadSet, ThreadSet, Packing) {
    let free_area: f64 = warp
        .sections
        .iter()
        .chain(&weft.sections)
        .map(Section::area_mm2)
        .sum();
    let fitted = |warp: ThreadSet, weft: ThreadSet, aspect: f64, flattened: bool| {
        let scale = pattern::check(interlacing, &warp, &weft, true, true)
            .fitting_scale
            .min(1.0);
        let (mut warp, mut weft) = (warp, weft);
        if scale < 1.0 {
            warp.scale_sections(scale);
            weft.scale_sections(scale);
        }
        let area: f64 = warp
            .sections
            .iter()
            .chain(&weft.sections)
            .map(Section::area_mm2)
            .sum();
        let (cw, cf) = (set_cover(&warp), set_cover(&weft));
        Candidate {
            aspect,
            scale,
            cover: cw + cf - cw * cf,
            area_kept: area / free_area,
            flattened,
            warp,
            weft,
        }
    };
    let round = fitted(warp.clone(), weft.clone(), 1.0, false);
    let (round_cover, round_scale) = (round.cover, round.scale);
    let best = if round.scale >= 1.0 - 1e-9 || rule == SectionRule::Round {
        round
    } else {
        // Each aspect's check is independent (and on a 641 × 641 draft ~0.2 s): all at once,
        // then the same choice in the same order as one by one.
        let lenses: Vec<Candidate> = ASPECTS
            .par_iter()
            .map(|&aspect| fitted(lenses(warp, aspect), lenses(weft, aspect), aspect, true))
            .collect();
        std::iter::once(round)
            .chain(lenses)
            .max_by(|a, b| {
                let kept = |c: &Candidate| c.area_kept >= 1.0 - 1e-9;
                let worth = |c: &Candidate| c.cover * c.area_kept;
                kept(a).cmp(&kept(b)).then(worth(a).total_cmp(&worth(b)))
            })
            .expect("the round candidate is always there")
    };
    let packing = Packing {
        flattened: best.flattened,
        aspect: best.aspect,
        scale: best.scale,
        cover: best.cover,
        round_cover,
        round_scale,
        area_kept: best.area_kept,
    };
    (best.warp, best.weft, packing)
}

/// `set`'s threads as lenses of aspect `aspect`, each of its thread's free area, no wider than
/// its spacing.
fn lenses(set: &ThreadSet, aspect: f64) -> ThreadSet {
    let unit = Section::Lens {
        width_mm: 1.0,
        height_mm: aspect,
    }
    .area_mm2();
    let sections = set
        .sections
        .iter()
        .zip(&set.spacing_mm)
        .map(|(free, &spacing)| {
            let width = (free.area_mm2() / unit).sqrt().min(spacing);
            Section::Lens {
                width_mm: width,
                height_mm: aspect * width,
            }
        })
        .collect();
    ThreadSet {
        sections,
        ..set.clone()
    }
}

/// The share of the cloth's width a set's threads cover: widths (at most the spacing) over
/// spacings.
fn set_cover(set: &ThreadSet) -> f64 {
    let covered: f64 = set
        .sections
        .iter()
        .zip(&set.spacing_mm)
        .map(|(s, &spacing)| (2.0 * s.half_width()).min(spacing))
        .sum();
    covered / set.spacing_mm.iter().sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::weave::pattern::Pattern;

    fn plain(count: usize) -> Interlacing {
        Pattern::Plain.repeat_tile().unwrap().tiled(count, count)
    }

    #[test]
    fn open_drafts_stay_round_and_dense_ones_flatten_into_closed_cloth() {
        let interlacing = plain(8);
        // Thickness 0.2 at a spacing of 1: round yarns fit.
        let open = ThreadSet::uniform(8, 1.0, Section::circle(0.1), 0);
        let (w, _, p) = pack(&interlacing, &open, &open, SectionRule::Packed);
        assert!(
            !p.flattened && p.scale == 1.0 && p.area_kept == 1.0,
            "{p:?}"
        );
        assert_eq!(w.sections[0], Section::circle(0.1));
        // Thickness 0.213 at a spacing of 0.185, as drafts people share.
        let dense = ThreadSet::uniform(8, 0.185, Section::circle(0.1065), 0);
        let (w, f, p) = pack(&interlacing, &dense, &dense, SectionRule::Packed);
        assert!(p.flattened, "{p:?}");
        assert!(p.round_cover < 0.8, "{p:?}");
        assert!(p.cover > p.round_cover + 0.1, "{p:?}");
        // The chosen sections pass the check: neighbours touch at most, crossings clear.
        let check = pattern::check(&interlacing, &w, &f, true, true);
        assert!(check.fitting_scale >= 1.0 - 1e-9, "{check:?}");
        for s in w.sections.iter().chain(&f.sections) {
            assert!(2.0 * s.half_width() <= 0.185 + 1e-12);
            assert!(s.half_height() <= s.half_width());
        }
        // The cover is the widths over the spacings, and at most the free area is kept.
        let c = 2.0 * w.sections[0].half_width() / 0.185;
        assert!((p.cover - (2.0 * c - c * c)).abs() < 1e-12);
        assert!(p.area_kept <= 1.0 + 1e-12);
        // Asked for round yarns, the dense draft keeps them, scaled as the old rule did.
        let (w, _, p) = pack(&interlacing, &dense, &dense, SectionRule::Round);
        assert!(!p.flattened && p.scale < 1.0 && w.sections[0].round_radius().is_some());
    }
}
