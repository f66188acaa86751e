//! `query` and `eval-adjust`: the experience query on simulated grasps. `eval-adjust` runs
//! the pipeline's own trial loop (`trial::TrialLoop`) in-process: the simulated hand, the
//! stability judge (the analytic estimate, as the pipeline, or the simulated truth) and the
//! experience query service's answer, called directly instead of over iceoryx2.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use experience::query::{ActualGrasp, Decision, ExperienceQuery, QuerySettings};
use experience::ExperienceDb;
use experience_query::ExperienceQueryService;
use indicatif::{ProgressBar, ProgressStyle};
use ipc::{AttemptDecision, Header, StabilityVerdict, TactileFrame, TrialStart};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use sim_hand::SimHand;
use std::collections::BTreeMap;
use std::path::PathBuf;
use std::time::Instant;
use trial::{Breakdown, LoopSettings, TrialLoop, TrialRecord};
use world::{load_object, CatalogObject, GraspOutcome, PoseError, SimWorld, WorldSettings};

/// The query's inputs from a closed grasp: tactile contact positions and their cells.
pub fn tactile_contacts(outcome: &GraspOutcome) -> (Vec<[f32; 3]>, Vec<u8>) {
    let c = &outcome.tactile.contacts;
    (
        c.iter().map(|c| c.position.coords.into()).collect(),
        c.iter().map(|c| c.cell as u8).collect(),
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
        let settings = QuerySettings {
            alpha: self.alpha,
            k: self.k,
            t1: self.t1,
            t2: self.t2,
            ..QuerySettings::default()
        };
        if let Err((field, why)) = settings.validate() {
            anyhow::bail!("--{field} {why}");
        }
        Ok(settings)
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
    #[command(flatten)]
    pub query: QueryFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// A flag's two values.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Switch {
    On,
    Off,
}

/// The experience query service answering the loop in-process: Algorithm 1 on frames, the
/// local-geometry path on explorations, each timed.
struct ServiceAdvisor<'a> {
    service: &'a ExperienceQueryService,
    query_us: &'a mut Vec<f64>,
    local_ms: &'a mut Vec<f64>,
}

impl trial::Advisor for ServiceAdvisor<'_> {
    fn advise(&mut self, frame: &TactileFrame, verdict: &StabilityVerdict) -> ipc::Adjustment {
        let started = Instant::now();
        let answer = self.service.adjustment_for(frame, verdict, ipc::now_ns());
        self.query_us.push(started.elapsed().as_secs_f64() * 1e6);
        answer
    }

    fn explored(&mut self, exploration: &ipc::ExplorationResult) -> ipc::Adjustment {
        let started = Instant::now();
        let answer = self
            .service
            .answer_exploration(exploration, ipc::now_ns())
            .unwrap_or_else(|_| ipc::Adjustment::no_local_plan(exploration));
        self.local_ms.push(started.elapsed().as_secs_f64() * 1e3);
        answer
    }
}

/// One pose error's story, with and without adjustment.
#[derive(Serialize, Clone, Debug)]
pub(crate) struct Trial {
    object: String,
    pose_error: PoseError,
    /// The first attempt's decision (with adjustment on).
    first_decision: Option<String>,
    /// The simulated truth of the first grasp: force closure and holds through lift and shake.
    stable_before: bool,
    force_closure_before: bool,
    force_closure_after_one: Option<bool>,
    residual_before: (f32, f32),
    residual_after_one: Option<(f32, f32)>,
    /// Some attempt of the adjusted trial was in force closure.
    force_closure_within_cap: bool,
    pub(crate) adjustments: u32,
    pub(crate) score: f32,
    pub(crate) score_without_adjustment: f32,
    /// The adjusted trial's trace and the unadjusted one's.
    trace: trial::TrialTrace,
    trace_without_adjustment: trial::TrialTrace,
    query_us: Vec<f64>,
    /// Fitting and planning on local geometry, ms, each time the path was taken.
    local_geometry_ms: Vec<f64>,
}

