//! The dynamic trial in rapier: a firm power grasp holds, a fingertip pinch on a heavy box
//! does not, closing fingers push a light object, the frame is read where the object went,
//! and the same inputs give the same results bit for bit.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::Isometry3;
use std::sync::Arc;
use world::dynamics::{DynamicOutcome, DynamicWorld, DynamicsSettings, Phase, ScoreThresholds};
use world::{load_object, GraspOutcome, GraspSpec, Object, PoseError, Primitive};

fn cylinder(mass_kg: f32) -> Arc<Object> {
    let p = Primitive::Cylinder {
        diameter: 60.0,
        height: 150.0,
    };
    Arc::new(Object::from_parts(&p.spec(), &[p.part()], Some(mass_kg)).unwrap())
}

fn side_grasp() -> world::GraspPose {
    load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )
    .unwrap()
    .grasp(None)
    .unwrap()
    .to_pose()
    .unwrap()
}

/// Approach, close, lift and shake; also the object's pose before and after the closure and
/// what the hand felt.
fn trial(
    object: Arc<Object>,
    error: PoseError,
    table_blocks_hand: bool,
    grasp: &world::GraspPose,
) -> (Isometry3<f32>, Isometry3<f32>, GraspOutcome, DynamicOutcome) {
    let mut world = DynamicWorld::new(
        object,
        error,
        table_blocks_hand,
        Default::default(),
        DynamicsSettings::default(),
    );
    world
        .guarded_move(&grasp.hand_in_object, grasp.spread, 120.0)
        .unwrap();
    let before = world.object_pose();
    let felt = world.close();
    let after = world.object_pose();
    let outcome = world.lift_and_shake(&ScoreThresholds::default());
    (before, after, felt, outcome)
}

#[test]
fn a_centred_power_grasp_on_a_300_g_cylinder_scores_1() {
    let (_, _, felt, out) = trial(cylinder(0.3), PoseError::default(), false, &side_grasp());
    assert_eq!(
        (out.score, out.lifted, out.dropped_at),
        (1.0, true, None),
        "{out:?}"
    );
    assert!(
        out.max_displacement_mm < 2.0 && out.max_rotation_deg < 2.0,
        "{out:?}"
    );
    // Palm and fingertips all felt it.
    assert!(
        felt.tactile.contacts.len() >= 20,
        "{}",
        felt.tactile.contacts.len()
    );
}

#[test]
fn a_heavy_box_pinched_by_the_fingertips_at_its_top_edge_drops() {
    // A 3 kg box, 80 x 80 x 200 mm; the hand comes down from above and stops 40 mm over the
    // top, so only the fingertips close on its upper edges.
    let p = Primitive::Box {
        width: 80.0,
        depth: 80.0,
        height: 200.0,
    };
    let heavy = Arc::new(Object::from_parts(&p.spec(), &[p.part()], Some(3.0)).unwrap());
    let grasp = GraspSpec {
        position_mm: [0.0, 0.0, 240.0],
        approach: [0.0, 0.0, -1.0],
        palm_y: [0.0, 1.0, 0.0],
        spread_deg: 0.0,
    }
    .to_pose()
    .unwrap();
    let (_, _, felt, out) = trial(heavy, PoseError::default(), true, &grasp);
    let palm_cells = felt
        .tactile
        .contacts
        .iter()
        .filter(|c| c.cell >= 72)
        .count();
    assert_eq!(palm_cells, 0, "only the fingertips touch");
    assert!(out.score < 1.0, "{out:?}");
    assert_eq!(out.dropped_at, Some(Phase::Lift), "{out:?}");
}

#[test]
fn closing_fingers_push_a_light_object_and_the_frame_is_read_where_it_went() {
    // 50 g, the hand arriving 25 mm off-centre: the first finger to touch pushes it along the
    // table before the others close.
    let error = PoseError {
        x_mm: 25.0,
        y_mm: 0.0,
        theta_deg: 0.0,
    };
    let object = cylinder(0.05);
    let (before, after, felt, _) = trial(Arc::clone(&object), error, false, &side_grasp());
    let pushed = (after.translation.vector - before.translation.vector).norm();
    assert!(pushed > 2.0, "pushed only {pushed} mm");
    // The active cells are those the object touches where it ended, not where it stood.
    let here = world::Scene::new(Arc::clone(&object), after, false);
    let there = world::Scene::new(object, before, false);
    let sim = world::HandSimulator::new(Default::default());
    let read = |scene: &world::Scene| {
        sim.read_tactile(scene, &felt.hand_pose, &felt.joints, &Default::default())
            .active_cells()
    };
    assert_eq!(read(&here), felt.tactile.active_cells());
    assert_ne!(read(&there), felt.tactile.active_cells());
}

#[test]
fn the_same_trial_twice_gives_the_same_results_bit_for_bit() {
    let error = PoseError {
        x_mm: 12.5,
        y_mm: -7.0,
        theta_deg: 9.0,
    };
    let run = || trial(cylinder(0.3), error, false, &side_grasp());
    let (a, b) = (run(), run());
    assert_eq!(a.0, b.0);
    assert_eq!(a.1, b.1);
    assert_eq!(a.2, b.2);
    assert_eq!(a.3, b.3);
}

#[test]
fn bad_settings_are_named() {
    let bad = DynamicsSettings {
        dt_s: 0.5,
        ..DynamicsSettings::default()
    };
    let e = bad.validate().unwrap_err();
    assert_eq!(e.field, "dt_s");
    assert!(e.to_string().starts_with("dt_s = 0.5"), "{e}");
    let bad = ScoreThresholds {
        dropped_displacement_mm: 1.0,
        ..ScoreThresholds::default()
    };
    assert_eq!(bad.validate().unwrap_err().field, "dropped_displacement_mm");
    assert!(DynamicsSettings::default().validate().is_ok());
}
