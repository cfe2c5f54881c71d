//! `weavelight render` run as a user runs it, on the paper's weave, at small sizes; the EXRs
//! are read back from disk.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;
use weavelight::light::sun::{LocalTime, Sun, SunParams};
use weavelight::render::image::{LinearImage, read_exr};

const PAPER: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/paper.toml");

/// Every layer besides R, G, B.
const LAYERS: [&str; 14] = [
    "L1.R",
    "L1.G",
    "L1.B",
    "L2.R",
    "L2.G",
    "L2.B",
    "L3.R",
    "L3.G",
    "L3.B",
    "yarn_id.Y",
    "depth.Z",
    "normal.X",
    "normal.Y",
    "normal.Z",
];

fn weavelight(args: &[&str]) -> Output {
    common::run(args)
}

/// A coarse bake, so each test takes seconds: 0.08 mm cells, 256 photons, 4 L3 rays per cell.
const COARSE_BAKE: [&str; 6] = ["--uv-spacing", "0.08", "--photons", "256", "--l3-rays", "4"];

/// Renders the paper's weave at 48 × 32 into `out` with `extra` flags; returns the JSON report.
fn render(out: &Path, extra: &[&str]) -> serde_json::Value {
    render_input(PAPER, out, &[&COARSE_BAKE[..], extra].concat())
}

/// Renders `input` (a weave or a bake) at 48 × 32 into `out`; returns the JSON report.
fn render_input(input: &str, out: &Path, extra: &[&str]) -> serde_json::Value {
    let out_dir = out.to_str().unwrap();
    let base = [
        "render", input, "--width", "48", "--height", "32", "--out", out_dir, "--json",
    ];
    let run = weavelight(&[&base[..], extra].concat());
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    serde_json::from_slice(&run.stdout).expect("stdout is exactly one JSON object")
}

fn written(report: &serde_json::Value) -> Vec<(PathBuf, PathBuf)> {
    report["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| {
            (
                PathBuf::from(i["exr"].as_str().unwrap()),
                PathBuf::from(i["png"].as_str().unwrap()),
            )
        })
        .collect()
}

/// Radiance layers finite and non-negative, depth and normals consistent with the id layer;
/// returns the number of pixels that see a lit yarn.
fn check_layers(image: &LinearImage) -> usize {
    for name in LAYERS {
        assert!(image.channel(name).is_some(), "no layer {name}");
    }
    for p in image.rgb() {
        assert!(p.iter().all(|c| c.is_finite() && *c >= 0.0), "{p:?}");
    }
    for name in &LAYERS[..9] {
        let values = image.channel(name).unwrap();
        assert!(values.iter().all(|c| c.is_finite() && *c >= 0.0), "{name}");
    }
    let ids = image.channel("yarn_id.Y").unwrap();
    let depth = image.channel("depth.Z").unwrap();
    let normal: Vec<&[f32]> = ["normal.X", "normal.Y", "normal.Z"]
        .map(|n| image.channel(n).unwrap())
        .to_vec();
    let mut lit = 0;
    for (i, &id) in ids.iter().enumerate() {
        if id >= 0.0 {
            assert!(id < 40.0 && id.fract() == 0.0, "yarn id {id}");
            assert!(depth[i].is_finite() && depth[i] > 0.0);
            let n2: f32 = normal.iter().map(|c| c[i] * c[i]).sum();
            assert!((n2 - 1.0).abs() < 1e-4);
            lit += usize::from(image.rgb()[i].iter().any(|c| *c > 0.0));
        } else {
            assert_eq!(id, -1.0);
            assert!(depth[i].is_infinite());
            // A pixel whose centre misses may still cover a yarn's edge (it is integrated
            // over its area); one amid background all round is black.
            if background_all_round(image, i) {
                assert_eq!(image.rgb()[i], [0.0; 3]);
            }
        }
    }
    lit
}

/// Whether pixel `i` and its 8 neighbours all see the background at their centres.
fn background_all_round(image: &LinearImage, i: usize) -> bool {
    image.channel("yarn_id.Y").unwrap()[i] < 0.0 && same_id_all_round(image, i)
}

