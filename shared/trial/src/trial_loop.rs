//! The trial loop as a state machine: messages in, messages out, so that it runs the same
//! over iceoryx2 (the hand executor: frames published, verdicts and answers arriving later)
//! and in-process (`run_in_process`: the judge and the advisor called at once).
//!
//! close to touch, frame -> verdict "stable" (or adjustment off, or the cap reached) ->
//! squeeze, lift, shake, score; "unstable" -> wait for the advisor's answer; "adjust" -> open, set the spread, move
//! to the adjustment back-off from the new goal, guarded approach, close, next frame
//! (attempt + 1; from the first approach's back-off when the adjusted one cannot start);
//! "close enough" or "no similar experience" -> lift, shake, score; "explore" (far from all
//! experience) -> the exploration pattern around the grasp, what the pads felt sent, then
//! "local geometry" -> applied as an adjustment, or "no similar experience" -> the grasp
//! made again as it was, lift, shake, score. Messages of
//! another trial, attempt or frame are ignored. A verdict or an answer that does not come in
//! time gets the same frame sent again (same trial, attempt, seq); after `max_retries` the
//! trial ends as `timeout`.

use crate::exploration::{explore, ExplorationPattern};
use crate::hand::{Hand, HandError};
use crate::record::{AdjustmentTrace, AttemptRecord, LocalGeometryTrace, TrialRecord};
use ipc::{
    Adjustment, AttemptDecision, Decision, ExplorationResult, FailReason, GraspCommand, Header,
    StabilityVerdict, TactileFrame, TrialStart, MAX_ATTEMPTS,
};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// The loop's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSettings {
    /// The per-trial cap on adjustments (at most `MAX_ATTEMPTS - 1`: the report traces every
    /// attempt).
    pub max_adjustments: u32,
    /// The first approach starts this far behind the goal, mm.
    pub approach_backoff_mm: f32,
    /// After an adjustment the hand moves to this far from the new goal, mm (the paper: 50).
    pub adjustment_backoff_mm: f32,
    /// A verdict or an answer later than this after its frame: the frame is sent again.
    pub reply_deadline_ms: u64,
    /// Sends of the same frame after the first before the trial is recorded as failed.
    pub max_retries: u32,
    /// The answer to an exploration (fitting and planning on the local geometry) later than
    /// this: the exploration is sent again.
    pub local_reply_deadline_ms: u64,
}

impl Default for LoopSettings {
    fn default() -> Self {
        LoopSettings {
            max_adjustments: 5,
            approach_backoff_mm: 120.0,
            adjustment_backoff_mm: 50.0,
            reply_deadline_ms: 2000,
            max_retries: 3,
            local_reply_deadline_ms: 10_000,
        }
    }
}

/// Loop settings that cannot run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SettingsError {
    #[error("max_adjustments = {value}: at most {max} (a trial report traces {MAX_ATTEMPTS} attempts)", max = MAX_ATTEMPTS - 1)]
    TooManyAdjustments { value: u32 },
    #[error("{field} = {value}: must be a finite number >= 0 (mm)")]
    BadBackoff { field: &'static str, value: f32 },
}

impl LoopSettings {
    pub fn validate(&self) -> Result<(), SettingsError> {
        if self.max_adjustments as usize >= MAX_ATTEMPTS {
            return Err(SettingsError::TooManyAdjustments {
                value: self.max_adjustments,
            });
        }
        for (field, value) in [
            ("approach_backoff_mm", self.approach_backoff_mm),
            ("adjustment_backoff_mm", self.adjustment_backoff_mm),
        ] {
            if !(value.is_finite() && value >= 0.0) {
                return Err(SettingsError::BadBackoff { field, value });
            }
        }
        Ok(())
    }
}

