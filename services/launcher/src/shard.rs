//! Experiments spread over machines: `tgrasp experiment --shard I/N` runs every Nth trial
//! of the plan (trials I, I + N, I + 2N, ... counting from 1), and `tgrasp merge DIR...`
//! joins the shards' folders into the files one unsharded run writes. A batch scheduler
//! (a Slurm array job, a Kubernetes indexed Job) gives each task its I; see `deploy/`.
//!
//! A trial's outcome depends on its plan alone (its object, pose error and whether it
//! adjusts), not on which trials ran before it, so the merged table is the unsharded one.

use crate::experiment::{latest_per_trial, load_results, PlannedTrial, TrialResult};
use crate::run_identity::{RunIdentity, FILE};
use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Shard `index` of `count`, both counted from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    pub index: u32,
    pub count: u32,
}

impl std::str::FromStr for Shard {
    type Err = String;

    /// `I/N` with 1 <= I <= N.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let bad =
            |why: &str| format!("shard {s:?}: {why}; expected I/N with 1 <= I <= N, e.g. 2/3");
        let (i, n) = s.split_once('/').ok_or_else(|| bad("no '/'"))?;
        let parse = |v: &str, what: &str| {
            v.trim()
                .parse::<u32>()
                .map_err(|_| bad(&format!("{what} {v:?} is not a whole number")))
        };
        let (index, count) = (parse(i, "I")?, parse(n, "N")?);
        if count == 0 || index == 0 || index > count {
            return Err(bad("I must lie in 1..=N"));
        }
        Ok(Shard { index, count })
    }
}

impl std::fmt::Display for Shard {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// Whether this shard runs `trial` (trials are numbered from 1 in plan order).
    pub fn takes(&self, trial: &PlannedTrial) -> bool {
        (trial.trial - 1) % self.count == self.index - 1
    }
}

/// One input folder of a merge: its run and its trials.
struct ShardFolder {
    dir: PathBuf,
    identity: RunIdentity,
    shard: Option<Shard>,
    results: Vec<TrialResult>,
}

fn read_folder(dir: &Path) -> Result<ShardFolder> {
    let path = dir.join(FILE);
    let text = std::fs::read_to_string(&path).with_context(|| {
        format!(
            "{}: no {FILE} (not the folder of a `tgrasp experiment` run)",
            dir.display()
        )
    })?;
    let identity: RunIdentity =
        serde_json::from_str(&text).with_context(|| format!("{}: damaged", path.display()))?;
    let shard = match &identity.shard {
        Some(s) => Some(
            s.parse::<Shard>()
                .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?,
        ),
        None => None,
    };
    let results = latest_per_trial(&load_results(&dir.join("trials.jsonl"))?);
    Ok(ShardFolder {
        dir: dir.to_path_buf(),
        identity,
        shard,
        results,
    })
}

/// What `merge` wrote.
#[derive(Debug, PartialEq, Eq)]
pub struct Merged {
    pub folders: usize,
    pub trials: usize,
}

