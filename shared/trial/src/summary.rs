//! How trials ended, counted: the breakdown that says why scores are what they are (was a
//! bad grasp let through by the stability verdict, did the query find nothing, was the cap
//! reached?) and how well the verdict agreed with the final outcome.

use crate::record::TrialTrace;
use ipc::{AttemptDecision, FailReason};
use serde::Serialize;
use std::collections::BTreeMap;

/// The way a trial ended: its last attempt's decision and, for a judged-stable grasp,
/// whether it held (score 1) or not.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Judged stable, and it held firmly (score 1).
    JudgedStableHeld,
    /// Judged stable, but it dropped or moved in the hand (score < 1): a false "stable".
    JudgedStableFailed,
    /// Unstable, but close enough to experience: lifted as it was.
    CloseEnough,
    /// Unstable, and no similar experience: lifted as it was.
    NoSimilarExperience,
    /// Unstable, no similar experience, explored, but nothing could be planned on the
    /// local geometry: lifted as it was.
    NoLocalPlan,
    /// Unstable after the last adjustment the cap allows.
    CapReached,
    /// Unstable, in a trial without adjustment: lifted as it was.
    AdjustmentOff,
    /// The approach (first or adjusted) could not start.
    Blocked,
    /// No verdict or answer came, the hand failed, or the trial was lost.
    Failed,
}

impl Ending {
    pub const ALL: [Ending; 9] = [
        Ending::JudgedStableHeld,
        Ending::JudgedStableFailed,
        Ending::CloseEnough,
        Ending::NoSimilarExperience,
        Ending::NoLocalPlan,
        Ending::CapReached,
        Ending::AdjustmentOff,
        Ending::Blocked,
        Ending::Failed,
    ];

    /// The column heading of the breakdown table.
    pub fn heading(self) -> &'static str {
        match self {
            Ending::JudgedStableHeld => "judged stable, held",
            Ending::JudgedStableFailed => "judged stable, dropped or moving",
            Ending::CloseEnough => "close enough",
            Ending::NoSimilarExperience => "no similar experience",
            Ending::NoLocalPlan => "explored, no local plan",
            Ending::CapReached => "cap reached",
            Ending::AdjustmentOff => "unstable, no adjustment",
            Ending::Blocked => "blocked",
            Ending::Failed => "failed (timeout, hand)",
        }
    }

    pub fn of(trace: &TrialTrace) -> Ending {
        match trace.reason() {
            FailReason::ApproachBlocked | FailReason::AdjustmentBlocked => return Ending::Blocked,
            FailReason::Timeout
            | FailReason::HandError
            | FailReason::UnknownObject
            | FailReason::NoGraspFound
            | FailReason::NoReport => return Ending::Failed,
            _ => {}
        }
        match trace.final_decision() {
            Some(AttemptDecision::JudgedStable) if trace.outcome.score >= 1.0 => {
                Ending::JudgedStableHeld
            }
            Some(AttemptDecision::JudgedStable) => Ending::JudgedStableFailed,
            Some(AttemptDecision::CloseEnough) => Ending::CloseEnough,
            Some(AttemptDecision::NoSimilarExperience) => Ending::NoSimilarExperience,
            Some(AttemptDecision::NoLocalPlan) => Ending::NoLocalPlan,
            Some(AttemptDecision::CapReached) => Ending::CapReached,
            Some(AttemptDecision::AdjustmentOff) => Ending::AdjustmentOff,
            Some(AttemptDecision::Adjust)
            | Some(AttemptDecision::LocalGeometry)
            | Some(AttemptDecision::NoAnswer)
            | None => Ending::Failed,
        }
    }
}

/// Trials of one ending, and how many of them scored 1.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct EndingCount {
    pub trials: usize,
    pub held: usize,
    pub mean_score: f32,
}

/// The breakdown of a set of trials.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Breakdown {
    pub trials: usize,
    pub mean_score: f32,
    pub endings: BTreeMap<Ending, EndingCount>,
    /// Of the final grasps judged stable, the share that scored 1 (null: none judged stable).
    pub verdict_precision: Option<f32>,
    /// Of the final grasps that scored 1, the share judged stable (null: none scored 1).
    pub verdict_recall: Option<f32>,
    /// Trials by where the object first moved past the score's thresholds (`closure`,
    /// `squeeze`, `lift`, `shake`), and by where it fell (`lift`, `shake`).
    pub moved_during: BTreeMap<String, usize>,
    pub dropped_at: BTreeMap<String, usize>,
}

fn share(n: usize, d: usize) -> Option<f32> {
    (d > 0).then(|| n as f32 / d as f32)
}

