//! `tgrasp merge DIR...`: the folders of one experiment's shards (`shard.rs`) joined into the
//! files one unsharded run writes.
//!
//! A trial's outcome depends on its plan alone (its object, pose error and whether it
//! adjusts), not on which trials ran before it, so the merged table is the unsharded one.

use crate::experiment::{latest_per_trial, load_results, TrialResult};
use crate::run_identity::{RunIdentity, FILE};
use crate::shard::Shard;
use anyhow::{bail, Context, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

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
        if let Some(stray) = f.results.iter().find(|r| !shard.takes(r.plan.trial)) {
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
