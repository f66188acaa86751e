//! The pipeline under faults: the launcher stopped by SIGTERM, Ctrl-C or SIGKILL, a rogue
//! publisher of malformed messages, every process killed once mid-experiment. Nothing may be
//! left behind, and the trials' results must not change. Needs the services' binaries.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, Sender, TrialReport, TrialSetup, TrialStart};
use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use test_support::launcher::{pids_of, setup, trial, Tgrasp};
use test_support::pipeline::Runner;

const TGRASP: Tgrasp = Tgrasp(env!("CARGO_BIN_EXE_tgrasp"));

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
    let mut launcher = TGRASP
        .command()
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
    let out = TGRASP
        .command()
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
        nearest_stable_distance: 1.0,
        nearest_experience_distance: 1.0,
        ..Adjustment::moving(
            h(907),
            ipc::Decision::Adjust,
            [0.0, 5.6e19, 0.0],
            [1.0, 0.0, 0.0, 0.0],
            0.0,
        )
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
        TGRASP
            .experiment(&experiment, &pipeline, out)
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
