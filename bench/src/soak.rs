//! Soak: many trials through the launched pipeline (configs/pipeline.toml, its own prefix).
//! Each process's resident memory (VmRSS) and open file descriptors, and the pipeline's
//! shared-memory files, are read once the first trials are done (everything is mapped and
//! warm), at every tenth of the run, and near the end; growth from the first sample to the
//! last, and over the second half (a leak grows steadily, an allocator's high-water mark
//! levels off), and failed trials are reported. The resident set is also split: anonymous
//! memory (RssAnon: heap and stacks, where a leak grows) and file-backed pages (RssFile: the
//! binary's code as it is first run, the mapped database), which level off by themselves.

use crate::pipeline::{children, launcher, pipeline_with, process_name};
use crate::report;
use anyhow::{bail, Result};
use config::Idle;
use serde::Serialize;
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

#[derive(Serialize, Clone)]
struct ProcessSample {
    process: String,
    rss_kb: u64,
    /// RssAnon: heap and stacks.
    anon_kb: u64,
    /// RssFile: code and mapped files.
    file_kb: u64,
    fds: usize,
}

#[derive(Serialize, Clone)]
struct Sample {
    /// Trials done when the sample was taken.
    trials_done: usize,
    seconds: f64,
    processes: Vec<ProcessSample>,
    shm_files: usize,
}

#[derive(Serialize)]
struct Growth {
    process: String,
    rss_start_kb: u64,
    rss_end_kb: u64,
    rss_growth_pct: f64,
    /// The sample at half the run.
    rss_middle_kb: u64,
    /// From the middle sample to the last.
    rss_second_half_growth_pct: f64,
    anon_start_kb: u64,
    anon_end_kb: u64,
    anon_growth_pct: f64,
    file_start_kb: u64,
    file_end_kb: u64,
    fds_start: usize,
    fds_end: usize,
}

#[derive(Serialize)]
struct SoakReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    trials: usize,
    trials_done: usize,
    /// Trials whose outcome reason is timeout or no_report (the pipeline failed them).
    failed_trials: usize,
    seconds: f64,
    start: Sample,
    end: Sample,
    /// Every sample, the first and last included.
    samples: Vec<Sample>,
    growth: Vec<Growth>,
}

/// One `/proc/<pid>/status` field in kB (`field` with its colon, e.g. "VmRSS:"), 0 if absent.
fn status_kb(pid: u32, field: &str) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| l.strip_prefix(field))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap_or(0)
}

fn process_sample(process: String, pid: u32) -> ProcessSample {
    ProcessSample {
        process,
        rss_kb: status_kb(pid, "VmRSS:"),
        anon_kb: status_kb(pid, "RssAnon:"),
        file_kb: status_kb(pid, "RssFile:"),
        fds: fds(pid),
    }
}

fn fds(pid: u32) -> usize {
    std::fs::read_dir(format!("/proc/{pid}/fd")).map_or(0, |d| d.count())
}

fn sample(launcher: u32, prefix: &str, done: usize, t0: Instant) -> Sample {
    let mut processes: Vec<ProcessSample> = children(launcher)
        .into_iter()
        .map(|p| process_sample(process_name(p), p))
        .collect();
    processes.push(process_sample("tgrasp".into(), launcher));
    processes.sort_by(|a, b| a.process.cmp(&b.process));
    Sample {
        trials_done: done,
        seconds: t0.elapsed().as_secs_f64(),
        processes,
        shm_files: ipc::leftover_files(Path::new("/dev/shm"), prefix).len(),
    }
}

fn lines(path: &Path) -> usize {
    std::fs::read_to_string(path).map_or(0, |t| t.lines().count())
}

