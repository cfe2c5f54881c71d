//! Weave files: TOML descriptions of a fabric in `weaves/` (lengths in mm).
//!
//! A file gives named `[materials.NAME]` and one of three sources of yarns:
//!
//! - a `[pattern]` (`kind = "plain" | "twill" | "satin" | "basket" | "matrix"`) woven from
//!   `[warp]` and `[weft]` sets (`count`, `pitch_mm`, `radius_mm`, `material`);
//! - explicit `[[yarn]]` entries (`set`, `radius_mm`, `material`, `points_mm`, optional
//!   `periodic`), as the paper gives its scene;
//!
//! A set or a yarn is round (`radius_mm`) unless it says `section = "ellipse"` or `"lens"`
//! with `width_mm` and `height_mm` ([`Section`]);
//! - `wif = "draft.wif"`, a WIF draft beside the file, with optional `[wif_optics]` for what WIF
//!   does not carry (τ, gloss, …) and `wif_sections = "packed" | "round"` (the packing rule,
//!   the default, or round yarns).
//!
//! Every error names the file, the line and the field: TOML syntax and type errors through the
//! spans `toml` reports, range checks through [`Spanned`] values.

use super::packing::SectionRule;
use super::pattern::{self, Interlacing, Pattern, SatinFace, ThreadSet};
use super::wif::{self, ColourOptics};
use super::{Fabric, Loaded, Material, Section, WeaveError, YarnPath, YarnSet, limits};
use glam::DVec3;
use serde::Deserialize;
use std::collections::BTreeMap;
use std::ops::Range;
use std::path::Path;
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct FileSpec {
    name: Option<String>,
    pattern: Option<Spanned<PatternSpec>>,
    warp: Option<Spanned<SetSpec>>,
    weft: Option<Spanned<SetSpec>>,
    #[serde(default)]
    materials: BTreeMap<String, Spanned<MaterialSpec>>,
    #[serde(default, rename = "yarn")]
    yarns: Vec<Spanned<YarnSpec>>,
    wif: Option<Spanned<String>>,
    wif_optics: Option<Spanned<OpticsSpec>>,
    wif_sections: Option<Spanned<String>>,
}

/// Flat rather than a tagged enum: serde buffers tagged enums, which loses the spans.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PatternSpec {
    kind: Spanned<String>,
    over: Option<Spanned<i64>>,
    under: Option<Spanned<i64>>,
    n: Option<Spanned<i64>>,
    step: Option<Spanned<i64>>,
    face: Option<Spanned<String>>,
    rows: Option<Spanned<Vec<String>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct SetSpec {
    count: Spanned<i64>,
    pitch_mm: Spanned<f64>,
    radius_mm: Option<Spanned<f64>>,
    section: Option<Spanned<String>>,
    width_mm: Option<Spanned<f64>>,
    height_mm: Option<Spanned<f64>>,
    material: Spanned<String>,
}

