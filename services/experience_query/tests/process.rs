//! The real experience_query process over real iceoryx2 services: a frame and an unstable
//! verdict in, an adjustment out; SIGTERM stops it with exit code 0 and nothing of its
//! services left in /dev/shm.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Adjustment, Header, Receiver, Sender, StabilityVerdict, TactileFrame};
use std::path::Path;
use std::time::{Duration, Instant};

const CONFIG: &str = include_str!("../../../tests/data/db-tiny.toml");

#[test]
fn answers_an_unstable_frame_across_processes_and_stops_cleanly() {
    let prefix = ipc::testing::unique_prefix("experience_query");
    let db = std::env::temp_dir().join(format!("{prefix}.rkyv"));
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    let data = experience_build::build(&config, CONFIG, 2, &experience_build::Progress::default())
        .unwrap();
    experience::write_database(&data, &db).unwrap();

    let process = ipc::testing::ServiceProcess::start(
        env!("CARGO_BIN_EXE_experience_query"),
        &["--db", db.to_str().unwrap(), "--prefix", &prefix],
        &prefix,
    )
    .unwrap();

    let (node, names) = ipc::open_node(&prefix).unwrap();
    let frames: Sender<TactileFrame> = Sender::open(&node, &names.tactile_frame()).unwrap();
    let verdicts: Sender<StabilityVerdict> =
        Sender::open(&node, &names.stability_verdict()).unwrap();
    let answers: Receiver<Adjustment> = Receiver::open(&node, &names.adjustment()).unwrap();

    // The cylinder's stable grasp with the object shifted 10 mm: on the grid.
    let item = world::load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )
    .unwrap();
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let error = sim_world::PoseError {
        x_mm: 10.0,
        y_mm: 0.0,
        theta_deg: 0.0,
    };
    let sim = sim_world::SimWorld::new(item.object.clone(), error, false, Default::default());
    let o = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
    let header = Header {
        trial: 4,
        attempt: 0,
        seq: 1,
        _reserved: 0,
        sent_ns: 5,
    };
    let frame = sim_hand::tactile_frame(header, &o);
    frames.send(frame).unwrap();
    verdicts
        .send(StabilityVerdict {
            header,
            stable: 0,
            confidently_unstable: 1,
            _pad: 0,
            score: 0.0,
            frame_sent_ns: 5,
            frame_received_ns: 5,
        })
        .unwrap();

    let deadline = Instant::now() + Duration::from_secs(10);
    let answer = loop {
        if let Some(a) = answers.drain().unwrap().into_iter().next() {
            break a;
        }
        assert!(Instant::now() < deadline, "no adjustment within 10 s");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(
        (
            answer.header.trial,
            answer.header.attempt,
            answer.header.seq
        ),
        (4, 0, 1)
    );
    assert_eq!(answer.decision(), Some(ipc::Decision::Adjust));
    assert!(answer.nearest_experience_distance < 1e-3);
    assert_eq!(answer.frame_sent_ns, 5);
    assert!(answer.validate().is_ok());

    assert_eq!(
        process.terminate().unwrap(),
        Some(0),
        "SIGTERM gives a clean exit"
    );
    drop((frames, verdicts, answers, node));
    let shm = Path::new("/dev/shm");
    let left = ipc::leftover_files(shm, &prefix);
    assert!(
        left.iter().all(|f| f.ends_with("global_mgmt")),
        "left in /dev/shm: {left:?}"
    );
    ipc::remove_pipeline_files(shm, &prefix).unwrap();
    std::fs::remove_file(&db).unwrap();
}

#[test]
fn a_database_with_one_bit_flipped_is_refused_at_start() {
    // One flipped bit in an adjustment's bytes (deep in the payload, where only the checksum
    // sees it): the process says so in one line and exits 1, it never prints `ready`.
    let prefix = ipc::testing::unique_prefix("experience_query_flip");
    let db = std::env::temp_dir().join(format!("{prefix}.rkyv"));
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    let data = experience_build::build(&config, CONFIG, 2, &experience_build::Progress::default())
        .unwrap();
    experience::write_database(&data, &db).unwrap();
    let mut bytes = std::fs::read(&db).unwrap();
    let at = bytes.len() / 2;
    bytes[at] ^= 0x20;
    std::fs::write(&db, &bytes).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_experience_query"))
        .args(["--db", db.to_str().unwrap(), "--prefix", &prefix])
        .output()
        .unwrap();
    std::fs::remove_file(&db).unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(String::from_utf8_lossy(&out.stdout).is_empty());
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    assert!(
        lines[0].starts_with("experience_query: error: ")
            && lines[0].contains(db.file_name().unwrap().to_str().unwrap())
            && lines[0].contains("checksum mismatch"),
        "{stderr}"
    );
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
}

#[test]
fn thresholds_out_of_order_are_refused_before_anything_starts() {
    // t1 (close enough) beyond t2 (no similar experience) was accepted; tgrasp-db refused it.
    for (t1, t2, needle) in [
        ("50", "10", "t1 50 > t2 10"),
        ("nan", "10", "must be finite"),
        ("-1", "10", "must be finite"),
    ] {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_experience_query"))
            .args(["--db", "/nonexistent.rkyv"])
            .arg(format!("--t1={t1}"))
            .arg(format!("--t2={t2}"))
            .args(["--prefix", "thresholds_never_started"])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(
            err.contains(needle) && !err.contains("nonexistent"),
            "{err}"
        );
        assert!(out.stdout.is_empty(), "never ready");
    }
}