#[derive(Serialize, Default, Debug)]
struct Summary {
    trials: usize,
    blocked: usize,
    first_decisions: BTreeMap<String, usize>,
    median_residual_before_mm: f32,
    median_residual_before_deg: f32,
    median_residual_after_one_mm: f32,
    median_residual_after_one_deg: f32,
    adjusted_trials: usize,
    force_closure_before: f32,
    force_closure_after_one: f32,
    /// Truly unstable first grasps (the simulated truth, whoever judged).
    unstable_at_start: usize,
    unstable_reaching_force_closure_within_cap: f32,
    /// Of the unstable starts that did not reach force closure: how their loop ended.
    unstable_failures: BTreeMap<String, usize>,
    mean_adjustments: f32,
    score: f32,
    score_without_adjustment: f32,
    breakdown: Breakdown,
    breakdown_without_adjustment: Breakdown,
    query_p50_us: f64,
    query_max_us: f64,
    /// Trials whose adjusted run took the local-geometry path (explored, then planned or not).
    local_geometry_trials: usize,
    /// ... of which a grasp was planned on the patches and applied.
    local_geometry_planned: usize,
    /// Of the trials that took the path: the share whose final grasp is in force closure
    /// (the simulated truth), and the same trials' share without adjustment (doing nothing).
    local_geometry_final_force_closure: f32,
    local_geometry_final_force_closure_doing_nothing: f32,
    /// Scores of the trials that took the path, with and without adjustment.
    local_geometry_score: f32,
    local_geometry_score_doing_nothing: f32,
    /// Fitting and planning time per exploration, ms (median).
    local_geometry_p50_ms: f64,
}

fn median(mut v: Vec<f32>) -> f32 {
    if v.is_empty() {
        return f32::NAN;
    }
    v.sort_by(f32::total_cmp);
    v[v.len() / 2]
}

fn mean(v: impl Iterator<Item = f32>) -> f32 {
    trial::mean(v).unwrap_or(f32::NAN)
}

fn frac(n: usize, d: usize) -> f32 {
    if d == 0 {
        f32::NAN
    } else {
        n as f32 / d as f32
    }
}

fn summarise(trials: &[&Trial]) -> Summary {
    let mut s = Summary {
        trials: trials.len(),
        ..Default::default()
    };
    for t in trials {
        let key = t.first_decision.clone().unwrap_or_else(|| "blocked".into());
        *s.first_decisions.entry(key).or_default() += 1;
    }
    let ok: Vec<&&Trial> = trials
        .iter()
        .filter(|t| t.first_decision.is_some())
        .collect();
    s.blocked = trials.len() - ok.len();
    s.median_residual_before_mm = median(ok.iter().map(|t| t.residual_before.0).collect());
    s.median_residual_before_deg = median(ok.iter().map(|t| t.residual_before.1).collect());
    let after: Vec<(f32, f32)> = ok.iter().filter_map(|t| t.residual_after_one).collect();
    s.adjusted_trials = after.len();
    s.median_residual_after_one_mm = median(after.iter().map(|r| r.0).collect());
    s.median_residual_after_one_deg = median(after.iter().map(|r| r.1).collect());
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
        let why = trial::Ending::of(&t.trace).heading().to_string();
        *s.unstable_failures.entry(why).or_default() += 1;
    }
    s.mean_adjustments = mean(trials.iter().map(|t| t.adjustments as f32));
    s.score = mean(trials.iter().map(|t| t.score));
    s.score_without_adjustment = mean(trials.iter().map(|t| t.score_without_adjustment));
    s.breakdown = Breakdown::of(trials.iter().map(|t| &t.trace));
    s.breakdown_without_adjustment =
        Breakdown::of(trials.iter().map(|t| &t.trace_without_adjustment));
    let mut q: Vec<f64> = trials
        .iter()
        .flat_map(|t| t.query_us.iter().copied())
        .collect();
    q.sort_by(f64::total_cmp);
    s.query_p50_us = q.get(q.len() / 2).copied().unwrap_or(f64::NAN);
    let took = |t: &&&Trial| t.trace.attempts.iter().any(|a| a.local_geometry.is_some());
    let local: Vec<&&Trial> = trials.iter().filter(took).collect();
    s.local_geometry_trials = local.len();
    s.local_geometry_planned = local
        .iter()
        .filter(|t| {
            t.trace.attempts.iter().any(|a| {
                AttemptDecision::from_name(&a.decision) == Some(AttemptDecision::LocalGeometry)
            })
        })
        .count();
    let fc = |t: &trial::TrialTrace| t.outcome.force_closure == Some(true);
    s.local_geometry_final_force_closure =
        frac(local.iter().filter(|t| fc(&t.trace)).count(), local.len());
    s.local_geometry_final_force_closure_doing_nothing = frac(
        local
            .iter()
            .filter(|t| fc(&t.trace_without_adjustment))
            .count(),
        local.len(),
    );
    s.local_geometry_score = mean(local.iter().map(|t| t.score));
    s.local_geometry_score_doing_nothing = mean(local.iter().map(|t| t.score_without_adjustment));
    let mut lm: Vec<f64> = trials
        .iter()
        .flat_map(|t| t.local_geometry_ms.iter().copied())
        .collect();
    lm.sort_by(f64::total_cmp);
    s.local_geometry_p50_ms = lm.get(lm.len() / 2).copied().unwrap_or(f64::NAN);
    s.query_max_us = q.last().copied().unwrap_or(f64::NAN);
    s
}

