//! Planning: the hand pose follows the object estimate; unknown objects and bad poses fail.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use grasp_planner::{GraspPlanner, PlanError};
use ipc::{Header, ObjectPoseEstimate};

fn estimate(object: u32, pose: [f32; 7]) -> ObjectPoseEstimate {
    ObjectPoseEstimate {
        header: Header {
            trial: 2,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: 1,
        },
        object,
        _reserved: 0,
        pose,
        _pad: 0,
    }
}

#[test]
fn hand_pose_is_the_grasp_carried_by_the_object_pose() {
    let specs = vec![
        "novel:mug".to_string(),
        "cylinder:diameter=60,height=150".to_string(),
    ];
    let planner = GraspPlanner::from_objects(&specs, &world::default_objects_dir()).unwrap();
    // At the origin: the mug's grasp file says palm at (-41, 0, 50), approach +x.
    let c = planner
        .on_pose(&estimate(0, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 5)
        .unwrap();
    assert!(
        (c.hand_pose[0] + 41.0).abs() < 1e-4
            && c.hand_pose[1].abs() < 1e-4
            && (c.hand_pose[2] - 50.0).abs() < 1e-4
    );
    assert_eq!((c.header.trial, c.header.sent_ns), (2, 5));
    // Turned 90 deg about z and moved: the palm centre turns with it.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let c = planner
        .on_pose(&estimate(0, [100.0, 0.0, 0.0, h, 0.0, 0.0, h]), 5)
        .unwrap();
    assert!(
        (c.hand_pose[0] - 100.0).abs() < 1e-3 && (c.hand_pose[1] + 41.0).abs() < 1e-3,
        "{:?}",
        c.hand_pose
    );
    // The cylinder's side grasp: spread 0, palm against its side at mid-height.
    let c = planner
        .on_pose(&estimate(1, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 0)
        .unwrap();
    assert_eq!(c.spread, 0.0);
    assert!((c.hand_pose[1] + 30.0).abs() < 1e-4 && (c.hand_pose[2] - 75.0).abs() < 1e-4);
}

#[test]
fn unknown_objects_and_bad_poses_are_errors() {
    let planner =
        GraspPlanner::from_objects(&["novel:box".to_string()], &world::default_objects_dir())
            .unwrap();
    assert!(matches!(
        planner.on_pose(&estimate(3, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 0),
        Err(PlanError::UnknownObject { index: 3, count: 1 })
    ));
    assert!(matches!(
        planner.on_pose(&estimate(0, [f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 0),
        Err(PlanError::Invalid(_))
    ));
    assert!(GraspPlanner::from_objects(
        &["novel:teapot".to_string()],
        &world::default_objects_dir()
    )
    .is_err());
}

/// The planned object of these tests: a primitive, so it has no grasp of its own.
const CYLINDER: &str = "cylinder:diameter=60,height=150";

/// The planner of an experiment on the cylinder whose grasps are planned.
fn planning(settings: planner::PlannerSettings) -> GraspPlanner {
    GraspPlanner::from_experiment(
        &[CYLINDER.to_string()],
        &world::default_objects_dir(),
        config::GraspSource::Planned,
        settings,
        &[],
    )
    .unwrap()
}

#[test]
fn planned_grasps_are_planned_once_at_the_estimate_and_hold_in_the_world() {
    let planner = planning(planner::PlannerSettings {
        budget_ms: 120_000,
        ..planner::PlannerSettings::default()
    });
    // The estimate: moved 40 mm along x and turned 90 deg about z.
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let pose = [40.0, 0.0, 0.0, h, 0.0, 0.0, h];
    let first = planner.on_pose(&estimate(0, pose), 1).unwrap();
    // A later trial at another estimate: the cached grasp carried by the new pose, not a
    // new plan (same hand pose relative to the object).
    let second = planner
        .on_pose(&estimate(0, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 2)
        .unwrap();
    let hand = |c: &ipc::GraspCommand| hand::pose_from_array(&c.hand_pose);
    let object = nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(40.0, 0.0, 0.0),
        nalgebra::UnitQuaternion::from_axis_angle(
            &nalgebra::Vector3::z_axis(),
            std::f32::consts::FRAC_PI_2,
        ),
    );
    let in_object = object.inverse() * hand(&first);
    let again = hand(&second);
    assert!((in_object.translation.vector - again.translation.vector).norm() < 1e-3);
    assert!(in_object.rotation.angle_to(&again.rotation) < 1e-3);
    assert_eq!(first.spread, second.spread);
    // The planned grasp, run by the simulated executor on the object at the origin, holds.
    let item = world::load_object(CYLINDER, &world::default_objects_dir()).unwrap();
    let sim = sim_world::SimWorld::of_item(&item, sim_world::PoseError::default());
    let outcome = sim.execute(&again, second.spread).unwrap();
    let a = sim.analyse(&outcome);
    assert!(a.force_closure && a.lift_ok && a.shake_ok, "{a:?}");
}

#[test]
fn a_search_that_ends_without_a_grasp_is_answered_no_grasp_found() {
    // A planned object with no grasp of its own to fall back on (a primitive: a mesh falls
    // back on a side grasp of its bounding box), and a search that cannot succeed (no grasp
    // to return: `top_k` 0; any search ending without one takes this path): the planner
    // says so, and the trial ends with that reason. Before, the estimate was dropped and
    // the trial waited for a command until the runner gave up (no_report after 120 s).
    let planner = planning(planner::PlannerSettings {
        top_k: 0,
        ..planner::PlannerSettings::default()
    });
    let c = planner
        .on_pose(&estimate(0, [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 3)
        .unwrap();
    assert_eq!(c.plan, ipc::PlanOutcome::NoGraspFound as u32);
    assert_eq!((c.header.trial, c.header.sent_ns), (2, 3));
    assert!(c.validate().is_ok());
}

#[test]
fn a_checked_grasp_in_the_experiment_is_taken_instead_of_a_plan() {
    // The launcher's check chose a grasp on the cylinder: palm 40 mm off its axis along -y
    // at 60 mm height, approaching along +y, spread 20 deg.
    let spec = world::GraspSpec {
        position_mm: [0.0, -40.0, 60.0],
        approach: [0.0, 1.0, 0.0],
        palm_y: [1.0, 0.0, 0.0],
        spread_deg: 20.0,
    };
    let checked = config::CheckedGrasp {
        object: CYLINDER.to_string(),
        grasp: spec.clone(),
        scores: vec![1.0, 1.0],
    };
    // A search that could find nothing (top_k 0): the answer is the checked grasp, so no
    // search ran.
    let planner = GraspPlanner::from_experiment(
        &[CYLINDER.to_string()],
        &world::default_objects_dir(),
        config::GraspSource::Planned,
        planner::PlannerSettings {
            top_k: 0,
            ..planner::PlannerSettings::default()
        },
        &[checked],
    )
    .unwrap();
    // At an estimate 100 mm along x: the checked grasp carried by it.
    let c = planner
        .on_pose(&estimate(0, [100.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]), 4)
        .unwrap();
    assert_eq!(c.plan, ipc::PlanOutcome::Planned as u32);
    let hand = hand::pose_from_array(&c.hand_pose);
    let t = hand.translation.vector;
    assert!(
        (t.x - 100.0).abs() < 1e-3 && (t.y + 40.0).abs() < 1e-3 && (t.z - 60.0).abs() < 1e-3,
        "{t:?}"
    );
    let approach = hand.rotation * nalgebra::Vector3::z();
    assert!(
        (approach - nalgebra::Vector3::y()).norm() < 1e-5,
        "{approach:?}"
    );
    assert!((c.spread - 20f32.to_radians()).abs() < 1e-6);
}
