//! The trial loop of the hand executor, as a plain state machine: messages in, messages out.
//! It alone knows the world (through its `Hand`); everything else sees tactile frames.
//!
//! A trial: grasp command -> guarded move, close, frame; verdict "stable" (or no adjustment
//! wanted, or the cap reached) -> lift, shake, report; "unstable" -> wait for the
//! experience query's answer; "adjust" -> open, back off, set spread, move to the adjustment
//! back-off from the new goal, guarded approach, close, next frame (attempt + 1); "close
//! enough" or "no similar experience" -> lift, shake, report. Messages for another trial,
//! attempt or frame are ignored.

use crate::hand::{score, Hand};
use crate::tactile_frame;
use ipc::{
    Adjustment, Decision, GraspCommand, Header, StabilityVerdict, TactileFrame, TrialReport,
    TrialStart,
};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

/// Why a trial ended without the normal lift.
pub mod fail_reason {
    pub const NONE: u32 = 0;
    /// The first guarded move could not start (the hand would start in the object or table).
    pub const APPROACH_BLOCKED: u32 = 1;
    /// An adjusted guarded move could not start.
    pub const ADJUSTMENT_BLOCKED: u32 = 2;
    /// The hand could not close or read its pads.
    pub const HAND: u32 = 3;
    /// No verdict or answer came, after every retry.
    pub const TIMEOUT: u32 = 4;
}

/// The executor's parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ExecutorSettings {
    /// The per-trial cap on adjustments.
    pub max_adjustments: u32,
    /// The first approach starts this far behind the goal, mm.
    pub approach_backoff_mm: f32,
    /// After an adjustment the hand moves to this far from the new goal, mm (the paper: 50).
    pub adjustment_backoff_mm: f32,
    /// A verdict or an answer later than this after its frame: the frame is sent again.
    pub reply_deadline_ms: u64,
    /// Sends of the same frame after the first before the trial is recorded as failed.
    pub max_retries: u32,
}

impl Default for ExecutorSettings {
    fn default() -> Self {
        ExecutorSettings {
            max_adjustments: 5,
            approach_backoff_mm: 120.0,
            adjustment_backoff_mm: 50.0,
            reply_deadline_ms: 2000,
            max_retries: 3,
        }
    }
}

/// What the executor sends out. A frame is 1.7 kB; they are few (one per attempt), so the
/// enum stays flat rather than boxing it.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Outgoing {
    Frame(TactileFrame),
    Report(TrialReport),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Waiting {
    Command,
    Verdict,
    Answer,
}

#[derive(Debug)]
struct Trial<H> {
    start: TrialStart,
    hand: H,
    planned: Isometry3<f32>,
    spread: f32,
    adjustments: u32,
    frame: Option<TactileFrame>,
    waiting: Waiting,
    /// When the current frame was last sent, ns, and how many times it was sent again.
    sent_at_ns: u64,
    retries: u32,
}

/// Makes the hand of a trial (None: an object it does not know).
pub type HandFactory<H> = Box<dyn FnMut(&TrialStart) -> Option<H>>;

/// The executor: makes a hand for each trial and runs it.
pub struct Executor<H: Hand> {
    make_hand: HandFactory<H>,
    pub settings: ExecutorSettings,
    trial: Option<Trial<H>>,
}

impl<H: Hand> std::fmt::Debug for Executor<H> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Executor")
            .field("settings", &self.settings)
            .field(
                "trial",
                &self
                    .trial
                    .as_ref()
                    .map(|t| (t.start.header.trial, t.waiting)),
            )
            .finish()
    }
}

fn pose_of(p: &[f32; 7]) -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
    )
}

impl<H: Hand> Executor<H> {
    /// `make_hand` gives the hand for a trial (for the simulation: the world with the trial's
    /// object and pose error), or None for an object it does not know.
    pub fn new(
        make_hand: impl FnMut(&TrialStart) -> Option<H> + 'static,
        settings: ExecutorSettings,
    ) -> Self {
        Executor {
            make_hand: Box::new(make_hand),
            settings,
            trial: None,
        }
    }

    /// A trial starts (an unfinished one is abandoned).
    pub fn on_trial_start(&mut self, start: &TrialStart) -> Vec<Outgoing> {
        self.trial = (self.make_hand)(start).map(|hand| Trial {
            start: *start,
            hand,
            planned: Isometry3::identity(),
            spread: 0.0,
            adjustments: 0,
            frame: None,
            waiting: Waiting::Command,
            sent_at_ns: 0,
            retries: 0,
        });
        match self.trial {
            Some(_) => Vec::new(),
            None => vec![Outgoing::Report(self.report_for(
                start,
                0.0,
                0,
                false,
                fail_reason::HAND,
            ))],
        }
    }

    fn report_for(
        &self,
        start: &TrialStart,
        score: f32,
        adjustments: u32,
        lifted: bool,
        fail: u32,
    ) -> TrialReport {
        TrialReport {
            header: Header {
                sent_ns: ipc::now_ns(),
                ..start.header
            },
            object: start.object,
            adjust: start.adjust,
            score,
            adjustments,
            lifted: lifted as u32,
            fail_reason: fail,
        }
    }

