//! The supervisor: starts the pipeline's processes in dependency order (each must print
//! `ready`), prefixes their logs with their name, restarts a crashed one per its policy, and
//! stops them all (SIGTERM, grace period, SIGKILL) and removes the pipeline's shared memory
//! on every way out.

use crate::stdout::say;
pub use crate::RunOptions;
use crate::{lifetime, record, status};
use anyhow::{bail, Context, Result};
use config::{PipelineConfig, Restart, StabilityJudge};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, IsTerminal};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Where a process's binary is: a path as given, or a name beside this launcher.
pub(crate) fn find_binary(binary: &str) -> Result<PathBuf> {
    Ok(pipeline_process::sibling_binary(binary)?)
}

/// The pipeline to start here: the whole of it, or with `--host` that host's share and its
/// bridge (`config::hosts`).
pub(crate) fn host_share(config: PipelineConfig, host: Option<&str>) -> Result<PipelineConfig> {
    let Some(host) = host else {
        return Ok(config);
    };
    match config.for_host(host) {
        Some(share) => Ok(share),
        None if config.hosts.is_empty() => {
            bail!("--host {host}: the pipeline names no hosts (add [hosts.{host}] tables)")
        }
        None => bail!(
            "--host {host}: no such host; the pipeline's hosts are {}",
            config.hosts.keys().cloned().collect::<Vec<_>>().join(", ")
        ),
    }
}

/// Brings the pipeline's binaries up to date (under `cargo run` only).
pub(crate) fn build_missing_binaries(config: &PipelineConfig) -> Result<()> {
    Ok(pipeline_process::build::build_pipeline_binaries(
        env!("CARGO_PKG_NAME"),
        config.processes.values().map(|p| p.binary.as_str()),
    )?)
}

pub(crate) struct Running {
    pub(crate) name: String,
    pub(crate) child: Child,
    pub(crate) restarts: u32,
}

/// The threads that forward the children's stderr: joined once the children are gone, so
/// that their last lines (the counters they log when stopping) are not lost.
static LOG_THREADS: std::sync::Mutex<Vec<std::thread::JoinHandle<()>>> =
    std::sync::Mutex::new(Vec::new());

/// Starts one process, forwards its stderr with a `[name]` prefix, waits for `ready`.
pub(crate) fn start(
    name: &str,
    exe: &Path,
    config: &PipelineConfig,
    run: &RunOptions,
    prefix: &str,
    timeout: Duration,
) -> Result<Child> {
    let process = &config.processes[name];
    let mut command = Command::new(exe);
    command
        .args(&process.args)
        .args(judge_args(config, name))
        .args(["--prefix", prefix, "--idle", &process.idle.to_arg()]);
    if process.reads_experiment {
        command.arg("--experiment").arg(&run.experiment);
    }
    // Their stderr is a pipe to us: they colour their logs when ours goes to a terminal.
    command.env(
        pipeline_process::LOG_ANSI_ENV,
        if std::io::stderr().is_terminal() {
            "1"
        } else {
            "0"
        },
    );
    command.stdout(Stdio::piped()).stderr(Stdio::piped());
    lifetime::bind_to_launcher(&mut command);
    let mut child = command
        .spawn()
        .with_context(|| format!("starting {name} ({})", exe.display()))?;
    // The last line it wrote to stderr, for the error when it never gets ready.
    let last_words = Arc::new(std::sync::Mutex::new(String::new()));
    let stderr_thread = child.stderr.take().map(|err| {
        let tag = name.to_string();
        let last = Arc::clone(&last_words);
        std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("[{tag}] {line}");
                if let Ok(mut l) = last.lock() {
                    l.clone_from(&line);
                }
            }
        })
    });
    let out = child.stdout.take().context("no stdout")?;
    let (tx, rx) = std::sync::mpsc::channel();
    let tag = name.to_string();
    std::thread::spawn(move || {
        let mut lines = BufReader::new(out).lines().map_while(Result::ok);
        let first = lines.next();
        let _ = tx.send(first);
        for line in lines {
            say!("[{tag}] {line}");
        }
    });
    let first = rx.recv_timeout(timeout);
    if matches!(&first, Ok(Some(line)) if line.trim() == "ready") {
        if let (Some(t), Ok(mut threads)) = (stderr_thread, LOG_THREADS.lock()) {
            threads.push(t);
        }
        return Ok(child);
    }
    // What went wrong, in the child's own words: its exit status and last stderr line.
    // Its stdout closed: it is exiting; give it a moment to, so its status is its own and
    // not our kill's.
    let mut exited = None;
    if matches!(first, Ok(None)) {
        let until = Instant::now() + Duration::from_secs(2);
        while exited.is_none() && Instant::now() < until {
            exited = child.try_wait().ok().flatten();
            if exited.is_none() {
                std::thread::sleep(Duration::from_millis(10));
            }
        }
    }
    let _ = child.kill();
    let status = child.wait();
    if let Some(t) = stderr_thread {
        let _ = t.join();
    }
    let last = last_words.lock().map(|l| l.clone()).unwrap_or_default();
    let said = if last.is_empty() {
        String::new()
    } else {
        format!("; its last words: {last}")
    };
    match first {
        Ok(Some(line)) => bail!("{name} printed {line:?} instead of \"ready\"{said}"),
        Ok(None) => bail!(
            "{name} exited ({}) before it was ready{said}",
            exited
                .map(|s| s.to_string())
                .or_else(|| status.ok().map(|s| s.to_string()))
                .unwrap_or_else(|| "status unknown".into())
        ),
        Err(_) => bail!("{name} did not get ready within {timeout:?}{said}"),
    }
}

