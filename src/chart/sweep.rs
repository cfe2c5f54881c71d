//! What a chart varies: each sweep is one approximation of the baked method, a curve of
//! points that differ from the default bake in that one parameter only.
//!
//! F is baked afresh for every point of the `photons` and `incident-grid` sweeps (its cost is
//! what they vary) and read from the cache for every other point (a cache warmed before the
//! first point, so no point pays for it).

use crate::bake::{BakeParams, SkyLight};
use crate::light::interreflection::InterreflectionParams;
use crate::rays::select;
use serde::Serialize;
use std::fmt;
use std::str::FromStr;

/// One named sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Sweep {
    /// Photons per incident direction of F.
    Photons,
    /// F's incident-direction cells, θ_l × φ_l.
    IncidentGrid,
    /// Cell size of the shadow-mask `(u, v)` grid.
    UvGrid,
    /// N-gon triangle tubes (N = 6, 8, 12, 24) against the round curves.
    TubeSides,
    /// Embree against obvhs on the same round solid.
    Backend,
    /// L3 off, and its rays per cell.
    L3,
    /// L3's bounces between yarns.
    L3Bounces,
    /// The sky's rays per L2 cell (no points when the chart has no sky).
    SkyRays,
    /// Camera samples per pixel of the baked render (stratified, box filter), one bake.
    PixelSamples,
    /// The reference renderer's own convergence: low-spp renders against the truth.
    Reference,
    /// F's own error against an F of 100× the photons (its own chart).
    Bssrdf,
}

impl Sweep {
    /// Every sweep, in the order the chart runs them.
    pub const ALL: [Sweep; 11] = [
        Sweep::Photons,
        Sweep::IncidentGrid,
        Sweep::UvGrid,
        Sweep::TubeSides,
        Sweep::Backend,
        Sweep::L3,
        Sweep::L3Bounces,
        Sweep::SkyRays,
        Sweep::PixelSamples,
        Sweep::Reference,
        Sweep::Bssrdf,
    ];

    /// The sweep's name, as the command line and CSV files spell it.
    pub fn name(self) -> &'static str {
        match self {
            Sweep::Photons => "photons",
            Sweep::IncidentGrid => "incident-grid",
            Sweep::UvGrid => "uv-grid",
            Sweep::TubeSides => "tube-sides",
            Sweep::Backend => "backend",
            Sweep::L3 => "l3",
            Sweep::L3Bounces => "l3-bounces",
            Sweep::SkyRays => "sky-rays",
            Sweep::PixelSamples => "pixel-samples",
            Sweep::Reference => "reference",
            Sweep::Bssrdf => "bssrdf",
        }
    }

    /// Whether the sweep's points are baked renders (not the reference renderer's or F's own).
    pub fn is_baked(self) -> bool {
        !matches!(self, Sweep::Reference | Sweep::Bssrdf)
    }
}

impl fmt::Display for Sweep {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for Sweep {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Sweep::ALL
            .into_iter()
            .find(|w| w.name() == s)
            .ok_or_else(|| {
                let names: Vec<&str> = Sweep::ALL.iter().map(|w| w.name()).collect();
                format!("unknown sweep {s:?} (known: {})", names.join(", "))
            })
    }
}

/// One baked point to measure.
#[derive(Clone, Debug, Serialize)]
pub struct PointSpec {
    /// The parameter this point sweeps.
    pub sweep: Sweep,
    /// The curve it belongs to on the chart.
    pub series: String,
    /// What makes it this point, e.g. `4096 photons`.
    pub label: String,
    /// The swept parameter's value.
    pub value: f64,
    /// The bake parameters of this point.
    pub params: BakeParams,
    /// F baked for this point (not read from the cache).
    pub recompute_f: bool,
    /// The point is the chart's default bake.
    pub is_default: bool,
    /// Camera samples per pixel of its render (the plan's `baked_spp` for every sweep but
    /// [`Sweep::PixelSamples`]).
    pub spp: usize,
}

/// F's error sweep: photon counts, the reference count and the incident cells compared.
#[derive(Clone, Debug, Serialize)]
pub struct BssrdfPlan {
    /// Photons per direction of each F compared with the reference.
    pub photons: Vec<u64>,
    /// Photons per direction of the reference F (100× the default).
    pub reference_photons: u64,
    /// Incident cells (θ_l index × φ_l cells + φ_l index) the error is measured on.
    pub cells: Vec<usize>,
}

