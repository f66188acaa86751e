//! `configs/pipeline.toml`: which processes make the pipeline, how to start them, in which
//! order, and what to do when one dies. Checked whole before anything starts.

use crate::ConfigError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A `restart` or `idle` table that does not fit its kind: serde cannot deny unknown keys
/// inside an internally tagged enum, so each table is read flat and checked here.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct TableError(String);

/// `restart = { policy = ..., max = ..., backoff_ms = ... }` as written.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct RestartTable {
    policy: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    max: Option<u32>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    backoff_ms: Option<u64>,
}

impl TryFrom<RestartTable> for Restart {
    type Error = TableError;

    fn try_from(t: RestartTable) -> Result<Self, TableError> {
        match (t.policy.as_str(), t.max, t.backoff_ms) {
            ("never", None, None) => Ok(Restart::Never),
            ("never", _, _) => Err(TableError(
                "policy = \"never\" takes no max or backoff_ms".into(),
            )),
            ("on-failure", Some(max), Some(backoff_ms)) => {
                Ok(Restart::OnFailure { max, backoff_ms })
            }
            ("on-failure", _, _) => Err(TableError(
                "policy = \"on-failure\" needs max and backoff_ms".into(),
            )),
            (other, _, _) => Err(TableError(format!(
                "unknown restart policy {other:?}; expected \"never\" or \"on-failure\""
            ))),
        }
    }
}

impl From<Restart> for RestartTable {
    fn from(r: Restart) -> Self {
        match r {
            Restart::Never => RestartTable {
                policy: "never".into(),
                max: None,
                backoff_ms: None,
            },
            Restart::OnFailure { max, backoff_ms } => RestartTable {
                policy: "on-failure".into(),
                max: Some(max),
                backoff_ms: Some(backoff_ms),
            },
        }
    }
}

/// `idle = { strategy = ..., spin_us = ... }` as written.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct IdleTable {
    strategy: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    spin_us: Option<u64>,
}

impl TryFrom<IdleTable> for Idle {
    type Error = TableError;

    fn try_from(t: IdleTable) -> Result<Self, TableError> {
        match (t.strategy.as_str(), t.spin_us) {
            ("block", None) => Ok(Idle::Block),
            ("busy-poll", None) => Ok(Idle::BusyPoll),
            ("spin-then-block", Some(spin_us)) => Ok(Idle::SpinThenBlock { spin_us }),
            ("spin-then-block", None) => Err(TableError(
                "strategy = \"spin-then-block\" needs spin_us".into(),
            )),
            ("block" | "busy-poll", Some(_)) => Err(TableError(format!(
                "strategy = {:?} takes no spin_us",
                t.strategy
            ))),
            (other, _) => Err(TableError(format!(
                "unknown idle strategy {other:?}; expected \"block\", \"spin-then-block\" or \"busy-poll\""
            ))),
        }
    }
}

impl From<Idle> for IdleTable {
    fn from(i: Idle) -> Self {
        match i {
            Idle::Block => IdleTable {
                strategy: "block".into(),
                spin_us: None,
            },
            Idle::SpinThenBlock { spin_us } => IdleTable {
                strategy: "spin-then-block".into(),
                spin_us: Some(spin_us),
            },
            Idle::BusyPoll => IdleTable {
                strategy: "busy-poll".into(),
                spin_us: None,
            },
        }
    }
}

/// Longest `ready_timeout_s`, s: a process that needs longer is broken.
pub const MAX_READY_TIMEOUT_S: f64 = 3600.0;
/// Longest `stop_grace_s`, s.
pub const MAX_STOP_GRACE_S: f64 = 600.0;
/// Most restarts a policy may allow.
pub const MAX_RESTARTS: u32 = 1000;
/// Longest first back-off, ms (it doubles per restart, capped at 2^16 times).
pub const MAX_BACKOFF_MS: u64 = 60_000;

/// What the launcher does when a process exits on its own.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "RestartTable", into = "RestartTable")]
pub enum Restart {
    /// Leave it down (the pipeline stops).
    Never,
    /// Start it again, at most `max` times, waiting `backoff_ms` (doubling each time).
    OnFailure { max: u32, backoff_ms: u64 },
}

