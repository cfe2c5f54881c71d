//! WIF 1.1 drafts (Weaving Information File, 20 April 1997): an INI-style text file with the
//! loom set-up. This module reads one into a [`Draft`] — the drawdown as an [`Interlacing`],
//! per-thread colours, spacing and thickness in mm — and turns a draft into a [`Fabric`].
//!
//! What is read: `[WEAVING]` (Shafts, Treadles, Rising Shed), `[WARP]`/`[WEFT]` (Threads, Color,
//! Spacing, Thickness, Units), `[COLOR PALETTE]` (Range), `[COLOR TABLE]`, `[THREADING]`, and
//! either `[LIFTPLAN]` or `[TIEUP]` with `[TREADLING]`, plus the per-thread `[WARP COLORS]`,
//! `[WEFT COLORS]`, `[WARP SPACING]`, `[WEFT SPACING]`, `[WARP THICKNESS]`, `[WEFT THICKNESS]`.
//! Section names and keys are case-insensitive; other sections are ignored; a missing or empty
//! per-thread entry takes the set's default, and shaft, treadle or thread `0` means "none".
//!
//! Drawdown: warp end `j` is lifted on pick `i` when one of its shafts is among the shafts raised
//! on that pick (the lift plan's, or the union of the tie-ups of the pick's treadles). With a
//! rising shed a lifted end lies over the pick; with a sinking shed the listed shafts sink, so
//! an end that is *not* among them lies over.
//!
//! Thickness larger than spacing is common, since drafting programs give the yarn's free
//! diameter while in cloth it flattens: [`to_fabric`] gives the threads the sections of the
//! packing rule ([`packing`](super::packing): round where round yarns fit, else lenses of the
//! yarn's area no wider than the spacing, scaled together until the crossings clear) and says
//! what it did in a warning.

use super::limits::{MAX_CROSSINGS, MAX_SHAFTS, MAX_THREAD_LENGTH_MM, MAX_THREADS_PER_SET};
use super::pattern::{self, Interlacing, ThreadSet};
use super::{Fabric, Material, Section as YarnSection, YarnSet};
use std::collections::{BTreeMap, BTreeSet};
use thiserror::Error;

/// A defect in a draft: where (line, section and key) and what.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("{place}: {message}")]
pub struct WifError {
    /// 1-based line of the offending entry or section, when there is one.
    pub line: Option<usize>,
    /// `[SECTION]` or `[SECTION] key`.
    pub place: String,
    /// What is wrong.
    pub message: String,
}

/// One thread set of a draft, per thread.
#[derive(Clone, Debug, PartialEq)]
pub struct Threads {
    /// Width of each thread's cell across the cloth, mm.
    pub spacing_mm: Vec<f64>,
    /// The yarn's diameter as the draft gives it (the spacing where it gives none).
    pub thickness_mm: Vec<f64>,
    /// Index into [`Draft::colours`], `None` where the draft gives no colour.
    pub colour: Vec<Option<usize>>,
}

/// A WIF draft, decoded.
///
/// It keeps the threading and the lifts as the file gives them, and makes the drawdown
/// ([`Draft::interlacing`]) when asked: parsing costs time in proportion to the file's text,
/// the drawdown in proportion to the crossings (up to `limits::MAX_CROSSINGS`, a million), and
/// what only reads a draft's threads and colours never pays for the second.
#[derive(Clone, Debug, PartialEq)]
pub struct Draft {
    /// The draft's title, where it gives one.
    pub title: Option<String>,
    /// Each warp end's shafts (1-based end → shafts).
    threading: BTreeMap<usize, Vec<usize>>,
    /// The shafts raised on each pick (1-based pick → shafts).
    lifts: BTreeMap<usize, BTreeSet<usize>>,
    /// The draft's `RISING SHED` flag: whether a raised shaft lifts the warp over the weft.
    pub rising_shed: bool,
    /// The warp ends.
    pub warp: Threads,
    /// The weft picks.
    pub weft: Threads,
    /// Colour table, index → RGB in [0, 1] (the palette range mapped to [0, 1]).
    pub colours: BTreeMap<usize, [f64; 3]>,
    /// Defaults the importer had to choose (no spacing, no thickness given).
    pub warnings: Vec<String>,
}

/// The optics of a draft's threads (what WIF does not carry): one set for every colour, what
/// differs for some palette colours, and what differs for ranges of threads (a range wins over
/// its threads' colour; of two ranges, the later one).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WifOptics {
    /// Every colour's optics, unless overridden.
    pub base: ColourOptics,
    /// Optics by palette colour number (the draft's `[COLOR TABLE]` key).
    pub per_colour: BTreeMap<usize, ColourOptics>,
    /// Optics by thread range.
    pub ranges: Vec<ThreadOptics>,
}

/// The optics of warp or weft threads `first..=last` (numbered from 1, as in the draft).
#[derive(Clone, Debug, PartialEq)]
pub struct ThreadOptics {
    /// Which set.
    pub set: YarnSet,
    /// First thread, from 1.
    pub first: usize,
    /// Last thread, included.
    pub last: usize,
    /// Their optics.
    pub optics: ColourOptics,
}

impl WifOptics {
    /// The optics of thread `index` (from 0) of `set`, of palette colour `colour`, and which
    /// override it comes from (`None`: the colour's or the base), to tell materials apart.
    fn of(
        &self,
        set: YarnSet,
        index: usize,
        colour: Option<usize>,
    ) -> (&ColourOptics, Option<usize>) {
        let n = index + 1;
        if let Some((i, r)) = self
            .ranges
            .iter()
            .enumerate()
            .rev()
            .find(|(_, r)| r.set == set && (r.first..=r.last).contains(&n))
        {
            return (&r.optics, Some(i));
        }
        let optics = colour
            .and_then(|k| self.per_colour.get(&k))
            .unwrap_or(&self.base);
        (optics, None)
    }
}