/// Everything one chart run measures.
#[derive(Clone, Debug, Serialize)]
pub struct Plan {
    /// The default bake every baked point varies.
    pub base: BakeParams,
    /// The baked points to measure.
    pub points: Vec<PointSpec>,
    /// Width of every image, pixels.
    pub width: usize,
    /// Height of every image, pixels.
    pub height: usize,
    /// Samples per pixel of the baked images.
    pub baked_spp: usize,
    /// Samples per pixel of the truth image (the reference renderer's) the errors are
    /// measured against.
    pub reference_spp: usize,
    /// Samples per pixel of the reference renderer's convergence points.
    pub convergence_spp: Vec<usize>,
    /// F's error sweep.
    pub bssrdf: BssrdfPlan,
}

/// The values each sweep takes.
struct Grid {
    photons: Vec<u64>,
    incident: Vec<usize>,
    uv_mm: Vec<f64>,
    sides: Vec<usize>,
    mesh_families: Vec<&'static str>,
    backends: Vec<&'static str>,
    l3_rays: Vec<u32>,
    l3_bounces: Vec<u32>,
    sky_rays: Vec<u32>,
    pixel_samples: Vec<usize>,
}

impl Plan {
    /// The full chart: the product's defaults (`BakeParams::default()`, F's 16 × 16 incident
    /// cells, the renderer's default samples per pixel) at 160 × 120 pixels, a 1024-spp truth
    /// image at full transport; `sky` is every bake's second light (and the truth's), `None`
    /// charts the sun alone.
    pub fn full(sweeps: &[Sweep], sky: Option<SkyLight>) -> Self {
        let base = BakeParams {
            sky,
            ..BakeParams::default()
        };
        let grid = Grid {
            photons: vec![256, 1024, 4096, 16384, 65536],
            incident: vec![4, 8, 16, 32],
            uv_mm: vec![0.08, 0.04, 0.02, 0.01],
            sides: vec![6, 8, 12, 24],
            mesh_families: vec!["embree-mesh", "obvhs-mesh"],
            backends: vec!["embree-curve", "embree-segments", "obvhs-segments"],
            l3_rays: vec![0, 8, 32, 128],
            l3_bounces: vec![1, 2, 3, 4],
            sky_rays: vec![4, 8, 16, 32, 64],
            pixel_samples: vec![1, 4, 16, 64, 256],
        };
        let bssrdf = BssrdfPlan {
            photons: vec![256, 1024, 4096, 16384, 65536],
            reference_photons: 100 * crate::optics::grid::DEFAULT_PHOTONS_PER_DIRECTION,
            // Normal to near-grazing incidence, all around the axis.
            cells: vec![
                0,
                3 * 16 + 5,
                6 * 16 + 10,
                9 * 16 + 2,
                12 * 16 + 13,
                15 * 16 + 7,
            ],
        };
        let sizes = Sizes {
            image: (160, 120),
            // What a user's render takes: the error of the default, antialiasing included.
            baked_spp: crate::render::integrator::DEFAULT_SAMPLES_PER_PIXEL,
            reference_spp: 1024,
            convergence_spp: vec![4, 16, 64, 256],
        };
        Self::build(base, 16, sweeps, &grid, sizes, bssrdf)
    }

    /// The CI-sized chart: a coarse default (8 × 8 incident cells, 256 photons, 0.08 mm cells,
    /// 2 L3 rays per cell), 32 × 24 pixels, 16 spp baked, a 256-spp truth image, two or three
    /// points per sweep; `sky` as in [`full`](Self::full).
    pub fn quick(sweeps: &[Sweep], sky: Option<SkyLight>) -> Self {
        let base = BakeParams {
            sky,
            uv_spacing_mm: 0.08,
            photons_per_direction: 256,
            interreflection: InterreflectionParams {
                rays_per_cell: 2,
                ..InterreflectionParams::default()
            },
            incident_cells: Some([8, 8]),
            ..BakeParams::default()
        };
        let grid = Grid {
            photons: vec![64, 256, 1024],
            incident: vec![4, 8],
            uv_mm: vec![0.16, 0.08],
            sides: vec![6, 24],
            mesh_families: vec!["embree-mesh"],
            backends: vec!["embree-curve", "obvhs-segments"],
            l3_rays: vec![0, 2],
            l3_bounces: vec![1, 3],
            sky_rays: vec![4, 32],
            pixel_samples: vec![1, 4, 16],
        };
        let bssrdf = BssrdfPlan {
            photons: vec![64, 256, 1024],
            reference_photons: 100 * 1024,
            cells: vec![0, 9 * 16 + 2],
        };
        let sizes = Sizes {
            image: (32, 24),
            baked_spp: 16,
            reference_spp: 256,
            convergence_spp: vec![4, 16, 64],
        };
        Self::build(base, 8, sweeps, &grid, sizes, bssrdf)
    }

