//! What decides an experiment's trials, written to `OUT/run.json` when the run starts: the
//! experiment, the pipeline settings a trial depends on, the database's and the model's
//! identity and the build's version. A resumed run must be the same run: a folder whose
//! `run.json` differs in anything is refused, naming each part that differs, so that no
//! table ever mixes the trials of two experiments.

use anyhow::{bail, Context, Result};
use config::PipelineConfig;
use serde::{Deserialize, Serialize};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;

/// The run's identity; every field is compared on resume.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunIdentity {
    /// The experiment config as parsed (objects, trials, seed, cap, world, score, ...), each
    /// key's value as JSON text: compared as text, since a float read back from JSON need
    /// not be the same float (serde_json parses fast, not exactly).
    pub experiment: BTreeMap<String, String>,
    /// How frames are judged ("classifier" or "analytic").
    pub stability: String,
    /// Each process's binary and arguments (`--db`, `--no-local-geometry`, ...); idle
    /// strategies and restart policies change timing, not trials, and are left out.
    pub processes: BTreeMap<String, String>,
    /// The database's build-config hash and payload checksum, from its header.
    pub database: Option<String>,
    /// FNV-1a of the stability model file's bytes (when the classifier judges).
    pub model: Option<String>,
    /// The build: package version and commit.
    pub version: String,
    /// `I/N` when the run is one shard of a split experiment (`--shard`): shards of one
    /// run differ in this alone, and `tgrasp merge` joins them.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard: Option<String>,
}

/// The file beside `trials.jsonl`.
pub const FILE: &str = "run.json";

impl RunIdentity {
    pub fn new(
        experiment: &config::ExperimentConfig,
        pipeline: &PipelineConfig,
        database: Option<&Path>,
        model_here: bool,
    ) -> Result<RunIdentity> {
        let database = match database {
            Some(db) => {
                let opened = experience::ExperienceDb::open_unverified(db)?;
                let h = opened.header();
                Some(format!(
                    "build {:#018x} crc {:#010x}",
                    h.build_hash, h.checksum
                ))
            }
            None => None,
        };
        let model = match pipeline.stability {
            // On one host of several, the model of a stability process that runs elsewhere
            // is that host's to name.
            config::StabilityJudge::Classifier if !model_here => None,
            config::StabilityJudge::Classifier => {
                let path = &pipeline.stability_model;
                let bytes =
                    std::fs::read(path).with_context(|| format!("reading {}", path.display()))?;
                Some(format!("{:#018x}", experience::file::fnv1a(&bytes)))
            }
            config::StabilityJudge::Analytic => None,
        };
        Ok(RunIdentity {
            experiment: experiment_fields(experiment)?,
            stability: format!("{:?}", pipeline.stability).to_lowercase(),
            processes: pipeline
                .processes
                .iter()
                .map(|(name, p)| (name.clone(), format!("{} {}", p.binary, p.args.join(" "))))
                .collect(),
            database,
            model,
            version: format!(
                "tgrasp {} (commit {})",
                env!("CARGO_PKG_VERSION"),
                env!("TGRASP_COMMIT")
            ),
            shard: None,
        })
    }

    /// The parts of `self` that differ from `other`, each named with both values.
    pub fn differences(&self, other: &RunIdentity) -> Vec<String> {
        let mut out = Vec::new();
        let (a, b) = (&self.experiment, &other.experiment);
        let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
        for key in keys {
            if a.get(key) != b.get(key) {
                out.push(format!(
                    "experiment.{key}: {} then, {} now",
                    opt(a.get(key)),
                    opt(b.get(key))
                ));
            }
        }
        let mut differ = |what: &str, then: String, now: String| {
            if then != now {
                out.push(format!("{what}: {then} then, {now} now"));
            }
        };
        differ("stability", self.stability.clone(), other.stability.clone());
        let names: std::collections::BTreeSet<&String> = self
            .processes
            .keys()
            .chain(other.processes.keys())
            .collect();
        for name in names {
            differ(
                &format!("processes.{name}"),
                opt(self.processes.get(name)),
                opt(other.processes.get(name)),
            );
        }
        differ(
            "database",
            opt(self.database.as_ref()),
            opt(other.database.as_ref()),
        );
        differ(
            "stability model",
            opt(self.model.as_ref()),
            opt(other.model.as_ref()),
        );
        differ("version", self.version.clone(), other.version.clone());
        differ("shard", opt(self.shard.as_ref()), opt(other.shard.as_ref()));
        out
    }