/// Material parameters WIF does not carry, for one colour or range of a draft.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourOptics {
    /// Extinction τ of every colour's medium, 1/mm.
    pub tau_per_mm: f64,
    /// Phong K_d as a fraction of the colour (linear RGB).
    pub kd_fraction: f64,
    /// Phong glossy coefficient.
    pub ks: f64,
    /// Phong exponent.
    pub phong_exponent: f64,
    /// Henyey–Greenstein asymmetry g.
    pub hg_g: f64,
    /// Refractive index; `None` is the index-matched boundary.
    pub ior: Option<f64>,
}

impl Default for ColourOptics {
    /// τ = 5/mm gives a 0.2–0.5 mm yarn an optical thickness of 2–5: translucent at its edges,
    /// opaque through its middle, like spun cotton or wool; a weak, broad gloss.
    fn default() -> Self {
        Self {
            tau_per_mm: 5.0,
            kd_fraction: 0.1,
            ks: 0.04,
            phong_exponent: 10.0,
            hg_g: 0.0,
            ior: None,
        }
    }
}

/// Where no spacing is given at all: 25 threads per inch, a common handweaving sett.
const DEFAULT_SPACING_MM: f64 = 25.4 / 25.0;

/// The albedo of threads the draft gives no colour: undyed, off-white.
const UNDYED_LINEAR_RGB: [f64; 3] = [0.7, 0.68, 0.62];

/// The sections, in the file's order, found by lower-case name. Sections and keys are kept as
/// borrowed slices of the text, so a line costs a scan and a push, not an allocation and a
/// hash: the drafts people share have thousands of lines. The names are in a B-tree, not a
/// hash map, so that a draft takes the same path through the parser on every run (what the
/// fuzzer's stability measures).
struct Ini<'a> {
    sections: Vec<Section<'a>>,
    by_name: BTreeMap<String, usize>,
}

struct Section<'a> {
    /// As written, for messages.
    name: &'a str,
    line: usize,
    /// The `key=value` lines, in the file's order; keys as written (trimmed). A later
    /// duplicate of a key replaces an earlier one.
    entries: Vec<Entry<'a>>,
    /// Lines that are not `key=value`: only an error if the section is one we read.
    stray_line: Option<usize>,
}

#[derive(Clone, Copy)]
struct Entry<'a> {
    key: &'a str,
    value: &'a str,
    line: usize,
}

impl<'a> Ini<'a> {
    fn parse(text: &'a str) -> Self {
        let mut ini = Ini {
            sections: Vec::new(),
            by_name: BTreeMap::new(),
        };
        let mut current: Option<usize> = None;
        for (n, raw) in text.lines().enumerate() {
            let line = n + 1;
            let trimmed = raw.trim().trim_start_matches('\u{feff}');
            if trimmed.is_empty() || trimmed.starts_with(';') {
                continue;
            }
            if let Some(name) = trimmed.strip_prefix('[').and_then(|t| t.strip_suffix(']')) {
                let name = name.trim();
                let next = ini.sections.len();
                let index = *ini.by_name.entry(name.to_ascii_lowercase()).or_insert(next);
                if index == next {
                    ini.sections.push(Section {
                        name,
                        line,
                        entries: Vec::new(),
                        stray_line: None,
                    });
                }
                current = Some(index);
                continue;
            }
            let Some(section) = current.map(|i| &mut ini.sections[i]) else {
                continue; // text before the first section: not part of any
            };
            match trimmed.split_once('=') {
                Some((key, value)) => section.entries.push(Entry {
                    key: key.trim(),
                    value: value.trim(),
                    line,
                }),
                None => {
                    section.stray_line.get_or_insert(line);
                }
            }
        }
        ini
    }

    /// The section, if present; an error if it has lines that are not `key=value`.
    fn section(&self, name: &str) -> Result<Option<&Section<'a>>, WifError> {
        match self.by_name.get(name).map(|&i| &self.sections[i]) {
            Some(s) => match s.stray_line {
                Some(line) => Err(WifError {
                    line: Some(line),
                    place: format!("[{}]", s.name),
                    message: "expected key=value".into(),
                }),
                None => Ok(Some(s)),
            },
            None => Ok(None),
        }
    }

    fn require(&self, name: &str, why: &str) -> Result<&Section<'a>, WifError> {
        self.section(name)?.ok_or_else(|| WifError {
            line: None,
            place: format!("[{}]", name.to_ascii_uppercase()),
            message: format!("missing section: {why}"),
        })
    }
}

impl<'a> Section<'a> {
    /// The value and line of `key` (any ASCII case), the last if it is given twice. For the
    /// few named keys of a section; numbered entries are read by [`Self::numbered`].
    fn get(&self, key: &str) -> Option<(&'a str, usize)> {
        self.entries
            .iter()
            .rev()
            .find(|e| e.key.eq_ignore_ascii_case(key))
            .map(|e| (e.value, e.line))
    }

    fn error(&self, key: &str, line: Option<usize>, message: String) -> WifError {
        WifError {
            line: line.or(Some(self.line)),
            place: format!("[{}] {key}", self.name),
            message,
        }
    }

