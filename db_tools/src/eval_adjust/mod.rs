//! `eval-adjust`: the pipeline's own trial loop (`trial::TrialLoop`) in-process on random
//! pose errors, with and without adjustment: the simulated hand, the stability judge (the
//! analytic estimate, the classifier, or the simulated truth) and the experience query's
//! answer (`advice`), called directly instead of over iceoryx2.
//!
//! - `evaluator`: one trial's story, with and without adjustment, and its simulated truth;
//! - `summary`: the figures over trials, per object and overall.

mod evaluator;
mod summary;

pub use evaluator::{Evaluator, Trial};
pub use summary::{summarise, Summary};

use crate::query::QueryFlags;
use anyhow::Result;
use clap::{Args, ValueEnum};
use experience::ExperienceDb;
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use sim_world::PoseError;
use std::collections::BTreeMap;
use std::path::PathBuf;
use trial::LoopSettings;
use world::{load_object, CatalogObject};

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObjectSet {
    /// The database's own primitive models, in turn.
    Primitives,
    /// The paper's five novel objects.
    Novel,
    /// The project's own novel evaluation set (`configs/evaluation.toml`: library shapes
    /// and meshes no build or training sees), grouped by family.
    Evaluation,
}

/// Which world simulates the trials.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PhysicsKind {
    /// rapier3d: the object is pushed, lifted and shaken; the score is measured.
    Dynamic,
    /// The object never moves; lift and shake are the resistance program's.
    QuasiStatic,
}

/// Who says whether a grasp is stable.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum JudgeKind {
    /// The stability process's analytic estimate from the tactile frame (`stability =
    /// "analytic"`).
    Estimate,
    /// The stability process's learned classifier (`--stability-model`; the pipeline's
    /// default judge). Unlike the estimate, it says when it is confident a grasp fails,
    /// which decides whether the hand explores.
    Classifier,
    /// The simulated truth: force closure and holds through lift and shake (an upper bound).
    Oracle,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The experience database.
    #[arg(long, default_value = "data/experience.rkyv")]
    pub db: PathBuf,
    /// Which objects.
    #[arg(long, value_enum)]
    pub objects: ObjectSet,
    /// Random pose errors (uniform over x, y in [-30, 30] mm, theta in [-20, 20] deg); each
    /// runs with and without adjustment.
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Seed of the pose errors.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Most adjustments per trial.
    #[arg(long, default_value_t = 3)]
    pub max_adjustments: u32,
    /// Who judges stability: `estimate` (the analytic estimate), `classifier` (the
    /// pipeline's default) or `oracle` (the simulated truth).
    #[arg(long, value_enum, default_value_t = JudgeKind::Estimate)]
    pub judge: JudgeKind,
    /// The classifier's model file (`--judge classifier`).
    #[arg(long, default_value = config::DEFAULT_STABILITY_MODEL)]
    pub stability_model: PathBuf,
    /// Which world simulates the trials (the experiment's default: dynamic).
    #[arg(long, value_enum, default_value_t = PhysicsKind::Dynamic)]
    pub physics: PhysicsKind,
    /// Far from all experience: explore and plan on the local geometry (`on`, the pipeline's
    /// default; only on a confidently unstable verdict, which the estimate and the oracle
    /// give whenever unstable), or lift as it is (`off`: `--no-local-geometry`).
    #[arg(long, value_enum, default_value_t = Switch::Off)]
    pub local_geometry: Switch,
    /// Draw pose errors beyond the database's perturbations instead: x, y with 30 to 45 mm
    /// of magnitude and theta 20 to 30 deg, random signs (starting grasps far from
    /// experience, for the local-geometry path).
    #[arg(long)]
    pub far: bool,
    /// Each object's first grasp: `default` (its own: a novel object's predefined grasp, a
    /// primitive's side grasp, a shape's or mesh's side grasp on its bounding box) or
    /// `checked` (planned on its model and the planner's best 24, with a mesh's bounding-box
    /// grasp, tried in the dynamic world first, the one that holds best taken, as the
    /// launcher does for `grasp = "planned"`; a few seconds an object).
    #[arg(long, value_enum, default_value_t = FirstGrasp::Default)]
    pub grasp: FirstGrasp,
    #[command(flatten)]
    pub query: QueryFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Where each object's first grasp comes from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FirstGrasp {
    Default,
    Checked,
}

