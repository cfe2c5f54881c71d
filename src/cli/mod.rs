//! Subcommands, one module each; shared flags and start-up here.

pub mod bake_bssrdf;
pub mod check;
pub mod sun;
pub mod export;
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
