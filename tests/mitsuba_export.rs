//! `weavelight export WEAVE --format mitsuba --out DIR`: the scene directory parses as XML with
//! the structure Mitsuba 3 expects, its values are the weave's, the sun's and the camera's, and
//! every PLY it references exists, parses, matches the tube mesh and is watertight.

mod common;

use glam::DVec3;
use std::collections::HashMap;
use std::path::Path;
use weavelight::geometry::{FabricGeometry, GeometryOptions};
use weavelight::light::sun::{CivilDate, DEFAULT_YEAR, LocalTime, MOSCOW, Sun, SunParams};
use weavelight::render::camera::{Camera, View};

fn weave(name: &str) -> String {
    format!("{}/weaves/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn export(weave: &str, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args: Vec<&std::ffi::OsStr> =
        ["--quiet", "export", weave, "--format", "mitsuba", "--out"]
            .map(std::ffi::OsStr::new)
            .to_vec();
    args.push(out.as_os_str());
    args.extend(extra.iter().map(std::ffi::OsStr::new));
    common::run(args)
}

fn floats(s: &str) -> Vec<f64> {
    s.split(',').map(|v| v.trim().parse().unwrap()).collect()
}

fn vec3(s: &str) -> DVec3 {
    let v = floats(s);
    assert_eq!(v.len(), 3, "{s}");
    DVec3::new(v[0], v[1], v[2])
}

/// The child `<tag name="name">` of `node`.
fn named<'a, 'i>(node: roxmltree::Node<'a, 'i>, tag: &str, name: &str) -> roxmltree::Node<'a, 'i> {
    node.children()
        .find(|c| c.has_tag_name(tag) && c.attribute("name") == Some(name))
        .unwrap_or_else(|| panic!("<{tag} name=\"{name}\"> in <{}>", node.tag_name().name()))
}

/// Vertex positions and faces of a binary PLY as `write_ply` writes it.
fn read_ply(path: &Path) -> (Vec<[f32; 3]>, Vec<[u32; 3]>) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let end = b"end_header\n";
    let at = bytes
        .windows(end.len())
        .position(|w| w == end)
        .expect("PLY header")
        + end.len();
    let header = std::str::from_utf8(&bytes[..at]).unwrap();
    assert!(
        header.starts_with("ply\nformat binary_little_endian 1.0\n"),
        "{header}"
    );
    let count = |element: &str| -> usize {
        header
            .lines()
            .find_map(|l| l.strip_prefix(&format!("element {element} ")))
            .unwrap()
            .parse()
            .unwrap()
    };
    let (vertices, faces) = (count("vertex"), count("face"));
    let vertex_properties = header
        .lines()
        .filter(|l| l.starts_with("property ") && !l.contains("list"))
        .count();
    assert_eq!(vertex_properties, 9, "x y z nx ny nz s t yarn");
    let stride = 4 * vertex_properties;
    let positions: Vec<[f32; 3]> = (0..vertices)
        .map(|v| {
            let f = |k: usize| {
                let o = at + v * stride + 4 * k;
                f32::from_le_bytes(bytes[o..o + 4].try_into().unwrap())
            };
            [f(0), f(1), f(2)]
        })
        .collect();
    let mut body = &bytes[at + vertices * stride..];
    let mut out = Vec::with_capacity(faces);
    for _ in 0..faces {
        assert_eq!(body[0], 3, "triangles");
        let index = |k: usize| u32::from_le_bytes(body[1 + 4 * k..5 + 4 * k].try_into().unwrap());
        let face = [index(0), index(1), index(2)];
        assert!(face.iter().all(|&i| (i as usize) < vertices));
        out.push(face);
        body = &body[13..];
    }
    assert!(body.is_empty(), "{}: trailing bytes", path.display());
    (positions, out)
}

/// Once vertices at equal positions are welded (the uv seam duplicates them), every undirected
/// edge of a closed surface is shared by exactly two triangles, once in each direction, and the
/// enclosed volume is positive (faces outward).
fn assert_watertight(positions: &[[f32; 3]], faces: &[[u32; 3]], what: &str) {
    let mut id_of: HashMap<[u32; 3], u32> = HashMap::new();
    let welded: Vec<u32> = positions
        .iter()
        .map(|p| {
            let next = id_of.len() as u32;
            *id_of.entry(p.map(f32::to_bits)).or_insert(next)
        })
        .collect();
    let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
    let mut volume = 0.0;
    for f in faces {
        let [a, b, c] = f.map(|i| DVec3::from(positions[i as usize].map(f64::from)));
        volume += a.dot(b.cross(c)) / 6.0;
        for k in 0..3 {
            let (a, b) = (welded[f[k] as usize], welded[f[(k + 1) % 3] as usize]);
            *edges.entry((a.min(b), a.max(b))).or_default() += if a < b { 1 } else { -1 };
        }
    }
    assert!(
        edges.values().all(|&n| n == 0),
        "{what}: an edge is not shared by two opposite triangles"
    );
    assert!(volume > 0.0, "{what}: inside out (volume {volume})");
}

