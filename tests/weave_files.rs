//! The weave files shipped in `weaves/` load, weave what they say, and malformed files are
//! refused naming file, line and field.

use std::path::{Path, PathBuf};
use weavelight::weave::{self, Loaded, YarnSet};

fn shipped(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("weaves")
        .join(name)
}

fn load(name: &str) -> Loaded {
    weave::load_with_warnings(&shipped(name)).unwrap_or_else(|e| panic!("{e}"))
}

/// `warp_over[pick][end]` read back from the heights of the warp yarns' control points at the
/// weft yarns' positions.
fn drawdown_from_heights(loaded: &Loaded) -> Vec<Vec<bool>> {
    let f = &loaded.fabric;
    let weft_x: Vec<f64> = f
        .yarns
        .iter()
        .filter(|y| y.set == YarnSet::Weft)
        .map(|y| y.control_points[0].x)
        .collect();
    let warps: Vec<_> = f.yarns.iter().filter(|y| y.set == YarnSet::Warp).collect();
    weft_x
        .iter()
        .map(|&x| {
            warps
                .iter()
                .map(|w| {
                    w.control_points
                        .iter()
                        .find(|p| (p.x - x).abs() < 1e-9)
                        .unwrap()
                        .z
                        > 0.0
                })
                .collect()
        })
        .collect()
}

#[test]
fn paper_scene_is_a_red_green_plain_weave_of_40_yarns() {
    let loaded = load("paper.toml");
    let f = &loaded.fabric;
    assert_eq!(
        (
            f.yarns.len(),
            f.count(YarnSet::Warp),
            f.count(YarnSet::Weft)
        ),
        (40, 20, 20)
    );
    assert_eq!(f.repeat, Some((2, 2)));
    assert!(loaded.warnings.is_empty(), "{:?}", loaded.warnings);
    let red = &f.materials[f.yarns[0].material];
    let green = &f.materials[f.yarns[39].material];
    assert_eq!((red.name.as_str(), green.name.as_str()), ("red", "green"));
    assert!(red.albedo[0] > red.albedo[1] && green.albedo[1] > green.albedo[0]);
    let down = drawdown_from_heights(&loaded);
    for (i, row) in down.iter().enumerate() {
        for (j, &over) in row.iter().enumerate() {
            assert_eq!(
                over,
                (i + j) % 2 == 0,
                "plain weave alternates at pick {i}, end {j}"
            );
        }
    }
    assert!(
        f.yarns.iter().all(|y| y.periodic),
        "20 is a whole number of 2-yarn repeats"
    );
    let [lo, hi] = f.bounds_mm().unwrap();
    assert!(
        (lo - glam::DVec3::new(-0.2, -0.2, -0.4)).length() < 1e-12,
        "{lo}"
    );
    assert!(
        (hi - glam::DVec3::new(20.2, 20.2, 0.4)).length() < 1e-12,
        "{hi}"
    );
}

#[test]
fn twill_satin_and_basket_weave_their_patterns() {
    let twill = load("twill-2-2.toml");
    assert_eq!(twill.fabric.repeat, Some((4, 4)));
    for (i, row) in drawdown_from_heights(&twill).iter().enumerate() {
        for (j, &over) in row.iter().enumerate() {
            // Each end over two picks, under two, the float moving one pick per end.
            assert_eq!(over, (i + 4 - j % 4) % 4 < 2, "twill at pick {i}, end {j}");
        }
    }
    let satin = load("satin-5.toml");
    assert_eq!(satin.fabric.repeat, Some((5, 5)));
    let down = drawdown_from_heights(&satin);
    for j in 0..20 {
        let under: Vec<usize> = down
            .iter()
            .enumerate()
            .filter(|(_, row)| !row[j])
            .map(|(i, _)| i)
            .collect();
        assert_eq!(under.len(), 4, "warp-faced satin 5: under one pick in five");
        assert!(
            under.iter().all(|&i| i % 5 == (2 * j) % 5),
            "move 2: end {j} under {under:?}"
        );
    }
    assert_eq!(satin.fabric.materials[0].ior, Some(1.55));
    let basket = load("basket-2.toml");
    assert_eq!(basket.fabric.repeat, Some((4, 4)));
    for name in ["twill-2-2.toml", "satin-5.toml", "basket-2.toml"] {
        assert!(
            load(name).warnings.is_empty(),
            "{name}: {:?}",
            load(name).warnings
        );
    }
}

