//! Weave patterns: which yarn is on top at every crossing, and the yarn paths that follow.
//!
//! # Conventions
//!
//! - An [`Interlacing`] is an over/under matrix indexed `[pick][end]`: rows are weft picks,
//!   columns warp ends, and `true` (written `1`) means **the warp end is over** the pick there.
//!   A WIF draft with a rising shed maps a lifted warp end to `1`.
//! - Warp end `j` runs along x at `y = y_j`, the centre of its cell across the warp (uniform
//!   cells: `y_j = (j + ½)·warp pitch`); weft pick `i` runs along y at `x = x_i`
//!   (`(i + ½)·weft pitch`). The cloth's mid-plane is `z = 0`.
//! - At the crossing of end `j` and pick `i` the upper yarn's axis is at `+h` and the lower's at
//!   `−h`, `h = (r_warp_j + r_weft_i)/2`: the two round yarns touch and do not overlap.
//! - Each yarn has a control point at every crossing and one on every cell boundary between
//!   crossings, at the mean height of its two neighbours: a yarn that floats over several
//!   crossings stays up between them, one that changes sides passes through the mid-plane there.
//!   The first and last points lie on the edges of the cloth, so a yarn's points span the cloth's
//!   whole width `W` and, when the pattern tiles the cloth, `last − first = W` along the yarn
//!   (see [`YarnPath::periodic`]).

use super::{YarnPath, YarnSet};
use glam::DVec3;
use std::fmt::Write as _;
use thiserror::Error;

/// Why a pattern cannot be built.
#[derive(Debug, Error, PartialEq)]
pub enum PatternError {
    #[error("{what} must be at least {min}, got {got}")]
    TooSmall {
        what: &'static str,
        min: usize,
        got: usize,
    },
    #[error("satin {n} has no regular move (a step m with 1 < m < n − 1 and gcd(m, n) = 1)")]
    NoSatinMove { n: usize },
    #[error(
        "satin move {step} is not valid for satin {n}: need 1 < move < {n} − 1 and gcd(move, {n}) = 1"
    )]
    BadSatinMove { n: usize, step: usize },
    #[error("row {row} has {got} columns, expected {expected} like row 0")]
    RaggedRows {
        row: usize,
        got: usize,
        expected: usize,
    },
    #[error("row {row}, column {column}: '{found}' is neither 1 (warp over) nor 0 (weft over)")]
    BadCell {
        row: usize,
        column: usize,
        found: char,
    },
    #[error("the matrix is empty")]
    Empty,
}

/// An over/under matrix: `warp_over(pick, end)`, see the module conventions.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Interlacing {
    ends: usize,
    picks: usize,
    /// Row-major by pick.
    warp_over: Vec<bool>,
}

impl Interlacing {
    /// Builds an `ends × picks` matrix from `warp_over(pick, end)`.
    pub fn from_fn(ends: usize, picks: usize, warp_over: impl Fn(usize, usize) -> bool) -> Self {
        let cells = (0..picks)
            .flat_map(|i| (0..ends).map(move |j| (i, j)))
            .map(|(i, j)| warp_over(i, j))
            .collect();
        Self {
            ends,
            picks,
            warp_over: cells,
        }
    }

    /// Builds a matrix from rows of `1` (warp over) and `0` (weft over), one row per pick.
    /// Spaces are ignored so that rows can be grouped for reading.
    pub fn from_rows<S: AsRef<str>>(rows: &[S]) -> Result<Self, PatternError> {
        let mut cells = Vec::new();
        let mut ends = None;
        for (row, text) in rows.iter().enumerate() {
            let mut columns = 0;
            for found in text.as_ref().chars().filter(|c| !c.is_whitespace()) {
                cells.push(match found {
                    '1' => true,
                    '0' => false,
                    _ => {
                        return Err(PatternError::BadCell {
                            row,
                            column: columns,
                            found,
                        });
                    }
                });
                columns += 1;
            }
            match ends {
                None => ends = Some(columns),
                Some(expected) if expected != columns => {
                    return Err(PatternError::RaggedRows {
                        row,
                        got: columns,
                        expected,
                    });
                }
                Some(_) => {}
            }
        }
        let ends = ends.unwrap_or(0);
        if ends == 0 {
            return Err(PatternError::Empty);
        }
        Ok(Self {
            ends,
            picks: rows.len(),
            warp_over: cells,
        })
    }