    /// The plan of `sweeps` over `base` (whose `None` incident cells mean `base_incident`):
    /// each sweep's points from `grid`, in the order of `sweeps`, then the sizes.
    fn build(
        base: BakeParams,
        base_incident: usize,
        sweeps: &[Sweep],
        grid: &Grid,
        sizes: Sizes,
        mut bssrdf: BssrdfPlan,
    ) -> Self {
        let mut points = Vec::new();
        for &sweep in sweeps {
            for v in grid.variants(sweep, &base) {
                let spp = v.spp.unwrap_or(sizes.baked_spp);
                points.push(PointSpec {
                    sweep,
                    is_default: same_bake(&v.params, &base, base_incident)
                        && spp == sizes.baked_spp,
                    series: v.series,
                    label: v.label,
                    value: v.value,
                    params: v.params,
                    recompute_f: matches!(sweep, Sweep::Photons | Sweep::IncidentGrid),
                    spp,
                });
            }
        }
        if !sweeps.contains(&Sweep::Bssrdf) {
            bssrdf.photons.clear();
        }
        let Sizes {
            image: (width, height),
            baked_spp,
            reference_spp,
            mut convergence_spp,
        } = sizes;
        if !sweeps.contains(&Sweep::Reference) {
            convergence_spp.clear();
        }
        Self {
            base,
            points,
            width,
            height,
            baked_spp,
            reference_spp,
            convergence_spp,
            bssrdf,
        }
    }

    /// Overrides the image size (both plans' sizes are defaults of the CLI).
    pub fn with_image(mut self, width: usize, height: usize) -> Self {
        (self.width, self.height) = (width, height);
        self
    }
}

/// One bake of a sweep, before the plan marks it: its curve, label, swept value and bake.
struct Variant {
    series: String,
    label: String,
    value: f64,
    params: BakeParams,
    /// Its render's samples per pixel, where the sweep varies them.
    spp: Option<usize>,
}

impl Variant {
    fn new(series: &str, label: String, value: f64, params: BakeParams) -> Self {
        Self {
            series: series.to_owned(),
            label,
            value,
            params,
            spp: None,
        }
    }
}

impl Grid {
    /// The bakes `sweep` measures, each `base` with the swept parameter changed, in order;
    /// backends this build lacks are left out. None for the sweeps that are not baked.
    fn variants(&self, sweep: Sweep, base: &BakeParams) -> Vec<Variant> {
        match sweep {
            Sweep::Photons => self.photons_variants(base),
            Sweep::IncidentGrid => self.incident_variants(base),
            Sweep::UvGrid => self.uv_variants(base),
            Sweep::TubeSides => self.tube_sides_variants(base),
            Sweep::Backend => self.backend_variants(base),
            Sweep::L3 => self.l3_variants(base),
            Sweep::L3Bounces => self.l3_bounces_variants(base),
            Sweep::SkyRays => self.sky_rays_variants(base),
            Sweep::PixelSamples => self
                .pixel_samples
                .iter()
                .map(|&n| Variant {
                    spp: Some(n),
                    ..Variant::new(
                        "samples per pixel",
                        format!("{n} spp"),
                        n as f64,
                        base.clone(),
                    )
                })
                .collect(),
            Sweep::Reference | Sweep::Bssrdf => Vec::new(),
        }
    }

