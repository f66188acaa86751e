//! The paper's experiment through the running pipeline: every object, the same seeded pose
//! errors with and without adjustment; each report appended to `trials.jsonl` as it arrives
//! (an interrupted run resumes where it stopped), then Table I and Fig. 7.

use anyhow::{Context, Result};
use config::ExperimentConfig;
use ipc::{Header, Receiver, Sender, TrialReport, TrialStart};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// One planned trial.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct PlannedTrial {
    pub trial: u32,
    pub object: u32,
    pub adjust: bool,
    /// x mm, y mm, theta deg.
    pub pose_error: [f32; 3],
}

/// A finished trial as stored in `trials.jsonl`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialResult {
    pub plan: PlannedTrial,
    pub object_name: String,
    pub score: f32,
    pub adjustments: u32,
    pub lifted: bool,
    pub fail_reason: u32,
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
    in_flight: Option<(PlannedTrial, Instant)>,
    results: Vec<TrialResult>,
    log: PathBuf,
    starts: Sender<TrialStart>,
    reports: Receiver<TrialReport>,
    _node: iceoryx2::node::Node<ipc::Transport>,
    pub trial_timeout: Duration,
}

impl Driver {
    pub fn new(config: ExperimentConfig, prefix: &str, out: &Path) -> Result<Self> {
        std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
        let log = out.join("trials.jsonl");
        let mut results: Vec<TrialResult> = Vec::new();
        if let Ok(text) = std::fs::read_to_string(&log) {
            for line in text.lines().filter(|l| !l.trim().is_empty()) {
                results.push(
                    serde_json::from_str(line)
                        .with_context(|| format!("{}: a damaged line", log.display()))?,
                );
            }
        }
        let planned = plan(&config);
        let done: Vec<PlannedTrial> = results.iter().map(|r| r.plan).collect();
        let todo: Vec<PlannedTrial> = planned
            .into_iter()
            .filter(|p| !done.contains(p))
            .rev()
            .collect();
        if !results.is_empty() {
            eprintln!(
                "tgrasp: resuming: {} trials done, {} to go",
                results.len(),
                todo.len()
            );
        }
        let (node, names) = ipc::open_node(prefix)?;
        Ok(Driver {
            starts: Sender::open(&node, &names.trial_start())?,
            reports: Receiver::open(&node, &names.trial_report())?,
            _node: node,
            config,
            todo,
            in_flight: None,
            results,
            log,
            trial_timeout: Duration::from_secs(120),
        })
    }

    pub fn remaining(&self) -> usize {
        self.todo.len() + self.in_flight.is_some() as usize
    }

