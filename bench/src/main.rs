//! `bench`: tactile-grasp's benchmarks. Each part measures its alternatives side by side in
//! one run (ratios, since machines are shared and noisy) and writes `<part>.json` (machine,
//! commit, date, parameters, percentiles from an HDR histogram), `<part>.md` and, where it
//! has one, `<part>.svg` under the output folder. `all` runs every part (about 30 minutes on
//! a 2-core machine, 20 of them the query's); bench/README.md shows the latest tables.
//!
//!     cargo run --release -p bench -- all [--out bench/results]
//!     cargo run --release -p bench -- hop | sweep | classify | e2e | pipeline | db-open | query | physics | plan
//!     cargo run --release -p bench -- check      # which committed results are stale

mod classify;
mod db_open;
mod e2e;
mod hop;
mod physics;
mod pipeline;
mod plan;
mod plot;
mod query_latency;
mod report;
mod soak;
mod staleness;

use clap::{Parser, Subcommand};
use std::path::{Path, PathBuf};

#[derive(Parser, Debug)]
#[command(
    name = "bench",
    about = "tactile-grasp benchmarks (JSON, Markdown and SVG under bench/results/)"
)]
struct Cli {
    #[command(subcommand)]
    part: Part,
}

#[derive(clap::Args, Debug, Clone)]
struct Common {
    /// Where results go.
    #[arg(long, default_value = "bench/results")]
    out: PathBuf,
    /// The full experience database (`tgrasp-db build`, or the README's main command).
    #[arg(long, default_value = "data/experience.rkyv")]
    db: PathBuf,
    /// The stability classifier's model.
    #[arg(long, default_value = "models/stability-v2.model")]
    model: PathBuf,
}

#[derive(Subcommand, Debug)]
enum Part {
    /// Every part below, in one run.
    All {
        #[command(flatten)]
        common: Common,
    },
    /// One IPC hop of a TactileFrame between two processes, ping-pong: iceoryx2 under each
    /// idle strategy (back to back and at the pipeline's rate), a Unix socket with postcard,
    /// a crossbeam channel between threads.
    Hop {
        #[command(flatten)]
        common: Common,
        /// Round trips back to back, per transport.
        #[arg(long, default_value_t = 20_000)]
        round_trips: usize,
        /// Round trips at the pipeline's rate (one per millisecond), per transport.
        #[arg(long, default_value_t = 2_000)]
        paced_round_trips: usize,
    },
    /// Payload sweep 64 B .. 1 MB: iceoryx2 versus a Unix socket.
    Sweep {
        #[command(flatten)]
        common: Common,
        /// Round trips per payload size and transport.
        #[arg(long, default_value_t = 2_000)]
        round_trips: usize,
    },
    /// End to end through the real stability and experience_query processes on the full
    /// database, under each idle strategy, with the share of each stage.
    E2e {
        #[command(flatten)]
        common: Common,
        /// Frames per idle strategy.
        #[arg(long, default_value_t = 1_000)]
        frames: usize,
        /// Also under block across two hosts on loopback: this side and the two processes
        /// each behind a `tgrasp-bridge` (iceoryx2's zenoh tunnel).
        #[arg(long)]
        bridge: bool,
    },
    /// Stability classification per frame on one core: the learned classifier beside the
    /// analytic estimate.
    Classify {
        #[command(flatten)]
        common: Common,
        /// Rounds over the frames for the classifier.
        #[arg(long, default_value_t = 400)]
        rounds: usize,
    },
    /// The launched pipeline under each idle strategy: idle CPU per process, and trials per
    /// second of the experiment.
    Pipeline {
        #[command(flatten)]
        common: Common,
        /// The pipeline config the runs start from.
        #[arg(long, default_value = "configs/pipeline.toml")]
        pipeline: PathBuf,
        /// The experiment config the throughput runs start from.
        #[arg(long, default_value = "configs/experiment.toml")]
        experiment: PathBuf,
        /// Pose errors per object in the throughput runs.
        #[arg(long, default_value_t = 4)]
        trials_per_object: usize,
    },
    /// Opening the database: memory map + header check + archive validation versus reading
    /// and deserialising the same content with postcard, at 1x and 4x size.
    DbOpen {
        #[command(flatten)]
        common: Common,
    },
    /// Query latency on one core, reference versus fast path, at 0.25x, 0.5x, 1x and 4x the
    /// database.
    Query {
        #[command(flatten)]
        common: Common,
        /// Queries per size: real frames (simulated grasps with random pose errors), half
        /// on the novel evaluation set, half on the database's models.
        #[arg(long, default_value_t = 500)]
        queries: usize,
        /// The plain reference (slow on purpose) is timed on every n-th query; every query
        /// is checked against the exhaustive search.
        #[arg(long, default_value_t = 50)]
        reference_every: usize,
    },
    /// One trial's physics on one core: the dynamic world (rapier) against the quasi-static
    /// one, on the experiment's trials.
    Physics {
        #[command(flatten)]
        common: Common,
        /// Pose errors per novel object.
        #[arg(long, default_value_t = 10)]
        trials_per_object: usize,
    },
    /// The eigengrasp planner on one core: time to the first grasp that holds and to the end
    /// of the search, per novel object and project mesh, three seeds.
    Plan {
        #[command(flatten)]
        common: Common,
    },
    /// Fast-path query time per query with its pruning counts (a diagnostic).
    #[command(hide = true)]
    QueryProfile {
        #[arg(long, default_value = "data/experience.rkyv")]
        db: PathBuf,
        #[arg(long, default_value_t = 200)]
        queries: usize,
        /// Also run the reference on every query and stop at the first difference.
        #[arg(long)]
        check: bool,
        /// Threads each query searches on (as experience_query's `--threads`).
        #[arg(long, default_value_t = 1)]
        threads: usize,
        /// Grasps on the five novel objects rather than on the database's models.
        #[arg(long)]
        novel: bool,
        /// Grasps as `query` has them: half on the evaluation set, half on the models.
        #[arg(long, conflicts_with = "novel")]
        evaluation: bool,
        /// Instead of timing: how tight each level's lower bounds are (every distance of
        /// every searched neighbourhood computed, about a second a query).
        #[arg(long)]
        tightness: bool,
    },
    /// A long run through the launched pipeline: each process's resident memory and open
    /// descriptors, and the shared-memory files, near the start and at the end.
    Soak {
        #[command(flatten)]
        common: Common,
        /// Trials to run (the experiment's objects, with and without adjustment).
        #[arg(long, default_value_t = 2000)]
        trials: usize,
    },
    /// Lists every committed result older than the last commit that touched the code it
    /// measures (exit status 1 when any is): rerun those parts.
    Check {
        /// The committed results.
        #[arg(long, default_value = "bench/results")]
        results: PathBuf,
    },
    /// The echo side of `hop` and `sweep` (started by them).
    #[command(hide = true)]
    Echo {
        #[arg(long, value_enum)]
        kind: hop::EchoKind,
        #[arg(long, default_value = "block")]
        idle: ipc::IdleStrategy,
        #[arg(long)]
        prefix: String,
        #[arg(long)]
        socket: Option<PathBuf>,
        /// How the `wakeup` echo waits.
        #[arg(long, value_enum)]
        wake: Option<hop::WakeUp>,
    },
}

