//! The grasp planner's logic: the hand goes where the object's predefined grasp (hand pose in
//! the object frame) puts it, given the estimated object pose.

use ipc::{GraspCommand, Header, MessageError, ObjectPoseEstimate};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::path::Path;
use world::{GraspPose, SpecError};

/// Why a pose estimate could not be planned on.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("object {index} is not in the experiment's list ({count} objects)")]
    UnknownObject { index: u32, count: usize },
    #[error("pose estimate: {0}")]
    Invalid(#[from] MessageError),
}

/// The experiment's objects' grasps, by index.
#[derive(Debug, Clone)]
pub struct GraspPlanner {
    grasps: Vec<GraspPose>,
}

fn isometry(p: &[f32; 7]) -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
    )
}

impl GraspPlanner {
    pub fn new(grasps: Vec<GraspPose>) -> Self {
        GraspPlanner { grasps }
    }

    /// The default grasp of each object spec, in order.
    pub fn from_objects(specs: &[String], objects_dir: &Path) -> Result<Self, SpecError> {
        let mut grasps = Vec::with_capacity(specs.len());
        for spec in specs {
            let item = world::load_object(spec, objects_dir)?;
            let grasp = item
                .grasp(None)?
                .to_pose()
                .map_err(|e| SpecError::BadSpec {
                    spec: spec.clone(),
                    why: e.to_string(),
                })?;
            grasps.push(grasp);
        }
        Ok(GraspPlanner { grasps })
    }

    pub fn on_pose(
        &self,
        estimate: &ObjectPoseEstimate,
        now_ns: u64,
    ) -> Result<GraspCommand, PlanError> {
        estimate.validate()?;
        let grasp = self
            .grasps
            .get(estimate.object as usize)
            .ok_or(PlanError::UnknownObject {
                index: estimate.object,
                count: self.grasps.len(),
            })?;
        let object = isometry(&estimate.pose);
        let q = object.rotation.quaternion();
        let finite = estimate.pose.iter().all(|v| v.is_finite()) && (q.norm() - 1.0).abs() < 1e-3;
        if !finite {
            return Err(PlanError::Invalid(MessageError::NotFinite {
                message: "ObjectPoseEstimate",
                field: "pose",
                value: estimate
                    .pose
                    .iter()
                    .copied()
                    .find(|v| !v.is_finite())
                    .unwrap_or(f32::NAN),
            }));
        }
        let hand = object * grasp.hand_in_object;
        let (t, r) = (hand.translation.vector, hand.rotation.quaternion());
        let command = GraspCommand {
            header: Header {
                sent_ns: now_ns,
                ..estimate.header
            },
            hand_pose: [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
            spread: grasp.spread,
        };
        command.validate()?;
        Ok(command)
    }
}