/// Whether pixel `i`'s 8 neighbours see what it sees at their centres (it is not on a
/// silhouette, so the renderer sampled its centre alone).
fn same_id_all_round(image: &LinearImage, i: usize) -> bool {
    let ids = image.channel("yarn_id.Y").unwrap();
    let (w, h) = (image.width(), image.height());
    let (x, y) = (i % w, i / w);
    (y.saturating_sub(1)..=(y + 1).min(h - 1))
        .all(|y| (x.saturating_sub(1)..=(x + 1).min(w - 1)).all(|x| ids[y * w + x] == ids[i]))
}

/// Mean of the beauty pass over the pixels that see a yarn.
fn mean_on_yarns(image: &LinearImage) -> [f64; 3] {
    let ids = image.channel("yarn_id.Y").unwrap();
    let mut sum = [0.0; 3];
    let mut n = 0.0;
    for (p, id) in image.rgb().iter().zip(ids) {
        if *id >= 0.0 {
            for c in 0..3 {
                sum[c] += f64::from(p[c]);
            }
            n += 1.0;
        }
    }
    sum.map(|s| s / n)
}

#[test]
fn paper_at_noon_and_five_writes_exr_with_layers_and_metadata() {
    let dir = tempfile::tempdir().unwrap();
    let report = render(
        dir.path(),
        &["--times", "12:00,17:00", "--view", "top,oblique"],
    );
    let files = written(&report);
    assert_eq!(files.len(), 4);
    let names: Vec<String> = files
        .iter()
        .map(|(e, _)| e.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "paper-1200-top.exr",
            "paper-1200-oblique.exr",
            "paper-1700-top.exr",
            "paper-1700-oblique.exr"
        ]
    );
    let weave = weavelight::weave::load(Path::new(PAPER)).unwrap();
    let mut means = Vec::new();
    for ((exr, png), entry) in files.iter().zip(report["images"].as_array().unwrap()) {
        assert!(png.is_file());
        let image = read_exr(exr).unwrap();
        assert_eq!((image.width(), image.height()), (48, 32));
        let lit = check_layers(&image);
        assert!(
            lit > 48 * 32 / 4,
            "{}: only {lit} lit pixels",
            exr.display()
        );
        for key in [
            "date",
            "time",
            "latitude_deg",
            "longitude_deg",
            "utc_offset_h",
            "weave",
            "view",
        ] {
            assert!(
                image.metadata(&format!("weavelight/{key}")).is_some(),
                "no {key}"
            );
        }
        assert_eq!(image.metadata("weavelight/date"), Some("2026-06-21"));
        let elevation: f64 = image
            .metadata("weavelight/sun_elevation_deg")
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(elevation, entry["sun_elevation_deg"].as_f64().unwrap());
        let azimuth: f64 = image
            .metadata("weavelight/sun_azimuth_deg")
            .unwrap()
            .parse()
            .unwrap();
        assert!((0.0..360.0).contains(&azimuth));
        // The weave's colours: the red warp is red, the green weft green, over the pixels of
        // each yarn. (Not pixel by pixel: L2 now depends on the view direction, and where it
        // leaves a yarn mostly away from the camera, the sun-coloured Phong highlight —
        // reddish at 17:00 — can outweigh the yarn's own colour in a pixel. Silhouette pixels
        // are left out: integrated over their area, they hold the yarn beside as well.)
        let ids = image.channel("yarn_id.Y").unwrap();
        let mut per_yarn = vec![[0.0f64; 2]; weave.yarns.len()];
        for (i, (p, &id)) in image.rgb().iter().zip(ids).enumerate() {
            if id >= 0.0 && same_id_all_round(&image, i) {
                per_yarn[id as usize][0] += f64::from(p[0]);
                per_yarn[id as usize][1] += f64::from(p[1]);
            }
        }
        for (id, [r, g]) in per_yarn.into_iter().enumerate() {
            if r + g > 0.0 {
                match weave.materials[weave.yarns[id].material].name.as_str() {
                    "red" => assert!(r > g, "red yarn {id}: {r} red, {g} green"),
                    "green" => assert!(g > r, "green yarn {id}: {r} red, {g} green"),
                    other => panic!("material {other}"),
                }
            }
        }
        means.push(mean_on_yarns(&image));
    }
    // A higher, stronger noon sun lights the fabric more than the five o'clock one.
    for (noon, five) in [(0, 2), (1, 3)] {
        let sum = |m: [f64; 3]| m.iter().sum::<f64>();
        assert!(
            sum(means[noon]) > sum(means[five]),
            "{:?} vs {:?}",
            means[noon],
            means[five]
        );
    }
}

