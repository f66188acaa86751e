//! What a finished trial leaves: the record the loop builds (`TrialRecord`, with every
//! attempt's frame, for in-process use), its fixed-size wire form (`ipc::TrialReport`, which
//! the hand executor publishes) and its JSON trace (`TrialTrace`, one line of
//! `trials.jsonl`).

use crate::hand::{ClosureMotion, HoldOutcome};
use ipc::{
    Adjustment, AttemptDecision, AttemptTrace, FailReason, Header, MotionPhase, TactileFrame,
    TrialReport, MAX_ATTEMPTS, MAX_PATCHES,
};
use serde::{Deserialize, Serialize};

/// The adjustment applied after an attempt, hand frame.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AdjustmentTrace {
    pub position_mm: [f32; 3],
    /// Quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
    pub spread_rad: f32,
}

impl AdjustmentTrace {
    pub fn of(a: &Adjustment) -> Self {
        AdjustmentTrace {
            position_mm: a.position,
            orientation: a.orientation,
            spread_rad: a.spread,
        }
    }
}

/// The local-geometry path of an attempt: how the hand explored, what was fitted, how long
/// it took.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LocalGeometryTrace {
    /// Exploration moves made.
    pub exploration_moves: u32,
    /// Residual (RMS orthogonal distance of the inliers, mm) of each patch fitted.
    pub patch_residuals_mm: Vec<f32>,
    /// Exploring, fitting and planning, ms.
    pub time_ms: f32,
}

impl LocalGeometryTrace {
    /// From the exploration's moves and time and the answer to it.
    pub fn of(moves: u32, exploration_ns: u64, answer: &Adjustment) -> Self {
        let n = (answer.patch_count as usize).min(MAX_PATCHES);
        LocalGeometryTrace {
            exploration_moves: moves,
            patch_residuals_mm: answer.patch_residual_mm[..n].to_vec(),
            time_ms: (exploration_ns + answer.local_geometry_ns) as f32 / 1e6,
        }
    }
}

/// One closure of a trial: its frame and what became of it.
#[derive(Debug, Clone, PartialEq)]
pub struct AttemptRecord {
    pub frame: TactileFrame,
    /// The stability verdict (None: it never came).
    pub stable: Option<bool>,
    /// The verdict's score.
    pub score: Option<f32>,
    pub decision: AttemptDecision,
    /// Eq. 1 to the nearest stable grasp, when the query was asked.
    pub nearest_distance: Option<f32>,
    /// Eq. 1 to the nearest experience searched (stable grasp or local entry).
    pub nearest_experience: Option<f32>,
    /// The adjustment applied after this attempt.
    pub adjustment: Option<AdjustmentTrace>,
    /// The local-geometry path, when this attempt took it.
    pub local_geometry: Option<LocalGeometryTrace>,
    /// How far this attempt's closure to touch moved the object (None: not measured).
    pub closure_motion: Option<ClosureMotion>,
}

impl AttemptRecord {
    pub fn new(frame: TactileFrame) -> Self {
        AttemptRecord {
            frame,
            stable: None,
            score: None,
            decision: AttemptDecision::NoAnswer,
            nearest_distance: None,
            nearest_experience: None,
            adjustment: None,
            local_geometry: None,
            closure_motion: None,
        }
    }

    pub fn contacts(&self) -> u32 {
        self.frame.active_contacts().0.len() as u32
    }

    fn trace(&self) -> AttemptTrace {
        let a = self.adjustment;
        let local = self.local_geometry.as_ref();
        let mut patch_residual_mm = [0.0; MAX_PATCHES];
        if let Some(l) = local {
            for (slot, r) in patch_residual_mm.iter_mut().zip(&l.patch_residuals_mm) {
                *slot = *r;
            }
        }
        AttemptTrace {
            stable: self.stable.map_or(2, u32::from),
            score: self.score.unwrap_or(f32::NAN),
            decision: self.decision as u32,
            nearest_distance: self.nearest_distance.unwrap_or(f32::NAN),
            nearest_experience: self.nearest_experience.unwrap_or(f32::NAN),
            position: a.map_or([0.0; 3], |a| a.position_mm),
            orientation: a.map_or([1.0, 0.0, 0.0, 0.0], |a| a.orientation),
            spread: a.map_or(0.0, |a| a.spread_rad),
            adjusted: a.is_some() as u32,
            contacts: self.contacts(),
            exploration_moves: local.map_or(0, |l| l.exploration_moves),
            patches: local.map_or(0, |l| l.patch_residuals_mm.len().min(MAX_PATCHES) as u32),
            patch_residual_mm,
            local_geometry_ms: local.map_or(0.0, |l| l.time_ms),
            closure_push_mm: self.closure_motion.map_or(f32::NAN, |m| m.push_mm),
            closure_turn_deg: self.closure_motion.map_or(f32::NAN, |m| m.turn_deg),
        }
    }
}