/// One process of the pipeline.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ProcessConfig {
    /// The binary, looked up beside the launcher's own (or a path).
    pub binary: String,
    /// Arguments besides `--prefix`, which the launcher adds.
    #[serde(default)]
    pub args: Vec<String>,
    /// Processes that must be ready before this one starts.
    #[serde(default)]
    pub depends_on: Vec<String>,
    pub restart: Restart,
    /// How the process waits for messages (default: block).
    #[serde(default)]
    pub idle: Idle,
    /// The process reads the experiment config: the launcher adds `--experiment <file>`, the
    /// one file `tgrasp experiment --config` (or `tgrasp run --experiment`) names.
    #[serde(default)]
    pub reads_experiment: bool,
    /// The host it runs on, one of `[hosts]` (a pipeline over several hosts, `hosts.rs`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
}

/// How a process's service loop waits for messages: the same loop and code path, only the
/// waiting differs. The launcher passes it as `--idle <Idle::to_arg>`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(try_from = "IdleTable", into = "IdleTable")]
pub enum Idle {
    /// Sleep in the kernel until a message's notification wakes the process: no CPU while
    /// idle, a wake-up's latency per message.
    #[default]
    Block,
    /// Poll for `spin_us` microseconds after the last message, then block: busy-poll latency
    /// while messages flow, block's idleness once they stop.
    SpinThenBlock { spin_us: u64 },
    /// Poll without ever sleeping: the lowest latency, a whole core all the time.
    BusyPoll,
}

impl Idle {
    /// The `--idle` argument of the pipeline's processes.
    pub fn to_arg(&self) -> String {
        match self {
            Idle::Block => "block".to_string(),
            Idle::SpinThenBlock { spin_us } => format!("spin-then-block:{spin_us}"),
            Idle::BusyPoll => "busy-poll".to_string(),
        }
    }
}

/// Processes whose `depends_on` lead back to themselves, so that none of them can start
/// first: the cycle from a process back to it, e.g. `a -> b -> a`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("dependency cycle {}: remove one of these depends_on entries", .cycle.join(" -> "))]
pub struct DependencyCycle {
    pub cycle: Vec<String>,
}

/// How the stability process judges a frame.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StabilityJudge {
    /// The classifier learned from simulated grasps (`stability_model`).
    #[default]
    Classifier,
    /// The analytic estimate: Ferrari-Canny epsilon of the sensed contacts.
    Analytic,
}

impl StabilityJudge {
    /// The stability process's `--judge` argument.
    pub fn to_arg(self) -> &'static str {
        match self {
            StabilityJudge::Classifier => "classifier",
            StabilityJudge::Analytic => "analytic",
        }
    }
}

fn default_stability_model() -> PathBuf {
    PathBuf::from(DEFAULT_STABILITY_MODEL)
}

/// The committed model the classifier loads unless the config names another.
pub const DEFAULT_STABILITY_MODEL: &str = "models/stability-v2.model";

/// The whole of `configs/pipeline.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineConfig {
    /// Prefix of the service names and shared-memory files.
    pub prefix: String,
    /// How the process named `stability` judges frames (the launcher passes it `--judge`
    /// and, for the classifier, `--model`).
    #[serde(default)]
    pub stability: StabilityJudge,
    /// The classifier's model file (trained by `tgrasp-db train-stability` when missing).
    #[serde(default = "default_stability_model")]
    pub stability_model: PathBuf,
    /// Seconds a process may take to print `ready`.
    pub ready_timeout_s: f64,
    /// Seconds between SIGTERM and SIGKILL when stopping.
    pub stop_grace_s: f64,
    pub processes: BTreeMap<String, ProcessConfig>,
    /// The hosts a pipeline is spread over, each with its bridge's endpoints; empty: one
    /// host, no bridge.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub hosts: BTreeMap<String, crate::HostConfig>,
}

/// Process names, each after the processes it depends on.
pub type StartOrder = Vec<String>;