    /// A value parsed by `parse` (`None` for an absent or empty entry).
    fn parsed<T>(
        &self,
        key: &str,
        parse: impl Fn(&str) -> Result<T, String>,
    ) -> Result<Option<T>, WifError> {
        match self.get(key) {
            Some(("", _)) => Ok(None),
            Some((v, line)) => parse(v)
                .map(Some)
                .map_err(|m| self.error(key, Some(line), m)),
            None => Ok(None),
        }
    }

    /// Entries whose keys are thread, pick or treadle numbers `1..=count`, parsed. Empty values
    /// are left out (they mean "the default"), as are empty or `0` entries past `count`.
    fn numbered<T>(
        &self,
        count: usize,
        what: &str,
        parse: impl Fn(&str) -> Result<T, String>,
    ) -> Result<BTreeMap<usize, T>, WifError> {
        Ok(self
            .numbered_at(count, what, parse)?
            .into_iter()
            .map(|(k, (value, _))| (k, value))
            .collect())
    }

    /// [`Self::numbered`], each value with the line it was read from.
    fn numbered_at<T>(
        &self,
        count: usize,
        what: &str,
        parse: impl Fn(&str) -> Result<T, String>,
    ) -> Result<BTreeMap<usize, (T, usize)>, WifError> {
        // The last entry of each number (a later duplicate replaces an earlier one), checked in
        // the file's order: the first bad entry is the one named, on every run.
        let numbers: Vec<Option<usize>> = self.entries.iter().map(|e| e.key.parse().ok()).collect();
        let mut last_of: BTreeMap<usize, usize> = BTreeMap::new();
        for (i, k) in numbers.iter().enumerate() {
            if let Some(k) = *k {
                last_of.insert(k, i);
            }
        }
        let mut out = BTreeMap::new();
        for (i, (&Entry { key, value, line }, k)) in self.entries.iter().zip(&numbers).enumerate() {
            let Some(k) = *k else {
                return Err(self.error(key, Some(line), format!("expected a {what} number")));
            };
            if last_of[&k] != i {
                continue;
            }
            // Drafting programs write "none" entries past the last thread ("5=0" with
            // Threads=4): harmless, skipped. Anything else past the end is an inconsistency.
            let says_nothing = value.split(',').all(|v| matches!(v.trim(), "" | "0"));
            if k > count && says_nothing {
                continue;
            }
            if k == 0 || k > count {
                return Err(self.error(
                    key,
                    Some(line),
                    format!("{what} {k} is outside 1..={count}"),
                ));
            }
            if !value.is_empty() {
                let parsed = parse(value).map_err(|m| self.error(key, Some(line), m))?;
                out.insert(k, (parsed, line));
            }
        }
        Ok(out)
    }
}

fn parse_bool(v: &str) -> Result<bool, String> {
    match v.to_ascii_lowercase().as_str() {
        "true" | "yes" | "on" | "1" => Ok(true),
        "false" | "no" | "off" | "0" => Ok(false),
        _ => Err(format!("expected true or false, got {v:?}")),
    }
}

fn parse_count(v: &str) -> Result<usize, String> {
    v.parse()
        .map_err(|_| format!("expected a whole number, got {v:?}"))
}

/// A whole number of at most `max` (one of [`limits`](super::limits)' bounds), refused before
/// anything is allocated for it.
fn parse_count_at_most(max: usize) -> impl Fn(&str) -> Result<usize, String> {
    move |v| {
        let n = parse_count(v)?;
        if n > max {
            Err(format!("{n} is more than weavelight reads (at most {max})"))
        } else {
            Ok(n)
        }
    }
}

fn parse_positive(v: &str) -> Result<f64, String> {
    match v.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        Ok(x) => Err(format!("must be a positive length, got {x}")),
        Err(_) => Err(format!("expected a number, got {v:?}")),
    }
}

/// A comma-separated list of numbers; `0` entries ("none") are dropped.
fn parse_list(v: &str) -> Result<Vec<usize>, String> {
    v.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|s| {
            s.parse::<usize>()
                .map_err(|_| format!("expected numbers, got {s:?}"))
        })
        .filter(|r| !matches!(r, Ok(0)))
        .collect()
}

/// Millimetres per unit.
fn parse_units(v: &str) -> Result<f64, String> {
    let u = v.to_ascii_lowercase();
    if u.starts_with("decipoint") {
        Ok(25.4 / 720.0)
    } else if u.starts_with("inch") || u == "in" {
        Ok(25.4)
    } else if u.starts_with("centimet") || u == "cm" {
        Ok(10.0)
    } else if u.starts_with("millimet") || u == "mm" {
        Ok(1.0)
    } else {
        Err(format!(
            "unknown unit {v:?} (WIF allows Decipoints, Inches, Centimeters)"
        ))
    }
}

/// Checks every number in `lists` is within `1..=limit` (when the loom's size is given).
fn within(
    section: &Section,
    lists: &BTreeMap<usize, Vec<usize>>,
    what: &str,
    limit: Option<(usize, &str)>,
) -> Result<(), WifError> {
    // Without the loom's own count, weavelight's bound: a shaft number sizes the drawdown's
    // tables, so an absurd one must not reach them.
    let bound = limit.map_or(MAX_SHAFTS, |(n, _)| n);
    for (k, list) in lists {
        if let Some(&bad) = list.iter().find(|&&x| x > bound) {
            let line = section.get(&k.to_string()).map(|(_, l)| l);
            let message = match limit {
                Some((n, key)) => format!("{what} {bad} does not exist: the loom has {key}={n}"),
                None => format!(
                    "{what} {bad} is more than weavelight reads (at most {MAX_SHAFTS} {what}s)"
                ),
            };
            return Err(section.error(&k.to_string(), line, message));
        }
    }
    Ok(())
}

