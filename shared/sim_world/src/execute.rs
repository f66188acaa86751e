//! One grasp end to end in simulation: guarded approach, closure, tactile reading and the
//! quasi-static analysis. This is what the hand executor, the database builder and the probe
//! all run.

use crate::sensing::TactileReading;
use crate::PoseError;
use grasp_quality::{analyse_grasp, GraspAnalysis, ObjectContact, QualitySettings};
use hand::HandJoints;
use nalgebra::{Isometry3, Vector3};
use std::sync::Arc;
use world::closure::{FingerStop, HandSimulator, MotionError};
use world::grasp::GraspPose;
use world::scene::Scene;
use world::Object;

pub use sim_settings::WorldSettings;

/// What one executed grasp produced.
#[derive(Clone, Debug, PartialEq)]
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
    /// A catalog object where the pose error puts it, on the table if its entry says so, in
    /// the default world.
    pub fn of_item(item: &world::CatalogObject, pose_error: PoseError) -> Self {
        Self::new(
            item.object.clone(),
            pose_error,
            item.on_table,
            WorldSettings::default(),
        )
    }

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

    /// Applies a hand adjustment as the paper does: open, back off, set the spread, move to
    /// `adjustment_backoff_mm` from the new goal with its orientation, guarded approach, close.
    /// `planned` is the goal before the adjustment; `motion` the adjustment in the hand frame.
    /// Returns the new goal, the new spread and the outcome.
    pub fn adjust(
        &self,
        planned: &Isometry3<f32>,
        spread: f32,
        motion: &Isometry3<f32>,
        spread_delta: f32,
    ) -> (Isometry3<f32>, f32, Result<GraspOutcome, MotionError>) {
        let goal = planned * motion;
        let spread = (spread + spread_delta)
            .clamp(hand::barrett::SPREAD_RANGE.0, hand::barrett::SPREAD_RANGE.1);
        let backoff = self.settings.closure.adjustment_backoff_mm;
        let outcome = self
            .simulator
            .guarded_approach_from(&self.scene, &goal, spread, backoff)
            .map(|pose| self.close_at(pose, spread));
        (goal, spread, outcome)
    }

    /// How far a hand pose (world, the object nominally at the origin) is from a grasp's hand
    /// pose in the object frame, given the true object pose: (position mm, orientation deg).
    ///
    /// For an object symmetric about its vertical axis (a cylinder, a sphere), turning the
    /// hand about that axis gives the same grasp: the residual is then taken after the turn
    /// that best lines the hand up with the grasp.
    pub fn residual(
        &self,
        planned: &Isometry3<f32>,
        grasp: &Isometry3<f32>,
        vertical_symmetry: bool,
    ) -> (f32, f32) {
        residual(&self.scene.object_pose, planned, grasp, vertical_symmetry)
    }

    /// Closes the hand where it is.
    pub fn close_at(&self, hand_pose: Isometry3<f32>, spread: f32) -> GraspOutcome {
        let (joints, finger_stops) = self.simulator.close(&self.scene, &hand_pose, spread);
        let tactile = crate::sensing::read_tactile(
            &self.simulator,
            &self.scene,
            &hand_pose,
            &joints,
            &self.settings.tactile,
        );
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
        self.analyse_hand_with(&outcome.hand_pose, &outcome.joints, quality)
    }

    /// The quasi-static analysis of the hand at `hand_pose` (world) with `joints`: what a
    /// tactile frame's hand pose and joints say, judged with the true contacts.
    pub fn analyse_hand(&self, hand_pose: &Isometry3<f32>, joints: &HandJoints) -> GraspAnalysis {
        self.analyse_hand_with(hand_pose, joints, &self.settings.quality)
    }

    fn analyse_hand_with(
        &self,
        hand_pose: &Isometry3<f32>,
        joints: &HandJoints,
        quality: &QualitySettings,
    ) -> GraspAnalysis {
        analyse_in_scene(&self.simulator, &self.scene, hand_pose, joints, quality)
    }
}

/// The quasi-static analysis of the hand at `hand_pose` (world) with `joints` in `scene`: the
/// true link-object contacts, the object's true centre of mass and weight.
pub fn analyse_in_scene(
    simulator: &HandSimulator,
    scene: &Scene,
    hand_pose: &Isometry3<f32>,
    joints: &HandJoints,
    quality: &QualitySettings,
) -> GraspAnalysis {
    let world_to_hand = hand_pose.inverse();
    let object = &scene.object;
    let com = world_to_hand * (scene.object_pose * object.centre_of_mass);
    let gravity = world_to_hand.rotation * Vector3::new(0.0, 0.0, -1.0);
    let contacts = simulator.object_contacts(scene, hand_pose, joints);
    analyse_grasp(
        &contacts,
        &com,
        object.max_radius_mm,
        object.mass_kg,
        &gravity,
        quality,
    )
}

/// How far a hand pose (world) is from a grasp's hand pose in the object frame, given the
/// object's pose: (position mm, orientation deg); for an object symmetric about its vertical
/// axis, after the turn about it that best lines the hand up with the grasp.
pub fn residual(
    object_pose: &Isometry3<f32>,
    planned: &Isometry3<f32>,
    grasp: &Isometry3<f32>,
    vertical_symmetry: bool,
) -> (f32, f32) {
    let mut relative = object_pose.inverse() * planned;

    if vertical_symmetry {
        let (a, b) = (relative.translation.vector, grasp.translation.vector);
        let turn = b.y.atan2(b.x) - a.y.atan2(a.x);
        let turn = if a.xy().norm() > 1e-3 && b.xy().norm() > 1e-3 {
            turn
        } else {
            0.0
        };
        relative = Isometry3::rotation(Vector3::z() * turn) * relative;
    }
    (
        (relative.translation.vector - grasp.translation.vector).norm(),
        relative.rotation.angle_to(&grasp.rotation).to_degrees(),
    )
}
