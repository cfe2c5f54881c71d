//! `weavelight check`: the ray backends cross-checked on a scene.

use super::GlobalArgs;
use clap::Args;

#[derive(Args, Debug)]
pub struct CheckArgs {
    /// Weave file (default: the built-in 20 × 20 plain-weave patch).
    pub weave: Option<std::path::PathBuf>,
    /// Random rays to trace.
    #[arg(long, default_value_t = 100_000)]
    pub rays: usize,
    /// Seed of the random rays.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}

pub fn run(_args: CheckArgs, _global: &GlobalArgs) -> anyhow::Result<()> {
    anyhow::bail!("weavelight check is being built (issue 2)")
}