    fn photons_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.photons
            .iter()
            .map(|&n| {
                let params = BakeParams {
                    photons_per_direction: n,
                    ..base.clone()
                };
                Variant::new(
                    "photons per direction",
                    format!("{n} photons"),
                    n as f64,
                    params,
                )
            })
            .collect()
    }

    fn incident_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.incident
            .iter()
            .map(|&n| {
                let params = BakeParams {
                    incident_cells: Some([n, n]),
                    ..base.clone()
                };
                Variant::new(
                    "incident grid",
                    format!("{n}×{n} incident"),
                    n as f64,
                    params,
                )
            })
            .collect()
    }

    fn uv_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.uv_mm
            .iter()
            .map(|&mm| {
                let params = BakeParams {
                    uv_spacing_mm: mm,
                    ..base.clone()
                };
                Variant::new(
                    "(u,v) grid",
                    format!("{} µm cells", mm * 1000.0),
                    mm,
                    params,
                )
            })
            .collect()
    }

    /// Every mesh family at every side count, then the round curves they approximate.
    fn tube_sides_variants(&self, base: &BakeParams) -> Vec<Variant> {
        let mut out = Vec::new();
        for &family in &self.mesh_families {
            for &sides in &self.sides {
                let name = select::mesh_backend_name(family, sides);
                if !available(name) {
                    continue;
                }
                let params = BakeParams {
                    backend: name.to_owned(),
                    ..base.clone()
                };
                out.push(Variant::new(
                    &format!("{family}, N sides"),
                    format!("{family} {sides} sides"),
                    sides as f64,
                    params,
                ));
            }
        }
        if available("embree-curve") {
            let params = BakeParams {
                backend: "embree-curve".into(),
                ..base.clone()
            };
            out.push(Variant::new(
                "round (embree-curve)",
                "round curves".into(),
                f64::INFINITY,
                params,
            ));
        }
        out
    }

    fn backend_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.backends
            .iter()
            .enumerate()
            .filter(|(_, name)| available(name))
            .map(|(i, &name)| {
                let params = BakeParams {
                    backend: name.to_owned(),
                    ..base.clone()
                };
                Variant::new("ray backend", name.to_owned(), i as f64, params)
            })
            .collect()
    }

    fn l3_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.l3_rays
            .iter()
            .map(|&rays| {
                let l3 = InterreflectionParams {
                    rays_per_cell: rays,
                    ..base.interreflection
                };
                let label = if rays == 0 {
                    "L3 off".to_owned()
                } else {
                    format!("L3 {rays} rays")
                };
                Variant::new(
                    "L3 rays per cell",
                    label,
                    f64::from(rays),
                    with_l3(base, l3),
                )
            })
            .collect()
    }

    fn l3_bounces_variants(&self, base: &BakeParams) -> Vec<Variant> {
        self.l3_bounces
            .iter()
            .map(|&bounces| {
                let l3 = InterreflectionParams {
                    bounces,
                    ..base.interreflection
                };
                let label = match bounces {
                    1 => "1 bounce".to_owned(),
                    n => format!("{n} bounces"),
                };
                Variant::new("L3 bounces", label, f64::from(bounces), with_l3(base, l3))
            })
            .collect()
    }
}

impl Grid {
    /// The sky's rays per cell, none when `base` has no sky.
    fn sky_rays_variants(&self, base: &BakeParams) -> Vec<Variant> {
        let Some(sky) = base.sky else {
            return Vec::new();
        };
        self.sky_rays
            .iter()
            .map(|&rays| {
                let params = BakeParams {
                    sky: Some(SkyLight {
                        rays_per_cell: rays,
                        ..sky
                    }),
                    ..base.clone()
                };
                Variant::new(
                    "sky rays per cell",
                    format!("sky {rays} rays"),
                    f64::from(rays),
                    params,
                )
            })
            .collect()
    }
}

/// `base` with L3's estimator `l3`.
fn with_l3(base: &BakeParams, l3: InterreflectionParams) -> BakeParams {
    BakeParams {
        interreflection: l3,
        ..base.clone()
    }
}

/// Whether this build has the ray backend `name`.
fn available(name: &str) -> bool {
    select::info(name).is_ok()
}

/// Image and sample counts of a plan.
struct Sizes {
    image: (usize, usize),
    baked_spp: usize,
    reference_spp: usize,
    convergence_spp: Vec<usize>,
}

/// Whether two bakes are the same once `None` incident cells are read as `default_incident`.
fn same_bake(a: &BakeParams, b: &BakeParams, default_incident: usize) -> bool {
    let cells = |p: &BakeParams| p.incident_cells.unwrap_or([default_incident; 2]);
    BakeParams {
        incident_cells: None,
        ..a.clone()
    } == BakeParams {
        incident_cells: None,
        ..b.clone()
    } && cells(a) == cells(b)
}