/// Joins the folders of one experiment's shards into `out`: `trials.jsonl` (the last result
/// of every trial, in trial order), `run.json` (the run, unsharded) and the tables. Refuses
/// folders of different runs (their `run.json`, the resume identity, differs in anything
/// but the shard: each difference named), of different shard counts, the same shard twice,
/// a trial that is not its folder's shard's, and a merge that leaves a trial out.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<Merged> {
    let Some(first_dir) = dirs.first() else {
        bail!("merge needs the shards' folders");
    };
    for dir in dirs {
        if dir.canonicalize().ok() == out.canonicalize().ok() {
            bail!(
                "--out {} is one of the folders merged: write the merge elsewhere",
                out.display()
            );
        }
    }
    if !load_results(&out.join("trials.jsonl"))?.is_empty() {
        bail!(
            "{} already holds trials: merge into an empty folder",
            out.display()
        );
    }
    let folders = dirs
        .iter()
        .map(|d| read_folder(d))
        .collect::<Result<Vec<_>>>()?;
    let first = &folders[0];
    let unsharded = |id: &RunIdentity| RunIdentity {
        shard: None,
        ..id.clone()
    };
    let run = unsharded(&first.identity);
    let count = first.shard.map_or(1, |s| s.count);
    let mut seen = Vec::new();
    for f in &folders {
        let differences = run.differences(&unsharded(&f.identity));
        if !differences.is_empty() {
            bail!(
                "{} and {} hold the trials of different runs, not merged:\n  {}",
                first_dir.display(),
                f.dir.display(),
                differences.join("\n  ")
            );
        }
        let shard = f.shard.unwrap_or(Shard { index: 1, count: 1 });
        if shard.count != count {
            bail!(
                "{} is shard {shard} but {} is of {count} shards: merge the folders of one split",
                f.dir.display(),
                first_dir.display()
            );
        }
        if seen.contains(&shard.index) {
            bail!(
                "shard {shard} is given twice ({} among them)",
                f.dir.display()
            );
        }
        seen.push(shard.index);
        if let Some(stray) = f.results.iter().find(|r| !shard.takes(&r.plan)) {
            bail!(
                "{}: trial {} is not shard {shard}'s",
                f.dir.display(),
                stray.plan.trial
            );
        }
    }
    let config: config::ExperimentConfig = experiment_of(&run)?;
    let planned = crate::experiment::plan(&config);
    let mut results: Vec<TrialResult> = folders.into_iter().flat_map(|f| f.results).collect();
    results.sort_by_key(|r| r.plan.trial);
    let missing: Vec<u32> = planned
        .iter()
        .map(|p| p.trial)
        .filter(|t| results.binary_search_by_key(t, |r| r.plan.trial).is_err())
        .collect();
    if !missing.is_empty() {
        let shards: Vec<String> = (1..=count)
            .filter(|i| !seen.contains(i))
            .map(|i| format!("{i}/{count}"))
            .collect();
        bail!(
            "{} of {} trials are in none of the folders (the first: {:?}){}: finish the shards (run each again to resume), then merge",
            missing.len(),
            planned.len(),
            &missing[..missing.len().min(5)],
            if shards.is_empty() {
                String::new()
            } else {
                format!("; shards not given: {}", shards.join(", "))
            }
        );
    }
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    run.claim_folder(out, false)?;
    let log = out.join("trials.jsonl");
    let mut file = std::io::BufWriter::new(
        std::fs::File::create(&log).with_context(|| format!("writing {}", log.display()))?,
    );
    for r in &results {
        writeln!(file, "{}", serde_json::to_string(r)?)?;
    }
    file.flush()?;
    crate::tables::write_table1(&results, &config, out)?;
    crate::tables::write_breakdown(&results, &config, out)?;
    Ok(Merged {
        folders: dirs.len(),
        trials: results.len(),
    })
}

/// The experiment config a run's identity was made from (its fields are the config's, each
/// as JSON text): the objects, the trial count and the seed say which trials there are.
fn experiment_of(run: &RunIdentity) -> Result<config::ExperimentConfig> {
    let mut fields = serde_json::Map::new();
    for (key, text) in &run.experiment {
        let value: serde_json::Value = serde_json::from_str(text)
            .with_context(|| format!("{FILE}: experiment.{key} = {text}"))?;
        fields.insert(key.clone(), value);
    }
    serde_json::from_value(serde_json::Value::Object(fields))
        .with_context(|| format!("{FILE}: the experiment it names"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_is_i_of_n_and_anything_else_is_refused_naming_it() {
        assert_eq!("2/3".parse(), Ok(Shard { index: 2, count: 3 }));
        assert_eq!(
            "1/1".parse::<Shard>().map(|s| s.to_string()),
            Ok("1/1".into())
        );
        for bad in ["0/3", "4/3", "1/0", "3", "a/3", "1/b", "-1/3", ""] {
            let e = bad.parse::<Shard>().unwrap_err();
            assert!(e.contains(&format!("{bad:?}")), "{bad}: {e}");
        }
    }

    #[test]
    fn the_shards_of_a_split_take_every_trial_once() {
        let config = config::ExperimentConfig::parse(
            "objects = [\"novel:mug\", \"novel:box\"]\ntrials_per_object = 7\nseed = 1\nmax_adjustments = 5\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n",
            Path::new("e.toml"),
        )
        .unwrap();
        let plan = crate::experiment::plan(&config);
        assert_eq!(plan.len(), 28);
        for count in 1..=5u32 {
            let mut sizes = Vec::new();
            for trial in &plan {
                let takers: Vec<u32> = (1..=count)
                    .filter(|&index| Shard { index, count }.takes(trial))
                    .collect();
                assert_eq!(takers.len(), 1, "trial {} of {count} shards", trial.trial);
                sizes.push(takers[0]);
            }
            // Every Nth: the shards' sizes differ by at most one.
            let per: Vec<usize> = (1..=count)
                .map(|i| sizes.iter().filter(|&&s| s == i).count())
                .collect();
            let (lo, hi) = (per.iter().min().unwrap(), per.iter().max().unwrap());
            assert!(hi - lo <= 1, "{count} shards: {per:?}");
        }
    }
}
