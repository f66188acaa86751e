//! The simulated world the hand grasps in: objects on a table (`object`, `catalog`), grasps
//! in the object frame (`grasp`), guarded approach and closure (`closure`), the tactile pads
//! (`sensing`). `execute` ties them into one grasp and scores it with the quasi-static
//! analysis of `grasp_quality`, given the true contacts.
//!
//! Units: mm, radians (degrees only where a name says `_deg`), kg, N.

pub mod catalog;
pub mod closure;
pub mod dynamics;
pub mod ellipsoid;
pub mod execute;
pub mod geometry;
pub mod grasp;
pub mod object;
pub mod scene;
pub mod sensing;

pub use catalog::{default_objects_dir, load_object, CatalogObject, SpecError, NOVEL_OBJECTS};
pub use closure::{ClosureSettings, FingerStop, HandSimulator, MotionError};
pub use execute::{analyse_in_scene, residual, GraspOutcome, SimWorld, WorldSettings};
pub use grasp::{GraspPose, GraspSpec};
pub use grasp_quality::{GraspAnalysis, QualitySettings};
pub use object::{Object, PoseError, Primitive};
pub use scene::Scene;
pub use sensing::{TactileReading, TactileSettings};
