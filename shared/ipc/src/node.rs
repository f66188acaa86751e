//! iceoryx2 configuration of one pipeline: its files are named after the pipeline's prefix,
//! so that a pipeline (or a test) can find and clean up what is its own, and nothing else.
//!
//! The file prefix is `iox2_<n>-<prefix>_`, `n` the prefix's length: no pipeline's file
//! prefix is the start of another's (`iox2_3-qa4_` and `iox2_5-qa4_b_` differ at the length),
//! so the files of pipeline `qa4` are never mistaken for those of a running `qa4_b`.

use iceoryx2::prelude::{CallbackProgression, Config, FileName, SemanticString};
use std::path::Path;

/// The iceoryx2 transport the pipeline uses: inter-process shared memory.
pub type Transport = iceoryx2::service::ipc::Service;

/// A process's iceoryx2 node on the pipeline's transport.
pub type PipelineNode = iceoryx2::node::Node<Transport>;

/// A pipeline prefix that iceoryx2 cannot use for its files.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PipelineConfigError {
    /// `iox2_<n>-<prefix>_` is not a valid file name: use a shorter prefix of letters,
    /// digits, '_', '-' or '.'.
    #[error("iceoryx2 file prefix {name:?}: {why}; use a short prefix of letters, digits, '_', '-' or '.'")]
    FilePrefix { name: String, why: String },
}

/// The start of every file name of pipeline `prefix`. A host's share (`name@host`) has files
/// of its own: no plain prefix holds an `@`.
pub fn file_prefix(prefix: &str) -> String {
    format!("iox2_{}-{prefix}_", prefix.len())
}

/// An iceoryx2 config whose files all start with [`file_prefix`].
pub fn pipeline_config(prefix: &str) -> Result<Config, PipelineConfigError> {
    let mut config = Config::default();
    let name = file_prefix(prefix);
    config.global.prefix =
        FileName::new(name.as_bytes()).map_err(|e| PipelineConfigError::FilePrefix {
            why: format!("{e:?}"),
            name,
        })?;
    // What a service gets when another process opens it: the bridge between hosts mirrors a
    // remote service with these defaults, and every receiver asks for QUEUE_DEPTH.
    config.defaults.publish_subscribe.subscriber_max_buffer_size = crate::QUEUE_DEPTH;
    Ok(config)
}

/// Why the shared memory of a pipeline cannot be claimed.
#[derive(Debug, thiserror::Error)]
pub enum ClaimError {
    #[error("pipeline {prefix}: {bad}")]
    Config {
        prefix: String,
        bad: PipelineConfigError,
    },
    /// Another pipeline of the same prefix runs: its files are not ours to remove.
    #[error("pipeline {prefix} is already running ({alive} live iceoryx2 nodes): stop it, or use another prefix")]
    InUse { prefix: String, alive: usize },
    /// Another launcher holds the prefix's lock (it may still be starting).
    #[error("pipeline {prefix} is already claimed by another launcher (lock {path}): stop it, or use another prefix")]
    Locked { prefix: String, path: String },
    #[error("pipeline {prefix}: lock {path}: {error}")]
    Lock {
        prefix: String,
        path: String,
        error: std::io::Error,
    },
    #[error("pipeline {prefix}: listing its iceoryx2 nodes: {why}")]
    List { prefix: String, why: String },
    #[error("pipeline {prefix}: removing its stale files: {error}")]
    Remove {
        prefix: String,
        error: std::io::Error,
    },
}

/// What the start-up cleanup found and removed.
#[derive(Debug, Default, Clone, PartialEq, Eq)]
pub struct Cleanup {
    /// Dead nodes of this pipeline whose resources iceoryx2 removed.
    pub dead_nodes: usize,
    /// Files of this pipeline left after that (no live node holds them), removed.
    pub files: Vec<String>,
}

/// The lock file of pipeline `prefix` in `dir`. Its name does not start with
/// [`file_prefix`], so the cleanup of the pipeline's files never removes it.
pub fn lock_path(dir: &Path, prefix: &str) -> std::path::PathBuf {
    dir.join(format!("tgrasp_{}-{prefix}.lock", prefix.len()))
}

/// The claim on a pipeline prefix, held for the launcher's life: an exclusive advisory lock
/// (flock) on [`lock_path`]. The kernel drops it when the process ends however it ends, so
/// a launcher killed with SIGKILL leaves no stale claim.
#[derive(Debug)]
pub struct PrefixLock {
    path: std::path::PathBuf,
    file: std::fs::File,
}

impl PrefixLock {
    /// Takes the lock, or says who has it. Never waits.
    pub fn take(dir: &Path, prefix: &str) -> Result<PrefixLock, ClaimError> {
        let path = lock_path(dir, prefix);
        let err = |error| ClaimError::Lock {
            prefix: prefix.to_string(),
            path: path.display().to_string(),
            error,
        };
        // The holder removes the file before it lets go, so a file we locked may already be
        // unlinked: then it is no claim at all, and we try again on the new file.
        for _ in 0..16 {
            let file = std::fs::OpenOptions::new()
                .create(true)
                .truncate(false)
                .write(true)
                .open(&path)
                .map_err(err)?;
            match file.try_lock() {
                Ok(()) => {}
                Err(std::fs::TryLockError::WouldBlock) => {
                    return Err(ClaimError::Locked {
                        prefix: prefix.to_string(),
                        path: path.display().to_string(),
                    })
                }
                Err(std::fs::TryLockError::Error(e)) => return Err(err(e)),
            }
            use std::os::unix::fs::MetadataExt;
            let held = file.metadata().map_err(err)?;
            match std::fs::metadata(&path) {
                Ok(now) if now.ino() == held.ino() && now.dev() == held.dev() => {
                    return Ok(PrefixLock { path, file })
                }
                _ => continue,
            }
        }
        Err(ClaimError::Locked {
            prefix: prefix.to_string(),
            path: path.display().to_string(),
        })
    }
}

