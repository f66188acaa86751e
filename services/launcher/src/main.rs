//! `tgrasp`: the front door. `tgrasp run` starts the pipeline's processes from
//! `configs/pipeline.toml` in dependency order (each must print `ready`), prefixes their logs
//! with their name, restarts a crashed one per its policy, and on SIGINT/SIGTERM stops them
//! all (SIGTERM, grace period, SIGKILL), removes the pipeline's shared-memory files and exits 0.

use clap::{Parser, Subcommand};
use launcher::supervisor::{run_with, RunOptions};
use launcher::{experiment_command, record, replay, status};
use std::io::IsTerminal;
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(name = "tgrasp", about = "Runs the tactile-grasp pipeline")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Start the pipeline and supervise it until SIGINT or SIGTERM.
    Run {
        /// The pipeline config.
        #[arg(long, default_value = "configs/pipeline.toml")]
        config: PathBuf,
        /// The experiment config, handed to the processes that read one (`reads_experiment`).
        #[arg(long, default_value = "configs/experiment.toml")]
        experiment: PathBuf,
        /// Also record every message of the pipeline into this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
        /// On a pipeline spread over hosts (`[hosts]` in the pipeline config): start only the
        /// processes of this host, and its bridge to the others.
        #[arg(long, value_name = "NAME")]
        host: Option<String>,
    },
    /// Run the paper's experiment through the pipeline: builds the database first if it is
    /// missing, then every object and pose error with and without adjustment; writes
    /// trials.jsonl (as it goes, with the trace of every attempt: an interrupted run resumes),
    /// table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json.
    Experiment {
        /// The experiment (objects, trials, seed), handed to every process that reads one
        /// (grasp_planner, hand_executor: `reads_experiment` in the pipeline config).
        #[arg(long, default_value = "configs/experiment.toml")]
        config: PathBuf,
        /// The pipeline config.
        #[arg(long, default_value = "configs/pipeline.toml")]
        pipeline: PathBuf,
        /// The database build config, used when the database is missing.
        #[arg(long, default_value = "configs/db.toml")]
        db_config: PathBuf,
        /// Where the results go.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Also record every message of the pipeline into this MCAP file (Foxglove opens it;
        /// `tgrasp replay` replays it).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Pose errors per object instead of the config's `trials_per_object` (the README's
        /// headline table uses 100). The config run is then written to OUT/experiment.toml
        /// and handed to the processes from there.
        #[arg(long, value_name = "N")]
        trials_per_object: Option<usize>,
        /// Run only shard I of N: trials I, I + N, I + 2N, ... of the plan (each machine of
        /// a batch job takes one I; `tgrasp merge` joins their folders). Its tables cover
        /// its own trials.
        #[arg(long, value_name = "I/N")]
        shard: Option<launcher::shard::Shard>,
        /// On a pipeline spread over hosts (`[hosts]` in the pipeline config): start only the
        /// processes of this host, and its bridge to the others.
        #[arg(long, value_name = "NAME")]
        host: Option<String>,
    },
    /// Join the folders of one experiment's shards (`experiment --shard I/N`) into the
    /// trials.jsonl, run.json, table1 and breakdown files an unsharded run writes. Refuses
    /// folders of different runs (naming what differs), a shard given twice, and a merge
    /// that leaves trials out.
    Merge {
        /// The shards' folders (each a `--out` of `tgrasp experiment --shard`).
        #[arg(required = true)]
        folders: Vec<PathBuf>,
        /// Where the merged files go (an empty or new folder).
        #[arg(long)]
        out: PathBuf,
    },
    /// Record every message of a running pipeline into an MCAP file until SIGINT or SIGTERM.
    Record(record::RecordArgs),
    /// Republish a recording's tactile frames into stability and experience_query; with
    /// --check, compare every verdict and adjustment with the recorded ones.
    Replay(replay::ReplayArgs),
    /// The running pipeline's processes and message counts (from the launcher's status file).
    Status(status::StatusArgs),
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Every file the launcher writes (shared memory, recordings, results) is the user's
    // alone; its children inherit the mask.
    pipeline_process::private_files();
    // Plain text when the log goes to a file or a pipe; the level from RUST_LOG.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let result = match cli.command {
        Cmd::Run {
            config,
            experiment,
            record,
            host,
        } => {
            let record = record.as_deref().map(record::unused_path);
            let options = RunOptions {
                experiment,
                record,
                host,
            };
            run_with(&config, &options, &mut |_| Ok(false))
        }
        Cmd::Experiment {
            config,
            pipeline,
            db_config,
            out,
            record,
            trials_per_object,
            shard,
            host,
        } => experiment_command::experiment(experiment_command::ExperimentRequest {
            config: &config,
            pipeline: &pipeline,
            db_config: &db_config,
            out: &out,
            record: record.as_deref().map(record::unused_path),
            trials_per_object,
            shard,
            host,
        }),
        Cmd::Merge { folders, out } => launcher::merge::merge(&folders, &out).map(|m| {
            eprintln!(
                "tgrasp: merged {} trials from {} folders into {}: trials.jsonl, run.json, table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json",
                m.trials,
                m.folders,
                out.display()
            )
        }),
        Cmd::Record(args) => record::record(&args),
        Cmd::Replay(args) => replay::replay(&args),
        Cmd::Status(args) => status::status(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
