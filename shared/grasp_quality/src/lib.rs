//! Quasi-static grasp analysis from contacts alone: contact wrenches with linearised friction
//! cones (`wrench`), the Ferrari-Canny epsilon of the grasp wrench space (`hull`), whether
//! the contacts can resist given external wrenches under force limits (`resist`), and the
//! choice of contacts that stand for a patch (`select`).
//!
//! Everything here takes contacts and a centre of mass in the hand frame: it knows no
//! object's true pose. The simulator (`world`) calls it with the true contacts to score a
//! grasp; the stability estimate and the planner call it with what they sensed or assumed.
//!
//! Units: mm, N, kg.

pub mod hull;
pub mod resist;
pub mod select;
pub mod wrench;

pub use hull::{origin_depth, Wrench};
pub use resist::{resist_wrench, ResistOutcome};
pub use select::spread_out;
pub use wrench::{
    analyse_grasp, analyse_grasp_if_holds, contact_wrenches, force_group, GraspAnalysis,
    ObjectContact, QualitySettings,
};