/// A cross-section's keys in a set or a yarn: `radius_mm` for a round yarn, or `section` with
/// `width_mm` and `height_mm`. (The keys are fields of the tables themselves: `flatten` would
/// lose their spans and the refusal of unknown keys.)
struct SectionSpec<'a> {
    radius_mm: &'a Option<Spanned<f64>>,
    section: &'a Option<Spanned<String>>,
    width_mm: &'a Option<Spanned<f64>>,
    height_mm: &'a Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct MaterialSpec {
    tau_per_mm: Spanned<f64>,
    albedo: Spanned<[f64; 3]>,
    kd: Spanned<[f64; 3]>,
    ks: Spanned<f64>,
    phong_exponent: Spanned<f64>,
    hg_g: Option<Spanned<f64>>,
    ior: Option<Spanned<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct YarnSpec {
    set: Spanned<String>,
    radius_mm: Option<Spanned<f64>>,
    section: Option<Spanned<String>>,
    width_mm: Option<Spanned<f64>>,
    height_mm: Option<Spanned<f64>>,
    material: Spanned<String>,
    points_mm: Spanned<Vec<[f64; 3]>>,
    #[serde(default)]
    periodic: bool,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct OpticsSpec {
    tau_per_mm: Option<Spanned<f64>>,
    kd_fraction: Option<Spanned<f64>>,
    ks: Option<Spanned<f64>>,
    phong_exponent: Option<Spanned<f64>>,
    hg_g: Option<Spanned<f64>>,
    ior: Option<Spanned<f64>>,
    /// `[wif_optics.colour.K]`: what differs for the draft's palette colour K.
    #[serde(default)]
    colour: BTreeMap<String, Spanned<OpticsSpec>>,
    /// `[[wif_optics.threads]]`: what differs for a range of warp or weft threads.
    #[serde(default)]
    threads: Vec<Spanned<ThreadOpticsSpec>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ThreadOpticsSpec {
    set: Spanned<String>,
    from: Spanned<i64>,
    to: Spanned<i64>,
    optics: Spanned<OpticsSpec>,
}

/// Checks values against the source, turning spans into lines.
struct Validator<'a> {
    path: &'a Path,
    source: &'a str,
}

impl Validator<'_> {
    /// `defaults` with the values `o` sets, each checked and named `prefix.key`; a nested
    /// table (`colour`, `threads`) is only allowed at the top.
    fn optics(
        &self,
        mut optics: ColourOptics,
        o: &OpticsSpec,
        prefix: &str,
    ) -> Result<ColourOptics, WeaveError> {
        if prefix != "wif_optics"
            && let Some(span) = o
                .colour
                .values()
                .next()
                .map(Spanned::span)
                .or_else(|| o.threads.first().map(Spanned::span))
        {
            return Err(self.invalid(
                span,
                prefix,
                "colour and thread tables go in [wif_optics] itself".into(),
            ));
        }
        let set =
            |dst: &mut f64, src: &Option<Spanned<f64>>, key: &str, range: Range<f64>, closed| {
                if let Some(s) = src {
                    *dst = self.in_range(s, &format!("{prefix}.{key}"), range, closed)?;
                }
                Ok::<_, WeaveError>(())
            };
        if let Some(tau) = &o.tau_per_mm {
            optics.tau_per_mm = self.positive(tau, &format!("{prefix}.tau_per_mm"))?;
        }
        set(
            &mut optics.kd_fraction,
            &o.kd_fraction,
            "kd_fraction",
            0.0..1.0,
            true,
        )?;
        set(&mut optics.ks, &o.ks, "ks", 0.0..1.0, true)?;
        set(
            &mut optics.phong_exponent,
            &o.phong_exponent,
            "phong_exponent",
            0.0..1e6,
            true,
        )?;
        set(&mut optics.hg_g, &o.hg_g, "hg_g", -1.0..1.0, false)?;
        if let Some(n) = &o.ior {
            optics.ior = Some(self.in_range(n, &format!("{prefix}.ior"), 1.0..4.0, true)?);
        }
        Ok(optics)
    }

    fn line(&self, span: Range<usize>) -> usize {
        line_column(self.source, span.start).0
    }

    fn invalid(&self, span: Range<usize>, field: &str, message: String) -> WeaveError {
        WeaveError::Invalid {
            path: self.path.to_owned(),
            line: self.line(span),
            field: field.to_owned(),
            message,
        }
    }

    fn positive(&self, v: &Spanned<f64>, field: &str) -> Result<f64, WeaveError> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.invalid(v.span(), field, format!("must be positive, got {x}")))
        }
    }

    /// A positive length of at most [`limits::MAX_THREAD_LENGTH_MM`] (a pitch or a radius): a
    /// larger one overflows the geometry's arithmetic before it could mean anything.
    fn thread_length(&self, v: &Spanned<f64>, field: &str) -> Result<f64, WeaveError> {
        let x = self.positive(v, field)?;
        if x > limits::MAX_THREAD_LENGTH_MM {
            return Err(self.invalid(
                v.span(),
                field,
                format!(
                    "{x:.3e} mm is more than any thread's pitch or radius (at most {} mm)",
                    limits::MAX_THREAD_LENGTH_MM
                ),
            ));
        }
        Ok(x)
    }

    /// The section a set or yarn (`prefix`, in the table at `table`) asks for.
    fn section(
        &self,
        spec: SectionSpec<'_>,
        prefix: &str,
        table: Range<usize>,
    ) -> Result<Section, WeaveError> {
        let f = |key: &str| format!("{prefix}.{key}");
        let shape = spec
            .section
            .as_ref()
            .map(|s| (s.get_ref().as_str(), s.span()));
        let refuse = |v: &Option<Spanned<f64>>, key: &str, why: &str| match v.as_ref() {
            Some(v) => Err(self.invalid(v.span(), &f(key), why.to_owned())),
            None => Ok(()),
        };
        match shape {
            None | Some(("circle", _)) => {
                let why =
                    "applies to section = \"ellipse\" or \"lens\"; a round yarn gives radius_mm";
                refuse(spec.width_mm, "width_mm", why)?;
                refuse(spec.height_mm, "height_mm", why)?;
                let Some(r) = spec.radius_mm else {
                    return Err(self.invalid(
                        table,
                        prefix,
                        "missing: radius_mm (a round yarn), or section = \"ellipse\" | \"lens\" with width_mm and height_mm".into(),
                    ));
                };
                Ok(Section::circle(self.thread_length(r, &f("radius_mm"))?))
            }
            Some((kind @ ("ellipse" | "lens"), span)) => {
                refuse(
                    spec.radius_mm,
                    "radius_mm",
                    "applies to a round yarn; a flattened one gives width_mm and height_mm",
                )?;
                let need = |v: &Option<Spanned<f64>>, key: &str| match v {
                    Some(v) => self.thread_length(v, &f(key)),
                    None => Err(self.invalid(
                        span.clone(),
                        &f(key),
                        format!("missing: section = \"{kind}\" needs width_mm and height_mm"),
                    )),
                };
                let (width_mm, height_mm) = (
                    need(spec.width_mm, "width_mm")?,
                    need(spec.height_mm, "height_mm")?,
                );
                let section = if kind == "ellipse" {
                    Section::Ellipse {
                        width_mm,
                        height_mm,
                    }
                } else {
                    Section::Lens {
                        width_mm,
                        height_mm,
                    }
                };
                section.validate().map_err(|e| {
                    let at = spec.height_mm.as_ref().map_or(span.clone(), Spanned::span);
                    self.invalid(at, &f("height_mm"), e.to_string())
                })?;
                Ok(section)
            }
            Some((other, span)) => Err(self.invalid(
                span,
                &f("section"),
                format!("must be \"circle\", \"ellipse\" or \"lens\", got {other:?}"),
            )),
        }
    }

    fn in_range(
        &self,
        v: &Spanned<f64>,
        field: &str,
        range: Range<f64>,
        closed: bool,
    ) -> Result<f64, WeaveError> {
        let x = *v.get_ref();
        let ok = if closed {
            x >= range.start && x <= range.end
        } else {
            x > range.start && x < range.end
        };
        if ok {
            Ok(x)
        } else {
            let (l, r) = if closed { ('[', ']') } else { ('(', ')') };
            Err(self.invalid(
                v.span(),
                field,
                format!("must be in {l}{}, {}{r}, got {x}", range.start, range.end),
            ))
        }
    }

    fn unit_rgb(&self, v: &Spanned<[f64; 3]>, field: &str) -> Result<[f64; 3], WeaveError> {
        let rgb = *v.get_ref();
        match rgb.iter().find(|c| !(0.0..=1.0).contains(*c)) {
            Some(c) => Err(self.invalid(
                v.span(),
                field,
                format!("every channel must be in [0, 1], got {c}"),
            )),
            None => Ok(rgb),
        }
    }

    /// A whole number in `min..=max`; `max` is one of [`limits`]' bounds, checked before
    /// anything is allocated for the count.
    fn count(
        &self,
        v: &Spanned<i64>,
        field: &str,
        min: i64,
        max: usize,
    ) -> Result<usize, WeaveError> {
        let n = *v.get_ref();
        if n < min {
            Err(self.invalid(v.span(), field, format!("must be at least {min}, got {n}")))
        } else if n as u64 > max as u64 {
            Err(self.invalid(
                v.span(),
                field,
                format!("{n} is more than weavelight reads (at most {max})"),
            ))
        } else {
            Ok(n as usize)
        }
    }

    fn material(&self, m: &Spanned<MaterialSpec>, name: &str) -> Result<Material, WeaveError> {
        let f = |key: &str| format!("materials.{name}.{key}");
        let m = m.get_ref();
        Ok(Material {
            name: name.to_owned(),
            tau_per_mm: self.positive(&m.tau_per_mm, &f("tau_per_mm"))?,
            albedo: self.unit_rgb(&m.albedo, &f("albedo"))?,
            kd: self.unit_rgb(&m.kd, &f("kd"))?,
            ks: self.in_range(&m.ks, &f("ks"), 0.0..1.0, true)?,
            phong_exponent: self.in_range(
                &m.phong_exponent,
                &f("phong_exponent"),
                0.0..1e6,
                true,
            )?,
            hg_g: match &m.hg_g {
                Some(g) => self.in_range(g, &f("hg_g"), -1.0..1.0, false)?,
                None => 0.0,
            },
            ior: match &m.ior {
                Some(n) => Some(self.in_range(n, &f("ior"), 1.0..4.0, true)?),
                None => None,
            },
        })
    }

    /// Index of the material `name` refers to.
    fn material_ref(
        &self,
        name: &Spanned<String>,
        field: &str,
        materials: &[Material],
    ) -> Result<usize, WeaveError> {
        materials
            .iter()
            .position(|m| m.name == *name.get_ref())
            .ok_or_else(|| {
                let known: Vec<&str> = materials.iter().map(|m| m.name.as_str()).collect();
                self.invalid(
                    name.span(),
                    field,
                    format!(
                        "no material {:?} (defined: {})",
                        name.get_ref(),
                        if known.is_empty() {
                            "none".to_owned()
                        } else {
                            known.join(", ")
                        }
                    ),
                )
            })
    }

    fn pattern(&self, spec: &Spanned<PatternSpec>) -> Result<Pattern, WeaveError> {
        let p = spec.get_ref();
        let need = |v: &Option<Spanned<i64>>, key: &str, min: i64| match v {
            Some(v) => self.count(v, &format!("pattern.{key}"), min, limits::MAX_REPEAT),
            None => Err(self.invalid(
                spec.span(),
                &format!("pattern.{key}"),
                format!("missing: a {} pattern needs {key}", p.kind.get_ref()),
            )),
        };
        let pattern = match p.kind.get_ref().as_str() {
            "plain" => Pattern::Plain,
            "twill" => Pattern::Twill {
                over: need(&p.over, "over", 1)?,
                under: need(&p.under, "under", 1)?,
            },
            "satin" => Pattern::Satin {
                n: need(&p.n, "n", 5)?,
                step: match &p.step {
                    Some(s) => Some(self.count(s, "pattern.step", 2, limits::MAX_REPEAT)?),
                    None => None,
                },
                face: match &p.face {
                    None => SatinFace::Warp,
                    Some(f) => match f.get_ref().as_str() {
                        "warp" => SatinFace::Warp,
                        "weft" => SatinFace::Weft,
                        other => {
                            return Err(self.invalid(
                                f.span(),
                                "pattern.face",
                                format!("must be \"warp\" or \"weft\", got {other:?}"),
                            ));
                        }
                    },
                },
            },
            "basket" => Pattern::Basket {
                n: need(&p.n, "n", 1)?,
            },
            "matrix" => {
                let rows = p.rows.as_ref().ok_or_else(|| {
                    self.invalid(
                        spec.span(),
                        "pattern.rows",
                        "missing: a matrix pattern needs rows, one string of 1 (warp over) and 0 per pick".into(),
                    )
                })?;
                Pattern::Matrix(
                    Interlacing::from_rows(rows.get_ref())
                        .map_err(|e| self.invalid(rows.span(), "pattern.rows", e.to_string()))?,
                )
            }
            other => {
                return Err(self.invalid(
                    p.kind.span(),
                    "pattern.kind",
                    format!("unknown pattern {other:?} (plain, twill, satin, basket or matrix)"),
                ));
            }
        };
        self.refuse_foreign_parameters(p)?;
        // Errors the builder finds (a satin without a regular move) belong to the pattern.
        pattern
            .repeat_tile()
            .map_err(|e| self.invalid(spec.span(), "pattern", e.to_string()))?;
        Ok(pattern)
    }

    /// Refuses parameters that do not belong to the pattern's kind (`n` for a twill): most
    /// likely a mistake.
    fn refuse_foreign_parameters(&self, p: &PatternSpec) -> Result<(), WeaveError> {
        let allowed: &[&str] = match p.kind.get_ref().as_str() {
            "twill" => &["over", "under"],
            "satin" => &["n", "step", "face"],
            "basket" => &["n"],
            "matrix" => &["rows"],
            _ => &[],
        };
        let given = [
            ("over", p.over.as_ref().map(Spanned::span)),
            ("under", p.under.as_ref().map(Spanned::span)),
            ("n", p.n.as_ref().map(Spanned::span)),
            ("step", p.step.as_ref().map(Spanned::span)),
            ("face", p.face.as_ref().map(Spanned::span)),
            ("rows", p.rows.as_ref().map(Spanned::span)),
        ];
        if let Some((key, Some(span))) = given
            .into_iter()
            .find(|(key, span)| span.is_some() && !allowed.contains(key))
        {
            return Err(self.invalid(
                span,
                &format!("pattern.{key}"),
                format!("not a parameter of a {} pattern", p.kind.get_ref()),
            ));
        }
        Ok(())
    }

    fn thread_set(
        &self,
        spec: &Spanned<SetSpec>,
        set: &str,
        materials: &[Material],
    ) -> Result<(usize, f64, Section, usize), WeaveError> {
        let s = spec.get_ref();
        let count = self.count(
            &s.count,
            &format!("{set}.count"),
            1,
            limits::MAX_THREADS_PER_SET,
        )?;
        let pitch = self.thread_length(&s.pitch_mm, &format!("{set}.pitch_mm"))?;
        let keys = SectionSpec {
            radius_mm: &s.radius_mm,
            section: &s.section,
            width_mm: &s.width_mm,
            height_mm: &s.height_mm,
        };
        let section = self.section(keys, set, spec.span())?;
        let max = limits::MAX_RADIUS_PER_PITCH;
        let reach = section.half_width();
        if reach > max * pitch {
            let (key, value, span) = match (&s.radius_mm, &s.width_mm) {
                (Some(r), _) => ("radius_mm", format!("{reach} mm"), r.span()),
                (_, Some(w)) => ("width_mm", format!("half of {} mm", 2.0 * reach), w.span()),
                _ => unreachable!("a section has a radius or a width"),
            };
            return Err(self.invalid(
                span,
                &format!("{set}.{key}"),
                format!(
                    "{value} is more than {max} × the pitch ({pitch} mm): the yarn would lie inside its neighbours"
                ),
            ));
        }
        let material = self.material_ref(&s.material, &format!("{set}.material"), materials)?;
        Ok((count, pitch, section, material))
    }

    fn explicit_yarn(
        &self,
        k: usize,
        spec: &Spanned<YarnSpec>,
        materials: &[Material],
        counts: &mut [usize; 2],
    ) -> Result<YarnPath, WeaveError> {
        let y = spec.get_ref();
        let f = |key: &str| format!("yarn[{k}].{key}");
        let set = match y.set.get_ref().as_str() {
            "warp" => YarnSet::Warp,
            "weft" => YarnSet::Weft,
            other => {
                return Err(self.invalid(
                    y.set.span(),
                    &f("set"),
                    format!("must be \"warp\" or \"weft\", got {other:?}"),
                ));
            }
        };
        let points: Vec<DVec3> = y
            .points_mm
            .get_ref()
            .iter()
            .map(|&p| DVec3::from(p))
            .collect();
        let bad = |message: String| self.invalid(y.points_mm.span(), &f("points_mm"), message);
        if points.len() > limits::MAX_POINTS_PER_YARN {
            return Err(bad(format!(
                "{} points are more than weavelight reads for one yarn (at most {})",
                points.len(),
                limits::MAX_POINTS_PER_YARN
            )));
        }
        if points.len() < 2 {
            return Err(bad(format!(
                "a yarn needs at least 2 points, got {}",
                points.len()
            )));
        }
        if let Some(p) = points.iter().position(|p| !p.is_finite()) {
            return Err(bad(format!("point {p} is not finite")));
        }
        if let Some(p) = points
            .iter()
            .position(|p| p.abs().max_element() > limits::MAX_COORDINATE_MM)
        {
            return Err(bad(format!(
                "point {p} lies more than {} mm from the origin along an axis",
                limits::MAX_COORDINATE_MM
            )));
        }
        if let Some(p) = points.windows(2).position(|w| w[0] == w[1]) {
            return Err(bad(format!("points {p} and {} coincide", p + 1)));
        }
        let counter = &mut counts[set as usize];
        let index = *counter;
        *counter += 1;
        Ok(YarnPath {
            set,
            index,
            section: self.section(
                SectionSpec {
                    radius_mm: &y.radius_mm,
                    section: &y.section,
                    width_mm: &y.width_mm,
                    height_mm: &y.height_mm,
                },
                &format!("yarn[{k}]"),
                spec.span(),
            )?,
            material: self.material_ref(&y.material, &f("material"), materials)?,
            control_points: points,
            periodic: y.periodic,
        })
    }
}

