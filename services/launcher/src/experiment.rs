//! The paper's experiment through the running pipeline: every object, the same seeded pose
//! errors with and without adjustment; each report appended to `trials.jsonl` as it arrives,
//! with the trace of every attempt (an interrupted run resumes where it stopped), then the
//! tables (`tables`).
//!
//! The pose error is the simulated truth: it goes in `TrialSetup` to the hand executor alone;
//! perception and the planner get a `TrialStart` without it.

use anyhow::{Context, Result};
use config::ExperimentConfig;
use ipc::{FailReason, Header, Receiver, Sender, TrialReport, TrialSetup, TrialStart};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use trial::{AttemptJson, OutcomeTrace, TrialTrace};

/// One planned trial.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PlannedTrial {
    pub trial: u32,
    pub object: u32,
    pub adjust: bool,
    /// x mm, y mm, theta deg.
    pub pose_error: [f32; 3],
}

/// A finished trial as stored in `trials.jsonl`: the plan, the score, and the trace (every
/// attempt's verdict, decision, nearest distance, adjustment and contacts; how the final grasp
/// held and why it scored below 1).
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialResult {
    pub plan: PlannedTrial,
    pub object_name: String,
    pub score: f32,
    pub adjustments: u32,
    pub attempts: Vec<AttemptJson>,
    pub outcome: OutcomeTrace,
}

impl TrialResult {
    fn new(plan: PlannedTrial, object_name: String, adjustments: u32, trace: TrialTrace) -> Self {
        TrialResult {
            plan,
            object_name,
            score: trace.outcome.score,
            adjustments,
            attempts: trace.attempts,
            outcome: trace.outcome,
        }
    }

    /// The trace part, for the breakdown.
    pub fn trace(&self) -> TrialTrace {
        TrialTrace {
            attempts: self.attempts.clone(),
            outcome: self.outcome.clone(),
        }
    }
}

/// The results of an earlier run, to resume from. A last line cut short (the launcher
/// killed while writing it: no newline after it and not JSON) is dropped with a warning and
/// the file rewritten without it, so that the next trial's line starts on a line of its
/// own; any other line that is not JSON is an error (the file was damaged). A file written
/// by an older build (no `attempts`) is moved aside, to `trials.jsonl.old`, and the
/// experiment starts again.
pub(crate) fn load_results(log: &Path) -> Result<Vec<TrialResult>> {
    let Ok(text) = std::fs::read_to_string(log) else {
        return Ok(Vec::new());
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut results = Vec::new();
    for (n, line) in lines.iter().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let value: serde_json::Value = match serde_json::from_str(line) {
            Ok(v) => v,
            Err(_) if n + 1 == lines.len() && !text.ends_with('\n') => {
                let kept: String = lines[..n].iter().map(|l| format!("{l}\n")).collect();
                std::fs::write(log, kept)
                    .with_context(|| format!("rewriting {}", log.display()))?;
                eprintln!(
                    "tgrasp: {}: line {} was cut short (an interrupted write): dropped; its trial is done again",
                    log.display(),
                    n + 1
                );
                break;
            }
            Err(e) => {
                return Err(anyhow::Error::new(e).context(format!(
                    "{}: line {} is damaged",
                    log.display(),
                    n + 1
                )))
            }
        };
        if value.get("attempts").is_none() {
            let old = log.with_extension("jsonl.old");
            std::fs::rename(log, &old)
                .with_context(|| format!("moving {} aside", log.display()))?;
            eprintln!(
                "tgrasp: {} was written by an older build (no trace): moved to {}; starting again",
                log.display(),
                old.display()
            );
            return Ok(Vec::new());
        }
        results.push(
            serde_json::from_value(value)
                .with_context(|| format!("{}: line {}", log.display(), n + 1))?,
        );
    }
    Ok(results)
}

/// Reasons that say nothing about the grasp, only that the pipeline was disturbed (a
/// process restarting, a message lost): a resumed run does such trials again.
pub fn is_transient(reason: Option<&str>) -> bool {
    reason.is_some_and(|r| r == FailReason::Timeout.name() || r == FailReason::NoReport.name())
}