/// Decodes a draft from the file's text.
pub fn parse(text: &str) -> Result<Draft, WifError> {
    let ini = Ini::parse(text);
    ini.require("wif", "every WIF file starts with [WIF]")?;
    ini.require("contents", "WIF requires a [CONTENTS] section")?;
    let mut warnings = Vec::new();

    let weaving = ini.section("weaving")?;
    let get_count =
        |key| weaving.map_or(Ok(None), |s| s.parsed(key, parse_count_at_most(MAX_SHAFTS)));
    let shafts = get_count("shafts")?;
    let treadles = get_count("treadles")?;
    let rising_shed = weaving
        .map_or(Ok(None), |s| s.parsed("rising shed", parse_bool))?
        .unwrap_or(true);

    let (colours, has_colour_table) = colour_table(&ini)?;

    let warp = threads(&ini, "warp", &colours, has_colour_table, &mut warnings)?;
    let weft = threads(&ini, "weft", &colours, has_colour_table, &mut warnings)?;
    let (ends, picks) = (warp.spacing_mm.len(), weft.spacing_mm.len());
    // Each set's count is bounded; their product is what the drawdown and yarn paths are made of.
    if ends * picks > MAX_CROSSINGS {
        let weft_section = ini.section("weft")?;
        return Err(WifError {
            line: weft_section
                .and_then(|s| s.get("threads"))
                .map(|(_, line)| line),
            place: "[WEFT] Threads".into(),
            message: format!(
                "{ends} ends × {picks} picks = {} crossings: more than weavelight weaves (at most {MAX_CROSSINGS})",
                ends * picks
            ),
        });
    }

    let shaft_limit = shafts.map(|n| (n, "Shafts"));
    let threading = match ini.section("threading")? {
        Some(s) => {
            let t = s.numbered(ends, "warp thread", parse_list)?;
            within(s, &t, "shaft", shaft_limit)?;
            t
        }
        None => BTreeMap::new(),
    };
    let lifts = lift_plan(&ini, picks, shaft_limit, treadles.map(|n| (n, "Treadles")))?;
    if threading.is_empty() {
        warnings.push(
            "no [THREADING]: no warp end is on a shaft, so the weft lies over every end".into(),
        );
    }

    let title = ini
        .section("text")?
        .and_then(|s| s.get("title"))
        .map(|(t, _)| t.to_owned());
    Ok(Draft {
        title,
        threading,
        lifts,
        rising_shed,
        warp,
        weft,
        colours,
        warnings,
    })
}

/// The draft's colour table, each colour scaled from the palette's range to [0, 1], and
/// whether the draft has a table at all.
fn colour_table(ini: &Ini) -> Result<(BTreeMap<usize, [f64; 3]>, bool), WifError> {
    let palette = ini.section("color palette")?;
    let range = match palette.and_then(|p| p.get("range").map(|r| (p, r))) {
        Some((p, (v, line))) => {
            let bounds: Vec<f64> = v.split(',').filter_map(|x| x.trim().parse().ok()).collect();
            match bounds[..] {
                [lo, hi] if lo < hi => (lo, hi),
                _ => {
                    return Err(p.error(
                        "Range",
                        Some(line),
                        format!("expected low,high with low < high, got {v:?}"),
                    ));
                }
            }
        }
        None => (0.0, 255.0),
    };
    let colours = match ini.section("color table")? {
        Some(table) => table.numbered(usize::MAX, "colour", |v| {
            let rgb: Vec<f64> = v
                .split(',')
                .map(|c| {
                    c.trim()
                        .parse::<f64>()
                        .map_err(|_| format!("expected r,g,b numbers, got {v:?}"))
                })
                .collect::<Result<_, _>>()?;
            let [r, g, b] = rgb[..] else {
                return Err(format!("expected three numbers r,g,b, got {v:?}"));
            };
            let unit = |c: f64| {
                if (range.0..=range.1).contains(&c) {
                    Ok((c - range.0) / (range.1 - range.0))
                } else {
                    Err(format!(
                        "colour component {c} is outside the palette range {}..={}",
                        range.0, range.1
                    ))
                }
            };
            Ok([unit(r)?, unit(g)?, unit(b)?])
        })?,
        None => BTreeMap::new(),
    };
    Ok((colours, ini.section("color table")?.is_some()))
}

impl Draft {
    /// The drawdown: `warp_over(pick, end)`, from the threading and the lifts.
    pub fn interlacing(&self) -> Interlacing {
        interlacing(
            self.warp.spacing_mm.len(),
            self.weft.spacing_mm.len(),
            &self.threading,
            &self.lifts,
            self.rising_shed,
        )
    }
}

/// The over/under matrix of `ends × picks`: warp end `j` is lifted on pick `i` when one of
/// its shafts (`threading`) is raised there (`lifts`); a lifted end is over with a rising shed.
fn interlacing(
    ends: usize,
    picks: usize,
    threading: &BTreeMap<usize, Vec<usize>>,
    lifts: &BTreeMap<usize, BTreeSet<usize>>,
    rising_shed: bool,
) -> Interlacing {
    // Dense tables for the ends × picks loop: each end's shafts, each pick's raised shafts.
    let shafts_of: Vec<&[usize]> = (1..=ends)
        .map(|j| threading.get(&j).map_or(&[][..], Vec::as_slice))
        .collect();
    let highest_shaft = shafts_of
        .iter()
        .flat_map(|s| s.iter())
        .max()
        .copied()
        .unwrap_or(0);
    let raised: Vec<Vec<bool>> = (1..=picks)
        .map(|i| {
            let mut up = vec![false; highest_shaft + 1];
            for &s in lifts.get(&i).into_iter().flatten() {
                if s <= highest_shaft {
                    up[s] = true;
                }
            }
            up
        })
        .collect();
    Interlacing::from_fn(ends, picks, |i, j| {
        let lifted = shafts_of[j].iter().any(|&s| raised[i][s]);
        lifted == rising_shed
    })
}

