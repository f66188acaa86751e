//! The simulated hand behind the `Hand` trait: a good grasp scores 1, poor ones less.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use hand_executor::{score, Hand, HandError, SimHand};
use world::{load_object, PoseError, WorldSettings};

fn trial(spec: &str, error: PoseError) -> (f32, usize) {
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
    let (lifted, shaken, firm) = (
        hand.lift().unwrap(),
        hand.shake().unwrap(),
        hand.held_firmly().unwrap(),
    );
    (score(lifted, shaken, firm), felt.tactile.contacts.len())
}

#[test]
fn scores_follow_the_grasp() {
    for spec in [
        "novel:mug",
        "novel:paint_bottle",
        "cylinder:diameter=60,height=150",
    ] {
        assert_eq!(trial(spec, PoseError::default()).0, 1.0, "{spec}");
    }
    let errors = [
        (30.0, 30.0, 20.0),
        (-30.0, 25.0, -15.0),
        (30.0, -10.0, 10.0),
        (0.0, 30.0, 0.0),
    ];
    let scores: Vec<f32> = errors
        .iter()
        .map(|&(x, y, t)| {
            trial(
                "novel:mug",
                PoseError {
                    x_mm: x,
                    y_mm: y,
                    theta_deg: t,
                },
            )
            .0
        })
        .collect();
    assert!(
        scores.iter().any(|&s| s < 1.0),
        "every perturbed mug grasp scored 1: {scores:?}"
    );
    assert!(scores.iter().all(|s| [0.0, 0.5, 1.0].contains(s)));
    assert_eq!(
        (
            score(true, true, true),
            score(true, true, false),
            score(true, false, true),
            score(false, true, true)
        ),
        (1.0, 0.5, 0.0, 0.0)
    );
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
    assert_eq!(hand.lift().unwrap_err(), HandError::NotClosed);
    // A goal inside the object, and no room to back off: blocked.
    let inside = nalgebra::Isometry3::translation(0.0, 0.0, 50.0);
    assert!(matches!(
        hand.guarded_move(&inside, 0.0, 10.0),
        Err(HandError::Blocked(_))
    ));
}
