//! What the planner plans on: the [`PlanningTarget`] trait.
//!
//! The planner never sees a simulator: it asks the target where its surface is (for the
//! contact energy), closes the hand on it (the guarded approach and closure, as the hand
//! executor would run them) and analyses the contacts that come back with the target's load.
//! A world object implements it (`ObjectTarget`); so can a set of surface patches
//! reconstructed by exploration, in the hand frame, with `allowed` saying which contacts lie
//! on what was actually sensed.

use grasp_quality::ObjectContact;
use hand::HandJoints;
use nalgebra::{Isometry3, Point3, Vector3};

/// The nearest point of a target's surface to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfacePoint {
    /// The surface point, target frame, mm.
    pub point: Point3<f32>,
    /// The outward unit normal of the surface there, target frame.
    pub normal: Vector3<f32>,
    /// The query point lies inside the target (it penetrates by its distance to `point`).
    pub query_inside: bool,
}

impl SurfacePoint {
    /// Signed distance of `query` from the surface: negative inside.
    pub fn signed_distance(&self, query: &Point3<f32>) -> f32 {
        let d = (query - self.point).norm();
        if self.query_inside {
            -d
        } else {
            d
        }
    }
}

/// What the quasi-static analysis needs to know of the object, target frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetLoad {
    pub centre_of_mass: Point3<f32>,
    /// Largest distance from the centre of mass to the surface, mm (the torque scale).
    pub max_radius_mm: f32,
    pub mass_kg: f32,
    /// Direction of gravity while the object is held, unit, target frame.
    pub gravity: Vector3<f32>,
}

/// A plane the hand may not cross: the table under the object. Free space is on the side
/// `normal` points to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SupportPlane {
    pub point: Point3<f32>,
    /// Unit normal pointing away from the support, into free space.
    pub normal: Vector3<f32>,
}

impl SupportPlane {
    /// Height of `p` above the plane (negative below it).
    pub fn height(&self, p: &Point3<f32>) -> f32 {
        (p - self.point).dot(&self.normal)
    }
}

/// The hand closed on the target by [`PlanningTarget::close_hand`].
#[derive(Clone, Debug, PartialEq)]
pub struct ClosedHand {
    /// Where the guarded approach stopped, target frame: the grasp's hand pose.
    pub hand_pose: Isometry3<f32>,
    /// The joints after the guarded closure (TorqueSwitch as the hand runs it).
    pub joints: HandJoints,
    /// Link-target contacts in the hand frame, as the quasi-static analysis takes them.
    pub contacts: Vec<ObjectContact>,
    /// The approach was stopped by the support (the table), not by the target: the table
    /// blocks this approach.
    pub stopped_by_support: bool,
}

/// A closure that could not be run.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CloseError {
    #[error("the approach cannot start: the open hand already touches the target or its support {backoff_mm} mm before the goal")]
    ApproachStartBlocked { backoff_mm: f32 },
}

/// Something the planner can plan a grasp on. All poses and points in the target's frame;
/// the planner's grasps come back in that frame.
///
/// This is the planner's API towards its targets; it stays stable.
pub trait PlanningTarget {
    /// The nearest surface point to `point`, with its outward normal; None when the target
    /// has no surface near enough to matter (the energy then counts the point as far away).
    fn nearest_surface(&self, point: &Point3<f32>) -> Option<SurfacePoint>;

    /// Axis-aligned bounds of the surface (where the planner looks for grasps).
    fn bounds(&self) -> (Point3<f32>, Point3<f32>);

    /// The object's mass, centre of mass, torque scale and the direction of gravity.
    fn load(&self) -> TargetLoad;

    /// The support the hand may not cross (the table), if any. The planner rejects hand poses
    /// whose open hand, anywhere along its approach, would lie below it.
    fn support(&self) -> Option<SupportPlane>;

    /// Runs the grasp the hand executor would run: the open hand at `spread` approaches
    /// `goal` along its palm normal (hand z) from the target's back-off distance, stops at
    /// first contact or at the goal, and closes its fingers (guarded, TorqueSwitch).
    fn close_hand(&self, goal: &Isometry3<f32>, spread: f32) -> Result<ClosedHand, CloseError>;

    /// Whether a contact at `point` counts: on a set of reconstructed patches, only points on
    /// the patches do (the object beyond them is unknown). The planner rejects closures with a
    /// contact outside, and the energy treats surface points outside as missing.
    fn allowed(&self, _point: &Point3<f32>) -> bool {
        true
    }
}
