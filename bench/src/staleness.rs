//! `bench check`: which committed results are older than the code they measure. A figure
//! in bench/README.md is only worth what the code it was measured on is: when the query,
//! the database, the IPC or the classifier changes, its tables must be rerun in the same
//! commit, and this check says which were not.

use anyhow::{Context, Result};
use std::path::Path;
use std::process::Command;

/// What the full database's content comes from: its builder and config, and the simulated
/// world that decides which grasps hold and what the hand feels.
const DATABASE_CONTENT: &[&str] = &[
    "shared/experience_build",
    "configs/db.toml",
    "shared/sim_world",
    "shared/world",
    "shared/hand",
];

/// What the launched pipeline runs: every process and every crate they link (the simulated
/// world that sets a trial's pace, the query, the judge, the local-geometry planning), the
/// classifier's model and the configs. Its throughput and memory are the whole system's.
const PIPELINE_CONTENT: &[&str] = &["shared", "services", "models", "configs"];

/// Code that groups of parts measure beyond their own `MEASURED_CODE`: the parts measured on
/// the full database count its content, the parts that launch the pipeline count all of it.
const MEASURED_THROUGH: [(&[&str], &[&str]); 2] = [
    (&["e2e", "db_open", "query"], DATABASE_CONTENT),
    (&["pipeline", "soak"], PIPELINE_CONTENT),
];

/// Each part's result file and the code whose change makes it stale: its own bench module
/// and the crates on its measured path.
pub const MEASURED_CODE: [(&str, &[&str]); 10] = [
    ("hop", &["shared/ipc", "bench/src/hop"]),
    ("sweep", &["shared/ipc", "bench/src/hop"]),
    (
        "e2e",
        &[
            "shared/ipc",
            "shared/experience",
            "shared/stability",
            "services/experience_query",
            "services/stability",
            "bench/src/e2e.rs",
        ],
    ),
    (
        "classify",
        &["shared/stability", "models", "bench/src/classify.rs"],
    ),
    ("pipeline", &["bench/src/pipeline.rs"]),
    ("soak", &["bench/src/soak.rs"]),
    ("db_open", &["shared/experience", "bench/src/db_open.rs"]),
    (
        "query",
        &["shared/experience", "bench/src/query_latency.rs"],
    ),
    (
        "physics",
        &["shared/sim_world", "shared/world", "bench/src/physics.rs"],
    ),
    ("plan", &["shared/planner", "bench/src/plan.rs"]),
];

/// Tests inside the measured code (integration tests, `tests.rs` modules): they build into
/// no measured binary, so a change to them alone leaves the figures standing.
const NOT_MEASURED: [&str; 2] = [":(exclude,glob)**/tests/**", ":(exclude,glob)**/tests.rs"];

/// One result's standing.
#[derive(Debug)]
pub struct Standing {
    pub part: &'static str,
    /// The commit the result counts as measured on (see `measured_on`), or why none.
    pub measured_on: Result<String, String>,
    /// The last commit that touched the measured code.
    pub code_changed_in: Option<String>,
    pub stale: bool,
}