#[test]
fn same_image_whatever_the_thread_count() {
    let one = tempfile::tempdir().unwrap();
    let two = tempfile::tempdir().unwrap();
    let flags = ["--time", "17:00", "--spp", "4", "--seed", "9"];
    let a = render(one.path(), &[&["--threads", "1"], &flags[..]].concat());
    let b = render(two.path(), &[&["--threads", "2"], &flags[..]].concat());
    assert_eq!(a["threads"], 1);
    assert_eq!(b["threads"], 2);
    let (exr_a, png_a) = &written(&a)[0];
    let (exr_b, png_b) = &written(&b)[0];
    let (ia, ib) = (read_exr(exr_a).unwrap(), read_exr(exr_b).unwrap());
    assert_eq!(ia.rgb(), ib.rgb());
    for name in LAYERS {
        let (ca, cb) = (ia.channel(name).unwrap(), ib.channel(name).unwrap());
        assert!(
            ca.iter().zip(cb).all(|(x, y)| x.to_bits() == y.to_bits()),
            "{name}"
        );
    }
    assert_eq!(std::fs::read(png_a).unwrap(), std::fs::read(png_b).unwrap());
    // A different seed moves the sub-pixel samples, and so the image.
    let three = tempfile::tempdir().unwrap();
    let c = render(
        three.path(),
        &["--time", "17:00", "--spp", "4", "--seed", "10"],
    );
    assert_ne!(read_exr(&written(&c)[0].0).unwrap().rgb(), ia.rgb());
}

/// The local time on 21 June 2026 in Moscow when the evening sun stands `elevation_deg`
/// (apparent) above the horizon, by bisection on the sun model itself.
fn evening_time_at_elevation(elevation_deg: f64) -> LocalTime {
    let at = |seconds: f64| {
        let s = seconds.round();
        let time =
            LocalTime::new((s / 3600.0) as u32, ((s % 3600.0) / 60.0) as u32, s % 60.0).unwrap();
        let sun = Sun::compute(&SunParams {
            time,
            ..SunParams::default()
        })
        .unwrap();
        (time, sun.apparent_elevation_deg)
    };
    let (mut lo, mut hi) = (17.0 * 3600.0, 23.0 * 3600.0);
    assert!(at(lo).1 > elevation_deg && at(hi).1 < elevation_deg);
    while hi - lo > 1.0 {
        let mid = 0.5 * (lo + hi);
        if at(mid).1 > elevation_deg {
            lo = mid
        } else {
            hi = mid
        }
    }
    at(lo).0
}

#[test]
fn sun_half_a_degree_up_gives_finite_non_negative_images() {
    let time = evening_time_at_elevation(0.5);
    let dir = tempfile::tempdir().unwrap();
    let report = render(
        dir.path(),
        &["--time", &time.to_string(), "--view", "top,oblique"],
    );
    for (entry, (exr, _)) in report["images"]
        .as_array()
        .unwrap()
        .iter()
        .zip(written(&report))
    {
        let elevation = entry["sun_elevation_deg"].as_f64().unwrap();
        assert!((elevation - 0.5).abs() < 0.01, "{elevation}");
        let image = read_exr(&exr).unwrap();
        let lit = check_layers(&image);
        // Grazing light still reaches the yarns' sunward flanks.
        assert!(lit > 0, "{}: no lit pixel", exr.display());
    }
}

#[test]
fn night_and_bad_input_are_refused_with_the_reason() {
    let dir = tempfile::tempdir().unwrap();
    let out_dir = dir.path().to_str().unwrap();
    let night = weavelight(&["render", PAPER, "--time", "23:30", "--out", out_dir]);
    assert!(!night.status.success());
    let err = String::from_utf8_lossy(&night.stderr);
    assert!(err.contains("below the horizon"), "{err}");
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );

    let missing = weavelight(&["render", "no/such/weave.toml", "--out", out_dir]);
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no/such/weave.toml"));

    let zero = weavelight(&["render", PAPER, "--width", "0", "--out", out_dir]);
    assert!(!zero.status.success());
    assert!(String::from_utf8_lossy(&zero.stderr).contains("image size"));
}