fn all(common: &Common) -> anyhow::Result<()> {
    let t0 = std::time::Instant::now();
    let out = &common.out;
    // Found missing now rather than after the first parts.
    e2e::require_database(&common.db)?;
    hop::run_hop(out, 20_000, 2_000)?;
    hop::run_sweep(out, 2_000)?;
    classify::run(&common.model, out, 400)?;
    e2e::run(&common.db, &common.model, out, 1_000, false)?;
    pipeline::run(
        Path::new("configs/pipeline.toml"),
        Path::new("configs/experiment.toml"),
        out,
        4,
    )?;
    db_open::run(&common.db, out)?;
    query_latency::run(&common.db, out, 500, 50)?;
    physics::run(out, 10)?;
    plan::run(out)?;
    eprintln!("all parts in {:.0} s", t0.elapsed().as_secs_f64());
    Ok(())
}

/// The binaries the pipeline benches start: the launcher and the five processes.
const PIPELINE_BINARIES: [&str; 6] = [
    "tgrasp",
    "perception",
    "grasp_planner",
    "stability",
    "experience_query",
    "hand_executor",
];

fn main() -> anyhow::Result<()> {
    pipeline_process::end_quietly_on_broken_pipe();
    let cli = Cli::parse();
    if matches!(
        cli.part,
        Part::All { .. } | Part::E2e { .. } | Part::Pipeline { .. } | Part::Soak { .. }
    ) {
        // These start the pipeline's processes: under `cargo run`, bring them up to date.
        pipeline_process::build::build_pipeline_binaries(
            env!("CARGO_PKG_NAME"),
            crate::PIPELINE_BINARIES,
        )?;
    }
    match cli.part {
        Part::All { common } => all(&common),
        Part::Hop {
            common,
            round_trips,
            paced_round_trips,
        } => hop::run_hop(&common.out, round_trips, paced_round_trips),
        Part::Sweep {
            common,
            round_trips,
        } => hop::run_sweep(&common.out, round_trips),
        Part::E2e {
            common,
            frames,
            bridge,
        } => e2e::run(&common.db, &common.model, &common.out, frames, bridge),
        Part::Classify { common, rounds } => classify::run(&common.model, &common.out, rounds),
        Part::Pipeline {
            common,
            pipeline,
            experiment,
            trials_per_object,
        } => pipeline::run(&pipeline, &experiment, &common.out, trials_per_object),
        Part::DbOpen { common } => db_open::run(&common.db, &common.out),
        Part::Soak { common, trials } => soak::run(
            Path::new("configs/pipeline.toml"),
            Path::new("configs/experiment.toml"),
            &common.out,
            trials,
        ),
        Part::Query {
            common,
            queries,
            reference_every,
        } => query_latency::run(&common.db, &common.out, queries, reference_every),
        Part::Physics {
            common,
            trials_per_object,
        } => physics::run(&common.out, trials_per_object),
        Part::Plan { common } => plan::run(&common.out),
        Part::QueryProfile {
            db,
            queries,
            check,
            threads,
            novel,
            evaluation,
            tightness,
        } => query_latency::profile(&db, queries, check, threads, novel, evaluation, tightness),
        Part::Check { results } => staleness::run(&results),
        Part::Echo {
            kind: hop::EchoKind::Wakeup,
            prefix,
            wake,
            ..
        } => hop::wakeup_echo(
            wake.ok_or_else(|| anyhow::anyhow!("echo --kind wakeup needs --wake"))?,
            &prefix,
        ),
        Part::Echo {
            kind,
            idle,
            prefix,
            socket,
            ..
        } => hop::echo(kind, idle, &prefix, socket.as_deref()),
    }
}
