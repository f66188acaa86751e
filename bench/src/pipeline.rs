//! The whole pipeline under each idle strategy, started by the launcher from
//! configs/pipeline.toml with every process's `idle` set to the strategy:
//! - idle CPU: the five processes up, no trial, each process's CPU over a window;
//! - throughput: trials per second of the experiment (fewer pose errors than the paper's).

use crate::report;
use anyhow::{bail, Context, Result};
use config::{Idle, PipelineConfig};
use serde::Serialize;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

fn strategies() -> [Idle; 3] {
    [
        Idle::Block,
        Idle::SpinThenBlock {
            spin_us: crate::hop::SPIN.as_micros() as u64,
        },
        Idle::BusyPoll,
    ]
}

/// A copy of the pipeline config with every process under `idle` and its own prefix, written
/// to a scratch file.
pub(crate) fn pipeline_with(base: &Path, idle: Idle, scratch: &Path) -> Result<(PathBuf, String)> {
    let mut config = PipelineConfig::load(base)?;
    let prefix = ipc::testing::unique_prefix("bench_pipeline");
    config.prefix = prefix.clone();
    for p in config.processes.values_mut() {
        p.idle = idle;
    }
    let path = scratch.join(format!("pipeline-{}.toml", idle.to_arg().replace(':', "-")));
    std::fs::write(&path, toml::to_string(&config)?)?;
    Ok((path, prefix))
}

/// The launcher binary beside this one.
pub(crate) fn launcher() -> Result<PathBuf> {
    Ok(pipeline_process::sibling_binary("tgrasp")?)
}

/// Child process ids of `pid` (the launcher's pipeline processes).
pub(crate) fn children(pid: u32) -> Vec<u32> {
    std::fs::read_to_string(format!("/proc/{pid}/task/{pid}/children"))
        .unwrap_or_default()
        .split_whitespace()
        .filter_map(|s| s.parse().ok())
        .collect()
}

/// The name of a process's program (its first argument's file name: /proc's `comm` stops
/// at 15 characters).
pub(crate) fn process_name(pid: u32) -> String {
    std::fs::read(format!("/proc/{pid}/cmdline"))
        .ok()
        .and_then(|c| {
            let first = c.split(|&b| b == 0).next()?;
            let name = std::path::Path::new(std::str::from_utf8(first).ok()?).file_name()?;
            Some(name.to_string_lossy().into_owned())
        })
        .unwrap_or_default()
}

fn stop(mut child: Child) -> Result<()> {
    Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()?;
    let status = child.wait()?;
    if !status.success() {
        bail!("the launcher exited with {status}");
    }
    Ok(())
}

#[derive(Serialize)]
struct ProcessCpu {
    process: String,
    /// Share of one core over the window.
    share: f64,
}

#[derive(Serialize)]
struct IdleResult {
    idle: String,
    window_s: f64,
    processes: Vec<ProcessCpu>,
    launcher_share: f64,
}

/// The pipeline up and idle under `idle`: each process's share of a core over `window`,
/// after `settle` (spin budgets run out).
fn idle_cpu(base: &Path, idle: Idle, scratch: &Path, window: Duration) -> Result<IdleResult> {
    let (config, _prefix) = pipeline_with(base, idle, scratch)?;
    let mut child = Command::new(launcher()?)
        .args(["run", "--config"])
        .arg(&config)
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()?;
    let out = child.stdout.take().context("launcher stdout")?;
    let mut lines = BufReader::new(out).lines();
    loop {
        match lines.next() {
            Some(Ok(l)) if l.trim() == "pipeline ready" => break,
            Some(Ok(_)) => continue,
            _ => {
                let _ = child.kill();
                bail!("the pipeline did not get ready under {}", idle.to_arg());
            }
        }
    }
    // Keep reading (and dropping) its output so it never blocks on a full pipe.
    std::thread::spawn(move || for _ in lines {});
    std::thread::sleep(Duration::from_millis(500));
    let pids = children(child.id());
    let before: Vec<Duration> = pids.iter().map(|&p| report::cpu_of(p)).collect();
    let launcher_before = report::cpu_of(child.id());
    let t0 = Instant::now();
    std::thread::sleep(window);
    let wall = t0.elapsed().as_secs_f64();
    let processes = pids
        .iter()
        .zip(&before)
        .map(|(&p, b)| ProcessCpu {
            process: process_name(p),
            share: (report::cpu_of(p) - *b).as_secs_f64() / wall,
        })
        .collect();
    let launcher_share = (report::cpu_of(child.id()) - launcher_before).as_secs_f64() / wall;
    stop(child)?;
    Ok(IdleResult {
        idle: idle.to_arg(),
        window_s: wall,
        processes,
        launcher_share,
    })
}