/// `items` with each one's first grasp planned and checked in the dynamic world (its own
/// grasps after it); an object the planner finds nothing on keeps its own.
fn with_checked_grasps(items: Vec<CatalogObject>) -> Result<Vec<CatalogObject>> {
    let bar = ProgressBar::new(items.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "plan and check [{elapsed_precise}] {wide_bar} {pos}/{len} objects",
    )?);
    let settings = planner::PlannerSettings {
        budget_ms: 10_000,
        ..planner::PlannerSettings::default()
    };
    let check = checked_grasps::CheckSettings::default();
    let world = checked_grasps::TrialWorld::default();
    let mut out = Vec::with_capacity(items.len());
    for mut item in items {
        let own = checked_grasps::competing_grasp(&item);
        match checked_grasps::plan_and_check(&item, own, &settings, &check, &world) {
            Ok(c) => {
                let entry = config::CheckedGrasp::new(&item.spec, &c.grasp, c.scores);
                item.grasps.insert(0, ("checked".to_string(), entry.grasp));
            }
            Err(e) => bar.suspend(|| eprintln!("eval-adjust: {}: {e}; its own grasp", item.spec)),
        }
        out.push(item);
        bar.inc(1);
    }
    bar.finish_and_clear();
    Ok(out)
}

/// A flag's two values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Switch {
    On,
    Off,
}

fn kind_of(spec: &str) -> String {
    spec.split(':').next().unwrap_or(spec).to_string()
}

fn opt(v: Option<f32>) -> String {
    v.map_or("-".into(), |v| format!("{v:.2}"))
}

/// The five novel objects.
pub(crate) fn novel_objects() -> Result<Vec<CatalogObject>> {
    let objects_dir = world::default_objects_dir();
    Ok(world::NOVEL_OBJECTS
        .iter()
        .map(|n| load_object(&format!("novel:{n}"), &objects_dir))
        .collect::<Result<_, _>>()?)
}

