//! `tgrasp run` with the real processes: trials through the whole pipeline, a killed
//! experience_query restarted, SIGTERM stopping everything cleanly; bad configs start nothing.
//! Needs the services' binaries beside `tgrasp` (`cargo test --workspace` builds them).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

#[path = "../../../tests/support/in_process.rs"]
mod in_process;

use ipc::{Header, Receiver, Sender, TrialReport, TrialSetup, TrialStart};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const DB_CONFIG: &str = include_str!("../../../tests/data/db-small-2d.toml");

/// The launcher, without `CARGO` in its environment: under `cargo test` it would otherwise
/// try to build a missing binary (the bad-config case) while cargo holds the build lock.
fn tgrasp() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tgrasp"));
    c.env_remove("CARGO");
    c
}

fn setup(prefix: &str) -> (PathBuf, PathBuf) {
    let dir = std::env::temp_dir().join(prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let db = dir.join("db.rkyv");
    let config = config::DbConfig::parse(DB_CONFIG, Path::new("db.toml")).unwrap();
    experience::write_database(
        &experience::build(&config, DB_CONFIG, 2, &experience::Progress::default()).unwrap(),
        &db,
    )
    .unwrap();
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 1\nseed = 1\nmax_adjustments = 2\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n").unwrap();
    let objects = world::default_objects_dir();
    let (db, experiment, objects) = (db.display(), experiment.display(), objects.display());
    let pipeline = format!(
        r#"prefix = "{prefix}"
stability = "analytic"
ready_timeout_s = 20.0
stop_grace_s = 3.0
[processes.experience_query]
binary = "experience_query"
args = ["--db", "{db}"]
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
[processes.stability]
binary = "stability"
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
[processes.perception]
binary = "perception"
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
[processes.grasp_planner]
binary = "grasp_planner"
args = ["--experiment", "{experiment}", "--objects-dir", "{objects}"]
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
[processes.hand_executor]
binary = "hand_executor"
args = ["--experiment", "{experiment}", "--objects-dir", "{objects}"]
depends_on = ["experience_query", "stability", "perception", "grasp_planner"]
restart = {{ policy = "never" }}
"#
    );
    let path = dir.join("pipeline.toml");
    std::fs::write(&path, pipeline).unwrap();
    (dir, path)
}

/// Runs trial `trial` (the cylinder, 10 mm off, with adjustment) through the launched
/// pipeline and checks its report against the same trial run in-process.
fn trial(runner: &Runner, dir: &Path, trial: u32) -> TrialReport {
    let header = Header {
        trial,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: ipc::now_ns(),
    };
    let pose_error = [10.0, 0.0, 0.0];
    runner
        .setups
        .send(TrialSetup {
            header,
            object: 0,
            adjust: 1,
            pose_error,
            _reserved: 0,
        })
        .unwrap();
    runner
        .starts
        .send(TrialStart {
            header,
            object: 0,
            adjust: 1,
        })
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(30);
    let report = loop {
        if let Some(r) = runner
            .reports
            .drain()
            .unwrap()
            .into_iter()
            .find(|r| r.header.trial == trial)
        {
            break r;
        }
        assert!(Instant::now() < deadline, "no report for trial {trial}");
        std::thread::sleep(Duration::from_millis(10));
    };
    let want = in_process::expected_trial(
        true,
        &dir.join("db.rkyv"),
        "cylinder:diameter=60,height=150",
        pose_error,
        true,
        2,
        trial,
    );
    assert_eq!(
        trial::TrialTrace::of_report(&report).without_timings(),
        want.trace().without_timings()
    );
    report
}

/// The test's side of the pipeline: trial set-ups and starts out, reports in.
struct Runner {
    setups: Sender<TrialSetup>,
    starts: Sender<TrialStart>,
    reports: Receiver<TrialReport>,
    _node: iceoryx2::node::Node<ipc::Transport>,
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
}

fn pids_of(pattern: &str) -> Vec<u32> {
    let out = Command::new("pgrep")
        .args(["-f", pattern])
        .output()
        .unwrap();
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect()
}

#[test]
fn runs_trials_restarts_a_killed_process_and_stops_cleanly() {
    let prefix = ipc::testing::unique_prefix("launcher");
    let (dir, config) = setup(&prefix);
    let mut launcher = tgrasp()
        .args(["run", "--config", config.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(launcher.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "pipeline ready");
    let runner = Runner::new(&prefix);
    trial(&runner, &dir, 1);

    // SIGKILL experience_query: the launcher starts it again and trials go on.
    let db_arg = dir.join("db.rkyv").display().to_string();
    let before = pids_of(&format!("experience_query --db {db_arg}"));
    assert_eq!(before.len(), 1, "{before:?}");
    Command::new("kill")
        .args(["-KILL", &before[0].to_string()])
        .status()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(20);
    loop {
        let now = pids_of(&format!("experience_query --db {db_arg}"));
        if now.len() == 1 && now != before {
            break;
        }
        assert!(
            Instant::now() < deadline,
            "experience_query was not restarted"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    // The restarted process answers as the first one did.
    trial(&runner, &dir, 2);

    drop(runner);
    Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(launcher.wait().unwrap().code(), Some(0));
    assert!(
        pids_of(&prefix).is_empty(),
        "processes left: {:?}",
        pids_of(&prefix)
    );
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_bad_config_starts_nothing() {
    let prefix = ipc::testing::unique_prefix("launcher_bad");
    let (dir, config) = setup(&prefix);
    let text = std::fs::read_to_string(&config).unwrap();
    for (bad, needle) in [
        (
            text.replace("binary = \"stability\"", "binary = \"no_such_binary\""),
            "no_such_binary",
        ),
        (
            text.replace(
                "binary = \"perception\"",
                "binary = \"perception\"\ndepends_on = [\"hand_executor\"]",
            ),
            "dependency cycle",
        ),
        (
            text.replace("stop_grace_s = 3.0", "stop_grace_s = 3.0\ncolour = 1"),
            "colour",
        ),
        (
            text.replace("ready_timeout_s = 20.0", "ready_timeout_s = 0.0"),
            "ready_timeout_s",
        ),
    ] {
        std::fs::write(&config, bad).unwrap();
        let out = tgrasp()
            .args(["run", "--config", config.to_str().unwrap()])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(1), "{err}");
        assert!(err.contains(needle), "expected {needle:?} in {err}");
        assert!(pids_of(&prefix).is_empty());
        assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn the_experiment_writes_table_and_figure_and_resumes() {
    let prefix = ipc::testing::unique_prefix("launcher_exp");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\", \"novel:mug\"]\ntrials_per_object = 1\nseed = 3\nmax_adjustments = 2\n[pose_error]\nx_mm = 20.0\ny_mm = 20.0\ntheta_deg = 10.0\n").unwrap();
    let out = dir.join("results");
    // The database as an older build wrote it (format version 1): rebuilt from --db-config.
    let db = dir.join("db.rkyv");
    let mut bytes = std::fs::read(&db).unwrap();
    bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
    std::fs::write(&db, bytes).unwrap();
    let db_config = dir.join("db.toml");
    std::fs::write(&db_config, DB_CONFIG).unwrap();
    let run = || {
        tgrasp()
            .args([
                "experiment",
                "--config",
                experiment.to_str().unwrap(),
                "--pipeline",
                pipeline.to_str().unwrap(),
                "--db-config",
                db_config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .output()
            .unwrap()
    };
    let first = run();
    let stderr = String::from_utf8_lossy(&first.stderr);
    assert_eq!(first.status.code(), Some(0), "{stderr}");
    assert!(stderr.contains("older format: rebuilding"), "{stderr}");
    assert!(experience::ExperienceDb::open(&db).is_ok());
    let trials = std::fs::read_to_string(out.join("trials.jsonl")).unwrap();
    assert_eq!(
        trials.lines().count(),
        4,
        "2 objects x 1 error x with/without"
    );
    // Every line carries the trace: one attempt per closure, and how the final grasp held.
    let lines: Vec<serde_json::Value> = trials
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for line in &lines {
        let attempts = line["attempts"].as_array().unwrap();
        let adjustments = line["adjustments"].as_u64().unwrap() as usize;
        assert_eq!(attempts.len(), adjustments + 1, "{line}");
        let adjusted = attempts
            .iter()
            .filter(|a| a["decision"] == "adjust" && a["adjustment"].is_object())
            .count();
        assert_eq!(adjusted, adjustments, "{line}");
        assert_eq!(line["score"], line["outcome"]["score"]);
        let score = line["score"].as_f64().unwrap();
        assert_eq!(line["outcome"]["reason"].is_null(), score == 1.0, "{line}");
        assert!(line["outcome"]["epsilon"].is_number(), "{line}");
        if line["plan"]["adjust"] == false {
            assert_eq!(adjustments, 0);
        }
    }
    // The breakdown: per object and all, with and without; its endings add up.
    let breakdown: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("breakdown.json")).unwrap())
            .unwrap();
    let rows = breakdown.as_array().unwrap();
    assert_eq!(rows.len(), 6, "(2 objects + all) x with/without");
    for row in rows {
        let want = if row["object"] == "all" { 2 } else { 1 };
        assert_eq!(row["trials"], want, "{row}");
        let ended: u64 = row["endings"]
            .as_object()
            .unwrap()
            .values()
            .map(|e| e["trials"].as_u64().unwrap())
            .sum();
        assert_eq!(ended, want, "{row}");
    }
    let md = std::fs::read_to_string(out.join("breakdown.md")).unwrap();
    assert!(md.starts_with("| Object | Adjustment | Trials | Score | judged stable, held |"));
    assert_eq!(md.lines().count(), 2 + 6);
    let table: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("table1.json")).unwrap()).unwrap();
    assert_eq!(table.as_array().unwrap().len(), 2);
    assert_eq!(table[1]["object"], "mug");
    assert_eq!(table[0]["grasps"], 1);
    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    assert!(md.starts_with("| Object | # of grasps | Avg. # adj. | Lift-up | Score |"));
    assert!(std::fs::read_to_string(out.join("fig7.svg"))
        .unwrap()
        .starts_with("<svg"));
    // Again: everything is done already, nothing is re-run.
    let second = run();
    assert_eq!(second.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&second.stderr).contains("resuming: 4 trials done, 0 to go"));
    assert_eq!(
        std::fs::read_to_string(out.join("trials.jsonl"))
            .unwrap()
            .lines()
            .count(),
        4
    );
    assert!(pids_of(&prefix).is_empty());
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
}