/// A finished trial, as the loop recorded it.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialRecord {
    pub trial: u32,
    pub object: u32,
    pub adjust: bool,
    pub adjustments: u32,
    /// Why the score is below 1 (`FailReason::None` when it is 1).
    pub reason: FailReason,
    /// How the final grasp held (None: never lifted, e.g. an approach was blocked).
    pub hold: Option<HoldOutcome>,
    pub attempts: Vec<AttemptRecord>,
}

impl TrialRecord {
    pub fn score(&self) -> f32 {
        self.hold.map_or(0.0, |h| h.score())
    }

    /// The wire form, stamped `now_ns`.
    pub fn to_report(&self, now_ns: u64) -> TrialReport {
        let mut attempts = [AttemptTrace::EMPTY; MAX_ATTEMPTS];
        for (slot, a) in attempts.iter_mut().zip(&self.attempts) {
            *slot = a.trace();
        }
        let hold = self.hold;
        TrialReport {
            header: Header {
                trial: self.trial,
                attempt: self.attempts.len().saturating_sub(1) as u32,
                seq: 0,
                _reserved: 0,
                sent_ns: now_ns,
            },
            object: self.object,
            adjust: self.adjust as u32,
            score: self.score(),
            adjustments: self.adjustments,
            lifted: hold.is_some_and(|h| h.lifted) as u32,
            held_through_shake: hold.is_some_and(|h| h.lifted && h.held_through_shake) as u32,
            force_closure: hold.and_then(|h| h.force_closure).map_or(2, u32::from),
            epsilon: hold.and_then(|h| h.epsilon).unwrap_or(f32::NAN),
            max_displacement_mm: hold.and_then(|h| h.max_displacement_mm).unwrap_or(f32::NAN),
            max_rotation_deg: hold.and_then(|h| h.max_rotation_deg).unwrap_or(f32::NAN),
            fail_reason: self.reason as u32,
            attempt_count: self.attempts.len().min(MAX_ATTEMPTS) as u32,
            moved_during: hold.map_or(MotionPhase::Never, |h| {
                h.moved_during.unwrap_or(MotionPhase::Unknown)
            }) as u32,
            dropped_at: hold.map_or(MotionPhase::Never, |h| h.dropped_at) as u32,
            attempts,
        }
    }

    /// The JSON trace of this record.
    pub fn trace(&self) -> TrialTrace {
        TrialTrace::of_report(&self.to_report(0))
    }
}

/// One attempt in the JSON trace.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct AttemptJson {
    /// The verdict (null: none came).
    pub stable: Option<bool>,
    /// The verdict's score.
    pub score: Option<f32>,
    /// `judged_stable`, `close_enough`, `adjust`, `no_similar_experience`, `cap_reached`,
    /// `adjustment_off`, `no_answer`, `local_geometry` or `no_local_plan`
    /// (`ipc::AttemptDecision`).
    pub decision: String,
    /// Eq. 1 to the nearest stable grasp; null when the query was not asked.
    pub nearest_distance: Option<f32>,
    /// Eq. 1 to the nearest experience searched, stable grasp or local entry (what t2 is
    /// compared with); null when the query was not asked.
    pub nearest_experience: Option<f32>,
    /// The adjustment applied after this attempt; null when none.
    pub adjustment: Option<AdjustmentTrace>,
    /// Active tactile cells.
    pub contacts: u32,
    /// How far this attempt's closure to touch moved the object in the world: its centre of
    /// mass, mm, and its orientation, deg (null: not measured). Traced for every attempt,
    /// scored for the final one only.
    #[serde(default)]
    pub closure_push_mm: Option<f32>,
    #[serde(default)]
    pub closure_turn_deg: Option<f32>,
    /// The local-geometry path (decisions `local_geometry` and `no_local_plan`); absent
    /// otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub local_geometry: Option<LocalGeometryTrace>,
}

