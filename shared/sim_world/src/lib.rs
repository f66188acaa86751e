//! The simulated world: what only the simulator knows. The pose error and the object's true
//! pose (`pose_error`), a grasp executed in the true scene and scored with the quasi-static
//! analysis of `grasp_quality` on the true contacts (`execute`), the tactile pads' reading of
//! those contacts (`sensing`), and the dynamic trial in rapier3d (`dynamics`).
//!
//! What any process may know (object models, the catalog, grasps in the object frame, a hand
//! closing on a model) is the `world` crate; the settings, as plain data, are `sim_settings`.
//! Only the hand executor's simulated hand, the database builder and the offline tools use
//! this one; `.ci/layering` checks that perception, stability, experience_query and
//! grasp_planner do not link it.
//!
//! Units: mm, radians (degrees only where a name says `_deg`), kg, N.

pub mod dynamics;
pub mod execute;
pub mod pose_error;
pub mod sensing;

pub use execute::{analyse_in_scene, residual, GraspOutcome, SimWorld, WorldSettings};
pub use pose_error::PoseError;
pub use sensing::{TactileReading, TactileSettings};
pub use sim_settings::BadSetting;
