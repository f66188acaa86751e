//! The real grasp_planner process: a pose estimate in, a grasp command out; SIGTERM clean.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{GraspCommand, Header, ObjectPoseEstimate, Receiver, Sender};
use std::path::Path;
use std::time::{Duration, Instant};

#[test]
fn plans_a_grasp_and_stops_cleanly() {
    let prefix = ipc::testing::unique_prefix("grasp_planner");
    let experiment = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/experiment.toml");
    let objects = world::default_objects_dir();
    let args = [
        "--prefix",
        &prefix,
        "--experiment",
        experiment.to_str().unwrap(),
        "--objects-dir",
        objects.to_str().unwrap(),
    ];
    let process =
        ipc::testing::ServiceProcess::start(env!("CARGO_BIN_EXE_grasp_planner"), &args, &prefix)
            .unwrap();
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let poses: Sender<ObjectPoseEstimate> = Sender::open(&node, &names.object_pose()).unwrap();
    let commands: Receiver<GraspCommand> = Receiver::open(&node, &names.grasp_command()).unwrap();
    let header = Header {
        trial: 1,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: 1,
    };
    // Object 3 of the shipped experiment is the mug: palm at (-41, 0, 50).
    poses
        .send(ObjectPoseEstimate {
            header,
            object: 3,
            _reserved: 0,
            pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            _pad: 0,
        })
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let command = loop {
        if let Some(c) = commands.drain().unwrap().into_iter().next() {
            break c;
        }
        assert!(Instant::now() < deadline, "no grasp command");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert!(
        (command.hand_pose[0] + 41.0).abs() < 1e-4 && (command.hand_pose[2] - 50.0).abs() < 1e-4
    );
    assert_eq!(command.header.trial, 1);
    assert_eq!(process.terminate().unwrap(), Some(0));
    drop((poses, commands, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix).unwrap();
}
