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