pub fn run(base: &Path, experiment: &Path, out: &Path, trials: usize) -> Result<()> {
    let scratch = std::env::temp_dir().join(format!("tgrasp-bench-soak-{}", std::process::id()));
    std::fs::create_dir_all(&scratch)?;
    let (config, prefix) = pipeline_with(base, Idle::Block, &scratch)?;
    let mut exp = config::ExperimentConfig::load(experiment)?;
    let per_error = exp.objects.len() * 2;
    exp.trials_per_object = trials.div_ceil(per_error).max(1);
    let planned = exp.trials_per_object * per_error;
    let exp_path = scratch.join("experiment.toml");
    std::fs::write(&exp_path, toml::to_string(&exp)?)?;
    let results = scratch.join("results");
    let log = scratch.join("soak.log");
    let t0 = Instant::now();
    let mut child = Command::new(launcher()?)
        .args(["experiment", "--config"])
        .arg(&exp_path)
        .arg("--pipeline")
        .arg(&config)
        .arg("--out")
        .arg(&results)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log)?)
        .spawn()?;
    let jsonl = results.join("trials.jsonl");
    // Trial counts to sample at: warm, every tenth, near the end.
    let warm = (planned / 20).max(5);
    let late = planned - (planned / 50).max(2);
    let mut marks: Vec<usize> = std::iter::once(warm)
        .chain(
            (1..10)
                .map(|k| planned * k / 10)
                .filter(|&m| m > warm && m < late),
        )
        .chain(std::iter::once(late))
        .collect();
    marks.dedup();
    let mut samples: Vec<Sample> = Vec::new();
    let status = loop {
        if let Some(status) = child.try_wait()? {
            break status;
        }
        let done = lines(&jsonl);
        if marks.get(samples.len()).is_some_and(|&m| done >= m) {
            samples.push(sample(child.id(), &prefix, done, t0));
            eprintln!(
                "soak: {done} trials done, sample {} of {} taken",
                samples.len(),
                marks.len()
            );
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let seconds = t0.elapsed().as_secs_f64();
    if !status.success() {
        bail!("the soak run failed ({status}); its log: {}", log.display());
    }
    if samples.len() < marks.len() {
        bail!(
            "the run ended after {} of its {} samples",
            samples.len(),
            marks.len()
        );
    }
    let (start, end) = (samples[0].clone(), samples[samples.len() - 1].clone());
    let middle = samples[samples.len() / 2].clone();
    let of = |s: &Sample, process: &str, kb: fn(&ProcessSample) -> u64| {
        s.processes
            .iter()
            .find(|p| p.process == process)
            .map_or(0, kb)
    };
    let pct = |from: u64, to: u64| 100.0 * (to as f64 - from as f64) / from.max(1) as f64;
    let text = std::fs::read_to_string(&jsonl)?;
    let failed_trials = text
        .lines()
        .filter(|l| l.contains("\"reason\":\"timeout\"") || l.contains("\"reason\":\"no_report\""))
        .count();
    let growth = start
        .processes
        .iter()
        .filter_map(|s| {
            let e = end.processes.iter().find(|e| e.process == s.process)?;
            let rss_middle_kb = of(&middle, &s.process, |p| p.rss_kb);
            Some(Growth {
                process: s.process.clone(),
                rss_start_kb: s.rss_kb,
                rss_end_kb: e.rss_kb,
                rss_growth_pct: pct(s.rss_kb, e.rss_kb),
                rss_middle_kb,
                rss_second_half_growth_pct: pct(rss_middle_kb, e.rss_kb),
                anon_start_kb: s.anon_kb,
                anon_end_kb: e.anon_kb,
                anon_growth_pct: pct(s.anon_kb, e.anon_kb),
                file_start_kb: s.file_kb,
                file_end_kb: e.file_kb,
                fds_start: s.fds,
                fds_end: e.fds,
            })
        })
        .collect();
    let report = SoakReport {
        stamp: report::Stamp::now("soak"),
        trials: planned,
        trials_done: text.lines().count(),
        failed_trials,
        seconds,
        start,
        end,
        samples,
        growth,
    };
    std::fs::remove_dir_all(&scratch)?;
    let mut md = format!(
        "### Soak: {} trials through the launched pipeline\n\n{}\n\n\
         {} trials in {:.0} s, {} failed (timeout or no report); shared-memory files {} at trial {} and {} at trial {}.\n\n\
         | process | RSS start | RSS middle | RSS end | growth | second half | of it anonymous (heap), start / end | growth | file-backed (code, mapped files), start / end | fds start | fds end |\n|---|---|---|---|---|---|---|---|---|---|---|\n",
        report.trials,
        report.stamp.provenance(),
        report.trials_done,
        report.seconds,
        report.failed_trials,
        report.start.shm_files,
        report.start.trials_done,
        report.end.shm_files,
        report.end.trials_done,
    );
    for g in &report.growth {
        md += &format!(
            "| {} | {} kB | {} kB | {} kB | {:+.1}% | {:+.1}% | {} / {} kB | {:+.1}% | {} / {} kB | {} | {} |\n",
            g.process,
            g.rss_start_kb,
            g.rss_middle_kb,
            g.rss_end_kb,
            g.rss_growth_pct,
            g.rss_second_half_growth_pct,
            g.anon_start_kb,
            g.anon_end_kb,
            g.anon_growth_pct,
            g.file_start_kb,
            g.file_end_kb,
            g.fds_start,
            g.fds_end
        );
    }
    md += "\nResident memory at each sample, kB (of it anonymous):\n\n| trials done |";
    for p in &report.start.processes {
        md += &format!(" {} |", p.process);
    }
    md += " shm files |\n|---|";
    md += &"---|".repeat(report.start.processes.len() + 1);
    md += "\n";
    for s in &report.samples {
        md += &format!("| {} |", s.trials_done);
        for p in &report.start.processes {
            let (rss, anon) = (
                of(s, &p.process, |q| q.rss_kb),
                of(s, &p.process, |q| q.anon_kb),
            );
            md += &format!(" {rss} ({anon}) |");
        }
        md += &format!(" {} |\n", s.shm_files);
    }
    report::write(out, "soak", &report, &md)
}
