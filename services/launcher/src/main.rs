//! `tgrasp`: the front door. `tgrasp run` starts the pipeline's processes from
//! `configs/pipeline.toml` in dependency order (each must print `ready`), prefixes their logs
//! with their name, restarts a crashed one per its policy, and on SIGINT/SIGTERM stops them
//! all (SIGTERM, grace period, SIGKILL), removes the pipeline's shared-memory files and exits 0.

mod build;
mod experiment;
mod lifetime;
mod record;
mod replay;
mod status;
mod tables;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use config::{PipelineConfig, Restart, StabilityJudge};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader, IsTerminal};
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
        /// The experiment config, handed to the processes that read one (`reads_experiment`).
        #[arg(long, default_value = "configs/experiment.toml")]
        experiment: PathBuf,
        /// Also record every message of the pipeline into this MCAP file.
        #[arg(long)]
        record: Option<PathBuf>,
    },
    /// Run the paper's experiment through the pipeline: builds the database first if it is
    /// missing, then every object and pose error with and without adjustment; writes
    /// trials.jsonl (as it goes, with the trace of every attempt: an interrupted run resumes),
    /// table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json.
    Experiment {
        /// The experiment (objects, trials, seed), handed to every process that reads one
        /// (grasp_planner, hand_executor: `reads_experiment` in the pipeline config).
        #[arg(long, default_value = "configs/experiment.toml")]
        config: PathBuf,
        /// The pipeline config.
        #[arg(long, default_value = "configs/pipeline.toml")]
        pipeline: PathBuf,
        /// The database build config, used when the database is missing.
        #[arg(long, default_value = "configs/db.toml")]
        db_config: PathBuf,
        /// Where the results go.
        #[arg(long, default_value = "results")]
        out: PathBuf,
        /// Also record every message of the pipeline into this MCAP file (Foxglove opens it;
        /// `tgrasp replay` replays it).
        #[arg(long)]
        record: Option<PathBuf>,
        /// Pose errors per object instead of the config's `trials_per_object` (the README's
        /// headline table uses 100). The config run is then written to OUT/experiment.toml
        /// and handed to the processes from there.
        #[arg(long, value_name = "N")]
        trials_per_object: Option<usize>,
    },
    /// Record every message of a running pipeline into an MCAP file until SIGINT or SIGTERM.
    Record(record::RecordArgs),
    /// Republish a recording's tactile frames into stability and experience_query; with
    /// --check, compare every verdict and adjustment with the recorded ones.
    Replay(replay::ReplayArgs),
    /// The running pipeline's processes and message counts (from the launcher's status file).
    Status(status::StatusArgs),
}

/// Where a process's binary is: a path as given, or a name beside this launcher.
fn find_binary(binary: &str) -> Result<PathBuf> {
    Ok(ipc::process::sibling_binary(binary)?)
}

/// Brings the pipeline's binaries up to date (under `cargo run` only).
fn build_missing_binaries(config: &PipelineConfig) -> Result<()> {
    build::build_pipeline_binaries(config.processes.values().map(|p| p.binary.as_str()))
}

struct Running {
    name: String,
    child: Child,
    restarts: u32,
}

/// The threads that forward the children's stderr: joined once the children are gone, so
/// that their last lines (the counters they log when stopping) are not lost.
static LOG_THREADS: std::sync::Mutex<Vec<std::thread::JoinHandle<()>>> =
    std::sync::Mutex::new(Vec::new());

