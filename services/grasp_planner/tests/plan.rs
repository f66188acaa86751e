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