/// What eval-adjust holds for every trial: the query service, the estimate, the settings.
pub(crate) struct Evaluator {
    service: ExperienceQueryService,
    estimate: stability::StabilityEstimate,
    /// Loaded for `--judge classifier` only.
    classifier: Option<stability::StabilityModel>,
    judge: JudgeKind,
    physics: PhysicsKind,
    settings: LoopSettings,
    /// The dynamic world's figures (the sweep varies the hand's friction).
    pub(crate) dynamics: world::dynamics::DynamicsSettings,
    /// Every object's mass times this (the sweep varies it).
    pub(crate) mass_scale: f32,
}

/// The simulated truth of one attempt, taken when its frame was judged: the quasi-static
/// analysis and where the object was.
struct AttemptTruth {
    analysis: world::GraspAnalysis,
    object_pose: nalgebra::Isometry3<f32>,
}

impl Evaluator {
    /// The in-process pipeline: the database behind the experience query (with the local
    /// geometry path when asked), the judge, the world, the loop's settings.
    pub(crate) fn new(
        db: &std::path::Path,
        query: &QueryFlags,
        local_geometry: Switch,
        judge: JudgeKind,
        stability_model: &std::path::Path,
        physics: PhysicsKind,
        settings: LoopSettings,
    ) -> Result<Self> {
        settings.validate().context("--max-adjustments")?;
        let db = ExperienceDb::open(db)?;
        Ok(Evaluator {
            service: ExperienceQueryService::new(db, query.settings()?)
                .with_local_geometry((local_geometry == Switch::On).then(Default::default)),
            estimate: stability::StabilityEstimate::default(),
            classifier: match judge {
                JudgeKind::Classifier => Some(stability::StabilityModel::load(stability_model)?),
                _ => None,
            },
            judge,
            physics,
            settings,
            dynamics: Default::default(),
            mass_scale: 1.0,
        })
    }

    /// One run of the pipeline's trial loop on the simulated hand; also the truth of every
    /// attempt.
    fn run(
        &self,
        item: &CatalogObject,
        error: PoseError,
        trial: u32,
        adjust: bool,
        query_us: &mut Vec<f64>,
        local_ms: &mut Vec<f64>,
    ) -> Result<(TrialRecord, Vec<AttemptTruth>)> {
        let grasp = item.grasp(None)?.to_pose()?;
        let object = if self.mass_scale == 1.0 {
            item.object.clone()
        } else {
            let mut heavier = (*item.object).clone();
            heavier.mass_kg *= self.mass_scale;
            std::sync::Arc::new(heavier)
        };
        let hand = match self.physics {
            PhysicsKind::QuasiStatic => {
                SimHand::new(object, error, item.on_table, WorldSettings::default())
            }
            PhysicsKind::Dynamic => SimHand::dynamic(
                object,
                error,
                item.on_table,
                WorldSettings::default(),
                self.dynamics,
                Default::default(),
            ),
        };
        let mut oracle = hand.oracle_judge();
        let truth = hand.oracle_judge();
        let mut truths = Vec::new();
        let start = TrialStart {
            header: Header {
                trial,
                ..Header::default()
            },
            object: 0,
            adjust: adjust as u32,
        };
        let command = grasp_command(&start, &grasp);
        let trial_loop = TrialLoop::new(&start, hand, self.settings);
        let estimate = self.estimate;
        let classifier = self.classifier.as_ref();
        // The stability process's judge: the classifier when loaded, else the estimate.
        let frame_judge = move |f: &TactileFrame| -> StabilityVerdict {
            match classifier {
                Some(model) => model.judge(f, ipc::now_ns()),
                None => estimate.judge(f, ipc::now_ns()),
            }
            // The loop's own frames are valid; were one not, it is not stable.
            .unwrap_or(StabilityVerdict {
                header: f.header,
                stable: 0,
                confidently_unstable: 1,
                _pad: 0,
                score: f32::NAN,
                frame_sent_ns: f.header.sent_ns,
                frame_received_ns: 0,
            })
        };
        let mut judge = |f: &TactileFrame| {
            // The truth of this attempt, while the world is as its closure left it.
            truths.push(AttemptTruth {
                analysis: truth.analyse(f),
                object_pose: truth.scene().object_pose,
            });
            match self.judge {
                JudgeKind::Estimate | JudgeKind::Classifier => frame_judge(f),
                JudgeKind::Oracle => trial::Judge::judge(&mut oracle, f),
            }
        };
        let mut advisor = ServiceAdvisor {
            service: &self.service,
            query_us,
            local_ms,
        };
        let record = trial::run_in_process(trial_loop, &command, &mut judge, &mut advisor);
        Ok((record, truths))
    }

