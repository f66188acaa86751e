//! `tgrasp run` with the real processes: trials through the whole pipeline, a killed
//! experience_query restarted, SIGTERM stopping everything cleanly; bad configs start nothing.
//! Needs the services' binaries beside `tgrasp` (`cargo test --workspace` builds them).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

#[path = "../../../tests/support/in_process.rs"]
mod in_process;

use ipc::{Header, Receiver, Sender, TrialReport, TrialSetup, TrialStart};
use std::collections::BTreeMap;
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
    let (db, objects) = (db.display(), objects.display());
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
reads_experiment = true
args = ["--objects-dir", "{objects}"]
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
[processes.hand_executor]
binary = "hand_executor"
reads_experiment = true
args = ["--objects-dir", "{objects}"]
depends_on = ["experience_query", "stability", "perception", "grasp_planner"]
restart = {{ policy = "on-failure", max = 3, backoff_ms = 50 }}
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
        .args(["-f", "--", pattern])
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
    let experiment = dir.join("experiment.toml");
    let mut launcher = tgrasp()
        .args(["run", "--config", config.to_str().unwrap()])
        .args(["--experiment", experiment.to_str().unwrap()])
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

    // `tgrasp status`: the five processes, the restart, the messages of both trials.
    let status = |json: bool| {
        let mut c = tgrasp();
        c.args(["status", "--prefix", &prefix]);
        if json {
            c.arg("--json");
        }
        c.output().unwrap()
    };
    let deadline = Instant::now() + Duration::from_secs(20);
    let seen = loop {
        let out = status(true);
        assert_eq!(out.status.code(), Some(0));
        let s: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        if s["messages"]["trial_report"] == 2 {
            break s;
        }
        assert!(
            Instant::now() < deadline,
            "status never counted 2 reports: {s}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert_eq!(seen["state"], "running");
    assert_eq!(seen["launcher_pid"], launcher.id());
    assert_eq!(seen["messages"]["trial_start"], 2);
    assert_eq!(seen["messages"]["trial_setup"], 2);
    let processes = seen["processes"].as_array().unwrap();
    assert_eq!(processes.len(), 5);
    for p in processes {
        let want = if p["name"] == "experience_query" {
            1
        } else {
            0
        };
        assert_eq!(p["restarts"], want, "{p}");
    }
    let eq = processes
        .iter()
        .find(|p| p["name"] == "experience_query")
        .unwrap();
    assert_eq!(
        pids_of(&format!("experience_query --db {db_arg}")),
        [eq["pid"].as_u64().unwrap() as u32]
    );
    let table = String::from_utf8_lossy(&status(false).stdout).into_owned();
    assert!(
        table.contains(&format!("pipeline {prefix}: running")),
        "{table}"
    );
    assert!(table.contains(&format!("{prefix}/trial_report")), "{table}");

    drop(runner);
    Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(launcher.wait().unwrap().code(), Some(0));
    let after = status(false);
    assert_eq!(after.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&after.stdout).contains(": stopped"));
    assert!(
        pids_of(&prefix).is_empty(),
        "processes left: {:?}",
        pids_of(&prefix)
    );
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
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
        // A process that exits at once: its exit status and its last words, not "did not
        // get ready within 20s (Ok(None))".
        (
            text.replace("\"--db\", \"", "\"--db\", \"/nonexistent"),
            "experience_query exited (exit status: 1) before it was ready; its last words: experience_query: error: /nonexistent",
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
    // A missing file: said once (it was "...: No such file or directory (os error 2): No
    // such file or directory (os error 2)", the cause in the message and again as its source).
    let out = tgrasp()
        .args(["run", "--config", "/nonexistent/pipeline.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

#[test]
fn the_experiment_writes_table_and_figure_and_resumes() {
    let prefix = ipc::testing::unique_prefix("launcher_exp");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\", \"novel:mug\"]\ntrials_per_object = 1\nseed = 3\nmax_adjustments = 2\n[pose_error]\nx_mm = 20.0\ny_mm = 20.0\ntheta_deg = 10.0\n").unwrap();
    let out = dir.join("results");
    // The database as an older build wrote it (format version 1, no header CRC: bytes
    // 60-63 zero): rebuilt from --db-config.
    let db = dir.join("db.rkyv");
    let mut bytes = std::fs::read(&db).unwrap();
    bytes[8..12].copy_from_slice(&1u32.to_le_bytes());
    bytes[60..64].fill(0);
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
    assert!(md.starts_with(
        "| Object | # of grasps | Avg. # adj. | Lift-up | Score (95% CI) | Score without adjustment (95% CI) |"
    ));
    // Each score with its interval, which holds it.
    let ci = table[0]["score_ci95"].as_array().unwrap();
    let score = table[0]["score"].as_f64().unwrap();
    assert!(ci[0].as_f64().unwrap() <= score && score <= ci[1].as_f64().unwrap());
    assert!(std::fs::read_to_string(out.join("fig7.svg"))
        .unwrap()
        .starts_with("<svg"));
    // Again: everything is done already, nothing is re-run.
    let second = run();
    assert_eq!(second.status.code(), Some(0));
    assert!(String::from_utf8_lossy(&second.stderr).contains("resuming: 4 trials done, 0 to go"));
    let log = out.join("trials.jsonl");
    let finished = std::fs::read_to_string(&log).unwrap();
    assert_eq!(finished.lines().count(), 4);
    // Another experiment into the same folder: refused, naming what differs, the earlier
    // trials untouched. Before, it "resumed" and tabled the cylinder's trials as the box's.
    let other = dir.join("other.toml");
    std::fs::write(&other, "objects = [\"box:width=60,depth=60,height=150\", \"novel:mug\"]\ntrials_per_object = 1\nseed = 3\nmax_adjustments = 0\n[pose_error]\nx_mm = 20.0\ny_mm = 20.0\ntheta_deg = 10.0\n").unwrap();
    let refused = experiment_command(&other, &pipeline, &out)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert_eq!(refused.status.code(), Some(1), "{err}");
    assert!(
        err.contains("holds the trials of another run")
            && err.contains("experiment.max_adjustments: 2 then, 0 now")
            && err.contains("experiment.objects"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&log).unwrap(), finished);
    // A last line cut short (the launcher killed mid-write): dropped with a warning, the
    // rest resumed; recorded twice, the first recording is kept and the second beside it.
    std::fs::write(&log, finished.clone() + "{\"plan\":{\"trial\":4,\"obj").unwrap();
    let mcap = dir.join("rec.mcap");
    for _ in 0..2 {
        let r = experiment_command(&experiment, &pipeline, &out)
            .args(["--record", mcap.to_str().unwrap()])
            .output()
            .unwrap();
        assert_eq!(
            r.status.code(),
            Some(0),
            "{}",
            String::from_utf8_lossy(&r.stderr)
        );
    }
    assert_eq!(std::fs::read_to_string(&log).unwrap(), finished);
    assert!(mcap.is_file() && dir.join("rec-2.mcap").is_file());
    assert!(pids_of(&prefix).is_empty());
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

/// `tgrasp experiment` with these experiment and pipeline configs, into `out`.
fn experiment_command(experiment: &Path, pipeline: &Path, out: &Path) -> Command {
    let mut c = tgrasp();
    c.args(["experiment", "--config", experiment.to_str().unwrap()])
        .args(["--pipeline", pipeline.to_str().unwrap()])
        .args(["--out", out.to_str().unwrap()]);
    c
}

/// Messages per topic in a recording read back with the `mcap` crate.
fn recorded_counts(path: &Path) -> (recording::Recording, BTreeMap<String, u64>) {
    let rec = recording::read_recording(path).unwrap();
    let counts = rec
        .channels
        .values()
        .map(|c| (c.topic.clone(), c.messages))
        .collect();
    (rec, counts)
}

#[test]
fn the_experiment_records_every_message_and_replay_checks_it() {
    let prefix = ipc::testing::unique_prefix("launcher_rec");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    // Quasi-static: the pose errors leave grasps unstable, and the query answers them.
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\", \"box:width=60,depth=60,height=150\"]\ntrials_per_object = 2\nseed = 2\nmax_adjustments = 2\nphysics = \"quasi_static\"\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n").unwrap();
    let out = dir.join("results");
    let mcap = out.join("run.mcap");
    let run = experiment_command(&experiment, &pipeline, &out)
        .args(["--record", mcap.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(0), "{stderr}");
    // Not a terminal: no escape codes in the log.
    assert!(!stderr.contains('\u{1b}'), "{stderr}");

    // What was published, from the trials' traces: a start, a set-up, a pose, a command and
    // a report per trial; a frame and a verdict per attempt; an answer per unstable verdict.
    let trials: Vec<serde_json::Value> = std::fs::read_to_string(out.join("trials.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(trials.len(), 8);
    let attempts: Vec<&serde_json::Value> = trials
        .iter()
        .flat_map(|t| t["attempts"].as_array().unwrap())
        .collect();
    let unstable = attempts.iter().filter(|a| a["stable"] == false).count() as u64;
    // The small database is far from these grasps: "no similar experience" (beyond t2).
    let beyond_t2 = attempts
        .iter()
        .filter(|a| {
            ["no_similar_experience", "local_geometry", "no_local_plan"]
                .contains(&a["decision"].as_str().unwrap())
        })
        .count();
    assert!(
        beyond_t2 >= 1,
        "the recording should hold an answer beyond t2"
    );
    let n = attempts.len() as u64;
    // An attempt that explored had two answers: "explore", then the one planned on what
    // was felt.
    let explored = attempts
        .iter()
        .filter(|a| !a["local_geometry"].is_null())
        .count() as u64;
    let (rec, mut counts) = recorded_counts(&mcap);
    assert!(rec.finished);
    // The explorations of the local-geometry path (work in progress) are not in the trace:
    // compared with the summary only.
    let explorations = counts.remove("/exploration").unwrap();
    let want: BTreeMap<String, u64> = [
        ("/adjustment", unstable + explored),
        ("/grasp_command", 8),
        ("/object_pose", 8),
        ("/scene", n),
        ("/stability_verdict", n),
        ("/tactile_frame", n),
        ("/trial_report", 8),
        ("/trial_setup", 8),
        ("/trial_start", 8),
    ]
    .into_iter()
    .map(|(t, n)| (t.to_string(), n))
    .collect();
    assert_eq!(counts, want);
    let mut summary = rec.summary_counts.clone().unwrap();
    assert_eq!(summary.remove("/exploration"), Some(explorations));
    assert_eq!(summary, want);
    assert_eq!(rec.channels["/scene"].schema_name, "foxglove.SceneUpdate");
    assert_eq!(
        rec.channels["/tactile_frame"].schema_name,
        "tgrasp.TactileFrame"
    );
    // The recorded reports are the ones the results file has.
    let scores: Vec<f64> = rec
        .messages
        .iter()
        .filter(|m| m.topic == "/trial_report")
        .map(|m| m.json["score"].as_f64().unwrap())
        .collect();
    let want_scores: Vec<f64> = trials
        .iter()
        .map(|t| t["score"].as_f64().unwrap())
        .collect();
    assert_eq!(scores, want_scores);

    // Replayed on the same build: every verdict and adjustment as recorded.
    let replay = |recording: &Path, pipeline: &Path| {
        tgrasp()
            .args(["replay", recording.to_str().unwrap(), "--check"])
            .args(["--pipeline", pipeline.to_str().unwrap()])
            .output()
            .unwrap()
    };
    let same = replay(&mcap, &pipeline);
    let text = String::from_utf8_lossy(&same.stdout);
    assert_eq!(
        same.status.code(),
        Some(0),
        "{text}{}",
        String::from_utf8_lossy(&same.stderr)
    );
    assert_eq!(
        text.trim(),
        format!("replay matches the recording: {n} verdicts, {unstable} adjustments")
    );
    // Cut after the last frame, before its verdict (a recorder killed there): the replies
    // never recorded are not differences. Before, each counted as one.
    let cut = dir.join("cut.mcap");
    let messages: Vec<recording::Message> =
        rec.pipeline_messages().collect::<Result<_, _>>().unwrap();
    let last_frame = messages
        .iter()
        .rposition(|m| matches!(m, recording::Message::TactileFrame(_)))
        .unwrap();
    let mut w =
        recording::RecordingWriter::create(&cut, &prefix, recording::SceneBuilder::new(Vec::new()))
            .unwrap();
    for m in &messages[..=last_frame] {
        w.write(m, 0).unwrap();
    }
    w.finish().unwrap();
    let r = replay(&cut, &pipeline);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(0), "{err}");
    assert!(err.contains("have no recorded counterpart"), "{err}");
    // A changed byte in a recorded message: refused by its chunk's CRC, before any replay.
    let mut bytes = std::fs::read(&mcap).unwrap();
    let at = bytes
        .windows(b"\"readings\":[".len())
        .position(|w| w == b"\"readings\":[")
        .unwrap()
        + b"\"readings\":[".len();
    bytes[at] = if bytes[at] == b'0' { b'1' } else { b'0' };
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let r = replay(&damaged, &pipeline);
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(
        err.contains("fails its CRC") && err.contains("/tactile_frame"),
        "{err}"
    );
    // No pipeline on the prefix named: an error at once, not a difference per frame.
    let r = tgrasp()
        .args(["replay", mcap.to_str().unwrap(), "--check"])
        .args([
            "--prefix",
            &format!("{prefix}_nothing"),
            "--timeout-s",
            "600",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&r.stderr);
    assert_eq!(r.status.code(), Some(1), "{err}");
    assert!(err.contains("no pipeline runs on prefix"), "{err}");
    // A query threshold changed: the first adjustment that depended on it differs.
    let changed = dir.join("pipeline-t2.toml");
    let text = std::fs::read_to_string(&pipeline).unwrap();
    let db = dir.join("db.rkyv").display().to_string();
    std::fs::write(
        &changed,
        text.replace(
            &format!("args = [\"--db\", \"{db}\"]"),
            &format!("args = [\"--db\", \"{db}\", \"--t2\", \"100000\"]"),
        ),
    )
    .unwrap();
    assert_ne!(std::fs::read_to_string(&changed).unwrap(), text);
    let other = replay(&mcap, &changed);
    let err = String::from_utf8_lossy(&other.stderr);
    assert_eq!(other.status.code(), Some(1), "{err}");
    assert!(
        err.contains("first: /adjustment message 0") && err.contains(", replayed 1"),
        "{err}"
    );
    assert!(pids_of(&prefix).is_empty());
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

/// A recorder process and its stdout lines.
fn start_recorder(prefix: &str, out: &Path) -> (std::process::Child, impl Iterator<Item = String>) {
    let mut child = tgrasp()
        .args(["record", "--prefix", prefix, "--out", out.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(child.stdout.take().unwrap())
        .lines()
        .map_while(Result::ok);
    assert_eq!(lines.next().as_deref(), Some("ready"));
    (child, lines)
}

fn frame(trial: u32) -> ipc::TactileFrame {
    let mut f = ipc::TactileFrame::empty(Header {
        trial,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: ipc::now_ns(),
    });
    f.readings[7] = 0.5;
    f
}

#[test]
fn record_writes_what_was_published_and_a_killed_recorder_leaves_its_flushed_chunks() {
    let prefix = ipc::testing::unique_prefix("launcher_record");
    let dir = std::env::temp_dir().join(&prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let frames: Sender<ipc::TactileFrame> = Sender::open(&node, &names.tactile_frame()).unwrap();
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    let reports: Sender<TrialReport> = Sender::open(&node, &names.trial_report()).unwrap();
    let start = |trial| TrialStart {
        header: Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        },
        object: 0,
        adjust: 1,
    };

    // Stopped by SIGTERM: a finished file with everything published meanwhile.
    let finished = dir.join("finished.mcap");
    let (mut recorder, _) = start_recorder(&prefix, &finished);
    for t in 1..=3 {
        starts.send(start(t)).unwrap();
        frames.send(frame(t)).unwrap();
    }
    frames.send(frame(4)).unwrap();
    Command::new("kill")
        .args(["-TERM", &recorder.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(recorder.wait().unwrap().code(), Some(0));
    let (rec, counts) = recorded_counts(&finished);
    assert!(rec.finished);
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&finished).unwrap().permissions().mode();
        assert_eq!(
            mode & 0o077,
            0,
            "the recording is the user's alone: {mode:o}"
        );
    }
    assert_eq!(counts["/trial_start"], 3);
    assert_eq!(counts["/tactile_frame"], 4);
    assert_eq!(counts["/scene"], 4);
    assert_eq!(counts["/trial_report"], 0);

    // Killed: what was flushed (at the end of a trial) survives.
    let killed = dir.join("killed.mcap");
    let (mut recorder, mut lines) = start_recorder(&prefix, &killed);
    starts.send(start(5)).unwrap();
    frames.send(frame(5)).unwrap();
    let mut report: TrialReport = empty_report();
    report.header.trial = 5;
    reports.send(report).unwrap();
    // Three messages, flushed by the report at the latest (earlier too on a slow machine,
    // when a second passes between two of them).
    assert!(lines.any(|l| l == "flushed 3"));
    recorder.kill().unwrap();
    recorder.wait().unwrap();
    let (rec, counts) = recorded_counts(&killed);
    assert!(!rec.finished);
    assert_eq!(counts["/trial_start"], 1);
    assert_eq!(counts["/tactile_frame"], 1);
    assert_eq!(counts["/trial_report"], 1);
    drop((frames, starts, reports, node));
    let _ = ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix);
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

/// A trial report with nothing in it.
fn empty_report() -> TrialReport {
    TrialReport {
        header: Header::default(),
        object: 0,
        adjust: 1,
        score: 1.0,
        adjustments: 0,
        lifted: 1,
        held_through_shake: 1,
        force_closure: 1,
        epsilon: 0.1,
        max_displacement_mm: f32::NAN,
        max_rotation_deg: f32::NAN,
        fail_reason: 0,
        attempt_count: 0,
        moved_during: 0,
        dropped_at: 0,
        attempts: [ipc::AttemptTrace::EMPTY; ipc::MAX_ATTEMPTS],
    }
}

/// Files of the pipeline left anywhere iceoryx2 keeps them: shared memory and its folder.
fn files_left(prefix: &str) -> Vec<String> {
    let mut left = ipc::leftover_files(Path::new("/dev/shm"), prefix);
    let start = ipc::file_prefix(prefix);
    for dir in [
        "/tmp/iceoryx2",
        "/tmp/iceoryx2/nodes",
        "/tmp/iceoryx2/services",
    ] {
        left.extend(
            std::fs::read_dir(dir)
                .into_iter()
                .flatten()
                .flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&start)),
        );
    }
    left
}

/// Starts `tgrasp run` in a process group of its own (as a shell starts a job), waits for
/// `pipeline ready`; stderr goes to `log`.
fn launch(config: &Path, log: &Path) -> std::process::Child {
    use std::os::unix::process::CommandExt;
    // The experiment the processes read lies beside the pipeline config (`setup`).
    let experiment = config.with_file_name("experiment.toml");
    let mut launcher = tgrasp()
        .args(["run", "--config", config.to_str().unwrap()])
        .args(["--experiment", experiment.to_str().unwrap()])
        .stdout(Stdio::piped())
        .stderr(std::fs::File::create(log).unwrap())
        .process_group(0)
        .spawn()
        .unwrap();
    let mut lines = BufReader::new(launcher.stdout.take().unwrap()).lines();
    assert_eq!(lines.next().unwrap().unwrap(), "pipeline ready");
    launcher
}

/// Waits until no process of the pipeline runs (they end on their own: the kernel's
/// parent-death signal), at most 10 s.
fn wait_all_gone(prefix: &str) {
    let deadline = Instant::now() + Duration::from_secs(10);
    while !pids_of(prefix).is_empty() {
        assert!(Instant::now() < deadline, "left: {:?}", pids_of(prefix));
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn sigterm_ctrl_c_and_sigkill_of_the_launcher_leave_no_process_and_no_file() {
    let prefix = ipc::testing::unique_prefix("launcher_sig");
    let (dir, config) = setup(&prefix);
    let log = dir.join("launcher.log");
    // SIGTERM to the launcher, then Ctrl-C as a terminal sends it (SIGINT to the whole
    // foreground group): exit 0, every child stopped, not restarted, nothing left.
    for signal in ["-TERM", "-INT"] {
        let mut launcher = launch(&config, &log);
        // The five children (the launcher's own command line names the prefix's folder).
        assert_eq!(pids_of(&format!("--prefix {prefix}")).len(), 5);
        let target = if signal == "-INT" {
            format!("-{}", launcher.id())
        } else {
            launcher.id().to_string()
        };
        Command::new("kill")
            .args([signal, "--", &target])
            .status()
            .unwrap();
        let code = launcher.wait().unwrap().code();
        let err = std::fs::read_to_string(&log).unwrap();
        assert_eq!(code, Some(0), "{signal}: {err}");
        assert!(!err.contains("restart"), "{signal}: {err}");
        assert!(
            pids_of(&prefix).is_empty(),
            "{signal}: {:?}",
            pids_of(&prefix)
        );
        assert_eq!(files_left(&prefix), Vec::<String>::new(), "{signal}");
    }
    // SIGKILL of the launcher alone: the children end with it; the launcher's own node
    // is left behind as dead, and the next start removes it.
    let mut launcher = launch(&config, &log);
    let children = pids_of(&format!("--prefix {prefix}"));
    assert_eq!(children.len(), 5);
    launcher.kill().unwrap();
    launcher.wait().unwrap();
    wait_all_gone(&prefix);
    let mut again = launch(&config, &log);
    assert!(std::fs::read_to_string(&log)
        .unwrap()
        .contains("cleaned up after a pipeline"));
    Command::new("kill")
        .args(["-TERM", &again.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(again.wait().unwrap().code(), Some(0));
    assert!(pids_of(&prefix).is_empty());
    assert_eq!(files_left(&prefix), Vec::<String>::new());
    // Shared memory is private to the user while the pipeline runs, the management
    // segment included.
    let launcher = launch(&config, &log);
    use std::os::unix::fs::PermissionsExt;
    let files = ipc::leftover_files(Path::new("/dev/shm"), &prefix);
    assert!(
        files.iter().any(|f| f.ends_with("global_mgmt")),
        "{files:?}"
    );
    for f in &files {
        let mode = std::fs::metadata(Path::new("/dev/shm").join(f))
            .unwrap()
            .permissions()
            .mode();
        assert_eq!(mode & 0o077, 0, "{f}: {mode:o}");
    }
    // A second launcher of the same prefix refuses, and removes nothing of the first.
    let out = tgrasp()
        .args(["run", "--config", config.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("already claimed by another launcher"));
    assert_eq!(ipc::leftover_files(Path::new("/dev/shm"), &prefix), files);
    Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .unwrap();
    let mut launcher = launcher;
    assert_eq!(launcher.wait().unwrap().code(), Some(0));
    assert_eq!(files_left(&prefix), Vec::<String>::new());
    assert!(!ipc::lock_path(Path::new("/dev/shm"), &prefix).exists());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A log without its colour codes.
fn plain(text: &str) -> String {
    let mut out = String::new();
    let mut chars = text.chars();
    while let Some(c) = chars.next() {
        if c == '\u{1b}' {
            for c in chars.by_ref() {
                if c == 'm' {
                    break;
                }
            }
        } else {
            out.push(c);
        }
    }
    out
}

#[test]
fn a_rogue_publisher_is_refused_and_counted_and_the_real_trials_are_unaffected() {
    use ipc::{Adjustment, GraspCommand, ObjectPoseEstimate, StabilityVerdict, TactileFrame};
    let prefix = ipc::testing::unique_prefix("launcher_rogue");
    let (dir, config) = setup(&prefix);
    let log = dir.join("launcher.log");
    let mut launcher = launch(&config, &log);
    let runner = Runner::new(&prefix);
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let h = |trial| Header {
        trial,
        attempt: 0,
        seq: 0,
        _reserved: 0,
        sent_ns: ipc::now_ns(),
    };
    // Every message type, malformed: out-of-range ids and flags, NaN, absurd magnitudes.
    let starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
    starts
        .send(TrialStart {
            header: h(900),
            object: 5000,
            adjust: 7,
        })
        .unwrap();
    runner
        .setups
        .send(TrialSetup {
            header: h(901),
            object: 0,
            adjust: 1,
            pose_error: [f32::NAN, 0.0, 0.0],
            _reserved: 0,
        })
        .unwrap();
    let poses: Sender<ObjectPoseEstimate> = Sender::open(&node, &names.object_pose()).unwrap();
    for pose in [
        [f32::NAN, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 3.0, 0.0, 0.0, 0.0],
    ] {
        poses
            .send(ObjectPoseEstimate {
                header: h(902),
                object: 0,
                _reserved: 0,
                pose,
                _pad: 0,
            })
            .unwrap();
    }
    let commands: Sender<GraspCommand> = Sender::open(&node, &names.grasp_command()).unwrap();
    commands
        .send(GraspCommand::planned(
            h(903),
            [1e30, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            0.0,
        ))
        .unwrap();
    let frames: Sender<TactileFrame> = Sender::open(&node, &names.tactile_frame()).unwrap();
    let mut too_many = TactileFrame::empty(h(904));
    too_many.contact_count = 200;
    let mut nan = TactileFrame::empty(h(905));
    nan.readings[7] = f32::NAN;
    frames.send(too_many).unwrap();
    frames.send(nan).unwrap();
    let verdicts: Sender<StabilityVerdict> =
        Sender::open(&node, &names.stability_verdict()).unwrap();
    verdicts
        .send(StabilityVerdict {
            header: h(906),
            stable: 9,
            confidently_unstable: 0,
            _pad: 0,
            score: f32::NAN,
            frame_sent_ns: 0,
            frame_received_ns: 0,
        })
        .unwrap();
    let answers: Sender<Adjustment> = Sender::open(&node, &names.adjustment()).unwrap();
    let adjustment = Adjustment {
        header: h(907),
        decision: ipc::Decision::Adjust as u32,
        nearest_stable_distance: 1.0,
        nearest_experience_distance: 1.0,
        _pad: 0,
        position: [0.0, 5.6e19, 0.0],
        orientation: [1.0, 0.0, 0.0, 0.0],
        spread: 0.0,
        frame_sent_ns: 0,
        verdict_received_ns: 0,
        patch_count: 0,
        patch_residual_mm: [0.0; ipc::MAX_PATCHES],
        _pad2: 0,
        local_geometry_ns: 0,
    };
    answers.send(adjustment).unwrap();
    answers
        .send(Adjustment {
            decision: 9,
            position: [0.0; 3],
            ..adjustment
        })
        .unwrap();
    // A valid frame from the future: it must not make the real trials' frames "stale".
    let mut future = TactileFrame::empty(h(u32::MAX));
    future.contact_count = 0;
    frames.send(future).unwrap();
    // The real trials after all that: the same reports as in-process.
    trial(&runner, &dir, 1);
    trial(&runner, &dir, 2);
    drop((
        runner, starts, poses, commands, frames, verdicts, answers, node,
    ));
    Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(launcher.wait().unwrap().code(), Some(0));
    let err = plain(&std::fs::read_to_string(&log).unwrap());
    let stopping = |who: &str| -> String {
        err.lines()
            .find(|l| l.starts_with(&format!("[{who}]")) && l.contains("stopping"))
            .unwrap_or_else(|| panic!("no stopping line of {who}: {err}"))
            .to_string()
    };
    assert!(stopping("perception").contains("rejected=1"), "{err}");
    assert!(stopping("grasp_planner").contains("rejected=2"), "{err}");
    assert!(stopping("stability").contains("rejected=2"), "{err}");
    let eq = stopping("experience_query");
    assert!(
        eq.contains("rejected: 3") && eq.contains("withheld: 0"),
        "{eq}"
    );
    let ex = stopping("hand_executor");
    assert!(
        ex.contains("setups: 1, commands: 1, verdicts: 1, adjustments: 2"),
        "{ex}"
    );
    assert!(!err.contains("panicked"), "{err}");
    assert!(pids_of(&prefix).is_empty());
    assert_eq!(files_left(&prefix), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// The last line of each trial in a results file, by trial.
/// Each trial's result, its measured times (the local-geometry path's) left out: what two
/// runs of the same trials must agree on.
fn results_by_trial(path: &Path) -> std::collections::BTreeMap<u64, serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .map(|mut v| {
            for a in v["attempts"].as_array_mut().into_iter().flatten() {
                if let Some(local) = a.get_mut("local_geometry").and_then(|l| l.as_object_mut()) {
                    local.remove("time_ms");
                }
            }
            (v["plan"]["trial"].as_u64().unwrap(), v)
        })
        .collect()
}

#[test]
fn every_process_killed_once_mid_run_gives_the_same_results() {
    let prefix = ipc::testing::unique_prefix("launcher_kill");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\", \"box:width=60,depth=50,height=150\"]\ntrials_per_object = 2\nseed = 5\nmax_adjustments = 2\n[pose_error]\nx_mm = 10.0\ny_mm = 10.0\ntheta_deg = 10.0\n").unwrap();
    let run = |out: &Path, log: &Path| {
        tgrasp()
            .args([
                "experiment",
                "--config",
                experiment.to_str().unwrap(),
                "--pipeline",
                pipeline.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ])
            .stdout(Stdio::piped())
            .stderr(std::fs::File::create(log).unwrap())
            .spawn()
            .unwrap()
    };
    let calm = dir.join("calm");
    let log = dir.join("calm.log");
    let status = run(&calm, &log).wait().unwrap();
    assert!(
        status.success(),
        "{}",
        std::fs::read_to_string(&log).unwrap()
    );
    let want = results_by_trial(&calm.join("trials.jsonl"));
    assert_eq!(want.len(), 8);

    // The same experiment, each process SIGKILLed once while it runs, the executor too.
    let hurt = dir.join("hurt");
    let log = dir.join("hurt.log");
    let mut launcher = run(&hurt, &log);
    let victims = [
        "experience_query",
        "stability",
        "perception",
        "grasp_planner",
        "hand_executor",
    ];
    // The kills follow the trials' own events: victim k dies the moment the k-th trial's
    // report is published (seen on a tap of the report service), so the kills never race
    // the experiment's end however loaded the machine (8 trials, 5 victims).
    let mut stdout = BufReader::new(launcher.stdout.take().unwrap());
    let mut first = String::new();
    stdout.read_line(&mut first).unwrap();
    assert_eq!(first.trim(), "pipeline ready");
    std::thread::spawn(move || std::io::copy(&mut stdout, &mut std::io::sink()));
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let reports: ipc::Tap<TrialReport> = ipc::Tap::open(&node, &names.trial_report()).unwrap();
    let mut reported = std::collections::BTreeSet::new();
    let mut killed = 0;
    let deadline = Instant::now() + Duration::from_secs(240);
    let status = loop {
        if let Some(status) = launcher.try_wait().unwrap() {
            break status;
        }
        assert!(Instant::now() < deadline, "the experiment did not end");
        for r in reports.drain().unwrap() {
            reported.insert(r.header.trial);
        }
        if killed < victims.len() && reported.len() > killed {
            // Exactly one such process (not one restarting).
            let pids = pids_of(&format!("{} .*--prefix {prefix} --idle", victims[killed]));
            if let [pid] = pids[..] {
                Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status()
                    .unwrap();
                killed += 1;
            }
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    drop((reports, node));
    let err = std::fs::read_to_string(&log).unwrap();
    assert!(status.success(), "{err}");
    assert_eq!(killed, 5, "{err}");
    for v in victims {
        assert!(
            err.contains(&format!("tgrasp: {v} exited")),
            "{v} not restarted: {err}"
        );
    }
    let got = results_by_trial(&hurt.join("trials.jsonl"));
    assert_eq!(got.len(), want.len(), "{err}");
    for (trial, w) in &want {
        assert_eq!(&got[trial], w, "trial {trial}: {err}");
    }
    assert_eq!(
        std::fs::read_to_string(calm.join("table1.md")).unwrap(),
        std::fs::read_to_string(hurt.join("table1.md")).unwrap()
    );
    assert!(pids_of(&prefix).is_empty());
    assert_eq!(files_left(&prefix), Vec::<String>::new());
    std::fs::remove_dir_all(&dir).unwrap();
}
