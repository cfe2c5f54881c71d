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
//! - Each yarn has a control point at every crossing and, between crossings, points pinned to a
//!   C² design path (`Stretch`): level at the crossings, flat along a float, crossing the
//!   mid-plane between two crossings where it changes sides.
//!   The first and last points lie on the edges of the cloth, so a yarn's points span the cloth's
//!   whole width `W` and, when the pattern tiles the cloth, `last − first = W` along the yarn
//!   (see [`YarnPath::periodic`]).

use super::{Section, YarnPath, YarnSet};
use glam::DVec3;
use std::collections::HashMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use thiserror::Error;

/// Why a pattern cannot be built.
#[derive(Debug, Error, PartialEq)]
pub enum PatternError {
    /// A size is below its minimum.
    #[error("{what} must be at least {min}, got {got}")]
    TooSmall {
        /// What the size is of.
        what: &'static str,
        /// Its minimum.
        min: usize,
        /// The size given.
        got: usize,
    },
    /// A satin of `n` ends has no regular move.
    #[error("satin {n} has no regular move (a step m with 1 < m < n − 1 and gcd(m, n) = 1)")]
    NoSatinMove {
        /// Ends of the satin.
        n: usize,
    },
    /// The satin move given is not regular for `n` ends.
    #[error(
        "satin move {step} is not valid for satin {n}: need 1 < move < {n} − 1 and gcd(move, {n}) = 1"
    )]
    BadSatinMove {
        /// Ends of the satin.
        n: usize,
        /// The move given.
        step: usize,
    },
    /// A matrix row's length differs from row 0's.
    #[error("row {row} has {got} columns, expected {expected} like row 0")]
    RaggedRows {
        /// The row's index.
        row: usize,
        /// Columns it has.
        got: usize,
        /// Columns of row 0.
        expected: usize,
    },
    /// A matrix cell is neither `1` nor `0`.
    #[error("row {row}, column {column}: '{found}' is neither 1 (warp over) nor 0 (weft over)")]
    BadCell {
        /// The cell's row.
        row: usize,
        /// The cell's column.
        column: usize,
        /// The character found.
        found: char,
    },
    /// The matrix has no rows.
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

    /// Warp ends (columns) of the matrix.
    pub fn ends(&self) -> usize {
        self.ends
    }

    /// Weft picks (rows) of the matrix.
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
    Twill {
        /// Picks each end floats over.
        over: usize,
        /// Picks each end passes under.
        under: usize,
    },
    /// An `n`-end satin: every end interlaces once per `n` picks, end `j` at pick
    /// `(j · step) mod n`. `step: None` takes the smallest regular move.
    Satin {
        /// Ends (and picks) of one repeat.
        n: usize,
        /// The move between ends; `None` takes the smallest regular move.
        step: Option<usize>,
        /// Which face the floats show on.
        face: SatinFace,
    },
    /// Plain weave with `n` ends and `n` picks working together: repeat `2n × 2n`.
    Basket {
        /// Ends (and picks) working together.
        n: usize,
    },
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
    /// Width of each thread's cell across the cloth, mm.
    pub spacing_mm: Vec<f64>,
    /// Each thread's cross-section.
    pub sections: Vec<Section>,
    /// Index into the fabric's materials, per thread.
    pub material: Vec<usize>,
}

impl ThreadSet {
    /// `count` identical threads.
    pub fn uniform(count: usize, pitch_mm: f64, section: Section, material: usize) -> Self {
        Self {
            spacing_mm: vec![pitch_mm; count],
            sections: vec![section; count],
            material: vec![material; count],
        }
    }

    /// Threads in the set.
    pub fn len(&self) -> usize {
        self.spacing_mm.len()
    }

    /// The set has no threads.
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

    /// Every section scaled by `factor`.
    pub fn scale_sections(&mut self, factor: f64) {
        self.sections.iter_mut().for_each(|s| *s = s.scaled(factor));
    }

    /// Whether every thread is round.
    fn all_round(&self) -> bool {
        self.sections.iter().all(|s| s.round_radius().is_some())
    }
}

/// One yarn set seen along its own yarns: the threads, the threads they cross, and whether
/// they wrap. The warp and the weft are mirror images of each other (swap the matrix's
/// indices and which yarn is over), so every per-set computation is written once over this.
#[derive(Clone, Copy)]
struct YarnsAlong<'a> {
    set: YarnSet,
    /// The threads of this set.
    yarns: &'a ThreadSet,
    /// The threads of the other set, which this set's yarns cross in order.
    crossed: &'a ThreadSet,
    /// Whether this set's yarns span whole repeats along their length ([`yarn_paths`]).
    periodic: bool,
    /// Whether the cloth wraps across this set: its last thread neighbours its first (the
    /// other set's yarns are periodic).
    neighbours_wrap: bool,
}

impl<'a> YarnsAlong<'a> {
    /// The warp, then the weft.
    fn both(
        warp: &'a ThreadSet,
        weft: &'a ThreadSet,
        periodic_warp: bool,
        periodic_weft: bool,
    ) -> [Self; 2] {
        [
            Self {
                set: YarnSet::Warp,
                yarns: warp,
                crossed: weft,
                periodic: periodic_warp,
                neighbours_wrap: periodic_weft,
            },
            Self {
                set: YarnSet::Weft,
                yarns: weft,
                crossed: warp,
                periodic: periodic_weft,
                neighbours_wrap: periodic_warp,
            },
        ]
    }

    /// True when yarn `k` of this set lies over the `c`-th yarn it crosses.
    fn over(&self, interlacing: &Interlacing, k: usize, c: usize) -> bool {
        match self.set {
            YarnSet::Warp => interlacing.warp_over(c, k),
            YarnSet::Weft => !interlacing.warp_over(k, c),
        }
    }