/// 1-based line and column of byte `offset`.
fn line_column(source: &str, offset: usize) -> (usize, usize) {
    let before = &source[..offset.min(source.len())];
    let line = before.matches('\n').count() + 1;
    let column = before.len() - before.rfind('\n').map_or(0, |n| n + 1) + 1;
    (line, column)
}

/// The dotted key path of the field at `offset`, read back from the source: `toml`'s errors
/// carry a span but not the key, and a message such as "invalid type: string, expected f64" is
/// useless without it. The nearest `key =` line at or above the offset (inside the same table)
/// gives the key, the nearest `[table]` or `[[array]]` header the prefix.
fn field_at(source: &str, offset: usize, with_key: bool) -> String {
    let (line, _) = line_column(source, offset);
    let lines: Vec<&str> = source.lines().take(line).collect();
    let mut key = None;
    for (n, text) in lines.iter().enumerate().rev() {
        let t = text.trim();
        if let Some(header) = table_header(t) {
            let prefix = if t.starts_with("[[") {
                let k = lines[..n]
                    .iter()
                    .filter(|l| {
                        table_header(l.trim()) == Some(header) && l.trim().starts_with("[[")
                    })
                    .count();
                format!("{header}[{k}]")
            } else {
                header.to_owned()
            };
            return match key {
                Some(k) => format!("{prefix}.{k}"),
                None => prefix,
            };
        }
        if key.is_none() && with_key {
            if let Some((k, _)) = t.split_once('=') {
                let k = k.trim();
                if !k.is_empty()
                    && k.chars()
                        .all(|c| c.is_alphanumeric() || "_-.\"' ".contains(c))
                {
                    key = Some(k.trim_matches('"').to_owned());
                }
            }
        }
    }
    key.unwrap_or_else(|| "(top level)".to_owned())
}

