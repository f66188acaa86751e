//! Whole trials in-process: perception, planner, hand executor (simulated hand), stability
//! and experience query driven by their plain structs, messages passed by hand; and the
//! shared trial loop with the oracle judge.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use experience_query::ExperienceQueryService;
use hand_executor::{Executor, Outgoing};
use ipc::{FailReason, Header, TrialReport, TrialSetup};
use sim_hand::{hold_outcome, SimHand};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use trial::{LoopSettings, TrialTrace};

const CONFIG: &str = include_str!("../../../tests/data/db-small-2d.toml");
const CYLINDER: &str = "cylinder:diameter=60,height=150";

/// The small test database, written once per test binary (into cargo's scratch folder for
/// tests, which `cargo clean` removes).
fn database() -> PathBuf {
    static PATH: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    PATH.get_or_init(|| {
        let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
        let data =
            experience_build::build(&config, CONFIG, 2, &experience_build::Progress::default())
                .unwrap();
        let path = Path::new(env!("CARGO_TARGET_TMPDIR")).join("hand-executor-trial-db.rkyv");
        experience::write_database(&data, &path).unwrap();
        path
    })
    .clone()
}

struct Pipeline {
    perception: perception::Perception,
    planner: grasp_planner::GraspPlanner,
    stability: stability::StabilityEstimate,
    query: ExperienceQueryService,
    executor: Executor<SimHand>,
}

fn pipeline(spec: &str, max_adjustments: u32) -> Pipeline {
    let db = experience::ExperienceDb::open(&database()).unwrap();
    let item = world::load_object(spec, &world::default_objects_dir()).unwrap();
    let (object, table) = (Arc::clone(&item.object), item.on_table);
    let make_hand = move |setup: &TrialSetup| {
        (setup.object == 0).then(|| {
            SimHand::new(
                Arc::clone(&object),
                sim_hand::pose_error_of(setup),
                table,
                Default::default(),
            )
        })
    };
    Pipeline {
        perception: perception::Perception::default(),
        planner: grasp_planner::GraspPlanner::from_objects(
            &[spec.to_string()],
            &world::default_objects_dir(),
        )
        .unwrap(),
        stability: stability::StabilityEstimate::default(),
        query: ExperienceQueryService::new(db, experience::query::QuerySettings::default()),
        executor: Executor::new(
            make_hand,
            LoopSettings {
                max_adjustments,
                ..Default::default()
            },
        ),
    }
}

fn setup(trial: u32, adjust: bool, error: [f32; 3]) -> TrialSetup {
    TrialSetup {
        header: Header {
            trial,
            ..Header::default()
        },
        object: 0,
        adjust: adjust as u32,
        pose_error: error,
        _reserved: 0,
    }
}

/// Runs one trial to its report, messages passed by hand as the processes would; also
/// returns the frames sent.
fn run(
    p: &mut Pipeline,
    trial: u32,
    adjust: bool,
    error: [f32; 3],
) -> (TrialReport, Vec<ipc::TactileFrame>) {
    let setup = setup(trial, adjust, error);
    assert!(p.executor.on_trial_setup(&setup).is_empty());
    let pose = p.perception.on_trial_start(&setup.start(), 0);
    let command = p.planner.on_pose(&pose, 0).unwrap();
    let mut out = p.executor.on_command(&command);
    let mut frames = Vec::new();
    for _ in 0..20 {
        match out.pop() {
            Some(Outgoing::Report(r)) => return (r, frames),
            Some(Outgoing::Frame(f)) => {
                frames.push(f);
                p.query.on_frame(&f).unwrap();
                let verdict = p.stability.judge(&f, 0).unwrap();
                out = p.executor.on_verdict(&verdict);
                if out.is_empty() {
                    let answer = p
                        .query
                        .on_verdict(&verdict, 0)
                        .unwrap()
                        .expect("an unstable verdict is answered");
                    out = p.executor.on_adjustment(&answer);
                }
            }
            Some(Outgoing::Exploration(e)) => {
                let answer = p.query.on_exploration(&e, 0).unwrap();
                out = p.executor.on_adjustment(&answer);
            }
            None => panic!("the executor went quiet"),
        }
    }
    panic!("no report after 20 steps");
}

