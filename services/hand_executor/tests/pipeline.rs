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

/// A test's pipeline files in a scratch folder (its database and experiment config), and
/// how to start its processes with them.
struct Scratch {
    prefix: String,
    dir: PathBuf,
    db: String,
    experiment: String,
    objects: String,
}

impl Scratch {
    fn new(tag: &str) -> Self {
        let prefix = ipc::testing::unique_prefix(tag);
        let dir = std::env::temp_dir().join(&prefix);
        std::fs::create_dir_all(&dir).unwrap();
        let db = dir.join("db.rkyv");
        let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
        experience::write_database(
            &experience::build(&config, CONFIG, 2, &experience::Progress::default()).unwrap(),
            &db,
        )
        .unwrap();
        let experiment = dir.join("experiment.toml");
        std::fs::write(
            &experiment,
            "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 1\nseed = 1\nmax_adjustments = 2\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n",
        )
        .unwrap();
        let text = |p: &Path| p.to_str().unwrap().to_string();
        Scratch {
            db: text(&db),
            experiment: text(&experiment),
            objects: text(&world::default_objects_dir()),
            prefix,
            dir,
        }
    }

    /// Starts pipeline process `name` with the arguments it needs here, then `extra`.
    fn start(&self, name: &str, extra: &[&str]) -> ServiceProcess {
        let mut args = vec!["--prefix", self.prefix.as_str()];
        match name {
            "experience_query" => args.extend(["--db", self.db.as_str()]),
            "grasp_planner" | "hand_executor" => args.extend([
                "--experiment",
                self.experiment.as_str(),
                "--objects-dir",
                self.objects.as_str(),
            ]),
            _ => {}
        }
        args.extend_from_slice(extra);
        ServiceProcess::start(sibling(name).to_str().unwrap(), &args, &self.prefix).unwrap()
    }

    /// Stops the processes (each must exit 0) and removes everything the test made.
    fn finish(self, processes: Vec<ServiceProcess>) {
        for p in processes {
            assert_eq!(p.terminate().unwrap(), Some(0));
        }
        ipc::remove_pipeline_files(Path::new("/dev/shm"), &self.prefix).unwrap();
        std::fs::remove_dir_all(&self.dir).unwrap();
    }
}

/// A trial start with adjustment on the experiment's first object.
fn trial_start(trial: u32, pose_error: [f32; 3]) -> TrialStart {
    TrialStart {
        header: Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        },
        object: 0,
        adjust: 1,
        pose_error,
        _reserved: 0,
    }
}

#[test]
fn five_processes_run_a_trial_to_its_report() {
    let scratch = Scratch::new("pipeline");
    let processes = [
        "experience_query",
        "stability",
        "perception",
        "grasp_planner",
        "hand_executor",
    ]
    .iter()
    .map(|name| scratch.start(name, &[]))
    .collect();
    let (node, names) = ipc::open_node(&scratch.prefix).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let reports: Receiver<TrialReport> = Receiver::open(&node, &names.trial_report()).unwrap();
    for (trial, error) in [(1u32, [0.0f32, 0.0, 0.0]), (2, [10.0, -10.0, 0.17])] {
        starts.send(trial_start(trial, error)).unwrap();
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
    drop((starts, reports, node));
    scratch.finish(processes);
}

#[test]
fn a_trial_completes_when_experience_query_comes_up_late() {
    // The query process is down when the hand needs an answer; the executor sends the same
    // frame again after its deadline (2 s), by which time the query process is up.
    let scratch = Scratch::new("pipeline_late");
    let mut processes = vec![
        // Every grasp judged unstable: the trial needs the query's answer.
        scratch.start("stability", &["--min-epsilon", "1000"]),
        scratch.start("perception", &[]),
        scratch.start("grasp_planner", &[]),
        scratch.start("hand_executor", &[]),
    ];
    let (node, names) = ipc::open_node(&scratch.prefix).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let reports: Receiver<TrialReport> = Receiver::open(&node, &names.trial_report()).unwrap();
    let sent = Instant::now();
    starts.send(trial_start(1, [10.0, -10.0, 0.17])).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    processes.push(scratch.start("experience_query", &[]));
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
    drop((starts, reports, node));
    scratch.finish(processes);
}
