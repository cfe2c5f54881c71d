//! Subcommands, one module each; shared flags and start-up here.

pub mod bake;
pub mod bake_bssrdf;
pub mod check;
pub mod export;
pub mod sun;
pub mod render;
pub mod weave;
pub mod walk;

use anyhow::Context;
use clap::Args;

/// Flags every subcommand takes.
#[derive(Args, Debug, Clone)]
pub struct GlobalArgs {
    /// Worker threads (default: all cores).
    #[arg(long, global = true, value_name = "N")]
    pub threads: Option<usize>,
    /// No progress bars or informational messages.
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// Sets up the global thread pool.
pub fn init(global: &GlobalArgs) -> anyhow::Result<()> {
    if let Some(n) = global.threads {
        anyhow::ensure!(n > 0, "--threads must be at least 1");
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()
            .context("setting up the thread pool")?;
    }
    Ok(())
}

/// The name that stands for the built-in 20 × 20 plain-weave patch wherever a weave file is
/// expected.
pub const BUILTIN_PATCH: &str = "builtin:patch";

/// Loads a weave file (TOML or WIF, by extension), or the built-in patch for
/// [`BUILTIN_PATCH`]; weave-level warnings go to stderr unless `quiet`.
pub fn load_fabric(path: &str, quiet: bool) -> anyhow::Result<weavelight::weave::Fabric> {
    use weavelight::geometry::patch::{PatchSpec, plain_weave_fabric};
    if path == BUILTIN_PATCH {
        return Ok(plain_weave_fabric(&PatchSpec::default()));
    }
    let loaded = weavelight::weave::load_with_warnings(std::path::Path::new(path))?;
    if !quiet {
        for w in &loaded.warnings {
            eprintln!("warning: {path}: {w}");
        }
    }
    Ok(loaded.fabric)
}