    pub fn ends(&self) -> usize {
        self.ends
    }

    pub fn picks(&self) -> usize {
        self.picks
    }

    /// True when warp end `end` lies over weft pick `pick`.
    pub fn warp_over(&self, pick: usize, end: usize) -> bool {
        assert!(
            pick < self.picks && end < self.ends,
            "crossing outside the matrix"
        );
        self.warp_over[pick * self.ends + end]
    }

    /// The matrix repeated (and cut) to `ends × picks`.
    pub fn tiled(&self, ends: usize, picks: usize) -> Self {
        Self::from_fn(ends, picks, |i, j| {
            self.warp_over(i % self.picks, j % self.ends)
        })
    }

    /// The smallest `(ends, picks)` tile that repeats cyclically to this matrix. Each period
    /// divides the matrix's size (at worst it is the size itself).
    pub fn repeat(&self) -> (usize, usize) {
        let ends = smallest_cyclic_period(self.ends, |a, b| {
            (0..self.picks).all(|i| self.warp_over(i, a) == self.warp_over(i, b))
        });
        let picks = smallest_cyclic_period(self.picks, |a, b| {
            (0..self.ends).all(|j| self.warp_over(a, j) == self.warp_over(b, j))
        });
        (ends, picks)
    }

    /// The matrix drawn as text, one line per pick, `1` for warp over.
    pub fn to_rows(&self) -> Vec<String> {
        (0..self.picks)
            .map(|i| {
                (0..self.ends)
                    .map(|j| if self.warp_over(i, j) { '1' } else { '0' })
                    .collect()
            })
            .collect()
    }
}

/// The smallest `p` dividing `n` with `same(k, (k + p) mod n)` for every `k`.
fn smallest_cyclic_period(n: usize, same: impl Fn(usize, usize) -> bool) -> usize {
    (1..=n)
        .filter(|p| n % p == 0)
        .find(|&p| (0..n).all(|k| same(k, (k + p) % n)))
        .unwrap_or(n)
}

/// Which face of a satin shows the long floats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SatinFace {
    /// Warp over on all picks but one per repeat (the classic satin).
    Warp,
    /// Weft over on all ends but one per repeat (sateen).
    Weft,
}

/// A named weave, or an explicit over/under matrix.
#[derive(Clone, Debug, PartialEq)]
pub enum Pattern {
    /// One over, one under: repeat 2 × 2.
    Plain,
    /// Each warp end over `over` picks then under `under`, the start moving one pick per end:
    /// a diagonal twill line. `Twill { over: 2, under: 2 }` is the 2/2 twill.
    Twill { over: usize, under: usize },
    /// An `n`-end satin: every end interlaces once per `n` picks, end `j` at pick
    /// `(j · step) mod n`. `step: None` takes the smallest regular move.
    Satin {
        n: usize,
        step: Option<usize>,
        face: SatinFace,
    },
    /// Plain weave with `n` ends and `n` picks working together: repeat `2n × 2n`.
    Basket { n: usize },
    /// Any over/under matrix, taken as one repeat.
    Matrix(Interlacing),
}