    fn record(&mut self, result: TrialResult) -> Result<()> {
        let mut f = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&self.log)?;
        writeln!(f, "{}", serde_json::to_string(&result)?)?;
        f.sync_data()?;
        self.results.push(result);
        Ok(())
    }

    /// Advances: records a report, starts the next trial. True when every trial is done.
    pub fn step(&mut self) -> Result<bool> {
        for report in self.reports.drain()? {
            if let Some((plan, _)) = self
                .in_flight
                .filter(|(p, _)| p.trial == report.header.trial)
            {
                self.in_flight = None;
                let object_name = self.config.objects[plan.object as usize].clone();
                self.record(TrialResult {
                    plan,
                    object_name,
                    score: report.score,
                    adjustments: report.adjustments,
                    lifted: report.lifted != 0,
                    fail_reason: report.fail_reason,
                })?;
                eprintln!(
                    "tgrasp: trial {} done ({} to go)",
                    plan.trial,
                    self.remaining()
                );
            }
        }
        if let Some((plan, since)) = self.in_flight {
            if since.elapsed() > self.trial_timeout {
                self.in_flight = None;
                let object_name = self.config.objects[plan.object as usize].clone();
                self.record(TrialResult {
                    plan,
                    object_name,
                    score: 0.0,
                    adjustments: 0,
                    lifted: false,
                    fail_reason: 99,
                })?;
            }
        }
        if self.in_flight.is_none() {
            let Some(plan) = self.todo.pop() else {
                return Ok(true);
            };
            let [x, y, t] = plan.pose_error;
            self.starts.send(TrialStart {
                header: Header {
                    trial: plan.trial,
                    attempt: 0,
                    seq: 0,
                    _reserved: 0,
                    sent_ns: ipc::now_ns(),
                },
                object: plan.object,
                adjust: plan.adjust as u32,
                pose_error: [x, y, t.to_radians()],
                _reserved: 0,
            })?;
            self.in_flight = Some((plan, Instant::now()));
        }
        Ok(false)
    }

    /// Table I (Markdown and JSON) and Fig. 7 (SVG) from every result.
    pub fn write_tables(&self, out: &Path) -> Result<()> {
        #[derive(Serialize, Default)]
        struct Row {
            object: String,
            grasps: usize,
            avg_adjustments: f32,
            lift_up: usize,
            score: f32,
            score_without_adjustment: f32,
        }
        let mut rows: BTreeMap<u32, Row> = BTreeMap::new();
        for (i, name) in self.config.objects.iter().enumerate() {
            let with: Vec<&TrialResult> = self
                .results
                .iter()
                .filter(|r| r.plan.object == i as u32 && r.plan.adjust)
                .collect();
            let without: Vec<&TrialResult> = self
                .results
                .iter()
                .filter(|r| r.plan.object == i as u32 && !r.plan.adjust)
                .collect();
            let mean = |v: &[&TrialResult], f: &dyn Fn(&TrialResult) -> f32| {
                if v.is_empty() {
                    0.0
                } else {
                    v.iter().map(|r| f(r)).sum::<f32>() / v.len() as f32
                }
            };
            rows.insert(
                i as u32,
                Row {
                    object: name.trim_start_matches("novel:").to_string(),
                    grasps: with.len(),
                    avg_adjustments: mean(&with, &|r| r.adjustments as f32),
                    lift_up: with.iter().filter(|r| r.lifted).count(),
                    // Mean score per grasp, as the paper's Table I gives it.
                    score: mean(&with, &|r| r.score),
                    score_without_adjustment: mean(&without, &|r| r.score),
                },
            );
        }
        let rows: Vec<Row> = rows.into_values().collect();
        std::fs::write(
            out.join("table1.json"),
            serde_json::to_string_pretty(&rows)? + "\n",
        )?;
        let mut md = String::from("| Object | # of grasps | Avg. # adj. | Lift-up | Score | Score without adjustment |\n|---|---|---|---|---|---|\n");
        for r in &rows {
            md += &format!(
                "| {} | {} | {:.1} | {} | {:.2} | {:.2} |\n",
                r.object,
                r.grasps,
                r.avg_adjustments,
                r.lift_up,
                r.score,
                r.score_without_adjustment
            );
        }
        std::fs::write(out.join("table1.md"), md)?;
        // Fig. 7: bars per object, with (blue) and without (red) adjustment.
        let (w, h, pad) = (120.0 * rows.len() as f32 + 80.0, 320.0f32, 40.0f32);
        let top = 1.0f32;
        let y = |v: f32| h - pad - (h - 2.0 * pad) * v / top;
        let mut svg = format!("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" font-family=\"sans-serif\" font-size=\"12\">\n<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n<text x=\"{pad}\" y=\"20\">Mean score per object (1 = stable throughout): with adjustment (blue), without (red)</text>\n<line x1=\"{pad}\" y1=\"{0}\" x2=\"{1}\" y2=\"{0}\" stroke=\"black\"/>\n", h - pad, w - 20.0);
        for (i, r) in rows.iter().enumerate() {
            let x = pad + 20.0 + 120.0 * i as f32;
            for (k, (v, colour)) in [
                (r.score, "#2b6cb0"),
                (r.score_without_adjustment, "#c53030"),
            ]
            .into_iter()
            .enumerate()
            {
                let bx = x + 40.0 * k as f32;
                svg += &format!("<rect x=\"{bx}\" y=\"{:.1}\" width=\"34\" height=\"{:.1}\" fill=\"{colour}\"/>\n<text x=\"{:.1}\" y=\"{:.1}\">{v:.2}</text>\n", y(v), h - pad - y(v), bx + 4.0, y(v) - 4.0);
            }
            svg += &format!(
                "<text x=\"{x}\" y=\"{:.1}\">{}</text>\n",
                h - pad + 16.0,
                r.object
            );
        }
        svg += "</svg>\n";
        std::fs::write(out.join("fig7.svg"), svg)?;
        Ok(())
    }
}