pub fn eval_adjust(args: &EvalArgs) -> Result<()> {
    let settings = LoopSettings {
        max_adjustments: args.max_adjustments,
        ..LoopSettings::default()
    };
    let evaluator = Evaluator::new(
        &args.db,
        &args.query,
        args.local_geometry,
        args.judge,
        &args.stability_model,
        args.physics,
        settings,
    )?;
    let mut family_of: BTreeMap<String, String> = BTreeMap::new();
    let items: Vec<CatalogObject> = match args.objects {
        ObjectSet::Primitives => {
            let db = ExperienceDb::open(&args.db)?;
            let objects_dir = world::default_objects_dir();
            (0..db.data().stable.len())
                .map(|s| load_object(&db.data().model_spec(s), &objects_dir))
                .collect::<Result<_, _>>()?
        }
        ObjectSet::Novel => novel_objects()?,
        ObjectSet::Evaluation => crate::evaluation::evaluation_objects()?
            .into_iter()
            .map(|(item, family)| {
                family_of.insert(item.spec.clone(), family);
                item
            })
            .collect(),
    };
    let items = match args.grasp {
        FirstGrasp::Default => items,
        FirstGrasp::Checked => with_checked_grasps(items)?,
    };
    let judge_name = match args.judge {
        JudgeKind::Estimate => {
            "estimate (the stability process's analytic estimate from the tactile frame)"
        }
        JudgeKind::Classifier => "classifier (the stability process's learned classifier)",
        JudgeKind::Oracle => "oracle (the simulated truth: force closure, lift and shake)",
    };
    eprintln!(
        "eval-adjust: judge = {judge_name}; physics = {:?}",
        args.physics
    );
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let bar = ProgressBar::new(args.trials as u64);
    bar.set_style(ProgressStyle::with_template(
        "eval [{elapsed_precise}] {wide_bar} {pos}/{len} trials (ETA {eta})",
    )?);
    let mut trials = Vec::with_capacity(args.trials);
    for t in 0..args.trials {
        let error = if args.far {
            let mut beyond = |from: f32, to: f32| {
                let magnitude: f32 = rng.random_range(from..=to);
                if rng.random::<bool>() {
                    magnitude
                } else {
                    -magnitude
                }
            };
            PoseError {
                x_mm: beyond(30.0, 45.0),
                y_mm: beyond(30.0, 45.0),
                theta_deg: beyond(20.0, 30.0),
            }
        } else {
            PoseError::sample_paper_ranges(&mut rng)
        };
        let item = &items[t % items.len()];
        trials.push(evaluator.trial(item, error, t as u32)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let group = |t: &Trial| match args.objects {
        ObjectSet::Primitives => kind_of(&t.object),
        ObjectSet::Novel => t.object.trim_start_matches("novel:").to_string(),
        ObjectSet::Evaluation => family_of
            .get(&t.object)
            .cloned()
            .unwrap_or_else(|| kind_of(&t.object)),
    };
    let mut groups: BTreeMap<String, Vec<&Trial>> = BTreeMap::new();
    for t in &trials {
        groups.entry(group(t)).or_default().push(t);
    }
    let per_object: BTreeMap<String, Summary> = groups
        .iter()
        .map(|(k, v)| (k.clone(), summarise(v)))
        .collect();
    let overall = summarise(&trials.iter().collect::<Vec<_>>());
    if args.json {
        #[derive(Serialize)]
        struct Out<'a> {
            objects: &'a str,
            judge: JudgeKind,
            physics: PhysicsKind,
            grasp: FirstGrasp,
            trials: usize,
            seed: u64,
            max_adjustments: u32,
            overall: &'a Summary,
            per_object: &'a BTreeMap<String, Summary>,
            /// Every pose error's story, with both runs' traces.
            per_trial: &'a [Trial],
        }
        let set = match args.objects {
            ObjectSet::Primitives => "primitives",
            ObjectSet::Novel => "novel",
            ObjectSet::Evaluation => "evaluation",
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&Out {
                objects: set,
                judge: args.judge,
                physics: args.physics,
                grasp: args.grasp,
                trials: args.trials,
                seed: args.seed,
                max_adjustments: args.max_adjustments,
                overall: &overall,
                per_object: &per_object,
                per_trial: &trials,
            })?
        );
    } else {
        println!("judge: {judge_name}; physics: {:?}\n", args.physics);
        println!("| object | trials | first decisions | residual before (mm / deg, median) | after 1 adj. | FC before | FC after 1 | unstable -> FC within {} | mean adj. | score | score without adj. | verdict precision / recall | query p50 |", args.max_adjustments);
        println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|");
        for (name, s) in per_object
            .iter()
            .chain(std::iter::once((&"all".to_string(), &overall)))
        {
            println!(
                "| {name} | {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.0}% | {:.0}% | {:.0}% of {} | {:.2} | {:.2} | {:.2} | {} / {} | {:.0} us |",
                s.trials,
                s.first_decisions.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "),
                s.median_residual_before_mm,
                s.median_residual_before_deg,
                s.median_residual_after_one_mm,
                s.median_residual_after_one_deg,
                100.0 * s.force_closure_before,
                100.0 * s.force_closure_after_one,
                100.0 * s.unstable_reaching_force_closure_within_cap,
                s.unstable_at_start,
                s.mean_adjustments,
                s.score,
                s.score_without_adjustment,
                opt(s.breakdown.verdict_precision),
                opt(s.breakdown.verdict_recall),
                s.query_p50_us
            );
        }
    }
    Ok(())
}
