//! A bake part: the tables of a range of a bake's baked yarns under a run of its sun
//! positions, as a plan's yarn-range unit writes them ([`super::plan`]) and the merge joins
//! them into the bake file ([`join`]).
//!
//! A tensor file ([`crate::tensor_file`]) of format `weavelight.bake-part`, its tensors named
//! and stored as in the bake file ([`super::store`]), so that the merged file is the
//! single-machine bake byte for byte: `yarn_length_mm` and `phong` of every yarn (the merged
//! file needs them whole), `t{i}.to_sun`, `t{i}.irradiance` and `t{i}.yarn_representative`
//! per sun position, and `t{i}.y{j}.S`, `.L2`, `.L2_lobes`, `.L3` of the range's yarns `j`
//! only. Metadata: `fingerprint` (the unit's: its bake's with the range, so the part of
//! another range, plan or weave is told apart), `first_yarn` and `yarns` (the range among the
//! baked yarns, the repeat representatives in yarn order), `suns`, `l2_exit_basis`; the tensor
//! file's checksum covers them all, so a damaged part is refused.
//!
//! The repeat classes are per sun position ([`super::store`]), so each sun has its own list of
//! baked yarns; a range counts positions in each sun's list, and the ranges of a bake tile
//! the longest of them (a sun with fewer baked yarns has fewer, or none, in the last ranges).

use super::repeat::RepeatClasses;
use super::store::{self, BakeStoreError, YarnSurface};
use crate::light::exit_basis::ExitBasis;
use crate::light::radiance::{BakedLighting, YarnLighting};
use crate::tensor_file::{self, Format, Tensor, TensorFile};
use glam::DVec3;
use std::ops::Range;
use std::path::{Path, PathBuf};

/// The metadata's `format` of a bake part.
pub const FORMAT: &str = "weavelight.bake-part";
/// The bake part's format version: 2 holds the repeat classes per sun position.
pub const FORMAT_VERSION: u32 = 2;
const FILE_FORMAT: Format = Format {
    name: FORMAT,
    version: FORMAT_VERSION,
};

/// A bake part in memory.
#[derive(Clone, Debug)]
pub struct BakePart {
    /// The unit's fingerprint ([`range_fingerprint`] of its bake's).
    pub fingerprint: String,
    /// The range's first position among the bake's baked yarns.
    pub first_yarn: usize,
    /// Baked yarns in the range.
    pub yarns: usize,
    /// Every yarn's length and surface.
    surfaces: Vec<YarnSurface>,
    /// The part under each of its sun positions, in order.
    pub times: Vec<PartTime>,
}

/// A bake part under one sun position.
#[derive(Clone, Debug)]
pub struct PartTime {
    /// Unit direction towards the sun.
    pub to_sun: DVec3,
    /// The sun's irradiance per channel.
    pub irradiance: [f64; 3],
    /// Which yarn's tables each yarn uses under this sun (the baked yarns are its
    /// representatives).
    pub repeat: RepeatClasses,
    /// The tables of the range's baked yarns under this sun, in order.
    pub tables: Vec<YarnLighting>,
}

/// The fingerprint of a unit that bakes the baked yarns `range` of a bake whose own
/// fingerprint is `bake`: the bake's with the range appended, so that it differs per range.
pub fn range_fingerprint(bake: &str, range: &Range<usize>) -> String {
    format!("{bake};baked-yarns:{}..{}", range.start, range.end)
}

/// The yarns `repeat` bakes (its representatives), in yarn order: what yarn ranges count.
pub fn baked_yarns(repeat: &RepeatClasses) -> Vec<usize> {
    (0..repeat.table().len())
        .filter(|&y| repeat.is_representative(y))
        .collect()
}

/// Every yarn's length and surface in `lighting`, for [`BakePart::new`].
pub(super) fn surfaces_of(lighting: &BakedLighting) -> Vec<YarnSurface> {
    lighting
        .yarns
        .iter()
        .map(|y| YarnSurface {
            length_mm: y.length_mm,
            phong: y.phong,
        })
        .collect()
}

/// The geometry's yarns of the baked yarns `range` under `repeat` (positions among its
/// representatives, those past its last one left out).
pub fn range_yarns(repeat: &RepeatClasses, range: Range<usize>) -> Vec<usize> {
    baked_yarns(repeat)
        .into_iter()
        .skip(range.start)
        .take(range.len())
        .collect()
}

impl PartTime {
    /// The tables in `lighting` of the baked yarns `range` of `repeat`.
    pub(super) fn of_range(
        lighting: &BakedLighting,
        repeat: &RepeatClasses,
        range: Range<usize>,
    ) -> Self {
        Self {
            to_sun: lighting.to_sun,
            irradiance: lighting.irradiance,
            repeat: repeat.clone(),
            tables: range_yarns(repeat, range)
                .into_iter()
                .map(|y| lighting.yarns[y].clone())
                .collect(),
        }
    }
}

