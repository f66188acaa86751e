//! Algorithm 1 as a message: the adjustment an unstable verdict's frame gets from the
//! experience database, and the plan an exploration gets from its local geometry, each held
//! to its bounds before it is given.

use crate::patches::{answer_exploration, LocalGeometrySettings};
use experience::query::{down_in_hand, ActualGrasp, Decision, ExperienceQuery, QuerySettings};
use experience::ExperienceDb;
use ipc::{
    Adjustment, AdjustmentLimits, ExplorationResult, Header, MessageError, StabilityVerdict,
    TactileFrame, MAX_PATCHES,
};
use nalgebra::UnitQuaternion;

/// The database, the query's settings, the envelope answers are held to, and whether the
/// local-geometry path is on.
#[derive(Debug)]
pub struct ExperienceAdvisor {
    db: ExperienceDb,
    settings: QuerySettings,
    limits: AdjustmentLimits,
    /// Far from all experience: ask for an exploration and plan on the local geometry
    /// (None: answer "no similar experience", the paper's pipeline without Section IV-C).
    local_geometry: Option<LocalGeometrySettings>,
}

/// A distance as the wire carries it: infinite as `f32::MAX`.
fn wire_distance(d: f32) -> f32 {
    if d.is_finite() {
        d
    } else {
        f32::MAX
    }
}

impl ExperienceAdvisor {
    /// The advisor over `db`, its answers held to the database's envelope (the largest
    /// stored adjustment), the local-geometry path on.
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
        ExperienceAdvisor {
            db,
            settings,
            limits,
            local_geometry: Some(LocalGeometrySettings::default()),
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

    /// What every answer to a verdict must pass before it is sent: a well-formed message,
    /// within the database's envelope.
    pub fn check_answer(&self, answer: &Adjustment) -> Result<(), MessageError> {
        answer.validate()?;
        self.limits.check(answer)
    }

    /// The answer to an exploration: the adjustment planned on its local geometry, or "no
    /// similar experience" when nothing could be planned. An error is a malformed
    /// exploration or an answer that is no well-formed message; never sent.
    pub fn answer_exploration(
        &self,
        exploration: &ExplorationResult,
        now_ns: u64,
    ) -> Result<Adjustment, MessageError> {
        exploration.validate()?;
        let settings = self.local_geometry.unwrap_or_default();
        let (plan, residuals, took_ns) = answer_exploration(exploration, &settings);
        let mut answer = Adjustment {
            header: Header {
                sent_ns: now_ns,
                ..exploration.header
            },
            verdict_received_ns: now_ns,
            ..Adjustment::no_local_plan(exploration)
        };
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
        answer.validate()?;
        Ok(answer)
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
            down: down_in_hand(&frame.hand_pose),
        });
        let q = r.adjustment.orientation.quaternion();
        let p = r.adjustment.position_mm;
        let decision = match r.decision {
            Decision::CloseEnough => ipc::Decision::CloseEnough,
            Decision::Adjust => ipc::Decision::Adjust,
            Decision::NoSimilarExperience
                if self.local_geometry.is_some() && verdict.confidently_unstable != 0 =>
            {
                ipc::Decision::Explore
            }
            Decision::NoSimilarExperience => ipc::Decision::NoSimilarExperience,
        };
        let header = Header {
            sent_ns: now_ns,
            ..frame.header
        };
        Adjustment {
            nearest_stable_distance: wire_distance(r.nearest_stable_distance),
            nearest_experience_distance: wire_distance(r.nearest_distance),
            frame_sent_ns: frame.header.sent_ns,
            verdict_received_ns: now_ns,
            ..Adjustment::moving(
                header,
                decision,
                [p.x, p.y, p.z],
                [q.w, q.i, q.j, q.k],
                r.adjustment.spread_rad,
            )
        }
    }
}

/// In-process, as the trial loop asks: the answer stamped at time 0, an exploration's
/// answer that could not be given taken as "no similar experience".
impl trial::Advisor for &ExperienceAdvisor {
    fn advise(&mut self, frame: &TactileFrame, verdict: &StabilityVerdict) -> Adjustment {
        self.adjustment_for(frame, verdict, 0)
    }

    fn explored(&mut self, exploration: &ExplorationResult) -> Adjustment {
        self.answer_exploration(exploration, 0)
            .unwrap_or_else(|_| Adjustment::no_local_plan(exploration))
    }
}
