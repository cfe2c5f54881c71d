//! `weavelight sun` run as a user runs it.

mod common;

use std::process::Output;

fn weavelight(args: &[&str]) -> Output {
    common::run(["sun"].iter().chain(args))
}

fn json(args: &[&str]) -> serde_json::Value {
    let out = weavelight(&[args, &["--json"]].concat());
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("stdout is exactly one JSON object")
}

fn field(v: &serde_json::Value, name: &str) -> f64 {
    v[name]
        .as_f64()
        .unwrap_or_else(|| panic!("no number {name} in {v}"))
}

#[test]
fn json_has_the_issue_field_names_and_the_nrel_answer() {
    let v = json(&[
        "--date",
        "2003-10-17",
        "--time",
        "12:30:30",
        "--utc-offset",
        "-7",
        "--lat",
        "39.742476",
        "--lon",
        "-105.1786",
        "--height",
        "1830.14",
        "--pressure",
        "820",
        "--temperature",
        "11",
        "--delta-t",
        "67",
    ]);
    assert!((field(&v, "zenith_deg") - 50.11162).abs() < 2e-5);
    assert!((field(&v, "azimuth_deg") - 194.34024).abs() < 2e-5);
    let (geometric, apparent) = (
        field(&v, "elevation_deg"),
        field(&v, "apparent_elevation_deg"),
    );
    assert!(apparent > geometric && (apparent + field(&v, "zenith_deg") - 90.0).abs() < 1e-9);
    assert!(field(&v, "irradiance_w_m2") > 0.0);
    let rgb = v["rgb"].as_array().unwrap();
    assert_eq!(rgb.len(), 3);
    assert!(rgb.iter().all(|c| c.as_f64().unwrap() > 0.0));
}

#[test]
fn defaults_are_moscow_on_midsummer_noon() {
    let v = json(&[]);
    assert_eq!(v["params"]["date"], "2026-06-21");
    assert_eq!(v["params"]["time"], "12:00:00");
    assert_eq!(field(&v["params"], "utc_offset_h"), 3.0);
    assert_eq!(field(&v["params"], "latitude_deg"), 55.7558);
    assert_eq!(field(&v["params"], "longitude_deg"), 37.6173);
    assert!(field(&v, "elevation_deg") > 50.0);
    // 17:00 on the default day: still well above the horizon, lower and in the west.
    let five = json(&["--time", "17:00"]);
    assert!((25.0..45.0).contains(&field(&five, "elevation_deg")));
    assert!((220.0..300.0).contains(&field(&five, "azimuth_deg")));
}

#[test]
fn sky_summary_when_asked_and_refused_at_night() {
    let v = json(&["--sky"]);
    let lux = field(&v["sky"], "horizontal_illuminance_lux");
    assert!((5_000.0..60_000.0).contains(&lux), "{lux}");
    let night = weavelight(&[
        "--sky",
        "--date",
        "2026-12-21",
        "--lat",
        "69.6492",
        "--lon",
        "18.9553",
        "--utc-offset",
        "1",
    ]);
    assert!(!night.status.success());
    let err = String::from_utf8_lossy(&night.stderr);
    assert!(err.contains("below the horizon"), "{err}");
    // Without --sky the same polar-night noon is reported, not refused.
    let quiet_night = json(&[
        "--date",
        "2026-12-21",
        "--lat",
        "69.6492",
        "--lon",
        "18.9553",
        "--utc-offset",
        "1",
    ]);
    assert_eq!(quiet_night["above_horizon"], false);
    assert_eq!(field(&quiet_night, "irradiance_w_m2"), 0.0);
    assert!(quiet_night["air_mass"].is_null());
}

#[test]
fn bad_input_is_refused_with_the_reason_and_no_panic() {
    for (args, reason) in [
        (&["--lat", "91"][..], "latitude"),
        (&["--lon", "-180.5"][..], "longitude"),
        (&["--utc-offset", "15"][..], "UTC"),
        (&["--utc-offset", "nan"][..], "utc_offset_h"),
        (&["--date", "2023-02-29"][..], "day 29 is not 1–28"),
        (&["--date", "21.06.2026"][..], "YYYY-MM-DD"),
        (&["--time", "25:00"][..], "hour 25"),
        (&["--time", "noon"][..], "HH:MM"),
        (&["--turbidity", "0.5"][..], "turbidity"),
        (&["--lat", "abc"][..], "abc"),
    ] {
        let out = weavelight(args);
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{args:?} succeeded");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
        assert!(err.contains(reason), "{args:?}: {err}");
        assert!(out.stdout.is_empty(), "{args:?} printed to stdout");
    }
}

#[test]
fn every_flag_has_help() {
    let out = weavelight(&["--help"]);
    let help = String::from_utf8_lossy(&out.stdout);
    for flag in [
        "--date",
        "--time",
        "--utc-offset",
        "--lat",
        "--lon",
        "--height",
        "--pressure",
        "--temperature",
        "--delta-t",
        "--turbidity",
        "--sky",
        "--json",
    ] {
        let line = help
            .lines()
            .find(|l| l.trim_start().starts_with(flag))
            .unwrap_or_else(|| panic!("{flag} missing"));
        let described = line.trim().len() > flag.len() + 12
            || help
                .split(flag)
                .nth(1)
                .is_some_and(|rest| rest.lines().nth(1).is_some_and(|l| !l.trim().is_empty()));
        assert!(described, "{flag} has no help: {line}");
    }
}

/// `--tz` gives the zone's offset for the date, daylight saving included: Denver is UTC−6 in
/// June and UTC−7 in January; an unknown zone, or --tz with --utc-offset, is refused.
#[test]
fn a_time_zone_gives_the_offset_of_the_date() {
    let place = ["--time", "12:00", "--lat", "39.74", "--lon", "-104.99"];
    for (date, offset) in [("2026-06-21", "-6"), ("2026-01-15", "-7")] {
        let zoned = json(&[&["--date", date, "--tz", "America/Denver"], &place[..]].concat());
        let fixed = json(&[&["--date", date, "--utc-offset", offset], &place[..]].concat());
        assert_eq!(zoned, fixed, "{date}");
    }
    let unknown = weavelight(&["--tz", "Mars/Olympus"]);
    assert!(!unknown.status.success());
    assert!(String::from_utf8_lossy(&unknown.stderr).contains("Mars/Olympus"));
    let both = weavelight(&["--tz", "Europe/Moscow", "--utc-offset", "3"]);
    assert!(!both.status.success());
}
