//! The clear atmosphere between the sun and the ground: air mass, broadband direct irradiance
//! and spectral transmittance.

/// Standard sea-level pressure, hPa.
pub const STANDARD_PRESSURE_HPA: f64 = 1013.25;

/// Relative optical air mass at apparent (refracted) zenith angle `zenith_deg`, by Kasten &
/// Young, "Revised optical air mass tables and approximation formula", Applied Optics 28(22),
/// 1989: `m = 1 / (cos z + 0.50572 (96.07995° − z)^−1.6364)`.
///
/// Unlike the secant it stays finite at the horizon (m(90°) = 37.9) and follows their
/// ray-traced tables to within 0.5 % everywhere above it. `None` below the horizon.
pub fn kasten_young_air_mass(zenith_deg: f64) -> Option<f64> {
    if !(0.0..=90.0).contains(&zenith_deg) {
        return None;
    }
    let cos_z = zenith_deg.to_radians().cos();
    Some(1.0 / (cos_z + 0.50572 * (96.07995 - zenith_deg).powf(-1.6364)))
}

/// Direct normal irradiance through a clear atmosphere, W/m², by Meinel & Meinel's empirical
/// fit ("Applied Solar Energy", 1976): `I = I₀ · 0.7^(m^0.678)`, with Laue's (1970) height
/// correction `I = I₀ [(1 − 0.14 h) 0.7^(m^0.678) + 0.14 h]`, `h` in km (valid to a few km).
///
/// `extraterrestrial_w_m2` is `I₀`: 1353 W/m² at 1 AU, scaled by the inverse square of the
/// sun's distance. The 0.7 is the fraction of the beam that survives one air mass; the power
/// 0.678 accounts for the non-uniformity of the atmosphere.
pub fn meinel_direct_normal(extraterrestrial_w_m2: f64, air_mass: f64, height_km: f64) -> f64 {
    let h = height_km.clamp(0.0, 1.0 / 0.14);
    let sea_level = 0.7f64.powf(air_mass.powf(0.678));
    extraterrestrial_w_m2 * ((1.0 - 0.14 * h) * sea_level + 0.14 * h)
}

/// Rayleigh optical depth of the whole atmosphere at `lambda_nm` and sea-level pressure, by
/// Hansen & Travis, "Light scattering in planetary atmospheres", Space Sci. Rev. 16, 1974:
/// `τ_R = 0.008569 λ⁻⁴ (1 + 0.0113 λ⁻² + 0.00013 λ⁻⁴)`, λ in µm.
pub fn rayleigh_optical_depth(lambda_nm: f64) -> f64 {
    let l2 = (lambda_nm * 1e-3).powi(-2);
    0.008569 * l2 * l2 * (1.0 + 0.0113 * l2 + 0.00013 * l2 * l2)
}

/// Ångström's wavelength exponent of continental aerosol, as in Preetham et al. 1999.
pub const ANGSTROM_ALPHA: f64 = 1.3;

/// Ångström's turbidity coefficient β from the Linke-like turbidity `T` that Preetham, Shirley
/// & Smits use ("A practical analytic model for daylight", SIGGRAPH 1999, appendix):
/// `β = 0.04608 T − 0.04586`. `T = 2` is a very clear sky, 3 clear, 6 hazy, 10 very hazy.
pub fn angstrom_beta(turbidity: f64) -> f64 {
    0.04608 * turbidity - 0.04586
}

/// Aerosol optical depth `β λ^−α`, λ in µm.
pub fn aerosol_optical_depth(lambda_nm: f64, turbidity: f64) -> f64 {
    angstrom_beta(turbidity) * (lambda_nm * 1e-3).powf(-ANGSTROM_ALPHA)
}

/// Fraction of the direct beam at `lambda_nm` that crosses `air_mass` clear atmospheres at
/// `pressure_hpa`: Beer–Lambert over Rayleigh scattering (scaled by pressure) and aerosol.
///
/// Ozone's Chappuis band and the water-vapour lines are left out: they dim the beam by a few
/// per cent across the visible band but barely change its colour, which is what this serves.
pub fn spectral_transmittance(
    lambda_nm: f64,
    air_mass: f64,
    pressure_hpa: f64,
    turbidity: f64,
) -> f64 {
    let tau = rayleigh_optical_depth(lambda_nm) * pressure_hpa / STANDARD_PRESSURE_HPA
        + aerosol_optical_depth(lambda_nm, turbidity);
    (-air_mass * tau).exp()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kasten_young_matches_its_published_values() {
        // Kasten & Young 1989: m(0°) = 0.9997 and m(90°) = 37.92; at 60° the curved atmosphere
        // is within 0.3 % of the plane-parallel secant, 2.
        let m = |z| kasten_young_air_mass(z).unwrap();
        assert!((m(0.0) - 0.9997).abs() < 1e-4, "{}", m(0.0));
        assert!((m(60.0) - 2.0).abs() < 0.006, "{}", m(60.0));
        assert!((m(90.0) - 37.92).abs() < 0.05, "{}", m(90.0));
        assert_eq!(kasten_young_air_mass(90.5), None);
        assert_eq!(kasten_young_air_mass(f64::NAN), None);
    }

    #[test]
    fn meinel_gives_the_textbook_air_mass_values() {
        // I(AM1) = 1353 · 0.7 = 947 W/m², I(AM1.5) = 1353 · 0.7^(1.5^0.678) ≈ 846 W/m².
        assert!((meinel_direct_normal(1353.0, 1.0, 0.0) - 947.1).abs() < 0.1);
        assert!((meinel_direct_normal(1353.0, 1.5, 0.0) - 845.6).abs() < 0.5);
        // Higher ground sees more of the beam.
        assert!(meinel_direct_normal(1353.0, 1.5, 1.8) > meinel_direct_normal(1353.0, 1.5, 0.0));
    }

    #[test]
    fn rayleigh_depth_matches_tabulated_values() {
        // Hansen & Travis: τ_R(0.55 µm) ≈ 0.0973 at 1013 hPa; the λ⁻⁴ law makes blue ~5× red.
        assert!((rayleigh_optical_depth(550.0) - 0.0973).abs() < 0.002);
        let ratio = rayleigh_optical_depth(450.0) / rayleigh_optical_depth(675.0);
        assert!((4.9..5.4).contains(&ratio), "{ratio}");
    }

    #[test]
    fn transmittance_reddens_the_beam_with_air_mass() {
        let ratio = |m| {
            spectral_transmittance(450.0, m, STANDARD_PRESSURE_HPA, 3.0)
                / spectral_transmittance(650.0, m, STANDARD_PRESSURE_HPA, 3.0)
        };
        assert!(ratio(1.0) < 1.0 && ratio(10.0) < ratio(1.0) && ratio(38.0) > 0.0);
    }
}
