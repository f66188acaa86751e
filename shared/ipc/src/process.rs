//! What every pipeline process's `main` does: log to stderr (level from `RUST_LOG`, default
//! info), run, and turn an error into one line and exit code 1.

/// Runs a process body under the common logging and exit-code rules.
pub fn main<E: std::fmt::Display>(
    name: &str,
    run: impl FnOnce() -> Result<(), E>,
) -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

/// CPU time a process's main thread has run, from /proc/<pid>/schedstat (ns resolution; the
/// pipeline's processes are single-threaded). None when the process is gone.
pub fn cpu_time(pid: u32) -> Option<std::time::Duration> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/schedstat")).ok()?;
    let ns: u64 = text.split_whitespace().next()?.parse().ok()?;
    Some(std::time::Duration::from_nanos(ns))
}