/// The simulated truth's score of the grasp a frame was read from.
fn truth_score(spec: &str, error: [f32; 3], frame: &ipc::TactileFrame) -> f32 {
    let item = world::load_object(spec, &world::default_objects_dir()).unwrap();
    let hand = SimHand::new(
        item.object.clone(),
        sim_hand::pose_error_of(&setup(0, false, error)),
        item.on_table,
        Default::default(),
    );
    hold_outcome(&hand.oracle_judge().analyse(frame)).score()
}

#[test]
fn a_trial_without_adjustment_grasps_once_and_scores_the_grasp_it_felt() {
    let mut p = pipeline(CYLINDER, 3);
    for (trial, error) in [
        (1, [10.0, 0.0, 0.0]),
        (2, [-20.0, 15.0, 0.3]),
        (3, [0.0; 3]),
    ] {
        let (r, frames) = run(&mut p, trial, false, error);
        assert_eq!((r.header.trial, r.adjustments, frames.len()), (trial, 0, 1));
        assert_eq!(
            r.score,
            truth_score(CYLINDER, error, &frames[0]),
            "trial {trial}"
        );
        let trace = TrialTrace::of_report(&r);
        assert_eq!(trace.attempts.len(), 1);
        assert_eq!(trace.attempts[0].contacts, frames[0].contact_count);
        assert_eq!(trace.outcome.lifted, r.lifted == 1);
    }
    // Without error the grasp is the database's stable one: score 1.
    let (r, _) = run(&mut p, 4, false, [0.0, 0.0, 0.0]);
    assert_eq!(
        (r.score, r.lifted, r.reason()),
        (1.0, 1, Some(FailReason::None))
    );
}

