//! The dynamic trial: the object as a rigid body on the table under gravity, the hand's
//! fingers driven at their joints with bounded torque (the TorqueSwitch breakaway, the coupled
//! distal), the palm following the arm's motion (kinematic), in rapier3d. Closure can push,
//! slide or tip the object; lift and shake move it in the hand or drop it, and the score is
//! measured from what happened.
//!
//! - `bodies`: the rapier world: table, object (its parts as colliders, its mass and inertia),
//!   palm and finger links with their revolute joints.
//! - `fingers`: one finger's drive: bounded torque, coupled distal, TorqueSwitch.
//! - `trial`: `DynamicWorld`, the trial's motions (guarded approach, closure, opening, lift,
//!   shake) and the tracking of the object in the hand.
//!
//! Units: the world stays in mm (rapier's `length_unit` = 1000, gravity -9810 mm/s^2) so the
//! simulator's shapes serve as colliders unchanged; masses in kg, so forces come out in
//! kg mm/s^2 = mN and torques in kg mm^2/s^2 = uN m. `N` and `N_M` convert, here only.

pub mod bodies;
pub mod fingers;
pub mod trial;

pub use trial::{ClosureMotion, DynamicOutcome, DynamicWorld, Phase};

pub use sim_settings::dynamics::{DynamicsSettings, ScoreThresholds};
pub use sim_settings::BadSetting;

/// One newton in the physics world's force unit (kg mm / s^2).
pub const N: f32 = 1e3;
/// One newton metre in its torque unit (kg mm^2 / s^2).
pub const N_M: f32 = 1e6;
/// Gravity, mm/s^2.
pub const GRAVITY_MM_S2: f32 = 9810.0;
