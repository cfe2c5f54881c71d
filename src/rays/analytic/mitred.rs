//! `analytic`: the exact backend of the mitred tube, the sum of the [`SegmentCylinder`] pieces'
//! chords (the pieces tile the tube, so no entry/exit pairing is needed).

use crate::geometry::YarnTube;
use crate::rays::solid::{Chord, SegmentCylinder, TubeError, YarnBox, hit_on_piece, ray_f64};
use crate::rays::{Hit, Ray, RayBackend};

/// The exact mitred-cylinder backend (`analytic`): brute force over every segment piece of
/// every yarn whose box the ray meets.
#[derive(Clone, Debug)]
pub struct Analytic {
    yarns: Vec<Vec<SegmentCylinder>>,
    boxes: Vec<YarnBox>,
}

impl Analytic {
    /// Cuts every tube into its [`SegmentCylinder`] pieces.
    pub fn new(tubes: &[YarnTube]) -> Result<Self, TubeError> {
        let yarns: Vec<Vec<SegmentCylinder>> = tubes
            .iter()
            .enumerate()
            .map(|(yarn, tube)| SegmentCylinder::pieces(tube, yarn))
            .collect::<Result<_, _>>()?;
        let boxes = yarns
            .iter()
            .map(|pieces| YarnBox::hull(pieces.iter().map(SegmentCylinder::bounds)))
            .collect();
        Ok(Self { yarns, boxes })
    }

    fn chords<'a>(&'a self, ray: &Ray) -> impl Iterator<Item = (u32, u32, Chord)> + 'a {
        let (o, d, t0, t1) = ray_f64(ray);
        self.yarns
            .iter()
            .zip(&self.boxes)
            .enumerate()
            .filter(move |(_, (_, b))| b.meets(o, d, t0, t1))
            .flat_map(move |(y, (pieces, _))| {
                pieces.iter().enumerate().filter_map(move |(s, p)| {
                    p.chord(o, d, t0, t1).map(|c| (y as u32, s as u32, c))
                })
            })
    }
}

impl RayBackend for Analytic {
    fn name(&self) -> &'static str {
        "analytic"
    }

    fn closest_hit(&self, ray: &Ray) -> Option<Hit> {
        let (y, s, t, boundary) = self
            .chords(ray)
            .filter_map(|(y, s, c)| c.first_surface().map(|(t, b)| (y, s, t, b)))
            .min_by(|a, b| a.2.total_cmp(&b.2))?;
        let piece = &self.yarns[y as usize][s as usize];
        Some(hit_on_piece(piece, ray, t, boundary, y, s))
    }

    fn occluded(&self, ray: &Ray) -> bool {
        self.chords(ray)
            .any(|(_, _, c)| c.first_surface().is_some())
    }

    fn attenuation_length(&self, ray: &Ray, skip_yarn: Option<u32>) -> f32 {
        self.chords(ray)
            .filter(|&(y, _, _)| Some(y) != skip_yarn)
            .map(|(_, _, c)| c.length())
            .sum::<f64>() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rays::analytic::straight;
    use glam::Vec3;

    #[test]
    fn perpendicular_chord_is_two_root_r2_minus_d2() {
        let a = Analytic::new(&[straight(0.5)]).unwrap();
        for d in [0.0f32, 0.1, 0.3, 0.49] {
            let ray = Ray::infinite(Vec3::new(0.7, d, -3.0), Vec3::Z).unwrap();
            let want = 2.0 * (0.25f64 - f64::from(d).powi(2)).sqrt();
            let got = f64::from(a.attenuation_length(&ray, None));
            assert!((got - want).abs() < 1e-6, "d {d}: {got} vs {want}");
        }
    }

    #[test]
    fn bad_tubes_are_refused() {
        assert!(matches!(
            Analytic::new(&[straight(-1.0)]),
            Err(TubeError::Radius { .. })
        ));
        // A 90° bend: the mitre reaches 1.2 mm back along a 1 mm segment.
        let sharp = YarnTube::round(vec![Vec3::ZERO, Vec3::X, Vec3::new(1.0, 1.0, 0.0)], 1.2);
        assert!(matches!(
            Analytic::new(&[sharp]),
            Err(TubeError::JointTooSharp { .. })
        ));
    }
}
