//! A pipeline over two "hosts" on one machine: `tgrasp run --host server` (experience_query,
//! stability and a bridge) and `tgrasp experiment --host robot` (perception, planner,
//! executor and a bridge), bridged over zenoh on loopback with explicit endpoints. The
//! trials come out as the single-host run's, even with the robot's bridge killed mid-run.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};
use test_support::launcher::{pids_of, setup, trial_outcomes, Tgrasp};

const TGRASP: Tgrasp = Tgrasp(env!("CARGO_BIN_EXE_tgrasp"));

/// `setup`'s pipeline with experience_query and stability on "server", the rest on
/// "robot", the server's bridge listening on `port`.
fn two_hosts(pipeline: &Path, port: u16) {
    let mut text = std::fs::read_to_string(pipeline).unwrap();
    for (process, host) in [
        ("experience_query", "server"),
        ("stability", "server"),
        ("perception", "robot"),
        ("grasp_planner", "robot"),
        ("hand_executor", "robot"),
    ] {
        let table = format!("[processes.{process}]\n");
        text = text.replace(&table, &format!("{table}host = \"{host}\"\n"));
    }
    text += &format!(
        "[hosts.server]\nlisten = [\"tcp/127.0.0.1:{port}\"]\n[hosts.robot]\nconnect = [\"tcp/127.0.0.1:{port}\"]\n"
    );
    std::fs::write(pipeline, text).unwrap();
}

/// The child's stderr lines, collected by a thread until it closes.
fn collect_stderr(child: &mut std::process::Child) -> std::thread::JoinHandle<Vec<String>> {
    let err = child.stderr.take().unwrap();
    std::thread::spawn(move || BufReader::new(err).lines().map_while(Result::ok).collect())
}

#[test]
fn two_hosts_bridged_over_zenoh_give_the_single_host_trials_even_when_the_bridge_dies() {
    let prefix = ipc::testing::unique_prefix("launcher_hosts");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 3\nseed = 5\nmax_adjustments = 2\n[pose_error]\nx_mm = 20.0\ny_mm = 20.0\ntheta_deg = 10.0\n").unwrap();
    // One host first (it builds the database both runs use).
    let single = dir.join("single");
    let output = TGRASP
        .experiment(&experiment, &pipeline, &single)
        .output()
        .unwrap();
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );

    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    two_hosts(&pipeline, port);
    let mut server = TGRASP
        .command()
        .args(["run", "--host", "server", "--config"])
        .arg(&pipeline)
        .arg("--experiment")
        .arg(&experiment)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let server_log = collect_stderr(&mut server);
    let mut out = BufReader::new(server.stdout.take().unwrap()).lines();
    assert!(
        out.any(|l| l.is_ok_and(|l| l.contains("pipeline ready"))),
        "the server's share never got ready"
    );

    let two = dir.join("two");
    let mut robot = TGRASP
        .experiment(&experiment, &pipeline, &two)
        .args(["--host", "robot"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let robot_log = collect_stderr(&mut robot);
    // Once the first trial is written, the robot's bridge dies (SIGKILL): the launcher
    // restarts it and the trials in flight are sent again.
    let robot_bridge = format!("tgrasp-bridge.*--prefix {prefix}@robot");
    let deadline = Instant::now() + Duration::from_secs(120);
    let mut killed = false;
    while !killed && Instant::now() < deadline {
        let written = std::fs::read_to_string(two.join("trials.jsonl")).unwrap_or_default();
        if written.lines().count() >= 1 {
            for pid in pids_of(&robot_bridge) {
                std::process::Command::new("kill")
                    .args(["-KILL", &pid.to_string()])
                    .status()
                    .unwrap();
                killed = true;
            }
        }
        std::thread::sleep(Duration::from_millis(20)); // polling a file, not ordering events
    }
    assert!(killed, "no trial within 120 s, or no robot bridge to kill");
    let status = robot.wait().unwrap();
    let robot_said = robot_log.join().unwrap().join("\n");
    assert_eq!(status.code(), Some(0), "{robot_said}");
    assert!(
        robot_said.contains("tgrasp: bridge exited") && robot_said.contains("restart 1 of 5"),
        "{robot_said}"
    );

    std::process::Command::new("kill")
        .args(["-TERM", &server.id().to_string()])
        .status()
        .unwrap();
    assert_eq!(server.wait().unwrap().code(), Some(0));
    let server_said = server_log.join().unwrap().join("\n");
    assert!(server_said.contains("peer joined"), "{server_said}");

    let (one_host, two_hosts) = (trial_outcomes(&single), trial_outcomes(&two));
    assert_eq!(one_host.len(), 6);
    assert_eq!(one_host, two_hosts);
}
