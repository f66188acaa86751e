//! The dynamic trial in rapier: a firm power grasp holds, a fingertip pinch on a heavy box
//! does not, the closure to touch feels a light object without pushing it, the squeeze that
//! shoves it scores 0.5 (and so does a closure that shoves it), the frame is read where the
//! object is, and the same inputs give the same results bit for bit.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::Isometry3;
use sim_world::dynamics::{DynamicOutcome, DynamicWorld, DynamicsSettings, Phase, ScoreThresholds};
use sim_world::{GraspOutcome, PoseError, WorldSettings};
use std::sync::Arc;
use world::{load_object, GraspSpec, Object, Primitive};

fn cylinder(mass_kg: f32) -> Arc<Object> {
    let p = Primitive::Cylinder {
        diameter: 60.0,
        height: 150.0,
    };
    let mut object = Object::from_parts(&p.spec(), &[p.part()], Some(mass_kg)).unwrap();
    object.symmetric_about_vertical = true;
    Arc::new(object)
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

/// Approach, close to touch, squeeze, lift and shake (in a world with `settings`); also the
/// object's pose before and after the closure and what the hand felt.
fn trial_with(
    object: Arc<Object>,
    error: PoseError,
    table_blocks_hand: bool,
    grasp: &world::GraspPose,
    settings: DynamicsSettings,
    world_settings: WorldSettings,
) -> (Isometry3<f32>, Isometry3<f32>, GraspOutcome, DynamicOutcome) {
    let mut world = DynamicWorld::new(object, error, table_blocks_hand, world_settings, settings);
    world
        .guarded_move(&grasp.hand_in_object, grasp.spread, 120.0)
        .unwrap();
    let before = world.object_pose();
    let felt = world.close_to_touch();
    let after = world.object_pose();
    let outcome = world.squeeze_lift_and_shake(&ScoreThresholds::default());
    (before, after, felt, outcome)
}

fn trial(
    object: Arc<Object>,
    error: PoseError,
    table_blocks_hand: bool,
    grasp: &world::GraspPose,
) -> (Isometry3<f32>, Isometry3<f32>, GraspOutcome, DynamicOutcome) {
    trial_with(
        object,
        error,
        table_blocks_hand,
        grasp,
        DynamicsSettings::default(),
        WorldSettings::default(),
    )
}

/// The hand 30 mm off the cylinder's centre: one finger reaches it well before the others.
const OFF_CENTRE: PoseError = PoseError {
    x_mm: 30.0,
    y_mm: 0.0,
    theta_deg: 0.0,
};

/// The tactile cells of a finger (24 a finger, F1 first; the palm's from 72).
fn cells_on(felt: &GraspOutcome, finger: usize) -> usize {
    felt.tactile
        .contacts
        .iter()
        .filter(|c| c.cell / 24 == finger)
        .count()
}

#[test]
fn a_centred_power_grasp_on_a_300_g_cylinder_scores_1() {
    let (_, _, felt, out) = trial(cylinder(0.3), PoseError::default(), false, &side_grasp());
    assert_eq!(
        (out.score, out.lifted, out.dropped_at),
        (1.0, true, None),
        "{out:?}"
    );
    // From the squeeze on: the fingers draw it up to 3 mm against the palm, turn it little.
    assert!(
        out.max_displacement_mm < 4.0 && out.max_rotation_deg < 2.0,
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
fn closing_to_touch_moves_a_100_g_cylinder_less_than_2_mm_when_one_finger_touches_first() {
    let object = cylinder(0.1);
    let (before, after, felt, out) = trial(Arc::clone(&object), OFF_CENTRE, false, &side_grasp());
    let pushed = (after.translation.vector - before.translation.vector).norm();
    let turned = after.rotation.angle_to(&before.rotation).to_degrees();
    assert!(pushed < 2.0 && turned < 2.0, "{pushed} mm, {turned} deg");
    assert_eq!(out.closure.push_mm, pushed);
    // The squeeze from there does shove it: what the paper's 0.5 is for.
    assert!(out.max_displacement_mm > 5.0, "{out:?}");
    // Felt where it stands: the cells active are those the object touches there.
    let scene = world::Scene::new(object, after, false);
    let sim = world::HandSimulator::new(Default::default());
    let read = sim_world::sensing::read_tactile(
        &sim,
        &scene,
        &felt.hand_pose,
        &felt.joints,
        &Default::default(),
    );
    assert_eq!(read.active_cells(), felt.tactile.active_cells());
}

#[test]
fn the_touch_frame_has_contacts_on_every_touching_finger() {
    // The BH8's cells are on the fingertips and the palm: every fingertip that stopped on the
    // object reads it.
    use world::FingerStop::{TipOnly, Wrapped};
    for error in [PoseError::default(), OFF_CENTRE] {
        let (_, _, felt, _) = trial(cylinder(0.1), error, false, &side_grasp());
        let touching: Vec<usize> = (0..3)
            .filter(|&f| matches!(felt.finger_stops[f], TipOnly | Wrapped))
            .collect();
        assert!(!touching.is_empty(), "{:?}", felt.finger_stops);
        for f in touching {
            assert!(
                cells_on(&felt, f) > 0,
                "finger {f} stopped at {:?} with no active cell ({error})",
                felt.finger_stops[f]
            );
        }
    }
}

#[test]
fn a_squeeze_that_shoves_the_object_scores_half() {
    let (_, _, _, out) = trial(cylinder(0.1), OFF_CENTRE, false, &side_grasp());
    assert_eq!(
        (out.score, out.moved_during, out.dropped_at),
        (0.5, Some(Phase::Squeeze), None),
        "{out:?}"
    );
    // Centred, the same squeeze hardly moves it.
    let (_, _, _, centred) = trial(cylinder(0.1), PoseError::default(), false, &side_grasp());
    assert_eq!(
        (centred.score, centred.moved_during),
        (1.0, None),
        "{centred:?}"
    );
}

#[test]
fn a_closure_that_shoves_the_object_scores_half_even_if_it_then_holds() {
    // Pads that feel nothing and the full drive torque: the closure "to touch" goes on until
    // the drive stalls, and the first finger shoves the light cylinder along the table before
    // the others arrive (the old single-phase closure).
    let shoving = DynamicsSettings {
        touch_proximal_torque_nm: 1.8,
        touch_distal_torque_nm: 0.9,
        touch_closing_speed_rad_s: 1.5,
        ..DynamicsSettings::default()
    };
    let mut numb = WorldSettings::default();
    numb.tactile.active_distance_mm = -10.0;
    let (before, after, _, out) = trial_with(
        cylinder(0.05),
        OFF_CENTRE,
        false,
        &side_grasp(),
        shoving,
        numb,
    );
    let pushed = (after.translation.vector - before.translation.vector).norm();
    assert!(pushed > 5.0, "pushed only {pushed} mm");
    assert!(out.held_through_shake, "{out:?}");
    assert_eq!(
        (out.score, out.moved_during),
        (0.5, Some(Phase::Closure)),
        "{out:?}"
    );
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
    let bad = DynamicsSettings {
        touch_proximal_torque_nm: 0.0,
        ..DynamicsSettings::default()
    };
    assert_eq!(
        bad.validate().unwrap_err().field,
        "touch_proximal_torque_nm"
    );
    assert!(DynamicsSettings::default().validate().is_ok());
}