/// The shafts raised on each pick (1-based pick → shafts), from the lift plan or from the
/// tie-up and treadling.
fn lift_plan(
    ini: &Ini,
    picks: usize,
    shafts: Option<(usize, &str)>,
    treadles: Option<(usize, &str)>,
) -> Result<BTreeMap<usize, BTreeSet<usize>>, WifError> {
    if let Some(liftplan) = ini.section("liftplan")? {
        let plan = liftplan.numbered(picks, "weft pick", parse_list)?;
        within(liftplan, &plan, "shaft", shafts)?;
        return Ok(plan
            .into_iter()
            .map(|(k, v)| (k, v.into_iter().collect()))
            .collect());
    }
    let (tieup, treadling) = (ini.section("tieup")?, ini.section("treadling")?);
    let (tieup, treadling) = match (tieup, treadling) {
        (Some(t), Some(d)) => (t, d),
        (None, Some(_)) => {
            return Err(WifError {
                line: None,
                place: "[TIEUP]".into(),
                message: "missing section: [TREADLING] names treadles but no tie-up says which shafts they raise (and there is no [LIFTPLAN])".into(),
            });
        }
        (Some(_), None) => {
            return Err(WifError {
                line: None,
                place: "[TREADLING]".into(),
                message: "missing section: a [TIEUP] but no treadling says which treadles each pick uses (and there is no [LIFTPLAN])".into(),
            });
        }
        (None, None) => {
            return Err(WifError {
                line: None,
                place: "[LIFTPLAN]".into(),
                message: "missing section: neither a [LIFTPLAN] nor a [TIEUP] with [TREADLING] says which shafts rise on each pick".into(),
            });
        }
    };
    let treadle_count = treadles.map_or(MAX_SHAFTS, |(n, _)| n);
    let ties = tieup.numbered(treadle_count, "treadle", parse_list)?;
    within(tieup, &ties, "shaft", shafts)?;
    let steps = treadling.numbered(picks, "weft pick", parse_list)?;
    within(treadling, &steps, "treadle", treadles)?;
    Ok(steps
        .into_iter()
        .map(|(pick, used)| {
            let raised = used
                .iter()
                .filter_map(|t| ties.get(t))
                .flatten()
                .copied()
                .collect();
            (pick, raised)
        })
        .collect())
}

/// One thread set: count, spacing, thickness and colour per thread.
fn threads(
    ini: &Ini,
    set: &str,
    colours: &BTreeMap<usize, [f64; 3]>,
    has_colour_table: bool,
    warnings: &mut Vec<String>,
) -> Result<Threads, WifError> {
    let sections = ThreadSections::read(ini, set)?;
    let upper = &sections.upper;
    let spacing_mm = match sections.per_thread("spacing", warnings)? {
        Some(s) => s,
        None => {
            warnings.push(format!(
                "[{upper}] gives no spacing: assumed {DEFAULT_SPACING_MM:.3} mm (25 threads per inch)"
            ));
            vec![DEFAULT_SPACING_MM; sections.count]
        }
    };
    let thickness_mm = match sections.per_thread("thickness", warnings)? {
        Some(t) => t,
        None => {
            warnings.push(format!(
                "[{upper}] gives no thickness: yarns taken as thick as their spacing"
            ));
            spacing_mm.clone()
        }
    };
    let colour = sections.colours(colours, has_colour_table)?;
    Ok(Threads {
        spacing_mm,
        thickness_mm,
        colour,
    })
}

/// The sections of one thread set (`[WARP]` and its `[WARP SPACING]`, `[WARP THICKNESS]`,
/// `[WARP COLORS]`), with what every value of them needs: the thread count and the unit.
struct ThreadSections<'i, 'a> {
    ini: &'i Ini<'a>,
    /// Lower-case, as the sections are keyed (`warp`).
    set: &'i str,
    /// As messages name it (`WARP`).
    upper: String,
    main: &'i Section<'a>,
    count: usize,
    /// mm per unit of the set's lengths, where `[SET] Units` gives one.
    units: Option<f64>,
}

impl<'i, 'a> ThreadSections<'i, 'a> {
    /// The set's main section, its (non-zero) thread count and its unit.
    fn read(ini: &'i Ini<'a>, set: &'i str) -> Result<Self, WifError> {
        let main = ini.require(set, "it gives the number of threads")?;
        let count = main
            .parsed("threads", parse_count_at_most(MAX_THREADS_PER_SET))?
            .filter(|&n| n > 0)
            .ok_or_else(|| {
                main.error(
                    "Threads",
                    None,
                    "missing or zero: how many threads the set has".into(),
                )
            })?;
        let units = main.parsed("units", parse_units)?;
        Ok(Self {
            ini,
            set,
            upper: set.to_ascii_uppercase(),
            main,
            count,
            units,
        })
    }

