//! A built-in woven patch: a plain weave of warp yarns along x and weft yarns along y, each
//! following a sine through the crossings. It needs no weave file, so the ray backends can be
//! exercised (and `weavelight check` run) on a real interlaced fabric out of the box.

use super::YarnTube;
use crate::weave::{Fabric, Material, YarnPath, YarnSet};
use glam::{DVec3, Vec3};

/// Parameters of the built-in plain-weave patch.
#[derive(Clone, Copy, Debug)]
pub struct PatchSpec {
    /// Warp ends in the patch.
    pub warp: usize,
    /// Weft picks in the patch.
    pub weft: usize,
    /// Distance between neighbouring parallel yarns, mm.
    pub pitch: f32,
    /// Yarn radius, mm.
    pub radius: f32,
    /// Axis samples per pitch.
    pub samples_per_pitch: usize,
}

impl Default for PatchSpec {
    /// 20 × 20 yarns (the paper's 40-yarn scene), 1 mm pitch, 0.2 mm radius.
    fn default() -> Self {
        Self {
            warp: 20,
            weft: 20,
            pitch: 1.0,
            radius: 0.2,
            samples_per_pitch: 16,
        }
    }
}

/// Builds the patch. At every crossing the upper yarn's axis is at `+radius` and the lower's at
/// `-radius`, so the two tubes touch without passing through each other.
pub fn plain_weave(spec: &PatchSpec) -> Vec<YarnTube> {
    let mut tubes = Vec::with_capacity(spec.warp + spec.weft);
    // Warp yarn j runs along x at y = (j + 0.5) pitch; it is over weft i when i + j is even.
    for j in 0..spec.warp {
        tubes.push(undulating_yarn(spec, spec.weft, j, |s, z| {
            Vec3::new(s, (j as f32 + 0.5) * spec.pitch, z)
        }));
    }
    for i in 0..spec.weft {
        tubes.push(undulating_yarn(spec, spec.warp, i + 1, |s, z| {
            Vec3::new((i as f32 + 0.5) * spec.pitch, s, z)
        }));
    }
    tubes
}

/// A yarn crossing `crossings` others; `phase` flips which crossings it lies over.
fn undulating_yarn(
    spec: &PatchSpec,
    crossings: usize,
    phase: usize,
    place: impl Fn(f32, f32) -> Vec3,
) -> YarnTube {
    let n = crossings * spec.samples_per_pitch;
    let sign = if phase % 2 == 0 { 1.0 } else { -1.0 };
    let axis = (0..=n)
        .map(|k| {
            let s = k as f32 / spec.samples_per_pitch as f32; // in pitches
            let z = sign * spec.radius * (std::f32::consts::PI * (s - 0.5)).cos();
            place(s * spec.pitch, z)
        })
        .collect();
    YarnTube::round(axis, spec.radius)
}

/// The same patch as a [`Fabric`] (red warp, green weft, as in the paper), so that it goes
/// through the spline pipeline like any loaded weave: control points at every crossing (axis at
/// ±radius) and half-way between crossings (axis at 0), and `periodic`, since each yarn spans
/// whole repeats of the plain weave when the counts are even. The spline through them follows
/// the sine of [`plain_weave`] to within 3 % of the radius (cubic interpolation error, two points per pitch).
pub fn plain_weave_fabric(spec: &PatchSpec) -> Fabric {
    let (pitch, r) = (spec.pitch as f64, spec.radius as f64);
    let yarn =
        |set, index: usize, crossings: usize, phase: usize, place: &dyn Fn(f64, f64) -> DVec3| {
            let sign = if phase % 2 == 0 { 1.0 } else { -1.0 };
            let control_points = (0..=2 * crossings)
                .map(|k| {
                    let s = 0.5 * k as f64; // in pitches
                    let z = sign * r * (std::f64::consts::PI * (s - 0.5)).cos();
                    place(s * pitch, if k % 2 == 0 { 0.0 } else { z })
                })
                .collect();
            YarnPath {
                set,
                index,
                section: crate::weave::Section::circle(r),
                material: if set == YarnSet::Warp { 0 } else { 1 },
                control_points,
                periodic: crossings % 2 == 0,
            }
        };
    let mut yarns = Vec::with_capacity(spec.warp + spec.weft);
    for j in 0..spec.warp {
        let y = (j as f64 + 0.5) * pitch;
        yarns.push(yarn(YarnSet::Warp, j, spec.weft, j, &|s, z| {
            DVec3::new(s, y, z)
        }));
    }
    for i in 0..spec.weft {
        let x = (i as f64 + 0.5) * pitch;
        yarns.push(yarn(YarnSet::Weft, i, spec.warp, i + 1, &|s, z| {
            DVec3::new(x, s, z)
        }));
    }
    Fabric {
        name: "builtin:patch".to_owned(),
        materials: vec![
            cotton("red", [0.9, 0.2, 0.2]),
            cotton("green", [0.2, 0.8, 0.25]),
        ],
        yarns,
        repeat: Some((2, 2)),
    }
}

/// A plausible cotton-like yarn medium: τ = 5/mm (a 0.2 mm yarn is 2 mean free paths across).
fn cotton(name: &str, albedo: [f64; 3]) -> Material {
    Material {
        name: name.to_owned(),
        tau_per_mm: 5.0,
        albedo,
        kd: albedo.map(|a| 0.3 * a),
        ks: 0.04,
        phong_exponent: 20.0,
        hg_g: 0.0,
        ior: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crossing_yarns_touch_but_do_not_overlap() {
        let spec = PatchSpec::default();
        let tubes = plain_weave(&spec);
        assert_eq!(tubes.len(), 40);
        // Warp 0 and weft 0 cross at (0.5, 0.5): axes 2r apart vertically.
        let warp = &tubes[0];
        let weft = &tubes[spec.warp];
        let at = |t: &YarnTube| {
            *t.axis
                .iter()
                .min_by(|a, b| {
                    let da = (a.truncate() - glam::Vec2::splat(0.5)).length();
                    let db = (b.truncate() - glam::Vec2::splat(0.5)).length();
                    da.total_cmp(&db)
                })
                .unwrap()
        };
        let gap = (at(warp).z - at(weft).z).abs();
        assert!((gap - 2.0 * spec.radius).abs() < 1e-5, "gap {gap}");
    }
}
