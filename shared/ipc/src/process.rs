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
