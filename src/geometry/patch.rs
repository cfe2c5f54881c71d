//! A built-in woven patch: a plain weave of warp yarns along x and weft yarns along y, each
//! following a sine through the crossings. It needs no weave file, so the ray backends can be
//! exercised (and `weavelight check` run) on a real interlaced fabric out of the box.

use super::YarnTube;
use glam::Vec3;

/// Parameters of the built-in plain-weave patch.
#[derive(Clone, Copy, Debug)]
pub struct PatchSpec {
    pub warp: usize,
    pub weft: usize,
    /// Distance between neighbouring parallel yarns, mm.
    pub pitch: f32,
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
    YarnTube {
        axis,
        radius: spec.radius,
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
