//! The trial loop on a scripted hand: every path through it (judged stable, adjusted,
//! cap reached, adjustment off, no similar experience, blocked, overdue replies), the
//! goals it sends the hand, and the trace it leaves.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

mod common;

use common::{
    answer, command, exploration_of, frame_of, local_answer, record_of, settings, start, verdict,
    ScriptedHand,
};
use ipc::{Adjustment, AttemptDecision, Decision, FailReason, GraspCommand, MotionPhase};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use trial::{HoldOutcome, LoopSettings, Step, TrialLoop};

#[test]
fn a_grasp_judged_stable_is_lifted_at_once() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f = frame_of(t.on_command(&command(), 5));
    assert_eq!(
        (
            f.header.trial,
            f.header.attempt,
            f.header.seq,
            f.header.sent_ns
        ),
        (4, 0, 0, 5)
    );
    let r = record_of(t.on_verdict(&verdict(&f, true)));
    assert_eq!(
        (r.trial, r.object, r.adjust, r.adjustments),
        (4, 2, true, 0)
    );
    assert_eq!((r.score(), r.reason), (1.0, FailReason::None));
    assert_eq!(r.attempts.len(), 1);
    let a = &r.attempts[0];
    assert_eq!(
        (a.stable, a.score, a.decision, a.nearest_distance),
        (Some(true), Some(0.3), AttemptDecision::JudgedStable, None)
    );
}

#[test]
fn an_unstable_grasp_is_adjusted_by_the_answer_then_lifted() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    assert_eq!(t.on_verdict(&verdict(&f0, false)), Step::Wait);
    let f1 = frame_of(t.on_adjustment(&answer(&f0, Decision::Adjust), 0));
    assert_eq!((f1.header.attempt, f1.header.seq), (1, 1));
    let r = record_of(t.on_verdict(&verdict(&f1, true)));
    assert_eq!((r.adjustments, r.score()), (1, 1.0));
    let decisions: Vec<_> = r.attempts.iter().map(|a| a.decision).collect();
    assert_eq!(
        decisions,
        [AttemptDecision::Adjust, AttemptDecision::JudgedStable]
    );
    assert_eq!(r.attempts[0].nearest_distance, Some(17.5));
    assert_eq!(r.attempts[0].nearest_experience, Some(12.5));
    assert_eq!(
        r.attempts[0].adjustment.unwrap().position_mm,
        [10.0, 0.0, 0.0]
    );
    assert_eq!((r.attempts[0].contacts(), r.attempts[1].contacts()), (0, 1));
}

#[test]
fn the_hand_squeezes_only_when_the_loop_leaves_to_lift() {
    const TOUCH: [&str; 2] = ["move", "close"];
    const ADJUSTED: [&str; 5] = ["move", "close", "open", "move", "close"];
    // Unstable and waiting for the answer: felt, not squeezed.
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(1));
    let f0 = frame_of(t.on_command(&command(), 0));
    assert_eq!(t.on_verdict(&verdict(&f0, false)), Step::Wait);
    assert_eq!(t.hand().log, TOUCH);
    // An adjustment opens from touch; only the cap, reached on the next frame, squeezes.
    let f1 = frame_of(t.on_adjustment(&answer(&f0, Decision::Adjust), 0));
    assert_eq!(t.hand().log, ADJUSTED);
    let r = record_of(t.on_verdict(&verdict(&f1, false)));
    assert_eq!(r.attempts[1].decision, AttemptDecision::CapReached);
    assert_eq!(t.hand().log, [&ADJUSTED[..], &["squeeze"]].concat());
    // Each attempt keeps how far its own closure moved the object.
    let pushes: Vec<_> = r
        .attempts
        .iter()
        .map(|a| a.closure_motion.unwrap().push_mm)
        .collect();
    assert_eq!(pushes, [1.0, 2.0]);
    let json = r.trace();
    assert_eq!(json.attempts[1].closure_push_mm, Some(2.0));
    assert_eq!(json.outcome.moved_during, None, "it never moved");

    // Every other way out of the loop: one squeeze, after the last closure.
    let lifted_after = |adjust: bool, stable: bool, answer_with: Option<Decision>| {
        let mut t = TrialLoop::new(&start(adjust), ScriptedHand::default(), settings(3));
        let f = frame_of(t.on_command(&command(), 0));
        let mut step = t.on_verdict(&verdict(&f, stable));
        if let Some(d) = answer_with {
            assert_eq!(t.hand().log, TOUCH);
            step = t.on_adjustment(&answer(&f, d), 0);
        }
        let r = record_of(step);
        (r.attempts[0].decision, t.hand().log.clone())
    };
    for (adjust, stable, answer_with, decision) in [
        (true, true, None, AttemptDecision::JudgedStable),
        (false, false, None, AttemptDecision::AdjustmentOff),
        (
            true,
            false,
            Some(Decision::CloseEnough),
            AttemptDecision::CloseEnough,
        ),
        (
            true,
            false,
            Some(Decision::NoSimilarExperience),
            AttemptDecision::NoSimilarExperience,
        ),
    ] {
        assert_eq!(
            lifted_after(adjust, stable, answer_with),
            (decision, vec!["move", "close", "squeeze"])
        );
    }
}

