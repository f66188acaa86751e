//! The experience-query process's logic, without the transport: it maps the database once,
//! keeps the latest tactile frame of each attempt, and answers an unstable verdict on that
//! frame with Algorithm 1. The process binary only moves messages in and out.
//!
//! Stateless between trials: a restarted process picks up with the next frame (DESIGN,
//! "Trial protocol and faults"). Frames and verdicts that fail validation, or frames older
//! (attempt, seq) than the latest of their trial, are dropped and counted. Staleness is
//! judged within a trial only, over the last few trials: a frame with a trial number from
//! the future takes one slot and is forgotten, it cannot make every later frame "stale".
//! Every answer is checked against the database's envelope (the largest stored
//! adjustment) before it leaves: one outside it is dropped and counted, never sent.

pub mod local;

use experience::query::{ActualGrasp, Decision, ExperienceQuery, QuerySettings};
use experience::ExperienceDb;
use ipc::{
    Adjustment, AdjustmentLimits, ExplorationResult, Header, MessageError, StabilityVerdict,
    TactileFrame, MAX_PATCHES,
};
use local::{answer_exploration, LocalGeometrySettings};
use nalgebra::UnitQuaternion;

/// Trials whose latest frame is kept (the current one, and a few late or forged ones).
pub const RECENT_TRIALS: usize = 4;

/// Why an incoming message was not used.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum Rejected {
    // Shown in the message, so not a `source` too (anyhow's chain would say it twice).
    #[error("invalid message: {0}")]
    Invalid(MessageError),
    #[error("stale: (trial {trial}, attempt {attempt}, seq {seq}) is older than the latest frame")]
    Stale { trial: u32, attempt: u32, seq: u32 },
    #[error("verdict for (trial {trial}, attempt {attempt}, seq {seq}) has no matching frame")]
    NoFrame { trial: u32, attempt: u32, seq: u32 },
    #[error("answer withheld: {0} (a damaged database or query; never sent to the hand)")]
    Unsafe(MessageError),
}

impl From<MessageError> for Rejected {
    fn from(e: MessageError) -> Self {
        Rejected::Invalid(e)
    }
}

/// A distance as the wire carries it: infinite as `f32::MAX`.
fn wire_distance(d: f32) -> f32 {
    if d.is_finite() {
        d
    } else {
        f32::MAX
    }
}

/// Counters a running process logs and reports.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct Counters {
    pub frames: u64,
    pub verdicts: u64,
    pub answered: u64,
    /// Incoming frames and verdicts dropped.
    pub rejected: u64,
    /// Answers withheld because they failed the envelope check.
    pub withheld: u64,
    /// Explorations received, and those answered with a grasp planned on local geometry.
    pub explorations: u64,
    pub local_plans: u64,
}

fn key(h: &Header) -> (u32, u32, u32) {
    (h.trial, h.attempt, h.seq)
}

/// The service's state: the database, the query settings, the latest frame.
#[derive(Debug)]
pub struct ExperienceQueryService {
    db: ExperienceDb,
    settings: QuerySettings,
    limits: AdjustmentLimits,
    /// The latest frame of each of the last `RECENT_TRIALS` trials, oldest first.
    latest: Vec<TactileFrame>,
    /// Far from all experience: ask for an exploration and plan on the local geometry
    /// (None: answer "no similar experience", the paper's pipeline without Section IV-C).
    local_geometry: Option<LocalGeometrySettings>,
    /// The last exploration's answer: the executor sends an exploration again when the answer
    /// is late, and planning it again would only make it later.
    last_local: Option<Adjustment>,
    pub counters: Counters,
}

impl ExperienceQueryService {
    /// The service over `db`, its answers held to the database's envelope.
    pub fn new(db: ExperienceDb, settings: QuerySettings) -> Self {
        let e = db.data().adjustment_envelope();
        let limits = AdjustmentLimits {
            position_mm: e.position_mm,
            rotation_rad: e.rotation_rad,
            spread_rad: e.spread_rad,
        };
        Self::with_limits(db, settings, limits)
    }

