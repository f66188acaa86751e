//! `tgrasp`: the front door. `tgrasp run` starts the pipeline's processes from
//! `configs/pipeline.toml` in dependency order (each must print `ready`), prefixes their logs
//! with their name, restarts a crashed one per its policy, and on SIGINT/SIGTERM stops them
//! all (SIGTERM, grace period, SIGKILL), removes the pipeline's shared-memory files and exits 0.

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use config::{PipelineConfig, Restart};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

#[derive(Parser, Debug)]
#[command(name = "tgrasp", about = "Runs the tactile-grasp pipeline")]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand, Debug)]
enum Cmd {
    /// Start the pipeline and supervise it until SIGINT or SIGTERM.
    Run {
        /// The pipeline config.
        #[arg(long, default_value = "configs/pipeline.toml")]
        config: PathBuf,
    },
}

/// Where a process's binary is: a path as given, or a name beside this launcher.
fn find_binary(binary: &str) -> Result<PathBuf> {
    let path = if binary.contains('/') {
        PathBuf::from(binary)
    } else {
        std::env::current_exe()?.with_file_name(binary)
    };
    if !path.is_file() {
        bail!(
            "binary {binary:?} not found (looked for {}); build the workspace first",
            path.display()
        );
    }
    Ok(path)
}

struct Running {
    name: String,
    child: Child,
    restarts: u32,
}

/// Starts one process, forwards its stderr with a `[name]` prefix, waits for `ready`.
fn start(
    name: &str,
    exe: &Path,
    args: &[String],
    prefix: &str,
    timeout: Duration,
) -> Result<Child> {
    let mut child = Command::new(exe)
        .args(args)
        .args(["--prefix", prefix])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .with_context(|| format!("starting {name} ({})", exe.display()))?;
    if let Some(err) = child.stderr.take() {
        let tag = name.to_string();
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("[{tag}] {line}");
            }
        });
    }
    let out = child.stdout.take().context("no stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    let tag = name.to_string();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(out).lines().map_while(Result::ok);
        let first = lines.next();
        let _ = tx.send(first);
        for line in lines {
            println!("[{tag}] {line}");
        }
    });
    match rx.recv_timeout(timeout) {
        Ok(Some(line)) if line.trim() == "ready" => Ok(child),
        other => {
            let _ = child.kill();
            let _ = child.wait();
            bail!("{name} did not get ready within {timeout:?} ({other:?})")
        }
    }
}

fn stop_all(running: &mut [Running], grace: Duration) {
    for r in running.iter().rev() {
        let _ = Command::new("kill")
            .args(["-TERM", &r.child.id().to_string()])
            .status();
    }
    let until = Instant::now() + grace;
    for r in running.iter_mut().rev() {
        loop {
            match r.child.try_wait() {
                Ok(Some(_)) | Err(_) => break,
                Ok(None) if Instant::now() >= until => {
                    eprintln!("tgrasp: {} did not stop in {grace:?}: SIGKILL", r.name);
                    let _ = r.child.kill();
                    let _ = r.child.wait();
                    break;
                }
                Ok(None) => std::thread::sleep(Duration::from_millis(20)),
            }
        }
    }
}

fn run(config_path: &Path) -> Result<()> {
    let config = PipelineConfig::load(config_path)?;
    let order = config
        .start_order()
        .map_err(|c| anyhow::anyhow!("dependency cycle {}", c.join(" -> ")))?;
    // Every binary is checked before anything starts.
    let binaries: Vec<(String, PathBuf)> = order
        .iter()
        .map(|n| find_binary(&config.processes[n].binary).map(|b| (n.clone(), b)))
        .collect::<Result<_>>()
        .with_context(|| format!("config {}", config_path.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&stop))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&stop))?;
    let shm = Path::new("/dev/shm");
    let stale = ipc::remove_pipeline_files(shm, &config.prefix)?;
    if !stale.is_empty() {
        eprintln!(
            "tgrasp: removed {} stale shared-memory files of prefix {}",
            stale.len(),
            config.prefix
        );
    }
    let timeout = Duration::from_secs_f64(config.ready_timeout_s);
    let mut running: Vec<Running> = Vec::new();
    for (name, exe) in &binaries {
        match start(
            name,
            exe,
            &config.processes[name].args,
            &config.prefix,
            timeout,
        ) {
            Ok(child) => running.push(Running {
                name: name.clone(),
                child,
                restarts: 0,
            }),
            Err(e) => {
                stop_all(&mut running, Duration::from_secs_f64(config.stop_grace_s));
                return Err(e);
            }
        }
    }
    println!("pipeline ready");
    let result = supervise(&config, &binaries, &mut running, &stop, timeout);
    stop_all(&mut running, Duration::from_secs_f64(config.stop_grace_s));
    ipc::remove_pipeline_files(shm, &config.prefix)?;
    result
}

/// Waits for a signal; restarts a process that exits, per its policy.
fn supervise(
    config: &PipelineConfig,
    binaries: &[(String, PathBuf)],
    running: &mut [Running],
    stop: &AtomicBool,
    timeout: Duration,
) -> Result<()> {
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
        for r in running.iter_mut() {
            let Some(status) = r.child.try_wait()? else {
                continue;
            };
            let name = r.name.clone();
            let policy = config.processes[&name].restart;
            let restarts = r.restarts;
            match policy {
                Restart::OnFailure { max, backoff_ms } if restarts < max => {
                    let wait =
                        Duration::from_millis(backoff_ms.saturating_mul(1 << restarts.min(16)));
                    eprintln!(
                        "tgrasp: {name} exited ({status}); restart {} of {max} in {wait:?}",
                        restarts + 1
                    );
                    std::thread::sleep(wait);
                    let exe = &binaries
                        .iter()
                        .find(|(n, _)| *n == name)
                        .context("binary")?
                        .1;
                    r.child = start(
                        &name,
                        exe,
                        &config.processes[&name].args,
                        &config.prefix,
                        timeout,
                    )?;
                    r.restarts += 1;
                }
                _ => bail!("{name} exited ({status}) and its restart policy is spent"),
            }
        }
    }
    Ok(())
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Cmd::Run { config } => run(&config),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
