//! Spectra to colour: the sun's extraterrestrial spectrum, the CIE 1931 observer and linear sRGB.
//!
//! Colours are integrated over 380–780 nm in 10 nm steps, on the CIE 1931 table's own
//! wavelengths. Outside that band the colour-matching functions are below 0.2 % of their
//! peaks, so nothing visible is lost; the spectra integrated here are smooth on a 10 nm scale.

/// First wavelength of the visible grid, nm.
pub const LAMBDA_MIN_NM: f64 = 380.0;
/// Step of the visible grid, nm.
pub const LAMBDA_STEP_NM: f64 = 10.0;
/// Samples of the visible grid (380, 390, …, 780 nm).
pub const SAMPLES: usize = 41;

/// Wavelength of grid sample `i`, nm.
pub fn wavelength_nm(i: usize) -> f64 {
    LAMBDA_MIN_NM + LAMBDA_STEP_NM * i as f64
}

/// Effective temperature of the solar photosphere, K (IAU 2015 nominal value 5772 K).
pub const SUN_TEMPERATURE_K: f64 = 5772.0;

/// Solar constant used throughout, W/m² at 1 AU: Meinel & Meinel's 1353 W/m², so that the
/// spectral model and the broadband transmittance of [`super::atmosphere`] share one
/// extraterrestrial irradiance (the modern value, 1361 W/m², is 0.6 % higher).
pub const SOLAR_CONSTANT_W_M2: f64 = 1353.0;

/// Maximum luminous efficacy of radiation, lm/W (the SI definition of the candela).
pub const KM_LM_PER_W: f64 = 683.0;

/// Spectral irradiance of the sun above the atmosphere at 1 AU, W/(m²·nm), approximated by a
/// black body at [`SUN_TEMPERATURE_K`] whose total irradiance is [`SOLAR_CONSTANT_W_M2`].
///
/// Across the visible band a 5772 K black body follows the measured solar spectrum to within
/// about ±10 % (the Fraunhofer lines averaged out), which moves the sun's chromaticity by less
/// than the atmosphere does between noon and evening.
pub fn extraterrestrial_w_m2_nm(lambda_nm: f64) -> f64 {
    // Planck's law, normalised by the Stefan–Boltzmann total σT⁴/π of the radiance.
    const H: f64 = 6.626_070_15e-34;
    const C: f64 = 2.997_924_58e8;
    const K: f64 = 1.380_649e-23;
    const SIGMA: f64 = 5.670_374_419e-8;
    let t = SUN_TEMPERATURE_K;
    let lambda = lambda_nm * 1e-9;
    let radiance_per_m = 2.0 * H * C * C / lambda.powi(5) / ((H * C / (lambda * K * t)).exp_m1());
    let fraction_per_m = std::f64::consts::PI * radiance_per_m / (SIGMA * t.powi(4));
    SOLAR_CONSTANT_W_M2 * fraction_per_m * 1e-9
}

/// The CIE 1931 2° standard observer `(x̄, ȳ, z̄)` at the grid's wavelengths (CIE 015:2004,
/// table T.4, every 10 nm).
pub fn cie_1931(sample: usize) -> [f64; 3] {
    CIE_1931[sample]
}