/// What the loop wants done after a message. A frame is 1.7 kB and steps are few (one per
/// message), so the enum stays flat rather than boxing it.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq)]
pub enum Step {
    /// Nothing to send: waiting for a command, a verdict or an answer (or the message was
    /// not for this trial's current frame).
    Wait,
    /// Publish this frame (a new attempt, or the same one again after a deadline).
    Frame(TactileFrame),
    /// Publish what the exploration felt (boxed: 25 kB).
    Explored(Box<ExplorationResult>),
    /// The trial is over.
    Done(TrialRecord),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waiting {
    Command,
    Verdict,
    Answer,
    /// Explored: waiting for the answer planned on the local geometry.
    LocalAnswer,
    Finished,
}

/// One trial in progress on one hand.
#[derive(Debug)]
pub struct TrialLoop<H> {
    start: TrialStart,
    hand: H,
    settings: LoopSettings,
    planned: Isometry3<f32>,
    spread: f32,
    adjustments: u32,
    waiting: Waiting,
    /// When the current frame was last sent, ns, and how many times it was sent again.
    sent_at_ns: u64,
    retries: u32,
    attempts: Vec<AttemptRecord>,
    exploration: ExplorationPattern,
    /// The current attempt's exploration, kept to be sent again.
    explored: Option<Box<ExplorationResult>>,
}

/// The hand motion of an adjustment (hand frame).
pub fn adjustment_motion(answer: &Adjustment) -> Isometry3<f32> {
    let [x, y, z] = answer.position;
    let [w, i, j, k] = answer.orientation;
    Isometry3::from_parts(
        Translation3::from(Vector3::new(x, y, z)),
        UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
    )
}

impl<H: Hand> TrialLoop<H> {
    /// A trial on `hand`, waiting for its grasp command.
    pub fn new(start: &TrialStart, hand: H, settings: LoopSettings) -> Self {
        TrialLoop {
            start: *start,
            hand,
            settings,
            planned: Isometry3::identity(),
            spread: 0.0,
            adjustments: 0,
            waiting: Waiting::Command,
            sent_at_ns: 0,
            retries: 0,
            attempts: Vec::new(),
            exploration: ExplorationPattern::default(),
            explored: None,
        }
    }

    /// Explores with this pattern when the advisor asks (default: `ExplorationPattern::default`).
    pub fn exploring_with(mut self, pattern: ExplorationPattern) -> Self {
        self.exploration = pattern;
        self
    }

    pub fn trial(&self) -> u32 {
        self.start.header.trial
    }

    pub fn hand(&self) -> &H {
        &self.hand
    }

    pub fn settings(&self) -> &LoopSettings {
        &self.settings
    }

    fn current_frame(&self) -> Option<&TactileFrame> {
        self.attempts.last().map(|a| &a.frame)
    }

    fn is_current(&self, h: &Header, waiting: Waiting) -> bool {
        self.waiting == waiting
            && match (self.current_frame(), waiting) {
                (_, Waiting::Command) => h.trial == self.trial(),
                (Some(f), _) => {
                    (h.trial, h.attempt, h.seq) == (f.header.trial, f.header.attempt, f.header.seq)
                }
                (None, _) => false,
            }
    }

    /// Closes where the hand is and sends the frame, or ends the trial.
    fn feel(&mut self, moved: Result<(), HandError>, blocked: FailReason, now_ns: u64) -> Step {
        if moved.is_err() {
            return self.finish(blocked, false);
        }
        let Ok(mut frame) = self.hand.close() else {
            return self.finish(FailReason::HandError, false);
        };
        let closure_motion = self.hand.last_closure_motion();
        let attempt = self.attempts.len() as u32;
        frame.header = Header {
            trial: self.trial(),
            attempt,
            seq: attempt,
            _reserved: 0,
            sent_ns: now_ns,
        };
        let mut record = AttemptRecord::new(frame);
        record.closure_motion = closure_motion;
        self.attempts.push(record);
        self.waiting = Waiting::Verdict;
        self.sent_at_ns = now_ns;
        self.retries = 0;
        Step::Frame(frame)
    }

    /// The planner's command: the first guarded move and closure.
    pub fn on_command(&mut self, command: &GraspCommand, now_ns: u64) -> Step {
        if !self.is_current(&command.header, Waiting::Command) || command.validate().is_err() {
            return Step::Wait;
        }
        if command.plan == ipc::PlanOutcome::NoGraspFound as u32 {
            return self.finish(FailReason::NoGraspFound, false);
        }
        self.planned = hand::pose_from_array(&command.hand_pose);
        self.spread = command.spread;
        let moved = self.hand.guarded_move(
            &self.planned,
            self.spread,
            self.settings.approach_backoff_mm,
        );
        self.feel(moved, FailReason::ApproachBlocked, now_ns)
    }

