//! The eigengrasp planner, after GraspIt!'s EigenGrasp planner (Ciocarlie and Allen): a
//! search over the Barrett's hand pose (6 DOF) and its two eigengrasps (spread, closure),
//! guided by a contact energy and checked by a guarded closure and the quasi-static
//! analysis of `grasp_quality`.
//!
//! It plans on a [`PlanningTarget`]: anything that can say where its surface is and close
//! the hand on itself. [`ObjectTarget`] is a world object (primitive, parts or mesh) on its
//! table; a set of reconstructed surface patches is another.
//!
//! Units: mm, radians, kg. Poses are in the target's frame unless named otherwise.

pub mod eigengrasp;
pub mod energy;
pub mod object_target;
pub mod search;
pub mod settings;
pub mod target;

pub use eigengrasp::Posture;
pub use energy::{ContactEnergy, HandState};
pub use grasp_quality::GraspAnalysis;
pub use object_target::ObjectTarget;
pub use search::{holding_at, plan, plan_screened};
pub use settings::{Neighbourhood, Plan, PlanError, PlannedGrasp, PlannerSettings, PoseRobustness};
pub use target::{CloseError, ClosedHand, PlanningTarget, SupportPlane, SurfacePoint, TargetLoad};