    /// Checks `dir/run.json` against `self` when the folder holds earlier trials, and
    /// writes it otherwise. `has_trials`: whether `trials.jsonl` holds any.
    pub fn claim_folder(&self, dir: &Path, has_trials: bool) -> Result<()> {
        let path = dir.join(FILE);
        if has_trials {
            let text = std::fs::read_to_string(&path).with_context(|| {
                format!(
                    "{} holds trials but no {FILE} says which run made them; use another --out or delete the folder",
                    dir.display()
                )
            })?;
            let earlier: RunIdentity = serde_json::from_str(&text)
                .with_context(|| format!("{}: damaged", path.display()))?;
            let differences = earlier.differences(self);
            if !differences.is_empty() {
                bail!(
                    "{} holds the trials of another run, not resumed:\n  {}\nuse another --out, or delete the folder to start again",
                    dir.display(),
                    differences.join("\n  ")
                );
            }
            return Ok(());
        }
        let text = serde_json::to_string_pretty(self)? + "\n";
        std::fs::write(&path, text).with_context(|| format!("writing {}", path.display()))
    }
}

/// The experiment's top-level keys, each with its value as JSON text.
fn experiment_fields(experiment: &config::ExperimentConfig) -> Result<BTreeMap<String, String>> {
    let Value::Object(fields) = serde_json::to_value(experiment)? else {
        bail!("the experiment config is not a table");
    };
    Ok(fields
        .into_iter()
        .map(|(k, v)| (k, v.to_string()))
        .collect())
}

fn opt(v: Option<&String>) -> String {
    v.cloned().unwrap_or_else(|| "(none)".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn identity() -> RunIdentity {
        let experiment = config::ExperimentConfig::parse(
            "objects = [\"novel:mug\"]\ntrials_per_object = 2\nseed = 1\nmax_adjustments = 5\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n",
            Path::new("e.toml"),
        )
        .unwrap();
        RunIdentity {
            experiment: experiment_fields(&experiment).unwrap(),
            stability: "analytic".into(),
            processes: [(
                "experience_query".to_string(),
                "experience_query --db a".to_string(),
            )]
            .into(),
            database: Some("build 1 crc 2".into()),
            model: None,
            version: "v".into(),
            shard: None,
        }
    }

    #[test]
    fn every_changed_part_is_named_and_an_unchanged_run_resumes() {
        let dir = std::env::temp_dir().join(format!("tgrasp-identity-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let first = identity();
        first.claim_folder(&dir, false).unwrap();
        first.claim_folder(&dir, true).unwrap();
        let mut other = identity();
        other
            .experiment
            .insert("max_adjustments".into(), "0".into());
        other
            .experiment
            .insert("objects".into(), "[\"novel:box\"]".into());
        other.stability = "classifier".into();
        other.processes.insert(
            "experience_query".into(),
            "experience_query --db a --no-local-geometry".into(),
        );
        other.database = Some("build 1 crc 3".into());
        other.model = Some("m".into());
        other.version = "w".into();
        other.shard = Some("2/3".into());
        let differences = first.differences(&other);
        assert_eq!(differences.len(), 8, "{differences:?}");
        let e = other.claim_folder(&dir, true).unwrap_err().to_string();
        for part in [
            "experiment.max_adjustments: 5 then, 0 now",
            "experiment.objects",
            "stability: analytic then, classifier now",
            "processes.experience_query",
            "database",
            "stability model",
            "version",
            "shard: (none) then, 2/3 now",
        ] {
            assert!(e.contains(part), "{part} not in {e}");
        }
        // Trials without a run.json are refused too (a folder of an older build).
        std::fs::remove_file(dir.join(FILE)).unwrap();
        let e = first.claim_folder(&dir, true).unwrap_err().to_string();
        assert!(e.contains("no run.json"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
