//! The claim on a pipeline prefix is atomic: of many launchers started at the same moment
//! on one prefix, exactly one runs; the others refuse before they start anything.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};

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
            Command::new(env!("CARGO_BIN_EXE_tgrasp"))
                .env_remove("CARGO")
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
    let mut launcher = Command::new(env!("CARGO_BIN_EXE_tgrasp"))
        .env_remove("CARGO")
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
    let status = Command::new(env!("CARGO_BIN_EXE_tgrasp"))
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