#[test]
fn the_adjusted_goal_is_the_planned_pose_moved_in_the_hand_frame() {
    // The loop's hand is moved into it; a second loop with the same script shows the goals.
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f0, false));
    t.on_adjustment(&answer(&f0, Decision::Adjust), 0);
    let goals = &t.hand().goals;
    assert_eq!(goals.len(), 2);
    let planned = Isometry3::from_parts(
        Translation3::new(0.0, -100.0, 80.0),
        UnitQuaternion::identity(),
    );
    let motion = Isometry3::from_parts(
        Translation3::new(10.0, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1),
    );
    let want = planned * motion;
    assert!((goals[1].0.translation.vector - want.translation.vector).norm() < 1e-4);
    assert!(goals[1].0.rotation.angle_to(&want.rotation) < 1e-5);
    // Spread 0.2 + 0.05; approach back-offs: 120 mm first, then the paper's 50 mm.
    assert!((goals[1].1 - 0.25).abs() < 1e-6);
    assert_eq!((goals[0].2, goals[1].2), (120.0, 50.0));
    assert_eq!(t.hand().opened, 1);
}

#[test]
fn the_cap_ends_the_adjustments() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(2));
    let mut f = frame_of(t.on_command(&command(), 0));
    let mut step = Step::Wait;
    for _ in 0..10 {
        step = t.on_verdict(&verdict(&f, false));
        if matches!(step, Step::Done(_)) {
            break;
        }
        f = frame_of(t.on_adjustment(&answer(&f, Decision::Adjust), 0));
    }
    let r = record_of(step);
    assert_eq!((r.adjustments, r.attempts.len()), (2, 3));
    assert_eq!(r.attempts[2].decision, AttemptDecision::CapReached);
    assert_eq!(r.attempts[2].nearest_distance, None, "not queried");
    assert_eq!(r.score(), 1.0, "lifted as it was; the hand held");
}

#[test]
fn without_adjustment_an_unstable_grasp_is_lifted_unasked() {
    let mut t = TrialLoop::new(&start(false), ScriptedHand::default(), settings(3));
    let f = frame_of(t.on_command(&command(), 0));
    let r = record_of(t.on_verdict(&verdict(&f, false)));
    assert_eq!(r.attempts[0].decision, AttemptDecision::AdjustmentOff);
    assert_eq!((r.adjustments, r.adjust), (0, false));
}

#[test]
fn close_enough_and_no_similar_experience_lift_as_it_is() {
    for decision in [Decision::CloseEnough, Decision::NoSimilarExperience] {
        let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
        let f = frame_of(t.on_command(&command(), 0));
        t.on_verdict(&verdict(&f, false));
        let r = record_of(t.on_adjustment(&answer(&f, decision), 0));
        assert_eq!(r.attempts[0].decision, AttemptDecision::from(decision));
        assert_eq!(r.attempts[0].adjustment, None);
        assert_eq!((r.adjustments, r.score()), (0, 1.0));
    }
}

