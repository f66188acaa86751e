//! The real stability process: frames in, verdicts out, a bad frame dropped, SIGTERM clean,
//! under each idle strategy. (What each strategy costs in CPU is measured by the benchmarks,
//! `bench -- pipeline`, not asserted here.)

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, Receiver, Sender, StabilityVerdict, TactileFrame};
use std::path::Path;
use std::time::{Duration, Instant};

/// The stability process on `prefix` with `args`, and this test's ends of its services:
/// (process, node, frames in, verdicts out).
fn judging(
    prefix: &str,
    args: &[&str],
) -> (
    ipc::testing::ServiceProcess,
    ipc::PipelineNode,
    Sender<TactileFrame>,
    Receiver<StabilityVerdict>,
) {
    let mut all = vec!["--prefix", prefix];
    all.extend_from_slice(args);
    let process =
        ipc::testing::ServiceProcess::start(env!("CARGO_BIN_EXE_stability"), &all, prefix).unwrap();
    let (node, names) = ipc::open_node(prefix).unwrap();
    let frames = Sender::open(&node, &names.tactile_frame()).unwrap();
    let verdicts = Receiver::open(&node, &names.stability_verdict()).unwrap();
    (process, node, frames, verdicts)
}

#[test]
fn judges_frames_across_processes_and_stops_cleanly_when_blocking() {
    judges_frames_and_stops_cleanly("block");
}

#[test]
fn judges_frames_across_processes_and_stops_cleanly_when_spinning_then_blocking() {
    judges_frames_and_stops_cleanly("spin-then-block:500");
}

#[test]
fn judges_frames_across_processes_and_stops_cleanly_when_busy_polling() {
    judges_frames_and_stops_cleanly("busy-poll");
}

fn judges_frames_and_stops_cleanly(idle: &str) {
    let prefix = ipc::testing::unique_prefix("stability");
    let (process, node, frames, verdicts) = judging(&prefix, &["--idle", idle]);

    let item = world::load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )
    .unwrap();
    let g = item.grasp(None).unwrap().to_pose().unwrap();
    let sim = sim_world::SimWorld::new(
        item.object.clone(),
        Default::default(),
        false,
        Default::default(),
    );
    let out = sim.execute(&g.hand_in_object, g.spread).unwrap();
    let good = sim_hand::tactile_frame(
        Header {
            trial: 1,
            attempt: 0,
            seq: 1,
            _reserved: 0,
            sent_ns: 3,
        },
        &out,
    );
    let mut bad = good;
    bad.header.seq = 2;
    bad.contact_count = 500;
    let mut empty = TactileFrame::empty(good.header);
    empty.header.seq = 3;
    // Frames are judged in order: once the last one's verdict is in, the bad one was seen.
    let mut last = good;
    last.header.seq = 4;
    for f in [good, bad, empty, last] {
        frames.send(f).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    while !got.iter().any(|v: &StabilityVerdict| v.header.seq == 4) {
        got.extend(verdicts.drain().unwrap());
        assert!(Instant::now() < deadline, "{idle}: verdicts: {got:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
    let seqs: Vec<u32> = got.iter().map(|v| v.header.seq).collect();
    assert_eq!(seqs, [1, 3, 4], "{idle}: the bad frame is dropped");
    assert_eq!((got[0].stable, got[1].stable), (1, 0));
    assert_eq!(got[0].frame_sent_ns, 3);
    // The same frame gets the same verdict.
    assert_eq!((got[2].stable, got[2].score), (got[0].stable, got[0].score));

    assert_eq!(
        process.terminate().unwrap(),
        Some(0),
        "SIGTERM gives a clean exit"
    );
    drop((frames, verdicts, node));
    let shm = Path::new("/dev/shm");
    assert!(ipc::leftover_files(shm, &prefix)
        .iter()
        .all(|f| f.ends_with("global_mgmt")));
    ipc::remove_pipeline_files(shm, &prefix).unwrap();
}

fn committed_model() -> std::path::PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../models/stability-v2.model")
}

#[test]
fn the_classifier_process_gives_the_models_verdicts() {
    let model_path = committed_model();
    let model = stability::StabilityModel::load(&model_path).unwrap();
    let prefix = ipc::testing::unique_prefix("stability_classifier");
    let model_arg = model_path.display().to_string();
    let (process, node, frames, verdicts) =
        judging(&prefix, &["--judge", "classifier", "--model", &model_arg]);
    // The model's own reference frames: both verdicts among them.
    let sent: Vec<TactileFrame> = model
        .reference
        .iter()
        .enumerate()
        .map(|(k, r)| {
            let mut f = r.frame.to_frame();
            f.header.seq = k as u32 + 1;
            f
        })
        .collect();
    for f in &sent {
        frames.send(*f).unwrap();
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    let mut got = Vec::new();
    while got.len() < sent.len() {
        got.extend(verdicts.drain().unwrap());
        assert!(Instant::now() < deadline, "verdicts: {got:?}");
        std::thread::sleep(Duration::from_millis(5));
    }
    for (v, f) in got.iter().zip(&sent) {
        let want = model.judge(f, 0).unwrap();
        assert_eq!(v.header.seq, f.header.seq);
        assert_eq!((v.stable, v.score), (want.stable, want.score));
    }
    let stable = got.iter().filter(|v| v.stable == 1).count();
    assert!(
        stable > 0 && stable < got.len(),
        "{stable} of {}",
        got.len()
    );
    assert_eq!(process.terminate().unwrap(), Some(0));
    drop((frames, verdicts, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix).unwrap();
}

#[test]
fn a_damaged_model_stops_the_process_with_one_line_naming_the_file() {
    let dir = std::env::temp_dir().join(format!("stability-bad-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let mut bytes = std::fs::read(committed_model()).unwrap();
    let n = bytes.len();
    bytes[n - 3] ^= 0xff;
    let bad = dir.join("bad.model");
    std::fs::write(&bad, &bytes).unwrap();
    let prefix = ipc::testing::unique_prefix("stability_bad_model");
    for (path, what) in [
        (bad.clone(), "checksum mismatch"),
        (dir.join("missing.model"), "No such file"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_stability"))
            .args(["--prefix", &prefix, "--judge", "classifier", "--model"])
            .arg(&path)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(1));
        let stderr = String::from_utf8_lossy(&out.stderr);
        let line = stderr
            .lines()
            .find(|l| l.contains("error"))
            .unwrap_or_default();
        assert!(
            line.contains(&path.display().to_string()) && line.contains(what),
            "{stderr}"
        );
        assert!(!String::from_utf8_lossy(&out.stdout).contains("ready"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix).unwrap();
}