/// `name` of a `[name]` or `[[name]]` line (not of an array value such as `[0.1, 0.2],`). An
/// unclosed header (`[name`, a syntax error) still names its table.
fn table_header(line: &str) -> Option<&str> {
    let line = line.split('#').next()?.trim();
    let inner = line.strip_prefix("[[").or_else(|| line.strip_prefix('['))?;
    let inner = inner.trim_end_matches(']').trim();
    let is_name = inner.starts_with(|c: char| c.is_alphabetic() || c == '"')
        && inner
            .chars()
            .all(|c| c.is_alphanumeric() || "_-.\"' ".contains(c));
    is_name.then_some(inner)
}

/// Reads a weave file. `path` is used in messages and to find a referenced WIF draft.
pub fn parse(path: &Path, source: &str) -> Result<Loaded, WeaveError> {
    let spec: FileSpec = toml::from_str(source).map_err(|e| {
        let offset = e.span().map_or(0, |s| s.start);
        let (line, column) = line_column(source, offset);
        WeaveError::Toml {
            path: path.to_owned(),
            line,
            column,
            // A missing field is reported on its table: name the table, not a sibling key.
            field: field_at(source, offset, !e.message().starts_with("missing field")),
            message: e.message().trim().to_owned(),
        }
    })?;
    let v = Validator { path, source };
    let name = spec.name.clone().unwrap_or_else(|| {
        path.file_stem()
            .map_or_else(|| "fabric".to_owned(), |s| s.to_string_lossy().into_owned())
    });

    if let Some(draft) = &spec.wif {
        return wif_fabric(&v, &spec, draft, name);
    }
    if let Some(o) = &spec.wif_optics {
        return Err(v.invalid(
            o.span(),
            "wif_optics",
            "only applies with wif = \"draft.wif\"".into(),
        ));
    }
    if let Some(s) = &spec.wif_sections {
        return Err(v.invalid(
            s.span(),
            "wif_sections",
            "only applies with wif = \"draft.wif\"".into(),
        ));
    }
    let materials = spec
        .materials
        .iter()
        .map(|(name, m)| v.material(m, name))
        .collect::<Result<Vec<_>, _>>()?;

    let mut loaded = match (&spec.pattern, spec.yarns.is_empty()) {
        (Some(pattern), true) => pattern_fabric(&v, &spec, pattern, &materials, name)?,
        (None, false) => {
            if let Some(set) = spec.warp.as_ref().or(spec.weft.as_ref()) {
                return Err(v.invalid(
                    set.span(),
                    if spec.warp.is_some() { "warp" } else { "weft" },
                    "[warp] and [weft] sets only apply to a [pattern]; [[yarn]] entries give their own radius and material".into(),
                ));
            }
            let mut counts = [0, 0];
            let yarns = spec
                .yarns
                .iter()
                .enumerate()
                .map(|(k, y)| v.explicit_yarn(k, y, &materials, &mut counts))
                .collect::<Result<Vec<_>, _>>()?;
            Loaded {
                fabric: Fabric {
                    name,
                    materials,
                    yarns,
                    repeat: None,
                },
                warnings: Vec::new(),
            }
        }
        (Some(pattern), false) => {
            return Err(v.invalid(
                pattern.span(),
                "pattern",
                "give either a [pattern] or [[yarn]] entries, not both".into(),
            ));
        }
        (None, true) => {
            return Err(WeaveError::Invalid {
                path: path.to_owned(),
                line: 1,
                field: "pattern".into(),
                message: "nothing to weave: give a [pattern] with [warp] and [weft], [[yarn]] entries, or wif = \"draft.wif\"".into(),
            });
        }
    };
    let used: Vec<bool> = (0..loaded.fabric.materials.len())
        .map(|m| loaded.fabric.yarns.iter().any(|y| y.material == m))
        .collect();
    for (m, _) in used.iter().enumerate().filter(|(_, u)| !**u) {
        loaded.warnings.push(format!(
            "material {:?} is defined but no yarn uses it",
            loaded.fabric.materials[m].name
        ));
    }
    Ok(loaded)
}