    /// `value` (entry `key` of `section`, at `line`) in mm.
    fn length(
        &self,
        key: &str,
        section: &Section,
        value: f64,
        line: Option<usize>,
    ) -> Result<f64, WifError> {
        let upper = &self.upper;
        let mm = self.units.map(|u| value * u).ok_or_else(|| {
            section.error(
                key,
                line,
                format!("a length needs [{upper}] Units (Decipoints, Inches or Centimeters)"),
            )
        })?;
        if mm > MAX_THREAD_LENGTH_MM {
            return Err(section.error(
                key,
                line,
                format!(
                    "{mm:.3e} mm is more than any thread's spacing or thickness (at most {MAX_THREAD_LENGTH_MM} mm)"
                ),
            ));
        }
        Ok(mm)
    }

    /// A length per thread (`what`: `spacing` or `thickness`), mm: the set's value, overridden
    /// per thread; `None` when neither is given. Threads left without one take the mean of
    /// those given, with a warning.
    fn per_thread(
        &self,
        what: &str,
        warnings: &mut Vec<String>,
    ) -> Result<Option<Vec<f64>>, WifError> {
        let (main, count, upper) = (self.main, self.count, &self.upper);
        let default = match main.parsed(what, parse_positive)? {
            Some(v) => Some(self.length(what, main, v, main.get(what).map(|(_, l)| l))?),
            None => None,
        };
        let overrides = match self.ini.section(&format!("{} {what}", self.set))? {
            Some(s) => {
                let raw = s.numbered_at(count, "thread", parse_positive)?;
                let mut out = BTreeMap::new();
                for (k, (v, line)) in raw {
                    out.insert(k, self.length(&k.to_string(), s, v, Some(line))?);
                }
                out
            }
            None => BTreeMap::new(),
        };
        if default.is_none() && overrides.is_empty() {
            return Ok(None);
        }
        let mut missing = 0;
        let values = (1..=count)
            .map(|k| {
                overrides.get(&k).copied().or(default).unwrap_or_else(|| {
                    missing += 1;
                    f64::NAN
                })
            })
            .collect::<Vec<_>>();
        if missing > 0 {
            // Some threads have a value, others none and no set default: use the mean given.
            let given: Vec<f64> = values.iter().copied().filter(|v| !v.is_nan()).collect();
            let mean = given.iter().sum::<f64>() / given.len() as f64;
            warnings.push(format!(
                "[{upper} {}]: {missing} thread(s) have no {what} and [{upper}] gives no default; used the mean, {mean:.3} mm",
                what.to_ascii_uppercase()
            ));
            return Ok(Some(
                values
                    .into_iter()
                    .map(|v| if v.is_nan() { mean } else { v })
                    .collect(),
            ));
        }
        Ok(Some(values))
    }

    /// The colour-table index of every thread: the set's default, overridden per thread; each
    /// one checked against the table.
    fn colours(
        &self,
        colours: &BTreeMap<usize, [f64; 3]>,
        has_colour_table: bool,
    ) -> Result<Vec<Option<usize>>, WifError> {
        let main = self.main;
        let check = |section: &Section, key: &str, index: usize, line: Option<usize>| {
            colour_in_table(colours, has_colour_table, section, key, index, line)
        };
        let default_colour = match main.get("color") {
            Some((v, line)) if !v.is_empty() => {
                let index = parse_count(v).map_err(|m| main.error("Color", Some(line), m))?;
                Some(check(main, "Color", index, Some(line))?)
            }
            _ => None,
        };
        let mut colour = vec![default_colour; self.count];
        if let Some(s) = self.ini.section(&format!("{} colors", self.set))? {
            for (k, (index, line)) in s.numbered_at(self.count, "thread", parse_count)? {
                colour[k - 1] = Some(check(s, &k.to_string(), index, Some(line))?);
            }
        }
        Ok(colour)
    }
}

/// `index` (entry `key` of `section`, at `line`) when the draft's colour table has it.
fn colour_in_table(
    colours: &BTreeMap<usize, [f64; 3]>,
    has_colour_table: bool,
    section: &Section,
    key: &str,
    index: usize,
    line: Option<usize>,
) -> Result<usize, WifError> {
    if !has_colour_table {
        Err(section.error(
            key,
            line,
            format!("colour {index} is used but the draft has no [COLOR TABLE]"),
        ))
    } else if !colours.contains_key(&index) {
        let (lo, hi) = (
            colours.keys().next().copied().unwrap_or(0),
            colours.keys().last().copied().unwrap_or(0),
        );
        Err(section.error(
            key,
            line,
            format!("colour {index} is not in the [COLOR TABLE] (entries {lo}..={hi})"),
        ))
    } else {
        Ok(index)
    }
}

/// sRGB-encoded component → linear.
fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// The single-scattering albedo that makes a thick medium reflect `reflectance` diffusely:
/// the fit of Chiang, Kutz and Burley (2016, "Practical and controllable subsurface scattering
/// for production path tracing") to path-traced semi-infinite slabs. 0 ↦ 0, 1 ↦ 1.
pub fn albedo_for_reflectance(reflectance: f64) -> f64 {
    let a = reflectance.clamp(0.0, 1.0);
    let s = 4.09712 + 4.20863 * a - (9.59217 + 41.6808 * a + 17.7126 * a * a).sqrt();
    (1.0 - s * s).clamp(0.0, 1.0)
}

/// A material whose diffuse colour is `linear_rgb`.
fn material(name: String, linear_rgb: [f64; 3], optics: &ColourOptics) -> Material {
    Material {
        name,
        tau_per_mm: optics.tau_per_mm,
        albedo: linear_rgb.map(albedo_for_reflectance),
        kd: linear_rgb.map(|c| c * optics.kd_fraction),
        ks: optics.ks,
        phong_exponent: optics.phong_exponent,
        hg_g: optics.hg_g,
        ior: optics.ior,
    }
}

