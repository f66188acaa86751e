//! `bench`: tactile-grasp's benchmarks. Each part measures side by side in one run (ratios,
//! since machines are shared and noisy) and writes `<part>.json` and `<part>.md` under the
//! output folder.
//!
//!     cargo run --release -p bench -- db-open [--db data/experience.rkyv] [--out bench/results]
//!     cargo run --release -p bench -- query   [--db data/experience.rkyv] [--out bench/results]

mod db_open;
mod query_latency;
mod report;

use clap::{Parser, Subcommand};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "bench",
    about = "tactile-grasp benchmarks (JSON and Markdown under bench/results/)"
)]
struct Cli {
    #[command(subcommand)]
    part: Part,
}

#[derive(Subcommand, Debug)]
enum Part {
    /// Opening the database: memory map + header check + archive validation versus reading
    /// and deserialising the same content with postcard, at 1x and 4x size.
    DbOpen {
        /// The full database (build it with `tgrasp-db build`).
        #[arg(long, default_value = "data/experience.rkyv")]
        db: PathBuf,
        /// Where results go.
        #[arg(long, default_value = "bench/results")]
        out: PathBuf,
    },
    /// Query latency on one core, reference versus fast path, at 0.25x, 0.5x, 1x and 4x the
    /// database.
    Query {
        #[arg(long, default_value = "data/experience.rkyv")]
        db: PathBuf,
        #[arg(long, default_value = "bench/results")]
        out: PathBuf,
        /// Queries per size (simulated grasps with random pose errors).
        #[arg(long, default_value_t = 200)]
        queries: usize,
    },
    /// Fast-path query time per query with its pruning counts (a diagnostic).
    #[command(hide = true)]
    QueryProfile {
        #[arg(long, default_value = "data/experience.rkyv")]
        db: PathBuf,
        #[arg(long, default_value_t = 200)]
        queries: usize,
    },
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().part {
        Part::DbOpen { db, out } => db_open::run(&db, &out),
        Part::Query { db, out, queries } => query_latency::run(&db, &out, queries),
        Part::QueryProfile { db, queries } => query_latency::profile(&db, queries),
    }
}
