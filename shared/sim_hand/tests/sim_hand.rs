//! The simulated hand behind the `Hand` trait: a good grasp scores 1, poor ones less, and the
//! score is the quasi-static analysis of the grasp it closed.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use sim_hand::SimHand;
use sim_world::{PoseError, WorldSettings};
use trial::{Hand, HandError};
use world::load_object;

/// Grasps `spec` with its default grasp: the hold outcome's score, and the truth's analysis.
fn trial(spec: &str, error: PoseError) -> (f32, world::GraspAnalysis, u32) {
    let item = load_object(spec, &world::default_objects_dir()).unwrap();
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let mut hand = SimHand::new(
        item.object.clone(),
        error,
        item.on_table,
        WorldSettings::default(),
    );
    hand.guarded_move(&grasp.hand_in_object, grasp.spread, 120.0)
        .unwrap();
    let felt = hand.close().unwrap();
    let analysis = hand.analysis().unwrap();
    let hold = hand.squeeze_lift_and_shake().unwrap();
    assert_eq!(hold.epsilon, Some(analysis.epsilon as f32));
    (hold.score(), analysis, felt.contact_count)
}

#[test]
fn scores_follow_the_grasp() {
    for spec in [
        "novel:mug",
        "novel:paint_bottle",
        "cylinder:diameter=60,height=150",
    ] {
        let (score, a, contacts) = trial(spec, PoseError::default());
        assert_eq!(score, 1.0, "{spec}");
        assert!(
            a.epsilon > 0.01 && contacts >= 4,
            "{spec}: {a:?}, {contacts}"
        );
    }
    let errors = [
        (30.0, 30.0, 20.0),
        (-30.0, 25.0, -15.0),
        (30.0, -10.0, 10.0),
        (0.0, 30.0, 0.0),
    ];
    let mut below_one = 0;
    for (x, y, t) in errors {
        let error = PoseError {
            x_mm: x,
            y_mm: y,
            theta_deg: t,
        };
        let (score, a, _) = trial("novel:mug", error);
        // The quasi-static score: 0 when the contacts cannot hold the weight through lift
        // and shake, 0.5 when they can without force closure, 1 with it.
        let want = match (a.lift_ok && a.shake_ok, a.force_closure) {
            (false, _) => 0.0,
            (true, false) => 0.5,
            (true, true) => 1.0,
        };
        assert_eq!(score, want, "{error}: {a:?}");
        below_one += (score < 1.0) as usize;
    }
    assert!(below_one >= 1, "every perturbed mug grasp scored 1");
}

#[test]
fn the_hand_refuses_what_it_cannot_do() {
    let item = load_object("novel:mug", &world::default_objects_dir()).unwrap();
    let mut hand = SimHand::new(
        item.object.clone(),
        PoseError::default(),
        true,
        WorldSettings::default(),
    );
    assert_eq!(hand.close().unwrap_err(), HandError::NotClosed);
    assert_eq!(
        hand.squeeze_lift_and_shake().unwrap_err(),
        HandError::NotClosed
    );
    // A goal inside the object, and no room to back off: blocked.
    let inside = nalgebra::Isometry3::translation(0.0, 0.0, 50.0);
    assert!(matches!(
        hand.guarded_move(&inside, 0.0, 10.0),
        Err(HandError::Blocked { .. })
    ));
}

#[test]
fn the_dynamic_hand_runs_the_trial_loop_the_same_way_twice() {
    // The pipeline's loop on the rapier world: a pose error the closure has to cope with,
    // the analytic estimate judging; two runs give the same record, attempt by attempt.
    let item = load_object("novel:mug", &world::default_objects_dir()).unwrap();
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let (t, r) = (
        grasp.hand_in_object.translation.vector,
        grasp.hand_in_object.rotation.quaternion(),
    );
    let run = || {
        let hand = SimHand::dynamic(
            item.object.clone(),
            PoseError {
                x_mm: 20.0,
                y_mm: -15.0,
                theta_deg: 10.0,
            },
            item.on_table,
            WorldSettings::default(),
            Default::default(),
            Default::default(),
        );
        let start = ipc::TrialStart {
            header: ipc::Header {
                trial: 3,
                ..Default::default()
            },
            object: 0,
            adjust: 0,
        };
        let command = ipc::GraspCommand::planned(
            start.header,
            [t.x, t.y, t.z, r.w, r.i, r.j, r.k],
            grasp.spread,
        );
        let estimate = stability::StabilityEstimate::default();
        trial::run_in_process(
            trial::TrialLoop::new(&start, hand, trial::LoopSettings::default()),
            &command,
            &mut |f: &ipc::TactileFrame| estimate.judge(f, 0).unwrap(),
            &mut |f: &ipc::TactileFrame, _: &ipc::StabilityVerdict| -> ipc::Adjustment {
                panic!("no adjustment in this trial: {:?}", f.header)
            },
        )
    };
    let (a, b) = (run(), run());
    assert_eq!(a, b);
    let hold = a.hold.unwrap();
    // Measured, not judged: the motion in the hand is known.
    assert!(hold.max_displacement_mm.unwrap().is_finite());
    assert!(hold.max_rotation_deg.unwrap().is_finite());
    assert_eq!(a.attempts.len(), 1);
    // Felt at touch, scored on the paper's criterion: where it moved is known, and the
    // closure's own push is traced.
    assert_eq!(
        a.attempts[0].frame.closure_phase,
        ipc::ClosurePhase::Touch as u32
    );
    let push = a.attempts[0].closure_motion.unwrap();
    assert!(push.push_mm.is_finite() && push.push_mm < 5.0, "{push:?}");
    let moved = hold.moved_during.unwrap();
    assert_eq!(
        moved == ipc::MotionPhase::Never,
        a.score() == 1.0,
        "{hold:?}"
    );
}