    pub fn with_limits(
        db: ExperienceDb,
        settings: QuerySettings,
        limits: AdjustmentLimits,
    ) -> Self {
        ExperienceQueryService {
            db,
            settings,
            limits,
            latest: Vec::with_capacity(RECENT_TRIALS),
            local_geometry: Some(LocalGeometrySettings::default()),
            last_local: None,
            counters: Counters::default(),
        }
    }

    /// The envelope answers are held to.
    pub fn limits(&self) -> AdjustmentLimits {
        self.limits
    }

    /// With (Some) or without (None) the local-geometry path.
    pub fn with_local_geometry(mut self, settings: Option<LocalGeometrySettings>) -> Self {
        self.local_geometry = settings;
        self
    }

    /// What the hand felt exploring after a "explore" answer: the adjustment planned on its
    /// local geometry, or "no similar experience" when nothing could be planned.
    pub fn on_exploration(
        &mut self,
        exploration: &ExplorationResult,
        now_ns: u64,
    ) -> Result<Adjustment, Rejected> {
        self.counters.explorations += 1;
        if let Some(last) = self
            .last_local
            .filter(|a| key(&a.header) == key(&exploration.header))
        {
            return Ok(last);
        }
        let answer = self.answer_exploration(exploration, now_ns);
        if let Ok(a) = &answer {
            self.last_local = Some(*a);
        }
        match &answer {
            Ok(a) if a.decision == ipc::Decision::LocalGeometry as u32 => {
                self.counters.local_plans += 1
            }
            Ok(_) => {}
            Err(_) => self.counters.rejected += 1,
        }
        answer
    }

    /// The answer to an exploration, as `on_exploration` gives it, without counting.
    pub fn answer_exploration(
        &self,
        exploration: &ExplorationResult,
        now_ns: u64,
    ) -> Result<Adjustment, Rejected> {
        exploration.validate()?;
        let settings = self.local_geometry.unwrap_or_default();
        let (plan, residuals, took_ns) = answer_exploration(exploration, &settings);
        let mut answer = trial_answer(exploration, now_ns);
        answer.patch_count = residuals.len().min(MAX_PATCHES) as u32;
        for (slot, r) in answer.patch_residual_mm.iter_mut().zip(&residuals) {
            *slot = *r;
        }
        answer.local_geometry_ns = took_ns;
        match plan {
            Ok(plan) => {
                let p = plan.motion.translation.vector;
                let q: UnitQuaternion<f32> = plan.motion.rotation;
                answer.decision = ipc::Decision::LocalGeometry as u32;
                answer.position = [p.x, p.y, p.z];
                answer.orientation = [q.w, q.i, q.j, q.k];
                answer.spread = plan.spread_change;
            }
            Err(e) => tracing::info!(trial = exploration.header.trial, "no local plan: {e}"),
        }
        // Bounded by the planner's neighbourhood of the explored grasp, not by the
        // database's envelope; still a well-formed message.
        answer.validate().map_err(Rejected::Unsafe)?;
        Ok(answer)
    }

    /// A tactile frame arrived (the same frames the stability process judges).
    pub fn on_frame(&mut self, frame: &TactileFrame) -> Result<(), Rejected> {
        self.counters.frames += 1;
        let result = self.accept_frame(frame);
        self.counters.rejected += result.is_err() as u64;
        result
    }

    fn accept_frame(&mut self, frame: &TactileFrame) -> Result<(), Rejected> {
        frame.validate()?;
        let (t, a, s) = key(&frame.header);
        match self.latest.iter().position(|f| f.header.trial == t) {
            Some(i) => {
                let l = &self.latest[i].header;
                if (a, s) < (l.attempt, l.seq) {
                    return Err(Rejected::Stale {
                        trial: t,
                        attempt: a,
                        seq: s,
                    });
                }
                self.latest.remove(i);
            }
            None if self.latest.len() >= RECENT_TRIALS => {
                self.latest.remove(0);
            }
            None => {}
        }
        self.latest.push(*frame);
        Ok(())
    }

