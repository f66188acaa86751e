//! The experience-query process's state, without the transport: it keeps the latest tactile
//! frame of each attempt and answers an unstable verdict on that frame, and an exploration,
//! with the `advice` crate's [`ExperienceAdvisor`] (Algorithm 1, the local-geometry path).
//! The process binary only moves messages in and out.
//!
//! Stateless between trials: a restarted process picks up with the next frame (DESIGN,
//! "Trial protocol and faults"). Frames and verdicts that fail validation, or frames older
//! (attempt, seq) than the latest of their trial, are dropped and counted. Staleness is
//! judged within a trial only, over the last few trials: a frame with a trial number from
//! the future takes one slot and is forgotten, it cannot make every later frame "stale".
//! Every answer is checked against the database's envelope (the largest stored
//! adjustment) before it leaves: one outside it is dropped and counted, never sent.

use advice::{ExperienceAdvisor, LocalGeometrySettings};
use experience::query::QuerySettings;
use experience::ExperienceDb;
use ipc::{
    Adjustment, AdjustmentLimits, ExplorationResult, Header, MessageError, StabilityVerdict,
    TactileFrame,
};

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

/// The service's state: the advisor, the latest frames, the last exploration's answer.
#[derive(Debug)]
pub struct ExperienceQueryService {
    advisor: ExperienceAdvisor,
    /// The latest frame of each of the last `RECENT_TRIALS` trials, oldest first.
    latest: Vec<TactileFrame>,
    /// The last exploration's answer: the executor sends an exploration again when the answer
    /// is late, and planning it again would only make it later.
    last_local: Option<Adjustment>,
    pub counters: Counters,
}

impl ExperienceQueryService {
    /// The service over `db`, its answers held to the database's envelope.
    pub fn new(db: ExperienceDb, settings: QuerySettings) -> Self {
        Self::over(ExperienceAdvisor::new(db, settings))
    }

    pub fn with_limits(
        db: ExperienceDb,
        settings: QuerySettings,
        limits: AdjustmentLimits,
    ) -> Self {
        Self::over(ExperienceAdvisor::with_limits(db, settings, limits))
    }

    fn over(advisor: ExperienceAdvisor) -> Self {
        ExperienceQueryService {
            advisor,
            latest: Vec::with_capacity(RECENT_TRIALS),
            last_local: None,
            counters: Counters::default(),
        }
    }

    /// The envelope answers are held to.
    pub fn limits(&self) -> AdjustmentLimits {
        self.advisor.limits()
    }

    /// With (Some) or without (None) the local-geometry path.
    pub fn with_local_geometry(mut self, settings: Option<LocalGeometrySettings>) -> Self {
        self.advisor = self.advisor.with_local_geometry(settings);
        self
    }

    /// The answers' logic, for in-process callers.
    pub fn advisor(&self) -> &ExperienceAdvisor {
        &self.advisor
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

    fn answer_exploration(
        &self,
        exploration: &ExplorationResult,
        now_ns: u64,
    ) -> Result<Adjustment, Rejected> {
        exploration.validate()?;
        self.advisor
            .answer_exploration(exploration, now_ns)
            .map_err(Rejected::Unsafe)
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
        let answer = self.advisor.adjustment_for(frame, verdict, now_ns);
        self.advisor
            .check_answer(&answer)
            .map_err(Rejected::Unsafe)?;
        Ok(Some(answer))
    }
}