impl BakePart {
    /// The part of the baked yarns `range` (positions among each sun's representatives) with
    /// every yarn's `surfaces` and the range's tables under each sun, `times`.
    pub(super) fn new(
        fingerprint: String,
        range: Range<usize>,
        surfaces: Vec<YarnSurface>,
        times: Vec<PartTime>,
    ) -> Self {
        Self {
            fingerprint,
            first_yarn: range.start,
            yarns: range.len(),
            surfaces,
            times,
        }
    }

    /// The range among the baked yarns.
    fn range(&self) -> Range<usize> {
        self.first_yarn..self.first_yarn + self.yarns
    }
}

/// The most baked yarns of any of `times`: what the ranges of a run of suns tile.
fn most_baked(times: &[PartTime]) -> usize {
    times
        .iter()
        .map(|t| baked_yarns(&t.repeat).len())
        .max()
        .unwrap_or(0)
}

/// Writes `part` to `path` atomically (a temporary file renamed); returns its size in bytes.
pub fn save(path: &Path, part: &BakePart) -> Result<usize, BakeStoreError> {
    let unsupported = |reason: &str| BakeStoreError::Unsupported {
        path: path.to_owned(),
        reason: reason.to_owned(),
    };
    // A sun with fewer baked yarns than the run's most may have none in this range.
    let basis = part
        .times
        .iter()
        .flat_map(|t| &t.tables)
        .next()
        .map(|y| y.l2.basis())
        .ok_or_else(|| unsupported("a bake part of no sun position or no yarn"))?;
    let uniform = part
        .times
        .iter()
        .flat_map(|t| &t.tables)
        .all(|y| y.l2.basis() == basis);
    if basis.ratio_bounds().is_none() || !uniform {
        return Err(unsupported(
            "L2 must be on one Zernike exit basis for every yarn",
        ));
    }
    let mut tensors: Vec<Tensor> = Vec::from(store::surfaces_tensors(&part.surfaces));
    for (i, t) in part.times.iter().enumerate() {
        tensors.push(Tensor::f64s(
            format!("t{i}.to_sun"),
            vec![3],
            &t.to_sun.to_array(),
        ));
        tensors.push(Tensor::f64s(
            format!("t{i}.irradiance"),
            vec![3],
            &t.irradiance,
        ));
        tensors.extend(store::repeat_tensor(i, &t.repeat));
        for (j, yarn) in range_yarns(&t.repeat, part.range())
            .into_iter()
            .zip(&t.tables)
        {
            tensors.extend(store::yarn_tensors(&format!("t{i}.y{j}"), yarn));
        }
    }
    let metadata = [
        ("fingerprint", part.fingerprint.clone()),
        ("first_yarn", part.first_yarn.to_string()),
        ("yarns", part.yarns.to_string()),
        ("suns", part.times.len().to_string()),
        ("l2_exit_basis", basis.name()),
        ("sky", has_sky(part).to_string()),
    ];
    Ok(tensor_file::write(path, FILE_FORMAT, &metadata, tensors)?)
}

/// Whether the part's tables include the sky's (all of them do, or none).
fn has_sky(part: &BakePart) -> bool {
    part.times
        .iter()
        .flat_map(|t| &t.tables)
        .any(|y| y.sky.is_some())
}

