//! All five processes over real iceoryx2 services: a trial start in, a trial report out.
//! Needs the other services' binaries beside this package's (`cargo test --workspace` builds
//! them all before any test runs).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

#[path = "../../../tests/support/in_process.rs"]
mod in_process;

use iceoryx2::node::Node;
use ipc::testing::ServiceProcess;
use ipc::{Header, Receiver, Sender, TactileFrame, TrialReport, TrialSetup, TrialStart};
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

/// The runner's side of a test pipeline: it sets up and starts trials (the pose error to
/// the executor alone, as the launcher does) and collects reports.
struct Runner {
    setups: Sender<TrialSetup>,
    starts: Sender<TrialStart>,
    reports: Receiver<TrialReport>,
    _node: Node<ipc::Transport>,
}

impl Runner {
    fn new(prefix: &str) -> Self {
        let (node, names) = ipc::open_node(prefix).unwrap();
        Runner {
            setups: Sender::open(&node, &names.trial_setup()).unwrap(),
            starts: Sender::open(&node, &names.trial_start()).unwrap(),
            reports: Receiver::open(&node, &names.trial_report()).unwrap(),
            _node: node,
        }
    }

    /// Starts a trial with adjustment on the experiment's first object.
    fn start(&self, trial: u32, pose_error: [f32; 3]) {
        let header = Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        self.setups
            .send(TrialSetup {
                header,
                object: 0,
                adjust: 1,
                pose_error,
                _reserved: 0,
            })
            .unwrap();
        self.starts
            .send(TrialStart {
                header,
                object: 0,
                adjust: 1,
            })
            .unwrap();
    }

    fn report(&self, trial: u32, timeout: Duration) -> TrialReport {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = self
                .reports
                .drain()
                .unwrap()
                .into_iter()
                .find(|r| r.header.trial == trial)
            {
                return r;
            }
            assert!(Instant::now() < deadline, "no report for trial {trial}");
            std::thread::sleep(Duration::from_millis(5));
        }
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
    let runner = Runner::new(&scratch.prefix);
    for (trial, error) in [(1u32, [0.0f32, 0.0, 0.0]), (2, [10.0, -10.0, 0.17])] {
        runner.start(trial, error);
        let report = runner.report(trial, Duration::from_secs(20));
        // What came over iceoryx2 is the trial the loop runs in-process, attempt by attempt.
        let want = in_process::expected_trial(
            true,
            std::path::Path::new(&scratch.db),
            "cylinder:diameter=60,height=150",
            error,
            true,
            2,
            trial,
        );
        assert_eq!(
            trial::TrialTrace::of_report(&report).without_timings(),
            want.trace().without_timings()
        );
        if trial == 1 {
            assert_eq!(
                (report.score, report.adjustments),
                (1.0, 0),
                "no error, the stable grasp"
            );
        }
    }
    drop(runner);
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
    let runner = Runner::new(&scratch.prefix);
    let (node, names) = ipc::open_node(&scratch.prefix).unwrap();
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame()).unwrap();
    runner.start(1, [10.0, -10.0, 0.17]);
    // The first frame is out (and nobody can answer it) before the query process starts.
    let deadline = Instant::now() + Duration::from_secs(20);
    let first = loop {
        if let Some(f) = frames.drain().unwrap().into_iter().next() {
            break f;
        }
        assert!(Instant::now() < deadline, "no frame");
        std::thread::sleep(Duration::from_millis(5));
    };
    processes.push(scratch.start("experience_query", &[]));
    let mut seen = Vec::new();
    let deadline = Instant::now() + Duration::from_secs(30);
    let report = loop {
        seen.extend(frames.drain().unwrap());
        if let Some(r) = runner.reports.drain().unwrap().into_iter().next() {
            break r;
        }
        assert!(Instant::now() < deadline, "no report");
        std::thread::sleep(Duration::from_millis(5));
    };
    assert_eq!(report.header.trial, 1);
    assert_ne!(report.reason(), Some(ipc::FailReason::Timeout));
    // The first attempt's answer came to the first frame sent again, after the deadline.
    let same = |f: &&TactileFrame| (f.header.trial, f.header.attempt, f.header.seq) == (1, 0, 0);
    let again = seen.iter().rfind(same).expect("the first frame sent again");
    assert!(again.header.sent_ns - first.header.sent_ns >= 2_000_000_000);
    assert_eq!(again.contacts, first.contacts);
    drop((runner, frames, node));
    scratch.finish(processes);
}