impl Pattern {
    /// One repeat of the pattern.
    pub fn repeat_tile(&self) -> Result<Interlacing, PatternError> {
        Ok(match self {
            Pattern::Plain => Interlacing::from_fn(2, 2, |i, j| (i + j) % 2 == 0),
            Pattern::Twill { over, under } => {
                at_least("twill over", 1, *over)?;
                at_least("twill under", 1, *under)?;
                let n = over + under;
                Interlacing::from_fn(n, n, |i, j| (i + n - j % n) % n < *over)
            }
            Pattern::Satin { n, step, face } => {
                at_least("satin n", 5, *n)?;
                let step = match step {
                    Some(m) if is_satin_move(*n, *m) => *m,
                    Some(m) => return Err(PatternError::BadSatinMove { n: *n, step: *m }),
                    None => (2..n - 1)
                        .find(|&m| is_satin_move(*n, m))
                        .ok_or(PatternError::NoSatinMove { n: *n })?,
                };
                let warp_face = *face == SatinFace::Warp;
                Interlacing::from_fn(*n, *n, |i, j| {
                    let interlaces = i == (j * step) % n;
                    interlaces != warp_face
                })
            }
            Pattern::Basket { n } => {
                at_least("basket n", 1, *n)?;
                Interlacing::from_fn(2 * n, 2 * n, |i, j| (i / n + j / n) % 2 == 0)
            }
            Pattern::Matrix(matrix) => matrix.clone(),
        })
    }
}

fn at_least(what: &'static str, min: usize, got: usize) -> Result<(), PatternError> {
    if got < min {
        Err(PatternError::TooSmall { what, min, got })
    } else {
        Ok(())
    }
}

fn is_satin_move(n: usize, m: usize) -> bool {
    1 < m && m + 1 < n && gcd(m, n) == 1
}