/// Reads and checks a bake part: its format, checksum, and a range within its baked yarns.
pub fn load(path: &Path) -> Result<BakePart, BakeStoreError> {
    let file = TensorFile::open(path, FILE_FORMAT)?;
    let count = |key: &str| -> Result<usize, BakeStoreError> {
        let text = file.field(key)?;
        text.parse()
            .map_err(|e| file.field_error(key, format!("{text}: {e}")).into())
    };
    let (first_yarn, yarns, suns) = (count("first_yarn")?, count("yarns")?, count("suns")?);
    let basis_name = file.field("l2_exit_basis")?;
    let basis = ExitBasis::from_name(basis_name)
        .filter(|b| b.ratio_bounds().is_some())
        .ok_or_else(|| file.field_error("l2_exit_basis", format!("unknown basis {basis_name}")))?;
    if suns == 0 {
        return Err(file.field_error("suns", "no sun position").into());
    }
    let sky = match file.field("sky")? {
        "true" => true,
        "false" => false,
        other => {
            return Err(file
                .field_error("sky", format!("{other} is not true or false"))
                .into());
        }
    };
    let tables = store::Tables {
        l2_basis: basis,
        sky,
    };
    let surfaces = store::read_surfaces(&file)?;
    let mut part = BakePart {
        fingerprint: file.field("fingerprint")?.to_owned(),
        first_yarn,
        yarns,
        surfaces,
        times: Vec::new(),
    };
    for i in 0..suns {
        let v3 = |name: &str| -> Result<[f64; 3], BakeStoreError> {
            let t = file.tensor_shaped(
                &format!("t{i}.{name}"),
                crate::tensor_file::Dtype::F64,
                &[3],
            )?;
            Ok(t.f64s().try_into().expect("shape [3]"))
        };
        let repeat = store::read_repeat(&file, i, part.surfaces.len())?;
        let tables = range_yarns(&repeat, part.range())
            .into_iter()
            .map(|j| store::read_yarn(&file, &format!("t{i}.y{j}"), &part.surfaces[j], tables))
            .collect::<Result<_, _>>()?;
        part.times.push(PartTime {
            to_sun: DVec3::from_array(v3("to_sun")?),
            irradiance: v3("irradiance")?,
            repeat,
            tables,
        });
    }
    let most = most_baked(&part.times);
    if yarns == 0 || first_yarn.saturating_add(yarns) > most {
        return Err(store::inconsistent(
            &file,
            format!(
                "yarn range {first_yarn}..{} is not within its {most} baked yarns",
                first_yarn.saturating_add(yarns),
            ),
        ));
    }
    Ok(part)
}