/// The last result of each trial, in trial order (a trial redone after a transient failure
/// has two lines in `trials.jsonl`; the later one counts).
pub fn latest_per_trial(results: &[TrialResult]) -> Vec<TrialResult> {
    let mut by_trial = std::collections::BTreeMap::new();
    for r in results {
        by_trial.insert(r.plan.trial, r.clone());
    }
    by_trial.into_values().collect()
}

/// The trials of an experiment: per object, `trials_per_object` errors, each with and
/// without adjustment (the same errors for both).
pub fn plan(config: &ExperimentConfig) -> Vec<PlannedTrial> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(config.seed);
    let r = config.pose_error;
    let mut out = Vec::new();
    for object in 0..config.objects.len() as u32 {
        for _ in 0..config.trials_per_object {
            let e = [
                rng.random_range(-r.x_mm..=r.x_mm),
                rng.random_range(-r.y_mm..=r.y_mm),
                rng.random_range(-r.theta_deg..=r.theta_deg),
            ];
            for adjust in [true, false] {
                let trial = out.len() as u32 + 1;
                out.push(PlannedTrial {
                    trial,
                    object,
                    adjust,
                    pose_error: e,
                });
            }
        }
    }
    out
}

/// Drives the planned trials one at a time; called from the launcher's supervision loop.
pub struct Driver {
    config: ExperimentConfig,
    todo: Vec<PlannedTrial>,
    /// The trial running, when it started, and when its start was last sent.
    in_flight: Option<(PlannedTrial, Instant, Instant)>,
    results: Vec<TrialResult>,
    /// Reports refused as malformed.
    pub rejected_reports: u64,
    /// Times a trial's start was sent again.
    pub resends: u64,
    /// Trials done again in this run after a transient failure (once each).
    redone: Vec<u32>,
    log: PathBuf,
    setups: Sender<TrialSetup>,
    starts: Sender<TrialStart>,
    reports: Receiver<TrialReport>,
    _node: iceoryx2::node::Node<ipc::Transport>,
    pub trial_timeout: Duration,
    /// A trial with no report this long after its start was sent gets it sent again (a
    /// start or an estimate or a command lost while a process restarted, or an executor
    /// that restarted and knows nothing of the trial). Re-sends are idempotent: the
    /// executor ignores a set-up of the trial it runs, and answers one of the trial it just
    /// finished with the report again.
    pub resend_after: Duration,
}

impl Driver {
    /// The driver of `config`'s trials (those of `shard` alone, when given) into `out`.
    pub fn new(
        config: ExperimentConfig,
        shard: Option<crate::shard::Shard>,
        prefix: &str,
        out: &Path,
    ) -> Result<Self> {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let log = out.join("trials.jsonl");
        let results = load_results(&log)?;
        let planned = plan(&config);
        // Trials that failed for a transient reason are done again.
        let done: Vec<PlannedTrial> = latest_per_trial(&results)
            .iter()
            .filter(|r| !is_transient(r.outcome.reason.as_deref()))
            .map(|r| r.plan)
            .collect();
        let todo: Vec<PlannedTrial> = planned
            .into_iter()
            .filter(|p| shard.is_none_or(|s| s.takes(p.trial)) && !done.contains(p))
            .rev()
            .collect();
        if !results.is_empty() {
            eprintln!(
                "tgrasp: resuming: {} trials done, {} to go",
                done.len(),
                todo.len()
            );
        }
        let (node, names) = ipc::open_node(prefix)?;
        Ok(Driver {
            setups: Sender::open(&node, &names.trial_setup())?,
            starts: Sender::open(&node, &names.trial_start())?,
            reports: Receiver::open(&node, &names.trial_report())?,
            _node: node,
            config,
            todo,
            in_flight: None,
            results,
            log,
            trial_timeout: Duration::from_secs(120),
            resend_after: Duration::from_secs(5),
            redone: Vec::new(),
            rejected_reports: 0,
            resends: 0,
        })
    }

    pub fn remaining(&self) -> usize {
        self.todo.len() + self.in_flight.is_some() as usize
    }

    /// Records a result; a transient failure (timeout, no report: the pipeline was
    /// disturbed, the grasp says nothing) is done again once in this run, and again by a
    /// resumed run if it fails again.
    fn record(&mut self, result: TrialResult) -> Result<()> {
        let plan = result.plan;
        if is_transient(result.outcome.reason.as_deref()) && !self.redone.contains(&plan.trial) {
            self.redone.push(plan.trial);
            self.todo.push(plan);
            eprintln!(
                "tgrasp: trial {} will be done again (transient failure)",
                plan.trial
            );
        }
        self.append(result)
    }

