//! Whole trials in-process: perception, planner, hand executor (simulated hand), stability
//! and experience query driven by their plain structs, messages passed by hand.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use experience_query::ExperienceQueryService;
use hand_executor::{Executor, ExecutorSettings, Outgoing, SimHand};
use ipc::{Header, TrialReport, TrialStart};
use std::path::Path;
use std::sync::Arc;

const CONFIG: &str = include_str!("../../../tests/data/db-small-2d.toml");

struct Pipeline {
    perception: perception::Perception,
    planner: grasp_planner::GraspPlanner,
    stability: stability::StabilityEstimate,
    query: ExperienceQueryService,
    executor: Executor<SimHand>,
}

fn pipeline(spec: &str, max_adjustments: u32) -> Pipeline {
    let config = config::DbConfig::parse(CONFIG, Path::new("test.toml")).unwrap();
    let data = experience::build(&config, CONFIG, 2, &experience::Progress::default()).unwrap();
    let path = std::env::temp_dir().join(format!(
        "tgrasp-trial-{}-{max_adjustments}.rkyv",
        std::process::id()
    ));
    experience::write_database(&data, &path).unwrap();
    let db = experience::ExperienceDb::open(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    let item = world::load_object(spec, &world::default_objects_dir()).unwrap();
    let (object, table) = (Arc::clone(&item.object), item.on_table);
    let make_hand = move |start: &TrialStart| {
        let [x, y, theta] = start.pose_error;
        let error = world::PoseError {
            x_mm: x,
            y_mm: y,
            theta_deg: theta.to_degrees(),
        };
        (start.object == 0)
            .then(|| SimHand::new(Arc::clone(&object), error, table, Default::default()))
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
            ExecutorSettings {
                max_adjustments,
                ..Default::default()
            },
        ),
    }
}

/// Runs one trial to its report; also returns the attempts' frames seen.
fn run(p: &mut Pipeline, trial: u32, adjust: bool, error: [f32; 3]) -> (TrialReport, usize) {
    let start = TrialStart {
        header: Header {
            trial,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: 0,
        },
        object: 0,
        adjust: adjust as u32,
        pose_error: error,
        _reserved: 0,
    };
    assert!(p.executor.on_trial_start(&start).is_empty());
    let pose = p.perception.on_trial_start(&start, 0);
    let command = p.planner.on_pose(&pose, 0).unwrap();
    let mut out = p.executor.on_command(&command);
    let mut frames = 0;
    for _ in 0..20 {
        match out.pop() {
            Some(Outgoing::Report(r)) => return (r, frames),
            Some(Outgoing::Frame(f)) => {
                frames += 1;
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
            None => panic!("the executor went quiet"),
        }
    }
    panic!("no report after 20 steps");
}

#[test]
fn a_trial_without_adjustment_grasps_once_and_reports() {
    let mut p = pipeline("cylinder:diameter=60,height=150", 3);
    let (r, frames) = run(&mut p, 1, false, [10.0, 0.0, 0.0]);
    assert_eq!((r.header.trial, r.adjustments, frames), (1, 0, 1));
    assert!([0.0, 0.5, 1.0].contains(&r.score));
    // Without error the grasp is the stable one: score 1.
    let (r, _) = run(&mut p, 2, false, [0.0, 0.0, 0.0]);
    assert_eq!((r.score, r.lifted, r.fail_reason), (1.0, 1, 0));
}

#[test]
fn an_unstable_grasp_is_adjusted_within_the_cap() {
    let mut p = pipeline("cylinder:diameter=60,height=150", 2);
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
        assert_eq!(frames as u32, r.adjustments + 1, "one frame per attempt");
        adjusted += r.adjustments;
    }
    assert!(adjusted >= 1, "no trial was adjusted");
    // Messages of another trial are ignored.
    let stray = ipc::GraspCommand {
        header: Header {
            trial: 99,
            ..Default::default()
        },
        hand_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
        spread: 0.0,
    };
    assert!(p.executor.on_command(&stray).is_empty());
}

#[test]
fn an_overdue_reply_gets_the_same_frame_again_then_the_trial_fails() {
    let mut p = pipeline("cylinder:diameter=60,height=150", 2);
    let start = TrialStart {
        header: Header {
            trial: 7,
            ..Default::default()
        },
        object: 0,
        adjust: 1,
        pose_error: [10.0, 0.0, 0.0],
        _reserved: 0,
    };
    p.executor.on_trial_start(&start);
    let command = p
        .planner
        .on_pose(&p.perception.on_trial_start(&start, 0), 0)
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
        (r.header.trial, r.score, r.fail_reason),
        (7, 0.0, hand_executor::executor::fail_reason::TIMEOUT)
    );
    // A late verdict for the finished trial is ignored.
    let late = p.stability.judge(&first, 0).unwrap();
    assert!(p.executor.on_verdict(&late).is_empty());
}