/// The fabric a draft weaves, and warnings about what had to be adjusted.
///
/// The draft is taken as one tile of the cloth, so every yarn is periodic. Radii are half the
/// thickness, scaled down together when needed so that no two yarns overlap (see the module
/// documentation).
pub fn to_fabric(
    draft: &Draft,
    name: String,
    optics: &WifOptics,
    rule: super::packing::SectionRule,
) -> (Fabric, Vec<String>) {
    let mut warnings = draft.warnings.clone();
    let mut materials = Vec::new();
    // One material per colour and per thread range that sets its own optics.
    let mut material_of: BTreeMap<(Option<usize>, Option<usize>), usize> = BTreeMap::new();
    let mut thread_set = |threads: &Threads, set: YarnSet| {
        let material = threads
            .colour
            .iter()
            .enumerate()
            .map(|(index, c)| {
                let (thread_optics, range) = optics.of(set, index, *c);
                *material_of.entry((*c, range)).or_insert_with(|| {
                    let (name, linear) = match c {
                        Some(k) => {
                            let rgb = draft.colours[k];
                            let hex = rgb.map(|v| (v * 255.0).round() as u8);
                            (
                                format!("colour {k} #{:02x}{:02x}{:02x}", hex[0], hex[1], hex[2]),
                                rgb.map(srgb_to_linear),
                            )
                        }
                        None => ("undyed".to_owned(), UNDYED_LINEAR_RGB),
                    };
                    let name = match range {
                        Some(i) => format!("{name}, threads of range {i}"),
                        None => name,
                    };
                    materials.push(material(name, linear, thread_optics));
                    materials.len() - 1
                })
            })
            .collect();
        ThreadSet {
            spacing_mm: threads.spacing_mm.clone(),
            sections: threads
                .thickness_mm
                .iter()
                .map(|t| YarnSection::circle(t / 2.0))
                .collect(),
            material,
        }
    };
    let free_warp = thread_set(&draft.warp, YarnSet::Warp);
    let free_weft = thread_set(&draft.weft, YarnSet::Weft);
    let interlacing = draft.interlacing();
    let (warp, weft, packing) = super::packing::pack(&interlacing, &free_warp, &free_weft, rule);
    if packing.flattened {
        warnings.push(format!(
            "the draft is dense (round yarns would need scaling by {:.3}, for a cover of {:.3}): yarns flattened to lens sections {:.2} as high as wide{}, cover {:.3}, {:.0} % of the yarns' area kept",
            packing.round_scale,
            packing.round_cover,
            packing.aspect,
            if packing.scale < 1.0 {
                format!(", scaled by {:.3} so that the crossings clear", packing.scale)
            } else {
                String::new()
            },
            packing.cover,
            100.0 * packing.area_kept
        ));
    } else if packing.scale < 1.0 - 1e-9 {
        let s = packing.scale;
        let thicker = draft
            .warp
            .thickness_mm
            .iter()
            .zip(&draft.warp.spacing_mm)
            .chain(draft.weft.thickness_mm.iter().zip(&draft.weft.spacing_mm))
            .filter(|(t, s)| t > s)
            .count();
        let (lo, hi) = (
            fold_min(&warp.sections, &weft.sections),
            fold_max(&warp.sections, &weft.sections),
        );
        let range = if hi - lo < 5e-4 {
            format!("{lo:.3} mm")
        } else {
            format!("{lo:.3}–{hi:.3} mm")
        };
        let thicker = if thicker > 0 {
            format!("; {thicker} thread(s) are thicker than their spacing")
        } else {
            String::new()
        };
        warnings.push(format!(
            "radii scaled by {s:.3} (to {range}) so that round yarns neither overlap nor cut into the yarns they cross at side changes{thicker}"
        ));
    }
    // What is left to report after the fit (floats that never interlace).
    warnings.extend(pattern::check(&interlacing, &warp, &weft, true, true).warnings());
    let yarns = pattern::yarn_paths(&interlacing, &warp, &weft, true, true);
    let fabric = Fabric {
        name,
        materials,
        yarns,
        repeat: Some(interlacing.repeat()),
    };
    (fabric, warnings)
}

fn fold_min(a: &[YarnSection], b: &[YarnSection]) -> f64 {
    a.iter()
        .chain(b)
        .map(YarnSection::bounding_radius)
        .fold(f64::INFINITY, f64::min)
}

