//! The hand (and arm) the executor drives. The simulated hand implements it; a real Barrett
//! driver can replace it without touching the executor.

use nalgebra::Isometry3;
use std::sync::Arc;
use world::{GraspOutcome, Object, PoseError, SimWorld, WorldSettings};

/// A motion the hand could not make.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum HandError {
    #[error("guarded move blocked: {0}")]
    Blocked(String),
    #[error("the hand has not closed on anything yet")]
    NotClosed,
}

/// What the executor asks of a hand.
pub trait Hand {
    /// Opens the fingers to `spread`, moves to `backoff_mm` behind `goal` (world) with its
    /// orientation, then approaches it until contact or arrival.
    fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<(), HandError>;
    /// Closes the fingers until they are blocked, and reads the pads.
    fn close(&mut self) -> Result<GraspOutcome, HandError>;
    /// Opens the fingers.
    fn open(&mut self);
    /// Lifts the object: true when it stays in the hand.
    fn lift(&mut self) -> Result<bool, HandError>;
    /// Shakes it (the last arm joint through +-60 deg): true when it stays in the hand.
    fn shake(&mut self) -> Result<bool, HandError>;
    /// Whether the object is held with force closure (moves in hand otherwise; the paper's
    /// 0.5 score). A real hand would tell this from slip on the pads.
    fn held_firmly(&mut self) -> Result<bool, HandError>;
}

/// The simulated hand: one object at its true pose in a quasi-static world.
#[derive(Debug)]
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

    fn analysis(&self) -> Result<world::GraspAnalysis, HandError> {
        let closed = self.closed.as_ref().ok_or(HandError::NotClosed)?;
        Ok(self.world.analyse(closed))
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
            .map_err(|e| HandError::Blocked(e.to_string()))?;
        self.at = Some((pose, spread));
        Ok(())
    }

    fn close(&mut self) -> Result<GraspOutcome, HandError> {
        let (pose, spread) = self.at.ok_or(HandError::NotClosed)?;
        let outcome = self.world.close_at(pose, spread);
        self.closed = Some(outcome.clone());
        Ok(outcome)
    }

    fn open(&mut self) {
        self.closed = None;
    }

    fn lift(&mut self) -> Result<bool, HandError> {
        Ok(self.analysis()?.lift_ok)
    }

    fn shake(&mut self) -> Result<bool, HandError> {
        Ok(self.analysis()?.shake_ok)
    }

    fn held_firmly(&mut self) -> Result<bool, HandError> {
        Ok(self.analysis()?.force_closure)
    }
}

/// The paper's score: 0 when the object falls during the lift or the shake; 0.5 when it stays
/// but moves in the hand (here: held, but not in force closure, so any disturbance beyond
/// gravity moves it); 1 when it stays put throughout.
pub fn score(lifted: bool, shaken: bool, firm: bool) -> f32 {
    match (lifted && shaken, firm) {
        (false, _) => 0.0,
        (true, false) => 0.5,
        (true, true) => 1.0,
    }
}
