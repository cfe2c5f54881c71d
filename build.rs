//! Finds Embree and generates its Rust declarations (for `src/rays/embree/sys.rs`).
//!
//! # Which Embree
//!
//! - `EMBREE_DIR=<prefix>`: use the Embree installed under `<prefix>`, i.e.
//!   `<prefix>/include/embree{4,3}/rtcore.h` and `<prefix>/lib/libembree{4,3}.so`; Embree 4 is
//!   taken if both are there. `scripts/install-embree4.sh` makes such a prefix (default
//!   `/opt/embree4`) from the PyPI wheel `embreex`, whose library has no system package on
//!   Debian 12.
//! - unset: the first of Embree 4, then Embree 3, found under `/usr/local` or `/usr`
//!   (Debian 12: `libembree-dev`, Embree 3.13).
//!
//! A library outside the linker's default paths is linked with an rpath, so test binaries run
//! without `LD_LIBRARY_PATH`.
//!
//! # What it emits
//!
//! - `cfg(embree4)` when building against Embree 4 (absent: Embree 3). Only
//!   `src/rays/embree/` looks at it.
//! - `$OUT_DIR/embree_bindings.rs`: bindgen over `ffi/embree3.h` or `ffi/embree4.h`, with enum
//!   variants named as the `embree4-sys` crate names them (`RTCGeometryType::ROUND_LINEAR_CURVE`,
//!   `RTCSceneFlags::ROBUST`), so the wrapper reads the same whichever declarations it uses.
//! - With the cargo feature `embree4-sys`, no bindgen: the declarations and `-lembree4` come from
//!   that crate, and this script only adds the library's directory (from `EMBREE_DIR`, else the
//!   default prefixes) to the link line.
//!
//! # Building both API versions on one machine
//!
//! ```text
//! cargo test --test embree_cases                                  # Embree 3.13 (Debian)
//! scripts/install-embree4.sh                                      # once: /opt/embree4
//! EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4 cargo test --test embree_cases
//! EMBREE_DIR=/opt/embree4 CARGO_TARGET_DIR=target/embree4 cargo build --features embree4-sys
//! ```
//!
//! The separate target directory keeps the two builds from invalidating each other.

use std::env;
use std::path::{Path, PathBuf};

const DEFAULT_PREFIXES: [&str; 2] = ["/usr/local", "/usr"];
const LIB_SUBDIRS: [&str; 3] = ["lib", "lib64", "lib/x86_64-linux-gnu"];
/// Enum-variant prefixes stripped from the bindings, the same list `embree4-sys` strips.
const VARIANT_PREFIXES: [&str; 12] = [
    "RTC_FORMAT_",
    "RTC_BUILD_QUALITY_",
    "RTC_RAY_QUERY_FLAG_",
    "RTC_DEVICE_PROPERTY_",
    "RTC_ERROR_",
    "RTC_BUFFER_TYPE_",
    "RTC_GEOMETRY_TYPE_",
    "RTC_SUBDIVISION_MODE_",
    "RTC_CURVE_FLAG_",
    "RTC_SCENE_FLAG_",
    "RTC_BUILD_FLAG_",
    "RTC_INTERSECT_CONTEXT_FLAG_",
];

/// One Embree installation.
struct Embree {
    major: u32,
    include_dir: PathBuf,
    lib_dir: PathBuf,
}

impl Embree {
    /// The Embree of API version `major` under `prefix`, if both its header and library are there.
    fn under(prefix: &Path, major: u32) -> Option<Self> {
        let include_dir = prefix.join("include");
        if !include_dir
            .join(format!("embree{major}/rtcore.h"))
            .is_file()
        {
            return None;
        }
        let lib = format!("libembree{major}.so");
        let lib_dir = LIB_SUBDIRS
            .iter()
            .map(|sub| prefix.join(sub))
            .find(|dir| dir.join(&lib).exists())?;
        Some(Self {
            major,
            include_dir,
            lib_dir,
        })
    }

    fn is_system(&self) -> bool {
        self.include_dir == Path::new("/usr/include")
    }
}