fn fold_max(a: &[YarnSection], b: &[YarnSection]) -> f64 {
    a.iter()
        .chain(b)
        .map(YarnSection::bounding_radius)
        .fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    const TWILL: &str = "\
[wif]\nversion=1.1\n[Contents]\n[weaving]\nshafts=4\ntreadles=4\nRISING SHED=yes\n\
[warp]\nthreads=4\nspacing=1\nthickness=0.5\nunits=millimeters\n\
[weft]\nthreads=4\nspacing=0.1\nunits=Centimeters\n\
[threading]\n1=1\n2=2\n3=3\n4=4\n\
[tieup]\n1=1,2\n2=2,3\n3=3,4\n4=4,1\n\
[treadling]\n1=1\n2=2\n3=3\n4=4\n[PRIVATE whatever]\nnot an entry\n";

    #[test]
    fn tieup_and_treadling_give_the_drawdown_case_insensitively() {
        let draft = parse(TWILL).unwrap();
        // Pick i raises shafts {i, i+1} (1-based), end j is on shaft j.
        assert_eq!(
            draft.interlacing().to_rows(),
            ["1100", "0110", "0011", "1001"]
        );
        assert_eq!(draft.warp.spacing_mm, [1.0; 4]);
        assert_eq!(draft.weft.spacing_mm, [1.0; 4]);
        assert_eq!(draft.warp.thickness_mm, [0.5; 4]);
        assert!(
            draft
                .warnings
                .iter()
                .any(|w| w.contains("[WEFT] gives no thickness"))
        );
    }

    #[test]
    fn a_later_duplicate_replaces_an_earlier_one_and_keys_ignore_case() {
        // Threading end 2 given twice: the second (shaft 4) is the one woven; `SPACING` and
        // `spacing` are one key, the later one read.
        let twice = TWILL
            .replace("[threading]\n1=1\n2=2\n", "[threading]\n1=1\n2=2\n2=4\n")
            .replace("spacing=1\n", "spacing=3\nSPACING=1\n");
        let draft = parse(&twice).unwrap();
        assert_eq!(draft.threading[&2], [4]);
        assert_eq!(draft.warp.spacing_mm, [1.0; 4]);
        // A bad value that a later duplicate replaces is not read; a bad last one is, and its
        // line is named.
        let replaced = TWILL.replace("[threading]\n1=1\n", "[threading]\n1=x\n1=1\n");
        assert!(parse(&replaced).is_ok());
        let last_bad = TWILL.replace("[threading]\n1=1\n", "[threading]\n1=1\n1=x\n");
        let err = parse(&last_bad).unwrap_err();
        assert_eq!(
            (err.place.as_str(), err.line),
            ("[threading] 1", Some(19)),
            "{err:?}"
        );
    }

    #[test]
    fn sinking_shed_inverts_the_drawdown() {
        let sinking = TWILL.replace("RISING SHED=yes", "rising shed=false");
        let rows = parse(&sinking).unwrap().interlacing().to_rows();
        assert_eq!(rows, ["0011", "1001", "1100", "0110"]);
    }

    #[test]
    fn defects_are_refused_with_their_place() {
        let err = parse(&TWILL.replace("3=3,4\n4=4,1", "3=3,5\n4=4,1")).unwrap_err();
        assert!(
            err.message.contains("shaft 5 does not exist") && err.place == "[tieup] 3",
            "{err:?}"
        );
        let err = parse(&TWILL.replace("units=millimeters", "units=furlongs")).unwrap_err();
        assert!(err.message.contains("furlongs"), "{err:?}");
        assert_eq!(err.line, Some(12));
        let err = parse(&TWILL.replace("spacing=1\n", "spacing=-1\n")).unwrap_err();
        assert!(err.message.contains("positive"), "{err:?}");
        let err = parse(&TWILL.replace("[weaving]", "[weaving]\nstray")).unwrap_err();
        assert_eq!((err.place.as_str(), err.line), ("[weaving]", Some(5)));
    }

    #[test]
    fn lift_plan_palette_range_decipoints_and_per_thread_thickness() {
        let text = "[WIF]\n[CONTENTS]\n[COLOR PALETTE]\nRange=0,65535\n\
            [COLOR TABLE]\n1=65535,0,32768\n2=0,0,0\n\
            [WARP]\nThreads=2\nColor=1\nSpacing=36\nThickness=18\nUnits=Decipoints\n\
            [WARP THICKNESS]\n2=9\n[WARP COLORS]\n2=2\n\
            [WEFT]\nThreads=2\nSpacing=0.1\nUnits=Inches\n\
            [THREADING]\n1=1\n2=2\n[LIFTPLAN]\n1=1\n2=2\n";
        let draft = parse(text).unwrap();
        assert_eq!(draft.interlacing().to_rows(), ["10", "01"]);
        assert_eq!(draft.colours[&1], [1.0, 0.0, 32768.0 / 65535.0]);
        assert_eq!(draft.warp.colour, [Some(1), Some(2)]);
        assert_eq!(draft.weft.colour, [None, None]);
        let decipoint = 25.4 / 720.0;
        assert_eq!(draft.warp.spacing_mm, [36.0 * decipoint; 2]);
        assert_eq!(draft.warp.thickness_mm, [18.0 * decipoint, 9.0 * decipoint]);
        assert_eq!(draft.weft.spacing_mm, [2.54; 2]);
        let (fabric, _) = to_fabric(
            &draft,
            "t".into(),
            &WifOptics::default(),
            Default::default(),
        );
        let names: Vec<&str> = fabric.materials.iter().map(|m| m.name.as_str()).collect();
        assert_eq!(names, ["colour 1 #ff0080", "colour 2 #000000", "undyed"]);
        let bad = text.replace("Range=0,65535", "Range=0,255");
        let err = parse(&bad).unwrap_err();
        assert!(err.message.contains("outside the palette range"), "{err:?}");
        let bad = text.replace("Units=Inches\n", "");
        let err = parse(&bad).unwrap_err();
        assert!(err.message.contains("needs [WEFT] Units"), "{err:?}");
    }

    #[test]
    fn albedo_inversion_is_monotonic_and_fixes_the_ends() {
        assert!(albedo_for_reflectance(0.0).abs() < 1e-4);
        assert!((albedo_for_reflectance(1.0) - 1.0).abs() < 1e-4);
        let a: Vec<f64> = (0..=10)
            .map(|k| albedo_for_reflectance(k as f64 / 10.0))
            .collect();
        assert!(a.windows(2).all(|w| w[0] < w[1]), "{a:?}");
        // Multiple scattering brightens: a thick medium of albedo a reflects less than a.
        assert!(a[1..10].iter().zip(1..).all(|(&x, k)| x > k as f64 / 10.0));
    }
}
