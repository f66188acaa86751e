//! `tgrasp experiment --shard I/N` and `tgrasp merge` with the real processes: three shards
//! merged give the unsharded run's table, and a merge that does not add up is refused.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::path::{Path, PathBuf};
use test_support::launcher::{setup, trial_outcomes, Tgrasp};

const TGRASP: Tgrasp = Tgrasp(env!("CARGO_BIN_EXE_tgrasp"));

fn read_json(path: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    serde_json::from_str(&text).unwrap()
}

fn merge(folders: &[&Path], out: &Path) -> std::process::Output {
    TGRASP
        .command()
        .arg("merge")
        .arg("--out")
        .arg(out)
        .args(folders)
        .output()
        .unwrap()
}

#[test]
fn three_shards_merged_give_the_unsharded_table_and_a_merge_that_does_not_add_up_is_refused() {
    let prefix = ipc::testing::unique_prefix("launcher_shard");
    let (dir, pipeline) = setup(&prefix);
    let experiment = dir.join("experiment.toml");
    std::fs::write(&experiment, "objects = [\"cylinder:diameter=60,height=150\"]\ntrials_per_object = 3\nseed = 5\nmax_adjustments = 2\n[pose_error]\nx_mm = 20.0\ny_mm = 20.0\ntheta_deg = 10.0\n").unwrap();
    let run = |out: &Path, shard: Option<&str>| {
        let mut command = TGRASP.experiment(&experiment, &pipeline, out);
        if let Some(shard) = shard {
            command.args(["--shard", shard]);
        }
        let output = command.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        assert_eq!(output.status.code(), Some(0), "{stderr}");
        stderr
    };
    let whole = dir.join("whole");
    run(&whole, None);
    let shards: Vec<PathBuf> = (1..=3)
        .map(|i| {
            let out = dir.join(format!("shard{i}"));
            let stderr = run(&out, Some(&format!("{i}/3")));
            assert!(stderr.contains(&format!("shard {i}/3")), "{stderr}");
            out
        })
        .collect();
    // 1 object x 3 errors x with/without = 6 trials: each shard ran its every third.
    for (i, shard) in shards.iter().enumerate() {
        let trials: Vec<u64> = trial_outcomes(shard).into_keys().collect();
        let want: Vec<u64> = (1..=6).filter(|t| (t - 1) % 3 == i as u64).collect();
        assert_eq!(trials, want, "shard {}", i + 1);
        assert_eq!(
            read_json(&shard.join("run.json"))["shard"],
            format!("{}/3", i + 1)
        );
    }
    let merged = dir.join("merged");
    let folders: Vec<&Path> = shards.iter().map(|p| p.as_path()).collect();
    let output = merge(&folders, &merged);
    assert_eq!(
        output.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    assert_eq!(
        std::fs::read_to_string(whole.join("table1.json")).unwrap(),
        std::fs::read_to_string(merged.join("table1.json")).unwrap()
    );
    assert_eq!(
        read_json(&whole.join("breakdown.json")),
        read_json(&merged.join("breakdown.json"))
    );
    assert_eq!(trial_outcomes(&whole), trial_outcomes(&merged));
    assert_eq!(trial_outcomes(&merged).len(), 6);
    // The merge is the unsharded run: it resumes as one.
    assert_eq!(
        read_json(&whole.join("run.json")),
        read_json(&merged.join("run.json"))
    );

    let refused = |folders: &[&Path], out: &Path, says: &str| {
        let output = merge(folders, out);
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        assert_eq!(output.status.code(), Some(1), "{stderr}");
        assert!(stderr.contains(says), "{says:?} not in {stderr}");
    };
    let scratch = dir.join("refused");
    refused(&folders[..2], &scratch, "shards not given: 3/3");
    refused(
        &[folders[0], folders[0], folders[1]],
        &scratch,
        "given twice",
    );
    refused(&folders, &whole, "already holds trials");
    // A folder of another run (another seed): each difference named.
    let other = dir.join("other");
    std::fs::create_dir_all(&other).unwrap();
    for f in ["trials.jsonl", "run.json"] {
        std::fs::copy(shards[2].join(f), other.join(f)).unwrap();
    }
    let mut identity = read_json(&other.join("run.json"));
    identity["experiment"]["seed"] = "6".into();
    std::fs::write(other.join("run.json"), identity.to_string()).unwrap();
    refused(
        &[folders[0], folders[1], &other],
        &scratch,
        "experiment.seed: 5 then, 6 now",
    );
    // A shard out of range is refused before anything starts, naming it.
    let output = TGRASP
        .experiment(&experiment, &pipeline, &scratch)
        .args(["--shard", "4/3"])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("\"4/3\""), "{stderr}");
    // Nothing refused wrote anything.
    assert!(!scratch.join("run.json").exists());
    assert!(!scratch.join("table1.json").exists());
    std::fs::remove_dir_all(&dir).unwrap();
}