impl PipelineConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let config: PipelineConfig = crate::load_toml(path)?;
        config.validate(path)?;
        Ok(config)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let config: PipelineConfig = crate::parse_toml(text, path)?;
        config.validate(path)?;
        Ok(config)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |field: String, value: String, why: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field,
            value,
            why: why.to_string(),
        };
        if self.prefix.is_empty()
            || !self
                .prefix
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || "_-.".contains(c))
        {
            return Err(invalid(
                "prefix".into(),
                format!("{:?}", self.prefix),
                "letters, digits, '_', '-' or '.'",
            ));
        }
        for (field, v, max, why) in [
            (
                "ready_timeout_s",
                self.ready_timeout_s,
                MAX_READY_TIMEOUT_S,
                "must be more than 0 and at most 3600 seconds",
            ),
            (
                "stop_grace_s",
                self.stop_grace_s,
                MAX_STOP_GRACE_S,
                "must be more than 0 and at most 600 seconds",
            ),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= max) {
                return Err(invalid(field.into(), v.to_string(), why));
            }
        }
        if self.processes.is_empty() {
            return Err(invalid(
                "processes".into(),
                "{}".into(),
                "needs at least one process",
            ));
        }
        for (name, p) in &self.processes {
            for d in &p.depends_on {
                if !self.processes.contains_key(d) {
                    return Err(invalid(
                        format!("processes.{name}.depends_on"),
                        format!("{d:?}"),
                        "no such process",
                    ));
                }
            }
            if let Idle::SpinThenBlock { spin_us } = p.idle {
                if !(1..=1_000_000).contains(&spin_us) {
                    return Err(invalid(
                        format!("processes.{name}.idle.spin_us"),
                        spin_us.to_string(),
                        "must be 1 to 1000000 microseconds",
                    ));
                }
            }
            if let Restart::OnFailure { max, backoff_ms } = p.restart {
                if max == 0 {
                    return Err(invalid(
                        format!("processes.{name}.restart.max"),
                        "0".into(),
                        "use policy = \"never\" for no restarts",
                    ));
                }
                if max > MAX_RESTARTS {
                    return Err(invalid(
                        format!("processes.{name}.restart.max"),
                        max.to_string(),
                        "must be 1 to 1000",
                    ));
                }
                if backoff_ms > MAX_BACKOFF_MS {
                    return Err(invalid(
                        format!("processes.{name}.restart.backoff_ms"),
                        backoff_ms.to_string(),
                        "must be 0 to 60000 ms",
                    ));
                }
            }
            if p.binary.is_empty() {
                return Err(invalid(
                    format!("processes.{name}.binary"),
                    "\"\"".into(),
                    "needs a binary name or path",
                ));
            }
        }
        self.validate_hosts(path)?;
        self.start_order().map(|_| ()).map_err(|e| {
            invalid(
                "processes.*.depends_on".into(),
                e.cycle.join(" -> "),
                "dependency cycle",
            )
        })
    }

    /// The processes in an order where each comes after what it depends on; Err holds a
    /// cycle when there is one.
    pub fn start_order(&self) -> Result<StartOrder, DependencyCycle> {
        let mut order: Vec<String> = Vec::new();
        let mut state: BTreeMap<&str, u8> = BTreeMap::new(); // 1 visiting, 2 done
        fn visit<'a>(
            name: &'a str,
            config: &'a PipelineConfig,
            state: &mut BTreeMap<&'a str, u8>,
            order: &mut Vec<String>,
            path: &mut Vec<String>,
        ) -> Result<(), DependencyCycle> {
            match state.get(name) {
                Some(2) => return Ok(()),
                Some(_) => {
                    let start = path.iter().position(|p| p == name).unwrap_or(0);
                    let mut cycle = path[start..].to_vec();
                    cycle.push(name.to_string());
                    return Err(DependencyCycle { cycle });
                }
                None => {}
            }
            state.insert(name, 1);
            path.push(name.to_string());
            for d in config
                .processes
                .get(name)
                .map(|p| p.depends_on.as_slice())
                .unwrap_or(&[])
            {
                visit(d, config, state, order, path)?;
            }
            path.pop();
            state.insert(name, 2);
            order.push(name.to_string());
            Ok(())
        }
        for name in self.processes.keys() {
            visit(name, self, &mut state, &mut order, &mut Vec::new())?;
        }
        Ok(order)
    }
}
