//! All five processes over real iceoryx2 services: a trial start in, a trial report out.
//! Needs the other services' binaries beside this package's (`cargo test --workspace` builds
//! them all before any test runs).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::testing::ServiceProcess;
use ipc::{Header, Receiver, Sender, TrialReport, TrialStart};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const CONFIG: &str = include_str!("../../../tests/data/db-small-2d.toml");

fn sibling(name: &str) -> PathBuf {
    let exe = Path::new(env!("CARGO_BIN_EXE_hand_executor")).with_file_name(name);
    assert!(
        exe.is_file(),
        "{} is not built: run the workspace's tests (cargo test --workspace ...)",
        exe.display()
    );
    exe
}

/// The test's database and experiment config in a scratch folder: (folder, db, experiment).
fn scratch_files(prefix: &str) -> (PathBuf, PathBuf, PathBuf) {
    let scratch = std::env::temp_dir().join(prefix);
    std::fs::create_dir_all(&scratch).unwrap();
    let db = scratch.join("db.rkyv");
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    experience::write_database(
        &experience::build(&config, CONFIG, 2, &experience::Progress::default()).unwrap(),
        &db,
    )
    .unwrap();
    let experiment = scratch.join("experiment.toml");
    std::fs::write(
        &experiment,
        "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 1\nseed = 1\nmax_adjustments = 2\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n",
    )
    .unwrap();
    (scratch, db, experiment)
}

#[test]
fn five_processes_run_a_trial_to_its_report() {
    let prefix = ipc::testing::unique_prefix("pipeline");
    let (scratch, db, experiment) = scratch_files(&prefix);
    let objects = world::default_objects_dir();
    let (db_s, exp_s, obj_s) = (
        db.to_str().unwrap(),
        experiment.to_str().unwrap(),
        objects.to_str().unwrap(),
    );
    let start = |name: &str, extra: &[&str]| {
        let mut args = vec!["--prefix", &*prefix];
        args.extend_from_slice(extra);
        ServiceProcess::start(sibling(name).to_str().unwrap(), &args, &prefix).unwrap()
    };
    let processes = vec![
        start("experience_query", &["--db", db_s]),
        start("stability", &[]),
        start("perception", &[]),
        start(
            "grasp_planner",
            &["--experiment", exp_s, "--objects-dir", obj_s],
        ),
        start(
            "hand_executor",
            &["--experiment", exp_s, "--objects-dir", obj_s],
        ),
    ];
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let reports: Receiver<TrialReport> = Receiver::open(&node, &names.trial_report()).unwrap();
    for (trial, error) in [(1u32, [0.0f32, 0.0, 0.0]), (2, [10.0, -10.0, 0.17])] {
        let header = Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        starts
            .send(TrialStart {
                header,
                object: 0,
                adjust: 1,
                pose_error: error,
                _reserved: 0,
            })
            .unwrap();
        let deadline = Instant::now() + Duration::from_secs(20);
        let report = loop {
            if let Some(r) = reports
                .drain()
                .unwrap()
                .into_iter()
                .find(|r| r.header.trial == trial)
            {
                break r;
            }
            assert!(Instant::now() < deadline, "no report for trial {trial}");
            std::thread::sleep(Duration::from_millis(5));
        };
        assert!([0.0, 0.5, 1.0].contains(&report.score));
        assert!(report.adjustments <= 2);
        if trial == 1 {
            assert_eq!(
                (report.score, report.adjustments),
                (1.0, 0),
                "no error, the stable grasp"
            );
        }
    }
    for p in processes {
        assert_eq!(p.terminate().unwrap(), Some(0));
    }
    drop((starts, reports, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix).unwrap();
    std::fs::remove_dir_all(&scratch).unwrap();
}

#[test]
fn a_trial_completes_when_experience_query_comes_up_late() {
    // The query process is down when the hand needs an answer; the executor sends the same
    // frame again after its deadline (2 s), by which time the query process is up.
    let prefix = ipc::testing::unique_prefix("pipeline_late");
    let (scratch, db, experiment) = scratch_files(&prefix);
    let objects = world::default_objects_dir();
    let (db_s, exp_s, obj_s) = (
        db.to_str().unwrap(),
        experiment.to_str().unwrap(),
        objects.to_str().unwrap(),
    );
    let start = |name: &str, extra: &[&str]| {
        let mut args = vec!["--prefix", &*prefix];
        args.extend_from_slice(extra);
        ServiceProcess::start(sibling(name).to_str().unwrap(), &args, &prefix).unwrap()
    };
    let mut processes = vec![
        // Every grasp judged unstable: the trial needs the query's answer.
        start("stability", &["--min-epsilon", "1000"]),
        start("perception", &[]),
        start(
            "grasp_planner",
            &["--experiment", exp_s, "--objects-dir", obj_s],
        ),
        start(
            "hand_executor",
            &["--experiment", exp_s, "--objects-dir", obj_s],
        ),
    ];
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let reports: Receiver<TrialReport> = Receiver::open(&node, &names.trial_report()).unwrap();
    let sent = Instant::now();
    let header = Header {
        trial: 1,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: ipc::now_ns(),
    };
    starts
        .send(TrialStart {
            header,
            object: 0,
            adjust: 1,
            pose_error: [10.0, -10.0, 0.17],
            _reserved: 0,
        })
        .unwrap();
    std::thread::sleep(Duration::from_millis(500));
    processes.push(start("experience_query", &["--db", db_s]));
    let deadline = Instant::now() + Duration::from_secs(30);
    let report = loop {
        if let Some(r) = reports.drain().unwrap().into_iter().next() {
            break r;
        }
        assert!(Instant::now() < deadline, "no report");
        std::thread::sleep(Duration::from_millis(10));
    };
    assert_eq!(report.header.trial, 1);
    assert_ne!(
        report.fail_reason,
        hand_executor::executor::fail_reason::TIMEOUT
    );
    assert!(
        sent.elapsed() >= Duration::from_secs(2),
        "the answer can only have come after a re-sent frame"
    );
    for p in processes {
        assert_eq!(p.terminate().unwrap(), Some(0));
    }
    drop((starts, reports, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix).unwrap();
    std::fs::remove_dir_all(&scratch).unwrap();
}