/// The largest value of `name` over the image.
fn channel_max(image: &LinearImage, name: &str) -> f32 {
    image
        .channel(name)
        .unwrap()
        .iter()
        .copied()
        .fold(0.0, f32::max)
}

#[test]
fn baked_light_has_subsurface_and_interreflection_layers() {
    let dir = tempfile::tempdir().unwrap();
    let report = render(dir.path(), &["--time", "12:00"]);
    assert_eq!(report["light"], "baked");
    assert_eq!(report["bake_params"]["photons_per_direction"], 256);
    let (exr, _) = &written(&report)[0];
    let image = read_exr(exr).unwrap();
    check_layers(&image);
    for name in ["L2.R", "L2.G", "L2.B", "L3.R", "L3.G", "L3.B"] {
        let max = channel_max(&image, name);
        assert!(max.is_finite() && max > 0.0, "{name} is zero everywhere");
    }
}

#[test]
fn render_from_a_bake_file_equals_render_from_the_weave() {
    let dir = tempfile::tempdir().unwrap();
    let bake_file = dir.path().join("paper.safetensors");
    let bake = weavelight(
        &[
            &["bake", PAPER, "--times", "17:00", "--quiet", "--out"][..],
            &[bake_file.to_str().unwrap()],
            &COARSE_BAKE[..],
        ]
        .concat(),
    );
    assert!(
        bake.status.success(),
        "{}",
        String::from_utf8_lossy(&bake.stderr)
    );
    let from_weave = render(&dir.path().join("weave"), &["--time", "17:00"]);
    let from_bake = render_input(bake_file.to_str().unwrap(), &dir.path().join("bake"), &[]);
    let a = read_exr(&written(&from_weave)[0].0).unwrap();
    let b = read_exr(&written(&from_bake)[0].0).unwrap();
    // The file stores L2 and L3 as f16 and S as u8: equal to f16 precision, not bit for bit.
    let mut worst = 0.0f32;
    for (p, q) in a.rgb().iter().zip(b.rgb()) {
        for c in 0..3 {
            worst = worst.max((p[c] - q[c]).abs() / p[c].abs().max(1e-3));
        }
    }
    assert!(worst < 1e-2, "largest relative difference {worst}");

    let missing = weavelight(&[
        "render",
        bake_file.to_str().unwrap(),
        "--time",
        "09:00",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!missing.status.success());
    let err = String::from_utf8_lossy(&missing.stderr);
    assert!(err.contains("not in the bake"), "{err}");

    // A place or date for a bake, whose suns are fixed, is refused naming the flag (it used to
    // render the baked Moscow sun without a word).
    for (flag, value) in [
        ("--lat", "-33.9"),
        ("--date", "2026-12-21"),
        ("--photons", "64"),
    ] {
        let refused = weavelight(&[
            "render",
            bake_file.to_str().unwrap(),
            flag,
            value,
            "--out",
            dir.path().to_str().unwrap(),
        ]);
        assert!(!refused.status.success(), "{flag}");
        let err = String::from_utf8_lossy(&refused.stderr);
        assert!(err.contains(&format!("{flag} does not apply to")), "{err}");
    }
    // The bake's sky is fixed too.
    let refused = weavelight(&[
        "render",
        bake_file.to_str().unwrap(),
        "--no-sky",
        "--out",
        dir.path().to_str().unwrap(),
    ]);
    assert!(!refused.status.success());
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(err.contains("--no-sky does not apply to"), "{err}");
}

/// `render` shows the warnings `weave info` gives about a draft (radii scaled so round yarns
/// fit), for both methods; `--quiet` silences them.
#[test]
fn render_shows_the_weave_s_warnings() {
    let dir = tempfile::tempdir().unwrap();
    let wif = concat!(env!("CARGO_MANIFEST_DIR"), "/weaves/wif-sample.wif");
    let out = dir.path().to_str().unwrap();
    for extra in [
        &["--direct-only"][..],
        &["--method", "reference", "--spp", "2"],
    ] {
        let run = weavelight(
            &[
                &[
                    "render", wif, "--width", "16", "--height", "16", "--out", out,
                ][..],
                extra,
            ]
            .concat(),
        );
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(
            err.contains("warning:") && err.contains("yarns flattened to lens sections"),
            "{extra:?}: {err}"
        );
    }
    let quiet = weavelight(&[
        "--quiet",
        "render",
        wif,
        "--direct-only",
        "--width",
        "16",
        "--height",
        "16",
        "--out",
        out,
    ]);
    assert!(quiet.status.success());
    assert!(!String::from_utf8_lossy(&quiet.stderr).contains("radii scaled"));
}

/// Under a file size limit the run ends with a message and leaves no partial file (it used to
/// die of SIGXFSZ without a word).
#[test]
fn a_file_size_limit_ends_the_run_with_a_message() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let script = format!(
        "ulimit -f 1; exec {} --quiet render {} --direct-only --width 256 --height 256 --out {}",
        env!("CARGO_BIN_EXE_weavelight"),
        PAPER,
        out.display()
    );
    let run = std::process::Command::new("sh")
        .args(["-c", &script])
        .current_dir(dir.path())
        .output()
        .unwrap();
    assert!(!run.status.success());
    assert_eq!(
        run.status.code(),
        Some(1),
        "ends by itself, not by a signal"
    );
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("file size limit"), "{err}");
    let left: Vec<_> = std::fs::read_dir(&out)
        .map(|d| d.flatten().map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(
        left.iter().all(|n| !n.to_string_lossy().contains(".tmp-")),
        "{left:?}"
    );
}

