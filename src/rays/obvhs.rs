//! The pure-Rust backends, on obvhs 0.4 compressed wide BVHs (CwBvh):
//!
//! - [`ObvhsSegments`] (`obvhs-segments`): the BVH over the boxes of the exact segment pieces
//!   ([`SegmentCylinder`]); attenuation sums the pieces' exact chords in an any-hit traversal,
//!   closest hit and occlusion take the first real surface of each candidate piece.
//! - [`ObvhsMesh`] (`obvhs-mesh`): the BVH over the triangles of the N-gon tubes; attenuation
//!   collects every crossing of the line through the scene and walks them yarn by yarn
//!   ([`YarnTriangles::inside_length`]).
//!
//! obvhs facts this relies on (see `shared/notes/EMBREE.md`): traversal closures get an index
//! into `primitive_indices`; the node test ignores `ray.tmin` and clips at `t > 0`, so every
//! primitive test clips to `[t_min, t_max]` itself; we build with a preset without spatial
//! splits, so no primitive is visited twice and sums over hits are exact.

use super::solid::{Crossing, SegmentCylinder, TubeError, YarnTriangles, hit_on_piece, ray_f64};
use super::{Hit, Ray, RayBackend};
use crate::geometry::YarnTube;
use glam::{DVec3, Vec3, Vec3A};
use obvhs::aabb::Aabb;
use obvhs::cwbvh::{CwBvh, builder::build_cwbvh};
use obvhs::ray::RayHit;
use obvhs::{Boundable, BvhBuildParams};
use std::time::Duration;

/// Build preset: no spatial splits (a split primitive would be summed twice), good trees.
fn build_params() -> BvhBuildParams {
    BvhBuildParams::medium_build()
}

/// A box widened by a margin far above `f32` rounding at the scene's scale. The margin also
/// keeps a ray that runs exactly parallel to a box face, just inside it, from being culled:
/// obvhs replaces `1/0` by `±1/ε`, which would otherwise end such a ray's slab after
/// `distance / ε` mm.
fn padded_aabb(lo: DVec3, hi: DVec3) -> Aabb {
    let pad = 1e-5 * (1.0 + lo.abs().max(hi.abs()).max_element());
    Aabb::new(
        Vec3A::from((lo - pad).as_vec3()),
        Vec3A::from((hi + pad).as_vec3()),
    )
}

/// The obvhs ray for `ray`. A `−0.0` direction component would make obvhs pair the slab planes
/// the wrong way round (it picks the near plane from `dir < 0` but inverts to `−1/ε`), so
/// signed zeros are made `+0.0`.
fn obvhs_ray(origin: Vec3, dir: Vec3, t_min: f32, t_max: f32) -> obvhs::ray::Ray {
    obvhs::ray::Ray::new(
        Vec3A::from(origin),
        Vec3A::from(dir + Vec3::ZERO),
        t_min,
        t_max,
    )
}

/// One segment piece and where it belongs.
#[derive(Clone, Debug)]
struct Piece {
    cylinder: SegmentCylinder,
    yarn: u32,
    segment: u32,
}

impl Boundable for Piece {
    fn aabb(&self) -> Aabb {
        let (lo, hi) = self.cylinder.bounds();
        padded_aabb(lo, hi)
    }
}

/// Exact segment cylinders in an obvhs CwBvh (`obvhs-segments`).
pub struct ObvhsSegments {
    pieces: Vec<Piece>,
    bvh: CwBvh,
}

impl ObvhsSegments {
    /// The BVH over the [`SegmentCylinder`] pieces of every tube.
    pub fn new(tubes: &[YarnTube]) -> Result<Self, TubeError> {
        let mut pieces = Vec::new();
        for (y, tube) in tubes.iter().enumerate() {
            for (s, cylinder) in SegmentCylinder::pieces(tube, y)?.into_iter().enumerate() {
                pieces.push(Piece {
                    cylinder,
                    yarn: y as u32,
                    segment: s as u32,
                });
            }
        }
        let bvh = build_cwbvh(&pieces, build_params(), &mut Duration::default());
        Ok(Self { pieces, bvh })
    }

    fn piece(&self, primitive_index: usize) -> &Piece {
        &self.pieces[self.bvh.primitive_indices[primitive_index] as usize]
    }
}

impl RayBackend for ObvhsSegments {
    fn name(&self) -> &'static str {
        "obvhs-segments"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (o, d, t0, _) = ray_f64(ray);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(
            obvhs_ray(ray.origin(), ray.dir(), ray.t_min(), ray.t_max()),
            &mut hit,
            |r, i| {
                // obvhs shrinks `r.tmax` to the nearest hit so far.
                self.piece(i)
                    .cylinder
                    .chord(o, d, t0, f64::from(r.tmax))
                    .and_then(|c| c.first_surface())
                    .map_or(f32::INFINITY, |(t, _)| t as f32)
            },
        );
        if !found {
            return None;
        }
        let piece = self.piece(hit.primitive_id as usize);
        // Recompute in f64 to get the surface kind and an unrounded t.
        let (t, boundary) = piece
            .cylinder
            .chord(o, d, t0, f64::from(ray.t_max()))?
            .first_surface()?;
        Some(hit_on_piece(
            &piece.cylinder,
            ray,
            t,
            boundary,
            piece.yarn,
            piece.segment,
        ))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let (o, d, t0, t1) = ray_f64(ray);
        !self.bvh.ray_traverse_miss(
            obvhs_ray(ray.origin(), ray.dir(), ray.t_min(), ray.t_max()),
            |_, i| {
                self.piece(i)
                    .cylinder
                    .chord(o, d, t0, t1)
                    .and_then(|c| c.first_surface())
                    .map_or(f32::INFINITY, |_| f32::NEG_INFINITY)
            },
        )
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut total = 0.0f64;
        self.bvh.ray_traverse_anyhit(
            obvhs_ray(ray.origin(), ray.dir(), ray.t_min(), ray.t_max()),
            |_, i| {
                let piece = self.piece(i);
                if Some(piece.yarn) != skip_yarn
                    && let Some(c) = piece.cylinder.chord(o, d, t0, t1)
                {
                    total += c.length();
                }
            },
        );
        total as f32
    }
}

