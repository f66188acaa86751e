//! `query` and `eval-adjust`: the experience query on simulated grasps.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use experience::query::{ActualGrasp, Decision, ExperienceQuery, QueryResult, QuerySettings};
use experience::ExperienceDb;
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::{Isometry3, Translation3};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use world::{load_object, CatalogObject, GraspOutcome, PoseError, SimWorld, WorldSettings};

/// The query's inputs from a closed grasp: tactile contact positions and their cells.
pub fn tactile_contacts(outcome: &GraspOutcome) -> (Vec<[f32; 3]>, Vec<u8>) {
    let c = &outcome.tactile.contacts;
    (
        c.iter().map(|c| c.position.coords.into()).collect(),
        c.iter().map(|c| c.cell as u8).collect(),
    )
}

fn adjustment_motion(r: &QueryResult) -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::from(r.adjustment.position_mm),
        r.adjustment.orientation,
    )
}

#[derive(Args, Debug)]
pub struct QueryArgs {
    /// The experience database.
    #[arg(long, default_value = "data/experience.rkyv")]
    pub db: PathBuf,
    /// The object (see `probe --help`).
    #[arg(long, value_name = "SPEC")]
    pub object: String,
    /// Which of the object's grasps (default: its default grasp).
    #[arg(long)]
    pub grasp: Option<String>,
    /// Pose error of the object: x mm, y mm, theta degrees.
    #[arg(long, value_name = "X,Y,THETA_DEG", value_parser = crate::probe::parse_pose_error, allow_hyphen_values = true)]
    pub pose_error: PoseError,
    #[command(flatten)]
    pub query: QueryFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Overrides of the query parameters (defaults: the paper's).
#[derive(Args, Debug, Clone, Copy)]
pub struct QueryFlags {
    /// Weight of the spread term per radian.
    #[arg(long, default_value_t = QuerySettings::default().alpha)]
    pub alpha: f32,
    /// Nearest stable grasps searched.
    #[arg(long, default_value_t = QuerySettings::default().k)]
    pub k: usize,
    /// Close enough to experience below this distance.
    #[arg(long, default_value_t = QuerySettings::default().t1)]
    pub t1: f32,
    /// No similar experience above this distance.
    #[arg(long, default_value_t = QuerySettings::default().t2)]
    pub t2: f32,
}

impl QueryFlags {
    pub fn settings(&self) -> Result<QuerySettings> {
        anyhow::ensure!(self.k >= 1, "--k must be at least 1");
        anyhow::ensure!(
            self.alpha >= 0.0 && self.t1 >= 0.0 && self.t2 >= self.t1,
            "need alpha >= 0 and 0 <= t1 <= t2"
        );
        Ok(QuerySettings {
            alpha: self.alpha,
            k: self.k,
            t1: self.t1,
            t2: self.t2,
            ..QuerySettings::default()
        })
    }
}

#[derive(Serialize)]
struct QueryReport {
    object: String,
    pose_error: PoseError,
    contacts: usize,
    decision: Decision,
    nearest_distance: f32,
    nearest_stable_distance: f32,
    chosen_stable: Option<usize>,
    chosen_model: Option<String>,
    reference_distance: f32,
    best_entries: Vec<(usize, f32)>,
    adjustment_position_mm: [f32; 3],
    adjustment_orientation_wxyz: [f32; 4],
    adjustment_spread_deg: f32,
    query_time_us: f64,
}

pub fn query(args: &QueryArgs) -> Result<()> {
    let db = ExperienceDb::open(&args.db)?;
    let item = load_object(&args.object, &world::default_objects_dir())?;
    let grasp = item.grasp(args.grasp.as_deref())?.to_pose()?;
    let sim = SimWorld::new(
        item.object.clone(),
        args.pose_error,
        item.on_table,
        WorldSettings::default(),
    );
    let outcome = sim
        .execute(&grasp.hand_in_object, grasp.spread)
        .with_context(|| format!("grasping {} with pose error {}", item.spec, args.pose_error))?;
    let (contacts, cells) = tactile_contacts(&outcome);
    let q = ExperienceQuery::new(db.data(), args.query.settings()?);
    let started = Instant::now();
    let r = q.query(&ActualGrasp {
        spread: outcome.joints.spread,
        contacts: &contacts,
        cells: &cells,
    });
    let took = started.elapsed();
    let o = r.adjustment.orientation.quaternion();
    let report = QueryReport {
        object: item.spec.clone(),
        pose_error: args.pose_error,
        contacts: contacts.len(),
        decision: r.decision,
        nearest_distance: r.nearest_distance,
        nearest_stable_distance: r.nearest_stable_distance,
        chosen_stable: r.chosen_stable,
        chosen_model: r.chosen_stable.map(|s| db.data().model_spec(s)),
        reference_distance: r.reference_distance,
        best_entries: r.best_entries.clone(),
        adjustment_position_mm: r.adjustment.position_mm.into(),
        adjustment_orientation_wxyz: [o.w, o.i, o.j, o.k],
        adjustment_spread_deg: r.adjustment.spread_rad.to_degrees(),
        query_time_us: took.as_secs_f64() * 1e6,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "object            {}  (pose error {})",
            report.object, report.pose_error
        );
        println!("contacts          {}", report.contacts);
        println!("decision          {:?}", report.decision);
        println!(
            "nearest distance  {:.2} (to a stable grasp {:.2})",
            report.nearest_distance, report.nearest_stable_distance
        );
        if let Some(m) = &report.chosen_model {
            println!(
                "chosen            stable grasp {} on {m}",
                report.chosen_stable.unwrap_or(0)
            );
        }
        let p = report.adjustment_position_mm;
        println!(
            "adjustment        p [{:.1}, {:.1}, {:.1}] mm, o {:.1} deg, s {:.1} deg",
            p[0],
            p[1],
            p[2],
            r.adjustment.orientation.angle().to_degrees(),
            report.adjustment_spread_deg
        );
        println!("query time        {:.0} us", report.query_time_us);
    }
    Ok(())
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum ObjectSet {
    /// The database's own primitive models, in turn.
    Primitives,
    /// The paper's five novel objects.
    Novel,
}

#[derive(Args, Debug)]
pub struct EvalArgs {
    /// The experience database.
    #[arg(long, default_value = "data/experience.rkyv")]
    pub db: PathBuf,
    /// Which objects.
    #[arg(long, value_enum)]
    pub objects: ObjectSet,
    /// Random pose errors (uniform over x, y in [-30, 30] mm, theta in [-20, 20] deg).
    #[arg(long, default_value_t = 100)]
    pub trials: usize,
    /// Seed of the pose errors.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Most adjustments per trial.
    #[arg(long, default_value_t = 3)]
    pub max_adjustments: usize,
    #[command(flatten)]
    pub query: QueryFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One trial's story.
#[derive(Serialize, Clone, Debug)]
struct Trial {
    object: String,
    pose_error: PoseError,
    first_decision: Option<Decision>,
    stable_before: bool,
    force_closure_before: bool,
    force_closure_after_one: Option<bool>,
    residual_before: (f32, f32),
    residual_after_one: Option<(f32, f32)>,
    /// Adjustments until "close enough" or a stable grasp; None if not reached in the cap.
    adjustments_to_stable: Option<usize>,
    force_closure_within_cap: bool,
    blocked: bool,
    /// An adjusted approach could not start (the hand would start inside the object).
    adjustment_blocked: bool,
    /// Why the adjustment loop ended: the last decision.
    last_decision: Option<Decision>,
    query_us: Vec<f64>,
}

#[derive(Serialize, Default, Debug)]
struct Summary {
    trials: usize,
    blocked: usize,
    decisions: BTreeMap<String, usize>,
    median_residual_before_mm: f32,
    median_residual_before_deg: f32,
    median_residual_after_one_mm: f32,
    median_residual_after_one_deg: f32,
    adjusted_trials: usize,
    force_closure_before: f32,
    force_closure_after_one: f32,
    unstable_at_start: usize,
    unstable_reaching_force_closure_within_cap: f32,
    /// Of the unstable starts that did not reach force closure: how their loop ended.
    unstable_failures: BTreeMap<String, usize>,
    mean_adjustments_to_stable: f32,
    query_p50_us: f64,
    query_max_us: f64,
}

fn median(mut v: Vec<f32>) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

fn summarise(trials: &[&Trial]) -> Summary {
    let mut s = Summary {
        trials: trials.len(),
        ..Default::default()
    };
    for t in trials {
        let key = match (t.blocked, t.first_decision) {
            (true, _) => "blocked".to_string(),
            (_, Some(d)) => serde_json::to_value(d)
                .map_or("?".into(), |v| v.as_str().unwrap_or("?").to_string()),
            _ => "none".to_string(),
        };
        *s.decisions.entry(key).or_default() += 1;
    }
    let ok: Vec<&&Trial> = trials.iter().filter(|t| !t.blocked).collect();
    s.blocked = trials.len() - ok.len();
    s.median_residual_before_mm = median(ok.iter().map(|t| t.residual_before.0).collect());
    s.median_residual_before_deg = median(ok.iter().map(|t| t.residual_before.1).collect());
    let adjusted: Vec<&&&Trial> = ok
        .iter()
        .filter(|t| t.residual_after_one.is_some())
        .collect();
    s.adjusted_trials = adjusted.len();
    s.median_residual_after_one_mm = median(
        adjusted
            .iter()
            .filter_map(|t| t.residual_after_one.map(|r| r.0))
            .collect(),
    );
    s.median_residual_after_one_deg = median(
        adjusted
            .iter()
            .filter_map(|t| t.residual_after_one.map(|r| r.1))
            .collect(),
    );
    let frac = |n: usize, d: usize| {
        if d == 0 {
            f32::NAN
        } else {
            n as f32 / d as f32
        }
    };
    s.force_closure_before = frac(
        ok.iter().filter(|t| t.force_closure_before).count(),
        ok.len(),
    );
    s.force_closure_after_one = frac(
        ok.iter()
            .filter(|t| t.force_closure_after_one.unwrap_or(t.force_closure_before))
            .count(),
        ok.len(),
    );
    let unstable: Vec<&&&Trial> = ok.iter().filter(|t| !t.stable_before).collect();
    s.unstable_at_start = unstable.len();
    s.unstable_reaching_force_closure_within_cap = frac(
        unstable
            .iter()
            .filter(|t| t.force_closure_within_cap)
            .count(),
        unstable.len(),
    );
    for t in unstable.iter().filter(|t| !t.force_closure_within_cap) {
        let why = if t.adjustment_blocked {
            "adjusted approach blocked".to_string()
        } else {
            t.last_decision
                .and_then(|d| serde_json::to_value(d).ok())
                .and_then(|v| v.as_str().map(|s| format!("ended on {s}")))
                .unwrap_or_default()
        };
        *s.unstable_failures.entry(why).or_default() += 1;
    }
    let reached: Vec<usize> = ok.iter().filter_map(|t| t.adjustments_to_stable).collect();
    s.mean_adjustments_to_stable =
        reached.iter().sum::<usize>() as f32 / reached.len().max(1) as f32;
    let mut q: Vec<f64> = ok.iter().flat_map(|t| t.query_us.iter().copied()).collect();
    q.sort_by(f64::total_cmp);
    s.query_p50_us = q.get(q.len() / 2).copied().unwrap_or(f64::NAN);
    s.query_max_us = q.last().copied().unwrap_or(f64::NAN);
    s
}

fn run_trial(
    q: &ExperienceQuery,
    item: &CatalogObject,
    error: PoseError,
    cap: usize,
) -> Result<Trial> {
    let grasp = item.grasp(None)?.to_pose()?;
    let sim = SimWorld::new(
        item.object.clone(),
        error,
        item.on_table,
        WorldSettings::default(),
    );
    let mut trial = Trial {
        object: item.spec.clone(),
        pose_error: error,
        first_decision: None,
        stable_before: false,
        force_closure_before: false,
        force_closure_after_one: None,
        residual_before: (f32::NAN, f32::NAN),
        residual_after_one: None,
        adjustments_to_stable: None,
        force_closure_within_cap: false,
        blocked: false,
        adjustment_blocked: false,
        last_decision: None,
        query_us: Vec::new(),
    };
    let Ok(mut outcome) = sim.execute(&grasp.hand_in_object, grasp.spread) else {
        trial.blocked = true;
        return Ok(trial);
    };
    // Residuals compare where the hand ended up, relative to the object, with where the
    // grasp puts it without pose error: the guarded approach absorbs an error along the
    // approach (the hand stops at contact), which planned poses would count as error.
    let reference = SimWorld::new(
        item.object.clone(),
        PoseError::default(),
        item.on_table,
        WorldSettings::default(),
    )
    .execute(&grasp.hand_in_object, grasp.spread)
    .map_or(grasp.hand_in_object, |o| o.hand_pose);
    trial.residual_before = sim.residual(&outcome.hand_pose, &reference, item.vertical_symmetry);
    let (mut planned, mut spread) = (grasp.hand_in_object, grasp.spread);
    let a = sim.analyse(&outcome);
    trial.stable_before = a.force_closure && a.lift_ok && a.shake_ok;
    trial.force_closure_before = a.force_closure;
    trial.force_closure_within_cap = a.force_closure;
    for n in 0..=cap {
        let (contacts, cells) = tactile_contacts(&outcome);
        let started = Instant::now();
        let r = q.query(&ActualGrasp {
            spread: outcome.joints.spread,
            contacts: &contacts,
            cells: &cells,
        });
        trial.query_us.push(started.elapsed().as_secs_f64() * 1e6);
        if n == 0 {
            trial.first_decision = Some(r.decision);
        }
        trial.last_decision = Some(r.decision);
        let a = sim.analyse(&outcome);
        let stable = a.force_closure && a.lift_ok && a.shake_ok;
        if trial.adjustments_to_stable.is_none() && (r.decision == Decision::CloseEnough || stable)
        {
            trial.adjustments_to_stable = Some(n);
        }
        // Follow the query as the pipeline would: adjust while it says so, up to the cap.
        if r.decision != Decision::Adjust || n == cap {
            break;
        }
        let (goal, new_spread, next) = sim.adjust(
            &planned,
            spread,
            &adjustment_motion(&r),
            r.adjustment.spread_rad,
        );
        (planned, spread) = (goal, new_spread);
        let Ok(next) = next else {
            trial.adjustment_blocked = true;
            break;
        };
        outcome = next;
        let after = sim.analyse(&outcome);
        trial.force_closure_within_cap |= after.force_closure;
        if n == 0 {
            trial.residual_after_one =
                Some(sim.residual(&outcome.hand_pose, &reference, item.vertical_symmetry));
            trial.force_closure_after_one = Some(after.force_closure);
        }
    }
    Ok(trial)
}

fn kind_of(spec: &str) -> String {
    spec.split(':').next().unwrap_or(spec).to_string()
}

pub fn eval_adjust(args: &EvalArgs) -> Result<()> {
    let db = ExperienceDb::open(&args.db)?;
    let q = ExperienceQuery::new(db.data(), args.query.settings()?);
    let objects_dir = world::default_objects_dir();
    let items: Vec<CatalogObject> = match args.objects {
        ObjectSet::Primitives => (0..db.data().stable.len())
            .map(|s| load_object(&db.data().model_spec(s), &objects_dir))
            .collect::<Result<_, _>>()?,
        ObjectSet::Novel => world::NOVEL_OBJECTS
            .iter()
            .map(|n| load_object(&format!("novel:{n}"), &objects_dir))
            .collect::<Result<_, _>>()?,
    };
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let bar = ProgressBar::new(args.trials as u64);
    bar.set_style(ProgressStyle::with_template(
        "eval [{elapsed_precise}] {wide_bar} {pos}/{len} trials (ETA {eta})",
    )?);
    let mut trials = Vec::with_capacity(args.trials);
    for t in 0..args.trials {
        let error = PoseError {
            x_mm: rng.random_range(-30.0..=30.0),
            y_mm: rng.random_range(-30.0..=30.0),
            theta_deg: rng.random_range(-20.0..=20.0),
        };
        let item = &items[t % items.len()];
        trials.push(run_trial(&q, item, error, args.max_adjustments)?);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let group = |t: &Trial| match args.objects {
        ObjectSet::Primitives => kind_of(&t.object),
        ObjectSet::Novel => t.object.trim_start_matches("novel:").to_string(),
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
            trials: usize,
            seed: u64,
            max_adjustments: usize,
            overall: &'a Summary,
            per_object: &'a BTreeMap<String, Summary>,
        }
        let set = match args.objects {
            ObjectSet::Primitives => "primitives",
            ObjectSet::Novel => "novel",
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&Out {
                objects: set,
                trials: args.trials,
                seed: args.seed,
                max_adjustments: args.max_adjustments,
                overall: &overall,
                per_object: &per_object,
            })?
        );
    } else {
        println!("| object | trials | decisions | residual before (mm / deg, median) | after 1 adj. | FC before | FC after 1 | unstable -> FC within {} | mean adj. | query p50 |", args.max_adjustments);
        println!("|---|---|---|---|---|---|---|---|---|---|");
        for (name, s) in per_object
            .iter()
            .chain(std::iter::once((&"all".to_string(), &overall)))
        {
            println!(
                "| {name} | {} | {} | {:.1} / {:.1} | {:.1} / {:.1} | {:.0}% | {:.0}% | {:.0}% of {} | {:.2} | {:.0} us |",
                s.trials,
                s.decisions.iter().map(|(k, v)| format!("{k} {v}")).collect::<Vec<_>>().join(", "),
                s.median_residual_before_mm,
                s.median_residual_before_deg,
                s.median_residual_after_one_mm,
                s.median_residual_after_one_deg,
                100.0 * s.force_closure_before,
                100.0 * s.force_closure_after_one,
                100.0 * s.unstable_reaching_force_closure_within_cap,
                s.unstable_at_start,
                s.mean_adjustments_to_stable,
                s.query_p50_us
            );
        }
    }
    Ok(())
}
