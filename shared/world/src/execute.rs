//! One grasp end to end in simulation: guarded approach, closure, tactile reading and the
//! quasi-static analysis. This is what the hand executor, the database builder and the probe
//! all run.

use crate::closure::{ClosureSettings, FingerStop, HandSimulator, MotionError};
use crate::grasp::GraspPose;
use crate::object::{Object, PoseError};
use crate::quality::{analyse_grasp, GraspAnalysis, ObjectContact, QualitySettings};
use crate::scene::Scene;
use crate::sensing::{TactileReading, TactileSettings};
use hand::HandJoints;
use nalgebra::{Isometry3, Vector3};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// All the parameters of the simulated world.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSettings {
    pub closure: ClosureSettings,
    pub tactile: TactileSettings,
    pub quality: QualitySettings,
}

/// What one executed grasp produced.
#[derive(Clone, Debug)]
pub struct GraspOutcome {
    /// Where the hand stopped its approach, world frame.
    pub hand_pose: Isometry3<f32>,
    pub joints: HandJoints,
    pub finger_stops: [FingerStop; 3],
    pub tactile: TactileReading,
}

/// A simulated world: the hand and one object on the table.
#[derive(Clone, Debug)]
pub struct SimWorld {
    pub simulator: HandSimulator,
    pub settings: WorldSettings,
    pub scene: Scene,
}

impl SimWorld {
    /// An object at its nominal pose (the world origin) shifted by a pose error.
    pub fn new(
        object: Arc<Object>,
        pose_error: PoseError,
        table: bool,
        settings: WorldSettings,
    ) -> Self {
        let pose = pose_error.apply_to(&Isometry3::identity());
        SimWorld {
            simulator: HandSimulator::new(settings.closure),
            settings,
            scene: Scene::new(object, pose, table),
        }
    }

    /// The hand goal in the world for a grasp planned on the nominal object pose.
    pub fn planned_hand_pose(grasp: &GraspPose) -> Isometry3<f32> {
        grasp.hand_in_object
    }

    /// Guarded approach to `goal` with the fingers open at `spread`, then closure and
    /// tactile reading.
    pub fn execute(&self, goal: &Isometry3<f32>, spread: f32) -> Result<GraspOutcome, MotionError> {
        let hand_pose = self.simulator.guarded_approach(&self.scene, goal, spread)?;
        Ok(self.close_at(hand_pose, spread))
    }

    /// Closes the hand where it is.
    pub fn close_at(&self, hand_pose: Isometry3<f32>, spread: f32) -> GraspOutcome {
        let (joints, finger_stops) = self.simulator.close(&self.scene, &hand_pose, spread);
        let tactile =
            self.simulator
                .read_tactile(&self.scene, &hand_pose, &joints, &self.settings.tactile);
        GraspOutcome {
            hand_pose,
            joints,
            finger_stops,
            tactile,
        }
    }

    /// Link-object contact patches of a closed grasp (ground truth for the analysis; the
    /// pipeline only ever sees the tactile contacts), hand frame.
    pub fn object_contacts(&self, outcome: &GraspOutcome) -> Vec<ObjectContact> {
        self.simulator
            .object_contacts(&self.scene, &outcome.hand_pose, &outcome.joints)
    }

    /// The quasi-static analysis of a closed grasp.
    pub fn analyse(&self, outcome: &GraspOutcome) -> GraspAnalysis {
        self.analyse_with(outcome, &self.settings.quality)
    }

    pub fn analyse_with(&self, outcome: &GraspOutcome, quality: &QualitySettings) -> GraspAnalysis {
        let world_to_hand = outcome.hand_pose.inverse();
        let object = &self.scene.object;
        let com = world_to_hand * (self.scene.object_pose * object.centre_of_mass);
        let gravity = world_to_hand.rotation * Vector3::new(0.0, 0.0, -1.0);
        analyse_grasp(
            &self.object_contacts(outcome),
            &com,
            object.max_radius_mm,
            object.mass_kg,
            &gravity,
            quality,
        )
    }
}
