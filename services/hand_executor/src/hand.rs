//! The simulated hand behind `trial::Hand`: one object at its true pose in the quasi-static
//! world. It alone (with the oracle judge beside it) touches the truth.

use crate::tactile_frame;
use ipc::{Header, StabilityVerdict, TactileFrame};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::sync::Arc;
use trial::{Hand, HandError, HoldOutcome};
use world::{GraspAnalysis, GraspOutcome, Object, PoseError, SimWorld, WorldSettings};

/// The simulated hand: one object at its true pose in a quasi-static world.
#[derive(Debug, Clone)]
pub struct SimHand {
    world: SimWorld,
    at: Option<(Isometry3<f32>, f32)>,
    closed: Option<GraspOutcome>,
}

impl SimHand {
    pub fn new(
        object: Arc<Object>,
        error: PoseError,
        table: bool,
        settings: WorldSettings,
    ) -> Self {
        SimHand {
            world: SimWorld::new(object, error, table, settings),
            at: None,
            closed: None,
        }
    }

    /// The world this hand grasps in (the simulated truth).
    pub fn world(&self) -> &SimWorld {
        &self.world
    }

    /// The last closure, with what the simulator knows of it.
    pub fn closed(&self) -> Option<&GraspOutcome> {
        self.closed.as_ref()
    }

    /// A judge that asks the simulated truth instead of the tactile estimate (an upper bound
    /// for what a stability classifier can do).
    pub fn oracle_judge(&self) -> OracleJudge {
        OracleJudge {
            world: self.world.clone(),
        }
    }
}

impl Hand for SimHand {
    fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<(), HandError> {
        self.closed = None;
        let pose = self
            .world
            .simulator
            .guarded_approach_from(&self.world.scene, goal, spread, backoff_mm)
            .map_err(|e| HandError::Blocked { why: e.to_string() })?;
        self.at = Some((pose, spread));
        Ok(())
    }

    fn close(&mut self) -> Result<TactileFrame, HandError> {
        let (pose, spread) = self.at.ok_or(HandError::NotClosed)?;
        let outcome = self.world.close_at(pose, spread);
        let frame = tactile_frame(Header::default(), &outcome);
        self.closed = Some(outcome);
        Ok(frame)
    }

    fn open(&mut self) {
        self.closed = None;
    }

    fn lift_and_shake(&mut self) -> Result<HoldOutcome, HandError> {
        let closed = self.closed.as_ref().ok_or(HandError::NotClosed)?;
        Ok(hold_outcome(&self.world.analyse(closed)))
    }
}

/// The quasi-static world's answer to "how does it hold?": lift and shake are the resistance
/// program's; a grasp without force closure moves in the hand (the paper's 0.5).
pub fn hold_outcome(a: &GraspAnalysis) -> HoldOutcome {
    HoldOutcome {
        lifted: a.lift_ok,
        held_through_shake: a.lift_ok && a.shake_ok,
        moved_in_hand: !a.force_closure,
        force_closure: Some(a.force_closure),
        epsilon: Some(a.epsilon as f32),
    }
}

/// Judges a frame by the simulated truth: the grasp at the frame's hand pose and joints,
/// analysed with the true contacts. Stable = force closure and holds through lift and shake.
#[derive(Debug, Clone)]
pub struct OracleJudge {
    world: SimWorld,
}

impl OracleJudge {
    /// The oracle of a world (the same world the hand grasps in).
    pub fn of_world(world: SimWorld) -> Self {
        OracleJudge { world }
    }

    /// The truth's analysis of the grasp a frame was read from.
    pub fn analyse(&self, frame: &TactileFrame) -> GraspAnalysis {
        let p = &frame.hand_pose;
        let hand_pose = Isometry3::from_parts(
            Translation3::new(p[0], p[1], p[2]),
            UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
        );
        let joints = hand::HandJoints::from_recorded(frame.joints);
        self.world.analyse_hand(&hand_pose, &joints)
    }
}

impl trial::Judge for OracleJudge {
    fn judge(&mut self, frame: &TactileFrame) -> StabilityVerdict {
        let a = self.analyse(frame);
        let now = ipc::now_ns();
        StabilityVerdict {
            header: Header {
                sent_ns: now,
                ..frame.header
            },
            stable: (a.force_closure && a.lift_ok && a.shake_ok) as u32,
            score: a.epsilon as f32,
            frame_sent_ns: frame.header.sent_ns,
            frame_received_ns: now,
        }
    }
}