fn gcd(a: usize, b: usize) -> usize {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// Where the threads of one set lie across the cloth, how thick they are and what they are
/// made of. Thread `k` occupies the cell `[start_k, start_k + spacing_k)`; its axis is at the
/// cell's centre.
#[derive(Clone, Debug, PartialEq)]
pub struct ThreadSet {
    pub spacing_mm: Vec<f64>,
    pub radius_mm: Vec<f64>,
    /// Index into the fabric's materials, per thread.
    pub material: Vec<usize>,
}

impl ThreadSet {
    /// `count` identical threads.
    pub fn uniform(count: usize, pitch_mm: f64, radius_mm: f64, material: usize) -> Self {
        Self {
            spacing_mm: vec![pitch_mm; count],
            radius_mm: vec![radius_mm; count],
            material: vec![material; count],
        }
    }

    pub fn len(&self) -> usize {
        self.spacing_mm.len()
    }

    pub fn is_empty(&self) -> bool {
        self.spacing_mm.is_empty()
    }

    /// Axis positions across the cloth, mm.
    pub fn centres_mm(&self) -> Vec<f64> {
        let mut start = 0.0;
        self.spacing_mm
            .iter()
            .map(|s| {
                let centre = start + s / 2.0;
                start += s;
                centre
            })
            .collect()
    }

    /// Boundaries of the cells: `len() + 1` values from 0 to the width.
    fn boundaries_mm(&self) -> Vec<f64> {
        let mut start = 0.0;
        std::iter::once(0.0)
            .chain(self.spacing_mm.iter().map(|s| {
                start += s;
                start
            }))
            .collect()
    }

    /// Every radius multiplied by `factor`.
    pub fn scale_radii(&mut self, factor: f64) {
        self.radius_mm.iter_mut().for_each(|r| *r *= factor);
    }
}

/// Heights of the yarn axes at a crossing: `(warp, weft)`, touching.
fn crossing_heights(warp_over: bool, r_warp: f64, r_weft: f64) -> (f64, f64) {
    let h = (r_warp + r_weft) / 2.0;
    if warp_over { (h, -h) } else { (-h, h) }
}

/// Points per stretch between neighbouring crossings (besides the crossings themselves) at
/// which the path is pinned to its design shape; see [`path_points`].
const SHAPE_POINTS_PER_STRETCH: usize = 5;

/// Height of a yarn's design path a fraction `s ∈ [0, 1]` of the way from a crossing at height
/// `from` to the next at `to`: a half cosine, flat at both crossings (a float, `from == to`,
/// stays flat). Its curvature at a crossing is `|from − to| π²/(2 d²)` for crossings `d` apart,
/// the bound [`CLEARANCE_PER_RADII`] is derived from.
fn design_height(from: f64, to: f64, s: f64) -> f64 {
    0.5 * (from + to) + 0.5 * (from - to) * (std::f64::consts::PI * s).cos()
}

/// Control points along one yarn, given the heights at its crossings (in order) and the cells
/// of the yarns it crosses; `along` places a (position along the yarn, height) in space.
///
/// Between two crossings the yarn follows [`design_height`], pinned at
/// [`SHAPE_POINTS_PER_STRETCH`] points, one of them the cell boundary. Pinning only the
/// crossings and the boundary (as at first) let the interpolating spline overshoot where a
/// float meets a side change: it bent harder than the half cosine at the crossing and cut up
/// to 23 µm into the crossing yarn (2 × 2 basket, 2/2 twill, satin 5). With the shape pinned
/// the spline stays within a fraction of a micrometre of the design path. A periodic yarn
/// continues across the cloth's edges to the wrapped crossing; an open one stays flat from its
/// first and last crossings to the edges.
fn path_points(
    heights: &[f64],
    boundaries: &[f64],
    centres: &[f64],
    periodic: bool,
    along: impl Fn(f64, f64) -> DVec3,
) -> Vec<DVec3> {
    let n = heights.len();
    let width = boundaries[n];
    let mut points = Vec::with_capacity((SHAPE_POINTS_PER_STRETCH + 1) * (n + 1));
    // The stretch from crossing at `(c0, h0)` to `(c1, h1)`, restricted to `[lo, hi]` along
    // the yarn: shape points at even fractions of each half (crossing → boundary → crossing),
    // so that the boundary `b` is always one of them.
    let stretch = |c0: f64, h0: f64, b: f64, c1: f64, h1: f64, lo: f64, hi: f64| {
        let half = SHAPE_POINTS_PER_STRETCH / 2;
        let mut xs: Vec<f64> = (1..=half)
            .map(|k| c0 + (b - c0) * k as f64 / (half + 1) as f64)
            .chain(std::iter::once(b))
            .chain((1..=half).map(|k| b + (c1 - b) * k as f64 / (half + 1) as f64))
            .collect();
        xs.retain(|&x| x >= lo - 1e-12 && x <= hi + 1e-12);
        xs.into_iter()
            .map(|x| along(x, design_height(h0, h1, (x - c0) / (c1 - c0))))
            .collect::<Vec<_>>()
    };
    if periodic {
        // From the last crossing, wrapped to before the cloth, to the first.
        points.extend(stretch(
            centres[n - 1] - width,
            heights[n - 1],
            0.0,
            centres[0],
            heights[0],
            0.0,
            width,
        ));
    } else {
        points.push(along(boundaries[0], heights[0]));
    }
    for k in 0..n {
        points.push(along(centres[k], heights[k]));
        if k + 1 < n {
            points.extend(stretch(
                centres[k],
                heights[k],
                boundaries[k + 1],
                centres[k + 1],
                heights[k + 1],
                f64::NEG_INFINITY,
                f64::INFINITY,
            ));
        }
    }
    if periodic {
        // From the last crossing to the first, wrapped to after the cloth.
        points.extend(stretch(
            centres[n - 1],
            heights[n - 1],
            width,
            centres[0] + width,
            heights[0],
            0.0,
            width,
        ));
    } else {
        points.push(along(boundaries[n], heights[n - 1]));
    }
    points
}

/// Yarn paths of a fabric woven to `interlacing` (already the size of the cloth:
/// `warp.len()` ends × `weft.len()` picks). `periodic_warp` says whether the warp yarns' points
/// span whole repeats (the weft count is a multiple of the repeat in picks), likewise
/// `periodic_weft`. Warp yarns come first, then weft yarns.
pub fn yarn_paths(
    interlacing: &Interlacing,
    warp: &ThreadSet,
    weft: &ThreadSet,
    periodic_warp: bool,
    periodic_weft: bool,
) -> Vec<YarnPath> {
    assert_eq!(interlacing.ends(), warp.len(), "one warp thread per end");
    assert_eq!(interlacing.picks(), weft.len(), "one weft thread per pick");
    let (warp_centres, weft_centres) = (warp.centres_mm(), weft.centres_mm());
    let (warp_bounds, weft_bounds) = (warp.boundaries_mm(), weft.boundaries_mm());
    let mut yarns = Vec::with_capacity(warp.len() + weft.len());
    for (j, &y) in warp_centres.iter().enumerate() {
        let heights: Vec<f64> = (0..weft.len())
            .map(|i| {
                crossing_heights(
                    interlacing.warp_over(i, j),
                    warp.radius_mm[j],
                    weft.radius_mm[i],
                )
                .0
            })
            .collect();
        yarns.push(YarnPath {
            set: YarnSet::Warp,
            index: j,
            radius_mm: warp.radius_mm[j],
            material: warp.material[j],
            control_points: path_points(
                &heights,
                &weft_bounds,
                &weft_centres,
                periodic_warp,
                |x, z| DVec3::new(x, y, z),
            ),
            periodic: periodic_warp,
        });
    }
    for (i, &x) in weft_centres.iter().enumerate() {
        let heights: Vec<f64> = (0..warp.len())
            .map(|j| {
                crossing_heights(
                    interlacing.warp_over(i, j),
                    warp.radius_mm[j],
                    weft.radius_mm[i],
                )
                .1
            })
            .collect();
        yarns.push(YarnPath {
            set: YarnSet::Weft,
            index: i,
            radius_mm: weft.radius_mm[i],
            material: weft.material[i],
            control_points: path_points(
                &heights,
                &warp_bounds,
                &warp_centres,
                periodic_weft,
                |y, z| DVec3::new(x, y, z),
            ),
            periodic: periodic_weft,
        });
    }
    yarns
}

/// How far apart two crossings must be, in units of the sum of the radii there, for a yarn that
/// changes sides between them not to cut into the yarns it crosses. A yarn bending from `+h` to
/// `−h` over a distance `d` follows about `h cos(π s/d)`; at a crossing its curvature `h π²/d²`
/// must not exceed `1/(r_warp + r_weft)` = `1/(2h)`, which gives `d ≥ π/√2 · (r_warp + r_weft)`.
pub const CLEARANCE_PER_RADII: f64 = std::f64::consts::PI / std::f64::consts::SQRT_2;

/// One kind of geometric defect found by [`check`], with how often it occurs and the worst case.
#[derive(Clone, Debug, PartialEq)]
pub struct Defect {
    pub count: usize,
    /// The smallest ratio available/needed seen (below 1 is a defect).
    pub worst_ratio: f64,
    /// The worst case described, e.g. "warp ends 3 and 4".
    pub worst_where: String,
}

/// What [`check`] finds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CheckReport {
    /// Neighbouring threads of one set closer than the sum of their radii.
    pub overlaps: Option<Defect>,
    /// Side changes between crossings closer than [`CLEARANCE_PER_RADII`] × (sum of radii).
    pub tight_crossings: Option<Defect>,
    /// Warp ends that lie over (or under) every pick, then weft picks likewise: not held.
    pub unbound_ends: Vec<usize>,
    pub unbound_picks: Vec<usize>,
    /// The largest factor ≤ 1 by which all radii can be multiplied to remove every overlap and
    /// tight crossing.
    pub fitting_scale: f64,
}

