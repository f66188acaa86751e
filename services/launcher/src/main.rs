//! `tgrasp`: the front door. `tgrasp run` starts the pipeline's processes from
//! `configs/pipeline.toml` in dependency order (each must print `ready`), prefixes their logs
//! with their name, restarts a crashed one per its policy, and on SIGINT/SIGTERM stops them
//! all (SIGTERM, grace period, SIGKILL), removes the pipeline's shared-memory files and exits 0.

mod experiment;
mod tables;

use anyhow::{bail, Context, Result};
use clap::{Parser, Subcommand};
use config::{PipelineConfig, Restart, StabilityJudge};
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
    /// Run the paper's experiment through the pipeline: builds the database first if it is
    /// missing, then every object and pose error with and without adjustment; writes
    /// trials.jsonl (as it goes, with the trace of every attempt: an interrupted run resumes),
    /// table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json.
    Experiment {
        /// The experiment (objects, trials, seed). The pipeline's grasp_planner and
        /// hand_executor read the one named in their arguments in the pipeline config.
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
    },
}

/// Where a process's binary is: a path as given, or a name beside this launcher.
fn find_binary(binary: &str) -> Result<PathBuf> {
    Ok(ipc::process::sibling_binary(binary)?)
}

/// Builds the pipeline's binaries that are missing (under `cargo run` only).
fn build_missing_binaries(config: &PipelineConfig) -> Result<()> {
    Ok(ipc::process::build_missing_binaries(
        config.processes.values().map(|p| p.binary.as_str()),
    )?)
}

struct Running {
    name: String,
    child: Child,
    restarts: u32,
}

/// Starts one process, forwards its stderr with a `[name]` prefix, waits for `ready`.
fn start(name: &str, exe: &Path, config: &PipelineConfig, timeout: Duration) -> Result<Child> {
    let process = &config.processes[name];
    let prefix = &config.prefix;
    let mut child = Command::new(exe)
        .args(&process.args)
        .args(judge_args(config, name))
        .args(["--prefix", prefix, "--idle", &process.idle.to_arg()])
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
        let bar = indicatif::ProgressBar::new((plan.primitives + plan.novel) as u64);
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

fn experiment(config: &Path, pipeline: &Path, db_config: &Path, out: &Path) -> Result<()> {
    let experiment = config::ExperimentConfig::load(config)?;
    let pipeline_config = PipelineConfig::load(pipeline)?;
    if let Some(db) = database_path(&pipeline_config) {
        // Missing, or written by an older build (the format changed since): build it anew.
        let outdated = matches!(
            experience::ExperienceDb::open(&db),
            Err(experience::file::DbError::OlderVersion { .. })
        );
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
    run_with(pipeline, &mut |prefix| {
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
    tables::write_table1(driver.results(), driver.config(), out)?;
    tables::write_breakdown(driver.results(), driver.config(), out)?;
    eprintln!(
        "tgrasp: wrote {}/table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json and trials.jsonl",
        out.display()
    );
    Ok(())
}

fn run(config_path: &Path) -> Result<()> {
    run_with(config_path, &mut |_| Ok(false))
}

/// Starts the pipeline, calls `job` (with the prefix) on every supervision round until it
/// says it is done or a signal comes, then stops everything.
fn run_with(config_path: &Path, job: &mut dyn FnMut(&str) -> Result<bool>) -> Result<()> {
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
        match start(name, exe, &config, timeout) {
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
    let result = supervise(&config, &binaries, &mut running, &stop, timeout, job);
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
    job: &mut dyn FnMut(&str) -> Result<bool>,
) -> Result<()> {
    while !stop.load(Ordering::Relaxed) {
        std::thread::sleep(Duration::from_millis(50));
        if job(&config.prefix)? {
            return Ok(());
        }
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
                    r.child = start(&name, exe, config, timeout)?;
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
        Cmd::Experiment {
            config,
            pipeline,
            db_config,
            out,
        } => experiment(&config, &pipeline, &db_config, &out),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