fn pattern_fabric(
    v: &Validator,
    spec: &FileSpec,
    pattern: &Spanned<PatternSpec>,
    materials: &[Material],
    name: String,
) -> Result<Loaded, WeaveError> {
    let missing = |set: &str| {
        v.invalid(
            pattern.span(),
            set,
            format!(
                "missing: a [pattern] needs a [{set}] set (count, pitch_mm, radius_mm, material)"
            ),
        )
    };
    let warp_spec = spec.warp.as_ref().ok_or_else(|| missing("warp"))?;
    let weft_spec = spec.weft.as_ref().ok_or_else(|| missing("weft"))?;
    let tile = v.pattern(pattern)?.repeat_tile().expect("validated above");
    let (ends, pitch_w, radius_w, material_w) = v.thread_set(warp_spec, "warp", materials)?;
    let (picks, pitch_f, radius_f, material_f) = v.thread_set(weft_spec, "weft", materials)?;
    // Each count is bounded; their product is what the yarn paths are made of.
    if ends * picks > limits::MAX_CROSSINGS {
        return Err(v.invalid(
            weft_spec.get_ref().count.span(),
            "weft.count",
            format!(
                "{ends} ends × {picks} picks = {} crossings: more than weavelight weaves (at most {})",
                ends * picks,
                limits::MAX_CROSSINGS
            ),
        ));
    }
    let warp = ThreadSet::uniform(ends, pitch_w, radius_w, material_w);
    let weft = ThreadSet::uniform(picks, pitch_f, radius_f, material_f);
    let repeat = tile.repeat();
    let cloth = tile.tiled(ends, picks);
    // A warp yarn crosses every pick: it is periodic when the picks make whole repeats.
    let periodic_warp = picks % repeat.1 == 0;
    let periodic_weft = ends % repeat.0 == 0;
    let mut warnings = Vec::new();
    for (set, count, rep, other) in [
        ("warp", ends, repeat.0, "weft"),
        ("weft", picks, repeat.1, "warp"),
    ] {
        if count % rep != 0 {
            warnings.push(format!(
                "{set}.count = {count} is not a whole number of repeats ({rep}): the {other} yarns' ends are not periodic"
            ));
        }
    }
    warnings.extend(pattern::check(&cloth, &warp, &weft, periodic_warp, periodic_weft).warnings());
    let yarns = pattern::yarn_paths(&cloth, &warp, &weft, periodic_warp, periodic_weft);
    Ok(Loaded {
        fabric: Fabric {
            name,
            materials: materials.to_vec(),
            yarns,
            repeat: Some(repeat),
        },
        warnings,
    })
}