#[test]
fn an_unstable_grasp_is_adjusted_within_the_cap() {
    let mut p = pipeline(CYLINDER, 2);
    let mut adjusted = 0;
    for (k, error) in [
        [10.0, -10.0, 0.17],
        [-10.0, 10.0, -0.17],
        [20.0, 0.0, 0.1],
        [0.0, 15.0, 0.0],
    ]
    .into_iter()
    .enumerate()
    {
        let (r, frames) = run(&mut p, 10 + k as u32, true, error);
        assert!(r.adjustments <= 2, "cap");
        assert_eq!(
            frames.len() as u32,
            r.adjustments + 1,
            "one frame per attempt"
        );
        assert_eq!(r.attempt_count as usize, frames.len());
        // The final score is the truth's score of the last grasp felt.
        assert_eq!(
            r.score,
            truth_score(CYLINDER, error, frames.last().unwrap())
        );
        adjusted += r.adjustments;
    }
    assert!(adjusted >= 1, "no trial was adjusted");
    // Messages of another trial are ignored.
    let stray = ipc::GraspCommand::planned(
        Header {
            trial: 99,
            ..Default::default()
        },
        [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        0.0,
    );
    assert!(p.executor.on_command(&stray).is_empty());
}

#[test]
fn the_executor_over_messages_runs_the_same_trial_as_the_loop_in_process() {
    let mut p = pipeline(CYLINDER, 3);
    for (k, error) in [[10.0, -10.0, 0.17], [20.0, 0.0, 0.1], [-25.0, 5.0, -0.3]]
        .into_iter()
        .enumerate()
    {
        let trial = 20 + k as u32;
        let (report, _) = run(&mut p, trial, true, error);
        let want =
            test_support::expected_trial(false, &database(), CYLINDER, error, true, 3, trial);
        assert_eq!(
            TrialTrace::of_report(&report).without_timings(),
            want.trace().without_timings(),
            "trial {trial}"
        );
    }
}

#[test]
fn an_unknown_object_is_reported_not_grasped() {
    let mut p = pipeline(CYLINDER, 2);
    let mut s = setup(5, true, [0.0; 3]);
    s.object = 3;
    let Some(Outgoing::Report(r)) = p.executor.on_trial_setup(&s).pop() else {
        panic!("a report")
    };
    assert_eq!((r.header.trial, r.score, r.attempt_count), (5, 0.0, 0));
    assert_eq!(r.reason(), Some(FailReason::UnknownObject));
}

#[test]
fn an_overdue_reply_gets_the_same_frame_again_then_the_trial_fails() {
    let mut p = pipeline(CYLINDER, 2);
    let setup = setup(7, true, [10.0, 0.0, 0.0]);
    p.executor.on_trial_setup(&setup);
    let command = p
        .planner
        .on_pose(&p.perception.on_trial_start(&setup.start(), 0), 0)
        .unwrap();
    let Some(Outgoing::Frame(first)) = p.executor.on_command(&command).pop() else {
        panic!("a frame")
    };
    // Not yet overdue: nothing.
    assert!(p
        .executor
        .on_tick(first.header.sent_ns + 1_000_000)
        .is_empty());
    let deadline = p.executor.settings.reply_deadline_ms * 1_000_000;
    let mut now = first.header.sent_ns;
    for retry in 1..=3 {
        now += deadline + 1;
        let Some(Outgoing::Frame(again)) = p.executor.on_tick(now).pop() else {
            panic!("retry {retry}: the frame again")
        };
        assert_eq!(
            (again.header.trial, again.header.attempt, again.header.seq),
            (7, 0, 0)
        );
        assert_eq!(again.contacts, first.contacts);
    }
    now += deadline + 1;
    let Some(Outgoing::Report(r)) = p.executor.on_tick(now).pop() else {
        panic!("a failed report")
    };
    assert_eq!(
        (r.header.trial, r.score, r.reason()),
        (7, 0.0, Some(FailReason::Timeout))
    );
    // A late verdict for the finished trial is ignored.
    let late = p.stability.judge(&first, 0).unwrap();
    assert!(p.executor.on_verdict(&late).is_empty());
}

#[test]
fn with_the_oracle_judge_adjustment_raises_the_mean_score() {
    // A fixed set of pose errors on the cylinder, each run with and without adjustment
    // through the shared loop; the truth judges, the small database advises.
    let service = ExperienceQueryService::new(
        experience::ExperienceDb::open(&database()).unwrap(),
        experience::query::QuerySettings::default(),
    );
    let item = world::load_object(CYLINDER, &world::default_objects_dir()).unwrap();
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let (t, r) = (
        grasp.hand_in_object.translation.vector,
        grasp.hand_in_object.rotation.quaternion(),
    );
    // Near the small database's grid points (x, y in -10..10 mm, theta +-10 deg), a little
    // off them, where it has similar experience.
    let errors: Vec<[f32; 3]> = [-10.0f32, 10.0]
        .into_iter()
        .flat_map(|x| [-10.0f32, 0.0, 10.0].map(|y| (x, y)))
        .flat_map(|(x, y)| [-0.17f32, 0.17].map(|t| [x + 1.0, y - 1.0, t]))
        .collect();
    let mut score = [0.0f32; 2];
    let mut adjusted = 0;
    for (k, error) in errors.iter().enumerate() {
        for adjust in [true, false] {
            let s = setup(k as u32, adjust, *error);
            let hand = SimHand::new(
                item.object.clone(),
                sim_hand::pose_error_of(&s),
                item.on_table,
                Default::default(),
            );
            let mut oracle = hand.oracle_judge();
            let command = ipc::GraspCommand::planned(
                s.header,
                [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
                grasp.spread,
            );
            let record = trial::run_in_process(
                trial::TrialLoop::new(
                    &s.start(),
                    hand,
                    LoopSettings {
                        max_adjustments: 3,
                        ..Default::default()
                    },
                ),
                &command,
                &mut oracle,
                &mut |f: &ipc::TactileFrame, v: &ipc::StabilityVerdict| {
                    service.advisor().adjustment_for(f, v, 0)
                },
            );
            score[!adjust as usize] += record.score() / errors.len() as f32;
            adjusted += record.adjustments;
        }
    }
    assert!(adjusted >= 2, "only {adjusted} adjustments in 12 trials");
    assert!(
        score[0] > score[1],
        "mean score with adjustment {} not above without {}",
        score[0],
        score[1]
    );
}