/// Runs `weavelight --quiet render ARGS --out OUT` (the input among `args`) and checks it
/// succeeded.
fn render_into<S: AsRef<std::ffi::OsStr>>(args: &[S], out: &Path) {
    let run = common::run(
        [
            std::ffi::OsStr::new("--quiet"),
            std::ffi::OsStr::new("render"),
        ]
        .into_iter()
        .chain(args.iter().map(AsRef::as_ref))
        .chain([std::ffi::OsStr::new("--out"), out.as_os_str()]),
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
}

/// A killed run's hidden temporary (any output's, made on this host by a process that is gone)
/// is removed by the next run that writes into the same directory; another host's is kept.
#[test]
fn a_dead_run_s_temporaries_are_cleaned_by_the_next_run() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let host = weavelight::io::host_name();
    let dead = out.join(format!(".earlier.exr.tmp-{host}-4294967294"));
    let elsewhere = out.join(".earlier.exr.tmp-another-host-4294967294");
    for p in [&dead, &elsewhere] {
        std::fs::write(p, b"half an image").unwrap();
    }
    render_into(
        &[PAPER, "--direct-only", "--width", "32", "--height", "32"],
        &out,
    );
    assert!(!dead.exists(), "the dead run's temporary is gone");
    assert!(
        elsewhere.exists(),
        "another host's temporary is not ours to judge"
    );
}

/// One run never writes one file twice: a time or view named twice is refused, and two times
/// within one minute get names of their own.
#[test]
fn outputs_of_one_run_never_overwrite_each_other() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().to_str().unwrap();
    let small = [
        "--direct-only",
        "--width",
        "16",
        "--height",
        "16",
        "--out",
        out,
    ];
    for (flag, list, named) in [
        ("--times", "12:00,12:00", "--times lists 12:00:00 twice"),
        ("--view", "top,top", "--view lists top twice"),
    ] {
        let run = weavelight(&[&["render", PAPER, flag, list][..], &small].concat());
        assert!(!run.status.success(), "{flag} {list}");
        let err = String::from_utf8_lossy(&run.stderr);
        assert!(err.contains(named), "{err}");
    }
    let run = weavelight(
        &[
            &["--quiet", "render", PAPER, "--times", "12:00:10,12:00:40"][..],
            &small,
        ]
        .concat(),
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    for name in ["paper-120010-oblique.exr", "paper-120040-oblique.exr"] {
        assert!(dir.path().join(name).is_file(), "{name}");
    }
}