#[rustfmt::skip]
const CIE_1931: [[f64; 3]; SAMPLES] = [
    [0.001368, 0.000039, 0.00645], // 380 nm
    [0.004243, 0.00012, 0.02005], // 390 nm
    [0.01431, 0.000396, 0.06785], // 400 nm
    [0.04351, 0.00121, 0.2074], // 410 nm
    [0.13438, 0.004, 0.6456], // 420 nm
    [0.2839, 0.0116, 1.3856], // 430 nm
    [0.34828, 0.023, 1.74706], // 440 nm
    [0.3362, 0.038, 1.77211], // 450 nm
    [0.2908, 0.06, 1.6692], // 460 nm
    [0.19536, 0.09098, 1.28764], // 470 nm
    [0.09564, 0.13902, 0.81295], // 480 nm
    [0.03201, 0.20802, 0.46518], // 490 nm
    [0.0049, 0.323, 0.272], // 500 nm
    [0.0093, 0.503, 0.1582], // 510 nm
    [0.06327, 0.71, 0.07825], // 520 nm
    [0.1655, 0.862, 0.04216], // 530 nm
    [0.2904, 0.954, 0.0203], // 540 nm
    [0.43345, 0.99495, 0.00875], // 550 nm
    [0.5945, 0.995, 0.0039], // 560 nm
    [0.7621, 0.952, 0.0021], // 570 nm
    [0.9163, 0.87, 0.00165], // 580 nm
    [1.0263, 0.757, 0.0011], // 590 nm
    [1.0622, 0.631, 0.0008], // 600 nm
    [1.0026, 0.503, 0.00034], // 610 nm
    [0.85445, 0.381, 0.00019], // 620 nm
    [0.6424, 0.265, 0.00005], // 630 nm
    [0.4479, 0.175, 0.00002], // 640 nm
    [0.2835, 0.107, 0.0], // 650 nm
    [0.1649, 0.061, 0.0], // 660 nm
    [0.0874, 0.032, 0.0], // 670 nm
    [0.04677, 0.017, 0.0], // 680 nm
    [0.0227, 0.00821, 0.0], // 690 nm
    [0.0113592, 0.004102, 0.0], // 700 nm
    [0.00579035, 0.002091, 0.0], // 710 nm
    [0.00289933, 0.001047, 0.0], // 720 nm
    [0.00143997, 0.00052, 0.0], // 730 nm
    [0.000690079, 0.0002492, 0.0], // 740 nm
    [0.000332301, 0.00012, 0.0], // 750 nm
    [0.000166151, 0.00006, 0.0], // 760 nm
    [0.0000830753, 0.00003, 0.0], // 770 nm
    [0.0000415099, 0.00001499, 0.0], // 780 nm
];

/// Tristimulus values `∫ S(λ) (x̄, ȳ, z̄)(λ) dλ` of a spectrum given on the visible grid
/// (units of `S` times nm), by the trapezoidal rule.
pub fn tristimulus(spectrum: &[f64; SAMPLES]) -> [f64; 3] {
    let mut xyz = [0.0; 3];
    for (i, &s) in spectrum.iter().enumerate() {
        let weight = if i == 0 || i == SAMPLES - 1 {
            0.5 * LAMBDA_STEP_NM
        } else {
            LAMBDA_STEP_NM
        };
        let cmf = cie_1931(i);
        for (sum, c) in xyz.iter_mut().zip(cmf) {
            *sum += weight * s * c;
        }
    }
    xyz
}

/// Chromaticity `(x, y)` of tristimulus values.
pub fn chromaticity(xyz: [f64; 3]) -> [f64; 2] {
    let sum = xyz[0] + xyz[1] + xyz[2];
    [xyz[0] / sum, xyz[1] / sum]
}

/// CIE XYZ to linear-light sRGB (ITU-R BT.709 primaries, D65 white, IEC 61966-2-1 matrix).
pub fn xyz_to_linear_srgb(xyz: [f64; 3]) -> [f64; 3] {
    let [x, y, z] = xyz;
    [
        3.240_454_2 * x - 1.537_138_5 * y - 0.498_531_4 * z,
        -0.969_266_0 * x + 1.876_010_8 * y + 0.041_556_0 * z,
        0.055_643_4 * x - 0.204_025_9 * y + 1.057_225_2 * z,
    ]
}

/// Linear-light sRGB to CIE XYZ: the inverse of [`xyz_to_linear_srgb`] (IEC 61966-2-1).
pub fn linear_srgb_to_xyz(rgb: [f64; 3]) -> [f64; 3] {
    let [r, g, b] = rgb;
    [
        0.412_456_4 * r + 0.357_576_1 * g + 0.180_437_5 * b,
        luminance(rgb),
        0.019_333_9 * r + 0.119_192_0 * g + 0.950_304_1 * b,
    ]
}

