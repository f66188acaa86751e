//! A world object on its table as a planning target: the object's model (primitive, convex
//! parts or mesh) at a pose, the table plane z = 0 when it stands on one, and the simulated
//! hand's guarded approach and closure (`world::HandSimulator`).

use crate::target::{
    CloseError, ClosedHand, PlanningTarget, SupportPlane, SurfacePoint, TargetLoad,
};
use hand::parry_bridge::{from_glam_point, to_glam_point, to_pose};
use hand::{HandJoints, LinkId};
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::Arc;
use world::{ClosureSettings, HandSimulator, MotionError, Object, Scene};

/// Below this distance a query point counts as on the surface, and its normal comes from
/// nearby points instead, mm.
const ON_SURFACE_MM: f32 = 1e-3;

/// How far off the surface the nearby points of an on-surface query are, mm.
const NORMAL_PROBE_MM: f32 = 0.5;

/// A world object at a pose (target frame = world frame), with or without the table.
#[derive(Clone, Debug)]
pub struct ObjectTarget {
    scene: Scene,
    simulator: HandSimulator,
}

impl ObjectTarget {
    /// `object_pose`: the object in the target frame (the estimated pose, or the identity to
    /// plan in the object frame). `table`: the plane z = 0 of the target frame blocks the hand.
    pub fn new(
        object: Arc<Object>,
        object_pose: Isometry3<f32>,
        table: bool,
        closure: ClosureSettings,
    ) -> Self {
        ObjectTarget {
            scene: Scene::new(object, object_pose, table),
            simulator: HandSimulator::new(closure),
        }
    }

    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    pub fn simulator(&self) -> &HandSimulator {
        &self.simulator
    }

    /// Lowest point of the hand above the table, mm, at `hand_pose` with `joints`.
    fn height_above_table(&self, hand_pose: &Isometry3<f32>, joints: &HandJoints) -> f32 {
        let poses = hand::kinematics::link_poses(joints);
        let mut lowest = f32::INFINITY;
        for link in LinkId::ALL {
            let collider = &self.simulator.colliders[link.index()];
            let pose = hand_pose * poses[link.index()];
            for corner in &collider.corners {
                lowest = lowest.min((pose * corner).z);
            }
        }
        lowest
    }

    /// The surface point nearest `point` and whether `point` is inside.
    fn project(&self, point: &Point3<f32>) -> (Point3<f32>, bool) {
        let p = self
            .scene
            .object
            .shape
            .project_point(&to_pose(&self.scene.object_pose), to_glam_point(point));
        (from_glam_point(p.point), p.is_inside)
    }
}

impl PlanningTarget for ObjectTarget {
    fn nearest_surface(&self, point: &Point3<f32>) -> Option<SurfacePoint> {
        let (surface, inside) = self.project(point);
        let offset = point - surface;
        let distance = offset.norm();
        if distance > ON_SURFACE_MM {
            let outward = offset / distance;
            return Some(SurfacePoint {
                point: surface,
                normal: if inside { -outward } else { outward },
                query_inside: inside,
            });
        }
        // On the surface: the direction to the nearby point that lies farthest outside.
        let mut best: Option<(f32, Vector3<f32>)> = None;
        for axis in 0..3 {
            for sign in [-1.0f32, 1.0] {
                let mut step = Vector3::zeros();
                step[axis] = sign * NORMAL_PROBE_MM;
                let probe = point + step;
                let (s, inside) = self.project(&probe);
                let d = (probe - s).norm();
                if !inside && d > 1e-4 && best.is_none_or(|(bd, _)| d > bd) {
                    best = Some((d, (probe - s) / d));
                }
            }
        }
        let (_, normal) = best?;
        Some(SurfacePoint {
            point: surface,
            normal,
            query_inside: false,
        })
    }

    fn bounds(&self) -> (Point3<f32>, Point3<f32>) {
        let (lo, hi) = (self.scene.object.aabb_min, self.scene.object.aabb_max);
        let mut min = Point3::new(f32::INFINITY, f32::INFINITY, f32::INFINITY);
        let mut max = -min;
        for corner in 0..8 {
            let c = Point3::new(
                if corner & 1 == 0 { lo.x } else { hi.x },
                if corner & 2 == 0 { lo.y } else { hi.y },
                if corner & 4 == 0 { lo.z } else { hi.z },
            );
            let w = self.scene.object_pose * c;
            min = min.inf(&w);
            max = max.sup(&w);
        }
        (min, max)
    }

    fn load(&self) -> TargetLoad {
        let object = &self.scene.object;
        TargetLoad {
            centre_of_mass: self.scene.object_pose * object.centre_of_mass,
            max_radius_mm: object.max_radius_mm,
            mass_kg: object.mass_kg,
            gravity: -Vector3::z(),
        }
    }

    fn support(&self) -> Option<SupportPlane> {
        self.scene.table.then(|| SupportPlane {
            point: Point3::origin(),
            normal: Vector3::z(),
        })
    }

    fn close_hand(&self, goal: &Isometry3<f32>, spread: f32) -> Result<ClosedHand, CloseError> {
        let hand_pose = self
            .simulator
            .guarded_approach(&self.scene, goal, spread)
            .map_err(|e| match e {
                MotionError::ApproachStartBlocked { backoff_mm } => {
                    CloseError::ApproachStartBlocked { backoff_mm }
                }
            })?;
        // The approach stops at the first touch of the object or the table: it was the table
        // when the open hand ends on it and clear of the object.
        let touching = 2.0 * self.simulator.settings.contact_tolerance_mm;
        let stopped_by_support = self.scene.table
            && self.height_above_table(&hand_pose, &HandJoints::open(spread)) <= touching
            && self.object_clearance(&hand_pose, spread) > touching;
        let (joints, _) = self.simulator.close(&self.scene, &hand_pose, spread);
        let contacts = self
            .simulator
            .object_contacts(&self.scene, &hand_pose, &joints);
        Ok(ClosedHand {
            hand_pose,
            joints,
            contacts,
            stopped_by_support,
        })
    }
}

impl ObjectTarget {
    /// Clearance of the open hand from the object alone, mm.
    fn object_clearance(&self, hand_pose: &Isometry3<f32>, spread: f32) -> f32 {
        let poses = hand::kinematics::link_poses(&HandJoints::open(spread));
        LinkId::ALL
            .iter()
            .map(|&link| {
                let c = &self.simulator.colliders[link.index()];
                let pose = c.shape_pose(&(hand_pose * poses[link.index()]));
                self.scene.object_distance(c.shape.as_ref(), &pose)
            })
            .fold(f32::INFINITY, f32::min)
    }
}