    /// The stability verdict on the current frame.
    pub fn on_verdict(&mut self, verdict: &StabilityVerdict) -> Step {
        if !self.is_current(&verdict.header, Waiting::Verdict) {
            return Step::Wait;
        }
        let stable = verdict.stable != 0;
        let decision = if stable {
            Some(AttemptDecision::JudgedStable)
        } else if self.start.adjust == 0 {
            Some(AttemptDecision::AdjustmentOff)
        } else if self.adjustments >= self.settings.max_adjustments {
            Some(AttemptDecision::CapReached)
        } else {
            None
        };
        if let Some(a) = self.attempts.last_mut() {
            a.stable = Some(stable);
            a.score = Some(verdict.score);
        }
        match decision {
            Some(d) => {
                if let Some(a) = self.attempts.last_mut() {
                    a.decision = d;
                }
                self.finish(FailReason::None, true)
            }
            None => {
                self.waiting = Waiting::Answer;
                Step::Wait
            }
        }
    }

    /// The advisor's answer to an unstable verdict on the current frame, or to the
    /// exploration made after it.
    pub fn on_adjustment(&mut self, answer: &Adjustment, now_ns: u64) -> Step {
        if answer.validate().is_err() {
            return Step::Wait;
        }
        let Some(decision) = answer.decision() else {
            return Step::Wait;
        };
        if self.is_current(&answer.header, Waiting::LocalAnswer) {
            return self.on_local_answer(answer, decision, now_ns);
        }
        if !self.is_current(&answer.header, Waiting::Answer) || decision == Decision::LocalGeometry
        {
            return Step::Wait;
        }
        // Explored once in this trial already: the grasp planned on that local geometry is
        // as good as what was felt allows, and exploring again would only disturb it.
        let explored_before = self
            .attempts
            .iter()
            .any(|a| a.decision == AttemptDecision::LocalGeometry);
        let decision = match decision {
            Decision::Explore if explored_before => Decision::NoSimilarExperience,
            d => d,
        };
        if let Some(a) = self.attempts.last_mut() {
            a.decision = decision.into();
            a.nearest_distance = Some(answer.nearest_stable_distance);
            a.nearest_experience = Some(answer.nearest_experience_distance);
        }
        match decision {
            Decision::Adjust => self.adjust(answer, now_ns),
            Decision::Explore => self.explore(now_ns),
            // Close enough to experience, or none similar: lift as it is.
            _ => self.finish(FailReason::None, true),
        }
    }

    /// Applies an adjustment: open, move to the new goal's back-off, guarded approach, close.
    fn adjust(&mut self, answer: &Adjustment, now_ns: u64) -> Step {
        if let Some(a) = self.attempts.last_mut() {
            a.adjustment = Some(AdjustmentTrace::of(answer));
        }
        self.hand.open();
        self.planned *= adjustment_motion(answer);
        self.spread = (self.spread + answer.spread).clamp(0.0, std::f32::consts::PI);
        self.adjustments += 1;
        let mut moved = self.hand.guarded_move(
            &self.planned,
            self.spread,
            self.settings.adjustment_backoff_mm,
        );
        if moved.is_err() && self.settings.approach_backoff_mm > self.settings.adjustment_backoff_mm
        {
            // The hand would start the adjusted approach inside the object (it may have been
            // pushed there): start from as far back as the first approach did.
            moved = self.hand.guarded_move(
                &self.planned,
                self.spread,
                self.settings.approach_backoff_mm,
            );
        }
        self.feel(moved, FailReason::AdjustmentBlocked, now_ns)
    }

    /// Explores the local geometry around the current grasp and sends what was felt, in
    /// the hand frame of the grasp's goal.
    fn explore(&mut self, now_ns: u64) -> Step {
        let started = std::time::Instant::now();
        let header = match self.current_frame() {
            Some(f) => f.header,
            None => return self.finish(FailReason::HandError, false),
        };
        let found = match explore(
            &mut self.hand,
            &self.planned,
            &self.planned,
            self.spread,
            &self.exploration,
        ) {
            Ok(found) => found,
            // The hand could not explore: the grasp as it was, lifted.
            Err(_) => return self.regrasp_and_lift(),
        };
        let on_table = self.hand.on_table();
        let mut result = Box::new(found.to_message(header, self.spread, &self.planned, on_table));
        result.exploration_ns = started.elapsed().as_nanos() as u64;
        result.header.sent_ns = now_ns;
        self.explored = Some(result.clone());
        self.waiting = Waiting::LocalAnswer;
        self.sent_at_ns = now_ns;
        self.retries = 0;
        Step::Explored(result)
    }

