//! The check keeps a planned grasp that holds in the dynamic world where the planner's own
//! choice drops.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use checked_grasps::{dynamic_score, plan_and_check, CheckSettings, TrialWorld};
use sim_world::PoseError;

fn bottle() -> world::CatalogObject {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../tests/data/meshes/bottle.obj"
    );
    world::load_object(
        &format!("mesh:{path},mass_g=300"),
        &world::default_objects_dir(),
    )
    .unwrap()
}

#[test]
fn the_grasp_kept_holds_in_the_dynamic_world_where_the_planners_choice_drops() {
    let item = bottle();
    let settings = planner::PlannerSettings {
        seed: 1,
        budget_ms: 60_000,
        ..planner::PlannerSettings::default()
    };
    let world = TrialWorld::default();
    let check = CheckSettings::default();
    let checked = plan_and_check(&item, &settings, &check, &world).unwrap();
    // The planner's own choice (its first grasp) drops on the lift: that is why the check is.
    let first = item.object.clone();
    let plan = planner::ObjectTarget::new(
        first,
        nalgebra::Isometry3::identity(),
        item.on_table,
        world::ClosureSettings::default(),
    )
    .plan(&planner::PlannerSettings {
        top_k: check.candidates,
        ..settings
    })
    .unwrap();
    let own = world::GraspPose {
        hand_in_object: plan.grasps[0].hand_pose,
        spread: plan.grasps[0].spread,
    };
    assert_eq!(
        dynamic_score(&item, &own, PoseError::default(), &world),
        0.0
    );
    // The kept one holds with no pose error, was tried under every error of the check, and
    // is another of the planner's grasps.
    assert_eq!(checked.scores[0], 1.0, "{checked:?}");
    assert_eq!(checked.scores.len(), 1 + check.pose_errors.len());
    assert!(
        checked.rank > 0 && checked.rank < checked.tried,
        "{checked:?}"
    );
    assert!(
        checked.holding >= 1 && checked.holding < checked.tried,
        "{checked:?}"
    );
    // Its scores are the dynamic world's, run again.
    for (error, score) in std::iter::once(PoseError::default())
        .chain(check.pose_errors.iter().copied())
        .zip(&checked.scores)
    {
        assert_eq!(
            dynamic_score(&item, &checked.grasp, error, &world),
            *score,
            "{error}"
        );
    }
}