/// The EXR as OpenEXR's own library reads it (`scripts/exr-header.py`, the second reader):
/// the standard attributes say the scene's local date and time, UTC offset (OpenEXR's sign),
/// place and camera; the custom ones hold JSON, not Rust `Debug` text; no channel is marked
/// perceptually quantised.
#[test]
fn the_exr_carries_openexr_standard_attributes_a_second_reader_understands() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let small = ["--direct-only", "--width", "48", "--height", "32"];
    render_into(&[&[PAPER, "--time", "17:00"][..], &small].concat(), &out);
    let script = concat!(env!("CARGO_MANIFEST_DIR"), "/scripts/exr-header.py");
    let read = std::process::Command::new("python3")
        .arg(script)
        .arg(out.join("paper-1700-oblique.exr"))
        .output()
        .expect("python3 runs (scripts/setup-deps.sh installs the OpenEXR bindings)");
    assert!(
        read.status.success(),
        "{}",
        String::from_utf8_lossy(&read.stderr)
    );
    let h: serde_json::Value = serde_json::from_slice(&read.stdout).unwrap();
    assert_eq!(h["capDate"], "2026:06:21 17:00:00");
    assert_eq!(h["utcOffset"], -10800.0, "UTC = local + utcOffset");
    assert!((h["latitude"].as_f64().unwrap() - 55.7558).abs() < 1e-4);
    assert!((h["longitude"].as_f64().unwrap() - 37.6173).abs() < 1e-4);
    for key in ["worldToCamera", "worldToNDC"] {
        let rows = h[key].as_array().unwrap_or_else(|| panic!("{key}: {h}"));
        assert!(rows.len() == 4 && rows.iter().all(|r| r.as_array().unwrap().len() == 4));
    }
    // The rotation part of worldToCamera is orthonormal (rows of Imath's matrix).
    let m: Vec<Vec<f64>> = serde_json::from_value(h["worldToCamera"].clone()).unwrap();
    for i in 0..3 {
        for j in 0..3 {
            let dot: f64 = (0..3).map(|k| m[i][k] * m[j][k]).sum();
            assert!((dot - f64::from(i == j)).abs() < 1e-5, "{m:?}");
        }
    }
    assert!(h["comments"].as_str().unwrap().starts_with("weavelight "));
    let geometry: serde_json::Value =
        serde_json::from_str(h["weavelight/geometry"].as_str().unwrap()).expect("JSON");
    assert!(geometry["sides"].is_u64(), "{geometry}");
    let channels = h["channels"].as_array().unwrap();
    assert!(channels.iter().any(|c| c["name"] == "depth.Z"));
    assert!(
        channels.iter().all(|c| c["pLinear"] == false),
        "{channels:?}"
    );
}

/// `--camera` places the eye by hand (inline or from a TOML file): the image is named
/// `…-camera`, its `worldToCamera` puts the eye at the origin, and a camera given with `--view`
/// or a malformed one is refused.
#[test]
fn a_hand_placed_camera_renders_from_where_it_is_told() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("cam.toml");
    std::fs::write(
        &file,
        "eye = [5.0, -12.0, 8.0]\ntarget = [5.0, 5.0, 0.0]\nfov_deg = 25\n",
    )
    .unwrap();
    for (k, camera) in ["5,-12,8:5,5,0:25", file.to_str().unwrap()]
        .into_iter()
        .enumerate()
    {
        let out = dir.path().join(format!("out{k}"));
        let small = ["--direct-only", "--width", "48", "--height", "32"];
        render_into(&[&[PAPER, "--camera", camera][..], &small].concat(), &out);
        let image = read_exr(&out.join("paper-1200-camera.exr")).unwrap();
        assert_eq!(image.metadata("weavelight/view"), Some("camera"));
        let m = image.standard.world_to_camera.unwrap();
        // The eye (5, −12, 8) maps to the camera's origin.
        let eye = [5.0f32, -12.0, 8.0];
        for j in 0..3 {
            let x: f32 = (0..3).map(|i| eye[i] * m[i][j]).sum::<f32>() + m[3][j];
            assert!(x.abs() < 1e-4, "{m:?}");
        }
    }
    for bad in [
        vec!["--camera", "5,-12:5,5,0"],
        vec!["--camera", "5,-12,8:5,5,0", "--view", "top"],
        vec!["--ortho-width", "10"],
    ] {
        let run = common::run(
            ["render", PAPER, "--direct-only"]
                .into_iter()
                .chain(bad.clone()),
        );
        assert!(!run.status.success(), "{bad:?}");
    }
}