impl CheckReport {
    /// One human-readable line per defect.
    pub fn warnings(&self) -> Vec<String> {
        let mut out = Vec::new();
        if let Some(d) = &self.overlaps {
            out.push(format!(
                "{} pair(s) of neighbouring yarns overlap (radii sum exceeds their spacing); worst: {}, spacing/radii = {:.3}",
                d.count, d.worst_where, d.worst_ratio
            ));
        }
        if let Some(d) = &self.tight_crossings {
            out.push(format!(
                "{} side change(s) between crossings are too close for round yarns to pass without cutting into the yarns they cross (need spacing ≥ {:.3} × sum of radii); worst: {}, ratio {:.3} of that",
                d.count, CLEARANCE_PER_RADII, d.worst_where, d.worst_ratio
            ));
        }
        for (set, list) in [
            ("warp end", &self.unbound_ends),
            ("weft pick", &self.unbound_picks),
        ] {
            if !list.is_empty() {
                let (noun, verb) = if list.len() == 1 {
                    (set.to_owned(), "interlaces")
                } else {
                    (format!("{set}s"), "interlace")
                };
                out.push(format!(
                    "{} {noun} never {verb} (over or under the whole cloth): {}",
                    list.len(),
                    index_list(list)
                ));
            }
        }
        if self.fitting_scale < 1.0 - 1e-9 {
            out.push(format!(
                "multiplying every radius by {:.3} would remove the overlaps",
                self.fitting_scale
            ));
        }
        out
    }
}

