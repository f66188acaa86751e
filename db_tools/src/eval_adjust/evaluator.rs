//! One pose error's story: the trial loop run with and without adjustment on the simulated
//! hand, the truth of every attempt beside it.

use advice::ExperienceAdvisor;
use anyhow::{Context, Result};
use experience::ExperienceDb;
use ipc::{Header, StabilityVerdict, TactileFrame, TrialStart};
use serde::Serialize;
use sim_hand::SimHand;
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::time::Instant;
use trial::{LoopSettings, TrialLoop, TrialRecord};
use world::CatalogObject;

use super::{JudgeKind, PhysicsKind, Switch};
use crate::query::QueryFlags;

/// An advisor's answers, each timed: Algorithm 1 on frames, the local-geometry path on
/// explorations.
struct Timed<'a, A> {
    advisor: A,
    query_us: &'a mut Vec<f64>,
    local_ms: &'a mut Vec<f64>,
}

impl<A: trial::Advisor> trial::Advisor for Timed<'_, A> {
    fn advise(&mut self, frame: &TactileFrame, verdict: &StabilityVerdict) -> ipc::Adjustment {
        let started = Instant::now();
        let answer = self.advisor.advise(frame, verdict);
        self.query_us.push(started.elapsed().as_secs_f64() * 1e6);
        answer
    }

    fn explored(&mut self, exploration: &ipc::ExplorationResult) -> ipc::Adjustment {
        let started = Instant::now();
        let answer = self.advisor.explored(exploration);
        self.local_ms.push(started.elapsed().as_secs_f64() * 1e3);
        answer
    }
}

/// One pose error's story, with and without adjustment.
#[derive(Serialize, Clone, Debug)]
pub struct Trial {
    pub object: String,
    pub pose_error: PoseError,
    /// The first attempt's decision (with adjustment on).
    pub first_decision: Option<String>,
    /// The simulated truth of the first grasp: force closure and holds through lift and shake.
    pub stable_before: bool,
    pub force_closure_before: bool,
    pub force_closure_after_one: Option<bool>,
    pub residual_before: (f32, f32),
    pub residual_after_one: Option<(f32, f32)>,
    /// Some attempt of the adjusted trial was in force closure.
    pub force_closure_within_cap: bool,
    pub adjustments: u32,
    pub score: f32,
    pub score_without_adjustment: f32,
    /// The adjusted trial's trace and the unadjusted one's.
    pub trace: trial::TrialTrace,
    pub trace_without_adjustment: trial::TrialTrace,
    pub query_us: Vec<f64>,
    /// Fitting and planning on local geometry, ms, each time the path was taken.
    pub local_geometry_ms: Vec<f64>,
}

/// What eval-adjust holds for every trial: the advisor, the estimate, the settings.
// No Debug: it holds the mapped database and the classifier, nothing worth printing.
#[allow(missing_debug_implementations)]
pub struct Evaluator {
    advisor: ExperienceAdvisor,
    estimate: stability::StabilityEstimate,
    /// Loaded for `--judge classifier` only.
    classifier: Option<stability::StabilityModel>,
    judge: JudgeKind,
    physics: PhysicsKind,
    settings: LoopSettings,
    /// The dynamic world's figures (the sweep varies the hand's friction).
    pub(crate) dynamics: sim_world::dynamics::DynamicsSettings,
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
    pub fn new(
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
            advisor: ExperienceAdvisor::new(db, query.settings()?)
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
        let mut advisor = Timed {
            advisor: &self.advisor,
            query_us,
            local_ms,
        };
        let record = trial::run_in_process(trial_loop, &command, &mut judge, &mut advisor);
        Ok((record, truths))
    }

    pub fn trial(&self, item: &CatalogObject, error: PoseError, n: u32) -> Result<Trial> {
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
        let reference = SimWorld::of_item(item, PoseError::default())
            .execute(&grasp.hand_in_object, grasp.spread)
            .map_or(grasp.hand_in_object, |o| o.hand_pose);
        let residual = |f: &TactileFrame, t: &AttemptTruth| {
            sim_world::residual(
                &t.object_pose,
                &hand::pose_from_array(&f.hand_pose),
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