#[test]
fn a_blocked_approach_ends_the_trial_unlifted() {
    let hand = ScriptedHand {
        blocked_moves: vec![0],
        ..ScriptedHand::default()
    };
    let mut t = TrialLoop::new(&start(true), hand, settings(3));
    let r = record_of(t.on_command(&command(), 0));
    assert_eq!(
        (r.reason, r.score(), r.attempts.len(), r.hold),
        (FailReason::ApproachBlocked, 0.0, 0, None)
    );
    // The adjusted approach blocked 50 mm out and again from the first approach's 120 mm.
    let hand = ScriptedHand {
        blocked_moves: vec![1, 2],
        ..ScriptedHand::default()
    };
    let mut t = TrialLoop::new(&start(true), hand, settings(3));
    let f = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f, false));
    let r = record_of(t.on_adjustment(&answer(&f, Decision::Adjust), 0));
    assert_eq!(
        (r.reason, r.adjustments),
        (FailReason::AdjustmentBlocked, 1)
    );
    assert_eq!(t.hand().lifted, 0);
}

#[test]
fn no_grasp_found_ends_the_trial_at_once_with_its_reason_and_score_0() {
    // Before, the planner dropped the estimate and the trial waited for a command until
    // the runner gave up (no_report after 120 s, again on every resume).
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let r = record_of(t.on_command(&GraspCommand::no_grasp_found(command().header), 0));
    assert_eq!(
        (r.reason, r.score(), r.attempts.len(), r.hold),
        (FailReason::NoGraspFound, 0.0, 0, None)
    );
    assert_eq!((t.hand().lifted, t.hand().goals.len()), (0, 0));
    assert_eq!(
        r.to_report(0).reason(),
        Some(FailReason::NoGraspFound),
        "the report names it"
    );
}

#[test]
fn an_adjusted_approach_that_cannot_start_50_mm_out_starts_further_back() {
    let hand = ScriptedHand {
        blocked_moves: vec![1],
        ..ScriptedHand::default()
    };
    let mut t = TrialLoop::new(&start(true), hand, settings(3));
    let f = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f, false));
    let f1 = frame_of(t.on_adjustment(&answer(&f, Decision::Adjust), 0));
    assert_eq!(f1.header.attempt, 1);
    let backoffs: Vec<f32> = t.hand().goals.iter().map(|g| g.2).collect();
    assert_eq!(backoffs, [120.0, 50.0, 120.0]);
    // Both tries aimed at the same adjusted goal.
    let goals = &t.hand().goals;
    assert_eq!(goals[1].0, goals[2].0);
}

#[test]
fn messages_for_another_trial_attempt_or_state_are_ignored() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let mut stray = command();
    stray.header.trial = 99;
    assert_eq!(t.on_command(&stray, 0), Step::Wait);
    let f = frame_of(t.on_command(&command(), 0));
    // A second command for the same trial is not a new grasp.
    assert_eq!(t.on_command(&command(), 0), Step::Wait);
    // An answer before the verdict, and a verdict for another attempt.
    assert_eq!(
        t.on_adjustment(&answer(&f, Decision::Adjust), 0),
        Step::Wait
    );
    let mut other = verdict(&f, true);
    other.header.attempt = 1;
    assert_eq!(t.on_verdict(&other), Step::Wait);
    // A non-unit quaternion is not applied.
    t.on_verdict(&verdict(&f, false));
    let mut bad = answer(&f, Decision::Adjust);
    bad.orientation = [2.0, 0.0, 0.0, 0.0];
    assert_eq!(t.on_adjustment(&bad, 0), Step::Wait);
    assert_eq!(t.hand().goals.len(), 1);
}