fn git(repo: &Path, args: &[&str]) -> Option<String> {
    let out = Command::new("git")
        .arg("-C")
        .arg(repo)
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The commit a result stands for. A clean stamp is its commit. A `+dirty` stamp ran on
/// uncommitted changes: it stands for the commit that committed the result file, when that
/// commit's parent is the stamped one (the change and its figures landed together);
/// otherwise for nothing.
fn measured_on(repo: &Path, stamp: &str, result_file: &str) -> Result<String, String> {
    let (commit, dirty) = match stamp.strip_suffix("+dirty") {
        Some(c) => (c, true),
        None => (stamp, false),
    };
    let full = git(
        repo,
        &[
            "rev-parse",
            "--verify",
            "--quiet",
            &format!("{commit}^{{commit}}"),
        ],
    )
    .ok_or_else(|| format!("stamped commit {stamp} is not in this repository"))?;
    if !dirty {
        return Ok(full);
    }
    let landed = git(repo, &["log", "-1", "--format=%H", "--", result_file])
        .filter(|c| !c.is_empty())
        .ok_or_else(|| format!("{stamp}: run on uncommitted changes, and never committed"))?;
    let parent = git(repo, &["rev-parse", &format!("{landed}^")]).unwrap_or_default();
    match parent == full {
        true => Ok(landed),
        false => Err(format!(
            "{stamp}: run on uncommitted changes that did not land with it"
        )),
    }
}

/// Every part's committed result under `results` (a folder of the repository at `repo`,
/// relative to it), against the code it measures.
pub fn standings(repo: &Path, results: &Path) -> Result<Vec<Standing>> {
    let mut out = Vec::new();
    for (part, code) in MEASURED_CODE {
        let relative = results.join(format!("{part}.json"));
        let file = repo.join(&relative);
        if !file.exists() {
            continue;
        }
        let text = std::fs::read_to_string(&file)
            .with_context(|| format!("reading {}", file.display()))?;
        let json: serde_json::Value =
            serde_json::from_str(&text).with_context(|| format!("{}: not JSON", file.display()))?;
        let stamp = json["commit"].as_str().unwrap_or("unknown");
        let measured_on = measured_on(repo, stamp, &relative.to_string_lossy());
        let mut args = vec!["log", "-1", "--format=%H", "--"];
        args.extend(code.iter().copied());
        for (parts, content) in MEASURED_THROUGH {
            if parts.contains(&part) {
                args.extend(content.iter().copied());
            }
        }
        args.extend(NOT_MEASURED);
        let code_changed_in = git(repo, &args).filter(|c| !c.is_empty());
        let stale = match (&measured_on, &code_changed_in) {
            (Err(_), _) => true,
            (Ok(_), None) => false,
            (Ok(on), Some(changed)) => {
                // Fresh when the last change to the code is the measured commit or before it.
                !Command::new("git")
                    .arg("-C")
                    .arg(repo)
                    .args(["merge-base", "--is-ancestor", changed, on])
                    .status()
                    .is_ok_and(|s| s.success())
            }
        };
        out.push(Standing {
            part,
            measured_on,
            code_changed_in,
            stale,
        });
    }
    Ok(out)
}

/// Prints each result's standing; fails when any is stale.
pub fn run(results: &Path) -> Result<()> {
    let repo = Path::new(".");
    anyhow::ensure!(
        git(repo, &["rev-parse", "--git-dir"]).is_some(),
        "bench check needs the git repository (run it from the checkout)"
    );
    let all = standings(repo, results)?;
    anyhow::ensure!(
        !all.is_empty(),
        "{}: no bench results to check",
        results.display()
    );
    let short = |c: &str| c.chars().take(12).collect::<String>();
    for s in &all {
        let on = match &s.measured_on {
            Ok(c) => short(c),
            Err(why) => why.clone(),
        };
        let changed = s.code_changed_in.as_deref().map_or("-".to_string(), short);
        let verdict = if s.stale { "STALE" } else { "fresh" };
        println!(
            "{verdict:5}  {:9} measured on {on}, its code last changed in {changed}",
            s.part
        );
    }
    let stale: Vec<&str> = all.iter().filter(|s| s.stale).map(|s| s.part).collect();
    anyhow::ensure!(
        stale.is_empty(),
        "{} of {} results older than the code they measure: rerun `cargo run --release -p bench -- <part>` for {}",
        stale.len(),
        all.len(),
        stale.join(", ")
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

    use super::*;

    /// A scratch repository with the query's code and its result, and a way to commit.
    struct Repo(std::path::PathBuf);

    impl Repo {
        fn new(tag: &str) -> Self {
            let dir = std::env::temp_dir()
                .join(format!("tgrasp-bench-check-{}-{tag}", std::process::id()));
            let _ = std::fs::remove_dir_all(&dir);
            std::fs::create_dir_all(dir.join("bench/results")).unwrap();
            std::fs::create_dir_all(dir.join("shared/experience")).unwrap();
            let repo = Repo(dir);
            repo.git(&["init", "--quiet"]);
            repo
        }

        fn git(&self, args: &[&str]) -> String {
            let out = Command::new("git")
                .arg("-C")
                .arg(&self.0)
                .args([
                    "-c",
                    "user.name=t",
                    "-c",
                    "user.email=t@t",
                    "-c",
                    "commit.gpgsign=false",
                ])
                .args(args)
                .output()
                .unwrap();
            assert!(
                out.status.success(),
                "git {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            String::from_utf8_lossy(&out.stdout).trim().to_string()
        }

        fn commit(&self, file: &str, text: &str) -> String {
            std::fs::write(self.0.join(file), text).unwrap();
            self.git(&["add", file]);
            self.git(&["commit", "--quiet", "-m", file]);
            self.git(&["rev-parse", "HEAD"])
        }

        fn query_is_stale(&self) -> bool {
            self.is_stale("query")
        }

        /// Whether the one result the repository holds, `part`'s, is stale.
        fn is_stale(&self, part: &str) -> bool {
            let all = standings(&self.0, Path::new("bench/results")).unwrap();
            assert_eq!(all.len(), 1, "{all:?}");
            assert_eq!(all[0].part, part);
            all[0].stale
        }
    }

    impl Drop for Repo {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    fn result(commit: &str) -> String {
        format!("{{\"part\": \"query\", \"commit\": \"{commit}\"}}")
    }

    #[test]
    fn a_result_is_stale_once_its_code_changes_after_the_commit_it_ran_on() {
        let repo = Repo::new("clean");
        let code = repo.commit("shared/experience/lib.rs", "v1");
        repo.commit("bench/results/query.json", &result(&code[..12]));
        assert!(!repo.query_is_stale(), "measured on the code as it is");
        // A change elsewhere does not count; one to the measured code does.
        std::fs::create_dir_all(repo.0.join("docs")).unwrap();
        repo.commit("docs/notes.md", "x");
        assert!(!repo.query_is_stale());
        repo.commit("shared/experience/lib.rs", "v2");
        assert!(repo.query_is_stale(), "the code changed after the run");
    }

    #[test]
    fn the_launched_pipeline_s_results_go_stale_when_the_simulated_world_changes() {
        let repo = Repo::new("pipeline");
        std::fs::create_dir_all(repo.0.join("shared/sim_world/tests")).unwrap();
        let code = repo.commit("shared/sim_world/lib.rs", "v1");
        repo.commit(
            "bench/results/pipeline.json",
            &format!(
                "{{\"part\": \"pipeline\", \"commit\": \"{}\"}}",
                &code[..12]
            ),
        );
        assert!(!repo.is_stale("pipeline"), "measured on the world as it is");
        repo.commit("shared/sim_world/tests/dynamics.rs", "t1");
        assert!(!repo.is_stale("pipeline"), "only a test changed");
        // The trial's pace is the simulated world's: a change there stales the throughput.
        repo.commit("shared/sim_world/lib.rs", "v2");
        assert!(repo.is_stale("pipeline"), "the world changed after the run");
    }

    #[test]
    fn a_change_to_the_measured_code_s_tests_alone_leaves_its_result_standing() {
        let repo = Repo::new("tests");
        let code = repo.commit("shared/experience/lib.rs", "v1");
        repo.commit("bench/results/query.json", &result(&code[..12]));
        for dir in ["shared/experience/tests", "shared/experience/src/query"] {
            std::fs::create_dir_all(repo.0.join(dir)).unwrap();
        }
        repo.commit("shared/experience/tests/bad_files.rs", "t1");
        repo.commit("shared/experience/src/query/tests.rs", "t2");
        assert!(!repo.query_is_stale(), "only tests changed");
        repo.commit("shared/experience/src/query/search.rs", "v2");
        assert!(repo.query_is_stale(), "the search changed after the run");
    }

    #[test]
    fn a_run_on_uncommitted_changes_counts_only_when_it_landed_with_them() {
        let repo = Repo::new("dirty");
        let before = repo.commit("shared/experience/lib.rs", "v1");
        // Run on `before` plus the edit, committed together with the figures.
        std::fs::write(repo.0.join("shared/experience/lib.rs"), "v2").unwrap();
        std::fs::write(
            repo.0.join("bench/results/query.json"),
            result(&format!("{}+dirty", &before[..12])),
        )
        .unwrap();
        repo.git(&["add", "."]);
        repo.git(&["commit", "--quiet", "-m", "change and figures"]);
        assert!(!repo.query_is_stale(), "the figures landed with the change");
        // A later result file stamped dirty on an older commit stands for nothing.
        repo.commit("shared/experience/lib.rs", "v3");
        let later = result(&format!("{}+dirty", &before[..12])).replace('}', ", \"rerun\": 1}");
        repo.commit("bench/results/query.json", &later);
        assert!(repo.query_is_stale());
        // And an unknown commit is stale.
        repo.commit("bench/results/query.json", &result("0123456789ab"));
        assert!(repo.query_is_stale());
    }
}