pub(crate) fn stop_all(running: &mut [Running], grace: Duration) {
    for r in running.iter().rev() {
        lifetime::terminate(r.child.id());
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

/// The stability process's judge from the pipeline config (`stability`, `stability_model`);
/// nothing for the other processes.
fn judge_args(config: &PipelineConfig, name: &str) -> Vec<String> {
    if name != "stability" {
        return Vec::new();
    }
    let mut args = vec!["--judge".to_string(), config.stability.to_arg().to_string()];
    if config.stability == StabilityJudge::Classifier {
        args.push("--model".into());
        args.push(config.stability_model.display().to_string());
    }
    args
}

/// The running children and what stopping them takes. Dropping it stops them (SIGTERM,
/// grace, SIGKILL) and removes the pipeline's shared memory: on every way out of `run_with`,
/// an error or a panic included.
struct Pipeline {
    running: Vec<Running>,
    grace: Duration,
    prefix: String,
    /// The launcher's own node: it creates the management segment before any child starts,
    /// so that the launcher can make it private.
    node: Option<iceoryx2::node::Node<ipc::Transport>>,
    /// The claim on the prefix: let go last, once the files are removed.
    _lock: ipc::PrefixLock,
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        stop_all(&mut self.running, self.grace);
        // Every child is reaped: its stderr is closed, so each forwarding thread ends soon.
        let threads = LOG_THREADS
            .lock()
            .map(|mut t| std::mem::take(&mut *t))
            .unwrap_or_default();
        for t in threads {
            let _ = t.join();
        }
        self.node = None;
        if let Err(e) = ipc::remove_pipeline_files(Path::new("/dev/shm"), &self.prefix) {
            eprintln!("tgrasp: removing the shared memory of {}: {e}", self.prefix);
        }
    }
}

/// Starts the pipeline, calls `job` (with the prefix) on every supervision round until it
/// says it is done or a signal comes, then stops everything.
pub fn run_with(
    config_path: &Path,
    options: &RunOptions,
    job: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<()> {
    let config = host_share(PipelineConfig::load(config_path)?, options.host.as_deref())
        .with_context(|| format!("config {}", config_path.display()))?;
    let order = config.start_order()?;
    // Every binary is checked before anything starts.
    build_missing_binaries(&config)?;
    let binaries: Vec<(String, PathBuf)> = order
        .iter()
        .map(|n| find_binary(&config.processes[n].binary).map(|b| (n.clone(), b)))
        .collect::<Result<_>>()
        .with_context(|| format!("config {}", config_path.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&stop))?;
    signal_hook::flag::register(signal_hook::consts::SIGINT, Arc::clone(&stop))?;
    // Files of a pipeline that died (nodes whose process is gone) are removed; a live
    // pipeline of this prefix is an error, and other prefixes' files are never touched.
    let ipc::Claim { lock, cleanup } = ipc::claim_pipeline(&config.prefix)?;
    if cleanup.dead_nodes > 0 || !cleanup.files.is_empty() {
        eprintln!(
            "tgrasp: cleaned up after a pipeline {} that died: {} dead nodes, {} files",
            config.prefix,
            cleanup.dead_nodes,
            cleanup.files.len()
        );
    }
    // Dropped on every way out (an error or a panic included): the children are stopped and
    // the shared memory removed.
    let mut pipeline = Pipeline {
        running: Vec::new(),
        grace: Duration::from_secs_f64(config.stop_grace_s),
        prefix: config.prefix.clone(),
        node: Some(ipc::open_node(&config.prefix)?.0),
        _lock: lock,
    };
    ipc::make_files_private(Path::new("/dev/shm"), &config.prefix)?;
    let starter = Starter {
        config: &config,
        options,
        binaries: &binaries,
        timeout: Duration::from_secs_f64(config.ready_timeout_s),
    };
    let mut status = status::StatusFile::new(&config.prefix, config_path);
    status.update("starting", &running_view(&[]), &BTreeMap::new());
    for (name, _) in &binaries {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let child = starter.start(name)?;
        pipeline.running.push(Running {
            name: name.clone(),
            child,
            restarts: 0,
        });
        status.update(
            "starting",
            &running_view(&pipeline.running),
            &BTreeMap::new(),
        );
    }
    // Watching every service before the job sends anything: the counts of `tgrasp status`,
    // and the recording when asked for.
    let watcher = record::Watcher::start(&config.prefix, options)?;
    say!("pipeline ready");
    let result = supervise(
        &starter,
        &mut pipeline.running,
        &stop,
        &mut |running: &[Running]| {
            status.update("running", &running_view(running), &watcher.counts())
        },
        job,
    );
    let counts = watcher.counts();
    status.update("stopping", &running_view(&pipeline.running), &counts);
    // The watcher first: it takes what is still queued while the senders are there.
    let recorded = watcher.stop();
    drop(pipeline);
    status.update("stopped", &[], &counts);
    result?;
    recorded
}

/// What the status file says of each process.
fn running_view(running: &[Running]) -> Vec<status::ProcessView> {
    running
        .iter()
        .map(|r| status::ProcessView {
            name: r.name.clone(),
            pid: r.child.id(),
            restarts: r.restarts,
        })
        .collect()
}

/// What the supervisor does about a process that exited while no stop was asked for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum OnExit {
    /// Start it again after this wait (the policy's backoff, doubled at each restart).
    Restart { after: Duration },
    /// Stop the pipeline: the process may not be restarted (any more).
    GiveUp,
}

/// The decision for a process under `policy` that has been restarted `restarts` times.
pub(crate) fn on_exit(policy: Restart, restarts: u32) -> OnExit {
    match policy {
        Restart::OnFailure { max, backoff_ms } if restarts < max => OnExit::Restart {
            after: Duration::from_millis(backoff_ms.saturating_mul(1 << restarts.min(16))),
        },
        _ => OnExit::GiveUp,
    }
}

/// What starting (and restarting) a process of this pipeline takes.
struct Starter<'a> {
    config: &'a PipelineConfig,
    options: &'a RunOptions,
    binaries: &'a [(String, PathBuf)],
    timeout: Duration,
}

