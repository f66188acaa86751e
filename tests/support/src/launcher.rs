//! What the launcher's test files (`services/launcher/tests/`) share: the `tgrasp` command,
//! the five-process pipeline config they start, and how they look for its processes.

use crate::pipeline::{Runner, ScratchFiles};
use ipc::TrialReport;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

/// The launcher's binary: `Tgrasp(env!("CARGO_BIN_EXE_tgrasp"))` in a test of the launcher
/// package (only there does cargo name it).
#[derive(Debug, Clone, Copy)]
pub struct Tgrasp(pub &'static str);

impl Tgrasp {
    /// The launcher, without `CARGO` in its environment: under `cargo test` it would
    /// otherwise try to build a missing binary (the bad-config case) while cargo holds the
    /// build lock.
    pub fn command(self) -> Command {
        let mut c = Command::new(self.0);
        c.env_remove("CARGO");
        c
    }

    /// `tgrasp experiment` with these experiment and pipeline configs, into `out`.
    /// `tgrasp experiment` on `setup`'s pipeline, with the db config its database was built
    /// from (`db.toml` beside the pipeline): a database from another config is rebuilt.
    pub fn experiment(self, experiment: &Path, pipeline: &Path, out: &Path) -> Command {
        let db_config = pipeline.with_file_name("db.toml");
        let mut c = self.command();
        c.args(["experiment", "--config", path_arg(experiment)])
            .args(["--pipeline", path_arg(pipeline)])
            .args(["--db-config", path_arg(&db_config)])
            .args(["--out", path_arg(out)]);
        c
    }
}

fn path_arg(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 path")
}

/// The scratch files of `prefix` (`ScratchFiles`) and `pipeline.toml` beside them: the five
/// processes, each restarted on failure; the folder and the config's path.
pub fn setup(prefix: &str) -> (PathBuf, PathBuf) {
    let ScratchFiles { dir, db, .. } = ScratchFiles::new(prefix);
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
    std::fs::write(&path, pipeline).expect("writing the pipeline config");
    std::fs::write(dir.join("db.toml"), crate::pipeline::SMALL_DB_CONFIG)
        .expect("writing the db config");
    (dir, path)
}

/// Runs trial `trial` (the cylinder, 10 mm off, with adjustment) through the launched
/// pipeline of `setup`'s folder `dir` and checks its report against the same trial run
/// in-process.
pub fn trial(runner: &Runner, dir: &Path, trial: u32) -> TrialReport {
    let pose_error = [10.0, 0.0, 0.0];
    runner.start(trial, pose_error);
    let report = runner.report(trial, Duration::from_secs(30));
    crate::pipeline::assert_matches_in_process(&report, &dir.join("db.rkyv"), pose_error, trial);
    report
}

/// Per trial of a results folder's trials.jsonl: its score, its adjustments and every
/// attempt's decision (what two runs of one experiment must agree on).
pub fn trial_outcomes(dir: &Path) -> BTreeMap<u64, (f64, u64, Vec<String>)> {
    let path = dir.join("trials.jsonl");
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).expect("a trial's JSON line");
            let decisions = v["attempts"]
                .as_array()
                .expect("attempts")
                .iter()
                .map(|a| a["decision"].to_string())
                .collect();
            (
                v["plan"]["trial"].as_u64().expect("plan.trial"),
                (
                    v["score"].as_f64().expect("score"),
                    v["adjustments"].as_u64().expect("adjustments"),
                    decisions,
                ),
            )
        })
        .collect()
}

/// The processes whose command line matches `pattern` (`pgrep -f`).
pub fn pids_of(pattern: &str) -> Vec<u32> {
    let out = Command::new("pgrep")
        .args(["-f", "--", pattern])
        .output()
        .expect("pgrep");
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .filter_map(|l| l.trim().parse().ok())
        .collect()
}