#[test]
fn explicit_points_are_kept_as_written() {
    let loaded = load("explicit-plain.toml");
    let f = &loaded.fabric;
    assert_eq!(
        (f.count(YarnSet::Warp), f.count(YarnSet::Weft), f.repeat),
        (2, 2, None)
    );
    assert_eq!(
        f.yarns[0].control_points[1],
        glam::DVec3::new(0.5, 0.5, 0.2)
    );
    assert!(
        f.yarns
            .iter()
            .all(|y| y.periodic && y.control_points.len() == 5)
    );
}

#[test]
fn wif_fabric_via_toml_and_directly() {
    let via_toml = load("wif-sample.toml");
    let direct = weave::load_with_warnings(&shipped("wif-sample.wif")).unwrap();
    assert_eq!(via_toml.fabric.name, "WIF sample: two-colour draft");
    assert_eq!(
        via_toml.fabric.yarns, direct.fabric.yarns,
        "same weave and geometry"
    );
    assert_eq!(
        via_toml.fabric.materials[0].tau_per_mm, 4.0,
        "[wif_optics] applies"
    );
    assert_eq!(direct.fabric.materials[0].tau_per_mm, 5.0, "default τ");
    assert_eq!(
        (
            via_toml.fabric.count(YarnSet::Warp),
            via_toml.fabric.count(YarnSet::Weft)
        ),
        (4, 6)
    );
    assert!(
        via_toml
            .warnings
            .iter()
            .any(|w| w.contains("yarns flattened to lens sections")),
        "{:?}",
        via_toml.warnings
    );
}

/// Writes `source` as a weave file and returns the error message.
fn refuse(source: &str) -> String {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("bad.toml");
    std::fs::write(&path, source).unwrap();
    let message = weave::load(&path).unwrap_err().to_string();
    let prefix = format!("{}:", path.display());
    assert!(message.starts_with(&prefix), "{message}");
    message[prefix.len()..].to_owned()
}

#[test]
fn malformed_files_are_refused_naming_line_and_field() {
    let paper = std::fs::read_to_string(shipped("paper.toml")).unwrap();
    let line_of = |needle: &str| paper[..paper.find(needle).unwrap()].matches('\n').count() + 1;

    let bad = paper.replacen("radius_mm = 0.2", "radius_mm = -0.1", 1);
    let line = line_of("radius_mm = 0.2");
    assert_eq!(
        refuse(&bad),
        format!("{line}: warp.radius_mm: must be positive, got -0.1")
    );

    let bad = paper.replacen("count = 20", "count = 0", 2);
    assert!(refuse(&bad).ends_with("warp.count: must be at least 1, got 0"));

    let bad = paper.replace(
        "pitch_mm = 1.0\nradius_mm = 0.2\nmaterial = \"green\"",
        "pitch_mm = nan\nradius_mm = 0.2\nmaterial = \"green\"",
    );
    let line = paper
        .rfind("pitch_mm")
        .map(|o| paper[..o].matches('\n').count() + 1)
        .unwrap();
    assert_eq!(
        refuse(&bad),
        format!("{line}: weft.pitch_mm: must be positive, got NaN")
    );

    let bad = paper.replace("kind = \"plain\"", "kind = \"plain\"\nwidth = 3");
    let message = refuse(&bad);
    assert!(
        message.starts_with(&format!(
            "{}:1: pattern.width: unknown field `width`",
            line_of("kind") + 1
        )),
        "{message}"
    );

    let bad = paper.replacen("ks = 0.04", "ks = \"shiny\"", 1);
    let message = refuse(&bad);
    assert!(
        message.starts_with(&format!("{}:6: materials.red.ks: ", line_of("ks = 0.04"))),
        "{message}"
    );

    let message = refuse("[pattern\nkind = 1");
    assert!(
        message.starts_with("1:"),
        "syntax errors point at the line: {message}"
    );

    let message = refuse("name = \"empty\"\n");
    assert!(message.contains("nothing to weave"), "{message}");
}

