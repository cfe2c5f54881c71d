//! The sun against published values, across the date line, in polar day and night, and at the
//! horizon.

use weavelight::light::sun::{CivilDate, LocalTime, Sun, SunError, SunParams};

fn params(date: &str, time: &str, utc_offset_h: f64, lat: f64, lon: f64) -> SunParams {
    SunParams {
        date: date.parse().unwrap(),
        time: time.parse().unwrap(),
        utc_offset_h,
        latitude_deg: lat,
        longitude_deg: lon,
        ..SunParams::default()
    }
}

/// NREL's SPA test case (Reda & Andreas 2004, table A5.1 and the `spa_tester` output).
fn nrel_test_case() -> SunParams {
    SunParams {
        height_m: 1830.14,
        pressure_hpa: 820.0,
        temperature_c: 11.0,
        delta_t_s: Some(67.0),
        ..params("2003-10-17", "12:30:30", -7.0, 39.742476, -105.1786)
    }
}

#[test]
fn nrel_spa_test_case() {
    let sun = Sun::compute(&nrel_test_case()).unwrap();
    // Published: topocentric zenith 50.11162° (refracted), azimuth 194.34024°; SPA's stated
    // uncertainty is ±0.0003°, the published figures are rounded to 1e-5.
    assert!(
        (sun.zenith_deg - 50.11162).abs() < 2e-5,
        "{}",
        sun.zenith_deg
    );
    assert!(
        (sun.azimuth_deg - 194.34024).abs() < 2e-5,
        "{}",
        sun.azimuth_deg
    );
    // Its intermediate output: Earth radius vector R = 0.9965422974 AU.
    assert!(
        (sun.distance_au - 0.996_542_3).abs() < 2e-5,
        "{}",
        sun.distance_au
    );
    // Refraction at 39.9° elevation, 820 hPa, 11 °C is about 0.016°, and raises the sun.
    let refraction = sun.apparent_elevation_deg - sun.elevation_deg;
    assert!((0.012..0.020).contains(&refraction), "{refraction}");
}

#[test]
fn meeus_example_25b() {
    // Meeus, "Astronomical Algorithms" (2nd ed.), example 25.b: at 1992 October 13.0 TD
    // (JDE 2448908.5; ΔT = 0 makes the civil time TD) the sun's apparent declination by the
    // full VSOP87 theory is −7°47′01.74″ = −7.783872°, and R = 0.99760775 AU; example 25.a's
    // low-accuracy method, which `distance_au` uses, gives R = 0.99766 AU.
    let sun = Sun::compute(&SunParams {
        delta_t_s: Some(0.0),
        ..params("1992-10-13", "00:00", 0.0, 0.0, 0.0)
    })
    .unwrap();
    assert!(
        (sun.declination_deg + 7.783872).abs() < 3e-4,
        "{}",
        sun.declination_deg
    );
    assert!(
        (sun.distance_au - 0.99766).abs() < 5e-6,
        "{}",
        sun.distance_au
    );
    assert!(
        (sun.distance_au - 0.997_607_75).abs() < 1e-4,
        "{}",
        sun.distance_au
    );
}

#[test]
fn moscow_default_is_high_at_noon_and_up_at_five() {
    let noon = Sun::lighting(&SunParams::default()).unwrap();
    // Solstice noon (13:00 local is true solar noon near 37.6 E at UTC+3): about 90 − 55.76 +
    // 23.44 = 57.7° at transit; at 12:00 somewhat lower, in the south-east.
    assert!(
        (50.0..58.0).contains(&noon.elevation_deg),
        "{}",
        noon.elevation_deg
    );
    assert!(
        (120.0..180.0).contains(&noon.azimuth_deg),
        "{}",
        noon.azimuth_deg
    );
    let five = Sun::lighting(&SunParams {
        time: "17:00".parse().unwrap(),
        ..SunParams::default()
    })
    .unwrap();
    assert!(five.elevation_deg > 25.0, "{}", five.elevation_deg);
    assert!(five.irradiance_w_m2 < noon.irradiance_w_m2);
    // Luminous efficacy of the direct beam: 90–105 lm/W measured under clear skies at high
    // sun (Littlefair, "The luminous efficacy of daylight: a review", Lighting Res. Technol.
    // 17(4), 1985); ours comes from the spectral model over the broadband Meinel irradiance.
    for sun in [noon, five] {
        let efficacy = sun.illuminance_lux / sun.irradiance_w_m2;
        assert!((85.0..110.0).contains(&efficacy), "{efficacy} lm/W");
    }
    // The lower sun is redder: less blue relative to red.
    assert!(five.rgb[2] / five.rgb[0] < noon.rgb[2] / noon.rgb[0]);
}