#[derive(Serialize)]
struct ThroughputResult {
    idle: String,
    trials: usize,
    seconds: f64,
    trials_per_second: f64,
}

/// The experiment (`trials_per_object` pose errors per object, with and without adjustment)
/// through the launched pipeline under `idle`.
fn throughput(
    base: &Path,
    experiment: &Path,
    idle: Idle,
    scratch: &Path,
    trials_per_object: usize,
) -> Result<ThroughputResult> {
    let (config, _prefix) = pipeline_with(base, idle, scratch)?;
    let mut exp = config::ExperimentConfig::load(experiment)?;
    exp.trials_per_object = trials_per_object;
    let exp_path = scratch.join("experiment.toml");
    std::fs::write(&exp_path, toml::to_string(&exp)?)?;
    let out = scratch.join(format!("results-{}", idle.to_arg().replace(':', "-")));
    let _ = std::fs::remove_dir_all(&out);
    let t0 = Instant::now();
    let status = Command::new(launcher()?)
        .args(["experiment", "--config"])
        .arg(&exp_path)
        .arg("--pipeline")
        .arg(&config)
        .arg("--out")
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()?;
    let seconds = t0.elapsed().as_secs_f64();
    if !status.success() {
        bail!("the experiment under {} failed ({status})", idle.to_arg());
    }
    let trials = std::fs::read_to_string(out.join("trials.jsonl"))?
        .lines()
        .count();
    Ok(ThroughputResult {
        idle: idle.to_arg(),
        trials,
        seconds,
        trials_per_second: trials as f64 / seconds,
    })
}

#[derive(Serialize)]
struct PipelineReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    idle_cpu: Vec<IdleResult>,
    throughput: Vec<ThroughputResult>,
}

pub fn run(base: &Path, experiment: &Path, out: &Path, trials_per_object: usize) -> Result<()> {
    let scratch =
        std::env::temp_dir().join(format!("tgrasp-bench-pipeline-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let mut idle = Vec::new();
    let mut runs = Vec::new();
    for s in strategies() {
        eprintln!("pipeline: idle CPU under {}", s.to_arg());
        idle.push(idle_cpu(base, s, &scratch, Duration::from_secs(3))?);
        eprintln!("pipeline: experiment under {}", s.to_arg());
        runs.push(throughput(
            base,
            experiment,
            s,
            &scratch,
            trials_per_object,
        )?);
    }
    std::fs::remove_dir_all(&scratch)?;
    let report = PipelineReport {
        stamp: report::Stamp::now("pipeline"),
        idle_cpu: idle,
        throughput: runs,
    };
    let mut names: Vec<String> = report
        .idle_cpu
        .iter()
        .flat_map(|r| r.processes.iter().map(|p| p.process.clone()))
        .collect();
    names.sort();
    names.dedup();
    let mut md = format!(
        "### The pipeline under each idle strategy\n\n{}\n\n\
         Idle CPU: the five processes up, no trial, share of one core over {:.0} s (after 0.5 s to settle).\n\n\
         | idle strategy | {} | launcher |\n|---|{}---|\n",
        report.stamp.provenance(),
        report.idle_cpu.first().map_or(0.0, |r| r.window_s),
        names.join(" | "),
        "---|".repeat(names.len()),
    );
    for r in &report.idle_cpu {
        let cells: Vec<String> = names
            .iter()
            .map(|n| {
                r.processes
                    .iter()
                    .find(|p| &p.process == n)
                    .map_or("-".to_string(), |p| format!("{:.2}%", 100.0 * p.share))
            })
            .collect();
        md += &format!(
            "| {} | {} | {:.2}% |\n",
            r.idle,
            cells.join(" | "),
            100.0 * r.launcher_share
        );
    }
    md += &format!(
        "\nThroughput: the experiment ({} pose errors per object, with and without adjustment) through the launched pipeline.\n\n\
         | idle strategy | trials | seconds | trials per second |\n|---|---|---|---|\n",
        trials_per_object
    );
    for r in &report.throughput {
        md += &format!(
            "| {} | {} | {:.1} | {:.2} |\n",
            r.idle, r.trials, r.seconds, r.trials_per_second
        );
    }
    report::write(out, "pipeline", &report, &md)
}
