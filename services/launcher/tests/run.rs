//! `tgrasp run` and `tgrasp status` with the real processes: trials through the whole
//! pipeline, a killed experience_query restarted, bad configs starting nothing, one launcher
//! per prefix however many start at once, a closed stdout. Needs the services' binaries
//! beside `tgrasp` (`cargo test --workspace` builds them).

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use test_support::launcher::{pids_of, setup, trial, Tgrasp};
use test_support::pipeline::Runner;

const TGRASP: Tgrasp = Tgrasp(env!("CARGO_BIN_EXE_tgrasp"));

#[test]
fn runs_trials_restarts_a_killed_process_and_stops_cleanly() {
    let prefix = ipc::testing::unique_prefix("launcher");
    let (dir, config) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    let mut launcher = TGRASP
        .command()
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
        let mut c = TGRASP.command();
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
    // Of the pipeline's processes, only the hand executor reads the trial setup (the pose
    // error, the simulated world's truth); the launcher's own watcher counts it.
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let readers =
        ipc::testing::subscriber_pids::<ipc::TrialSetup>(&node, &names.trial_setup()).unwrap();
    let pid_of = |p: &serde_json::Value| p["pid"].as_u64().unwrap() as u32;
    let setup_readers: Vec<&str> = processes
        .iter()
        .filter(|p| readers.contains(&pid_of(p)))
        .map(|p| p["name"].as_str().unwrap())
        .collect();
    assert_eq!(
        setup_readers,
        ["hand_executor"],
        "readers {readers:?} of {processes:?}"
    );
    // The same count sees the frame's two judges, so it does see subscribers.
    let frames =
        ipc::testing::subscriber_pids::<ipc::TactileFrame>(&node, &names.tactile_frame()).unwrap();
    let frame_readers = processes
        .iter()
        .filter(|p| frames.contains(&pid_of(p)))
        .count();
    assert!(frame_readers >= 2, "readers {frames:?} of {processes:?}");
    drop(node);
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
        let out = TGRASP.command()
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
    let out = TGRASP
        .command()
        .args(["run", "--config", "/nonexistent/pipeline.toml"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

const LAUNCHERS: usize = 50;

/// A pipeline of one cheap process on `prefix`: its folder and config file.
fn perception_only(prefix: &str) -> (std::path::PathBuf, std::path::PathBuf) {
    let dir = std::env::temp_dir().join(prefix);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("pipeline.toml");
    std::fs::write(
        &config,
        format!(
            "prefix = \"{prefix}\"\nstability = \"analytic\"\nready_timeout_s = 60.0\nstop_grace_s = 3.0\n\
             [processes.perception]\nbinary = \"perception\"\nrestart = {{ policy = \"never\" }}\n"
        ),
    )
    .unwrap();
    (dir, config)
}

#[test]
fn of_fifty_launchers_started_at_once_on_one_prefix_exactly_one_runs() {
    // Before the lock, two `tgrasp run` started together were both ready in 3 of 3 tries.
    let prefix = ipc::testing::unique_prefix("claim");
    let (dir, config) = perception_only(&prefix);
    let mut launchers: Vec<std::process::Child> = (0..LAUNCHERS)
        .map(|_| {
            TGRASP
                .command()
                .args(["run", "--config", config.to_str().unwrap()])
                .stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    // Each launcher's first line on stdout: "pipeline ready", or nothing (it exited).
    let firsts: Vec<Option<String>> = launchers
        .iter_mut()
        .map(|l| {
            let mut line = String::new();
            let n = BufReader::new(l.stdout.as_mut().unwrap())
                .read_line(&mut line)
                .unwrap();
            (n > 0).then(|| line.trim().to_string())
        })
        .collect();
    let ready: Vec<usize> = (0..LAUNCHERS).filter(|&i| firsts[i].is_some()).collect();
    assert_eq!(ready.len(), 1, "exactly one runs: {firsts:?}");
    let winner = ready[0];
    assert_eq!(firsts[winner].as_deref(), Some("pipeline ready"));
    for (i, l) in launchers.iter_mut().enumerate() {
        if i == winner {
            continue;
        }
        let status = l.wait().unwrap();
        let mut err = String::new();
        std::io::Read::read_to_string(l.stderr.as_mut().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(1), "{err}");
        assert!(err.contains("already claimed by another launcher"), "{err}");
    }
    // The one that runs was disturbed by none of them: its process is there and it stops
    // cleanly, leaving neither files nor its lock.
    Command::new("kill")
        .args(["-TERM", &launchers[winner].id().to_string()])
        .status()
        .unwrap();
    assert_eq!(launchers[winner].wait().unwrap().code(), Some(0));
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    assert!(!ipc::lock_path(Path::new("/dev/shm"), &prefix).exists());
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}

/// A pipe whose reader is gone: every write to it fails with EPIPE.
fn closed_pipe() -> std::io::PipeWriter {
    let (reader, writer) = std::io::pipe().unwrap();
    drop(reader);
    writer
}

#[test]
fn a_closed_stdout_ends_nothing_early_and_panics_nothing() {
    // Before: `tgrasp status | head -3` and `tgrasp experiment | head -c0` exited 101.
    let prefix = ipc::testing::unique_prefix("epipe");
    let (dir, config) = perception_only(&prefix);
    let log = dir.join("launcher.log");
    let mut launcher = TGRASP
        .command()
        .args(["run", "--config", config.to_str().unwrap()])
        .stdout(closed_pipe())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    // Its "pipeline ready" went nowhere; the status file says when it runs.
    let status_file = std::env::temp_dir()
        .join(format!("tgrasp-{prefix}"))
        .join("status.json");
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    loop {
        let state = std::fs::read_to_string(&status_file)
            .ok()
            .and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok())
            .and_then(|v| v["state"].as_str().map(str::to_string));
        if state.as_deref() == Some("running") {
            break;
        }
        assert!(
            launcher.try_wait().unwrap().is_none(),
            "the launcher ended: {}",
            std::fs::read_to_string(&log).unwrap()
        );
        assert!(std::time::Instant::now() < deadline, "never running");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let status = TGRASP
        .command()
        .args(["status", "--prefix", &prefix])
        .stdout(closed_pipe())
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&status.stderr);
    assert_eq!(status.status.code(), Some(0), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    Command::new("kill")
        .args(["-TERM", &launcher.id().to_string()])
        .status()
        .unwrap();
    let code = launcher.wait().unwrap().code();
    let log_text = std::fs::read_to_string(&log).unwrap();
    assert_eq!(code, Some(0), "{log_text}");
    assert!(!log_text.contains("panicked"), "{log_text}");
    assert!(ipc::leftover_files(Path::new("/dev/shm"), &prefix).is_empty());
    std::fs::remove_dir_all(&dir).unwrap();
    let _ = std::fs::remove_dir_all(std::env::temp_dir().join(format!("tgrasp-{prefix}")));
}