    fn is_current(&self, h: &Header, waiting: Waiting) -> bool {
        self.trial.as_ref().is_some_and(|t| {
            t.waiting == waiting
                && match (&t.frame, waiting) {
                    (_, Waiting::Command) => h.trial == t.start.header.trial,
                    (Some(f), _) => {
                        (h.trial, h.attempt, h.seq)
                            == (f.header.trial, f.header.attempt, f.header.seq)
                    }
                    (None, _) => false,
                }
        })
    }

    /// Closes where the hand is and publishes the frame, or ends the trial.
    fn feel(
        &mut self,
        attempt: u32,
        moved: Result<(), crate::HandError>,
        blocked_reason: u32,
    ) -> Vec<Outgoing> {
        let Some(t) = self.trial.as_mut() else {
            return Vec::new();
        };
        if moved.is_err() {
            return self.finish(blocked_reason, false);
        }
        let Ok(outcome) = t.hand.close() else {
            return self.finish(fail_reason::HAND, false);
        };
        let header = Header {
            trial: t.start.header.trial,
            attempt,
            seq: attempt,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        let frame = tactile_frame(header, &outcome);
        t.frame = Some(frame);
        t.waiting = Waiting::Verdict;
        t.sent_at_ns = header.sent_ns;
        t.retries = 0;
        vec![Outgoing::Frame(frame)]
    }

    pub fn on_command(&mut self, command: &GraspCommand) -> Vec<Outgoing> {
        if !self.is_current(&command.header, Waiting::Command) || command.validate().is_err() {
            return Vec::new();
        }
        let backoff = self.settings.approach_backoff_mm;
        let Some(t) = self.trial.as_mut() else {
            return Vec::new();
        };
        t.planned = pose_of(&command.hand_pose);
        t.spread = command.spread;
        let moved = t.hand.guarded_move(&t.planned, t.spread, backoff);
        self.feel(0, moved, fail_reason::APPROACH_BLOCKED)
    }

    pub fn on_verdict(&mut self, verdict: &StabilityVerdict) -> Vec<Outgoing> {
        if !self.is_current(&verdict.header, Waiting::Verdict) {
            return Vec::new();
        }
        let cap = self.settings.max_adjustments;
        let Some(t) = self.trial.as_mut() else {
            return Vec::new();
        };
        if verdict.stable != 0 || t.start.adjust == 0 || t.adjustments >= cap {
            return self.finish(fail_reason::NONE, true);
        }
        t.waiting = Waiting::Answer;
        Vec::new()
    }

    pub fn on_adjustment(&mut self, answer: &Adjustment) -> Vec<Outgoing> {
        if !self.is_current(&answer.header, Waiting::Answer) || answer.validate().is_err() {
            return Vec::new();
        }
        if answer.decision() != Some(Decision::Adjust) {
            // Close enough to experience, or none similar (the local-geometry path is
            // another issue): lift as it is.
            return self.finish(fail_reason::NONE, true);
        }
        let backoff = self.settings.adjustment_backoff_mm;
        let Some(t) = self.trial.as_mut() else {
            return Vec::new();
        };
        let [x, y, z] = answer.position;
        let [w, i, j, k] = answer.orientation;
        let motion = Isometry3::from_parts(
            Translation3::from(Vector3::new(x, y, z)),
            UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
        );
        t.hand.open();
        t.planned *= motion;
        t.spread = (t.spread + answer.spread).clamp(0.0, std::f32::consts::PI);
        t.adjustments += 1;
        let attempt = t.adjustments;
        let moved = t.hand.guarded_move(&t.planned, t.spread, backoff);
        self.feel(attempt, moved, fail_reason::ADJUSTMENT_BLOCKED)
    }

    /// Time passed: a frame whose verdict or answer is overdue (a process died or is
    /// restarting) is sent again with the same (trial, attempt, seq); after `max_retries` the
    /// trial is recorded as failed.
    pub fn on_tick(&mut self, now_ns: u64) -> Vec<Outgoing> {
        let deadline_ns = self.settings.reply_deadline_ms * 1_000_000;
        let max_retries = self.settings.max_retries;
        let Some(t) = self.trial.as_mut() else {
            return Vec::new();
        };
        let Some(frame) = t.frame.as_mut() else {
            return Vec::new();
        };
        if t.waiting == Waiting::Command || now_ns.saturating_sub(t.sent_at_ns) < deadline_ns {
            return Vec::new();
        }
        if t.retries >= max_retries {
            return self.finish(fail_reason::TIMEOUT, false);
        }
        t.retries += 1;
        t.sent_at_ns = now_ns;
        frame.header.sent_ns = now_ns;
        // Waiting for an answer after an unstable verdict: the verdict is asked again too.
        t.waiting = Waiting::Verdict;
        vec![Outgoing::Frame(*frame)]
    }

    /// Lifts and shakes (when the grasp got that far) and reports.
    fn finish(&mut self, fail: u32, grasped: bool) -> Vec<Outgoing> {
        let Some(mut t) = self.trial.take() else {
            return Vec::new();
        };
        let (mut lifted, mut shaken, mut firm) = (false, false, false);
        if grasped {
            lifted = t.hand.lift().unwrap_or(false);
            shaken = lifted && t.hand.shake().unwrap_or(false);
            firm = shaken && t.hand.held_firmly().unwrap_or(false);
        }
        let report = self.report_for(
            &t.start,
            score(lifted, shaken, firm),
            t.adjustments,
            lifted,
            fail,
        );
        vec![Outgoing::Report(report)]
    }
}
