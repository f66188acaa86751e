//! `tgrasp experiment`: what the experiment needs before it starts (the database, the
//! stability model, the config with its trial count), the run through the pipeline, and the
//! tables after it.

use crate::run_identity::RunIdentity;
use crate::supervisor::{run_with, RunOptions};
use crate::{experiment, tables};
use anyhow::{Context, Result};
use config::{PipelineConfig, StabilityJudge};
use std::path::{Path, PathBuf};
use std::time::Duration;

/// Trains the stability classifier into `path` (generating its data set first when
/// `data/stability-train.bin` is missing), as `tgrasp-db train-stability` does.
fn train_stability_model(db_config: &Path, path: &Path) -> Result<()> {
    let data_path = Path::new(stability_train::DEFAULT_DATA);
    let data = if data_path.is_file() {
        stability_train::StabilityData::load(data_path)?
    } else {
        eprintln!(
            "tgrasp: {} is missing: generating {} (a few minutes)",
            path.display(),
            data_path.display()
        );
        let plan = stability_train::DataPlan {
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            ..Default::default()
        };
        let bar = indicatif::ProgressBar::new(plan.draws() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "stability data [{elapsed_precise}] {wide_bar} {pos}/{len} grasps (ETA {eta})",
            )
            .expect("a valid template"),
        );
        let data = stability_train::data::generate(
            &config::DbConfig::load(db_config)?,
            &plan,
            &|done, _| bar.set_position(done as u64),
        )?;
        bar.finish_and_clear();
        data.save(data_path)?;
        data
    };
    eprintln!("tgrasp: training {}", path.display());
    let (model, _) = stability_train::train(&data, &Default::default(), &|_| {})?;
    model.save(path)?;
    Ok(())
}

/// The database the pipeline's experience_query opens (its `--db` argument).
fn database_path(config: &PipelineConfig) -> Option<PathBuf> {
    let args = &config.processes.get("experience_query")?.args;
    let at = args.iter().position(|a| a == "--db")?;
    args.get(at + 1).map(PathBuf::from)
}