impl Starter<'_> {
    fn start(&self, name: &str) -> Result<Child> {
        let exe = &self
            .binaries
            .iter()
            .find(|(n, _)| n == name)
            .with_context(|| format!("no binary for {name}"))?
            .1;
        start(
            name,
            exe,
            self.config,
            self.options,
            &self.config.prefix,
            self.timeout,
        )
    }
}

/// Waits for a signal; restarts a process that exits, per its policy; reports each round
/// to `round` (the status file).
fn supervise(
    starter: &Starter,
    running: &mut [Running],
    stop: &AtomicBool,
    round: &mut dyn FnMut(&[Running]),
    job: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<()> {
    let config = starter.config;
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
        round(running);
        if job(&config.prefix)? {
            return Ok(());
        }
        for r in running.iter_mut() {
            let Some(status) = r.child.try_wait()? else {
                continue;
            };
            // A child that ended because a stop was asked for (the launcher's own SIGTERM
            // or SIGINT reached the child too, say) is not restarted.
            if stop.load(Ordering::Relaxed) {
                return Ok(());
            }
            let name = r.name.clone();
            match on_exit(config.processes[&name].restart, r.restarts) {
                OnExit::Restart { after } => {
                    let max = match config.processes[&name].restart {
                        Restart::OnFailure { max, .. } => max,
                        Restart::Never => 0,
                    };
                    eprintln!(
                        "tgrasp: {name} exited ({status}); restart {} of {max} in {after:?}",
                        r.restarts + 1
                    );
                    std::thread::sleep(after);
                    r.child = starter.start(&name)?;
                    r.restarts += 1;
                }
                OnExit::GiveUp => bail!("{name} exited ({status}) and its restart policy is spent"),
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failing_process_is_restarted_with_a_doubling_backoff_until_its_policy_is_spent() {
        let policy = Restart::OnFailure {
            max: 3,
            backoff_ms: 100,
        };
        let waits: Vec<OnExit> = (0..4).map(|restarts| on_exit(policy, restarts)).collect();
        let after = |ms| OnExit::Restart {
            after: Duration::from_millis(ms),
        };
        assert_eq!(waits, [after(100), after(200), after(400), OnExit::GiveUp]);
    }

    #[test]
    fn a_process_that_may_never_restart_stops_the_pipeline_at_its_first_exit() {
        assert_eq!(on_exit(Restart::Never, 0), OnExit::GiveUp);
        // No budget at all: the first exit is the last.
        let none = Restart::OnFailure {
            max: 0,
            backoff_ms: 100,
        };
        assert_eq!(on_exit(none, 0), OnExit::GiveUp);
    }

    #[test]
    fn the_backoff_stops_doubling_after_sixteen_restarts_and_never_overflows() {
        let policy = Restart::OnFailure {
            max: u32::MAX,
            backoff_ms: u64::MAX / 2,
        };
        let capped = on_exit(policy, 40);
        assert_eq!(
            capped,
            OnExit::Restart {
                after: Duration::from_millis(u64::MAX)
            }
        );
        let small = Restart::OnFailure {
            max: u32::MAX,
            backoff_ms: 1,
        };
        assert_eq!(
            on_exit(small, 40),
            OnExit::Restart {
                after: Duration::from_millis(1 << 16)
            }
        );
    }

    #[test]
    fn the_shipped_pipeline_starts_every_process_after_those_it_depends_on() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/pipeline.toml");
        let config = PipelineConfig::load(&path).unwrap();
        let order = config.start_order().unwrap();
        assert_eq!(order.len(), config.processes.len());
        for (at, name) in order.iter().enumerate() {
            for needed in &config.processes[name].depends_on {
                let before = order.iter().position(|n| n == needed).unwrap();
                assert!(before < at, "{name} starts before {needed}: {order:?}");
            }
        }
        // The hand executor drives trials: it comes last, once everything it talks to is up.
        assert_eq!(order.last().map(String::as_str), Some("hand_executor"));
    }
}