    /// The answer planned on the explored local geometry.
    fn on_local_answer(&mut self, answer: &Adjustment, decision: Decision, now_ns: u64) -> Step {
        let (moves, exploration_ns) = self
            .explored
            .as_ref()
            .map_or((0, 0), |e| (e.moves, e.exploration_ns));
        let local = LocalGeometryTrace::of(moves, exploration_ns, answer);
        if let Some(a) = self.attempts.last_mut() {
            a.local_geometry = Some(local);
        }
        match decision {
            Decision::LocalGeometry | Decision::Adjust => {
                if let Some(a) = self.attempts.last_mut() {
                    a.decision = AttemptDecision::LocalGeometry;
                }
                self.explored = None;
                self.adjust(answer, now_ns)
            }
            Decision::Explore => Step::Wait,
            Decision::CloseEnough | Decision::NoSimilarExperience => {
                // Nothing to plan on: the grasp as it was, lifted. The hand opened to
                // explore, so it grasps again at the same goal.
                self.explored = None;
                self.regrasp_and_lift()
            }
        }
    }

    /// Nothing to plan on: the grasp made again at the same goal (the hand opened to
    /// explore), lifted and scored.
    fn regrasp_and_lift(&mut self) -> Step {
        if let Some(a) = self.attempts.last_mut() {
            a.decision = AttemptDecision::NoLocalPlan;
        }
        self.hand.open();
        let moved = self.hand.guarded_move(
            &self.planned,
            self.spread,
            self.settings.approach_backoff_mm,
        );
        if moved.is_err() || self.hand.close().is_err() {
            return self.finish(FailReason::AdjustmentBlocked, false);
        }
        self.finish(FailReason::None, true)
    }

    /// Time passed: a frame whose verdict or answer is overdue (a process died or is
    /// restarting) is sent again with the same (trial, attempt, seq); after `max_retries` the
    /// trial is recorded as failed.
    pub fn on_tick(&mut self, now_ns: u64) -> Step {
        let deadline_ms = if self.waiting == Waiting::LocalAnswer {
            self.settings.local_reply_deadline_ms
        } else {
            self.settings.reply_deadline_ms
        };
        let deadline_ns = deadline_ms.saturating_mul(1_000_000);
        if !matches!(
            self.waiting,
            Waiting::Verdict | Waiting::Answer | Waiting::LocalAnswer
        ) || now_ns.saturating_sub(self.sent_at_ns) < deadline_ns
        {
            return Step::Wait;
        }
        if self.retries >= self.settings.max_retries {
            return self.finish(FailReason::Timeout, false);
        }
        self.retries += 1;
        self.sent_at_ns = now_ns;
        if self.waiting == Waiting::LocalAnswer {
            // The exploration is sent again, not made again.
            if let Some(e) = self.explored.as_mut() {
                e.header.sent_ns = now_ns;
                return Step::Explored(e.clone());
            }
        }
        // Waiting for an answer after an unstable verdict: the verdict is asked again too.
        self.waiting = Waiting::Verdict;
        match self.attempts.last_mut() {
            Some(a) => {
                a.frame.header.sent_ns = now_ns;
                Step::Frame(a.frame)
            }
            None => Step::Wait,
        }
    }

    /// Ends the trial as if every retry had passed without an answer (`timeout`).
    pub fn give_up(&mut self) -> Step {
        self.finish(FailReason::Timeout, false)
    }

    /// Squeezes, lifts and shakes (when the grasp got that far) and records the trial. The
    /// only place the hand squeezes: every decision that ends a trial comes here, an
    /// adjustment or an exploration opens from touch.
    fn finish(&mut self, reason: FailReason, grasped: bool) -> Step {
        self.waiting = Waiting::Finished;
        let hold = if grasped {
            match self.hand.squeeze_lift_and_shake() {
                Ok(hold) => Some(hold),
                Err(_) => return self.finish(FailReason::HandError, false),
            }
        } else {
            None
        };
        let reason = match (reason, &hold) {
            (FailReason::None, Some(h)) => h.reason(),
            (r, _) => r,
        };
        Step::Done(TrialRecord {
            trial: self.trial(),
            object: self.start.object,
            adjust: self.start.adjust != 0,
            adjustments: self.adjustments,
            reason,
            hold,
            attempts: std::mem::take(&mut self.attempts),
        })
    }
}
