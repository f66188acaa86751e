//! `configs/experiment.toml`: the paper's experiment (Table I, Fig. 7).

use crate::ConfigError;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Most objects an experiment may list (the pipeline's messages carry the index; see
/// `ipc::MAX_OBJECTS`).
pub const MAX_OBJECTS: usize = 1024;
/// Most pose errors per object.
pub const MAX_TRIALS_PER_OBJECT: usize = 100_000;
/// The per-trial cap on adjustments can be at most 7: a trial report traces 8 attempts.
pub const MAX_ADJUSTMENTS: usize = 7;
/// Largest pose-error range in x and y, mm: four times the paper's, still on the table.
pub const MAX_POSE_ERROR_MM: f32 = 200.0;
/// Largest pose-error range in theta, degrees.
pub const MAX_POSE_ERROR_DEG: f32 = 180.0;

/// Pose errors are drawn uniformly from [-x, x] mm, [-y, y] mm, [-theta, theta] deg.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseErrorRange {
    pub x_mm: f32,
    pub y_mm: f32,
    pub theta_deg: f32,
}

/// Which world simulates the trials.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Physics {
    /// rapier3d: the object is a rigid body the fingers can push, the lift and the shake move
    /// it in the hand, and the score is measured from what happened.
    #[default]
    Dynamic,
    /// The object never moves; lift and shake are a resistance program, and "moves in the
    /// hand" stands for "holds but not in force closure".
    QuasiStatic,
}

/// Where each trial's first grasp comes from.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GraspSource {
    /// The object's own grasp (its file's `[grasps.default]`, a primitive's side grasp); a
    /// mesh, which has none, is planned.
    #[default]
    Predefined,
    /// Every object planned by the eigengrasp planner (shared/planner), once per object.
    Planned,
}

impl GraspSource {
    /// Whether the object of `spec` is planned: every one under `Planned`, a mesh (whose
    /// only grasp is a side grasp on its bounding box, not a predefined one) under either.
    /// The grasp planner plans these, and the launcher checks them first.
    pub fn plans(self, spec: &str) -> bool {
        self == GraspSource::Planned || spec.starts_with("mesh:")
    }
}

/// The eigengrasp planner's settings in the pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerConfig {
    /// Seed of the search (the same seed plans the same grasp).
    pub seed: u64,
    /// Wall-clock cap of one object's search, ms; generous, so that the search's own counts
    /// end it and the plan stays the same on a loaded machine.
    pub budget_ms: u64,
    /// With `grasp = "planned"`, the launcher plans each object before the run, tries the
    /// planner's best grasps in the dynamic world on the model where perception puts it, and
    /// hands the one that holds best to the grasp planner (`checked_grasps`). The planner's
    /// quasi-static analysis alone keeps grasps that drop on the lift: at zero pose error 9
    /// of its best 69 on the novel objects and meshes scored 1 (README, "On the project's
    /// own meshes"). Off, the planner's own choice is run as it is.
    pub dynamic_check: bool,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        PlannerConfig {
            seed: 1,
            budget_ms: 10_000,
            dynamic_check: true,
        }
    }
}

/// A planned grasp on one of the experiment's objects, already tried in the dynamic world:
/// the grasp planner takes it instead of planning. The launcher writes these into the run's
/// config (`OUT/experiment.toml`); they say nothing of the trials' pose errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CheckedGrasp {
    /// The object spec, as in `objects`.
    pub object: String,
    /// The hand pose in the object frame.
    pub grasp: world::GraspSpec,
    /// The paper's score of the grasp in each of the check's runs (no pose error first).
    pub scores: Vec<f32>,
}

impl CheckedGrasp {
    /// The entry for a hand pose in the object frame (its z the approach, its y the palm's
    /// y): `grasp.to_pose()` gives the pose back.
    pub fn new(object: &str, pose: &world::GraspPose, scores: Vec<f32>) -> Self {
        let r = pose.hand_in_object.rotation;
        let t = pose.hand_in_object.translation.vector;
        CheckedGrasp {
            object: object.to_string(),
            grasp: world::GraspSpec {
                position_mm: [t.x, t.y, t.z],
                approach: (r * nalgebra::Vector3::z()).into(),
                palm_y: (r * nalgebra::Vector3::y()).into(),
                spread_deg: pose.spread.to_degrees().clamp(0.0, 180.0),
            },
            scores,
        }
    }
}