#[test]
fn paper_scene_exports_media_sun_camera_and_watertight_meshes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("paper-mitsuba");
    let run = export(
        &weave("paper.toml"),
        &out,
        &[
            "--time", "12:00", "--view", "oblique", "--width", "64", "--height", "48", "--spp",
            "8", "--json",
        ],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let report: serde_json::Value = serde_json::from_slice(&run.stdout).expect("one JSON object");
    assert_eq!(report["format"], "mitsuba");

    let fabric = weavelight::weave::load(Path::new(&weave("paper.toml"))).unwrap();
    let geometry = FabricGeometry::build(&fabric, &GeometryOptions::default()).unwrap();
    let text = std::fs::read_to_string(out.join("scene.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).expect("scene.xml is well-formed XML");
    let scene = doc.root_element();
    assert_eq!(scene.tag_name().name(), "scene");
    assert_eq!(scene.attribute("version"), Some("3.0.0"));
    let children = |tag: &'static str| scene.children().filter(move |c| c.has_tag_name(tag));
    assert_eq!(
        children("integrator").next().unwrap().attribute("type"),
        Some("volpath")
    );

    // Media: one per material, τ and albedo as in the weave file, isotropic.
    let media: HashMap<&str, roxmltree::Node> = children("medium")
        .map(|m| (m.attribute("id").unwrap(), m))
        .collect();
    assert_eq!(media.len(), fabric.materials.len());
    for (k, m) in fabric.materials.iter().enumerate() {
        let medium = media[format!("medium_{k}").as_str()];
        assert_eq!(medium.attribute("type"), Some("homogeneous"));
        let sigma_t: f64 = named(medium, "float", "sigma_t")
            .attribute("value")
            .unwrap()
            .parse()
            .unwrap();
        assert_eq!(sigma_t, m.tau_per_mm);
        assert_eq!(
            floats(named(medium, "rgb", "albedo").attribute("value").unwrap()),
            m.albedo
        );
        let phase = medium.children().find(|c| c.has_tag_name("phase")).unwrap();
        assert_eq!(phase.attribute("type"), Some("isotropic"));
    }

    // Shapes: one per yarn, index-matched, the yarn's medium inside, the mesh on disk.
    let shapes: Vec<_> = children("shape").collect();
    assert_eq!(shapes.len(), fabric.yarns.len());
    for (k, shape) in shapes.iter().enumerate() {
        assert_eq!(shape.attribute("type"), Some("ply"));
        let bsdf = shape.children().find(|c| c.has_tag_name("bsdf")).unwrap();
        assert_eq!(bsdf.attribute("type"), Some("null"));
        let interior = named(*shape, "ref", "interior");
        assert_eq!(
            interior.attribute("id").unwrap(),
            format!("medium_{}", fabric.yarns[k].material)
        );
        let file = named(*shape, "string", "filename")
            .attribute("value")
            .unwrap();
        let (positions, faces) = read_ply(&out.join(file));
        let mesh = geometry.mesh(k);
        assert_eq!(positions.len(), mesh.positions.len(), "{file}");
        assert_eq!(faces.len(), mesh.triangles.len(), "{file}");
        assert_watertight(&positions, &faces, file);
    }

    // The sun travels along −Sun::direction() for 21 June, 12:00, Moscow.
    let sun = Sun::compute(&SunParams {
        date: CivilDate {
            year: DEFAULT_YEAR,
            month: 6,
            day: 21,
        },
        time: LocalTime {
            hour: 12,
            minute: 0,
            second: 0.0,
        },
        utc_offset_h: 3.0,
        latitude_deg: MOSCOW.0,
        longitude_deg: MOSCOW.1,
        ..SunParams::default()
    })
    .unwrap();
    let emitter = children("emitter").next().unwrap();
    assert_eq!(emitter.attribute("type"), Some("directional"));
    let direction = vec3(
        named(emitter, "vector", "direction")
            .attribute("value")
            .unwrap(),
    );
    assert!(
        (direction + sun.direction()).length() < 1e-12,
        "{direction}"
    );
    assert_eq!(
        floats(
            named(emitter, "rgb", "irradiance")
                .attribute("value")
                .unwrap()
        ),
        sun.rgb
    );

    // The sensor is render's oblique camera.
    let (lo, hi) = geometry.bounds();
    let camera =
        Camera::framing(View::Oblique, (lo.as_dvec3(), hi.as_dvec3()), false, 64, 48).unwrap();
    let sensor = children("sensor").next().unwrap();
    assert_eq!(sensor.attribute("type"), Some("perspective"));
    let fov: f64 = named(sensor, "float", "fov")
        .attribute("value")
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(fov, weavelight::render::camera::DEFAULT_FOV_DEG);
    let lookat = named(sensor, "transform", "to_world")
        .children()
        .find(|c| c.has_tag_name("lookat"))
        .unwrap();
    let origin = vec3(lookat.attribute("origin").unwrap());
    let target = vec3(lookat.attribute("target").unwrap());
    let up = vec3(lookat.attribute("up").unwrap());
    // Every shape and the camera are moved so that the fabric's centre is the origin.
    let shift = -0.5 * (lo.as_dvec3() + hi.as_dvec3());
    assert!((origin - (camera.eye() + shift)).length() < 1e-9);
    for shape in &shapes {
        let translate = named(*shape, "transform", "to_world")
            .children()
            .find(|c| c.has_tag_name("translate"))
            .expect("each shape is translated");
        assert!((vec3(translate.attribute("value").unwrap()) - shift).length() < 1e-12);
    }
    assert!(((target - origin).normalize() - camera.forward()).length() < 1e-12);
    assert!((up - camera.up()).length() < 1e-12);
    let film = sensor.children().find(|c| c.has_tag_name("film")).unwrap();
    assert_eq!(
        named(film, "integer", "width").attribute("value"),
        Some("64")
    );
    assert_eq!(
        named(film, "integer", "height").attribute("value"),
        Some("48")
    );

    // Written again over itself: replaced whole, nothing left beside it.
    let again = export(
        &weave("paper.toml"),
        &out,
        &["--width", "32", "--height", "32"],
    );
    assert!(
        again.status.success(),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["paper-mitsuba"], "no temporary directories left");
}

#[test]
fn refractive_forward_scattering_silk_and_a_night_sun() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("satin");
    let run = export(
        &weave("satin-5.toml"),
        &out,
        &[
            "--view",
            "top",
            "--orthographic",
            "--width",
            "40",
            "--height",
            "20",
        ],
    );
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let fabric = weavelight::weave::load(Path::new(&weave("satin-5.toml"))).unwrap();
    let text = std::fs::read_to_string(out.join("scene.xml")).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let scene = doc.root_element();
    let silk = fabric
        .materials
        .iter()
        .position(|m| m.ior.is_some() && m.hg_g != 0.0)
        .expect("satin-5 has a refractive HG material");
    let medium = scene
        .children()
        .find(|c| c.attribute("id") == Some(format!("medium_{silk}").as_str()))
        .unwrap();
    let phase = medium.children().find(|c| c.has_tag_name("phase")).unwrap();
    assert_eq!(phase.attribute("type"), Some("hg"));
    let g: f64 = named(phase, "float", "g")
        .attribute("value")
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(g, fabric.materials[silk].hg_g);
    let yarn = fabric
        .yarns
        .iter()
        .position(|y| y.material == silk)
        .unwrap();
    let shape = scene
        .children()
        .filter(|c| c.has_tag_name("shape"))
        .nth(yarn)
        .unwrap();
    let bsdf = shape.children().find(|c| c.has_tag_name("bsdf")).unwrap();
    assert_eq!(bsdf.attribute("type"), Some("dielectric"));
    let ior: f64 = named(bsdf, "float", "int_ior")
        .attribute("value")
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(Some(ior), fabric.materials[silk].ior);
    let sensor = scene.children().find(|c| c.has_tag_name("sensor")).unwrap();
    assert_eq!(sensor.attribute("type"), Some("orthographic"));
    assert!(
        named(sensor, "transform", "to_world")
            .children()
            .any(|c| c.has_tag_name("scale"))
    );

    let night = export(
        &weave("paper.toml"),
        &dir.path().join("night"),
        &["--time", "01:00"],
    );
    assert!(!night.status.success());
    let stderr = String::from_utf8_lossy(&night.stderr);
    assert!(stderr.contains("below the horizon"), "{stderr}");
    assert!(!dir.path().join("night").exists());

    let file = dir.path().join("a-file");
    std::fs::write(&file, "keep me").unwrap();
    let onto_file = export(&weave("paper.toml"), &file, &[]);
    assert!(!onto_file.status.success());
    let stderr = String::from_utf8_lossy(&onto_file.stderr);
    assert!(stderr.contains("is not a directory"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "keep me");
}

/// An export into a folder that holds other files writes beside them: it used to replace the
/// folder whole (a user's notes went with it), and `--out .` failed.
#[test]
fn export_into_a_used_folder_keeps_what_was_there() {
    let dir = tempfile::tempdir().unwrap();
    let notes = dir.path().join("notes.txt");
    std::fs::write(&notes, "keep me").unwrap();
    for _ in 0..2 {
        let run = export(&weave("paper.toml"), dir.path(), &[]);
        assert!(
            run.status.success(),
            "{}",
            String::from_utf8_lossy(&run.stderr)
        );
    }
    assert_eq!(std::fs::read_to_string(&notes).unwrap(), "keep me");
    assert!(dir.path().join("scene.xml").is_file());
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert!(
        names
            .iter()
            .all(|n| !n.contains(".tmp-") && !n.contains(".old-")),
        "{names:?}"
    );
    // `--out .`, run from inside the folder.
    let home = tempfile::tempdir().unwrap();
    let run = common::weavelight(&home)
        .args([
            "--quiet",
            "export",
            &weave("paper.toml"),
            "--format",
            "mitsuba",
            "--out",
            ".",
        ])
        .output()
        .unwrap();
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(home.path().join("scene.xml").is_file());
}
