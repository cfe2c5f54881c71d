//! The yarn's medium: extinction, single-scattering albedo per RGB channel, phase function
//! asymmetry and (optionally) a refractive index. Construction validates every field, so the
//! walker never has to guard against NaN or impossible values.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A homogeneous scattering, absorbing medium (lengths in mm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "MediumFields")]
pub struct Medium {
    tau_per_mm: f64,
    albedo: [f64; 3],
    g: f64,
    ior: Option<f64>,
}

/// Why a medium was refused.
#[derive(Debug, Error, PartialEq)]
pub enum MediumError {
    /// The extinction τ (held, 1/mm) is negative or not finite.
    #[error("extinction τ must be a finite number ≥ 0 per mm, got {0}")]
    Tau(f64),
    /// A channel's single-scattering albedo is outside [0, 1].
    #[error("albedo of the {channel} channel must lie in [0, 1], got {value}")]
    Albedo {
        /// The channel (`r`, `g` or `b`).
        channel: &'static str,
        /// The albedo given.
        value: f64,
    },
    /// The Henyey–Greenstein asymmetry g (held) is not strictly between −1 and 1.
    #[error("Henyey–Greenstein g must lie strictly between −1 and 1, got {0}")]
    Asymmetry(f64),
    /// The refractive index (held) is not a finite number > 0.
    #[error("refractive index n must be a finite number > 0, got {0}")]
    Ior(f64),
}

/// The serialised form, validated into a [`Medium`] when read back.
#[derive(Deserialize)]
struct MediumFields {
    tau_per_mm: f64,
    albedo: [f64; 3],
    g: f64,
    ior: Option<f64>,
}

impl TryFrom<MediumFields> for Medium {
    type Error = MediumError;

    fn try_from(m: MediumFields) -> Result<Self, Self::Error> {
        Medium::new(m.tau_per_mm, m.albedo, m.g, m.ior)
    }
}

const CHANNELS: [&str; 3] = ["red", "green", "blue"];

impl Medium {
    /// A medium with extinction `tau_per_mm` (1/mm), albedo per RGB channel, Henyey–Greenstein
    /// asymmetry `g` (0 is the paper's isotropic phase function) and refractive index `ior`
    /// relative to the outside (`None`: the paper's index-matched boundary).
    pub fn new(
        tau_per_mm: f64,
        albedo: [f64; 3],
        g: f64,
        ior: Option<f64>,
    ) -> Result<Self, MediumError> {
        if !(tau_per_mm.is_finite() && tau_per_mm >= 0.0) {
            return Err(MediumError::Tau(tau_per_mm));
        }
        for (&value, channel) in albedo.iter().zip(CHANNELS) {
            if !(0.0..=1.0).contains(&value) {
                return Err(MediumError::Albedo { channel, value });
            }
        }
        // |g| = 1 is a delta phase function: no scattering at all, and HG sampling divides by g.
        if !(g > -1.0 && g < 1.0) {
            return Err(MediumError::Asymmetry(g));
        }
        if let Some(n) = ior {
            if !(n.is_finite() && n > 0.0) {
                return Err(MediumError::Ior(n));
            }
        }
        // n = 1 is index-matched: store it as such so the walker takes the exact, cheaper path.
        let ior = ior.filter(|&n| n != 1.0);
        Ok(Self {
            tau_per_mm,
            albedo,
            g,
            ior,
        })
    }

    /// Extinction coefficient σ_t = τ, 1/mm.
    pub fn tau_per_mm(&self) -> f64 {
        self.tau_per_mm
    }

    /// Single-scattering albedo per RGB channel.
    pub fn albedo(&self) -> [f64; 3] {
        self.albedo
    }

    /// Henyey–Greenstein asymmetry (0: isotropic).
    pub fn g(&self) -> f64 {
        self.g
    }

    /// Refractive index relative to the outside; `None` when index-matched.
    pub fn ior(&self) -> Option<f64> {
        self.ior
    }
}

impl TryFrom<&crate::weave::Material> for Medium {
    type Error = MediumError;

    fn try_from(m: &crate::weave::Material) -> Result<Self, Self::Error> {
        Medium::new(m.tau_per_mm, m.albedo, m.hg_g, m.ior)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refuses_impossible_values_with_reasons() {
        assert_eq!(
            Medium::new(-1.0, [0.5; 3], 0.0, None),
            Err(MediumError::Tau(-1.0))
        );
        assert!(matches!(
            Medium::new(f64::NAN, [0.5; 3], 0.0, None),
            Err(MediumError::Tau(_))
        ));
        assert_eq!(
            Medium::new(1.0, [0.5, 1.5, 0.5], 0.0, None),
            Err(MediumError::Albedo {
                channel: "green",
                value: 1.5
            })
        );
        assert!(Medium::new(1.0, [f64::NAN, 0.5, 0.5], 0.0, None).is_err());
        assert_eq!(
            Medium::new(1.0, [0.5; 3], 1.0, None),
            Err(MediumError::Asymmetry(1.0))
        );
        assert_eq!(
            Medium::new(1.0, [0.5; 3], 0.0, Some(0.0)),
            Err(MediumError::Ior(0.0))
        );
        let err = Medium::new(1.0, [0.5, 1.5, 0.5], 0.0, None)
            .unwrap_err()
            .to_string();
        assert!(err.contains("green") && err.contains("1.5"), "{err}");
    }

    #[test]
    fn unit_index_is_index_matched() {
        let m = Medium::new(1.0, [0.5; 3], 0.0, Some(1.0)).unwrap();
        assert_eq!(m.ior(), None);
    }
}