    /// Heights of yarn `k`'s axis at its crossings with every yarn of the other set, in
    /// order: `±h`, `h` half the sum of the two sections' half-heights (the radii of round
    /// yarns), so that the crossing yarns touch.
    fn heights(&self, interlacing: &Interlacing, k: usize) -> Vec<f64> {
        (0..self.crossed.len())
            .map(|c| {
                let h = (self.yarns.sections[k].half_height()
                    + self.crossed.sections[c].half_height())
                    / 2.0;
                if self.over(interlacing, k, c) { h } else { -h }
            })
            .collect()
    }

    /// Yarn `k` as the reports name it (`warp end 3`).
    fn yarn_name(&self, k: usize) -> String {
        match self.set {
            YarnSet::Warp => format!("warp end {k}"),
            YarnSet::Weft => format!("weft pick {k}"),
        }
    }

    /// The other set's threads as the reports name them, plural (`picks`).
    fn crossed_plural(&self) -> &'static str {
        match self.set {
            YarnSet::Warp => "picks",
            YarnSet::Weft => "ends",
        }
    }

    /// This set's threads, plural (`warp ends`).
    fn plural(&self) -> &'static str {
        match self.set {
            YarnSet::Warp => "warp ends",
            YarnSet::Weft => "weft picks",
        }
    }

    /// The point at `along` the yarn and height `z` of this set's yarn whose axis lies at
    /// `across` (warp ends run along x at `y = across`, weft picks along y at `x = across`).
    fn point(&self, across: f64, along: f64, z: f64) -> DVec3 {
        match self.set {
            YarnSet::Warp => DVec3::new(along, across, z),
            YarnSet::Weft => DVec3::new(across, along, z),
        }
    }
}

/// Points per stretch between neighbouring crossings (besides the crossings themselves) at
/// which the path is pinned to its design shape; see [`path_points`]. Odd, so that the cell
/// boundary is one of them. Measured on WIF drafts scaled to the clearance limit: 5 points leave
/// the spline 1.3 µm into the crossing yarn, 9 points 0.024 µm (docs/weave-files.md).
const SHAPE_POINTS_PER_STRETCH: usize = 9;

/// A yarn's design path between two neighbouring crossings, `length` apart along the yarn:
/// from height `from` to `to`, level at both crossings (`z' = 0`), with the second derivatives
/// `z''` there (mm⁻¹) that the neighbouring stretches share, so that the whole path is C².
///
/// Why the curvature must be continuous: the interpolating spline through the pinned points is
/// C², so where the design path's curvature jumps (a half cosine next to a flat float) the
/// spline cannot follow, rings, and cut up to 7 µm into the crossing yarn. With `z''`
/// continuous it follows to well below a micrometre.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Stretch {
    from: f64,
    to: f64,
    from_z2: f64,
    to_z2: f64,
    length: f64,
}

impl Stretch {
    /// True when the yarn passes from over to under (or back) in this stretch.
    fn changes_sides(&self) -> bool {
        (self.from > 0.0) != (self.to > 0.0)
    }

    /// `z''` of the half cosine `m + a cos(π s)` from `from` to `to`, at the start and the end.
    fn half_cosine_z2(&self) -> (f64, f64) {
        let c = 0.5 * (self.from - self.to) * PI * PI / (self.length * self.length);
        (-c, c)
    }

    /// True when the shape is exactly the half cosine (both ends have its curvature), as
    /// between two side changes of equal length: the plain weave's path.
    fn is_half_cosine(&self) -> bool {
        let (a, b) = self.half_cosine_z2();
        let close = |x: f64, y: f64| (x - y).abs() <= 1e-12 * (1.0 + y.abs());
        close(self.from_z2, a) && close(self.to_z2, b)
    }

    /// Height a fraction `s ∈ [0, 1]` of the way along: the half cosine when the end
    /// curvatures are its own, otherwise the quintic Hermite with the given values, zero slopes
    /// and end second derivatives (a float between two floats is flat; a side change between two
    /// floats is the "smootherstep" `10s³ − 15s⁴ + 6s⁵`).
    fn height(&self, s: f64) -> f64 {
        if self.is_half_cosine() {
            return 0.5 * (self.from + self.to) + 0.5 * (self.from - self.to) * (PI * s).cos();
        }
        let (s2, s3) = (s * s, s * s * s);
        let t = 1.0 - s;
        let rise = s3 * (10.0 - 15.0 * s + 6.0 * s2);
        let l2 = self.length * self.length;
        self.from
            + (self.to - self.from) * rise
            + 0.5 * l2 * (self.from_z2 * s2 * t * t * t + self.to_z2 * s3 * t * t)
    }

    /// The end second derivatives in units of the unit shape that goes from +1 to −1 over
    /// `s ∈ [0, 1]` (the half cosine: `(−π², π²)`); invariant when every radius is scaled by one
    /// factor, which is what lets [`check`] compute one fitting scale.
    fn unit_end_z2(&self) -> (f64, f64) {
        let half = 0.5 * (self.from - self.to);
        let l2 = self.length * self.length;
        (self.from_z2 * l2 / half, self.to_z2 * l2 / half)
    }
}

