//! Bake: the precomputed lighting of a fabric under its sun positions — per yarn the shadow
//! mask `S`, and L2 and L3 on their grids — from one geometry, one ray backend and one F per
//! yarn material shared by every sun position.
//!
//! [`bake`] runs the pipeline; [`store`] writes and reads the file, refusing one whose weave
//! file or parameters have changed since (the [`fingerprint`]).

pub mod store;

use crate::geometry::{FabricGeometry, GeometryError, GeometryOptions};
use crate::light::interreflection::{self, InterreflectionParams, LitYarn};
use crate::light::radiance::{BakedLighting, Phong, YarnLighting};
use crate::light::shadow::{ShadowError, ShadowMask};
use crate::light::subsurface::SubsurfaceKernel;
use crate::light::sun::{Sun, SunError, SunParams};
use crate::optics::grid::{BssrdfGrid, BssrdfParams, GridError};
use crate::optics::{self, MediumError};
use crate::rays::select::{self, SelectError};
use crate::weave::WeaveError;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use thiserror::Error;

/// Photons per incident direction of the F baked for a bake by default: 2¹² keeps F's
/// integrals within ~1 % (the L2 kernel sums many bins) and the whole bake within seconds.
pub const DEFAULT_BAKE_PHOTONS: u64 = 1 << 12;

/// Everything besides the weave and the suns that determines a bake.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct BakeParams {
    /// Cell size of the shadow-mask grid, mm.
    pub uv_spacing_mm: f64,
    /// Photons per incident direction of each material's F.
    pub photons_per_direction: u64,
    pub interreflection: InterreflectionParams,
    /// Ray backend name (see `rays::select`).
    pub backend: String,
}

impl Default for BakeParams {
    fn default() -> Self {
        Self {
            uv_spacing_mm: GeometryOptions::default().uv_spacing_mm,
            photons_per_direction: DEFAULT_BAKE_PHOTONS,
            interreflection: InterreflectionParams::default(),
            backend: default_backend().to_owned(),
        }
    }
}

/// Embree's round curves where this build has them, else the exact obvhs segments.
pub fn default_backend() -> &'static str {
    ["embree-curve", "obvhs-segments"]
        .into_iter()
        .find(|n| select::info(n).is_ok())
        .expect("obvhs-segments is always built")
}

/// One sun position of a bake: its label (the local time as given), what fixed it, and the sun.
#[derive(Clone, Debug, Serialize)]
pub struct SunPosition {
    pub label: String,
    pub params: SunParams,
    pub sun: Sun,
}