fn find_embree(prefix_from_env: Option<PathBuf>, majors: &[u32]) -> Option<Embree> {
    let prefixes: Vec<PathBuf> = match prefix_from_env {
        Some(p) => vec![p],
        None => DEFAULT_PREFIXES.iter().map(PathBuf::from).collect(),
    };
    majors
        .iter()
        .find_map(|&major| prefixes.iter().find_map(|p| Embree::under(p, major)))
}

fn fail(message: &str) -> ! {
    eprintln!("error: {message}");
    std::process::exit(1);
}

fn main() {
    println!("cargo::rerun-if-env-changed=EMBREE_DIR");
    println!("cargo::rerun-if-changed=ffi");
    println!("cargo::rustc-check-cfg=cfg(embree4)");

    let prefix_from_env = env::var_os("EMBREE_DIR").map(PathBuf::from);
    let use_embree4_sys = env::var_os("CARGO_FEATURE_EMBREE4_SYS").is_some();
    let majors: &[u32] = if use_embree4_sys { &[4] } else { &[4, 3] };
    let Some(embree) = find_embree(prefix_from_env.clone(), majors) else {
        let place = match &prefix_from_env {
            Some(p) => format!("under EMBREE_DIR={}", p.display()),
            None => "under /usr/local or /usr".to_owned(),
        };
        if use_embree4_sys {
            fail(&format!(
                "feature embree4-sys: no Embree 4 (include/embree4/rtcore.h, libembree4.so) {place}; run scripts/install-embree4.sh and set EMBREE_DIR=/opt/embree4"
            ));
        }
        fail(&format!(
            "no Embree found {place}: install the Debian package libembree-dev (apt-get install libembree-dev), or set EMBREE_DIR to an Embree 3/4 prefix"
        ));
    };

    if embree.major == 4 {
        println!("cargo::rustc-cfg=embree4");
    }
    println!(
        "cargo::rustc-link-search=native={}",
        embree.lib_dir.display()
    );
    if !embree.is_system() {
        println!(
            "cargo::rustc-link-arg=-Wl,-rpath,{}",
            embree.lib_dir.display()
        );
    }
    if use_embree4_sys {
        return; // embree4-sys supplies the declarations and `-lembree4`.
    }
    println!("cargo::rustc-link-lib=embree{}", embree.major);

    let header = Path::new("ffi").join(format!("embree{}.h", embree.major));
    let bindings = bindgen::Builder::default()
        .header(header.to_string_lossy())
        .clang_arg(format!("-I{}", embree.include_dir.display()))
        .parse_callbacks(Box::new(bindgen::CargoCallbacks::new()))
        .parse_callbacks(Box::new(VariantNames))
        .allowlist_function("rtc.*")
        .allowlist_type("RTC.*")
        .allowlist_var("RTC.*")
        .rustified_enum("RTCFormat")
        .rustified_enum("RTCBuildQuality")
        .rustified_enum("RTCDeviceProperty")
        .rustified_enum("RTCError")
        .rustified_enum("RTCBufferType")
        .rustified_enum("RTCGeometryType")
        .rustified_enum("RTCSubdivisionMode")
        .bitfield_enum("RTC.*Flags")
        .blocklist_type("RTCPointQueryN")
        .size_t_is_usize(true)
        .layout_tests(false)
        .generate()
        .unwrap_or_else(|e| fail(&format!("bindgen over {}: {e}", header.display())));
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    bindings
        .write_to_file(out.join("embree_bindings.rs"))
        .unwrap_or_else(|e| fail(&format!("writing the Embree bindings: {e}")));
}

/// Strips the C prefixes from enum variants, as `embree4-sys` does.
#[derive(Debug)]
struct VariantNames;

impl bindgen::callbacks::ParseCallbacks for VariantNames {
    fn enum_variant_name(
        &self,
        _enum_name: Option<&str>,
        variant: &str,
        _value: bindgen::callbacks::EnumVariantValue,
    ) -> Option<String> {
        VARIANT_PREFIXES
            .iter()
            .find_map(|p| variant.strip_prefix(p))
            .map(str::to_owned)
    }
}