/// Up to eight indices, then an ellipsis.
fn index_list(list: &[usize]) -> String {
    let mut s = String::new();
    for (n, k) in list.iter().enumerate() {
        if n == 8 {
            s.push_str(", …");
            break;
        }
        if n > 0 {
            s.push_str(", ");
        }
        let _ = write!(s, "{k}");
    }
    s
}

/// Tracks the count and worst case of one kind of defect.
struct DefectTally {
    count: usize,
    worst: Option<(f64, String)>,
}

impl DefectTally {
    fn new() -> Self {
        Self {
            count: 0,
            worst: None,
        }
    }

    fn see(&mut self, ratio: f64, describe: impl FnOnce() -> String) {
        if ratio < 1.0 - 1e-9 {
            self.count += 1;
        }
        if self.worst.as_ref().is_none_or(|(w, _)| ratio < *w) {
            self.worst = Some((ratio, describe()));
        }
    }

    fn min_ratio(&self) -> f64 {
        self.worst.as_ref().map_or(f64::INFINITY, |(w, _)| *w)
    }

    fn defect(self) -> Option<Defect> {
        let count = self.count;
        self.worst
            .filter(|_| count > 0)
            .map(|(worst_ratio, worst_where)| Defect {
                count,
                worst_ratio,
                worst_where,
            })
    }
}

