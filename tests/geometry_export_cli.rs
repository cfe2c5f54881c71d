//! `weavelight export` run as the real binary; the files it writes are parsed back here with
//! an independent reader and checked: counts, normals, uv, per-yarn grouping, watertight tubes.

mod common;

use std::collections::HashMap;
use std::path::Path;

fn weavelight(args: &[&str]) -> std::process::Output {
    common::run(args)
}

/// A mesh read back from a file: positions, normals, uv, yarn per vertex, triangles.
#[derive(Default)]
struct Parsed {
    positions: Vec<[f32; 3]>,
    normals: Vec<[f32; 3]>,
    uv: Vec<[f32; 2]>,
    yarn: Vec<u32>,
    /// sRGB colour per vertex (PLY), or the material named per object (OBJ's `usemtl`).
    colour: Vec<[u8; 3]>,
    triangles: Vec<[u32; 3]>,
}

impl Parsed {
    /// Edges not shared by exactly two triangles of the same yarn, after welding equal
    /// positions within each yarn.
    fn open_edges(&self) -> usize {
        let mut id: HashMap<(u32, [u32; 3]), u32> = HashMap::new();
        let welded: Vec<u32> = self
            .positions
            .iter()
            .zip(&self.yarn)
            .map(|(p, &y)| {
                let n = id.len() as u32;
                *id.entry((y, p.map(f32::to_bits))).or_insert(n)
            })
            .collect();
        let mut uses: HashMap<(u32, u32), u32> = HashMap::new();
        for t in &self.triangles {
            for k in 0..3 {
                let (a, b) = (welded[t[k] as usize], welded[t[(k + 1) % 3] as usize]);
                *uses.entry((a.min(b), a.max(b))).or_default() += 1;
            }
        }
        uses.values().filter(|&&n| n != 2).count()
    }

    fn check(&self, yarns: u32) {
        assert_eq!(self.normals.len(), self.positions.len());
        assert_eq!(self.uv.len(), self.positions.len());
        for n in &self.normals {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 1e-5);
        }
        for uv in &self.uv {
            assert!((0.0..=1.0).contains(&uv[0]) && uv[1] >= 0.0 && uv[1] < 25.0);
        }
        // Every yarn present, in order, and no triangle spanning two yarns.
        let mut seen: Vec<u32> = self.yarn.clone();
        seen.dedup();
        assert_eq!(seen, (0..yarns).collect::<Vec<_>>());
        for t in &self.triangles {
            let y = self.yarn[t[0] as usize];
            assert!(t.iter().all(|&i| self.yarn[i as usize] == y));
        }
        assert_eq!(self.open_edges(), 0, "tubes not watertight");
    }
}