fn wif_fabric(
    v: &Validator,
    spec: &FileSpec,
    draft_path: &Spanned<String>,
    name: String,
) -> Result<Loaded, WeaveError> {
    let conflicting = [
        ("pattern", spec.pattern.as_ref().map(Spanned::span)),
        ("warp", spec.warp.as_ref().map(Spanned::span)),
        ("weft", spec.weft.as_ref().map(Spanned::span)),
        ("yarn", spec.yarns.first().map(Spanned::span)),
        (
            "materials",
            spec.materials.values().next().map(Spanned::span),
        ),
    ];
    if let Some((field, Some(span))) = conflicting.into_iter().find(|(_, s)| s.is_some()) {
        return Err(v.invalid(
            span,
            field,
            "a wif fabric takes its weave, threads and colours from the draft; set optics in [wif_optics]".into(),
        ));
    }
    let optics = match spec.wif_optics.as_ref() {
        Some(o) => wif_optics(v, o)?,
        None => wif::WifOptics::default(),
    };
    let full = v
        .path
        .parent()
        .unwrap_or_else(|| Path::new(""))
        .join(draft_path.get_ref());
    let draft = super::read_wif(&full)?;
    if let Some((colour, _)) = optics
        .per_colour
        .iter()
        .find(|(k, _)| !draft.colours.contains_key(k))
    {
        let span = spec
            .wif_optics
            .as_ref()
            .expect("colours come from it")
            .span();
        return Err(v.invalid(
            span,
            &format!("wif_optics.colour.{colour}"),
            format!("the draft's colour table has no colour {colour}"),
        ));
    }
    let rule = match spec
        .wif_sections
        .as_ref()
        .map(|s| (s.get_ref().as_str(), s.span()))
    {
        None | Some(("packed", _)) => SectionRule::Packed,
        Some(("round", _)) => SectionRule::Round,
        Some((other, span)) => {
            return Err(v.invalid(
                span,
                "wif_sections",
                format!("must be \"packed\" or \"round\", got {other:?}"),
            ));
        }
    };
    let (fabric, warnings) = wif::to_fabric(&draft, name, &optics, rule);
    Ok(Loaded { fabric, warnings })
}

