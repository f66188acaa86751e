//! The check keeps a planned grasp that holds in the dynamic world where the planner's own
//! choice drops.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use checked_grasps::{dynamic_score, plan_and_check, CheckSettings, TrialWorld};
use sim_world::PoseError;

fn mesh(name: &str, mass_g: f32) -> world::CatalogObject {
    let path = format!(
        "{}/../../tests/data/meshes/{name}.obj",
        env!("CARGO_MANIFEST_DIR")
    );
    world::load_object(
        &format!("mesh:{path},mass_g={mass_g}"),
        &world::default_objects_dir(),
    )
    .unwrap()
}

fn bottle() -> world::CatalogObject {
    mesh("bottle", 300.0)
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
    let checked = plan_and_check(&item, None, &settings, &check, &world).unwrap();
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
        checked.rank.is_some_and(|r| r > 0 && r < checked.tried),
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

#[test]
fn a_meshs_bounding_box_grasp_competes_and_is_kept_only_when_it_holds_better() {
    // The torus: none of the planner's grasps holds there with no pose error.
    let item = mesh("torus", 200.0);
    let own = checked_grasps::competing_grasp(&item).expect("a mesh has its bounding-box grasp");
    assert!(checked_grasps::competing_grasp(
        &world::load_object("novel:mug", &world::default_objects_dir()).unwrap()
    )
    .is_none());
    let world = TrialWorld::default();
    let check = CheckSettings::default();
    let settings = planner::PlannerSettings {
        seed: 1,
        budget_ms: 60_000,
        ..planner::PlannerSettings::default()
    };
    let alone = plan_and_check(&item, None, &settings, &check, &world).unwrap();
    let with_own = plan_and_check(&item, Some(own), &settings, &check, &world).unwrap();
    assert_eq!(with_own.tried, alone.tried + 1);
    let own_score = dynamic_score(&item, &own, PoseError::default(), &world);
    // The kept grasp holds at least as well as either; the bounding-box grasp, tried first,
    // is kept on a tie.
    let key = |c: &checked_grasps::CheckedGrasp| (c.scores[0], c.mean_score());
    assert!(
        key(&with_own) >= key(&alone),
        "{with_own:?} against {alone:?}"
    );
    assert!(with_own.scores[0] >= own_score);
    if with_own.rank.is_none() {
        assert_eq!(with_own.scores[0], own_score, "its own run again");
    }
}
