//! The `weavelight` command line.

#![deny(unsafe_code)]

mod cli;

use clap::parser::ValueSource;
use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use std::process::ExitCode;

/// Renders woven cloth from the physics of its yarns.
#[derive(Parser)]
#[command(name = "weavelight", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(flatten)]
    global: cli::GlobalArgs,
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Cross-check the ray backends against each other and the exact reference.
    Check(cli::check::CheckArgs),
    /// Where the sun stands, how strong and what colour, for a date, time and place.
    Sun(cli::sun::SunArgs),
    /// Write a fabric's yarn tubes as a PLY or OBJ mesh.
    Export(cli::export::ExportArgs),
    /// Weave files: inspect them (`weave info`).
    Weave(cli::weave::WeaveArgs),
    /// Walk photons through a slab or a yarn cylinder and report where the light goes.
    Walk(cli::walk::WalkArgs),
    /// Bake a fabric's shadow masks, L2 and L3 for its sun positions.
    Bake(cli::bake::BakeArgs),
    /// Bake the yarn's BSSRDF grid function F to a safetensors file.
    BakeBssrdf(cli::bake_bssrdf::BakeBssrdfArgs),
    /// Render the fabric in sunlight: linear EXR with L1, L2, L3 layers and a PNG preview.
    Render(cli::render_common::RenderArgs),
    /// Error against time of every approximation of the baked method, against the reference.
    Chart(cli::chart::ChartArgs),
    /// An image's error against a truth image: per-pixel relative RMSE and mean error per
    /// channel, over the fabric, the truth's noise removed.
    Compare(cli::compare::CompareArgs),
}

fn main() -> ExitCode {
    // Past `ulimit -f`, the kernel kills the writer with SIGXFSZ unless it is caught; caught,
    // the write fails with EFBIG and the run ends with a message (and no half-written file).
    let _ = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
    );
    let matches = Cli::command().get_matches();
    let mut cli = Cli::from_arg_matches(&matches).unwrap_or_else(|e| e.exit());
    if let (Command::Render(args), Some(("render", render))) =
        (&mut cli.command, matches.subcommand())
    {
        args.given = cli::render_common::BAKE_TIME_FLAGS
            .iter()
            .filter(|id| render.value_source(id) == Some(ValueSource::CommandLine))
            .map(|&id| id.to_owned())
            .collect();
    }
    let result = cli::init(&cli.global).and_then(|()| match cli.command {
        Command::Check(args) => cli::check::run(args, &cli.global),
        Command::Sun(args) => cli::sun::run(args, &cli.global),
        Command::Export(args) => cli::export::run(args, &cli.global),
        Command::Weave(args) => cli::weave::run(args, &cli.global),
        Command::Walk(args) => cli::walk::run(args, &cli.global),
        Command::Bake(args) => cli::bake::run(args, &cli.global),
        Command::BakeBssrdf(args) => cli::bake_bssrdf::run(args, &cli.global),
        Command::Render(args) => cli::render::run(args, &cli.global),
        Command::Chart(args) => cli::chart::run(args, &cli.global),
        Command::Compare(args) => cli::compare::run(args, &cli.global),
    });
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {err:#}{}", hint(&err));
            ExitCode::FAILURE
        }
    }
}

/// What a full disk or a file size limit means for the run, where the error is one of them.
fn hint(err: &anyhow::Error) -> &'static str {
    use std::io::ErrorKind;
    let kind = err
        .chain()
        .filter_map(|e| e.downcast_ref::<std::io::Error>())
        .map(std::io::Error::kind)
        .find(|k| matches!(k, ErrorKind::FileTooLarge | ErrorKind::StorageFull));
    match kind {
        Some(ErrorKind::FileTooLarge) => {
            " (the file size limit, `ulimit -f`, was reached; nothing was left half-written)"
        }
        Some(_) => " (the disk is full; nothing was left half-written)",
        None => "",
    }
}
