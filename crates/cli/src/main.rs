//! `shapegrasp`: grasp unknown objects with a multi-fingered hand from one depth image.
//!
//! A thin command-line layer: each subcommand parses its flags, calls the library crates and
//! writes conventional files. Errors print one line on stderr naming the file and the problem,
//! and the exit code is non-zero.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod util;

/// Grasp unknown objects with a multi-fingered hand from one depth image.
///
/// The subcommands follow the pipeline: mesh tools and shape metrics (geometry), rendering and
/// depth-to-cloud (sensor), grasp planning, dataset generation, training, completion, grasp
/// prediction, evaluation. Set RUST_LOG (e.g. RUST_LOG=debug) or -v for more log output.
#[derive(Parser, Debug)]
#[command(name = "shapegrasp", version, about, long_about)]
struct Cli {
    /// More log output (-v: debug, -vv: trace). Logs go to stderr.
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    verbose: u8,

    /// Less log output: only warnings and errors.
    #[arg(short, long, global = true)]
    quiet: bool,

    /// Worker threads (default: all cores).
    #[arg(long, global = true)]
    threads: Option<usize>,

    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Mesh tools: info, surface sampling, occupancy labels, query sets, iso-surfaces.
    #[command(subcommand)]
    Mesh(cmd::mesh::MeshCmd),
    /// Evaluation: shape metrics of completed meshes.
    #[command(subcommand)]
    Eval(cmd::eval::EvalCmd),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    util::init_logging(cli.verbose, cli.quiet);
    if let Some(n) = cli.threads {
        // Only fails if a pool already exists, which cannot happen this early.
        let _ = rayon::ThreadPoolBuilder::new().num_threads(n).build_global();
    }
    let result = match cli.command {
        Command::Mesh(c) => cmd::mesh::run(c),
        Command::Eval(c) => cmd::eval::run(c),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