fn parse_ply(bytes: &[u8]) -> Parsed {
    let header_end = bytes
        .windows(11)
        .position(|w| w == b"end_header\n")
        .expect("PLY header")
        + 11;
    let header = std::str::from_utf8(&bytes[..header_end]).unwrap();
    let mut lines = header.lines();
    assert_eq!(lines.next(), Some("ply"));
    let format = lines.next().unwrap();
    let (mut nv, mut nf) = (0, 0);
    let mut vertex_props = Vec::new();
    let mut current = "";
    for line in lines {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.as_slice() {
            ["element", "vertex", n] => (nv, current) = (n.parse().unwrap(), "vertex"),
            ["element", "face", n] => (nf, current) = (n.parse().unwrap(), "face"),
            ["property", "list", "uchar", "uint", "vertex_indices"] => assert_eq!(current, "face"),
            ["property", ty, name] if current == "vertex" => {
                vertex_props.push((ty.to_string(), name.to_string()))
            }
            _ => {}
        }
    }
    let names: Vec<&str> = vertex_props.iter().map(|(_, n)| n.as_str()).collect();
    assert_eq!(
        names,
        [
            "x", "y", "z", "nx", "ny", "nz", "s", "t", "yarn", "red", "green", "blue"
        ]
    );
    let mut m = Parsed::default();
    let body = &bytes[header_end..];
    if format == "format binary_little_endian 1.0" {
        let mut at = 0;
        let f32_at = |at: &mut usize| {
            let v = f32::from_le_bytes(body[*at..*at + 4].try_into().unwrap());
            *at += 4;
            v
        };
        for _ in 0..nv {
            let f: Vec<f32> = (0..8).map(|_| f32_at(&mut at)).collect();
            m.positions.push([f[0], f[1], f[2]]);
            m.normals.push([f[3], f[4], f[5]]);
            m.uv.push([f[6], f[7]]);
            m.yarn
                .push(u32::from_le_bytes(body[at..at + 4].try_into().unwrap()));
            at += 4;
            m.colour.push(body[at..at + 3].try_into().unwrap());
            at += 3;
        }
        for _ in 0..nf {
            assert_eq!(body[at], 3);
            at += 1;
            let idx: Vec<u32> = (0..3)
                .map(|k| u32::from_le_bytes(body[at + 4 * k..at + 4 * k + 4].try_into().unwrap()))
                .collect();
            at += 12;
            m.triangles.push([idx[0], idx[1], idx[2]]);
        }
        assert_eq!(at, body.len(), "trailing bytes");
    } else {
        assert_eq!(format, "format ascii 1.0");
        let text = std::str::from_utf8(body).unwrap();
        let mut lines = text.lines();
        for _ in 0..nv {
            let w: Vec<&str> = lines.next().unwrap().split_whitespace().collect();
            let f: Vec<f32> = w[..8].iter().map(|x| x.parse().unwrap()).collect();
            m.positions.push([f[0], f[1], f[2]]);
            m.normals.push([f[3], f[4], f[5]]);
            m.uv.push([f[6], f[7]]);
            m.yarn.push(w[8].parse().unwrap());
            m.colour
                .push(std::array::from_fn(|c| w[9 + c].parse().unwrap()));
        }
        for _ in 0..nf {
            let w: Vec<u32> = lines
                .next()
                .unwrap()
                .split_whitespace()
                .map(|x| x.parse().unwrap())
                .collect();
            assert_eq!(w[0], 3);
            m.triangles.push([w[1], w[2], w[3]]);
        }
        assert_eq!(lines.next(), None);
    }
    m
}

/// The OBJ's mesh, its objects' names, its `mtllib` and each object's `usemtl`.
fn parse_obj(text: &str) -> (Parsed, Vec<String>, Option<String>, Vec<String>) {
    let mut m = Parsed::default();
    let mut objects = Vec::new();
    let (mut mtllib, mut usemtl) = (None, Vec::new());
    let floats = |w: &[&str]| -> Vec<f32> { w.iter().map(|x| x.parse().unwrap()).collect() };
    for line in text.lines() {
        let w: Vec<&str> = line.split_whitespace().collect();
        match w.first().copied() {
            Some("o") => objects.push(w[1].to_owned()),
            Some("v") => {
                let f = floats(&w[1..]);
                m.positions.push([f[0], f[1], f[2]]);
                m.yarn.push(objects.len() as u32 - 1);
            }
            Some("vn") => {
                let f = floats(&w[1..]);
                m.normals.push([f[0], f[1], f[2]]);
            }
            Some("vt") => {
                let f = floats(&w[1..]);
                m.uv.push([f[0], f[1]]);
            }
            Some("f") => {
                let idx: Vec<u32> = w[1..]
                    .iter()
                    .map(|c| {
                        let parts: Vec<u32> = c.split('/').map(|x| x.parse().unwrap()).collect();
                        assert!(parts.len() == 3 && parts[0] == parts[1] && parts[1] == parts[2]);
                        parts[0] - 1
                    })
                    .collect();
                m.triangles.push([idx[0], idx[1], idx[2]]);
            }
            Some("mtllib") => mtllib = Some(w[1].to_owned()),
            Some("usemtl") => usemtl.push(w[1].to_owned()),
            Some("#") | None => {}
            Some(other) => panic!("unexpected OBJ statement {other}"),
        }
    }
    (m, objects, mtllib, usemtl)
}