/// `--region` frames part of the fabric: the top view's centre is the region's centre, the
/// EXR names the region, and a region off the fabric is refused with the fabric's extent.
#[test]
fn a_region_frames_part_of_the_fabric() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let small = [
        "--direct-only",
        "--width",
        "48",
        "--height",
        "32",
        "--view",
        "top",
    ];
    render_into(
        &[&[PAPER, "--region", "4,6,10,10"][..], &small].concat(),
        &out,
    );
    let image = read_exr(&out.join("paper-1200-top.exr")).unwrap();
    assert_eq!(image.metadata("weavelight/region_mm"), Some("4,6,10,10"));
    // The region's centre (7, 8, 0) maps to the middle of the image (NDC 0, 0).
    let m = image.standard.world_to_ndc.unwrap();
    let p = [7.0f32, 8.0, 0.0];
    let ndc: Vec<f32> = (0..4)
        .map(|j| (0..3).map(|i| p[i] * m[i][j]).sum::<f32>() + m[3][j])
        .collect();
    let (x, y) = (ndc[0] / ndc[3], ndc[1] / ndc[3]);
    assert!(x.abs() < 1e-3 && y.abs() < 1e-3, "{ndc:?}");
    // The whole fabric's image does not name a region.
    render_into(&[&[PAPER][..], &small].concat(), &out);
    let whole = read_exr(&out.join("paper-1200-top.exr")).unwrap();
    assert_eq!(whole.metadata("weavelight/region_mm"), None);

    for (bad, says) in [
        ("30,30,40,40", "holds none of the fabric"),
        ("10,0,4,4", "X0 < X1"),
    ] {
        let run = common::run(
            ["render", PAPER, "--direct-only", "--region", bad, "--out"]
                .into_iter()
                .chain([out.to_str().unwrap()]),
        );
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert!(
            !run.status.success() && stderr.contains(says),
            "{bad}: {stderr}"
        );
    }
}

/// A day in one command: `--from`, `--to`, `--every` give numbered frames (in time order, the
/// time in each one's metadata) and a contact sheet; a bake of those times serves the same
/// frames; sunrise and sunset are words.
#[test]
fn a_day_renders_as_numbered_frames_and_a_contact_sheet() {
    let dir = tempfile::tempdir().unwrap();
    let day = ["--from", "08:00", "--to", "16:00", "--every", "240"];
    let small = ["--width", "40", "--height", "30"];
    let out = dir.path().join("day");
    render_into(
        &[&[PAPER, "--direct-only"][..], &day, &small].concat(),
        &out,
    );
    for (k, time) in ["08:00:00", "12:00:00", "16:00:00"].into_iter().enumerate() {
        let frame = read_exr(&out.join(format!("paper-oblique-{:04}.exr", k + 1))).unwrap();
        assert_eq!(frame.metadata("weavelight/time"), Some(time));
    }
    assert!(!out.join("paper-oblique-0004.exr").exists());
    let sheet = image::open(out.join("paper-oblique-day.png")).unwrap();
    assert_eq!((sheet.width(), sheet.height()), (3 * 40, 30));

    // One bake serves the day: the same frames from a bake of those times.
    let bake = dir.path().join("day.bake");
    let coarse = ["--uv-spacing", "0.1", "--photons", "64", "--l3-rays", "0"];
    let baked = common::run(
        ["--quiet", "bake", PAPER, "--times", "08:00,12:00,16:00"]
            .iter()
            .chain(&coarse)
            .map(std::ffi::OsStr::new)
            .chain([std::ffi::OsStr::new("--out"), bake.as_os_str()]),
    );
    assert!(
        baked.status.success(),
        "{}",
        String::from_utf8_lossy(&baked.stderr)
    );
    let from_bake = dir.path().join("from-bake");
    let bake_arg = bake.to_str().unwrap();
    render_into(&[&[bake_arg][..], &day, &small].concat(), &from_bake);
    assert!(from_bake.join("paper-oblique-0003.exr").exists());
    assert!(from_bake.join("paper-oblique-day.png").exists());

    // Sunrise to sunset at midsummer in Moscow, every 3 hours: the first frame is at dawn.
    let words = dir.path().join("words");
    let sun_words = ["--from", "sunrise", "--to", "sunset", "--every", "180"];
    render_into(
        &[&[PAPER, "--direct-only"][..], &sun_words, &small].concat(),
        &words,
    );
    let first = read_exr(&words.join("paper-oblique-0001.exr")).unwrap();
    let elevation: f64 = first
        .metadata("weavelight/sun_elevation_deg")
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        (0.0..2.0).contains(&elevation),
        "sunrise frame at {elevation}°"
    );
}