/// How the final grasp held.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutcomeTrace {
    pub score: f32,
    pub lifted: bool,
    pub held_through_shake: bool,
    /// The simulated truth (null: unknown).
    pub force_closure: Option<bool>,
    /// The simulated truth (null: unknown).
    pub epsilon: Option<f32>,
    /// Largest displacement of the object in the hand from the start of the squeeze to the
    /// end of the shake, mm (null: not measured, the quasi-static world, or never lifted).
    #[serde(default)]
    pub max_displacement_mm: Option<f32>,
    /// Largest rotation of the object in the hand, deg (null: not measured).
    #[serde(default)]
    pub max_rotation_deg: Option<f32>,
    /// The first phase in which the object moved more than the score's thresholds:
    /// `closure` (the final attempt's closure to touch), `squeeze`, `lift` or `shake`; null
    /// when it did not, or when it was not measured (see `reason`).
    #[serde(default)]
    pub moved_during: Option<String>,
    /// Where the object fell: `lift` or `shake`; null when it did not.
    #[serde(default)]
    pub dropped_at: Option<String>,
    /// Why the score is below 1, in words (`ipc::FailReason`); null when it is 1.
    pub reason: Option<String>,
}

/// The trace of a trial: every attempt in order, and the outcome.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrialTrace {
    pub attempts: Vec<AttemptJson>,
    pub outcome: OutcomeTrace,
}

fn finite(v: f32) -> Option<f32> {
    v.is_finite().then_some(v)
}

/// A phase the trace names: null for `never` and `unknown`.
fn phase_name(p: Option<MotionPhase>) -> Option<String> {
    p.filter(|p| !matches!(p, MotionPhase::Never | MotionPhase::Unknown))
        .map(|p| p.name().to_string())
}

impl TrialTrace {
    pub fn of_report(r: &TrialReport) -> Self {
        let attempts = r
            .traced_attempts()
            .iter()
            .map(|a| AttemptJson {
                stable: match a.stable {
                    0 => Some(false),
                    1 => Some(true),
                    _ => None,
                },
                score: finite(a.score),
                decision: AttemptDecision::from_u32(a.decision)
                    .map_or("unknown", |d| d.name())
                    .to_string(),
                // f32::MAX (infinite: no contacts on one side) stays: JSON has no infinity.
                nearest_distance: (!a.nearest_distance.is_nan()).then_some(a.nearest_distance),
                nearest_experience: (!a.nearest_experience.is_nan())
                    .then_some(a.nearest_experience),
                adjustment: (a.adjusted != 0).then_some(AdjustmentTrace {
                    position_mm: a.position,
                    orientation: a.orientation,
                    spread_rad: a.spread,
                }),
                contacts: a.contacts,
                closure_push_mm: finite(a.closure_push_mm),
                closure_turn_deg: finite(a.closure_turn_deg),
                local_geometry: (a.exploration_moves > 0).then(|| LocalGeometryTrace {
                    exploration_moves: a.exploration_moves,
                    patch_residuals_mm: a.patch_residual_mm
                        [..(a.patches as usize).min(MAX_PATCHES)]
                        .to_vec(),
                    time_ms: a.local_geometry_ms,
                }),
            })
            .collect();
        let reason = r.reason().unwrap_or(FailReason::None);
        TrialTrace {
            attempts,
            outcome: OutcomeTrace {
                score: r.score,
                lifted: r.lifted != 0,
                held_through_shake: r.held_through_shake != 0,
                force_closure: match r.force_closure {
                    0 => Some(false),
                    1 => Some(true),
                    _ => None,
                },
                epsilon: finite(r.epsilon),
                max_displacement_mm: finite(r.max_displacement_mm),
                max_rotation_deg: finite(r.max_rotation_deg),
                moved_during: phase_name(r.moved_during()),
                dropped_at: phase_name(r.dropped_at()),
                reason: (reason != FailReason::None).then(|| reason.name().to_string()),
            },
        }
    }

    /// The trace with its measured times zeroed (the local-geometry path's): what two runs of
    /// the same trial must agree on.
    pub fn without_timings(mut self) -> Self {
        for a in &mut self.attempts {
            if let Some(l) = a.local_geometry.as_mut() {
                l.time_ms = 0.0;
            }
        }
        self
    }

    /// The last attempt's decision (how the loop ended), if any attempt was made.
    pub fn final_decision(&self) -> Option<AttemptDecision> {
        self.attempts
            .last()
            .and_then(|a| AttemptDecision::from_name(&a.decision))
    }

    /// The final verdict (None: no attempt, or no verdict came).
    pub fn final_verdict(&self) -> Option<bool> {
        self.attempts.last().and_then(|a| a.stable)
    }

    pub fn reason(&self) -> FailReason {
        self.outcome
            .reason
            .as_deref()
            .and_then(FailReason::from_name)
            .unwrap_or(FailReason::None)
    }
}