/// Every count and size a weave file can ask for has an upper bound, checked before anything
/// is allocated: each of these took gigabytes or panicked before.
#[test]
fn counts_beyond_the_limits_are_refused_before_allocating() {
    use weavelight::weave::limits;
    let twill = std::fs::read_to_string(shipped("twill-2-2.toml")).unwrap();
    let paper = std::fs::read_to_string(shipped("paper.toml")).unwrap();
    for (bad, field, value, limit) in [
        (
            twill.replacen("count = 24", "count = 2000000000", 1),
            "warp.count",
            "2000000000",
            limits::MAX_THREADS_PER_SET,
        ),
        (
            twill.replace("over = 2", "over = 1000001"),
            "pattern.over",
            "1000001",
            limits::MAX_REPEAT,
        ),
        (
            twill.replace("under = 2", "under = 99999999"),
            "pattern.under",
            "99999999",
            limits::MAX_REPEAT,
        ),
        (
            paper.replace("kind = \"plain\"", "kind = \"satin\"\nn = 123456"),
            "pattern.n",
            "123456",
            limits::MAX_REPEAT,
        ),
        (
            paper.replace("kind = \"plain\"", "kind = \"basket\"\nn = 5000"),
            "pattern.n",
            "5000",
            limits::MAX_REPEAT,
        ),
    ] {
        let message = refuse(&bad);
        assert!(
            message.contains(&format!(
                "{field}: {value} is more than weavelight reads (at most {limit})"
            )),
            "{message}"
        );
    }
}

/// A weave file of one explicit warp yarn through `points` (TOML array items, mm).
fn one_explicit_yarn(points: &str) -> String {
    format!(
        "name = \"one yarn\"\n[materials.m]\ntau_per_mm = 6.0\nalbedo = [0.5, 0.5, 0.5]\n\
         kd = [0.1, 0.1, 0.1]\nks = 0.0\nphong_exponent = 1.0\n\
         [[yarn]]\nset = \"warp\"\nradius_mm = 0.2\nmaterial = \"m\"\npoints_mm = [{points}]\n"
    )
}

#[test]
fn a_yarn_with_too_many_points_is_refused() {
    let points: Vec<String> = (0..=weavelight::weave::limits::MAX_POINTS_PER_YARN)
        .map(|k| format!("[{k}, 0, 0]"))
        .collect();
    let message = refuse(&one_explicit_yarn(&points.join(", ")));
    assert!(
        message.contains("yarn[0].points_mm: 100001 points are more than weavelight reads"),
        "{message}"
    );
}

/// A device, a pipe or a directory named as a weave file (or as the WIF a weave file points
/// to) is refused, not read until memory runs out.
#[test]
fn special_files_are_refused_not_read() {
    let dir = tempfile::tempdir().unwrap();
    let toml = dir.path().join("zero.toml");
    std::fs::write(&toml, "name = \"z\"\nwif = \"/dev/zero\"\n").unwrap();
    for (path, what) in [
        (Path::new("/dev/zero.wif").to_owned(), "cannot read"),
        (dir.path().join("a-dir.toml"), "not a regular file"),
        (toml.clone(), "/dev/zero: not a regular file"),
    ] {
        if what == "not a regular file" {
            std::fs::create_dir(&path).unwrap();
        }
        let message = weave::load(&path).unwrap_err().to_string();
        assert!(message.contains(what), "{}: {message}", path.display());
    }
    let message = weave::read_wif(Path::new("/dev/zero"))
        .unwrap_err()
        .to_string();
    assert_eq!(message, "/dev/zero: not a regular file");
}

