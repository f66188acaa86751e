//! `tgrasp-db`: tools around the tactile experience database. For now: `probe`, which runs
//! one simulated grasp and reports what the hand felt and whether the grasp holds.

mod probe;
mod svg;

use clap::{Parser, Subcommand};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "tgrasp-db",
    version,
    about = "Build, inspect and probe the tactile experience database"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one simulated grasp (approach, guarded closure, tactile reading, grasp analysis)
    /// and print what came out.
    Probe(probe::ProbeArgs),
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Probe(args) => probe::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp-db: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
