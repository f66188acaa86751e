//! iceoryx2 configuration of one pipeline: its shared-memory files are named after the
//! pipeline's prefix, so that a pipeline (or a test) can find and clean up what is its own.

use iceoryx2::prelude::{Config, FileName, SemanticString};

/// The iceoryx2 transport the pipeline uses: inter-process shared memory.
pub type Transport = iceoryx2::service::ipc::Service;

/// An iceoryx2 config whose files in /dev/shm all start with `iox2_<prefix>_`.
pub fn pipeline_config(prefix: &str) -> Result<Config, String> {
    let mut config = Config::default();
    let name = format!("iox2_{prefix}_");
    config.global.prefix = FileName::new(name.as_bytes())
        .map_err(|e| format!("iceoryx2 file prefix {name:?}: {e:?}"))?;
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

/// Removes a pipeline's files from `dir` once every process of it has stopped (iceoryx2
/// keeps its node-management file after the last node is gone). Returns what it removed.
pub fn remove_pipeline_files(dir: &std::path::Path, prefix: &str) -> std::io::Result<Vec<String>> {
    let files = leftover_files(dir, prefix);
    for f in &files {
        std::fs::remove_file(dir.join(f))?;
    }
    Ok(files)
}