#[derive(Debug, Error)]
pub enum BakeError {
    #[error("{path}: {error}")]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error(transparent)]
    Weave(#[from] WeaveError),
    #[error(transparent)]
    Geometry(#[from] GeometryError),
    #[error(transparent)]
    Backend(#[from] SelectError),
    // Errors are shown in the message, not chained as sources, so the CLI prints them once.
    #[error("sun position {label}: {error}")]
    Sun { label: String, error: SunError },
    #[error("material {name}: {source}")]
    Medium { name: String, source: MediumError },
    #[error("material {name}: F: {source}")]
    Bssrdf { name: String, source: GridError },
    #[error(transparent)]
    Shadow(#[from] ShadowError),
    #[error(
        "materials differ in extinction τ ({0}): the ray backends report one path length \
         through all yarns, so shadows need one τ"
    )]
    MixedTau(String),
    #[error("bake parameter {name} = {value}: {reason}")]
    Param {
        name: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("no sun positions to bake")]
    NoSuns,
}

/// What a bake made, with the baked F files it reused or wrote.
pub struct Baked {
    pub bake: store::Bake,
    /// Per distinct F: material name, whether it came from the cache, and its
    /// [`exit_anisotropy`](crate::light::subsurface::exit_anisotropy) (the error of storing
    /// L2 as Lambertian).
    pub bssrdf: Vec<(String, bool, f64)>,
}

/// Stages [`bake`] reports, for progress bars.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// F of one material is ready (`cached`: read from the cache directory).
    Bssrdf { cached: bool },
    /// One sun position is done.
    SunPosition,
}

/// `fingerprint` of a weave file's bytes and the bake's parameters and suns: any change to
/// either makes another fingerprint, so a stale bake is refused.
pub fn fingerprint(weave_bytes: &[u8], params: &BakeParams, suns: &[SunPosition]) -> String {
    let mut w = crc32fast::Hasher::new();
    w.update(weave_bytes);
    let mut p = crc32fast::Hasher::new();
    p.update(
        serde_json::to_string(params)
            .expect("params serialise")
            .as_bytes(),
    );
    for s in suns {
        p.update(s.label.as_bytes());
        p.update(
            serde_json::to_string(&s.params)
                .expect("sun serialises")
                .as_bytes(),
        );
    }
    format!(
        "weave-crc32:{:08x};params-crc32:{:08x}",
        w.finalize(),
        p.finalize()
    )
}

/// The sun for each `(label, params)`, refused below the horizon.
pub fn sun_positions(suns: &[(String, SunParams)]) -> Result<Vec<SunPosition>, BakeError> {
    suns.iter()
        .map(|(label, params)| {
            Sun::lighting(params)
                .map(|sun| SunPosition {
                    label: label.clone(),
                    params: *params,
                    sun,
                })
                .map_err(|error| BakeError::Sun {
                    label: label.clone(),
                    error,
                })
        })
        .collect()
}

/// Bakes the weave file at `weave_path` under `suns`. F of each material (and yarn radius)
/// is read from `cache_dir` when a file for exactly its parameters is there, else baked and
/// written there.
pub fn bake(
    weave_path: &Path,
    suns: &[SunPosition],
    params: &BakeParams,
    cache_dir: Option<&Path>,
    progress: &(dyn Fn(Stage) + Sync),
) -> Result<Baked, BakeError> {
    if suns.is_empty() {
        return Err(BakeError::NoSuns);
    }
    if params.photons_per_direction < 2 {
        return Err(BakeError::Param {
            name: "photons_per_direction",
            value: params.photons_per_direction.to_string(),
            reason: "must be at least 2",
        });
    }
    if params.interreflection.rays_per_cell == 0 {
        return Err(BakeError::Param {
            name: "rays_per_cell",
            value: "0".into(),
            reason: "must be at least 1",
        });
    }
    let bytes = std::fs::read(weave_path).map_err(|error| BakeError::Read {
        path: weave_path.to_owned(),
        error,
    })?;
    let fabric = crate::weave::load(weave_path)?;
    let mut taus: Vec<f64> = fabric.materials.iter().map(|m| m.tau_per_mm).collect();
    taus.dedup();
    if taus.len() > 1 {
        let list = fabric
            .materials
            .iter()
            .map(|m| format!("{} {}/mm", m.name, m.tau_per_mm))
            .collect::<Vec<_>>()
            .join(", ");
        return Err(BakeError::MixedTau(list));
    }
    let tau = taus[0];
    let options = GeometryOptions {
        uv_spacing_mm: params.uv_spacing_mm,
        ..GeometryOptions::default()
    };
    let geometry = FabricGeometry::build(&fabric, &options)?;
    let backend = select::backends(geometry.tubes(), &[params.backend.as_str()])?.remove(0);

    // One F per (material, radius): every yarn of it and every sun position share it.
    let mut keys: Vec<(usize, u64)> = geometry
        .yarns()
        .iter()
        .map(|y| (y.material(), y.radius().to_bits()))
        .collect();
    keys.sort_unstable();
    keys.dedup();
    let mut fs: Vec<BssrdfGrid> = Vec::new();
    let mut reports = Vec::new();
    for &(material, radius_bits) in &keys {
        let m = &fabric.materials[material];
        let bssrdf = BssrdfParams {
            photons_per_direction: params.photons_per_direction,
            ..BssrdfParams::for_material(m, f64::from_bits(radius_bits)).map_err(|source| {
                BakeError::Medium {
                    name: m.name.clone(),
                    source,
                }
            })?
        };
        let (f, cached) =
            cached_bssrdf(&bssrdf, cache_dir).map_err(|source| BakeError::Bssrdf {
                name: m.name.clone(),
                source,
            })?;
        progress(Stage::Bssrdf { cached });
        reports.push((
            m.name.clone(),
            cached,
            crate::light::subsurface::exit_anisotropy(&f),
        ));
        fs.push(f);
    }
    let kernels: Vec<SubsurfaceKernel> = geometry
        .yarns()
        .par_iter()
        .map(|y| {
            let key = (y.material(), y.radius().to_bits());
            let f = &fs[keys.binary_search(&key).expect("every key was baked")];
            SubsurfaceKernel::new(f, y.length())
        })
        .collect();
    let phongs: Vec<Phong> = geometry
        .yarns()
        .iter()
        .map(|y| Phong::from_material(&fabric.materials[y.material()]))
        .collect();

    let mut times = Vec::with_capacity(suns.len());
    for s in suns {
        let to_sun = s.sun.direction();
        let irradiance = s.sun.rgb;
        let masks = (0..geometry.yarns().len())
            .map(|y| ShadowMask::compute(&geometry, backend.as_ref(), y, to_sun, tau))
            .collect::<Result<Vec<_>, _>>()?;
        let l2: Vec<_> = geometry
            .yarns()
            .par_iter()
            .zip(&kernels)
            .zip(&masks)
            .map(|((y, k), mask)| {
                store::as_stored(&k.gather(&k.sun_power(y, mask, to_sun, irradiance)))
            })
            .collect();
        let lit: Vec<LitYarn<'_>> = (0..geometry.yarns().len())
            .map(|y| LitYarn {
                phong: phongs[y],
                shadow: &masks[y],
                kernel: &kernels[y],
                l2: &l2[y],
            })
            .collect();
        let l3 = interreflection::one_bounce(
            &geometry,
            backend.as_ref(),
            &lit,
            to_sun,
            irradiance,
            &params.interreflection,
        );
        let yarns = masks
            .into_iter()
            .zip(l2)
            .zip(l3)
            .enumerate()
            .map(|(y, ((shadow, l2), l3))| YarnLighting {
                length_mm: geometry.yarns()[y].length(),
                phong: phongs[y],
                shadow,
                l2,
                l3,
            })
            .collect();
        times.push(store::BakedTime {
            label: s.label.clone(),
            sun: serde_json::to_value(s).expect("sun serialises"),
            lighting: BakedLighting {
                to_sun,
                irradiance,
                yarns,
            },
        });
        progress(Stage::SunPosition);
    }
    Ok(Baked {
        bake: store::Bake {
            fingerprint: fingerprint(&bytes, params, suns),
            weave: weave_path.display().to_string(),
            params: params.clone(),
            times,
        },
        bssrdf: reports,
    })
}

/// F for `params` from `cache_dir` if a file for exactly these parameters is there; else
/// baked (and written there, best effort: a read-only cache only costs the next run time).
fn cached_bssrdf(
    params: &BssrdfParams,
    cache_dir: Option<&Path>,
) -> Result<(BssrdfGrid, bool), GridError> {
    let path = cache_dir.map(|dir| {
        let key = serde_json::to_string(params).expect("params serialise");
        dir.join(format!(
            "bssrdf-{:08x}.safetensors",
            crc32fast::hash(key.as_bytes())
        ))
    });
    if let Some(p) = &path
        && let Ok(f) = optics::store::load_expecting(p, params)
    {
        return Ok((f, true));
    }
    let (f, _) = BssrdfGrid::bake(params, || {})?;
    if let Some(p) = &path {
        let _ = std::fs::create_dir_all(cache_dir.expect("path implies dir"))
            .map_err(|_| ())
            .and_then(|()| optics::store::save(p, &f).map_err(|_| ()));
    }
    Ok((f, false))
}
