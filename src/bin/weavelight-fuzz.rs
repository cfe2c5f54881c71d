//! `weavelight-fuzz TARGET`: the AFL++ driver of the fuzz targets in `weavelight::fuzzing`
//! (`weave-toml`, `wif`, `bake`, `bssrdf`, `geometry`), in afl's persistent loop: one process
//! runs many inputs, so the parsers are fuzzed at thousands of executions a second. Built with
//! `cargo afl build --features fuzz --bin weavelight-fuzz` and run by `scripts/fuzz.sh`.
//!
//! `weavelight-fuzz TARGET FILE…` runs the target once on each file instead, without AFL:
//! a found input is replayed (and timed) that way; without files and outside `afl-fuzz` the
//! loop reads one input from standard input.
//!
//! A weave file may name a WIF: each fuzzer has a scratch directory that holds one,
//! `$WEAVELIGHT_FUZZ_SCRATCH` (default: `/dev/shm`, else the temporary directory), in a folder
//! named after the target and the fork server's process id, so concurrent fuzzers never share
//! a folder and a campaign reuses one.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;
use weavelight::fuzzing::{self, Target};

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let names: Vec<&str> = Target::ALL.iter().map(|t| t.name()).collect();
    let Some(target) = args.first().and_then(|a| Target::from_name(a)) else {
        eprintln!(
            "usage: weavelight-fuzz TARGET [FILE…]   (TARGET: {})",
            names.join(", ")
        );
        return ExitCode::from(2);
    };
    if args.len() > 1 {
        return replay(target, &args[1..]);
    }
    // Made lazily inside the loop: the fork server starts at `fuzz!`, and what a process did
    // before it forks is shared by every child (threads started before it would be lost).
    let mut scratch: Option<PathBuf> = None;
    afl::fuzz!(|data: &[u8]| {
        let dir = scratch.get_or_insert_with(|| {
            run_rayon_inline();
            // The fork server is the parent of every child of one campaign: one folder each.
            let dir = scratch_root().join(format!(
                "{}-{}",
                target.name(),
                std::os::unix::process::parent_id()
            ));
            fuzzing::prepare_scratch(&dir).expect("scratch directory");
            dir
        });
        target.run(data, dir);
    });
    ExitCode::SUCCESS
}

/// Runs `target` once on each file, printing its time.
fn replay(target: Target, files: &[String]) -> ExitCode {
    run_rayon_inline();
    let dir = scratch_root().join(format!("{}-replay-{}", target.name(), std::process::id()));
    if let Err(e) = fuzzing::prepare_scratch(&dir) {
        eprintln!("{}: {e}", dir.display());
        return ExitCode::FAILURE;
    }
    let mut status = ExitCode::SUCCESS;
    for file in files {
        match std::fs::read(file) {
            Ok(data) => {
                let t = Instant::now();
                target.run(&data, &dir);
                println!("{file}: {:.3} s", t.elapsed().as_secs_f64());
            }
            Err(e) => {
                eprintln!("{file}: {e}");
                status = ExitCode::FAILURE;
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
    status
}

/// Makes the calling thread rayon's only worker, so the targets' parallel loops run inline:
/// one fuzzer is one core, and with a pool thread of its own every `par_iter` of a small input
/// cost a hand-over and a wake-up (a tenth of the geometry target's time). Once per process;
/// in the fuzzer's loop that is each forked child, after the fork (a thread started before it
/// would not be in the child).
fn run_rayon_inline() {
    // An error means a pool exists already (never in this binary): it is used as it is.
    let _ = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .use_current_thread()
        .build_global();
}

fn scratch_root() -> PathBuf {
    if let Some(dir) = std::env::var_os("WEAVELIGHT_FUZZ_SCRATCH") {
        return PathBuf::from(dir).join("weavelight-fuzz");
    }
    let shm = PathBuf::from("/dev/shm");
    if shm.is_dir() {
        shm.join("weavelight-fuzz")
    } else {
        std::env::temp_dir().join("weavelight-fuzz")
    }
}
