//! The supervisor: starts the pipeline's processes in dependency order (each must print
//! `ready`), prefixes their logs with their name, restarts a crashed one per its policy, and
//! stops them all (SIGTERM, grace period, SIGKILL) and removes the pipeline's shared memory
//! on every way out.

use crate::stdout::say;
use crate::{build, lifetime, record, status};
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
    Ok(ipc::process::sibling_binary(binary)?)
}

/// Brings the pipeline's binaries up to date (under `cargo run` only).
pub(crate) fn build_missing_binaries(config: &PipelineConfig) -> Result<()> {
    build::build_pipeline_binaries(config.processes.values().map(|p| p.binary.as_str()))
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
        ipc::process::LOG_ANSI_ENV,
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

/// What a pipeline run is given besides its config.
#[derive(Debug, Clone)]
pub(crate) struct RunOptions {
    /// The experiment config, for the processes that read one.
    pub(crate) experiment: PathBuf,
    /// Record every message into this MCAP file.
    pub(crate) record: Option<PathBuf>,
}

/// Starts the pipeline, calls `job` (with the prefix) on every supervision round until it
/// says it is done or a signal comes, then stops everything.
pub(crate) fn run_with(
    config_path: &Path,
    options: &RunOptions,
    job: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<()> {
    let config = PipelineConfig::load(config_path)?;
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
    let timeout = Duration::from_secs_f64(config.ready_timeout_s);
    let mut status = status::StatusFile::new(&config.prefix, config_path);
    status.update("starting", &running_view(&[]), &BTreeMap::new());
    for (name, exe) in &binaries {
        if stop.load(Ordering::Relaxed) {
            return Ok(());
        }
        let child = start(name, exe, &config, options, &config.prefix, timeout)?;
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
        &config,
        options,
        &binaries,
        &mut pipeline.running,
        &stop,
        timeout,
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

/// Waits for a signal; restarts a process that exits, per its policy; reports each round
/// to `round` (the status file).
#[allow(clippy::too_many_arguments)]
fn supervise(
    config: &PipelineConfig,
    options: &RunOptions,
    binaries: &[(String, PathBuf)],
    running: &mut [Running],
    stop: &AtomicBool,
    timeout: Duration,
    round: &mut dyn FnMut(&[Running]),
    job: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<()> {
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
                    r.child = start(&name, exe, config, options, &config.prefix, timeout)?;
                    r.restarts += 1;
                }
                _ => bail!("{name} exited ({status}) and its restart policy is spent"),
            }
        }
    }
    Ok(())
}