/// Weave-level geometric checks of a pattern fabric (see [`CheckReport`]). `periodic_*` as for
/// [`yarn_paths`]: periodic yarns are also checked across the wrap from last to first.
pub fn check(
    interlacing: &Interlacing,
    warp: &ThreadSet,
    weft: &ThreadSet,
    periodic_warp: bool,
    periodic_weft: bool,
) -> CheckReport {
    let mut overlaps = DefectTally::new();
    let mut tight = DefectTally::new();
    for (set, threads, wraps) in [
        ("warp ends", warp, periodic_weft),
        ("weft picks", weft, periodic_warp),
    ] {
        let n = threads.len();
        let pairs = if wraps && n > 1 {
            n
        } else {
            n.saturating_sub(1)
        };
        for k in 0..pairs {
            let next = (k + 1) % n;
            let gap = (threads.spacing_mm[k] + threads.spacing_mm[next]) / 2.0;
            let radii = threads.radius_mm[k] + threads.radius_mm[next];
            overlaps.see(gap / radii, || format!("{set} {k} and {next}"));
        }
    }
    // A warp end changes sides between picks i and i+1 when the matrix differs there.
    let sum = |i: usize, j: usize| warp.radius_mm[j] + weft.radius_mm[i];
    let (ends, picks) = (warp.len(), weft.len());
    let pick_pairs = if periodic_warp && picks > 1 {
        picks
    } else {
        picks.saturating_sub(1)
    };
    for j in 0..ends {
        for i in 0..pick_pairs {
            let next = (i + 1) % picks;
            if interlacing.warp_over(i, j) != interlacing.warp_over(next, j) {
                let d = (weft.spacing_mm[i] + weft.spacing_mm[next]) / 2.0;
                let need = CLEARANCE_PER_RADII * sum(i, j).max(sum(next, j));
                tight.see(d / need, || {
                    format!("warp end {j} between picks {i} and {next}")
                });
            }
        }
    }
    let end_pairs = if periodic_weft && ends > 1 {
        ends
    } else {
        ends.saturating_sub(1)
    };
    for i in 0..picks {
        for j in 0..end_pairs {
            let next = (j + 1) % ends;
            if interlacing.warp_over(i, j) != interlacing.warp_over(i, next) {
                let d = (warp.spacing_mm[j] + warp.spacing_mm[next]) / 2.0;
                let need = CLEARANCE_PER_RADII * sum(i, j).max(sum(i, next));
                tight.see(d / need, || {
                    format!("weft pick {i} between ends {j} and {next}")
                });
            }
        }
    }
    let unbound_ends = (0..ends)
        .filter(|&j| (1..picks).all(|i| interlacing.warp_over(i, j) == interlacing.warp_over(0, j)))
        .collect();
    let unbound_picks = (0..picks)
        .filter(|&i| (1..ends).all(|j| interlacing.warp_over(i, j) == interlacing.warp_over(i, 0)))
        .collect();
    let fitting_scale = overlaps.min_ratio().min(tight.min_ratio()).min(1.0);
    CheckReport {
        overlaps: overlaps.defect(),
        tight_crossings: tight.defect(),
        unbound_ends,
        unbound_picks,
        fitting_scale,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plain_twill_satin_basket_have_their_textbook_repeats() {
        let plain = Pattern::Plain.repeat_tile().unwrap();
        assert_eq!(plain.to_rows(), ["10", "01"]);
        let twill = Pattern::Twill { over: 2, under: 2 }.repeat_tile().unwrap();
        assert_eq!(twill.to_rows(), ["1001", "1100", "0110", "0011"]);
        let satin = Pattern::Satin {
            n: 5,
            step: None,
            face: SatinFace::Weft,
        }
        .repeat_tile()
        .unwrap();
        // Sateen 5 with move 2: end j interlaces on pick 2j mod 5.
        assert_eq!(
            satin.to_rows(),
            ["10000", "00010", "01000", "00001", "00100"]
        );
        let basket = Pattern::Basket { n: 2 }.repeat_tile().unwrap();
        assert_eq!(basket.to_rows(), ["1100", "1100", "0011", "0011"]);
        for tile in [&plain, &twill, &satin, &basket] {
            assert_eq!(tile.repeat(), (tile.ends(), tile.picks()));
        }
    }

    #[test]
    fn every_satin_end_and_pick_interlaces_exactly_once_per_repeat() {
        for n in [5, 7, 8, 9, 10, 11, 12] {
            let tile = Pattern::Satin {
                n,
                step: None,
                face: SatinFace::Warp,
            }
            .repeat_tile()
            .unwrap();
            for k in 0..n {
                assert_eq!(
                    (0..n).filter(|&i| !tile.warp_over(i, k)).count(),
                    1,
                    "satin {n} end {k}"
                );
                assert_eq!(
                    (0..n).filter(|&j| !tile.warp_over(k, j)).count(),
                    1,
                    "satin {n} pick {k}"
                );
            }
        }
        let err = Pattern::Satin {
            n: 6,
            step: None,
            face: SatinFace::Warp,
        }
        .repeat_tile();
        assert_eq!(err, Err(PatternError::NoSatinMove { n: 6 }));
        let err = Pattern::Satin {
            n: 5,
            step: Some(5),
            face: SatinFace::Warp,
        }
        .repeat_tile();
        assert_eq!(err, Err(PatternError::BadSatinMove { n: 5, step: 5 }));
    }

    #[test]
    fn repeat_finds_the_smallest_tile() {
        let plain = Pattern::Plain.repeat_tile().unwrap().tiled(6, 4);
        assert_eq!(plain.repeat(), (2, 2));
        let odd = Pattern::Plain.repeat_tile().unwrap().tiled(5, 4);
        assert_eq!(
            odd.repeat(),
            (5, 2),
            "5 ends of plain weave do not repeat cyclically"
        );
        assert_eq!(
            Interlacing::from_rows(&["1 0", "1"]),
            Err(PatternError::RaggedRows {
                row: 1,
                got: 1,
                expected: 2
            })
        );
        assert_eq!(
            Interlacing::from_rows(&["1x"]),
            Err(PatternError::BadCell {
                row: 0,
                column: 1,
                found: 'x'
            })
        );
    }

    #[test]
    fn crossing_yarns_touch_and_the_upper_one_is_on_top() {
        let tile = Pattern::Twill { over: 2, under: 1 }
            .repeat_tile()
            .unwrap()
            .tiled(6, 6);
        let warp = ThreadSet::uniform(6, 1.0, 0.2, 0);
        let weft = ThreadSet::uniform(6, 1.2, 0.1, 1);
        let yarns = yarn_paths(&tile, &warp, &weft, true, true);
        assert_eq!(yarns.len(), 12);
        for i in 0..6 {
            for j in 0..6 {
                let (x, y) = (1.2 * (i as f64 + 0.5), 1.0 * (j as f64 + 0.5));
                let at = |yarn: &YarnPath| {
                    yarn.control_points
                        .iter()
                        .find(|p| (p.x - x).abs() < 1e-12 && (p.y - y).abs() < 1e-12)
                        .copied()
                        .expect("a control point at every crossing")
                };
                let (pw, pf) = (at(&yarns[j]), at(&yarns[6 + i]));
                assert!(
                    ((pw.z - pf.z).abs() - 0.3).abs() < 1e-12,
                    "touching: axes r1 + r2 apart"
                );
                assert_eq!(pw.z > pf.z, tile.warp_over(i, j));
            }
        }
        // Periodic paths span the cloth: last − first is the width along the yarn.
        let warp0 = &yarns[0].control_points;
        let span = *warp0.last().unwrap() - warp0[0];
        assert!(
            (span - DVec3::new(7.2, 0.0, 0.0)).length() < 1e-12,
            "{span}"
        );
    }

    #[test]
    fn clearance_constant_separates_touching_from_cutting_for_a_cosine_path() {
        // A warp axis z(x) = h cos(π x/d) over a weft whose axis is at (0, −h), h = R/2: the
        // axes are R = r_warp + r_weft apart at x = 0. They must stay at least R apart.
        let sum_of_radii = 1.0;
        let h = sum_of_radii / 2.0;
        let closest = |d: f64| {
            (0..=20_000)
                .map(|k| {
                    let x = k as f64 / 20_000.0 * d;
                    let z = h * (std::f64::consts::PI * x / d).cos();
                    x.hypot(z + h)
                })
                .fold(f64::INFINITY, f64::min)
        };
        let limit = CLEARANCE_PER_RADII * sum_of_radii;
        assert!(closest(1.001 * limit) >= sum_of_radii - 1e-12);
        assert!(closest(0.99 * limit) < sum_of_radii - 1e-6);
    }

    #[test]
    fn check_flags_overlaps_tight_crossings_and_floats_and_finds_the_fitting_scale() {
        let plain = Pattern::Plain.repeat_tile().unwrap().tiled(4, 4);
        // Pitch 1 mm, radii 0.3 mm: side by side fine (1 ≥ 0.6), crossings need 2.22 × 0.6.
        let warp = ThreadSet::uniform(4, 1.0, 0.3, 0);
        let weft = ThreadSet::uniform(4, 1.0, 0.3, 0);
        let report = check(&plain, &warp, &weft, true, true);
        assert!(report.overlaps.is_none());
        let tight = report.tight_crossings.as_ref().unwrap();
        assert_eq!(
            tight.count, 32,
            "every end and pick changes sides at every crossing, wrap included"
        );
        let expected = 1.0 / (CLEARANCE_PER_RADII * 0.6);
        assert!((report.fitting_scale - expected).abs() < 1e-12);
        let (mut warp, mut weft) = (warp, weft);
        warp.scale_radii(report.fitting_scale);
        weft.scale_radii(report.fitting_scale);
        let fitted = check(&plain, &warp, &weft, true, true);
        assert!(fitted.tight_crossings.is_none() && fitted.overlaps.is_none());
        assert!(fitted.warnings().is_empty(), "{:?}", fitted.warnings());

        let floats = Interlacing::from_rows(&["10", "10"]).unwrap();
        let set = ThreadSet::uniform(2, 1.0, 0.1, 0);
        let report = check(&floats, &set, &set, true, true);
        assert_eq!(report.unbound_ends, [0, 1]);
        assert!(report.unbound_picks.is_empty());
    }
}