/// Relative luminance `Y` of a linear sRGB colour (the middle row of the sRGB→XYZ matrix).
pub fn luminance(rgb: [f64; 3]) -> f64 {
    0.212_672_9 * rgb[0] + 0.715_152_2 * rgb[1] + 0.072_175_0 * rgb[2]
}

/// Linear sRGB of a spectrum, scaled so its luminance is `target_luminance`.
///
/// A deep-red evening sun lies outside the sRGB gamut (its spectrum is close to the spectral
/// locus beyond 600 nm): negative components are clipped to zero before scaling, which keeps
/// the hue and the luminance and loses only saturation that sRGB cannot show.
pub fn srgb_with_luminance(spectrum: &[f64; SAMPLES], target_luminance: f64) -> [f64; 3] {
    let rgb = xyz_to_linear_srgb(tristimulus(spectrum)).map(|c| c.max(0.0));
    let y = luminance(rgb);
    if y > 0.0 && y.is_finite() {
        rgb.map(|c| c * target_luminance / y)
    } else {
        [0.0; 3]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn planck_grid(t: f64) -> [f64; SAMPLES] {
        std::array::from_fn(|i| {
            let l = wavelength_nm(i) * 1e-9;
            1.0 / (l.powi(5)
                * ((6.626_070_15e-34 * 2.997_924_58e8 / (l * 1.380_649e-23 * t)).exp_m1()))
        })
    }

    #[test]
    fn colour_matching_functions_integrate_to_the_cie_value() {
        // Equal-energy white: the three integrals of the CIE 1931 tables are all 106.857 nm.
        let flat = tristimulus(&[1.0; SAMPLES]);
        for v in flat {
            assert!((v - 106.857).abs() < 0.01 * 106.857, "{flat:?}");
        }
    }

    #[test]
    fn illuminant_a_has_its_published_chromaticity() {
        // CIE illuminant A is a 2856 K Planckian radiator: x = 0.44757, y = 0.40745 (CIE 15:2004).
        let [x, y] = chromaticity(tristimulus(&planck_grid(2856.0)));
        assert!(
            (x - 0.44757).abs() < 0.002 && (y - 0.40745).abs() < 0.002,
            "{x} {y}"
        );
    }

    #[test]
    fn d65_white_maps_to_equal_srgb() {
        // D65 (x, y) = (0.3127, 0.3290) with Y = 1 is sRGB (1, 1, 1).
        let (x, y) = (0.3127, 0.3290);
        let rgb = xyz_to_linear_srgb([x / y, 1.0, (1.0 - x - y) / y]);
        for c in rgb {
            assert!((c - 1.0).abs() < 2e-3, "{rgb:?}");
        }
        assert!((luminance([1.0; 3]) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn extraterrestrial_spectrum_carries_the_solar_constant() {
        // Integrate 100 nm – 100 µm on a log grid: the total is the solar constant, and the
        // visible band 380–780 nm holds about 44 % of it, as for the measured spectrum.
        let (mut total, mut visible) = (0.0, 0.0);
        let n = 20_000;
        let (a, b) = (100f64.ln(), 100_000f64.ln());
        for k in 0..n {
            let l = (a + (b - a) * (k as f64 + 0.5) / n as f64).exp();
            let dl = l * (b - a) / n as f64;
            let e = extraterrestrial_w_m2_nm(l) * dl;
            total += e;
            if (380.0..780.0).contains(&l) {
                visible += e;
            }
        }
        assert!((total / SOLAR_CONSTANT_W_M2 - 1.0).abs() < 1e-3, "{total}");
        assert!(
            (0.40..0.48).contains(&(visible / total)),
            "{}",
            visible / total
        );
    }

    #[test]
    fn out_of_gamut_red_is_clipped_not_negative() {
        let mut red = [0.0; SAMPLES];
        red[SAMPLES - 5] = 1.0; // 740 nm only
        let rgb = srgb_with_luminance(&red, 2.0);
        assert!(rgb.iter().all(|&c| c >= 0.0 && c.is_finite()), "{rgb:?}");
        assert!((luminance(rgb) - 2.0).abs() < 1e-12);
        assert!(rgb[0] > 10.0 * rgb[2]);
    }
}
