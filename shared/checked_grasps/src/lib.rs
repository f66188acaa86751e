//! Grasps planned on an object's model and tried in the dynamic world before an experiment.
//!
//! The eigengrasp planner judges a grasp by its own guarded closure and the quasi-static
//! analysis; the dynamic world, which scores the trials, disagrees on most of them: at zero
//! pose error 9 of the planner's best 69 on the novel objects and the project's meshes scored
//! 1 there (`tgrasp-db plan --physics`), the rest dropped on the lift. A robot lab would try
//! its planned grasps in simulation before the robot runs them; this does that once per
//! object, on the model where perception puts it: each of the planner's best grasps is run
//! (approach, close to touch, squeeze, lift, shake) with no pose error, and those that score 1
//! are run again under a few small errors of perception's order (`CheckSettings`). The one
//! that holds best is kept. Nothing here knows the trials' pose errors.
//!
//! A mesh's side grasp on its bounding box (a shape-primitive planner's grasp, after Miller
//! et al. 2003) competes too: the planner's grasps that hold where the model is are mostly
//! fingertip grasps from above that a pose error undoes, and on the project's evaluation set
//! the bounding-box grasps held better (README, "The experience query").
//!
//! The launcher calls it (it links the simulator); the grasp planner, which must not, gets the
//! result through the run's experiment config (`config::CheckedGrasp`).

use nalgebra::Isometry3;
use planner::{ObjectTarget, PlanError, PlannerSettings};
use sim_world::dynamics::{DynamicWorld, DynamicsSettings, ScoreThresholds};
use sim_world::{PoseError, WorldSettings};
use world::{CatalogObject, GraspPose};

/// How the planner's grasps are tried.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckSettings {
    /// The planner's best grasps (distinct, best first) that are tried.
    pub candidates: usize,
    /// The errors each grasp that holds without error is tried under too.
    pub pose_errors: Vec<PoseError>,
}

impl Default for CheckSettings {
    /// 24 candidates (a plan of the meshes yields 5 to 24 distinct ones in about 5 s); 10 mm
    /// either way along x and y and 10 deg either way about the vertical: a third to a half
    /// of the experiment's ranges, so that a grasp that holds only where the model is exactly
    /// loses to one that holds around it, without tuning to the trials' own errors.
    fn default() -> Self {
        let e = |x_mm: f32, y_mm: f32, theta_deg: f32| PoseError {
            x_mm,
            y_mm,
            theta_deg,
        };
        CheckSettings {
            candidates: 24,
            pose_errors: vec![
                e(10.0, 0.0, 0.0),
                e(-10.0, 0.0, 0.0),
                e(0.0, 10.0, 0.0),
                e(0.0, -10.0, 0.0),
                e(0.0, 0.0, 10.0),
                e(0.0, 0.0, -10.0),
            ],
        }
    }
}

/// The dynamic world the check runs in: the trials' own settings.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct TrialWorld {
    pub world: WorldSettings,
    pub dynamics: DynamicsSettings,
    pub thresholds: ScoreThresholds,
}

/// The grasp kept, and what the check saw.
#[derive(Clone, Debug, PartialEq)]
pub struct CheckedGrasp {
    /// Hand pose in the object frame and spread.
    pub grasp: GraspPose,
    /// Its scores: with no pose error first, then under each of `CheckSettings::pose_errors`
    /// (only the first when it did not score 1).
    pub scores: Vec<f32>,
    /// Its place in the planner's order (0: the planner's own choice); None: the grasp the
    /// caller brought (`plan_and_check`'s `own`).
    pub rank: Option<usize>,
    /// Grasps tried, and of them those that scored 1 with no pose error.
    pub tried: usize,
    pub holding: usize,
}

impl CheckedGrasp {
    /// Mean of the scores.
    pub fn mean_score(&self) -> f32 {
        self.scores.iter().sum::<f32>() / self.scores.len().max(1) as f32
    }
}

/// The paper's score of `grasp` (hand in the object frame) with the object displaced by
/// `error` from where the grasp was planned, as a trial runs it.
pub fn dynamic_score(
    item: &CatalogObject,
    grasp: &GraspPose,
    error: PoseError,
    world: &TrialWorld,
) -> f32 {
    let mut dynamic = DynamicWorld::new(
        item.object.clone(),
        error,
        item.on_table,
        world.world,
        world.dynamics,
    );
    let backoff = world.world.closure.approach_backoff_mm;
    if dynamic
        .guarded_move(&grasp.hand_in_object, grasp.spread, backoff)
        .is_err()
    {
        return 0.0; // the approach cannot start: the trial could not grasp at all
    }
    dynamic.close_to_touch();
    dynamic.squeeze_lift_and_shake(&world.thresholds).score
}

/// The grasp that competes with the planner's: a mesh's side grasp on its bounding box (what
/// the grasp planner falls back on). An object's predefined grasp does not: where grasps are
/// to be planned, it is not to be used.
pub fn competing_grasp(item: &CatalogObject) -> Option<GraspPose> {
    if !item.spec.starts_with("mesh:") {
        return None;
    }
    item.grasp(None).ok()?.to_pose().ok()
}

/// Plans on `item`'s model where it stands (its frame, on its table when it has one) and
/// keeps the grasp that holds best in the dynamic world, of `own` (when given: tried first)
/// and the planner's: the highest score with no pose error, then the highest mean under the
/// check's errors, then the order tried. When none holds at all, that is `own`, or else the
/// planner's own choice. A search that finds nothing is an error only without `own`.
pub fn plan_and_check(
    item: &CatalogObject,
    own: Option<GraspPose>,
    planner: &PlannerSettings,
    check: &CheckSettings,
    world: &TrialWorld,
) -> Result<CheckedGrasp, PlanError> {
    let target = ObjectTarget::new(
        item.object.clone(),
        Isometry3::identity(),
        item.on_table,
        world::ClosureSettings::default(),
    );
    let settings = PlannerSettings {
        top_k: check.candidates.max(1),
        ..*planner
    };
    // A search that finds nothing leaves `own` to be tried alone.
    let planned = match target.plan(&settings) {
        Ok(plan) => plan.grasps,
        Err(PlanError::NoGraspFound { .. }) if own.is_some() => Vec::new(),
        Err(e) => return Err(e),
    };
    let candidates = own
        .map(|g| (None, g))
        .into_iter()
        .chain(planned.iter().enumerate().map(|(rank, p)| {
            (
                Some(rank),
                GraspPose {
                    hand_in_object: p.hand_pose,
                    spread: p.spread,
                },
            )
        }));
    let mut best: Option<CheckedGrasp> = None;
    let (mut holding, mut tried) = (0, 0);
    for (rank, grasp) in candidates {
        tried += 1;
        let mut scores = vec![dynamic_score(item, &grasp, PoseError::default(), world)];
        if scores[0] >= 1.0 {
            holding += 1;
            for &error in &check.pose_errors {
                scores.push(dynamic_score(item, &grasp, error, world));
            }
        }
        let candidate = CheckedGrasp {
            grasp,
            scores,
            rank,
            tried: 0,
            holding: 0,
        };
        let key = |c: &CheckedGrasp| (c.scores[0], c.mean_score());
        if best.as_ref().is_none_or(|b| key(&candidate) > key(b)) {
            best = Some(candidate);
        }
    }
    // A plan holds one grasp at least; an empty one is no grasp found.
    let mut best = best.ok_or(PlanError::NoGraspFound {
        closures: 0,
        chains: 0,
        planning_ms: 0.0,
    })?;
    best.tried = tried;
    best.holding = holding;
    Ok(best)
}