/// The design stretches of one yarn from the heights at its crossings (in order) and their
/// positions along it; a periodic yarn has one more, from the last crossing to the first of the
/// next repeat (`width` further on).
///
/// `z''` at a crossing: 0 where either neighbouring stretch stays on one side (a float, or the
/// flat lead-out of an open yarn), since a float is flat; between two side changes, the half
/// cosine's value of the longer stretch (the gentler bend), so that a uniform plain weave keeps
/// its half cosine exactly.
fn stretches(heights: &[f64], centres: &[f64], width: f64, periodic: bool) -> Vec<Stretch> {
    let n = heights.len();
    let count = if periodic { n } else { n.saturating_sub(1) };
    let mut out: Vec<Stretch> = (0..count)
        .map(|k| {
            let next = (k + 1) % n;
            let wrap = if next == 0 { width } else { 0.0 };
            Stretch {
                from: heights[k],
                to: heights[next],
                from_z2: 0.0,
                to_z2: 0.0,
                length: centres[next] + wrap - centres[k],
            }
        })
        .collect();
    // Crossing k lies between stretch k − 1 (ending there) and stretch k (starting there).
    for k in 0..n {
        let before = if k > 0 {
            Some(k - 1)
        } else if periodic {
            Some(count - 1)
        } else {
            None
        };
        let after = (k < count).then_some(k);
        let (Some(b), Some(a)) = (before, after) else {
            continue;
        };
        if b == a || !(out[b].changes_sides() && out[a].changes_sides()) {
            continue;
        }
        let (end_of_before, start_of_after) =
            (out[b].half_cosine_z2().1, out[a].half_cosine_z2().0);
        let z2 = if end_of_before.abs() <= start_of_after.abs() {
            end_of_before
        } else {
            start_of_after
        };
        out[b].to_z2 = z2;
        out[a].from_z2 = z2;
    }
    out
}

/// Control points along one yarn, given the heights at its crossings (in order) and the cells
/// of the yarns it crosses; `along` places a (position along the yarn, height) in space.
///
/// Between two crossings the yarn follows its [`Stretch`], pinned at
/// [`SHAPE_POINTS_PER_STRETCH`] points, one of them the cell boundary. (Pinning only the
/// crossings and the boundary, as at first, let the interpolating spline overshoot where a float
/// meets a side change by up to 23 µm; pinning a half cosine still left 7 µm, from the jump in
/// its curvature at such a crossing; the C² stretches leave none.) A periodic yarn continues
/// across the cloth's edges to the wrapped crossing; an open one stays flat from its first and
/// last crossings to the edges.
fn path_points(
    heights: &[f64],
    boundaries: &[f64],
    centres: &[f64],
    periodic: bool,
    along: impl Fn(f64, f64) -> DVec3,
) -> Vec<DVec3> {
    let n = heights.len();
    let width = boundaries[n];
    let shapes = stretches(heights, centres, width, periodic);
    let mut points = Vec::with_capacity((SHAPE_POINTS_PER_STRETCH + 1) * (n + 1));
    // Stretch `shape` starting at crossing position `c0`, restricted to `[lo, hi]` along the
    // yarn: shape points at even fractions of each half (crossing → boundary → crossing), so
    // that the boundary `b` is always one of them.
    let stretch = |shape: &Stretch, c0: f64, b: f64, lo: f64, hi: f64| {
        let c1 = c0 + shape.length;
        let half = SHAPE_POINTS_PER_STRETCH / 2;
        let mut xs: Vec<f64> = (1..=half)
            .map(|k| c0 + (b - c0) * k as f64 / (half + 1) as f64)
            .chain(std::iter::once(b))
            .chain((1..=half).map(|k| b + (c1 - b) * k as f64 / (half + 1) as f64))
            .collect();
        xs.retain(|&x| x >= lo - 1e-12 && x <= hi + 1e-12);
        xs.into_iter()
            .map(|x| along(x, shape.height((x - c0) / shape.length)))
            .collect::<Vec<_>>()
    };
    if periodic {
        // From the last crossing, wrapped to before the cloth, to the first.
        points.extend(stretch(
            &shapes[n - 1],
            centres[n - 1] - width,
            0.0,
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
                &shapes[k],
                centres[k],
                boundaries[k + 1],
                f64::NEG_INFINITY,
                f64::INFINITY,
            ));
        }
    }
    if periodic {
        // From the last crossing to the first, wrapped to after the cloth.
        points.extend(stretch(&shapes[n - 1], centres[n - 1], width, 0.0, width));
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
    let mut yarns = Vec::with_capacity(warp.len() + weft.len());
    for set in YarnsAlong::both(warp, weft, periodic_warp, periodic_weft) {
        let (bounds, centres) = (set.crossed.boundaries_mm(), set.crossed.centres_mm());
        for (k, across) in set.yarns.centres_mm().into_iter().enumerate() {
            let heights = set.heights(interlacing, k);
            yarns.push(YarnPath {
                set: set.set,
                index: k,
                section: set.yarns.sections[k],
                material: set.yarns.material[k],
                control_points: path_points(
                    &heights,
                    &bounds,
                    &centres,
                    set.periodic,
                    |along, z| set.point(across, along, z),
                ),
                periodic: set.periodic,
            });
        }
    }
    yarns
}

/// How far apart two crossings must be, in units of the sum of the radii there, for a yarn that
/// changes sides between them along a half cosine not to cut into the yarns it crosses. A yarn
/// bending from `+h` to `−h` over a distance `d` as `h cos(π s/d)` has curvature `h π²/d²` at a
/// crossing, which must not exceed `1/(r_warp + r_weft)` = `1/(2h)`: `d ≥ π/√2 · (r_warp +
/// r_weft)`. Other stretch shapes have their own bound (`side_change_clearance`, used by
/// [`check`]).
pub const CLEARANCE_PER_RADII: f64 = PI / std::f64::consts::SQRT_2;