/// The whole of `configs/experiment.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExperimentConfig {
    /// Object specs (`novel:mug`, `mesh:path.obj,scale=1000`, ...), each with its default
    /// grasp; trials refer to them by index.
    pub objects: Vec<String>,
    /// Pose errors per object; each is run with and without adjustment.
    pub trials_per_object: usize,
    /// Seed of the pose errors.
    pub seed: u64,
    /// The per-trial cap on adjustments.
    pub max_adjustments: usize,
    pub pose_error: PoseErrorRange,
    /// Which world simulates the trials (default `dynamic`).
    #[serde(default)]
    pub physics: Physics,
    /// `predefined` (default): each object's own grasp, meshes planned; `planned`: every
    /// object planned.
    #[serde(default)]
    pub grasp: GraspSource,
    /// The planner's seed and time cap.
    #[serde(default)]
    pub planner: PlannerConfig,
    /// What counts as held firmly (score 1) and as dropped, in the dynamic world.
    #[serde(default)]
    pub score: sim_settings::dynamics::ScoreThresholds,
    /// The dynamic world's figures (torques, speeds, time step), each with its source in
    /// `sim_settings::dynamics::DynamicsSettings`; every key optional.
    #[serde(default)]
    pub dynamics: sim_settings::dynamics::DynamicsSettings,
    /// Planned grasps checked in the dynamic world before the run (`planner.dynamic_check`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub checked_grasps: Vec<CheckedGrasp>,
}

impl ExperimentConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let config: ExperimentConfig = crate::load_toml(path)?;
        config.validate(path)?;
        Ok(config)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let config: ExperimentConfig = crate::parse_toml(text, path)?;
        config.validate(path)?;
        Ok(config)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |field: &str, value: String, why: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            value,
            why: why.to_string(),
        };
        if self.objects.is_empty() {
            return Err(invalid("objects", "[]".into(), "needs at least one object"));
        }
        if self.objects.len() > MAX_OBJECTS {
            return Err(invalid(
                "objects",
                format!("{} objects", self.objects.len()),
                "at most 1024 objects",
            ));
        }
        if !(1..=MAX_TRIALS_PER_OBJECT).contains(&self.trials_per_object) {
            return Err(invalid(
                "trials_per_object",
                self.trials_per_object.to_string(),
                "must be 1 to 100000",
            ));
        }
        if self.max_adjustments > MAX_ADJUSTMENTS {
            return Err(invalid(
                "max_adjustments",
                self.max_adjustments.to_string(),
                "must be 0 to 7 (a trial report traces 8 attempts)",
            ));
        }
        let r = &self.pose_error;
        for (field, v, max, why) in [
            (
                "pose_error.x_mm",
                r.x_mm,
                MAX_POSE_ERROR_MM,
                "must be 0 to 200 mm",
            ),
            (
                "pose_error.y_mm",
                r.y_mm,
                MAX_POSE_ERROR_MM,
                "must be 0 to 200 mm",
            ),
            (
                "pose_error.theta_deg",
                r.theta_deg,
                MAX_POSE_ERROR_DEG,
                "must be 0 to 180 degrees",
            ),
        ] {
            if !(v.is_finite() && (0.0..=max).contains(&v)) {
                return Err(invalid(field, v.to_string(), why));
            }
        }
        if !(1..=crate::MAX_BUDGET_MS).contains(&self.planner.budget_ms) {
            return Err(invalid(
                "planner.budget_ms",
                self.planner.budget_ms.to_string(),
                "must be 1 to 3600000 ms (0 would end every search before it starts)",
            ));
        }
        self.score
            .validate()
            .map_err(|e| invalid(&format!("score.{}", e.field), e.value.to_string(), e.why))?;
        self.dynamics
            .validate()
            .map_err(|e| invalid(&format!("dynamics.{}", e.field), e.value.to_string(), e.why))?;
        for (i, checked) in self.checked_grasps.iter().enumerate() {
            let field = |name: &str| format!("checked_grasps[{i}].{name}");
            if !self.objects.contains(&checked.object) {
                return Err(invalid(
                    &field("object"),
                    format!("{:?}", checked.object),
                    "is not one of `objects`",
                ));
            }
            if let Err(e) = checked.grasp.to_pose() {
                return Err(invalid(&field("grasp"), e.to_string(), "not a hand pose"));
            }
        }
        Ok(())
    }
}

/// The command-line arguments of the processes that read the experiment config (grasp
/// planner, hand executor): the config and where the novel-object files are.
#[derive(clap::Args, Clone, Debug)]
pub struct ExperimentArgs {
    /// The experiment config: its object list (trials refer to objects by index).
    #[arg(long, default_value = "configs/experiment.toml")]
    pub experiment: std::path::PathBuf,
    /// Folder with the novel-object files (default: the shipped configs/objects).
    #[arg(long)]
    pub objects_dir: Option<std::path::PathBuf>,
}

impl ExperimentArgs {
    /// The loaded experiment config and the objects folder.
    pub fn load(&self) -> Result<(ExperimentConfig, std::path::PathBuf), ConfigError> {
        let dir = self
            .objects_dir
            .clone()
            .unwrap_or_else(world::default_objects_dir);
        Ok((ExperimentConfig::load(&self.experiment)?, dir))
    }
}
