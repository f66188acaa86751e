//! What every pipeline process's `main` does: log to stderr (level from `RUST_LOG`, default
//! info; colours only on a terminal), run, and turn an error into one line and exit code 1;
//! the arguments every pipeline process takes; finding the pipeline's binaries and, under
//! `cargo run`, bringing them up to date (`build`). Apart from `ipc` so that the message
//! crate needs neither clap, nor a log subscriber, nor cargo.

pub mod build;

use std::io::IsTerminal;
use std::path::PathBuf;

/// The command-line arguments every pipeline process takes (the launcher passes them).
#[derive(clap::Args, Clone, Debug)]
pub struct ServiceArgs {
    /// Prefix of the pipeline's service names and shared-memory files.
    #[arg(long, default_value = "tgrasp")]
    pub prefix: String,
    /// How the process waits for messages: block (sleep until notified), busy-poll (never
    /// sleep: lowest latency, a whole core), or spin-then-block:<microseconds> (poll that
    /// long after the last message, then block).
    #[arg(long, default_value = "block")]
    pub idle: ipc::IdleStrategy,
}

/// Set by the launcher for its children, whose stderr is a pipe to it: `1` when the
/// launcher's own stderr is a terminal (colour the log), `0` when not (plain text).
pub const LOG_ANSI_ENV: &str = "TGRASP_LOG_ANSI";

/// Whether this process's log gets ANSI colours: as the launcher says, else when stderr is a
/// terminal.
pub fn log_ansi() -> bool {
    match std::env::var(LOG_ANSI_ENV).as_deref() {
        Ok("1") => true,
        Ok("0") => false,
        _ => std::io::stderr().is_terminal(),
    }
}

/// Runs a process body under the common logging and exit-code rules. Signal handling is
/// installed first, before the body opens anything: SIGTERM or SIGINT at any point, even
/// before the service loop starts, ends the process with exit code 0 once the body sees it
/// (`serve` does) and has dropped its iceoryx2 ports, which removes their files.
pub fn main<E: std::fmt::Display>(
    name: &str,
    run: impl FnOnce() -> Result<(), E>,
) -> std::process::ExitCode {
    ipc::install_signal_handling();
    private_files();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(log_ansi())
        .init();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        // Asked to stop while starting (a receiver still opening, say): an orderly stop.
        Err(_) if ipc::stop_requested() => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// Makes every file this process creates private to the user (umask 077), as the launcher
/// does: shared memory, recordings, results. iceoryx2's management segment, which it
/// chmods world-writable whatever the umask, is fixed by `open_node`.
#[allow(unsafe_code)]
pub fn private_files() {
    // SAFETY: umask(2) only sets the process's file-creation mask.
    unsafe {
        libc::umask(0o077);
    }
}

/// For a one-shot command (`tgrasp-db inspect | head -3`): a closed stdout ends the process
/// quietly, as it ends any Unix tool, instead of Rust's ignored SIGPIPE turning the next
/// `println!` into a panic (exit 101). Not for the launcher, which must outlive its stdout to
/// stop its children (it drops what it cannot print instead).
#[allow(unsafe_code)]
pub fn end_quietly_on_broken_pipe() {
    // SAFETY: signal(2) with the default action; no handler runs.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// CPU time a process's main thread has run, from /proc/<pid>/schedstat (ns resolution; the
/// pipeline's processes are single-threaded). None when the process is gone.
pub fn cpu_time(pid: u32) -> Option<std::time::Duration> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(std::time::Duration::from_nanos(ns))
}

/// Why a pipeline binary cannot be found.
#[derive(Debug, thiserror::Error)]
pub enum ProcessError {
    /// The running executable's own path is unknown, so no binary beside it can be found.
    #[error("finding the running executable: {error}")]
    CurrentExe { error: std::io::Error },
    /// No file where the binary should be: build the workspace, or fix the path.
    #[error("binary {binary:?} not found (looked for {}); build the workspace first", .path.display())]
    NotFound { binary: String, path: PathBuf },
}

/// Where a pipeline binary is: a path as given, or a name beside the running executable.
pub fn sibling_binary(binary: &str) -> Result<PathBuf, ProcessError> {
    let path = if binary.contains('/') {
        PathBuf::from(binary)
    } else {
        std::env::current_exe()
            .map_err(|error| ProcessError::CurrentExe { error })?
            .with_file_name(binary)
    };
    if !path.is_file() {
        return Err(ProcessError::NotFound {
            binary: binary.to_string(),
            path,
        });
    }
    Ok(path)
}