/// The smallest `d / (r_warp + r_weft)` at which a side change shaped like `stretch` clears both
/// yarns it crosses: the half cosine's [`CLEARANCE_PER_RADII`], otherwise found on
/// the unit shape (`h = 1`, the crossed yarns' axes at `(0, −1)` and `(d, 1)`, every point of
/// the path at least `2h` from both). A side change between two floats (the smootherstep)
/// needs 1.841, one between a float and a side change 2.291 (both measured by the unit test).
fn side_change_clearance(stretch: &Stretch) -> f64 {
    if stretch.is_half_cosine() {
        return CLEARANCE_PER_RADII;
    }
    let (z2_start, z2_end) = stretch.unit_end_z2();
    let unit = Stretch {
        from: 1.0,
        to: -1.0,
        from_z2: z2_start / 4.0,
        to_z2: z2_end / 4.0,
        length: 2.0,
    };
    // `unit` has length 2 and half-height 1, so `unit_end_z2` is unchanged; its shape
    // stretched to a length `2λ` is `(2λ s, g(s))`.
    clearance_of_unit_shape(|s| unit.height(s))
}

/// The shortest length `d` of side change `s` (its heights and unit shape, stretched to `d`)
/// at which the yarn, of section `passing`, clears both yarns it crosses: the first at the
/// stretch's start, its axis at `−from`, the second at its end, at `−to`.
///
/// Exact in the yarn's own vertical plane, where the check is decided: there the passing tube
/// is the band of its half-height about the path (its section's height lies along the path's
/// normal; off that plane the tube is thinner), and each crossed yarn, level at the crossing,
/// shows its section (width along the path, height up). On 1 000 points of the path the band's
/// normal segment must miss both sections ([`Section::line_interval`]); `d` is found by
/// bisection to 1e-9 of its value. Round yarns keep the closed-form rule
/// (`side_change_clearance`), which this reproduces (unit test).
fn side_change_need(s: &Stretch, passing: &Section, crossed: [&Section; 2]) -> f64 {
    let reach = passing.bounding_radius()
        + crossed[0]
            .bounding_radius()
            .max(crossed[1].bounding_radius());
    let (mut lo, mut hi) = (0.0, 2.0 * reach);
    while !side_change_clears(s, passing, crossed, hi) {
        hi *= 2.0;
        if hi > 1e6 * reach {
            return f64::INFINITY;
        }
    }
    while hi - lo > 1e-9 * hi {
        let mid = 0.5 * (lo + hi);
        if side_change_clears(s, passing, crossed, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    hi
}

/// Whether side change `s`, stretched to length `d`, clears both crossed sections (the test of
/// [`side_change_need`]): one pass over the path's points.
fn side_change_clears(s: &Stretch, passing: &Section, crossed: [&Section; 2], d: f64) -> bool {
    const SAMPLES: usize = 1000;
    let (u0, u1) = s.unit_end_z2();
    let half = 0.5 * (s.from - s.to);
    let band = passing.half_height();
    let shape = Stretch {
        from: s.from,
        to: s.to,
        from_z2: u0 * half / (d * d),
        to_z2: u1 * half / (d * d),
        length: d,
    };
    let centres = [(0.0, -s.from), (d, -s.to)];
    (0..=SAMPLES).all(|k| {
        let t = k as f64 / SAMPLES as f64;
        let e = 1e-6;
        let (t0, t1) = ((t - e).max(0.0), (t + e).min(1.0));
        let slope = (shape.height(t1) - shape.height(t0)) / (d * (t1 - t0));
        let (x, z) = (t * d, shape.height(t));
        // Unit normal in the (x, z) plane; the band runs ± band along it.
        let len = slope.hypot(1.0);
        let n = (-slope / len, 1.0 / len);
        centres.iter().zip(crossed).all(|(&(cx, cz), section)| {
            // Section coordinates of the crossed yarn: h up, w along the path.
            match section.line_interval((z - cz, x - cx), (n.1, n.0)) {
                // Touching (to rounding) is clear.
                Some((lo, hi)) => hi <= -band + 1e-12 * band || lo >= band - 1e-12 * band,
                None => true,
            }
        })
    })
}

/// Largest `|g''|` of a side change's unit shape (from +1 to −1 over `s ∈ [0, 1]`), by second
/// differences on a fine grid (the half cosine: π²).
fn unit_max_z2(stretch: &Stretch) -> f64 {
    const SAMPLES: usize = 2048;
    let (z2_start, z2_end) = stretch.unit_end_z2();
    let unit = Stretch {
        from: 1.0,
        to: -1.0,
        from_z2: z2_start / 4.0,
        to_z2: z2_end / 4.0,
        length: 2.0,
    };
    // The half cosine's `|g''| = π² |cos(π s)|` peaks at its ends, which the grid's second
    // differences (each `2(1 − cos πh)/(πh)²` of the true value) never reach: its maximum is
    // the end values' below, without the 6 000 cosines of the grid.
    if unit.is_half_cosine() {
        return z2_start.abs().max(z2_end.abs());
    }
    let step = 1.0 / SAMPLES as f64;
    let interior = (1..SAMPLES).map(|k| {
        let s = k as f64 * step;
        ((unit.height(s + step) - 2.0 * unit.height(s) + unit.height(s - step)) / (step * step))
            .abs()
    });
    interior
        .chain([z2_start.abs(), z2_end.abs()])
        .fold(0.0, f64::max)
}

/// Largest `|d²/ds²|` of the smootherstep `10s³ − 15s⁴ + 6s⁵` (at `s = ½ ∓ √3/6`): `10/√3`.
const SMOOTHERSTEP_MAX_Z2: f64 = 5.773_502_691_896_258;

/// Largest radius × curvature a design path may reach: a tube folds onto itself on the inside of
/// a bend at 1; 5 % is kept for the interpolating spline, which follows the design curvature to
/// about a percent, and for the tube mesh's facets.
pub const FOLD_LIMIT: f64 = 0.95;

/// The smallest `λ = d/(2h)` at which the path `(2λ s, g(s))`, `s ∈ [0, 1]` (`h = 1`, from
/// `g(0) = 1` to `g(1) = −1`), stays at least 2 from `(0, −1)` and `(2λ, 1)`, on a fine grid of
/// `s`. Each sample needs, in closed form, `(2λ s)² ≥ 4 − (z + 1)²` from the first axis and
/// `(2λ (1 − s))² ≥ 4 − (1 − z)²` from the second; the answer is the largest of these bounds.
/// One pass over the samples: a draft with thousands of distinct side changes (varied spacing)
/// costs milliseconds, where a bisection over the same samples cost 50 passes each.
fn clearance_of_unit_shape(g: impl Fn(f64) -> f64) -> f64 {
    const SAMPLES: usize = 8192;
    let needed = |along: f64, dz: f64| {
        // As close as 2 − 1e-12 counts as touching (rounding in the profile).
        let gap = 4.0 - 4e-12 - dz * dz;
        if gap <= 0.0 {
            0.0
        } else if along <= 0.0 {
            f64::INFINITY
        } else {
            gap.sqrt() / (2.0 * along)
        }
    };
    (0..=SAMPLES)
        .map(|k| {
            let s = k as f64 / SAMPLES as f64;
            let z = g(s);
            needed(s, z + 1.0).max(needed(1.0 - s, 1.0 - z))
        })
        .fold(0.0, f64::max)
}

/// One kind of geometric defect found by [`check`], with how often it occurs and the worst case.
#[derive(Clone, Debug, PartialEq)]
pub struct Defect {
    /// Places it occurs.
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
    /// Side changes between crossings closer than their shape's clearance × (sum of radii), see
    /// [`CLEARANCE_PER_RADII`].
    pub tight_crossings: Option<Defect>,
    /// Stretches whose design path bends tighter than [`FOLD_LIMIT`] / radius (the tube would
    /// fold on the inside of the bend); the ratio is the radius scale that fixes it.
    pub folds: Option<Defect>,
    /// Warp ends that lie over (or under) every pick, then weft picks likewise: not held.
    pub unbound_ends: Vec<usize>,
    /// Weft picks that lie over (or under) every end.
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
        if let Some(d) = &self.folds {
            out.push(format!(
                "{} stretch(es) between crossings bend tighter than {FOLD_LIMIT} / radius (the tube folds on the inside of the bend); worst: {}, radius × curvature {:.3}",
                d.count,
                d.worst_where,
                FOLD_LIMIT / (d.worst_ratio * d.worst_ratio)
            ));
        }
        if let Some(d) = &self.tight_crossings {
            out.push(format!(
                "{} side change(s) between crossings are too close for the yarns to pass without cutting into the yarns they cross; worst: {}, ratio {:.3} of that",
                d.count, d.worst_where, d.worst_ratio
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
                "multiplying every yarn's radius (or width and height) by {:.3} would remove the overlaps",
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
    let sets = YarnsAlong::both(warp, weft, periodic_warp, periodic_weft);
    let mut overlaps = DefectTally::new();
    for set in &sets {
        see_overlaps(set, &mut overlaps);
    }
    let mut stretches = StretchTallies::new();
    for set in &sets {
        stretches.see_set(interlacing, set);
    }
    stretches.resolve_flattened();
    let [unbound_ends, unbound_picks] = sets.map(|set| unbound(interlacing, &set));
    let StretchTallies { tight, folds, .. } = stretches;
    let fitting_scale = overlaps
        .min_ratio()
        .min(tight.min_ratio())
        .min(folds.min_ratio())
        .min(1.0);
    CheckReport {
        overlaps: overlaps.defect(),
        tight_crossings: tight.defect(),
        folds: folds.defect(),
        unbound_ends,
        unbound_picks,
        fitting_scale,
    }
}

/// Tallies every pair of neighbouring threads of `set` (across the wrap too, where the cloth
/// wraps) by spacing over the sum of their half-widths (radii).
fn see_overlaps(set: &YarnsAlong<'_>, overlaps: &mut DefectTally) {
    let threads = set.yarns;
    let n = threads.len();
    let pairs = if set.neighbours_wrap && n > 1 {
        n
    } else {
        n.saturating_sub(1)
    };
    for k in 0..pairs {
        let next = (k + 1) % n;
        let gap = (threads.spacing_mm[k] + threads.spacing_mm[next]) / 2.0;
        let radii = threads.sections[k].half_width() + threads.sections[next].half_width();
        overlaps.see(gap / radii, || format!("{} {k} and {next}", set.plural()));
    }
}

/// The yarns of `set` that lie on one side of every yarn they cross: not held.
fn unbound(interlacing: &Interlacing, set: &YarnsAlong<'_>) -> Vec<usize> {
    (0..set.yarns.len())
        .filter(|&k| {
            (1..set.crossed.len())
                .all(|c| set.over(interlacing, k, c) == set.over(interlacing, k, 0))
        })
        .collect()
}

/// The tight side changes and the folds along the yarns, over both sets.
struct StretchTallies {
    tight: DefectTally,
    folds: DefectTally,
    /// (clearance, largest |z''| of the unit shape) of a side change, by its unit shape's end
    /// curvatures: shapes repeat, so each is computed once.
    unit_shapes: HashMap<(u64, u64), (f64, f64)>,
    /// The length a side change of flattened yarns needs, by its shape, heights and sections.
    flattened: HashMap<FlattenedKey, f64>,
    /// Side changes of flattened yarns, tallied once every set is seen
    /// ([`Self::resolve_flattened`]).
    pending: Vec<FlattenedSideChange>,
}

/// A side change of a flattened yarn, waiting to be tallied.
struct FlattenedSideChange {
    stretch: Stretch,
    passing: Section,
    crossed: [Section; 2],
    /// Where it is: the yarn's set and index, and the two it passes between.
    set: YarnSet,
    yarn: usize,
    between: [usize; 2],
}

impl FlattenedSideChange {
    fn key(&self) -> FlattenedKey {
        let (a, b) = self.stretch.unit_end_z2();
        (
            [
                a.to_bits(),
                b.to_bits(),
                self.stretch.from.to_bits(),
                self.stretch.to.to_bits(),
            ],
            [
                self.passing.key(),
                self.crossed[0].key(),
                self.crossed[1].key(),
            ],
        )
    }
    fn crossed(&self) -> [&Section; 2] {
        [&self.crossed[0], &self.crossed[1]]
    }
    /// Where it is, as the report names it (`warp end 0 between picks 0 and 1`).
    fn place(&self) -> String {
        let [c, next] = self.between;
        match self.set {
            YarnSet::Warp => format!("warp end {} between picks {c} and {next}", self.yarn),
            YarnSet::Weft => format!("weft pick {} between ends {c} and {next}", self.yarn),
        }
    }
}

/// What fixes a flattened side change's need: its unit shape's end curvatures and its heights
/// (bits), and the sections of the passing and the two crossed yarns.
type FlattenedKey = ([u64; 4], [(u8, u64, u64); 3]);

impl StretchTallies {
    fn new() -> Self {
        Self {
            tight: DefectTally::new(),
            folds: DefectTally::new(),
            unit_shapes: HashMap::new(),
            flattened: HashMap::new(),
            pending: Vec::new(),
        }
    }

    /// Every stretch of every yarn of `set`, with the shape its yarn will be given
    /// (`yarn_paths` builds the same stretches): each side change needs its own clearance,
    /// and no stretch may fold its tube.
    fn see_set(&mut self, interlacing: &Interlacing, set: &YarnsAlong<'_>) {
        let (yarns, crossed) = (set.yarns, set.crossed);
        let centres = crossed.centres_mm();
        let width = crossed.spacing_mm.iter().sum::<f64>();
        let sum = |k: usize, c: usize| {
            yarns.sections[k].bounding_radius() + crossed.sections[c].bounding_radius()
        };
        let round = yarns.all_round() && crossed.all_round();
        for k in 0..yarns.len() {
            let heights = set.heights(interlacing, k);
            let shapes = stretches(&heights, &centres, width, set.periodic);
            // The bend lies in the plane of the yarn's height.
            let radius = yarns.sections[k].half_height();
            for (c, s) in shapes.iter().enumerate() {
                let next = (c + 1) % crossed.len();
                let describe = || {
                    format!(
                        "{} between {} {c} and {next}",
                        set.yarn_name(k),
                        set.crossed_plural()
                    )
                };
                if !s.changes_sides() {
                    self.see_fold(s, radius, 0.0, &describe);
                    continue;
                }
                let (factor, unit_max) = self.unit_shape(s);
                self.see_fold(s, radius, unit_max, &describe);
                if round {
                    let need = factor * sum(k, c).max(sum(k, next));
                    self.tight.see(s.length / need, || {
                        format!("{} (needs {factor:.3} × sum of radii)", describe())
                    });
                } else {
                    self.pending.push(FlattenedSideChange {
                        stretch: *s,
                        passing: yarns.sections[k],
                        crossed: [crossed.sections[c], crossed.sections[next]],
                        set: set.set,
                        yarn: k,
                        between: [c, next],
                    });
                }
            }
        }
    }

    /// Tallies the side changes of flattened yarns. The fit needs only the worst ratio, and
    /// only where it is below 1, so each is first tested at its own length (one pass; cached by
    /// shape, sections and length, since a regular weave repeats them), and the length it
    /// needs (a bisection of ~30 passes) is found only for the failing ones that could be the
    /// worst: a failing one that clears at its length over the worst ratio so far is not.
    fn resolve_flattened(&mut self) {
        let pending = std::mem::take(&mut self.pending);
        let mut clears_at: HashMap<(FlattenedKey, u64), bool> = HashMap::new();
        let mut failing = Vec::new();
        for p in &pending {
            let key = (p.key(), p.stretch.length.to_bits());
            let clear = *clears_at.entry(key).or_insert_with(|| {
                side_change_clears(&p.stretch, &p.passing, p.crossed(), p.stretch.length)
            });
            if !clear {
                failing.push(p);
            }
        }
        let mut worst = f64::INFINITY;
        let mut at_least_worst: std::collections::HashSet<(FlattenedKey, u64)> =
            std::collections::HashSet::new();
        for p in failing {
            let key = p.key();
            let measured = self.flattened.get(&key).copied();
            // Once a side change clears at the worst ratio so far, it does at every later (lower)
            // one: its repeats need no new pass.
            let place = (key, p.stretch.length.to_bits());
            let could_be_worst = measured.is_some()
                || worst.is_infinite()
                || (!at_least_worst.contains(&place)
                    && !side_change_clears(
                        &p.stretch,
                        &p.passing,
                        p.crossed(),
                        p.stretch.length / worst,
                    ));
            let ratio = if could_be_worst {
                // A repeat of one already measured, or measured now.
                let need = measured.unwrap_or_else(|| {
                    let need = side_change_need(&p.stretch, &p.passing, p.crossed());
                    self.flattened.insert(place.0, need);
                    need
                });
                p.stretch.length / need
            } else {
                // At least the worst so far, and below 1: counted, not the worst.
                at_least_worst.insert(place);
                worst
            };
            worst = worst.min(ratio);
            let need = p.stretch.length / ratio;
            self.tight.see(ratio.min(1.0 - 1e-6), || {
                format!("{} (needs {need:.4} mm between the crossings)", p.place())
            });
        }
    }

    /// (clearance, largest |z''| of the unit shape) of the side change `s`.
    fn unit_shape(&mut self, s: &Stretch) -> (f64, f64) {
        let (a, b) = s.unit_end_z2();
        *self
            .unit_shapes
            .entry((a.to_bits(), b.to_bits()))
            .or_insert_with(|| (side_change_clearance(s), unit_max_z2(s)))
    }

    /// Tallies the scale of the radii at which a yarn of radius `r` bends at FOLD_LIMIT / r on
    /// stretch `s`: `r` and the heights both scale, so `r |z''|` goes with the scale squared.
    fn see_fold(&mut self, s: &Stretch, r: f64, unit_max: f64, describe: &dyn Fn() -> String) {
        let max_z2 = if s.changes_sides() {
            0.5 * (s.from - s.to).abs() * unit_max / (s.length * s.length)
        } else {
            (s.to - s.from).abs() * SMOOTHERSTEP_MAX_Z2 / (s.length * s.length)
        };
        let bend = r * max_z2;
        if bend > 0.0 {
            self.folds.see((FOLD_LIMIT / bend).sqrt(), describe);
        }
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
        let warp = ThreadSet::uniform(6, 1.0, Section::circle(0.2), 0);
        let weft = ThreadSet::uniform(6, 1.2, Section::circle(0.1), 1);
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

    /// The closed form gives what a bisection on the same samples gives (the method it
    /// replaced, 50 passes over the profile per shape), on shapes from gentle to sharp.
    #[test]
    fn the_flattened_rule_reproduces_the_round_clearance() {
        // Round yarns through the band-and-section test need what the closed form says: the
        // band of half-height r about the path must miss a circle of r, which is the path
        // staying 2r from the crossed axis (to the band's sampling).
        for (a, b) in [(-PI * PI, PI * PI), (0.0, 0.0), (0.0, PI * PI)] {
            let r = 0.2;
            let shape = Stretch {
                from: r,
                to: -r,
                from_z2: a * r / 1.0,
                to_z2: b * r / 1.0,
                length: 1.0,
            };
            let round = Section::circle(r);
            let need = side_change_need(&shape, &round, [&round, &round]);
            let closed = side_change_clearance(&shape) * 2.0 * r;
            assert!(
                (need - closed).abs() < 2e-3 * closed,
                "ends {a}, {b}: band test {need} mm, closed form {closed} mm"
            );
        }
        // A lens passes a lens more closely than round yarns of its width would.
        let lens = Section::Lens {
            width_mm: 0.45,
            height_mm: 0.12,
        };
        let half_cosine = Stretch {
            from: 0.06,
            to: -0.06,
            from_z2: -PI * PI * 0.06 / 0.25,
            to_z2: PI * PI * 0.06 / 0.25,
            length: 0.5,
        };
        let need = side_change_need(&half_cosine, &lens, [&lens, &lens]);
        assert!(need < CLEARANCE_PER_RADII * 0.45, "{need}");
        assert!(
            need > 0.45,
            "{need}: the crossed lenses alone are 0.45 wide"
        );
    }

    #[test]
    fn the_clearance_in_closed_form_equals_the_bisection_s() {
        fn bisection(g: impl Fn(f64) -> f64) -> f64 {
            let profile: Vec<(f64, f64)> = (0..=8192)
                .map(|k| (k as f64 / 8192.0, g(k as f64 / 8192.0)))
                .collect();
            let clears = |lambda: f64| {
                let d = 2.0 * lambda;
                profile.iter().all(|&(s, z)| {
                    let x = d * s;
                    x.hypot(z + 1.0) >= 2.0 - 1e-12 && (d - x).hypot(1.0 - z) >= 2.0 - 1e-12
                })
            };
            let (mut lo, mut hi) = (0.0, 4.0);
            while !clears(hi) {
                hi *= 2.0;
            }
            for _ in 0..48 {
                let mid = 0.5 * (lo + hi);
                if clears(mid) { hi = mid } else { lo = mid }
            }
            hi
        }
        for (a, b) in [
            (0.0, 0.0),
            (0.0, 9.87),
            (-9.87, 9.87),
            (-3.0, 20.0),
            (-40.0, 0.5),
        ] {
            let unit = Stretch {
                from: 1.0,
                to: -1.0,
                from_z2: a / 4.0,
                to_z2: b / 4.0,
                length: 2.0,
            };
            let (closed, bisected) = (
                clearance_of_unit_shape(|s| unit.height(s)),
                bisection(|s| unit.height(s)),
            );
            // Equal within the bisection's 1e-12 on the distance, amplified by the root.
            assert!(
                (closed - bisected).abs() < 1e-8,
                "({a}, {b}): {closed} vs {bisected}"
            );
        }
    }

    #[test]
    fn the_clearance_recovers_the_half_cosine_s_and_finds_the_quintic_ones() {
        let cosine = clearance_of_unit_shape(|s| (PI * s).cos());
        assert!((cosine - CLEARANCE_PER_RADII).abs() < 1e-5, "{cosine}");
        let between_floats = Stretch {
            from: 0.2,
            to: -0.2,
            from_z2: 0.0,
            to_z2: 0.0,
            length: 1.0,
        };
        let lambda = side_change_clearance(&between_floats);
        assert!((lambda - 1.8407).abs() < 1e-3, "smootherstep: {lambda}");
        // Float before, side change after: z'' 0 at the start, the half cosine's at the end.
        let mut float_then_change = between_floats;
        float_then_change.to_z2 = float_then_change.half_cosine_z2().1;
        let lambda = side_change_clearance(&float_then_change);
        assert!((lambda - 2.2910).abs() < 1e-3, "{lambda}");
        // The same shape at another scale needs the same clearance (the fitting scale relies
        // on it).
        let scaled = Stretch {
            from: 0.06,
            to: -0.06,
            from_z2: 0.0,
            to_z2: 0.3 * float_then_change.to_z2,
            length: 1.0,
        };
        assert!((side_change_clearance(&scaled) - lambda).abs() < 1e-9);
    }

    #[test]
    fn the_half_cosine_s_largest_curvature_is_pi_squared_and_at_least_the_grid_s() {
        let half_cosine = |length: f64| {
            let mut s = Stretch {
                from: 0.15,
                to: -0.15,
                from_z2: 0.0,
                to_z2: 0.0,
                length,
            };
            (s.from_z2, s.to_z2) = s.half_cosine_z2();
            s
        };
        for length in [0.3, 1.0, 2.7] {
            let stretch = half_cosine(length);
            let max = unit_max_z2(&stretch);
            assert!((max - PI * PI).abs() < 1e-9 * PI * PI, "{length}: {max}");
            // The grid the shortcut skips stays below it.
            let step = 1.0 / 2048.0;
            let grid = (1..2048)
                .map(|k| {
                    let g = |s: f64| (PI * s).cos();
                    let s = k as f64 * step;
                    ((g(s + step) - 2.0 * g(s) + g(s - step)) / (step * step)).abs()
                })
                .fold(0.0, f64::max);
            assert!(grid < max, "{grid} ≥ {max}");
        }
    }

    #[test]
    fn design_path_is_level_at_crossings_with_continuous_curvature() {
        // 2/2 twill heights with one float (+ +) next to side changes, and a plain stretch
        // (+ − +) in an open yarn.
        let heights = [0.2, 0.2, -0.2, 0.2, -0.2, -0.2];
        let centres: Vec<f64> = (0..6).map(|k| k as f64 + 0.5).collect();
        for periodic in [false, true] {
            let shapes = stretches(&heights, &centres, 6.0, periodic);
            assert_eq!(shapes.len(), if periodic { 6 } else { 5 });
            for (k, s) in shapes.iter().enumerate() {
                let z = |t: f64| s.height(t);
                assert!((z(0.0) - s.from).abs() < 1e-15 && (z(1.0) - s.to).abs() < 1e-15);
                let e = 1e-4;
                // Slopes 0 and second derivatives as declared, at both ends (per s², so × L²).
                for (t, z2) in [(0.0, s.from_z2), (1.0, s.to_z2)] {
                    let (a, b) = if t == 0.0 { (t, t + e) } else { (t - e, t) };
                    assert!(((z(b) - z(a)) / e).abs() < 1e-3, "stretch {k}: slope");
                    let c = if t == 0.0 { t + e } else { t - e };
                    let second = (z(c + e) - 2.0 * z(c) + z(c - e)) / (e * e);
                    let want = z2 * s.length * s.length;
                    assert!(
                        (second - want).abs() < 1e-2 * (1.0 + want.abs()),
                        "stretch {k}"
                    );
                }
                // Neighbours agree on the crossing's z''.
                if let Some(next) = shapes.get(k + 1) {
                    assert_eq!(s.to_z2, next.from_z2);
                }
            }
            // The float's ends are level (z'' = 0); crossings 2 and 3, each between two side
            // changes, have the half cosine's curvature (bending towards the mid-plane), so the
            // stretch between them is the half cosine exactly.
            assert_eq!(shapes[0].to_z2, 0.0);
            assert!(shapes[2].from_z2 > 0.0 && shapes[3].from_z2 < 0.0);
            assert!(shapes[2].is_half_cosine());
            assert!(!shapes[1].is_half_cosine() && !shapes[0].changes_sides());
        }
        let plain = stretches(&[0.2, -0.2], &[0.5, 1.5], 2.0, true);
        assert!(plain.iter().all(Stretch::is_half_cosine));
    }

    #[test]
    fn check_flags_overlaps_tight_crossings_and_floats_and_finds_the_fitting_scale() {
        let plain = Pattern::Plain.repeat_tile().unwrap().tiled(4, 4);
        // Pitch 1 mm, radii 0.3 mm: side by side fine (1 ≥ 0.6), crossings need 2.22 × 0.6.
        let warp = ThreadSet::uniform(4, 1.0, Section::circle(0.3), 0);
        let weft = ThreadSet::uniform(4, 1.0, Section::circle(0.3), 0);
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
        warp.scale_sections(report.fitting_scale);
        weft.scale_sections(report.fitting_scale);
        let fitted = check(&plain, &warp, &weft, true, true);
        assert!(fitted.tight_crossings.is_none() && fitted.overlaps.is_none());
        assert!(fitted.warnings().is_empty(), "{:?}", fitted.warnings());

        let floats = Interlacing::from_rows(&["10", "10"]).unwrap();
        let set = ThreadSet::uniform(2, 1.0, Section::circle(0.1), 0);
        let report = check(&floats, &set, &set, true, true);
        assert_eq!(report.unbound_ends, [0, 1]);
        assert!(report.unbound_picks.is_empty());
    }
}
