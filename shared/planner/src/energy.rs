//! The contact energy of a hand pose and posture on a target, after GraspIt!'s: each virtual
//! contact adds its distance to the surface (penetration counts more) and how far its normal
//! is from facing the surface. Poses whose open hand would cross the support anywhere along
//! the approach have infinite energy: the table blocks them.

use crate::eigengrasp::{place_contacts, virtual_contacts, Posture, VirtualContact};
use crate::target::{PlanningTarget, SupportPlane};
use hand::{HandJoints, LinkId};
use nalgebra::{Isometry3, Point3, Translation3};

/// Distance at which a virtual contact costs as much as one facing away from the surface, mm.
const DISTANCE_SCALE_MM: f32 = 10.0;
/// Penetration costs this many times more than the same distance outside.
const PENETRATION_FACTOR: f32 = 4.0;
/// Cost of a contact with no usable surface point (none near, or outside the allowed region),
/// and the most one distance term adds.
const MISSING_COST: f32 = 6.0;
/// The hand must stay this far above the support along the whole approach, mm.
const SUPPORT_MARGIN_MM: f32 = 0.5;
/// Cost per mm of a closing link below the support.
const BELOW_SUPPORT_COST_PER_MM: f32 = 0.5;

/// A hand pose (target frame) and its posture: one point of the search space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandState {
    pub pose: Isometry3<f32>,
    pub posture: Posture,
}

/// Evaluates the contact energy on one target.
pub struct ContactEnergy<'a, T: PlanningTarget + ?Sized> {
    target: &'a T,
    contacts: Vec<VirtualContact>,
    support: Option<SupportPlane>,
    /// Corner points of every link's collider, link frame.
    corners: Vec<(LinkId, Vec<Point3<f32>>)>,
    approach_backoff_mm: f32,
}

impl<T: PlanningTarget + ?Sized> std::fmt::Debug for ContactEnergy<'_, T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ContactEnergy")
            .field("contacts", &self.contacts.len())
            .field("support", &self.support)
            .finish()
    }
}

impl<'a, T: PlanningTarget + ?Sized> ContactEnergy<'a, T> {
    pub fn new(target: &'a T, approach_backoff_mm: f32) -> Self {
        ContactEnergy {
            target,
            contacts: virtual_contacts(),
            support: target.support(),
            corners: hand::hand_colliders()
                .into_iter()
                .map(|c| (c.link, c.corners))
                .collect(),
            approach_backoff_mm,
        }
    }

    /// Lowest height above the support of the hand's link corners, mm (infinite without one).
    fn lowest(&self, hand_pose: &Isometry3<f32>, joints: &HandJoints) -> f32 {
        let Some(support) = &self.support else {
            return f32::INFINITY;
        };
        let poses = hand::kinematics::link_poses(joints);
        let mut lowest = f32::INFINITY;
        for (link, corners) in &self.corners {
            let pose = hand_pose * poses[link.index()];
            for c in corners {
                lowest = lowest.min(support.height(&(pose * c)));
            }
        }
        lowest
    }

    /// Whether the support blocks the open hand's straight approach to `pose` (from the
    /// back-off distance behind it). The hand's links are convex and the path straight, so
    /// both ends clear means the whole sweep does.
    pub fn approach_blocked(&self, pose: &Isometry3<f32>, spread: f32) -> bool {
        if self.support.is_none() {
            return false;
        }
        let open = HandJoints::open(spread);
        let start = pose * Translation3::new(0.0, 0.0, -self.approach_backoff_mm);
        self.lowest(pose, &open) < SUPPORT_MARGIN_MM
            || self.lowest(&start, &open) < SUPPORT_MARGIN_MM
    }

    /// Signed distance of the palm's virtual contact from the surface, mm (None: no surface).
    pub fn palm_distance(&self, pose: &Isometry3<f32>) -> Option<f32> {
        let palm = pose * self.contacts[0].point;
        self.target
            .nearest_surface(&palm)
            .map(|s| s.signed_distance(&palm))
    }

    /// The energy of a state; infinite when the support blocks its approach.
    pub fn energy(&self, state: &HandState) -> f32 {
        let spread = state.posture.spread;
        if self.approach_blocked(&state.pose, spread) {
            return f32::INFINITY;
        }
        let joints = state.posture.joints();
        let mut e = 0.0;
        for (point, normal, weight) in place_contacts(&self.contacts, &state.pose, &joints) {
            let term = match self.target.nearest_surface(&point) {
                Some(s) if self.target.allowed(&s.point) => {
                    let d = s.signed_distance(&point);
                    let distance = if d >= 0.0 {
                        d / DISTANCE_SCALE_MM
                    } else {
                        -d * PENETRATION_FACTOR / DISTANCE_SCALE_MM
                    };
                    // 0 when the contact faces the surface squarely, 1 when it faces away.
                    let facing = (1.0 + normal.dot(&s.normal)) / 2.0;
                    distance.min(MISSING_COST) + facing
                }
                _ => MISSING_COST + 1.0,
            };
            e += weight * term;
        }
        let below = -self.lowest(&state.pose, &joints);
        if below > 0.0 {
            e += below * BELOW_SUPPORT_COST_PER_MM;
        }
        e
    }
}