/// A pitch, radius or coordinate so large that the geometry's arithmetic overflows (a panic in
/// the `(u,v)` grid before) is refused with the field and the limit.
#[test]
fn lengths_beyond_the_limits_are_refused() {
    let paper = std::fs::read_to_string(shipped("paper.toml")).unwrap();
    for (bad, field) in [
        (
            paper.replacen("pitch_mm = 1.0", "pitch_mm = 1e300", 1),
            "warp.pitch_mm",
        ),
        (
            paper.replacen("radius_mm = 0.2", "radius_mm = 1e300", 1),
            "warp.radius_mm",
        ),
    ] {
        let message = refuse(&bad);
        assert!(
            message.contains(&format!(
                "{field}: 1.000e300 mm is more than any thread's pitch or radius (at most 100 mm)"
            )),
            "{message}"
        );
    }
    let message = refuse(&one_explicit_yarn("[0, 0, 0], [1e200, 0, 0]"));
    assert!(
        message.contains("yarn[0].points_mm: point 1 lies more than"),
        "{message}"
    );
}

/// `[wif_optics]` per palette colour and per thread range: the warp (colour 1) and weft
/// (colour 2) of the sample draft get their own τ, and warp threads 1–2 their own index; an
/// unknown colour or a bad range is refused naming the field.
#[test]
fn wif_optics_per_colour_and_thread_range() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(shipped("wif-sample.wif"), dir.path().join("d.wif")).unwrap();
    let write = |extra: &str| {
        let path = dir.path().join("f.toml");
        let source = format!("wif = \"d.wif\"\n[wif_optics]\ntau_per_mm = 4.0\n{extra}");
        std::fs::write(&path, source).unwrap();
        path
    };
    let path = write(
        "[wif_optics.colour.2]\ntau_per_mm = 9.0\n\
         [[wif_optics.threads]]\nset = \"warp\"\nfrom = 1\nto = 2\noptics = { ior = 1.5 }\n",
    );
    let fabric = weave::load(&path).unwrap();
    let of = |set: YarnSet, k: usize| {
        let yarn = fabric.yarns.iter().filter(|y| y.set == set).nth(k).unwrap();
        &fabric.materials[yarn.material]
    };
    // Warp 1–2: the range's index over the base τ; warp 3–4: the base; weft: colour 2's τ.
    assert_eq!(
        (of(YarnSet::Warp, 0).tau_per_mm, of(YarnSet::Warp, 0).ior),
        (4.0, Some(1.5))
    );
    assert_eq!(
        (of(YarnSet::Warp, 3).tau_per_mm, of(YarnSet::Warp, 3).ior),
        (4.0, None)
    );
    assert_eq!(
        (of(YarnSet::Weft, 0).tau_per_mm, of(YarnSet::Weft, 0).ior),
        (9.0, None)
    );
    assert_eq!(fabric.materials.len(), 3);

    for (extra, field) in [
        (
            "[wif_optics.colour.7]\ntau_per_mm = 2.0\n",
            "wif_optics.colour.7",
        ),
        (
            "[wif_optics.colour.x]\ntau_per_mm = 2.0\n",
            "wif_optics.colour.x",
        ),
        (
            "[[wif_optics.threads]]\nset = \"warp\"\nfrom = 3\nto = 1\noptics = {}\n",
            "wif_optics.threads[0].from",
        ),
        (
            "[[wif_optics.threads]]\nset = \"wrap\"\nfrom = 1\nto = 1\noptics = {}\n",
            "wif_optics.threads[0].set",
        ),
        (
            "[wif_optics.colour.1]\nks = 2.0\n",
            "wif_optics.colour.1.ks",
        ),
    ] {
        let err = weave::load(&write(extra)).unwrap_err().to_string();
        assert!(err.contains(field), "{field}: {err}");
    }
}
