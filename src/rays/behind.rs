//! What a ray sees through translucent yarns: the surfaces it meets from the air behind the
//! first one, each with the transmittance `exp(−τ L)` of the yarn it crossed to get there.
//!
//! A yarn of extinction τ lets `exp(−τ L)` of the light behind it through unscattered, `L` the
//! ray's chord through it (`docs/METHOD.md`): a quarter at the paper's τ d = 2, nearly all at a
//! silhouette, where chords are short. The camera's rays (`render::integrator`) and L3's
//! gather rays (`light::interreflection`) both go on past the first surface they meet.

use super::{Hit, Ray, RayBackend};
use glam::Vec3;

/// Transmittance below which a ray is not followed further through the yarns: what lies behind
/// would add less than this fraction of its radiance.
pub const MIN_SEE_THROUGH: f64 = 1e-3;

/// Most surfaces behind the first that are returned (a fabric is a few yarns thick; with
/// τ d ≥ 1 the transmittance falls below any useful floor well before).
const MAX_SURFACES_BEHIND: usize = 8;

/// Most entries and exits a ray is followed through between two surfaces seen from the air
/// (overlapping tubes nest; a ray that needs more is taken as lost in the fabric).
const MAX_CROSSINGS: usize = 32;

/// Rays go on from a surface point this far along their direction, mm (as the reference's).
const CONTINUE_OFFSET_MM: f32 = 1e-3;

/// The surfaces a ray meets from the air behind `first`, nearest first, with the
/// transmittance from `first` to each; it stops once the transmittance falls below
/// [`MIN_SEE_THROUGH`].
pub struct SurfacesBehind<'a> {
    backend: &'a dyn RayBackend,
    /// Hits on yarns from this index on (a backend's extra shapes) are not yarns.
    yarns: usize,
    dir: Vec3,
    tau_per_mm: f64,
    last: Hit,
    entry: bool,
    transmittance: f64,
    seen: usize,
}

impl<'a> SurfacesBehind<'a> {
    /// The surfaces behind `first`, met by a ray along `dir` (an entry into its yarn, or an exit
    /// for a ray that came in by a tube's open end: `first_is_entry`) through yarns of
    /// extinction `tau_per_mm`.
    pub fn new(
        backend: &'a dyn RayBackend,
        yarns: usize,
        first: Hit,
        dir: Vec3,
        first_is_entry: bool,
        tau_per_mm: f64,
    ) -> Self {
        Self {
            backend,
            yarns,
            dir,
            tau_per_mm,
            last: first,
            entry: first_is_entry,
            transmittance: 1.0,
            seen: 0,
        }
    }
}

impl Iterator for SurfacesBehind<'_> {
    /// A surface met from the air, and the transmittance of the yarns between it and the
    /// first surface.
    type Item = (Hit, f64);

    fn next(&mut self) -> Option<(Hit, f64)> {
        if self.seen == MAX_SURFACES_BEHIND {
            return None;
        }
        let (behind, length) =
            next_from_air(self.backend, self.yarns, &self.last, self.dir, self.entry);
        self.transmittance *= (-self.tau_per_mm * f64::from(length)).exp();
        let next = behind.filter(|_| self.transmittance >= MIN_SEE_THROUGH)?;
        (self.last, self.entry, self.seen) = (next, true, self.seen + 1);
        Some((next, self.transmittance))
    }
}

/// Where a ray that met `hit` next meets a yarn from the air, and the length of yarn it crosses
/// on the way, mm. `None` when it leaves the fabric first (or a surface was missed).
///
/// Tubes may overlap, so the ray keeps the yarns it is inside; its length inside yarns counts
/// where it is inside at least one of them, as `RayBackend::attenuation_length` counts it.
fn next_from_air(
    backend: &dyn RayBackend,
    yarns: usize,
    hit: &Hit,
    dir: Vec3,
    first_is_entry: bool,
) -> (Option<Hit>, f32) {
    let mut inside = [0u32; MAX_CROSSINGS];
    let mut depth = 0usize;
    if first_is_entry {
        inside[0] = hit.yarn;
        depth = 1;
    }
    let mut origin = hit.point;
    let mut length = 0.0f32;
    for _ in 0..MAX_CROSSINGS {
        let Ok(ray) = Ray::new(origin, dir, CONTINUE_OFFSET_MM, f32::INFINITY) else {
            break;
        };
        let Some(next) = backend
            .closest_hit(&ray)
            .filter(|h| (h.yarn as usize) < yarns)
        else {
            break;
        };
        if depth > 0 {
            length += next.t;
        }
        if next.is_entry(&ray) {
            if depth == 0 {
                return (Some(next), length);
            }
            if depth == MAX_CROSSINGS {
                break;
            }
            inside[depth] = next.yarn;
            depth += 1;
        } else if let Some(k) = inside[..depth].iter().position(|&y| y == next.yarn) {
            inside.copy_within(k + 1..depth, k);
            depth -= 1;
        }
        origin = next.point;
    }
    (None, length)
}
