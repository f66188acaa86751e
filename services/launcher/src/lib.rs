//! The launcher's library: the supervisor (`supervisor`: start in dependency order, restart
//! per policy, stop all), the experiment run through the pipeline (`experiment`,
//! `experiment_command`, `tables`, `run_identity`), recording, replay and status. The `tgrasp`
//! binary (main.rs) is its command line.

mod experiment;
pub mod experiment_command;
mod lifetime;
pub mod record;
pub mod replay;
mod run_identity;
pub mod status;
mod stdout;
pub mod supervisor;
mod tables;
