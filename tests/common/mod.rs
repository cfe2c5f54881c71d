//! What the CLI tests share: the real `weavelight` binary, run in a fresh temporary directory
//! with an F cache of its own, so that no test depends on the folder `cargo test` runs in or on
//! a cache an earlier run left behind (and none writes into the source tree).

// Each test binary compiles this module and uses a part of it.
#![allow(dead_code)]

pub mod scene;

use std::ffi::OsStr;
use std::path::Path;
use std::process::{Command, Output};

/// `f` run on a rayon pool of `threads` threads: what the tests that a fixed seed gives the
/// same result whatever the thread count compare.
pub fn on_threads<T: Send>(threads: usize, f: impl FnOnce() -> T + Send) -> T {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
        .install(f)
}

/// A `weavelight` command that runs in `home` and keeps its F cache (`--cache-dir`, through
/// `WEAVELIGHT_CACHE_DIR`) under it. The caller keeps `home` alive while the command runs.
pub fn weavelight(home: &tempfile::TempDir) -> Command {
    let mut command = Command::new(env!("CARGO_BIN_EXE_weavelight"));
    command
        .current_dir(home.path())
        .env("WEAVELIGHT_CACHE_DIR", home.path().join("cache"));
    command
}

/// Runs `weavelight ARGS` in a fresh temporary directory and returns what it printed.
pub fn run<I, S>(args: I) -> Output
where
    I: IntoIterator<Item = S>,
    S: AsRef<OsStr>,
{
    let home = tempfile::tempdir().expect("a temporary directory");
    weavelight(&home)
        .args(args)
        .output()
        .expect("the weavelight binary runs")
}

/// Writes `to`: the tensor file `from` with its metadata `key` set to `value`, checksum and all
/// made anew by the real writer (what a file that is well-formed but says `value` looks like).
pub fn rewrite_with_field(
    from: &Path,
    to: &Path,
    (name, version): (&'static str, u32),
    key: &str,
    value: &str,
) {
    use weavelight::tensor_file::{Format, Tensor, write};
    let raw = std::fs::read(from).unwrap();
    let file = safetensors::SafeTensors::deserialize(&raw).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&raw).unwrap();
    let own = ["format", "format_version", "checksum"];
    let metadata: Vec<(&str, String)> = header
        .metadata()
        .as_ref()
        .unwrap()
        .iter()
        .filter(|(k, _)| !own.contains(&k.as_str()))
        .map(|(k, v)| {
            (
                k.as_str(),
                if k == key {
                    value.to_owned()
                } else {
                    v.clone()
                },
            )
        })
        .collect();
    let tensors = file
        .tensors()
        .into_iter()
        .map(|(name, view)| {
            Tensor::new(
                name,
                view.dtype(),
                view.shape().to_vec(),
                view.data().to_vec(),
            )
        })
        .collect();
    let format = Format { name, version };
    write(to, format, &metadata, tensors).unwrap();
}