fn json_report(out: &std::process::Output) -> serde_json::Value {
    assert!(
        out.status.success(),
        "stderr: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let stdout = String::from_utf8(out.stdout.clone()).unwrap();
    assert_eq!(
        stdout.lines().count(),
        1,
        "exactly one JSON object: {stdout}"
    );
    serde_json::from_str(&stdout).unwrap()
}

fn counts(report: &serde_json::Value) -> (usize, usize) {
    (
        report["vertices"].as_u64().unwrap() as usize,
        report["triangles"].as_u64().unwrap() as usize,
    )
}

#[test]
fn exports_binary_and_ascii_ply_that_read_back_watertight() {
    let dir = tempfile::tempdir().unwrap();
    let mut parsed_binary = None;
    for (name, extra) in [("patch.ply", None), ("patch-ascii.ply", Some("--ascii"))] {
        let path = dir.path().join(name);
        let mut args = vec![
            "export",
            "builtin:patch",
            "--out",
            path.to_str().unwrap(),
            "--json",
        ];
        args.extend(extra);
        let report = json_report(&weavelight(&args));
        assert_eq!(report["yarns"], 40);
        assert_eq!(report["interpenetrations"].as_array().unwrap().len(), 0);
        let m = parse_ply(&std::fs::read(&path).unwrap());
        assert_eq!((m.positions.len(), m.triangles.len()), counts(&report));
        assert_eq!(
            report["bytes"].as_u64().unwrap(),
            std::fs::metadata(&path).unwrap().len()
        );
        m.check(40);
        // Each yarn in one colour, its material's: the patch's two.
        let mut colours: Vec<[u8; 3]> = m.colour.clone();
        colours.sort();
        colours.dedup();
        assert_eq!(colours.len(), 2, "{colours:?}");
        for (k, c) in m.colour.iter().enumerate() {
            let first = m.yarn.iter().position(|&y| y == m.yarn[k]).unwrap();
            assert_eq!(*c, m.colour[first]);
        }
        match &parsed_binary {
            None => parsed_binary = Some(m),
            // ASCII floats are written shortest-round-trip: the two files hold the same mesh.
            Some(b) => {
                assert_eq!(b.positions, m.positions);
                assert_eq!(b.triangles, m.triangles);
            }
        }
    }
    // Nothing but the two outputs in the directory (no temporary files left behind).
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 2);
}

#[test]
fn exports_obj_with_one_object_per_yarn() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("patch.mesh");
    let report = json_report(&weavelight(&[
        "export",
        "builtin:patch",
        "--format",
        "obj",
        "--sides",
        "8",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]));
    let (m, objects, mtllib, usemtl) = parse_obj(&std::fs::read_to_string(&path).unwrap());
    assert_eq!((m.positions.len(), m.triangles.len()), counts(&report));
    assert_eq!(objects.len(), 40);
    // Its materials in the .mtl beside it, one `usemtl` per yarn naming one of them.
    assert_eq!(mtllib.as_deref(), Some("patch.mtl"));
    let mtl = std::fs::read_to_string(dir.path().join("patch.mtl")).unwrap();
    assert_eq!(usemtl.len(), 40);
    for name in &usemtl {
        assert!(
            mtl.contains(&format!("newmtl {name}\nKd ")),
            "{name}: {mtl}"
        );
    }
    assert_eq!(objects[0], "warp_0");
    assert_eq!(objects[39], "weft_19");
    m.check(40);
    // 8 sides: every ring has 9 vertices, every tube 2 × 8 cap triangles.
    assert_eq!(m.triangles.len() % 8, 0);
}

#[test]
fn human_output_and_quiet() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("a.ply");
    let out = weavelight(&["export", "builtin:patch", "--out", path.to_str().unwrap()]);
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.starts_with("wrote ") && text.contains("40 yarns"),
        "{text}"
    );
    let out = weavelight(&[
        "--quiet",
        "export",
        "builtin:patch",
        "--out",
        path.to_str().unwrap(),
    ]);
    assert!(out.status.success() && out.stdout.is_empty());
}

