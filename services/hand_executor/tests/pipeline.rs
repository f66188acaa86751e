//! All five processes over real iceoryx2 services: a trial start in, a trial report out.
//! Needs the other services' binaries beside this package's (`cargo test --workspace` builds
//! them all before any test runs).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::testing::ServiceProcess;
use ipc::{Receiver, TactileFrame};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use test_support::pipeline::{assert_matches_in_process, Runner, ScratchFiles};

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
        let ScratchFiles {
            dir,
            db,
            experiment,
        } = ScratchFiles::new(&prefix);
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
        assert_matches_in_process(&report, Path::new(&scratch.db), error, trial);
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
