//! What any process may know of the objects the hand grasps: object models and their meshes
//! (`object`, `geometry`, `ellipsoid`), the catalog of specs (`catalog`), grasps in the
//! object frame (`grasp`), a scene of a model at a believed pose on the table (`scene`) and
//! a hand closing on it (`closure`), as GraspIt! does for planning.
//!
//! The truth (the pose error, the object's true pose, its physics, the pads' reading of true
//! contacts) is the `sim_world` crate's.
//!
//! Units: mm, radians (degrees only where a name says `_deg`), kg, N.

pub mod catalog;
pub mod closure;
pub mod contacts;
pub mod ellipsoid;
pub mod geometry;
pub mod grasp;
pub mod mesh;
pub mod object;
pub mod scene;

pub use catalog::{default_objects_dir, load_object, CatalogObject, SpecError, NOVEL_OBJECTS};
pub use closure::{ClosureSettings, FingerStop, HandSimulator, MotionError};
pub use grasp::{GraspPose, GraspSpec};
pub use grasp_quality::{GraspAnalysis, QualitySettings};
pub use object::{Object, Primitive};
pub use scene::Scene;