    /// A verdict arrived: an unstable one on the latest frame is answered with an adjustment
    /// (or "close enough" / "no similar experience"); a stable one needs no answer.
    pub fn on_verdict(
        &mut self,
        verdict: &StabilityVerdict,
        now_ns: u64,
    ) -> Result<Option<Adjustment>, Rejected> {
        self.counters.verdicts += 1;
        let result = self.answer(verdict, now_ns);
        match &result {
            Ok(Some(_)) => self.counters.answered += 1,
            Err(Rejected::Unsafe(_)) => self.counters.withheld += 1,
            Err(_) => self.counters.rejected += 1,
            Ok(None) => {}
        }
        result
    }

    fn answer(
        &self,
        verdict: &StabilityVerdict,
        now_ns: u64,
    ) -> Result<Option<Adjustment>, Rejected> {
        verdict.validate()?;
        // A stable verdict needs no answer, nor the frame (which a quick sender's next frame
        // may already have replaced).
        if verdict.stable != 0 {
            return Ok(None);
        }
        let (trial, attempt, seq) = key(&verdict.header);
        let frame = self
            .latest
            .iter()
            .find(|f| key(&f.header) == (trial, attempt, seq))
            .ok_or(Rejected::NoFrame {
                trial,
                attempt,
                seq,
            })?;
        let answer = self.adjustment_for(frame, verdict, now_ns);
        self.check_answer(&answer).map_err(Rejected::Unsafe)?;
        Ok(Some(answer))
    }

    /// What every answer must pass before it is sent: a well-formed message, within the
    /// database's envelope.
    pub fn check_answer(&self, answer: &Adjustment) -> Result<(), MessageError> {
        answer.validate()?;
        self.limits.check(answer)
    }

    /// Algorithm 1 on the frame an unstable verdict judged. Far from all experience the hand
    /// is asked to explore (the local-geometry path, when on) only if the verdict is
    /// confident the grasp fails: exploring lets go of the object, and one the closure has
    /// tipped may fall (the canteen), where lifting it as it is would have held.
    pub fn adjustment_for(
        &self,
        frame: &TactileFrame,
        verdict: &StabilityVerdict,
        now_ns: u64,
    ) -> Adjustment {
        let (contacts, cells) = frame.active_contacts();
        let query = ExperienceQuery::new(self.db.data(), self.settings);
        let r = query.query(&ActualGrasp {
            spread: frame.joints[0],
            contacts,
            cells,
        });
        let q = r.adjustment.orientation.quaternion();
        let p = r.adjustment.position_mm;
        Adjustment {
            header: Header {
                sent_ns: now_ns,
                ..frame.header
            },
            decision: match r.decision {
                Decision::CloseEnough => ipc::Decision::CloseEnough,
                Decision::Adjust => ipc::Decision::Adjust,
                Decision::NoSimilarExperience
                    if self.local_geometry.is_some() && verdict.confidently_unstable != 0 =>
                {
                    ipc::Decision::Explore
                }
                Decision::NoSimilarExperience => ipc::Decision::NoSimilarExperience,
            } as u32,
            nearest_stable_distance: wire_distance(r.nearest_stable_distance),
            nearest_experience_distance: wire_distance(r.nearest_distance),
            _pad: 0,
            position: [p.x, p.y, p.z],
            orientation: [q.w, q.i, q.j, q.k],
            spread: r.adjustment.spread_rad,
            frame_sent_ns: frame.header.sent_ns,
            verdict_received_ns: now_ns,
            patch_count: 0,
            patch_residual_mm: [0.0; ipc::MAX_PATCHES],
            _pad2: 0,
            local_geometry_ns: 0,
        }
    }
}

/// "No similar experience" to an exploration, with the identity motion: what the local path
/// answers before it has a plan.
fn trial_answer(exploration: &ExplorationResult, now_ns: u64) -> Adjustment {
    Adjustment {
        header: Header {
            sent_ns: now_ns,
            ..exploration.header
        },
        verdict_received_ns: now_ns,
        ..Adjustment::no_local_plan(exploration)
    }
}
