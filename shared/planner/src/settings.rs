//! What a search is asked (`PlannerSettings`, checked before it starts) and what it answers
//! (`Plan`, `PlannedGrasp`, `PlanError`).

use grasp_quality::{GraspAnalysis, QualitySettings};
use hand::HandJoints;
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

/// The search's parameters.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerSettings {
    /// Seed of the search's random stream.
    pub seed: u64,
    /// Wall-clock cap, ms: the search stops there even if its counts say go on.
    pub budget_ms: u64,
    /// How many distinct grasps to return.
    pub top_k: usize,
    /// Annealing chains at most.
    pub max_chains: usize,
    /// Chains at least, even when `top_k` grasps are found earlier.
    pub min_chains: usize,
    /// Annealing steps per chain.
    pub steps_per_chain: usize,
    /// Lowest-energy distinct states of each chain checked by a closure.
    pub closures_per_chain: usize,
    /// The closure's approach starts this far behind the goal, mm (the executor's back-off):
    /// the support must be clear of the whole approach.
    pub approach_backoff_mm: f32,
    /// The quasi-static analysis of the closures.
    pub quality: QualitySettings,
    /// Search only near the target frame's own pose (None: all around the target). For a
    /// target reconstructed around a grasp (local geometry in that grasp's hand frame), the
    /// grasps that can be trusted are those near it.
    pub neighbourhood: Option<Neighbourhood>,
    /// Each of the best grasps found is closed again with the object displaced on its
    /// support by these, and the grasps that hold under more displacements come first
    /// (None: by palm contact and epsilon alone). Not with `neighbourhood`: displaced
    /// patches would leave the explored region.
    pub robustness: Option<PoseRobustness>,
}

/// The displacements of the object a grasp is checked under: the pose error a plan made on
/// perception's estimate meets. Four, each a shift along one horizontal axis (either way)
/// and a turn about the vertical through the centre of mass.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRobustness {
    pub shift_mm: f32,
    pub turn_rad: f32,
    /// The best grasps (by palm contact, then epsilon) that are checked.
    pub candidates: usize,
}

impl Default for PoseRobustness {
    fn default() -> Self {
        PoseRobustness {
            shift_mm: 25.0,
            turn_rad: 15f32.to_radians(),
            candidates: 8,
        }
    }
}

/// How far from the target frame's pose a hand pose may be.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Neighbourhood {
    pub max_shift_mm: f32,
    pub max_turn_rad: f32,
}

impl Neighbourhood {
    pub fn contains(&self, pose: &Isometry3<f32>) -> bool {
        pose.translation.vector.norm() <= self.max_shift_mm
            && pose.rotation.angle() <= self.max_turn_rad
    }
}

impl Default for PlannerSettings {
    fn default() -> Self {
        PlannerSettings {
            seed: 1,
            // The search checks its clock between closures, so it ends up to one closure and
            // analysis (at most about 150 ms on a mesh) past this: under 2 s in all.
            budget_ms: 1800,
            top_k: 3,
            max_chains: 40,
            min_chains: 6,
            steps_per_chain: 300,
            closures_per_chain: 3,
            approach_backoff_mm: world::ClosureSettings::default().approach_backoff_mm,
            quality: QualitySettings::default(),
            neighbourhood: None,
            robustness: Some(PoseRobustness::default()),
        }
    }
}

/// A grasp that closed, held in force closure and through lift and shake.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlannedGrasp {
    /// Hand (palm) pose where the approach stopped, target frame: approach to it along hand z.
    pub hand_pose: Isometry3<f32>,
    /// Spread of F1/F2, radians.
    pub spread: f32,
    /// Joints after the guarded closure.
    pub joints: HandJoints,
    pub analysis: GraspAnalysis,
    /// Contact energy of the annealed state it came from.
    pub energy: f32,
    /// The palm touches the object: a power grasp, which a pushed or misplaced object does
    /// not slip out of as easily as a fingertip grasp.
    pub palm_contact: bool,
    /// Of the displacements of `PlannerSettings::robustness`, the share under which the
    /// grasp still holds (None: not checked).
    pub robustness: Option<f32>,
}

/// What a search found.
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// The best distinct grasps: those that hold under more displacements of the object
    /// first (when checked), then those with the palm touching, then highest epsilon (at
    /// most `top_k`, at least one).
    pub grasps: Vec<PlannedGrasp>,
    /// Guarded closures run, on the target and on its stand-in.
    pub closures: usize,
    /// Of those, on the stand-in (screening).
    pub screening_closures: usize,
    /// Annealing chains run.
    pub chains: usize,
    /// Wall time of the search, ms.
    pub planning_ms: f64,
    /// When the first grasp that holds was found, ms from the start.
    pub first_grasp_ms: f64,
    /// The time budget cut the search short.
    pub budget_reached: bool,
}

/// A search that could not give a grasp.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    #[error("no grasp found: {closures} guarded closures over {chains} annealing chains in {planning_ms:.0} ms, none in force closure holding through lift and shake")]
    NoGraspFound {
        closures: usize,
        chains: usize,
        planning_ms: f64,
    },
    #[error("planner setting {field} = {value}: {why}")]
    BadSetting {
        field: &'static str,
        value: String,
        why: &'static str,
    },
}

impl PlannerSettings {
    /// The robustness check, when it applies (never near a target frame's pose).
    pub(crate) fn robustness_check(&self) -> Option<PoseRobustness> {
        self.robustness.filter(|_| self.neighbourhood.is_none())
    }

    pub(crate) fn validate(&self) -> Result<(), PlanError> {
        let bad = |field, value: String, why| Err(PlanError::BadSetting { field, value, why });
        if self.top_k == 0 {
            return bad("top_k", "0".into(), "must be at least 1");
        }
        if self.max_chains == 0 || self.min_chains > self.max_chains {
            return bad(
                "max_chains",
                self.max_chains.to_string(),
                "must be at least 1 and at least min_chains",
            );
        }
        if self.steps_per_chain == 0 || self.closures_per_chain == 0 {
            return bad(
                "steps_per_chain",
                self.steps_per_chain.to_string(),
                "steps_per_chain and closures_per_chain must be at least 1",
            );
        }
        if !(self.approach_backoff_mm.is_finite() && self.approach_backoff_mm > 0.0) {
            return bad(
                "approach_backoff_mm",
                self.approach_backoff_mm.to_string(),
                "must be a positive number of mm",
            );
        }
        Ok(())
    }
}