#[test]
fn same_instant_across_the_date_line_gives_the_same_sun() {
    // Kiritimati (Kiribati), 1.87 N, 157.36 W, keeps UTC+14. 12:00 there on 21 June is
    // 22:00 UTC on 20 June, and 12:00 on 20 June at UTC−10 (the neighbouring Hawaiian zone).
    let (lat, lon) = (1.87, -157.36);
    let kiribati = Sun::compute(&params("2026-06-21", "12:00", 14.0, lat, lon)).unwrap();
    let hawaii_time = Sun::compute(&params("2026-06-20", "12:00", -10.0, lat, lon)).unwrap();
    let utc = Sun::compute(&params("2026-06-20", "22:00", 0.0, lat, lon)).unwrap();
    for other in [hawaii_time, utc] {
        assert!((kiribati.elevation_deg - other.elevation_deg).abs() < 1e-9);
        assert!((kiribati.azimuth_deg - other.azimuth_deg).abs() < 1e-9);
    }
    // Kiritimati's clocks run 1.5 h ahead of its solar time: the sun stands high, in the
    // north-east (June sun north of the equator, before local solar noon).
    assert!(kiribati.elevation_deg > 60.0, "{}", kiribati.elevation_deg);
    assert!(kiribati.azimuth_deg < 90.0, "{}", kiribati.azimuth_deg);
    // A day earlier at the same wall-clock time is a different sun (the date is not ignored).
    let day_before = Sun::compute(&params("2026-06-20", "12:00", 14.0, lat, lon)).unwrap();
    assert!((day_before.azimuth_deg - kiribati.azimuth_deg).abs() > 1e-3);
}

#[test]
fn fractional_offsets_shift_the_instant() {
    // India, UTC+5:30: 17:30 local is 12:00 UTC, the same as 12:00 at UTC+0.
    let (lat, lon) = (28.61, 77.21);
    let india = Sun::compute(&params("2026-03-01", "17:30", 5.5, lat, lon)).unwrap();
    let utc = Sun::compute(&params("2026-03-01", "12:00", 0.0, lat, lon)).unwrap();
    assert!((india.elevation_deg - utc.elevation_deg).abs() < 1e-9);
}

const TROMSO: (f64, f64) = (69.6492, 18.9553);

#[test]
fn polar_day_in_tromso() {
    // Midsummer midnight, UTC+2 (CEST): the midnight sun stands due north, at its lowest
    // δ − (90° − φ) = 23.44° − 20.35° = 3.1° (plus refraction), near 00:45 local time.
    let midnight = Sun::lighting(&params("2026-06-21", "00:00", 2.0, TROMSO.0, TROMSO.1)).unwrap();
    assert!(
        (1.5..4.0).contains(&midnight.elevation_deg),
        "{}",
        midnight.elevation_deg
    );
    assert!(
        midnight.azimuth_deg < 20.0 || midnight.azimuth_deg > 340.0,
        "{}",
        midnight.azimuth_deg
    );
    assert!(midnight.irradiance_w_m2 > 0.0);
}

#[test]
fn polar_night_in_tromso_is_refused_for_lighting() {
    let p = params("2026-12-21", "12:00", 1.0, TROMSO.0, TROMSO.1);
    let noon = Sun::compute(&p).unwrap();
    assert!(!noon.above_horizon);
    assert!(
        noon.apparent_elevation_deg < 0.0,
        "{}",
        noon.apparent_elevation_deg
    );
    assert_eq!(
        (noon.irradiance_w_m2, noon.rgb, noon.air_mass),
        (0.0, [0.0; 3], None)
    );
    let err = Sun::lighting(&p).unwrap_err();
    assert!(matches!(err, SunError::BelowHorizon { .. }));
    let message = err.to_string();
    assert!(
        message.contains("below the horizon") && message.contains("2026-12-21"),
        "{message}"
    );
}