impl Breakdown {
    pub fn of<'a>(traces: impl IntoIterator<Item = &'a TrialTrace>) -> Breakdown {
        let mut b = Breakdown::default();
        let (mut tp, mut judged_stable, mut held) = (0, 0, 0);
        let mut score_sum = 0.0;
        let mut sums: BTreeMap<Ending, f32> = BTreeMap::new();
        for t in traces {
            let score = t.outcome.score;
            let firm = score >= 1.0;
            b.trials += 1;
            score_sum += score;
            let ending = Ending::of(t);
            let e = b.endings.entry(ending).or_default();
            e.trials += 1;
            e.held += firm as usize;
            *sums.entry(ending).or_default() += score;
            if let Some(p) = &t.outcome.moved_during {
                *b.moved_during.entry(p.clone()).or_default() += 1;
            }
            if let Some(p) = &t.outcome.dropped_at {
                *b.dropped_at.entry(p.clone()).or_default() += 1;
            }
            if let Some(stable) = t.final_verdict() {
                judged_stable += stable as usize;
                held += firm as usize;
                tp += (stable && firm) as usize;
            }
        }
        for (ending, e) in b.endings.iter_mut() {
            e.mean_score = sums[ending] / e.trials as f32;
        }
        b.mean_score = if b.trials > 0 {
            score_sum / b.trials as f32
        } else {
            0.0
        };
        b.verdict_precision = share(tp, judged_stable);
        b.verdict_recall = share(tp, held);
        b
    }

    pub fn count(&self, ending: Ending) -> EndingCount {
        self.endings.get(&ending).copied().unwrap_or_default()
    }
}

/// The mean of `values`; None when there are none (each caller says what an empty set shows:
/// a table's 0, a summary's NaN).
pub fn mean(values: impl IntoIterator<Item = f32>) -> Option<f32> {
    let (n, sum) = values
        .into_iter()
        .fold((0usize, 0.0f32), |(n, s), x| (n + 1, s + x));
    (n > 0).then(|| sum / n as f32)
}

/// The mean scores with and without adjustment over a set of trials, each with its Wilson
/// interval, and the adjustments a grasp: what Table I and the sweep report.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct AdjustmentGain {
    pub score: f32,
    /// The Wilson interval at 95% of `score`.
    pub score_ci95: [f32; 2],
    pub score_without_adjustment: f32,
    pub score_without_adjustment_ci95: [f32; 2],
    /// Adjustments per grasp (with adjustment).
    pub adjustments_mean: f32,
}

impl AdjustmentGain {
    /// From each trial's score with adjustment, without, and its adjustments (with); the
    /// mean of no trials is 0.
    pub fn of(with: &[f32], without: &[f32], adjustments: &[f32]) -> Self {
        let mean_of = |v: &[f32]| mean(v.iter().copied()).unwrap_or(0.0);
        let (score, score_without_adjustment) = (mean_of(with), mean_of(without));
        AdjustmentGain {
            score,
            score_ci95: wilson_ci95(score, with.len()),
            score_without_adjustment,
            score_without_adjustment_ci95: wilson_ci95(score_without_adjustment, without.len()),
            adjustments_mean: mean_of(adjustments),
        }
    }

    /// The two scores as a Markdown table's cells: `0.77 (0.73-0.80) | 0.64 (0.60-0.68)`.
    pub fn markdown_cells(&self) -> String {
        let cell = |v: f32, [lo, hi]: [f32; 2]| format!("{v:.2} ({lo:.2}-{hi:.2})");
        format!(
            "{} | {}",
            cell(self.score, self.score_ci95),
            cell(
                self.score_without_adjustment,
                self.score_without_adjustment_ci95
            )
        )
    }
}

/// The Wilson score interval at 95% of a mean score `p` over `n` trials (each 0, 0.5 or 1,
/// taken as a proportion): it stays within [0, 1] and is not empty at p = 1, unlike the
/// normal approximation. `[0, 1]` for no trials.
pub fn wilson_ci95(p: f32, n: usize) -> [f32; 2] {
    if n == 0 {
        return [0.0, 1.0];
    }
    let (p, n, z) = (p.clamp(0.0, 1.0) as f64, n as f64, 1.959_964f64);
    let z2 = z * z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    [
        (centre - half).max(0.0) as f32,
        (centre + half).min(1.0) as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::wilson_ci95;

    #[test]
    fn wilson_interval_matches_the_formula_worked_by_hand() {
        // 9 of 10: 0.596 to 0.982 by the formula of Wilson (1927).
        let [lo, hi] = wilson_ci95(0.9, 10);
        assert!(
            (lo - 0.596).abs() < 1e-3 && (hi - 0.982).abs() < 1e-3,
            "{lo} {hi}"
        );
        // All held: the interval is not empty and tops at 1.
        let [lo, hi] = wilson_ci95(1.0, 100);
        assert!((lo - 0.963).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
        assert_eq!(wilson_ci95(0.5, 0), [0.0, 1.0]);
    }

    #[test]
    fn a_gain_is_both_means_with_their_intervals() {
        let g =
            super::AdjustmentGain::of(&[1.0, 1.0, 0.5, 1.0], &[0.5, 0.0], &[1.0, 2.0, 0.0, 1.0]);
        assert_eq!(
            (g.score, g.score_without_adjustment, g.adjustments_mean),
            (0.875, 0.25, 1.0)
        );
        assert_eq!(g.score_ci95, wilson_ci95(0.875, 4));
        assert_eq!(g.score_without_adjustment_ci95, wilson_ci95(0.25, 2));
        assert!(
            g.markdown_cells().starts_with("0.88 (0."),
            "{}",
            g.markdown_cells()
        );
        let none = super::AdjustmentGain::of(&[], &[], &[]);
        assert_eq!((none.score, none.score_ci95), (0.0, [0.0, 1.0]));
    }
}