#[test]
fn bad_input_is_refused_clearly() {
    let dir = tempfile::tempdir().unwrap();
    let out_path = dir.path().join("x.ply");
    let out_str = out_path.to_str().unwrap();
    let cases: [(&[&str], &str); 5] = [
        (
            &["export", "weaves/none.toml", "--out", out_str],
            "weaves/none.toml: cannot read",
        ),
        (
            &["export", "builtin:patch", "--out", "x.stl"],
            "pass --format ply, obj, gltf or mitsuba",
        ),
        (
            &["export", "builtin:patch", "--out", "x.obj", "--ascii"],
            "--ascii applies to PLY only",
        ),
        (
            &["export", "builtin:patch", "--out", out_str, "--sides", "2"],
            "sides = 2",
        ),
        (
            &[
                "export",
                "builtin:patch",
                "--out",
                out_str,
                "--chord-tolerance-mm=-1",
            ],
            "chord_tolerance_mm",
        ),
    ];
    for (args, message) in cases {
        let out = weavelight(args);
        assert!(!out.status.success(), "{args:?} succeeded");
        let stderr = String::from_utf8(out.stderr).unwrap();
        assert!(stderr.contains(message), "{args:?}: {stderr}");
        assert!(!stderr.contains("panicked"));
    }
    assert!(!Path::new(&out_path).exists());
    // A directory that does not exist: an error naming the path, no panic.
    let out = weavelight(&["export", "builtin:patch", "--out", "/nonexistent-dir/x.ply"]);
    let stderr = String::from_utf8(out.stderr).unwrap();
    assert!(
        !out.status.success() && stderr.contains("/nonexistent-dir/x.ply"),
        "{stderr}"
    );
}

/// The `.glb` as a real glTF reader (the `gltf` crate, which validates the document) loads it:
/// one mesh and node per yarn with normals and uv, a material per yarn material whose base
/// colour is its albedo, and metres with +y up (the patch is about 20 mm across and thin).
#[test]
fn exports_gltf_that_a_gltf_reader_loads_with_materials_in_metres() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("patch.glb");
    let report = json_report(&weavelight(&[
        "export",
        "builtin:patch",
        "--out",
        path.to_str().unwrap(),
        "--json",
    ]));
    assert_eq!(report["format"], "glb");
    let bytes = std::fs::read(&path).unwrap();
    let glb = gltf::Gltf::from_slice(&bytes).expect("a valid glTF binary");
    let blob = glb.blob.as_deref().expect("a BIN chunk");
    assert_eq!(glb.meshes().count(), 40);
    assert_eq!(glb.nodes().count(), 40);
    assert_eq!(glb.nodes().next().unwrap().name(), Some("warp_0"));
    let materials: Vec<_> = glb.materials().collect();
    assert_eq!(materials.len(), 2);
    let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
    let (mut vertices, mut triangles) = (0, 0);
    for mesh in glb.meshes() {
        for primitive in mesh.primitives() {
            let reader = primitive.reader(|_| Some(blob));
            let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            for p in &positions {
                for c in 0..3 {
                    lo[c] = lo[c].min(p[c]);
                    hi[c] = hi[c].max(p[c]);
                }
            }
            let normals = reader.read_normals().unwrap().count();
            let uv = reader.read_tex_coords(0).unwrap().into_f32().count();
            assert!(normals == positions.len() && uv == positions.len());
            vertices += positions.len();
            triangles += reader.read_indices().unwrap().into_u32().count() / 3;
            assert!(primitive.material().index().is_some());
        }
    }
    assert_eq!((vertices, triangles), counts(&report));
    let extent: Vec<f32> = (0..3).map(|c| hi[c] - lo[c]).collect();
    // Metres: the 20 mm patch is 0.02 m across in x and in glTF's z; thin along +y (up).
    assert!(
        (0.015..0.03).contains(&extent[0]) && (0.015..0.03).contains(&extent[2]),
        "{extent:?}"
    );
    assert!(extent[1] < 0.002, "{extent:?}");
    // Base colours are the albedos: the patch's red and green yarns.
    let colours: Vec<[f32; 4]> = materials
        .iter()
        .map(|m| m.pbr_metallic_roughness().base_color_factor())
        .collect();
    assert!(
        colours.iter().any(|c| c[0] > c[1]) && colours.iter().any(|c| c[1] > c[0]),
        "{colours:?}"
    );
}
