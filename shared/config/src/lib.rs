//! Typed TOML configs. Every struct denies unknown keys, so a typo is an error that names
//! the file, the key and where it is, not a silently ignored setting.

pub mod db;
pub mod evaluation;
pub mod experiment;
pub mod hosts;
pub mod pipeline;

pub use db::{DbConfig, DistinctGrasps, GridConfig, PrimitiveSet, Range, StableGraspConfig};
pub use evaluation::EvaluationSet;
pub use experiment::{
    CheckedGrasp, ExperimentArgs, ExperimentConfig, GraspSource, Physics, PlannerConfig,
    PoseErrorRange,
};
pub use hosts::{HostConfig, TlsConfig, BRIDGE_BINARY, BRIDGE_PROCESS};
pub use pipeline::{
    DependencyCycle, Idle, PipelineConfig, ProcessConfig, Restart, StabilityJudge,
    DEFAULT_STABILITY_MODEL,
};

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {error}")]
    Read {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("config {path}: {message}")]
    Parse { path: PathBuf, message: String },
    #[error("config {path}: {field} = {value}: {why}")]
    Invalid {
        path: PathBuf,
        field: String,
        value: String,
        why: String,
    },
}

/// Reads and parses a TOML file into `T`.
pub fn load_toml<T: DeserializeOwned>(path: &Path) -> Result<T, ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|error| ConfigError::Read {
        path: path.to_path_buf(),
        error,
    })?;
    parse_toml(&text, path)
}

/// Parses TOML text; `path` names it in errors.
pub fn parse_toml<T: DeserializeOwned>(text: &str, path: &Path) -> Result<T, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: path.to_path_buf(),
        message: e.to_string().trim_end().to_string(),
    })
}

/// Longest planner budget, ms (an hour): longer is a typo.
pub const MAX_BUDGET_MS: u64 = 3_600_000;
/// Longest duration a command-line flag takes, s (a day): longer is a typo.
pub const MAX_FLAG_SECONDS: f64 = 86_400.0;
/// Shortest, s (a millisecond): shorter rounds to nothing.
pub const MIN_FLAG_SECONDS: f64 = 0.001;

/// A command-line duration in seconds (clap's `value_parser`): a finite number from a
/// millisecond to a day, so that no flag can panic `Duration::from_secs_f64` (NaN,
/// infinity, 1e300) or wait for nothing (0, 1e-12).
pub fn parse_seconds(text: &str) -> Result<std::time::Duration, String> {
    let s: f64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a number of seconds"))?;
    if !(s.is_finite() && (MIN_FLAG_SECONDS..=MAX_FLAG_SECONDS).contains(&s)) {
        return Err(format!(
            "{text} s: must be {MIN_FLAG_SECONDS} to {MAX_FLAG_SECONDS} s"
        ));
    }
    Ok(std::time::Duration::from_secs_f64(s))
}

/// A command-line planner budget in ms (clap's `value_parser`): 1 to [`MAX_BUDGET_MS`].
pub fn parse_budget_ms(text: &str) -> Result<u64, String> {
    let ms: u64 = text
        .trim()
        .parse()
        .map_err(|_| format!("{text:?} is not a whole number of ms"))?;
    if !(1..=MAX_BUDGET_MS).contains(&ms) {
        return Err(format!("{ms} ms: must be 1 to {MAX_BUDGET_MS} ms"));
    }
    Ok(ms)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_out_of_range_are_refused_and_the_rest_taken() {
        for bad in [
            "nan", "inf", "-inf", "1e300", "0", "1e-12", "-1", "86401", "", "ten",
        ] {
            assert!(parse_seconds(bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(
            parse_seconds("2.5").unwrap(),
            std::time::Duration::from_millis(2500)
        );
        assert_eq!(
            parse_seconds("86400").unwrap(),
            std::time::Duration::from_secs(86_400)
        );
        for bad in ["0", "-5", "3600001", "1.5", "x"] {
            assert!(parse_budget_ms(bad).is_err(), "{bad:?} accepted");
        }
        assert_eq!(parse_budget_ms("1").unwrap(), 1);
    }
}