/// The lighting under each sun position of the parts `parts` (each read from its path) that
/// together hold every baked yarn of one run of sun positions, in range order: every yarn's
/// tables (a shared yarn's those of its representative, with its own surface), with that
/// sun's repeat classes. Refuses parts that do not tile the baked yarns or disagree on the
/// weave (yarns, surfaces, repeat classes) or the suns.
pub fn join(
    parts: &[(PathBuf, BakePart)],
) -> Result<Vec<(RepeatClasses, BakedLighting)>, BakeStoreError> {
    let inconsistent = |path: &Path, reason: String| BakeStoreError::Inconsistent {
        path: path.to_owned(),
        reason,
    };
    let (first_path, first) = parts
        .first()
        .ok_or_else(|| inconsistent(Path::new(""), "no parts to join".into()))?;
    let most = most_baked(&first.times);
    let mut next = 0;
    for (path, p) in parts {
        let same_repeat = p.times.len() == first.times.len()
            && p.times
                .iter()
                .zip(&first.times)
                .all(|(a, b)| a.repeat == b.repeat);
        if !same_repeat || p.surfaces != first.surfaces {
            return Err(inconsistent(
                path,
                format!(
                    "its yarns or repeat classes differ from those of {}",
                    first_path.display()
                ),
            ));
        }
        if p.times.len() != first.times.len()
            || p.times.iter().zip(&first.times).any(|(a, b)| {
                a.to_sun.to_array().map(f64::to_bits) != b.to_sun.to_array().map(f64::to_bits)
                    || a.irradiance.map(f64::to_bits) != b.irradiance.map(f64::to_bits)
            })
        {
            return Err(inconsistent(
                path,
                format!("its suns differ from those of {}", first_path.display()),
            ));
        }
        let whole = p
            .times
            .iter()
            .all(|t| t.tables.len() == range_yarns(&t.repeat, p.range()).len());
        if !whole {
            return Err(inconsistent(
                path,
                "it holds another number of tables than its range's baked yarns".into(),
            ));
        }
        if p.first_yarn != next {
            return Err(inconsistent(
                path,
                format!(
                    "holds baked yarns {}..{} where {next} comes next",
                    p.first_yarn,
                    p.first_yarn + p.yarns
                ),
            ));
        }
        next += p.yarns;
    }
    if next != most {
        return Err(inconsistent(
            &parts[parts.len() - 1].0,
            format!("the parts end at baked yarn {next} of {most}"),
        ));
    }
    let lighting = (0..first.times.len())
        .map(|i| {
            let repeat = &first.times[i].repeat;
            let mut tables = parts.iter().flat_map(|(_, p)| &p.times[i].tables);
            let mut yarns: Vec<YarnLighting> = Vec::with_capacity(first.surfaces.len());
            for (j, surface) in first.surfaces.iter().enumerate() {
                let rep = repeat.representative(j);
                let tables = if rep == j {
                    tables
                        .next()
                        .expect("the parts tile the baked yarns")
                        .clone()
                } else {
                    yarns[rep].clone()
                };
                yarns.push(YarnLighting {
                    length_mm: surface.length_mm,
                    phong: surface.phong,
                    ..tables
                });
            }
            let lighting = BakedLighting {
                to_sun: first.times[i].to_sun,
                irradiance: first.times[i].irradiance,
                // The sky model is the bake's, which a part does not hold: the bake file's
                // reader makes it from the bake's parameters.
                sky: None,
                yarns,
            };
            (repeat.clone(), lighting)
        })
        .collect();
    Ok(lighting)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::light::radiance::{Phong, RadianceGrid};
    use crate::light::shadow::ShadowMask;

    /// Yarn `j`'s tables: a 1 × 1 grid whose shadow is `j / 10`, so that each can be told apart.
    fn table(j: usize) -> YarnLighting {
        YarnLighting {
            length_mm: 1.0 + j as f64,
            phong: Phong {
                kd: [0.1; 3],
                ks: 0.0,
                exponent: 1.0,
            },
            shadow: std::sync::Arc::new(
                ShadowMask::from_values(1, 1, vec![j as f32 / 10.0]).unwrap(),
            ),
            l2: std::sync::Arc::new(RadianceGrid::zeros(1, 1)),
            l3: std::sync::Arc::new(RadianceGrid::zeros(1, 1)),
            sky: None,
        }
    }

    /// The part of the yarns `range` of 4 unshared yarns under one sun towards `to_sun`.
    fn part_of(range: Range<usize>, to_sun: DVec3) -> (PathBuf, BakePart) {
        part_under(range, &[(RepeatClasses::unshared(4), to_sun)])
    }

    /// The part of the baked yarns `range` of 4 yarns under suns towards `suns`' directions,
    /// each with its classes.
    fn part_under(range: Range<usize>, suns: &[(RepeatClasses, DVec3)]) -> (PathBuf, BakePart) {
        let surfaces = (0..4)
            .map(|j| YarnSurface {
                length_mm: table(j).length_mm,
                phong: table(j).phong,
            })
            .collect();
        let times = suns
            .iter()
            .map(|(repeat, to_sun)| PartTime {
                to_sun: *to_sun,
                irradiance: [1.0; 3],
                repeat: repeat.clone(),
                tables: range_yarns(repeat, range.clone())
                    .into_iter()
                    .map(table)
                    .collect(),
            })
            .collect();
        let path = PathBuf::from(format!("part-{}-{}", range.start, range.end));
        (path, BakePart::new("f".into(), range, surfaces, times))
    }

    #[test]
    fn parts_that_tile_the_baked_yarns_join_in_yarn_order() {
        let parts = [part_of(0..1, DVec3::Z), part_of(1..4, DVec3::Z)];
        let lighting = join(&parts).unwrap();
        assert_eq!(lighting.len(), 1);
        assert_eq!(lighting[0].0, RepeatClasses::unshared(4));
        assert_eq!(lighting[0].1.yarns, (0..4).map(table).collect::<Vec<_>>());
    }

    #[test]
    fn each_sun_joins_its_own_baked_yarns() {
        // Under the low sun every yarn is baked; under the high one yarn 3 shares yarn 1's
        // tables, so the high sun's baked yarns are 0, 1, 2 and the range 2..4 holds yarn 2
        // alone.
        let high = RepeatClasses::from_table(vec![0, 1, 2, 1]).unwrap();
        let suns = [
            (RepeatClasses::unshared(4), DVec3::X),
            (high.clone(), DVec3::Z),
        ];
        let parts = [part_under(0..2, &suns), part_under(2..4, &suns)];
        assert_eq!(parts[1].1.times[1].tables.len(), 1);
        let lighting = join(&parts).unwrap();
        assert_eq!(lighting[0].1.yarns, (0..4).map(table).collect::<Vec<_>>());
        assert_eq!(lighting[1].0, high);
        let shadow = |j: usize| lighting[1].1.yarns[j].shadow.values()[0];
        assert_eq!(
            (0..4).map(shadow).collect::<Vec<_>>(),
            [0.0, 0.1, 0.2, 0.1],
            "yarn 3 has yarn 1's tables"
        );
        assert_eq!(lighting[1].1.yarns[3].length_mm, 4.0, "and its own surface");
    }

    #[test]
    fn parts_with_a_gap_an_overlap_a_missing_end_or_other_suns_are_refused() {
        let z = DVec3::Z;
        let cases = [
            (
                vec![part_of(0..1, z), part_of(2..4, z)],
                "where 1 comes next",
            ),
            (
                vec![part_of(0..2, z), part_of(1..4, z)],
                "where 2 comes next",
            ),
            (vec![part_of(0..3, z)], "end at baked yarn 3 of 4"),
            (
                vec![part_of(0..2, z), part_of(2..4, DVec3::X)],
                "its suns differ",
            ),
        ];
        for (parts, expected) in cases {
            let error = join(&parts).unwrap_err().to_string();
            assert!(error.contains(expected), "{error}");
        }
    }
}