/// The sky is the second light by default; `--no-sky` renders the sun alone, `--sky-model`
/// and `--ground-albedo` change the sky, and the EXR says which sky lit it (JSON).
#[test]
fn the_sky_lights_the_fabric_unless_no_sky_is_given() {
    let dir = tempfile::tempdir().unwrap();
    let run = |name: &str, extra: &[&str]| {
        let report = render(
            &dir.path().join(name),
            &[&["--time", "12:00"][..], extra].concat(),
        );
        let image = read_exr(&written(&report)[0].0).unwrap();
        let sky = image.metadata("weavelight/sky").unwrap().to_owned();
        (mean_on_yarns(&image), sky)
    };
    let (sky, sky_attr) = run("sky", &[]);
    let (sun_only, no_sky_attr) = run("sun", &["--no-sky"]);
    let (preetham, preetham_attr) = run("preetham", &["--sky-model", "preetham"]);
    let (bright_ground, ground_attr) = run("ground", &["--ground-albedo", "0.8"]);

    assert_eq!(no_sky_attr, "null");
    let attr = |s: &str| serde_json::from_str::<serde_json::Value>(s).expect("the sky is JSON");
    assert!(sky_attr.to_lowercase().contains("hosek"), "{sky_attr}");
    assert!(
        preetham_attr.to_lowercase().contains("preetham"),
        "{preetham_attr}"
    );
    assert_ne!(attr(&ground_attr), attr(&sky_attr));
    for c in 0..3 {
        // The sky adds light in every channel; it is blue, so most in blue.
        assert!(sky[c] > sun_only[c], "channel {c}: {sky:?} vs {sun_only:?}");
        // Preetham's sky is the brighter of the two; a brighter ground brightens the sky.
        assert!(preetham[c] > sky[c], "channel {c}: {preetham:?} vs {sky:?}");
        assert!(
            bright_ground[c] > sky[c],
            "channel {c}: {bright_ground:?} vs {sky:?}"
        );
    }
    let gain = |c: usize| sky[c] / sun_only[c];
    assert!(
        gain(2) > gain(0),
        "the sky's light is bluer than the sun's: {sky:?} vs {sun_only:?}"
    );

    // Impossible sky parameters are refused with the reason.
    for (flag, value, reason) in [
        ("--ground-albedo", "1.5", "albedo"),
        ("--sky-rays", "0", "sky-rays"),
        ("--sky-model", "cie", "sky-model"),
    ] {
        let refused = weavelight(&[
            "render",
            PAPER,
            flag,
            value,
            "--out",
            dir.path().to_str().unwrap(),
        ]);
        assert!(!refused.status.success(), "{flag} {value}");
        let err = String::from_utf8_lossy(&refused.stderr);
        assert!(err.contains(reason), "{flag} {value}: {err}");
    }
}

#[test]
fn a_sequences_frames_are_the_frames_rendered_one_by_one() {
    // Two times and two views: each view is traced once and shaded under both suns. Each
    // frame's pixels are those of a render of its time alone (whose bake is of that sun
    // alone, with the same tables: each sun's classes are its own), every layer to the bit.
    let dir = tempfile::tempdir().unwrap();
    let both = render(
        &dir.path().join("both"),
        &[
            "--times",
            "12:00,17:00",
            "--view",
            "top,oblique",
            "--spp",
            "4",
        ],
    );
    let images = written(&both);
    assert_eq!(images.len(), 4);
    for (k, time) in ["17:00", "12:00"].into_iter().enumerate() {
        let alone = render(
            &dir.path().join(format!("alone-{k}")),
            &["--times", time, "--view", "top,oblique", "--spp", "4"],
        );
        let name = |p: &PathBuf| p.file_name().unwrap().to_owned();
        for (exr, _) in written(&alone) {
            let same = images
                .iter()
                .find(|(e, _)| name(e) == name(&exr))
                .expect("the sequence has the frame");
            let (a, b) = (read_exr(&same.0).unwrap(), read_exr(&exr).unwrap());
            let bits = |i: &LinearImage| -> Vec<u32> {
                let mut v: Vec<u32> = i.rgb().iter().flatten().map(|x| x.to_bits()).collect();
                for c in LAYERS {
                    v.extend(i.channel(c).unwrap().iter().map(|x| x.to_bits()));
                }
                v
            };
            assert!(bits(&a) == bits(&b), "{} differs", exr.display());
        }
    }
}