#[test]
fn an_overdue_reply_gets_the_same_frame_again_then_the_trial_times_out() {
    let s = settings(3);
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), s);
    let first = frame_of(t.on_command(&command(), 1_000));
    let deadline = s.reply_deadline_ms * 1_000_000;
    assert_eq!(t.on_tick(1_000 + deadline - 1), Step::Wait);
    let mut now = 1_000;
    for retry in 1..=s.max_retries as u64 {
        now += deadline;
        let again = frame_of(t.on_tick(now));
        assert_eq!(
            (again.header.attempt, again.header.seq, again.header.sent_ns),
            (0, 0, 1_000 + retry * deadline)
        );
        assert_eq!(again.contact_count, first.contact_count);
    }
    let r = record_of(t.on_tick(now + deadline));
    assert_eq!((r.reason, r.score()), (FailReason::Timeout, 0.0));
    assert_eq!(r.attempts[0].decision, AttemptDecision::NoAnswer);
}

#[test]
fn the_report_carries_the_trace_and_reads_back_as_json() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f0, false));
    let f1 = frame_of(t.on_adjustment(&answer(&f0, Decision::Adjust), 0));
    let r = record_of(t.on_verdict(&verdict(&f1, true)));
    let report = r.to_report(77);
    assert_eq!(
        (
            report.header.trial,
            report.header.sent_ns,
            report.attempt_count
        ),
        (4, 77, 2)
    );
    assert_eq!((report.force_closure, report.epsilon), (1, 0.2));
    let trace = trial::TrialTrace::of_report(&report);
    assert_eq!(trace, r.trace());
    let json = serde_json::to_value(&trace).unwrap();
    assert_eq!(json["attempts"][0]["decision"], "adjust");
    assert_eq!(json["attempts"][0]["stable"], false);
    assert_eq!(json["attempts"][0]["adjustment"]["position_mm"][0], 10.0);
    assert_eq!(json["attempts"][1]["decision"], "judged_stable");
    assert!(json["attempts"][1]["nearest_distance"].is_null());
    assert_eq!(json["attempts"][0]["nearest_experience"], 12.5);
    assert!(json["attempts"][1]["adjustment"].is_null());
    assert_eq!(json["attempts"][1]["contacts"], 1);
    assert_eq!(json["outcome"]["epsilon"], 0.2f32 as f64);
    assert!(json["outcome"]["reason"].is_null());
    let back: trial::TrialTrace = serde_json::from_value(json).unwrap();
    assert_eq!(back, trace);
}

#[test]
fn scores_and_reasons_follow_how_the_object_held() {
    let hold = |lifted, held, moved, force_closure, measured: Option<f32>| HoldOutcome {
        lifted,
        held_through_shake: held,
        moved_in_hand: moved,
        force_closure,
        epsilon: None,
        max_displacement_mm: measured,
        max_rotation_deg: measured,
        moved_during: measured.map(|_| MotionPhase::Never),
        dropped_at: MotionPhase::Never,
    };
    let cases = [
        (
            hold(false, false, false, Some(true), None),
            0.0,
            FailReason::DroppedOnLift,
        ),
        (
            hold(true, false, false, Some(true), Some(60.0)),
            0.0,
            FailReason::DroppedOnShake,
        ),
        // Judged, not measured: the quasi-static stand-in for moving in the hand.
        (
            hold(true, true, true, Some(false), None),
            0.5,
            FailReason::NotForceClosure,
        ),
        // Measured: it moved, whatever the analysis says.
        (
            hold(true, true, true, Some(false), Some(8.0)),
            0.5,
            FailReason::MovedInHand,
        ),
        (
            hold(true, true, true, None, None),
            0.5,
            FailReason::MovedInHand,
        ),
        (
            hold(true, true, false, Some(true), Some(1.0)),
            1.0,
            FailReason::None,
        ),
    ];
    for (h, score, reason) in cases {
        assert_eq!((h.score(), h.reason()), (score, reason), "{h:?}");
    }
}

#[test]
fn settings_out_of_range_are_refused() {
    assert!(settings(7).validate().is_ok());
    let e = settings(8).validate().unwrap_err();
    assert_eq!(
        e.to_string(),
        "max_adjustments = 8: at most 7 (a trial report traces 8 attempts)"
    );
    let bad = LoopSettings {
        adjustment_backoff_mm: f32::NAN,
        ..LoopSettings::default()
    };
    assert!(bad.validate().is_err());
}

