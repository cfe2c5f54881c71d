//! `analytic-capsules`: the exact backend of the union of capsules around each yarn's axis
//! segments ([`CapsuleChain`]), the solid `embree-linear` traces in `f32`.

use crate::geometry::YarnTube;
use crate::rays::solid::{CapsuleChain, TubeError, ray_f64};
use crate::rays::{Hit, Ray, RayBackend};

/// The exact union-of-capsules backend (`analytic-capsules`): the solid of Embree's round
/// linear curves (`embree-linear`), ball joints and round ends, brute force over every yarn
/// whose box the ray meets.
#[derive(Clone, Debug)]
pub struct AnalyticCapsules {
    yarns: Vec<CapsuleChain>,
}

impl AnalyticCapsules {
    /// The [`CapsuleChain`] of every tube (any bend is allowed).
    pub fn new(tubes: &[YarnTube]) -> Result<Self, TubeError> {
        let yarns = tubes
            .iter()
            .enumerate()
            .map(|(yarn, tube)| CapsuleChain::new(tube, yarn))
            .collect::<Result<_, _>>()?;
        Ok(Self { yarns })
    }

    /// The first surface crossing in `[t_min, t_max]`: distance and yarn.
    fn first_surface(&self, ray: &Ray) -> Option<(f64, u32)> {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut spans = Vec::new();
        let mut best: Option<(f64, u32)> = None;
        for (y, chain) in self.yarns.iter().enumerate() {
            let t_max = t1.min(best.map_or(t1, |b| b.0));
            if let Some(t) = chain.first_surface(o, d, t0, t_max, &mut spans)
                && best.is_none_or(|b| t < b.0)
            {
                best = Some((t, y as u32));
            }
        }
        best
    }
}

impl RayBackend for AnalyticCapsules {
    fn name(&self) -> &'static str {
        "analytic-capsules"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (t, yarn) = self.first_surface(ray)?;
        let point = ray.origin().as_dvec3() + t * ray.dir().as_dvec3();
        let (primitive, normal) = self.yarns[yarn as usize].normal_at(point);
        Some(Hit {
            yarn,
            primitive,
            t: t as f32,
            point: point.as_vec3(),
            normal: normal.as_vec3(),
        })
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.first_surface(ray).is_some()
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        let (o, d, t0, t1) = ray_f64(ray);
        let mut spans = Vec::new();
        let mut total = 0.0;
        for (y, chain) in self.yarns.iter().enumerate() {
            if Some(y as u32) != skip_yarn {
                chain.spans(o, d, t0, t1, &mut spans);
                total += spans.iter().map(|s| s.t_out - s.t_in).sum::<f64>();
            }
        }
        total as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::analytic::straight;
    use glam::Vec3;

    #[test]
    fn capsule_chains_have_round_ends_and_count_overlaps_once() {
        let caps = AnalyticCapsules::new(&[straight(0.5)]).unwrap();
        // Across the middle: the cylinder's chord, though the two capsules overlap there.
        for d in [0.0f32, 0.3, 0.49] {
            let ray = Ray::infinite(Vec3::new(1.0, d, -3.0), Vec3::Z).unwrap();
            let want = 2.0 * (0.25f64 - f64::from(d).powi(2)).sqrt();
            let got = f64::from(caps.attenuation_length(&ray, None));
            assert!((got - want).abs() < 1e-6, "d {d}: {got} vs {want}");
        }
        // Along the axis: the 2 mm axis plus a radius at each end.
        let along = Ray::infinite(Vec3::new(-5.0, 0.0, 0.0), Vec3::X).unwrap();
        assert!((caps.attenuation_length(&along, None) - 3.0).abs() < 1e-6);
        let hit = caps.closest_hit(&along).unwrap();
        assert!((hit.t - 4.5).abs() < 1e-6 && hit.normal.abs_diff_eq(-Vec3::X, 1e-6));
        // Through the end ball only, beyond a flat cap's plane.
        let past_end = Ray::infinite(Vec3::new(2.3, 0.0, -3.0), Vec3::Z).unwrap();
        let want = 2.0 * (0.25f64 - 0.09).sqrt();
        assert!((f64::from(caps.attenuation_length(&past_end, None)) - want).abs() < 1e-6);
        assert_eq!(caps.attenuation_length(&past_end, Some(0)), 0.0);
        // From inside: the first surface is the exit.
        let inside = Ray::infinite(Vec3::new(1.0, 0.0, 0.0), Vec3::Z).unwrap();
        let exit = caps.closest_hit(&inside).unwrap();
        assert!((exit.t - 0.5).abs() < 1e-6 && !exit.is_entry(&inside));
    }
}