/// `[wif_optics]`: the optics of every colour, what differs per palette colour, and what
/// differs per range of threads (which wins over its colour's).
fn wif_optics(v: &Validator<'_>, o: &Spanned<OpticsSpec>) -> Result<wif::WifOptics, WeaveError> {
    let base = v.optics(ColourOptics::default(), o.get_ref(), "wif_optics")?;
    let mut per_colour = BTreeMap::new();
    for (key, c) in &o.get_ref().colour {
        let field = format!("wif_optics.colour.{key}");
        let k: usize = key.parse().ok().filter(|&k| k >= 1).ok_or_else(|| {
            v.invalid(
                c.span(),
                &field,
                "a colour is its number in the draft's colour table, from 1".into(),
            )
        })?;
        per_colour.insert(k, v.optics(base.clone(), c.get_ref(), &field)?);
    }
    let mut ranges = Vec::new();
    for (i, r) in o.get_ref().threads.iter().enumerate() {
        let t = r.get_ref();
        let field = format!("wif_optics.threads[{i}]");
        let set = match t.set.get_ref().as_str() {
            "warp" => YarnSet::Warp,
            "weft" => YarnSet::Weft,
            other => {
                return Err(v.invalid(
                    t.set.span(),
                    &format!("{field}.set"),
                    format!("`{other}`: warp or weft"),
                ));
            }
        };
        let (from, to) = (*t.from.get_ref(), *t.to.get_ref());
        if from < 1 || to < from || to as u64 > limits::MAX_THREADS_PER_SET as u64 {
            return Err(v.invalid(
                r.span(),
                &format!("{field}.from"),
                format!(
                    "threads {from} to {to}: a range from 1 up, at most {}",
                    limits::MAX_THREADS_PER_SET
                ),
            ));
        }
        let optics = v.optics(base.clone(), t.optics.get_ref(), &format!("{field}.optics"))?;
        ranges.push(wif::ThreadOptics {
            set,
            first: from as usize,
            last: to as usize,
            optics,
        });
    }
    Ok(wif::WifOptics {
        base,
        per_colour,
        ranges,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(source: &str) -> Result<Loaded, WeaveError> {
        parse(Path::new("t.toml"), source)
    }

    const TWILL: &str = r#"
name = "test twill"
[pattern]
kind = "twill"
over = 2
under = 1

[warp]
count = 6
pitch_mm = 1.0
radius_mm = 0.2
material = "cotton"

[weft]
count = 5
pitch_mm = 1.0
radius_mm = 0.2
material = "cotton"

[materials.cotton]
tau_per_mm = 5
albedo = [0.9, 0.9, 0.8]
kd = [0.1, 0.1, 0.1]
ks = 0.05
phong_exponent = 10
"#;

    #[test]
    fn a_pattern_file_weaves_its_counts_and_warns_about_partial_repeats() {
        let loaded = load(TWILL).unwrap();
        let f = &loaded.fabric;
        assert_eq!((f.count(YarnSet::Warp), f.count(YarnSet::Weft)), (6, 5));
        assert_eq!(f.repeat, Some((3, 3)));
        assert!(
            f.yarns
                .iter()
                .filter(|y| y.set == YarnSet::Warp)
                .all(|y| !y.periodic)
        );
        assert!(
            f.yarns
                .iter()
                .filter(|y| y.set == YarnSet::Weft)
                .all(|y| y.periodic)
        );
        assert!(
            loaded
                .warnings
                .iter()
                .any(|w| w.contains("weft.count = 5 is not a whole number")),
            "{:?}",
            loaded.warnings
        );
        assert_eq!(
            f.materials[0].tau_per_mm, 5.0,
            "integers are accepted for floats"
        );
    }

    #[test]
    fn validation_errors_name_line_and_field() {
        let bad = TWILL.replace(
            "radius_mm = 0.2\nmaterial = \"cotton\"\n\n[weft]",
            "radius_mm = -0.1\nmaterial = \"cotton\"\n\n[weft]",
        );
        let err = load(&bad).unwrap_err().to_string();
        assert_eq!(err, "t.toml:11: warp.radius_mm: must be positive, got -0.1");

        let err = load(&TWILL.replace("over = 2", "over = \"two\""))
            .unwrap_err()
            .to_string();
        assert!(err.starts_with("t.toml:5:8: pattern.over: "), "{err}");

        let err = load(&TWILL.replace("albedo = [0.9, 0.9, 0.8]", "albedo = [0.9, 1.9, 0.8]"))
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.toml:22: materials.cotton.albedo: every channel must be in [0, 1], got 1.9"
        );

        let err = load(&TWILL.replace("under = 1", "under = 1\nn = 5"))
            .unwrap_err()
            .to_string();
        assert_eq!(
            err,
            "t.toml:7: pattern.n: not a parameter of a twill pattern"
        );

        let err = load(&TWILL.replace(
            "material = \"cotton\"\n\n[weft]",
            "material = \"silk\"\n\n[weft]",
        ))
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "t.toml:12: warp.material: no material \"silk\" (defined: cotton)"
        );

        let err = load(&TWILL.replace(
            "pitch_mm = 1.0\nradius_mm = 0.2\nmaterial = \"cotton\"\n\n[materials",
            "pitch_mm = 1.0\nmaterial = \"cotton\"\n\n[materials",
        ))
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("weft: missing: radius_mm (a round yarn), or section"),
            "{err}"
        );

        let err = load(
            &TWILL
                .replace("kind = \"twill\"", "kind = \"satin\"\nn = 6")
                .replace("over = 2\nunder = 1\n", ""),
        )
        .unwrap_err();
        assert!(
            err.to_string().contains("satin 6 has no regular move"),
            "{err}"
        );
    }

    #[test]
    fn explicit_yarns_keep_their_points() {
        let src = r#"
[materials.red]
tau_per_mm = 5.0
albedo = [0.9, 0.2, 0.2]
kd = [0.1, 0.02, 0.02]
ks = 0.05
phong_exponent = 10.0
hg_g = 0.3

[[yarn]]
set = "warp"
radius_mm = 0.2
material = "red"
points_mm = [[0, 0, 0], [1, 0, 0.1]]

[[yarn]]
set = "weft"
radius_mm = 0.2
material = "red"
points_mm = [
  [0, 0, 0],
  [0, 0, 0],
]
"#;
        let err = load(src).unwrap_err().to_string();
        assert_eq!(err, "t.toml:20: yarn[1].points_mm: points 0 and 1 coincide");
        let ok = load(&src.replace("  [0, 0, 0],\n]", "  [0, 1, 0],\n]")).unwrap();
        assert_eq!(
            ok.fabric.yarns[1].control_points[1],
            DVec3::new(0.0, 1.0, 0.0)
        );
        assert_eq!(ok.fabric.yarns[1].index, 0, "indices count within the set");
        assert_eq!(ok.fabric.materials[0].hg_g, 0.3);
        let err = load(&src.replace("0.3", "1.0")).unwrap_err().to_string();
        assert_eq!(
            err,
            "t.toml:8: materials.red.hg_g: must be in (-1, 1), got 1"
        );
    }

    #[test]
    fn field_at_reads_the_key_path_back() {
        let src = "a = 1\n[t]\nk = 2\n[[y]]\nq = [\n [1, 2],\n]\n[[y]]\nz = 3\n";
        assert_eq!(field_at(src, 0, true), "a");
        assert_eq!(field_at(src, src.find("k = 2").unwrap() + 4, true), "t.k");
        assert_eq!(field_at(src, src.find("[1, 2]").unwrap(), true), "y[0].q");
        assert_eq!(field_at(src, src.find("z = 3").unwrap(), true), "y[1].z");
        assert_eq!(field_at(src, src.find("z = 3").unwrap(), false), "y[1]");
        let unclosed = "name = \"x\"\n[pattern\nkind = 1\n";
        assert_eq!(
            field_at(unclosed, unclosed.find("[pattern").unwrap() + 8, true),
            "pattern"
        );
    }
}
