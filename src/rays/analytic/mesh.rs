//! `analytic-mesh`: the exact backend of the N-gon triangle tubes ([`YarnTriangles`]), the
//! solid the mesh backends (`embree-mesh`, `obvhs-mesh`) trace; their chords are the
//! polygon's, not the circle's, so they are checked against this and not against `analytic`.

use crate::geometry::YarnTube;
use crate::rays::solid::{Crossing, TubeError, YarnTriangles, ray_f64};
use crate::rays::{Hit, Ray, RayBackend};

/// The exact N-gon mesh backend (`analytic-mesh`): brute force over every triangle of
/// [`geometry::tube::mesh`](crate::geometry::tube::mesh).
#[derive(Clone, Debug)]
pub struct AnalyticMesh {
    soup: YarnTriangles,
}

impl AnalyticMesh {
    /// The `sides`-gon triangle tubes of `tubes`.
    pub fn new(tubes: &[YarnTube], sides: usize) -> Result<Self, TubeError> {
        Ok(Self {
            soup: YarnTriangles::new(tubes, sides)?,
        })
    }
}

impl RayBackend for AnalyticMesh {
    fn name(&self) -> &'static str {
        "analytic-mesh"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (o, d, t0, t1) = ray_f64(ray);
        let (k, t) = (0..self.soup.triangles.len())
            .filter_map(|k| {
                let (t, _) = self.soup.crossing(k, o, d)?;
                (t0..=t1).contains(&t).then_some((k, t))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))?;
        Some(Hit {
            yarn: self.soup.yarn[k],
            primitive: self.soup.local_index[k],
            t: t as f32,
            point: (o + t * d).as_vec3(),
            normal: self.soup.normal(k),
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.closest_hit(ray).is_some()
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut crossings: Vec<Crossing> = (0..self.soup.triangles.len())
            .filter_map(|k| {
                let (t, entering) = self.soup.crossing(k, o, d)?;
                Some(Crossing {
                    t,
                    yarn: self.soup.yarn[k],
                    entering,
                })
            })
            .collect();
        YarnTriangles::inside_length(&mut crossings, t0, t1, skip_yarn) as f32
    }
}