/// The sun on 21 June in Moscow when it stands `target_deg` up in the afternoon, found by
/// bisection on the second of the day (solar noon is 12:31; the sun sinks from then to 21:18).
fn evening_sun_at(target_deg: f64) -> Sun {
    let at = |seconds: f64| {
        let s = seconds.round() as u32;
        Sun::compute(&SunParams {
            time: LocalTime::new(s / 3600, (s / 60) % 60, f64::from(s % 60)).unwrap(),
            ..SunParams::default()
        })
        .unwrap()
    };
    let (mut lo, mut hi) = (12.75 * 3600.0, 23.0 * 3600.0);
    for _ in 0..40 {
        let mid = 0.5 * (lo + hi);
        if at(mid).apparent_elevation_deg > target_deg {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    at(lo)
}

#[test]
fn half_a_degree_above_the_horizon_is_finite_and_red() {
    let sun = evening_sun_at(0.5);
    assert!(
        (sun.apparent_elevation_deg - 0.5).abs() < 0.01,
        "{}",
        sun.apparent_elevation_deg
    );
    let m = sun.air_mass.unwrap();
    assert!((25.0..32.0).contains(&m), "air mass {m}");
    assert!(sun.irradiance_w_m2.is_finite() && sun.irradiance_w_m2 > 0.0);
    assert!(sun.irradiance_w_m2 < 100.0, "{}", sun.irradiance_w_m2);
    assert!(
        sun.rgb.iter().all(|c| c.is_finite() && *c >= 0.0),
        "{:?}",
        sun.rgb
    );
    assert!(sun.rgb[0] > 5.0 * sun.rgb[2], "{:?}", sun.rgb);
    let y = 0.212_672_9 * sun.rgb[0] + 0.715_152_2 * sun.rgb[1] + 0.072_175_0 * sun.rgb[2];
    assert!((y - sun.irradiance_w_m2).abs() < 1e-9 * sun.irradiance_w_m2);
}

#[test]
fn irradiance_falls_monotonically_towards_the_horizon() {
    let mut last = f64::INFINITY;
    for elevation in [57.0, 45.0, 30.0, 15.0, 5.0, 2.0, 0.5] {
        let sun = evening_sun_at(elevation);
        assert!(
            sun.irradiance_w_m2 < last,
            "{elevation}: {}",
            sun.irradiance_w_m2
        );
        last = sun.irradiance_w_m2;
    }
}

#[test]
fn dates_parse_from_text() {
    assert_eq!("2026-06-21".parse::<CivilDate>().unwrap().day, 21);
}

#[test]
fn extreme_but_valid_inputs_give_a_finite_sun_or_a_clear_error() {
    for date in ["1583-01-01", "2000-02-29", "2999-12-31"] {
        for time in ["00:00", "12:00:00", "23:59:59.999"] {
            for utc_offset_h in [-14.0, -3.5, 0.0, 14.0] {
                for (lat, lon) in [(-90.0, -180.0), (90.0, 180.0), (0.0, 0.0), (89.99, -0.01)] {
                    let p = params(date, time, utc_offset_h, lat, lon);
                    let sun = Sun::compute(&p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
                    let finite = [
                        sun.elevation_deg,
                        sun.apparent_elevation_deg,
                        sun.azimuth_deg,
                    ]
                    .iter()
                    .chain(&sun.rgb)
                    .all(|v| v.is_finite());
                    assert!(finite, "{p:?}: {sun:?}");
                    assert!((0.0..360.0).contains(&sun.azimuth_deg), "{sun:?}");
                    assert!((sun.direction().length() - 1.0).abs() < 1e-12);
                    assert!(sun.irradiance_w_m2 >= 0.0 && sun.rgb.iter().all(|&c| c >= 0.0));
                }
            }
        }
    }
}
