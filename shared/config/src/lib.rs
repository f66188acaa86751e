//! Typed TOML configs. Every struct denies unknown keys, so a typo is an error that names
//! the file, the key and where it is, not a silently ignored setting.

pub mod db;
pub mod experiment;
pub mod pipeline;

pub use db::{DbConfig, GridConfig, PrimitiveSet, Range, StableGraspConfig};
pub use experiment::{
    ExperimentArgs, ExperimentConfig, GraspSource, Physics, PlannerConfig, PoseErrorRange,
};
pub use pipeline::{
    DependencyCycle, Idle, PipelineConfig, ProcessConfig, Restart, StabilityJudge,
    DEFAULT_STABILITY_MODEL,
};

use serde::de::DeserializeOwned;
use std::path::{Path, PathBuf};

/// A config file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    #[error("cannot read config {path}: {source}")]
    Read {
        path: PathBuf,
        source: std::io::Error,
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
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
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
