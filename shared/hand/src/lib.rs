//! The Barrett BH8-280 hand: its numbers (`barrett`), forward kinematics (`kinematics`),
//! link collision shapes (`links`) and the 96 tactile cells (`tactile`).
//!
//! Units: millimetres and radians; poses are in the hand (palm) frame unless named otherwise.

pub mod barrett;
pub mod kinematics;
pub mod links;
pub mod parry_bridge;
pub mod pose;
pub mod tactile;

pub use kinematics::{Finger, HandJoints, JointError, LinkId, RECORDED_JOINTS};
pub use links::{hand_colliders, link_collider, LinkCollider};
pub use pose::{pose_from_array, pose_to_array};
pub use tactile::{tactile_cells, TactileCell, CELLS_PER_PAD, CELL_COUNT};