/// Builds the database from `db_config` into `path`, with a progress bar.
fn build_database(db_config: &Path, path: &Path) -> Result<()> {
    let config = config::DbConfig::load(db_config)?;
    let text = std::fs::read_to_string(db_config)?;
    eprintln!(
        "tgrasp: building {} from {}",
        path.display(),
        db_config.display()
    );
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let bar = indicatif::ProgressBar::new(1);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "database [{elapsed_precise}] {wide_bar} {pos}/{len} ({per_sec}, ETA {eta})",
        )
        .expect("a valid template"),
    );
    let data = experience_build::build_reporting(
        &config,
        &text,
        threads,
        Duration::from_millis(200),
        |done, total| {
            bar.set_length(total.max(1) as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    experience::write_database(&data, path)?;
    Ok(())
}

/// The config the run is handed when it is not the file given: `trials_per_object` replaced
/// and the planned grasps checked in the dynamic world added, checked as a file would be; the
/// path it is to be written to (`out/experiment.toml`) and its text. None when the given file
/// is the run's config as it is.
/// `items` are the experiment's objects, loaded.
fn run_config(
    config: &Path,
    experiment: &mut config::ExperimentConfig,
    items: &[world::CatalogObject],
    trials_per_object: Option<usize>,
    out: &Path,
) -> Result<Option<(PathBuf, String)>> {
    let mut changes = Vec::new();
    if let Some(n) = trials_per_object {
        experiment.trials_per_object = n;
        changes.push(format!(
            "trials_per_object = {n} (tgrasp experiment --trials-per-object)"
        ));
    }
    let checked = check_planned_grasps(experiment, items);
    if !checked.is_empty() {
        changes.push(format!(
            "checked_grasps for {} planned objects (planner.dynamic_check)",
            checked.len()
        ));
        experiment.checked_grasps = checked;
    }
    if changes.is_empty() {
        return Ok(None);
    }
    let text = toml::to_string(experiment)?;
    let written = out.join("experiment.toml");
    *experiment = config::ExperimentConfig::parse(&text, &written)
        .with_context(|| format!("{} with {}", config.display(), changes.join(" and ")))?;
    let header = format!("# {} with {}\n", config.display(), changes.join(" and "));
    Ok(Some((written, header + &text)))
}

/// With `planner.dynamic_check`, the grasp of every object the grasp planner would plan
/// (all with `grasp = "planned"`, meshes otherwise) planned here and tried in the dynamic
/// world (`checked_grasps`); none when the config brings its own.
fn check_planned_grasps(
    experiment: &config::ExperimentConfig,
    items: &[world::CatalogObject],
) -> Vec<config::CheckedGrasp> {
    if !experiment.planner.dynamic_check || !experiment.checked_grasps.is_empty() {
        return Vec::new();
    }
    let planned: Vec<(&String, &world::CatalogObject)> = experiment
        .objects
        .iter()
        .zip(items)
        .filter(|(spec, _)| experiment.grasp.plans(spec))
        .collect();
    if planned.is_empty() {
        return Vec::new();
    }
    let settings = planner::PlannerSettings {
        seed: experiment.planner.seed,
        budget_ms: experiment.planner.budget_ms,
        ..planner::PlannerSettings::default()
    };
    let world = checked_grasps::TrialWorld {
        dynamics: experiment.dynamics,
        thresholds: experiment.score,
        ..Default::default()
    };
    let check = checked_grasps::CheckSettings::default();
    eprintln!(
        "tgrasp: planning {} objects and trying the planner's best {} grasps of each in the dynamic world (planner.dynamic_check)",
        planned.len(),
        check.candidates
    );
    let bar = indicatif::ProgressBar::new(planned.len() as u64);
    let mut out = Vec::with_capacity(planned.len());
    for (spec, item) in planned {
        match checked_grasps::plan_and_check(
            item,
            checked_grasps::competing_grasp(item),
            &settings,
            &check,
            &world,
        ) {
            Ok(c) => {
                let which = c.rank.map_or("its bounding-box grasp".to_string(), |r| {
                    format!("the planner's grasp {}", r + 1)
                });
                // Said whether or not the bar is drawn (println is dropped off a terminal).
                bar.suspend(|| {
                    eprintln!(
                        "tgrasp: {spec}: {which} of {} tried (scores {:?}); {} of them held with no pose error",
                        c.tried,
                        c.scores,
                        c.holding
                    )
                });
                out.push(config::CheckedGrasp::new(spec, &c.grasp, c.scores));
            }
            // The grasp planner will plan it and say so; the trials end "no grasp found".
            Err(e) => bar.suspend(|| eprintln!("tgrasp: {spec}: {e}")),
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    out
}

/// What `tgrasp experiment` was asked to run (its command line).
#[derive(Debug)]
pub struct ExperimentRequest<'a> {
    pub config: &'a Path,
    pub pipeline: &'a Path,
    pub db_config: &'a Path,
    pub out: &'a Path,
    pub record: Option<PathBuf>,
    pub trials_per_object: Option<usize>,
    pub shard: Option<crate::shard::Shard>,
    pub host: Option<String>,
}

pub fn experiment(request: ExperimentRequest<'_>) -> Result<()> {
    let ExperimentRequest {
        config,
        pipeline,
        db_config,
        out,
        record,
        trials_per_object,
        shard,
        host,
    } = request;
    let mut experiment = config::ExperimentConfig::load(config)?;
    // Every object is loaded (and its grasp checked) before anything is planned or started.
    let objects_dir = world::default_objects_dir();
    let items = experiment
        .objects
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            world::load_object(spec, &objects_dir)
                .and_then(|item| {
                    item.grasp(None)?;
                    Ok(item)
                })
                .with_context(|| format!("config {}: objects[{i}] = {spec:?}", config.display()))
        })
        .collect::<Result<Vec<_>>>()?;
    let overridden = run_config(config, &mut experiment, &items, trials_per_object, out)?;
    let config = overridden
        .as_ref()
        .map_or(config, |(path, _)| path.as_path());
    let pipeline_config = PipelineConfig::load(pipeline)?;
    // On one host of several, only what runs here is prepared here: the database where
    // experience_query runs, the model where stability does.
    crate::supervisor::host_share(pipeline_config.clone(), host.as_deref())
        .with_context(|| format!("config {}", pipeline.display()))?;
    let runs_here = |process: &str| {
        host.is_none()
            || pipeline_config
                .processes
                .get(process)
                .and_then(|p| p.host.as_deref())
                == host.as_deref()
    };
    let local_database = database_path(&pipeline_config).filter(|_| runs_here("experience_query"));
    if let Some(db) = local_database.clone() {
        // Missing, written by an older build (the format changed since), built from
        // another db config (configs/db.toml changed since), or by a simulator that now
        // closes its sampled grasps otherwise: build it anew. Damaged: refused here, before
        // anything starts (experience_query would refuse it).
        let opened = experience::ExperienceDb::open(&db);
        let wanted = std::fs::read_to_string(db_config)
            .with_context(|| format!("reading {}", db_config.display()))?;
        let why = match &opened {
            Ok(found) if found.data().build_config.as_str() != wanted => {
                Some(format!("was built from another {}", db_config.display()))
            }
            Ok(found) => experience_build::resimulate_sample(
                found.data(),
                experience_build::RESIMULATED_STABLE_GRASPS,
            )
            .err()
            .map(|drift| format!("was built by another version of the simulator ({drift})")),
            Err(experience::file::DbError::OlderVersion { .. }) => {
                Some("has an older format".to_string())
            }
            Err(experience::file::DbError::Io { error, .. })
                if error.kind() == std::io::ErrorKind::NotFound =>
            {
                None
            }
            Err(e) => anyhow::bail!("{e}"),
        };
        drop(opened);
        if let Some(why) = &why {
            eprintln!("tgrasp: {} {why}: rebuilding it", db.display());
        }
        if why.is_some() || !db.is_file() {
            build_database(db_config, &db)?;
        }
    }
    if pipeline_config.stability == StabilityJudge::Classifier
        && runs_here("stability")
        && !pipeline_config.stability_model.is_file()
    {
        train_stability_model(db_config, &pipeline_config.stability_model)?;
    }
    // A folder of earlier trials is resumed only by the same run (run_identity).
    let identity = RunIdentity {
        shard: shard.map(|s| s.to_string()),
        ..RunIdentity::new(
            &experiment,
            &pipeline_config,
            local_database.as_deref(),
            runs_here("stability"),
        )?
    };
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let earlier = experiment::load_results(&out.join("trials.jsonl"))?;
    identity.claim_folder(out, !earlier.is_empty())?;
    if let Some((path, text)) = &overridden {
        std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    }
    let mut driver: Option<experiment::Driver> = None;
    let bar = indicatif::ProgressBar::new(0);
    let options = RunOptions {
        experiment: config.to_path_buf(),
        record,
        host,
    };
    run_with(pipeline, &options, &mut |prefix| {
        let d = match driver.as_mut() {
            Some(d) => d,
            None => {
                let d = experiment::Driver::new(experiment.clone(), shard, prefix, out)?;
                bar.set_length(d.remaining() as u64);
                driver.insert(d)
            }
        };
        let done = d.step()?;
        bar.set_position(
            bar.length()
                .unwrap_or(0)
                .saturating_sub(d.remaining() as u64),
        );
        Ok(done)
    })?;
    bar.finish_and_clear();
    let driver = driver.context("the pipeline stopped before the experiment began")?;
    if driver.remaining() > 0 {
        eprintln!(
            "tgrasp: stopped with {} trials to go (run again to resume)",
            driver.remaining()
        );
    }
    let results = driver.results();
    tables::write_table1(&results, driver.config(), out)?;
    tables::write_breakdown(&results, driver.config(), out)?;
    eprintln!(
        "tgrasp: wrote {}/table1.md, table1.json, fig7.svg, breakdown.md, breakdown.json and trials.jsonl",
        out.display()
    );
    if let Some(shard) = shard {
        eprintln!(
            "tgrasp: shard {shard}: its tables cover its own trials; `tgrasp merge --out DIR` with every shard's folder writes the experiment's"
        );
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

    use super::*;

    fn experiment(text: &str) -> config::ExperimentConfig {
        config::ExperimentConfig::parse(text, Path::new("test.toml")).unwrap()
    }

    fn loaded(experiment: &config::ExperimentConfig) -> Vec<world::CatalogObject> {
        let dir = world::default_objects_dir();
        experiment
            .objects
            .iter()
            .map(|spec| world::load_object(spec, &dir).unwrap())
            .collect()
    }

    const CYLINDER: &str = "objects = [\"cylinder:diameter=60,height=150\", \"novel:mug\"]\ntrials_per_object = 2\nseed = 1\nmax_adjustments = 5\n[pose_error]\nx_mm = 30.0\ny_mm = 30.0\ntheta_deg = 20.0\n";

    #[test]
    fn only_planned_objects_are_checked_and_the_run_config_carries_them() {
        // The paper's experiment: predefined grasps, no mesh: nothing to plan, and the
        // config given is the run's.
        let mut main = experiment(CYLINDER);
        let out = Path::new("/nonexistent");
        let items = loaded(&main);
        assert!(
            run_config(Path::new("c.toml"), &mut main, &items, None, out)
                .unwrap()
                .is_none()
        );
        // Planned, with the check off: nothing checked either.
        let mut unchecked = experiment(&CYLINDER.replace(
            "[pose_error]",
            "grasp = \"planned\"\n[planner]\ndynamic_check = false\n[pose_error]",
        ));
        assert!(check_planned_grasps(&unchecked, &items).is_empty());
        assert!(
            run_config(Path::new("c.toml"), &mut unchecked, &items, None, out)
                .unwrap()
                .is_none()
        );
        // Planned: both objects planned and tried; the run's config says so and parses with
        // the grasps in it.
        let mut planned =
            experiment(&CYLINDER.replace("[pose_error]", "grasp = \"planned\"\n[pose_error]"));
        let (path, text) = run_config(Path::new("c.toml"), &mut planned, &items, Some(3), out)
            .unwrap()
            .unwrap();
        assert_eq!(path, out.join("experiment.toml"));
        assert!(
            text.starts_with("# c.toml with trials_per_object = 3"),
            "{text}"
        );
        let written = config::ExperimentConfig::parse(&text, &path).unwrap();
        assert_eq!(written, planned);
        assert_eq!(written.trials_per_object, 3);
        let objects: Vec<&str> = written
            .checked_grasps
            .iter()
            .map(|c| c.object.as_str())
            .collect();
        assert_eq!(objects, ["cylinder:diameter=60,height=150", "novel:mug"]);
        for c in &written.checked_grasps {
            assert_eq!(c.scores[0], 1.0, "{}: {:?}", c.object, c.scores);
        }
    }
}
