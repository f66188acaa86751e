//! `tgrasp status`: what the launcher of a pipeline last wrote to its status file,
//! `$TMPDIR/tgrasp-<prefix>/status.json` (rewritten whole, by rename, every supervision
//! round): its processes with their pids and restarts, and the messages its watcher has seen
//! on each service. `status` checks every pid against /proc, so a launcher killed without
//! cleaning up shows as gone, not as running.

use crate::stdout::say;
use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The status file of the pipeline `prefix`.
pub fn status_path(prefix: &str) -> PathBuf {
    std::env::temp_dir()
        .join(format!("tgrasp-{prefix}"))
        .join("status.json")
}

/// One process as the launcher sees it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ProcessView {
    pub name: String,
    pub pid: u32,
    pub restarts: u32,
}

/// The status file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Status {
    pub prefix: String,
    pub pipeline_config: PathBuf,
    pub launcher_pid: u32,
    /// `starting`, `running`, `stopping` or `stopped`.
    pub state: String,
    /// When the launcher wrote this, ns since the UNIX epoch.
    pub updated_ns: u64,
    pub started_ns: u64,
    pub processes: Vec<ProcessView>,
    /// Messages the launcher's watcher has seen, per service.
    pub messages: BTreeMap<String, u64>,
}

/// The launcher's side: writes the status file.
#[derive(Debug)]
pub struct StatusFile {
    path: PathBuf,
    status: Status,
    last: Option<Instant>,
}

/// Rewrites while running at most this often.
const EVERY: Duration = Duration::from_millis(250);

impl StatusFile {
    pub fn new(prefix: &str, pipeline_config: &Path) -> Self {
        StatusFile {
            path: status_path(prefix),
            status: Status {
                prefix: prefix.to_string(),
                pipeline_config: pipeline_config.to_path_buf(),
                launcher_pid: std::process::id(),
                state: String::new(),
                updated_ns: 0,
                started_ns: ipc::now_ns(),
                processes: Vec::new(),
                messages: BTreeMap::new(),
            },
            last: None,
        }
    }

    /// Records the state; writes it at once when the state or a process changed, else at
    /// most every 250 ms. A status that cannot be written is not worth stopping the pipeline for.
    pub fn update(
        &mut self,
        state: &str,
        processes: &[ProcessView],
        messages: &BTreeMap<String, u64>,
    ) {
        let changed = self.status.state != state || self.status.processes != processes;
        if !changed && self.last.is_some_and(|t| t.elapsed() < EVERY) {
            return;
        }
        self.status.state = state.to_string();
        self.status.processes = processes.to_vec();
        if !messages.is_empty() {
            self.status.messages = messages.clone();
        }
        self.status.updated_ns = ipc::now_ns();
        self.last = Some(Instant::now());
        if let Err(e) = self.write() {
            tracing::warn!("writing {}: {e}", self.path.display());
        }
    }

    fn write(&self) -> Result<()> {
        let dir = self.path.parent().context("status path")?;
        std::fs::create_dir_all(dir)?;
        let tmp = self.path.with_extension("json.tmp");
        std::fs::write(&tmp, serde_json::to_string_pretty(&self.status)?)?;
        std::fs::rename(&tmp, &self.path)?;
        Ok(())
    }
}

#[derive(clap::Args, Debug)]
pub struct StatusArgs {
    /// The pipeline's prefix (default: the one in --pipeline).
    #[arg(long)]
    prefix: Option<String>,
    /// The pipeline config whose prefix is meant when --prefix is not given.
    #[arg(long, default_value = "configs/pipeline.toml")]
    pipeline: PathBuf,
    /// Print the status file as JSON instead of the table.
    #[arg(long)]
    json: bool,
}

fn alive(pid: u32) -> bool {
    // A zombie (exited, not yet reaped) is not running.
    std::fs::read_to_string(format!("/proc/{pid}/stat")).is_ok_and(|s| {
        s.rsplit_once(") ")
            .and_then(|(_, rest)| rest.chars().next())
            .is_some_and(|state| state != 'Z')
    })
}

/// `tgrasp status`: exit 0 when the pipeline runs, 1 when it does not.
pub fn status(args: &StatusArgs) -> Result<()> {
    let prefix = match &args.prefix {
        Some(p) => p.clone(),
        None => config::PipelineConfig::load(&args.pipeline)?.prefix,
    };
    let path = status_path(&prefix);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("pipeline {prefix} is not running (no {})", path.display()))?;
    let status: Status =
        serde_json::from_str(&text).with_context(|| format!("{}: damaged", path.display()))?;
    if args.json {
        say!("{text}");
    }
    let launcher_alive = alive(status.launcher_pid);
    let age = ipc::now_ns().saturating_sub(status.updated_ns) as f64 / 1e9;
    let state = if launcher_alive {
        status.state.as_str()
    } else if status.state == "stopped" {
        "stopped"
    } else {
        "gone (the launcher died)"
    };
    if !args.json {
        say!(
            "pipeline {}: {state} (launcher pid {}, {}, status {age:.1} s old)",
            status.prefix,
            status.launcher_pid,
            status.pipeline_config.display()
        );
        say!(
            "\n{:<18} {:>8}  {:<8} {:>8}",
            "process",
            "pid",
            "state",
            "restarts"
        );
        for p in &status.processes {
            let state = if launcher_alive && alive(p.pid) {
                "running"
            } else {
                "exited"
            };
            say!(
                "{:<18} {:>8}  {:<8} {:>8}",
                p.name,
                p.pid,
                state,
                p.restarts
            );
        }
        let width = status
            .messages
            .keys()
            .map(|s| prefix.len() + 1 + s.len())
            .max()
            .unwrap_or(0)
            .max(18);
        say!("\n{:<width$} {:>8}", "service", "messages");
        for (service, n) in &status.messages {
            say!("{:<width$} {:>8}", format!("{prefix}/{service}"), n);
        }
    }
    if !launcher_alive || status.state == "stopped" {
        bail!("pipeline {prefix} is not running");
    }
    Ok(())
}
