//! `tgrasp experiment`, `record` and `replay` with the real processes: the results files and
//! tables, resuming only the same run, recordings of every message and their replay, a
//! killed recorder's flushed chunks. Needs the services' binaries beside `tgrasp`.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, Sender, TrialReport, TrialStart};
use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use test_support::launcher::{pids_of, setup, Tgrasp};
use test_support::pipeline::SMALL_DB_CONFIG;

const TGRASP: Tgrasp = Tgrasp(env!("CARGO_BIN_EXE_tgrasp"));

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
    // `setup` wrote the db config beside the pipeline; the experiment rebuilds from it.
    let run = || {
        TGRASP
            .experiment(&experiment, &pipeline, &out)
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
    let refused = TGRASP.experiment(&other, &pipeline, &out).output().unwrap();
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
        let r = TGRASP
            .experiment(&experiment, &pipeline, &out)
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
    let run = TGRASP
        .experiment(&experiment, &pipeline, &out)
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
        TGRASP
            .command()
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
    let r = TGRASP
        .command()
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
    let mut child = TGRASP
        .command()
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

/// `setup`'s folder with a one-cylinder, one-error experiment in it: the folder, the pipeline
/// config and the experiment config.
fn one_cylinder(tag: &str) -> (std::path::PathBuf, std::path::PathBuf, std::path::PathBuf) {
    let prefix = ipc::testing::unique_prefix(tag);
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 1\nseed = 3\nmax_adjustments = 1\n[pose_error]\nx_mm = 10.0\ny_mm = 10.0\ntheta_deg = 5.0\n").unwrap();
    (dir, pipeline, experiment)
}

/// Runs the experiment of `one_cylinder`, which must succeed after rebuilding its database
/// because it `was` what the message says; its stderr.
fn run_rebuilding(dir: &Path, pipeline: &Path, experiment: &Path, was: &str) -> String {
    let out = TGRASP
        .experiment(experiment, pipeline, &dir.join("results"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.contains(was) && stderr.contains("rebuilding it"),
        "{stderr}"
    );
    stderr
}

#[test]
fn a_database_built_from_another_db_config_is_rebuilt_before_the_run() {
    let (dir, pipeline, experiment) = one_cylinder("launcher_rebuild");
    // The db config changed since the database was built (here: a comment more).
    let changed = format!("{SMALL_DB_CONFIG}\n# edited after the build\n");
    std::fs::write(dir.join("db.toml"), &changed).unwrap();
    run_rebuilding(&dir, &pipeline, &experiment, "was built from another");
    let db = experience::ExperienceDb::open(&dir.join("db.rkyv")).unwrap();
    assert_eq!(db.data().build_config.as_str(), changed);
    let trials = std::fs::read_to_string(dir.join("results/trials.jsonl")).unwrap();
    assert_eq!(trials.lines().count(), 2, "1 error x with/without");
}

#[test]
fn a_database_an_older_simulator_built_is_rebuilt_before_the_run() {
    let (dir, pipeline, experiment) = one_cylinder("launcher_resim");
    // The same db config, but one sampled entry as a simulator that closed the fingers
    // 0.01 rad further would have stored it: sound structure and checksum, stale content.
    let db_path = dir.join("db.rkyv");
    let entry = {
        let db = experience::ExperienceDb::open(&db_path).unwrap();
        experience_build::sampled_grasps(db.data(), experience_build::RESIMULATED_STABLE_GRASPS)
            .iter()
            .find_map(|s| s.entry)
            .unwrap()
    };
    let config = config::DbConfig::parse(SMALL_DB_CONFIG, Path::new("db.toml")).unwrap();
    let mut data = experience_build::build(
        &config,
        SMALL_DB_CONFIG,
        2,
        &experience_build::Progress::default(),
    )
    .unwrap();
    let joint = entry * experience::schema::JOINTS + 1;
    let built = data.local_joints[joint];
    data.local_joints[joint] += 0.01;
    experience::write_database(&data, &db_path).unwrap();
    run_rebuilding(
        &dir,
        &pipeline,
        &experiment,
        &format!(
            "was built by another version of the simulator (local entry {entry} of stable grasp"
        ),
    );
    let db = experience::ExperienceDb::open(&db_path).unwrap();
    assert_eq!(db.data().entry_joints(entry)[1], built);
    assert_eq!(
        experience_build::resimulate_sample(db.data(), experience_build::RESIMULATED_STABLE_GRASPS),
        Ok(experience_build::sampled_grasps(
            db.data(),
            experience_build::RESIMULATED_STABLE_GRASPS
        )
        .len())
    );
}