/// One triangle, by index into a [`YarnTriangles`], for the BVH builder.
struct TriangleBox(Aabb);

impl Boundable for TriangleBox {
    fn aabb(&self) -> Aabb {
        self.0
    }
}

/// N-gon triangle tubes in an obvhs CwBvh (`obvhs-mesh`).
pub struct ObvhsMesh {
    soup: YarnTriangles,
    sides: usize,
    bvh: CwBvh,
    /// Scene box, for starting attenuation traversals ahead of every surface.
    scene: (DVec3, DVec3),
}

impl ObvhsMesh {
    /// The BVH over the triangles of the `sides`-gon tubes of `tubes`.
    pub fn new(tubes: &[YarnTube], sides: usize) -> Result<Self, TubeError> {
        let soup = YarnTriangles::new(tubes, sides)?;
        let boxes: Vec<TriangleBox> = soup
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(Vec3::as_dvec3);
                TriangleBox(padded_aabb(a.min(b).min(c), a.max(b).max(c)))
            })
            .collect();
        let bvh = build_cwbvh(&boxes, build_params(), &mut Duration::default());
        let scene = boxes
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), b| {
                (
                    lo.min(Vec3::from(b.0.min).as_dvec3()),
                    hi.max(Vec3::from(b.0.max).as_dvec3()),
                )
            });
        Ok(Self {
            soup,
            sides,
            bvh,
            scene,
        })
    }

    /// The name of the backend with `sides`-gon tubes: `obvhs-mesh` for the paper's hexagon,
    /// `obvhs-mesh-N` for the variants N = 8, 12, 24 that `weavelight chart` compares, and
    /// `obvhs-mesh` for any other count (which `select` never builds).
    pub const fn backend_name(sides: usize) -> &'static str {
        match sides {
            8 => "obvhs-mesh-8",
            12 => "obvhs-mesh-12",
            24 => "obvhs-mesh-24",
            _ => "obvhs-mesh",
        }
    }

    fn triangle(&self, primitive_index: usize) -> usize {
        self.bvh.primitive_indices[primitive_index] as usize
    }

    /// Where the line `o + t d` enters the scene box grown by 1 mm (so that the traversal
    /// starts well clear of every surface), if it meets it.
    fn box_entry(&self, o: DVec3, d: DVec3) -> Option<f64> {
        let (lo, hi) = (self.scene.0 - 1.0, self.scene.1 + 1.0);
        let (mut near, mut far) = (f64::NEG_INFINITY, f64::INFINITY);
        for k in 0..3 {
            if d[k] == 0.0 {
                if o[k] < lo[k] || o[k] > hi[k] {
                    return None;
                }
            } else {
                let (a, b) = ((lo[k] - o[k]) / d[k], (hi[k] - o[k]) / d[k]);
                near = near.max(a.min(b));
                far = far.min(a.max(b));
            }
        }
        (near <= far).then_some(near)
    }
}

impl RayBackend for ObvhsMesh {
    fn name(&self) -> &'static str {
        Self::backend_name(self.sides)
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (o, d, t0, _) = ray_f64(ray);
        let mut hit = RayHit::none();
        let found = self.bvh.ray_traverse(
            obvhs_ray(ray.origin(), ray.dir(), ray.t_min(), ray.t_max()),
            &mut hit,
            |r, i| match self.soup.crossing(self.triangle(i), o, d) {
                Some((t, _)) if t >= t0 && t <= f64::from(r.tmax) => t as f32,
                _ => f32::INFINITY,
            },
        );
        if !found {
            return None;
        }
        let k = self.triangle(hit.primitive_id as usize);
        Some(Hit {
            yarn: self.soup.yarn[k],
            primitive: self.soup.local_index[k],
            t: hit.t,
            point: ray.at(hit.t),
            normal: self.soup.normal(k),
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        let (o, d, t0, t1) = ray_f64(ray);
        !self.bvh.ray_traverse_miss(
            obvhs_ray(ray.origin(), ray.dir(), ray.t_min(), ray.t_max()),
            |_, i| match self.soup.crossing(self.triangle(i), o, d) {
                Some((t, _)) if t >= t0 && t <= t1 => f32::NEG_INFINITY,
                _ => f32::INFINITY,
            },
        )
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        // Whether the ray starts inside a tube depends on crossings before t_min: trace the
        // line from where it enters the scene box.
        let Some(entry) = self.box_entry(o, d) else {
            return 0.0;
        };
        let start = entry.min(t0);
        let origin = o + start * d;
        let mut crossings = Vec::new();
        self.bvh.ray_traverse_anyhit(
            obvhs_ray(origin.as_vec3(), ray.dir(), 0.0, (t1 - start) as f32),
            |_, i| {
                let k = self.triangle(i);
                if Some(self.soup.yarn[k]) == skip_yarn {
                    return;
                }
                if let Some((t, entering)) = self.soup.crossing(k, o, d)
                    && t <= t1
                {
                    crossings.push(Crossing {
                        t,
                        yarn: self.soup.yarn[k],
                        entering,
                    });
                }
            },
        );
        YarnTriangles::inside_length(&mut crossings, t0, t1, skip_yarn) as f32
    }
}