impl Drop for PrefixLock {
    fn drop(&mut self) {
        // Unlinked while still locked: whoever opened it meanwhile sees it is gone.
        let _ = std::fs::remove_file(&self.path);
        let _ = self.file.unlock();
    }
}

/// A claimed pipeline: the lock on its prefix (hold it as long as the pipeline runs) and
/// what the start-up cleanup removed.
#[derive(Debug)]
pub struct Claim {
    pub lock: PrefixLock,
    pub cleanup: Cleanup,
}

/// Claims pipeline `prefix`: takes its lock (refused when another launcher holds it, even
/// one still starting), refuses when any node of exactly this prefix is alive (a pipeline
/// started without the lock), removes the resources of its dead nodes with iceoryx2's own
/// dead-node cleanup, then the files of this prefix that no node holds any more (iceoryx2
/// keeps its management segment after the last node). Never touches another prefix's files.
pub fn claim_pipeline(prefix: &str) -> Result<Claim, ClaimError> {
    // A prefix iceoryx2 cannot use is refused before its lock file is named after it.
    pipeline_config(prefix).map_err(|bad| ClaimError::Config {
        prefix: prefix.to_string(),
        bad,
    })?;
    let lock = PrefixLock::take(Path::new("/dev/shm"), prefix)?;
    let (alive, dead) = node_states(prefix)?;
    if alive > 0 {
        return Err(ClaimError::InUse {
            prefix: prefix.to_string(),
            alive,
        });
    }
    let mut cleanup = Cleanup {
        dead_nodes: 0,
        files: Vec::new(),
    };
    for view in dead {
        if view
            .blocking_remove_stale_resources(std::time::Duration::from_secs(1))
            .is_ok()
        {
            cleanup.dead_nodes += 1;
        }
    }
    let remove = |dir: &Path| -> Result<Vec<String>, ClaimError> {
        remove_pipeline_files(dir, prefix).map_err(|error| ClaimError::Remove {
            prefix: prefix.to_string(),
            error,
        })
    };
    cleanup.files = remove(Path::new("/dev/shm"))?;
    Ok(Claim { lock, cleanup })
}

/// Live iceoryx2 nodes of pipeline `prefix` (0: no pipeline runs there).
pub fn live_nodes(prefix: &str) -> Result<usize, ClaimError> {
    node_states(prefix).map(|(alive, _)| alive)
}

/// The iceoryx2 nodes of pipeline `prefix`: how many are alive, and the dead ones.
fn node_states(
    prefix: &str,
) -> Result<(usize, Vec<iceoryx2::node::DeadNodeView<Transport>>), ClaimError> {
    let config = pipeline_config(prefix).map_err(|bad| ClaimError::Config {
        prefix: prefix.to_string(),
        bad,
    })?;
    let mut alive = 0usize;
    let mut dead = Vec::new();
    iceoryx2::node::Node::<Transport>::list(&config, |state| {
        use iceoryx2::node::NodeState;
        match state {
            NodeState::Alive(_) => alive += 1,
            NodeState::Dead(view) => dead.push(view),
            NodeState::Inaccessible(_) | NodeState::Undefined(_) => {}
        }
        CallbackProgression::Continue
    })
    .map_err(|e| ClaimError::List {
        prefix: prefix.to_string(),
        why: format!("{e:?}"),
    })?;
    Ok((alive, dead))
}

/// Makes the pipeline's shared-memory files readable and writable by their owner alone.
/// iceoryx2 0.10 creates its management segment (`..._global_mgmt...`) world-writable
/// (`enable_global_access(true)` in `node/global_management_segment.rs`, applied with a
/// chmod, so a umask does not help); every other file is created owner-only. The launcher
/// calls this once its own node exists, before any other process starts.
pub fn make_files_private(dir: &Path, prefix: &str) -> std::io::Result<FileNames> {
    use std::os::unix::fs::PermissionsExt;
    let mut changed = Vec::new();
    for name in leftover_files(dir, prefix) {
        let path = dir.join(&name);
        // A file removed meanwhile (a port of another process closing) needs nothing.
        let gone = |e: &std::io::Error| e.kind() == std::io::ErrorKind::NotFound;
        let mode = match std::fs::metadata(&path) {
            Ok(m) => m.permissions().mode(),
            Err(e) if gone(&e) => continue,
            Err(e) => return Err(e),
        };
        if mode & 0o077 != 0 {
            match std::fs::set_permissions(&path, std::fs::Permissions::from_mode(mode & 0o700)) {
                Ok(()) => changed.push(name),
                Err(e) if gone(&e) => {}
                Err(e) => return Err(e),
            }
        }
    }
    Ok(changed)
}

/// Shared-memory files of a pipeline left in `dir` (normally /dev/shm).
pub fn leftover_files(dir: &std::path::Path, prefix: &str) -> Vec<String> {
    let start = file_prefix(prefix);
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