    fn append(&mut self, result: TrialResult) -> Result<()> {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)?;
        writeln!(f, "{}", serde_json::to_string(&result)?)?;
        f.sync_data()?;
        self.results.push(result);
        Ok(())
    }

    /// Advances: records a report, re-sends an overdue start, starts the next trial. True
    /// when every trial is done.
    pub fn step(&mut self) -> Result<bool> {
        for report in self.reports.drain()? {
            if let Err(e) = report.validate() {
                self.rejected_reports += 1;
                eprintln!("tgrasp: refused a trial report: {e}");
                continue;
            }
            if let Some((plan, _, _)) = self
                .in_flight
                .filter(|(p, _, _)| p.trial == report.header.trial)
            {
                if report.object != plan.object || (report.adjust != 0) != plan.adjust {
                    self.rejected_reports += 1;
                    eprintln!(
                        "tgrasp: refused a report of trial {}: object {} adjust {} is not the plan's",
                        plan.trial, report.object, report.adjust
                    );
                    continue;
                }
                self.in_flight = None;
                let object_name = self.config.objects[plan.object as usize].clone();
                let trace = TrialTrace::of_report(&report);
                if let Some(reason) = report.reason().filter(|r| *r == FailReason::Timeout) {
                    eprintln!(
                        "tgrasp: trial {} failed: {} (no verdict or answer after every retry); a resumed run does it again",
                        plan.trial,
                        reason.name()
                    );
                }
                self.record(TrialResult::new(
                    plan,
                    object_name,
                    report.adjustments,
                    trace,
                ))?;
                eprintln!(
                    "tgrasp: trial {} done ({} to go)",
                    plan.trial,
                    self.remaining()
                );
            }
        }
        if let Some((plan, since, sent)) = self.in_flight {
            if since.elapsed() > self.trial_timeout {
                self.in_flight = None;
                eprintln!(
                    "tgrasp: trial {} failed: no_report within {:?} ({} re-sends); a resumed run does it again",
                    plan.trial, self.trial_timeout, self.resends
                );
                let object_name = self.config.objects[plan.object as usize].clone();
                self.record(TrialResult::new(
                    plan,
                    object_name,
                    0,
                    TrialTrace {
                        attempts: Vec::new(),
                        outcome: OutcomeTrace {
                            score: 0.0,
                            lifted: false,
                            held_through_shake: false,
                            force_closure: None,
                            epsilon: None,
                            max_displacement_mm: None,
                            max_rotation_deg: None,
                            moved_during: None,
                            dropped_at: None,
                            reason: Some(FailReason::NoReport.name().to_string()),
                        },
                    },
                ))?;
            } else if sent.elapsed() > self.resend_after {
                self.resends += 1;
                eprintln!(
                    "tgrasp: trial {}: no report {:?} after its start: sending it again",
                    plan.trial,
                    sent.elapsed()
                );
                self.send_start(&plan)?;
                self.in_flight = Some((plan, since, Instant::now()));
            }
        }
        if self.in_flight.is_none() {
            let Some(plan) = self.todo.pop() else {
                return Ok(true);
            };
            self.send_start(&plan)?;
            let now = Instant::now();
            self.in_flight = Some((plan, now, now));
        }
        Ok(false)
    }

    /// Sends a trial's set-up (to the executor) and start (to perception and the planner).
    fn send_start(&self, plan: &PlannedTrial) -> Result<()> {
        let [x, y, t] = plan.pose_error;
        let header = Header {
            trial: plan.trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        // The set-up first: the executor must know the trial before the planner's
        // command (which the start sets off) reaches it.
        self.setups.send(TrialSetup {
            header,
            object: plan.object,
            adjust: plan.adjust as u32,
            pose_error: [x, y, t.to_radians()],
            _reserved: 0,
        })?;
        self.starts.send(TrialStart {
            header,
            object: plan.object,
            adjust: plan.adjust as u32,
        })?;
        Ok(())
    }

    /// The results, the last of each trial.
    pub fn results(&self) -> Vec<TrialResult> {
        latest_per_trial(&self.results)
    }

    pub fn config(&self) -> &ExperimentConfig {
        &self.config
    }
}
