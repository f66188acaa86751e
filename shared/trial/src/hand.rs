//! The hand (and arm) the trial loop drives. The simulated hand implements it; a real
//! Barrett driver can replace it without touching the loop.
//!
//! A grasp closes in two phases: `close` closes to touch (each finger stops at its first
//! tactile contact, or where its joint stalls at a light torque: the object is felt where it
//! stands, and that frame is judged), and only when the loop leaves to lift does
//! `squeeze_lift_and_shake` close on at the full drive torque, lift and shake. A real Barrett
//! does the same with its pads and its strain gauges.

use ipc::{MotionPhase, TactileFrame};
use nalgebra::Isometry3;

/// A motion or reading the hand could not make.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HandError {
    /// The guarded move could not start: the hand would start inside the object or the
    /// table. Choose another goal or a shorter back-off.
    #[error("guarded move blocked: {why}")]
    Blocked { why: String },
    /// Closing, lifting or reading before a guarded move reached the object.
    #[error("the hand has not closed on anything yet: move it first")]
    NotClosed,
}

/// How the object held when the hand lifted and shook it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldOutcome {
    /// Still in the hand at the end of the lift.
    pub lifted: bool,
    /// Still in the hand at the end of the shake.
    pub held_through_shake: bool,
    /// It moved in the hand (the paper's 0.5). The quasi-static simulation counts a grasp
    /// without force closure as moving: any disturbance beyond gravity moves it.
    pub moved_in_hand: bool,
    /// Force closure of the grasp, when the hand can know it (the simulation's truth).
    pub force_closure: Option<bool>,
    /// Ferrari-Canny epsilon of the grasp, when the hand can know it.
    pub epsilon: Option<f32>,
    /// Largest displacement of the object in the hand from the end of the closure to the end
    /// of the shake, mm, when measured (the dynamic simulation; a real hand with a camera).
    pub max_displacement_mm: Option<f32>,
    /// Largest rotation of the object in the hand over the same time, deg, when measured.
    pub max_rotation_deg: Option<f32>,
    /// The first phase in which the object moved more than the score's thresholds (the final
    /// closure, the squeeze, the lift, the shake; `Never`), when measured.
    pub moved_during: Option<MotionPhase>,
    /// Where it fell (`Lift`, `Shake`, or `Never`).
    pub dropped_at: MotionPhase,
}

/// How far a closure to touch moved the object in the world: its centre of mass, mm, and its
/// orientation, deg (the simulation's truth; a real hand with a camera could tell).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClosureMotion {
    pub push_mm: f32,
    pub turn_deg: f32,
}

impl HoldOutcome {
    /// The paper's score: 0 dropped during the lift or the shake, 0.5 held but moving in the
    /// hand, 1 stable throughout.
    pub fn score(&self) -> f32 {
        if !(self.lifted && self.held_through_shake) {
            0.0
        } else if self.moved_in_hand {
            0.5
        } else {
            1.0
        }
    }

    /// Why the score is below 1 (`None` when it is 1).
    pub fn reason(&self) -> ipc::FailReason {
        use ipc::FailReason as R;
        match (self.lifted, self.held_through_shake, self.moved_in_hand) {
            (false, _, _) => R::DroppedOnLift,
            (true, false, _) => R::DroppedOnShake,
            // Not measured, judged: the quasi-static stand-in for moving in the hand.
            (true, true, true)
                if self.max_displacement_mm.is_none() && self.force_closure == Some(false) =>
            {
                R::NotForceClosure
            }
            (true, true, true) => R::MovedInHand,
            (true, true, false) => R::None,
        }
    }
}

/// What the trial loop asks of a hand.
pub trait Hand {
    /// Opens the fingers to `spread`, moves to `backoff_mm` behind `goal` (world) with its
    /// orientation, then approaches it until contact or arrival.
    fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<(), HandError>;
    /// Closes to touch: each finger closes until its tactile cells register contact (or its
    /// joint stalls at a light torque) and stops there, without squeezing; reads the pads:
    /// joints, readings, contacts and hand pose (the loop stamps the header; the frame's
    /// `closure_phase` is `Touch`).
    fn close(&mut self) -> Result<TactileFrame, HandError>;
    /// How far the last `close` moved the object, when the hand can know it.
    fn last_closure_motion(&self) -> Option<ClosureMotion> {
        None
    }
    /// Opens the fingers.
    fn open(&mut self);
    /// Squeezes with the full drive torque from where the fingers touched, lifts the object
    /// and shakes it (the last arm joint through +-60 deg).
    fn squeeze_lift_and_shake(&mut self) -> Result<HoldOutcome, HandError>;
    /// Whether the object stands on the work table, the plane z = 0 of the world frame
    /// (the robot's own set-up, not the object's pose).
    fn on_table(&self) -> bool {
        false
    }
}