    pub(crate) fn trial(&self, item: &CatalogObject, error: PoseError, n: u32) -> Result<Trial> {
        let (mut query_us, mut local_geometry_ms) = (Vec::new(), Vec::new());
        let (with, truths) = self.run(
            item,
            error,
            2 * n + 1,
            true,
            &mut query_us,
            &mut local_geometry_ms,
        )?;
        let (without, _) = self.run(
            item,
            error,
            2 * n + 2,
            false,
            &mut Vec::new(),
            &mut Vec::new(),
        )?;
        // Residuals compare where the hand ended up, relative to the object, with where the
        // grasp puts it without pose error: the guarded approach absorbs an error along the
        // approach (the hand stops at contact), which planned poses would count as error.
        let grasp = item.grasp(None)?.to_pose()?;
        let reference = SimWorld::new(
            item.object.clone(),
            PoseError::default(),
            item.on_table,
            WorldSettings::default(),
        )
        .execute(&grasp.hand_in_object, grasp.spread)
        .map_or(grasp.hand_in_object, |o| o.hand_pose);
        let residual = |f: &TactileFrame, t: &AttemptTruth| {
            world::residual(
                &t.object_pose,
                &hand_pose_of(f),
                &reference,
                item.vertical_symmetry,
            )
        };
        let analyses: Vec<world::GraspAnalysis> = truths.iter().map(|t| t.analysis).collect();
        let first = with.attempts.first().zip(truths.first());
        let second = with.attempts.get(1).zip(truths.get(1));
        Ok(Trial {
            object: item.spec.clone(),
            pose_error: error,
            first_decision: first.map(|(a, _)| a.decision.name().to_string()),
            stable_before: analyses
                .first()
                .is_some_and(|a| a.force_closure && a.lift_ok && a.shake_ok),
            force_closure_before: analyses.first().is_some_and(|a| a.force_closure),
            force_closure_after_one: analyses.get(1).map(|a| a.force_closure),
            residual_before: first.map_or((f32::NAN, f32::NAN), |(a, t)| residual(&a.frame, t)),
            residual_after_one: second.map(|(a, t)| residual(&a.frame, t)),
            force_closure_within_cap: analyses.iter().any(|a| a.force_closure),
            adjustments: with.adjustments,
            score: with.score(),
            score_without_adjustment: without.score(),
            trace: with.trace(),
            trace_without_adjustment: without.trace(),
            query_us,
            local_geometry_ms,
        })
    }
}

/// The planner's command for a grasp at the object's nominal pose (what perception reports).
fn grasp_command(start: &TrialStart, grasp: &world::GraspPose) -> ipc::GraspCommand {
    let (t, r) = (
        grasp.hand_in_object.translation.vector,
        grasp.hand_in_object.rotation.quaternion(),
    );
    ipc::GraspCommand::planned(
        start.header,
        [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
        grasp.spread,
    )
}

fn hand_pose_of(f: &TactileFrame) -> nalgebra::Isometry3<f32> {
    let p = &f.hand_pose;
    nalgebra::Isometry3::from_parts(
        nalgebra::Translation3::new(p[0], p[1], p[2]),
        nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            p[3], p[4], p[5], p[6],
        )),
    )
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
    let items: Vec<CatalogObject> = match args.objects {
        ObjectSet::Primitives => {
            let db = ExperienceDb::open(&args.db)?;
            let objects_dir = world::default_objects_dir();
            (0..db.data().stable.len())
                .map(|s| load_object(&db.data().model_spec(s), &objects_dir))
                .collect::<Result<_, _>>()?
        }
        ObjectSet::Novel => novel_objects()?,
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
            PoseError {
                x_mm: rng.random_range(-30.0..=30.0),
                y_mm: rng.random_range(-30.0..=30.0),
                theta_deg: rng.random_range(-20.0..=20.0),
            }
        };
        let item = &items[t % items.len()];
        trials.push(evaluator.trial(item, error, t as u32)?);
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
            judge: JudgeKind,
            physics: PhysicsKind,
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
        };
        println!(
            "{}",
            serde_json::to_string_pretty(&Out {
                objects: set,
                judge: args.judge,
                physics: args.physics,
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
