//! Quasi-static grasp analysis: contact wrenches with linearised friction cones, the
//! Ferrari-Canny epsilon of the L1 grasp wrench space, and whether the contacts can hold the
//! object's weight during the lift and the shake under the hand's force limits.

pub mod hull;
pub mod resist;
pub mod wrench;

pub use resist::{resist_wrench, ResistOutcome};
pub use wrench::{analyse_grasp, contact_wrenches, GraspAnalysis, ObjectContact, QualitySettings};
