//! iceoryx2 configuration of one pipeline: its shared-memory files are named after the
//! pipeline's prefix, so that a pipeline (or a test) can find and clean up what is its own.

use iceoryx2::prelude::{Config, FileName, SemanticString};

/// The iceoryx2 transport the pipeline uses: inter-process shared memory.
pub type Transport = iceoryx2::service::ipc::Service;

/// A pipeline prefix that iceoryx2 cannot use for its files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PipelineConfigError {
    /// `iox2_<prefix>_` is not a valid file name: use a shorter prefix of letters, digits,
    /// '_', '-' or '.'.
    #[error("iceoryx2 file prefix {name:?}: {why}; use a short prefix of letters, digits, '_', '-' or '.'")]
    FilePrefix { name: String, why: String },
}

/// An iceoryx2 config whose files in /dev/shm all start with `iox2_<prefix>_`.
pub fn pipeline_config(prefix: &str) -> Result<Config, PipelineConfigError> {
    let mut config = Config::default();
    let name = format!("iox2_{prefix}_");
    config.global.prefix =
        FileName::new(name.as_bytes()).map_err(|e| PipelineConfigError::FilePrefix {
            why: format!("{e:?}"),
            name,
        })?;
    Ok(config)
}

/// Shared-memory files of a pipeline left in `dir` (normally /dev/shm).
pub fn leftover_files(dir: &std::path::Path, prefix: &str) -> Vec<String> {
    let start = format!("iox2_{prefix}_");
    std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with(&start))
        .collect()
}

/// Names of files in a folder.
pub type FileNames = Vec<String>;

/// Removes a pipeline's files from `dir` once every process of it has stopped (iceoryx2
/// keeps its node-management file after the last node is gone). Returns what it removed.
pub fn remove_pipeline_files(dir: &std::path::Path, prefix: &str) -> std::io::Result<FileNames> {
    let files = leftover_files(dir, prefix);
    for f in &files {
        std::fs::remove_file(dir.join(f))?;
    }
    Ok(files)
}
