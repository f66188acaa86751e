//! Configs and helpers shared by the database tests.

#![allow(dead_code, clippy::unwrap_used, clippy::expect_used)]

use experience::{write_database, ExperienceData};
use experience_build::{build, Progress};
use std::path::{Path, PathBuf};

/// Test database configs, shared by the crates' tests (tests/data/ at the workspace root).
pub const SMALL_CONFIG: &str = include_str!("../../../../tests/data/db-small.toml");
pub const TINY_CONFIG: &str = include_str!("../../../../tests/data/db-tiny.toml");
pub const WIDE_CONFIG: &str = include_str!("../../../../tests/data/db-wide.toml");

pub fn build_data(config_text: &str, threads: usize) -> ExperienceData {
    let config = config::DbConfig::parse(config_text, Path::new("test.toml")).unwrap();
    build(&config, config_text, threads, &Progress::default()).unwrap()
}

pub fn build_to(config_text: &str, path: &Path, threads: usize) {
    write_database(&build_data(config_text, threads), path).unwrap();
}

pub fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("tgrasp-exp-{tag}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}