/// Starts one process, forwards its stderr with a `[name]` prefix, waits for `ready`.
fn start(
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
    if let Some(err) = child.stderr.take() {
        let tag = name.to_string();
        let thread = std::thread::spawn(move || {
            for line in BufReader::new(err).lines().map_while(Result::ok) {
                eprintln!("[{tag}] {line}");
            }
        });
        if let Ok(mut threads) = LOG_THREADS.lock() {
            threads.push(thread);
        }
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

/// Trains the stability classifier into `path` (generating its data set first when
/// `data/stability-train.bin` is missing), as `tgrasp-db train-stability` does.
fn train_stability_model(db_config: &Path, path: &Path) -> Result<()> {
    let data_path = Path::new(stability_train::DEFAULT_DATA);
    let data = if data_path.is_file() {
        stability_train::StabilityData::load(data_path)?
    } else {
        eprintln!(
            "tgrasp: {} is missing: generating {} (a few minutes)",
            path.display(),
            data_path.display()
        );
        let plan = stability_train::DataPlan {
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            ..Default::default()
        };
        let bar = indicatif::ProgressBar::new(plan.draws() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "stability data [{elapsed_precise}] {wide_bar} {pos}/{len} grasps (ETA {eta})",
            )
            .expect("a valid template"),
        );
        let data = stability_train::data::generate(
            &config::DbConfig::load(db_config)?,
            &plan,
            &|done, _| bar.set_position(done as u64),
        )?;
        bar.finish_and_clear();
        data.save(data_path)?;
        data
    };
    eprintln!("tgrasp: training {}", path.display());
    let (model, _) = stability_train::train(&data, &Default::default(), &|_| {})?;
    model.save(path)?;
    Ok(())
}

/// The database the pipeline's experience_query opens (its `--db` argument).
fn database_path(config: &PipelineConfig) -> Option<PathBuf> {
    let args = &config.processes.get("experience_query")?.args;
    let at = args.iter().position(|a| a == "--db")?;
    args.get(at + 1).map(PathBuf::from)
}

/// Builds the database from `db_config` into `path`, with a progress bar.
fn build_database(db_config: &Path, path: &Path) -> Result<()> {
    let config = config::DbConfig::load(db_config)?;
    let text = std::fs::read_to_string(db_config)?;
    eprintln!(
        "tgrasp: building {} from {}",
        path.display(),
        db_config.display()
    );
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let bar = indicatif::ProgressBar::new(1);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "database [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, ETA {eta})",
        )
        .expect("a valid template"),
    );
    let data = experience::build_reporting(
        &config,
        &text,
        threads,
        Duration::from_millis(200),
        |done, total| {
            bar.set_length(total.max(1) as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    experience::write_database(&data, path)?;
    Ok(())
}

/// The experiment config with `trials_per_object` replaced, checked as a file would be and
/// written to `out/experiment.toml`, whose path is returned.
fn override_trials(
    config: &Path,
    experiment: &mut config::ExperimentConfig,
    trials_per_object: usize,
    out: &Path,
) -> Result<PathBuf> {
    experiment.trials_per_object = trials_per_object;
    let text = toml::to_string(experiment)?;
    let written = out.join("experiment.toml");
    *experiment = config::ExperimentConfig::parse(&text, &written).with_context(|| {
        format!(
            "{} with --trials-per-object {trials_per_object}",
            config.display()
        )
    })?;
    std::fs::create_dir_all(out)?;
    let header = format!(
        "# {} with trials_per_object = {trials_per_object} (tgrasp experiment --trials-per-object)\n",
        config.display()
    );
    std::fs::write(&written, header + &text)
        .with_context(|| format!("writing {}", written.display()))?;
    Ok(written)
}

fn experiment(
    config: &Path,
    pipeline: &Path,
    db_config: &Path,
    out: &Path,
    record: Option<PathBuf>,
    trials_per_object: Option<usize>,
) -> Result<()> {
    let mut experiment = config::ExperimentConfig::load(config)?;
    let overridden;
    let config = match trials_per_object {
        Some(n) => {
            overridden = override_trials(config, &mut experiment, n, out)?;
            overridden.as_path()
        }
        None => config,
    };
    // Every object is loaded (and its grasp checked) before any process starts.
    let objects_dir = world::default_objects_dir();
    for (i, spec) in experiment.objects.iter().enumerate() {
        world::load_object(spec, &objects_dir)
            .and_then(|item| item.grasp(None).map(|_| ()))
            .with_context(|| format!("config {}: objects[{i}] = {spec:?}", config.display()))?;
    }
    let pipeline_config = PipelineConfig::load(pipeline)?;
    if let Some(db) = database_path(&pipeline_config) {
        // Missing, or written by an older build (the format changed since): build it anew.
        // Damaged: refused here, before anything starts (experience_query would refuse it).
        let opened = experience::ExperienceDb::open(&db);
        let outdated = matches!(opened, Err(experience::file::DbError::OlderVersion { .. }));
        match opened {
            Ok(_) | Err(experience::file::DbError::OlderVersion { .. }) => {}
            Err(experience::file::DbError::Io { source, .. })
                if source.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(e.into()),
        }
        if outdated {
            eprintln!(
                "tgrasp: {} has an older format: rebuilding it",
                db.display()
            );
        }
        if outdated || !db.is_file() {
            build_database(db_config, &db)?;
        }
    }
    if pipeline_config.stability == StabilityJudge::Classifier
        && !pipeline_config.stability_model.is_file()
    {
        train_stability_model(db_config, &pipeline_config.stability_model)?;
    }
    let mut driver: Option<experiment::Driver> = None;
    let bar = indicatif::ProgressBar::new(0);
    let options = RunOptions {
        experiment: config.to_path_buf(),
        record,
    };
    run_with(pipeline, &options, &mut |prefix| {
        let d = match driver.as_mut() {
            Some(d) => d,
            None => {
                let d = experiment::Driver::new(experiment.clone(), prefix, out)?;
                bar.set_length((experiment::plan(&experiment).len()) as u64);
                driver.insert(d)
            }
        };
        let done = d.step()?;
        bar.set_position(
            bar.length()
                .unwrap_or(0)
                .saturating_sub(d.remaining() as u64),
        );
        Ok(done)
    })?;
    bar.finish_and_clear();
    let driver = driver.context("the pipeline stopped before the experiment began")?;
    if driver.remaining() > 0 {
        eprintln!(
            "tgrasp: stopped with {} trials to go (run again to resume)",
            driver.remaining()
        );
    }
    let results = driver.results();
    tables::write_table1(&results, driver.config(), out)?;
    tables::write_breakdown(&results, driver.config(), out)?;
    eprintln!(
        "tgrasp: wrote {}/table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json and trials.jsonl",
        out.display()
    );
    Ok(())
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
struct RunOptions {
    /// The experiment config, for the processes that read one.
    experiment: PathBuf,
    /// Record every message into this MCAP file.
    record: Option<PathBuf>,
}

/// Starts the pipeline, calls `job` (with the prefix) on every supervision round until it
/// says it is done or a signal comes, then stops everything.
fn run_with(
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
    let cleanup = ipc::claim_pipeline(&config.prefix)?;
    if cleanup.dead_nodes > 0 || !cleanup.files.is_empty() {
        eprintln!(
            "tgrasp: cleaned up after a pipeline {} that died: {} dead nodes, {} files",
            config.prefix,
            cleanup.dead_nodes,
            cleanup.files.len()
        );
    }
    lifetime::private_files();
    // Dropped on every way out (an error or a panic included): the children are stopped and
    // the shared memory removed.
    let mut pipeline = Pipeline {
        running: Vec::new(),
        grace: Duration::from_secs_f64(config.stop_grace_s),
        prefix: config.prefix.clone(),
        node: Some(ipc::open_node(&config.prefix)?.0),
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
    println!("pipeline ready");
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

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    // Plain text when the log goes to a file or a pipe; the level from RUST_LOG.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let result = match cli.command {
        Cmd::Run {
            config,
            experiment,
            record,
        } => run_with(&config, &RunOptions { experiment, record }, &mut |_| {
            Ok(false)
        }),
        Cmd::Experiment {
            config,
            pipeline,
            db_config,
            out,
            record,
            trials_per_object,
        } => experiment(
            &config,
            &pipeline,
            &db_config,
            &out,
            record,
            trials_per_object,
        ),
        Cmd::Record(args) => record::record(&args),
        Cmd::Replay(args) => replay::replay(&args),
        Cmd::Status(args) => status::status(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
