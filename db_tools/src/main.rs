//! `tgrasp-db`: tools around the tactile experience database: build, inspect and verify the
//! file, and probe one simulated grasp.

mod database;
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
    /// Build the experience database from a config (uses every core, shows progress).
    Build(database::BuildArgs),
    /// Summarise a database file: format, build parameters, counts, contacts per entry.
    Inspect(database::InspectArgs),
    /// Fully check a database file: structure and checksum.
    Verify(database::VerifyArgs),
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
        Command::Build(args) => database::build(&args),
        Command::Inspect(args) => database::inspect(&args),
        Command::Verify(args) => database::verify(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp-db: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
