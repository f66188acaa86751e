//! The grasp planner's logic: the hand goes where the object's grasp (hand pose in the object
//! frame) puts it, given the estimated object pose. The grasp is the object's predefined one,
//! or planned by the eigengrasp planner (`shared/planner`) on the object's model at the first
//! estimated pose, once per object, and cached; or, when the experiment's config brings one
//! (`checked_grasps`: the launcher planned the object before the run and tried the planner's
//! best in the dynamic world, which this process may not link), that one.

use ipc::{GraspCommand, Header, MessageError, ObjectPoseEstimate};
use nalgebra::Isometry3;
use planner::{ObjectTarget, PlannerSettings};
use std::cell::OnceCell;
use std::path::Path;
use std::sync::Arc;
use world::{GraspPose, Object, SpecError};

/// Why a pose estimate could not be planned on.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("object {index} is not in the experiment's list ({count} objects)")]
    UnknownObject { index: u32, count: usize },
    // Shown in the message, so not a `source` too (anyhow's chain would say it twice).
    #[error("pose estimate: {0}")]
    Invalid(MessageError),
    #[error("object {spec}: {why}")]
    NoGrasp { spec: String, why: String },
}

impl From<MessageError> for PlanError {
    fn from(e: MessageError) -> Self {
        PlanError::Invalid(e)
    }
}

/// Where one object's grasp comes from.
#[derive(Debug, Clone)]
enum ObjectGrasp {
    Predefined(GraspPose),
    /// Planned at the first pose estimate; `fallback` (a mesh's bounding-box grasp) when the
    /// planner finds none.
    Planned {
        spec: String,
        object: Arc<Object>,
        table: bool,
        fallback: Option<GraspPose>,
        planned: OnceCell<Option<GraspPose>>,
    },
}

/// The experiment's objects' grasps, by index.
#[derive(Debug, Clone)]
pub struct GraspPlanner {
    grasps: Vec<ObjectGrasp>,
    settings: PlannerSettings,
}

impl GraspPlanner {
    pub fn new(grasps: Vec<GraspPose>) -> Self {
        GraspPlanner {
            grasps: grasps.into_iter().map(ObjectGrasp::Predefined).collect(),
            settings: PlannerSettings::default(),
        }
    }

    /// The default grasp of each object spec, in order; meshes (which have none) planned.
    pub fn from_objects(specs: &[String], objects_dir: &Path) -> Result<Self, SpecError> {
        Self::from_experiment(
            specs,
            objects_dir,
            config::GraspSource::Predefined,
            PlannerSettings::default(),
            &[],
        )
    }

    /// Each object's grasp as the experiment says: predefined (meshes planned) or planned;
    /// an object to be planned that has a `checked` grasp gets that one.
    pub fn from_experiment(
        specs: &[String],
        objects_dir: &Path,
        source: config::GraspSource,
        settings: PlannerSettings,
        checked: &[config::CheckedGrasp],
    ) -> Result<Self, SpecError> {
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
            let has_own_grasp = !spec.starts_with("mesh:");
            let checked = checked.iter().find(|c| &c.object == spec);
            grasps.push(
                if !source.plans(spec) {
                    ObjectGrasp::Predefined(grasp)
                } else if let Some(checked) = checked {
                    let pose = checked.grasp.to_pose().map_err(|e| SpecError::BadSpec {
                        spec: spec.clone(),
                        why: format!("checked grasp: {e}"),
                    })?;
                    tracing::info!(object = %spec, scores = ?checked.scores, "grasp_planner: the grasp checked in the dynamic world");
                    ObjectGrasp::Predefined(pose)
                } else {
                    ObjectGrasp::Planned {
                        spec: spec.clone(),
                        object: item.object.clone(),
                        table: item.on_table,
                        fallback: (!has_own_grasp).then_some(grasp),
                        planned: OnceCell::new(),
                    }
                },
            );
        }
        Ok(GraspPlanner { grasps, settings })
    }

    /// The grasp of an object (hand in the object frame), planning it at `object_pose` the
    /// first time.
    fn grasp(&self, index: usize, object_pose: &Isometry3<f32>) -> Result<GraspPose, PlanError> {
        let grasp = self.grasps.get(index).ok_or(PlanError::UnknownObject {
            index: index as u32,
            count: self.grasps.len(),
        })?;
        match grasp {
            ObjectGrasp::Predefined(g) => Ok(*g),
            ObjectGrasp::Planned {
                spec,
                object,
                table,
                fallback,
                planned,
            } => {
                let planned = planned.get_or_init(|| {
                    let target = ObjectTarget::new(
                        object.clone(),
                        *object_pose,
                        *table,
                        world::ClosureSettings::default(),
                    );
                    match target.plan(&self.settings) {
                        Ok(plan) => {
                            let best = &plan.grasps[0];
                            tracing::info!(
                                object = %spec,
                                ms = plan.planning_ms,
                                closures = plan.closures,
                                epsilon = best.analysis.epsilon,
                                "grasp_planner: planned"
                            );
                            Some(GraspPose {
                                hand_in_object: object_pose.inverse() * best.hand_pose,
                                spread: best.spread,
                            })
                        }
                        Err(e) => {
                            tracing::warn!(object = %spec, "grasp_planner: {e}");
                            None
                        }
                    }
                });
                planned.or(*fallback).ok_or_else(|| PlanError::NoGrasp {
                    spec: spec.clone(),
                    why: "the planner found no grasp that holds".to_string(),
                })
            }
        }
    }

    pub fn on_pose(
        &self,
        estimate: &ObjectPoseEstimate,
        now_ns: u64,
    ) -> Result<GraspCommand, PlanError> {
        estimate.validate()?;
        if estimate.object as usize >= self.grasps.len() {
            return Err(PlanError::UnknownObject {
                index: estimate.object,
                count: self.grasps.len(),
            });
        }
        let object = hand::pose_from_array(&estimate.pose);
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
        let grasp = match self.grasp(estimate.object as usize, &object) {
            Ok(g) => g,
            // Said to the executor, which ends the trial with that reason: a trial never
            // waits for a command that will not come.
            Err(PlanError::NoGrasp { spec, why }) => {
                tracing::warn!(object = %spec, "grasp_planner: no grasp found: {why}");
                return Ok(GraspCommand::no_grasp_found(Header {
                    sent_ns: now_ns,
                    ..estimate.header
                }));
            }
            Err(e) => return Err(e),
        };
        let hand = object * grasp.hand_in_object;
        let (t, r) = (hand.translation.vector, hand.rotation.quaternion());
        let command = GraspCommand::planned(
            Header {
                sent_ns: now_ns,
                ..estimate.header
            },
            [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
            grasp.spread,
        );
        command.validate()?;
        Ok(command)
    }
}
