//! The real perception process: a trial start in, the nominal pose out; SIGTERM clean.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, ObjectPoseEstimate, Receiver, Sender, TrialStart};
use std::time::{Duration, Instant};

#[test]
fn answers_a_trial_start_and_stops_cleanly() {
    let prefix = ipc::testing::unique_prefix("perception");
    let process = ipc::testing::ServiceProcess::start(
        env!("CARGO_BIN_EXE_perception"),
        &["--prefix", &prefix],
        &prefix,
    )
    .unwrap();
    // Started alone, not by the launcher: its shared memory is private all the same
    // (iceoryx2 makes its management segment world-writable).
    let files = ipc::leftover_files(std::path::Path::new("/dev/shm"), &prefix);
    assert!(!files.is_empty());
    for f in &files {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(std::path::Path::new("/dev/shm").join(f))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0, "{f}: {mode:o}");
    }
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let poses: Receiver<ObjectPoseEstimate> = Receiver::open(&node, &names.object_pose()).unwrap();
    let header = Header {
        trial: 8,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: 1,
    };
    starts
        .send(TrialStart {
            header,
            object: 2,
            adjust: 1,
        })
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(10);
    let pose = loop {
        if let Some(p) = poses.drain().unwrap().into_iter().next() {
            break p;
        }
        assert!(Instant::now() < deadline, "no pose estimate");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!((pose.header.trial, pose.object), (8, 2));
    assert_eq!(
        pose.pose,
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        "the nominal pose"
    );
    assert_eq!(process.terminate().unwrap(), Some(0));
    drop((starts, poses, node));
    ipc::remove_pipeline_files(std::path::Path::new("/dev/shm"), &prefix).unwrap();
}