#[test]
fn far_from_experience_the_hand_explores_then_takes_the_local_plan() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f0, false));
    let e = exploration_of(t.on_adjustment(&answer(&f0, Decision::Explore), 0));
    // The pattern's moves, each a guarded move and a touch; the explored frame's header.
    let moves = trial::exploration::ExplorationPattern::default()
        .moves
        .len();
    assert_eq!(e.moves as usize, moves);
    assert_eq!((e.header.trial, e.header.attempt), (4, 0));
    // The scripted hand feels cells 0.. at z = 1 mm of the hand frame: every point that
    // reads at least half (the scripted readings are 0) is left out.
    assert_eq!(e.point_count, 0);
    // The hand frame is the command's goal: gravity is -z of the world in it.
    assert_eq!(e.gravity, [0.0, 0.0, -1.0]);
    let f1 = frame_of(t.on_adjustment(&local_answer(&e), 0));
    assert_eq!(f1.header.attempt, 1);
    let r = record_of(t.on_verdict(&verdict(&f1, true)));
    assert_eq!(r.adjustments, 1);
    let a0 = &r.attempts[0];
    assert_eq!(a0.decision, AttemptDecision::LocalGeometry);
    let local = a0.local_geometry.as_ref().unwrap();
    assert_eq!(local.exploration_moves as usize, moves);
    assert_eq!(local.patch_residuals_mm, vec![0.2, 0.3]);
    assert!(local.time_ms >= 40.0, "{}", local.time_ms);
    assert_eq!(a0.adjustment.unwrap().position_mm, [0.0, 20.0, 0.0]);
    // The trace's JSON says the same.
    let json = r.trace();
    assert_eq!(json.attempts[0].decision, "local_geometry");
    assert_eq!(
        json.attempts[0]
            .local_geometry
            .as_ref()
            .unwrap()
            .patch_residuals_mm,
        vec![0.2, 0.3]
    );
}

#[test]
fn with_no_local_plan_the_grasp_is_made_again_and_lifted() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f0, false));
    let e = exploration_of(t.on_adjustment(&answer(&f0, Decision::Explore), 0));
    // Fitting and planning take longer than a query: not overdue after the query's deadline.
    assert_eq!(
        t.on_tick(LoopSettings::default().reply_deadline_ms * 1_000_000),
        Step::Wait
    );
    // An overdue answer gets the same exploration again, not a new one.
    let again =
        exploration_of(t.on_tick(LoopSettings::default().local_reply_deadline_ms * 1_000_000));
    assert_eq!((again.header.trial, again.moves), (e.header.trial, e.moves));
    let r = record_of(t.on_adjustment(&Adjustment::no_local_plan(&e), 0));
    assert_eq!(
        (r.adjustments, r.score(), r.reason),
        (0, 1.0, FailReason::None)
    );
    assert_eq!(r.attempts.len(), 1);
    assert_eq!(r.attempts[0].decision, AttemptDecision::NoLocalPlan);
    assert_eq!(trial::Ending::of(&r.trace()), trial::Ending::NoLocalPlan);
}

#[test]
fn a_trial_explores_once() {
    let mut t = TrialLoop::new(&start(true), ScriptedHand::default(), settings(3));
    let f0 = frame_of(t.on_command(&command(), 0));
    t.on_verdict(&verdict(&f0, false));
    let e = exploration_of(t.on_adjustment(&answer(&f0, Decision::Explore), 0));
    let f1 = frame_of(t.on_adjustment(&local_answer(&e), 0));
    t.on_verdict(&verdict(&f1, false));
    // Asked to explore again: the planned grasp is lifted as it is.
    let r = record_of(t.on_adjustment(&answer(&f1, Decision::Explore), 0));
    let decisions: Vec<_> = r.attempts.iter().map(|a| a.decision).collect();
    assert_eq!(
        decisions,
        [
            AttemptDecision::LocalGeometry,
            AttemptDecision::NoSimilarExperience
        ]
    );
    assert_eq!((r.adjustments, r.score()), (1, 1.0));
}
