//! The launcher's library: the supervisor (`supervisor`: start in dependency order, restart
//! per policy, stop all), the experiment run through the pipeline (`experiment`,
//! `experiment_command`, `tables`, `run_identity`; `shard`, `merge`: one experiment split over
//! machines and merged), recording, replay and status. The `tgrasp` binary (main.rs) is its
//! command line.

mod experiment;
pub mod experiment_command;
mod lifetime;
pub mod merge;
pub mod record;
pub mod replay;
mod run_identity;
pub mod shard;
pub mod status;
mod stdout;
pub mod supervisor;
mod tables;

use std::path::PathBuf;

/// What a pipeline run is given besides its config.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// The experiment config, for the processes that read one.
    pub experiment: PathBuf,
    /// Record every message into this MCAP file.
    pub record: Option<PathBuf>,
    /// Start only this host's share of a pipeline spread over hosts (`[hosts]` in the
    /// pipeline config), with its bridge; `None`: every process, here.
    pub host: Option<String>,
}
