//! Exploring the local geometry with the simulated hand, and fitting the paper's quadratic
//! patches to what the pads felt: a cylinder's side comes out with its curvature, a box's
//! face flat. Planning on the patches: an explored grasp that holds is kept unless a plan
//! is clearly better, and a plan is taken only if it holds under the patches' uncertainty.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use advice::patches::{
    fitted_patches, plan_on_patches, under_uncertainty, LocalGeometryError, LocalGeometrySettings,
    PatchTarget, PATCH_UNCERTAINTY,
};
use ipc::{ExplorationResult, Header};
use local_geometry::{fit_patches, ContactPoint, FitSettings, Patch, RegionSettings};
use sim_hand::SimHand;
use sim_world::{PoseError, WorldSettings};
use trial::exploration::{explore, ExplorationPattern};
use trial::Hand;
use world::load_object;

/// Grasps `spec` with `grasp` under `error`, explores with the default pattern: what the
/// pads felt, as the executor sends it to the experience query.
fn exploration(spec: &str, grasp: &str, error: PoseError) -> ExplorationResult {
    let item = load_object(spec, &world::default_objects_dir()).unwrap();
    let hand = SimHand::new(
        item.object.clone(),
        error,
        item.on_table,
        WorldSettings::default(),
    );
    explore_with(hand, &item, grasp)
}

/// The same in the dynamic world, where closing to touch stops each finger at its first
/// light contact.
fn dynamic_exploration(spec: &str, grasp: &str, error: PoseError) -> ExplorationResult {
    let item = load_object(spec, &world::default_objects_dir()).unwrap();
    let hand = SimHand::dynamic(
        item.object.clone(),
        error,
        item.on_table,
        WorldSettings::default(),
        Default::default(),
        Default::default(),
    );
    explore_with(hand, &item, grasp)
}

fn explore_with(mut hand: SimHand, item: &world::CatalogObject, grasp: &str) -> ExplorationResult {
    let g = item.grasp(Some(grasp)).unwrap().to_pose().unwrap();
    hand.guarded_move(&g.hand_in_object, g.spread, 120.0)
        .unwrap();
    hand.close().unwrap();
    let found = explore(
        &mut hand,
        &g.hand_in_object,
        &g.hand_in_object,
        g.spread,
        &ExplorationPattern::default(),
    )
    .unwrap();
    assert_eq!(found.moves, ExplorationPattern::default().moves.len());
    found.to_message(
        Header::default(),
        g.spread,
        &g.hand_in_object,
        item.on_table,
    )
}

/// Grasps `spec` with `grasp`, explores with the default pattern, fits: the patches.
fn explored_patches(spec: &str, grasp: &str) -> Vec<Patch> {
    let found = exploration(spec, grasp, PoseError::default());
    let (positions, normals, pads) = found.felt();
    let points: Vec<ContactPoint> = positions
        .iter()
        .zip(normals)
        .zip(pads)
        .map(|((p, n), &pad)| ContactPoint {
            position: (*p).into(),
            pad_normal: (*n).into(),
            pad,
        })
        .collect();
    let (patches, _) = fit_patches(&points, &RegionSettings::default(), &FitSettings::default());
    patches
}

/// The fingertips' patches (the palm's flat pad touches a convex side along one line only).
fn fingertip_patches(patches: &[Patch]) -> Vec<&Patch> {
    patches.iter().filter(|p| !p.pads.contains(&3)).collect()
}

#[test]
fn a_cylinder_side_has_the_curvature_of_its_diameter() {
    for diameter in [40.0f64, 60.0, 80.0, 100.0] {
        let spec = format!("cylinder:diameter={diameter},height=150");
        let patches = explored_patches(&spec, "side");
        let tips = fingertip_patches(&patches);
        assert!(!tips.is_empty(), "{spec}: no fingertip patch");
        let expected = 2.0 / diameter;
        for p in tips {
            let (k1, k2) = p.principal_curvatures();
            // Convex seen from outside: negative; the other direction is the axis, flat.
            assert!(
                (k1.abs() - expected).abs() <= 0.10 * expected,
                "{spec}: curvature {k1:.4} /mm, expected {expected:.4} within 10% (pads {:?})",
                p.pads
            );
            assert!(k1 < 0.0 && k2.abs() < 0.25 * expected, "{spec}: {k1} {k2}");
            assert!(p.residual_mm < 0.5, "{spec}: residual {}", p.residual_mm);
        }
    }
}

#[test]
fn a_light_touch_in_the_dynamic_world_is_felt_and_fitted() {
    // Closing to touch stops each finger at a reading of 0.1 to 0.35 (the surface 0.65 to
    // 0.9 mm from the cells): those cells are what the exploration has to fit. The tea box
    // off its expected pose: F1 and F2 on one face, each its own flat patch.
    let error = PoseError {
        x_mm: -20.0,
        y_mm: -14.0,
        theta_deg: 8.0,
    };
    let found = dynamic_exploration("novel:box", "default", error);
    let (_, _, pads) = found.felt();
    for pad in [0u8, 1] {
        let felt = pads.iter().filter(|&&p| p == pad).count();
        assert!(felt >= 20, "pad {pad}: {felt} points felt");
    }
    let patches = fitted_patches(&found, &LocalGeometrySettings::default());
    let fingertips = fingertip_patches(&patches);
    assert!(
        fingertips.len() >= 2,
        "{} fingertip patches",
        fingertips.len()
    );
    for p in fingertips {
        let (k1, _) = p.principal_curvatures();
        // Flat within a radius of 200 mm (0.4 mm of sag across a 25 mm pad): each light
        // touch nudges the box a little, so the moves' points do not lie on one plane.
        assert!(k1.abs() < 0.005, "pads {:?}: curvature {k1:.4} /mm", p.pads);
        assert!(
            p.residual_mm < 0.5,
            "pads {:?}: residual {}",
            p.pads,
            p.residual_mm
        );
    }
}

#[test]
fn a_box_face_is_flat() {
    // The fingertips pinch the 40 mm faces of the box from above; the palm lies on its top.
    let patches = explored_patches("box:width=40,depth=100,height=150", "top");
    assert!(patches.len() >= 3, "{} patches", patches.len());
    for p in &patches {
        let (k1, _) = p.principal_curvatures();
        assert!(k1.abs() < 0.002, "pads {:?}: curvature {k1:.4} /mm", p.pads);
    }
}

/// The default settings with a planner budget no search reaches: the search's counts end it,
/// so the outcome is the same however loaded the machine (the default's 5 s is a cap for
/// the running pipeline, not for a test to race).
fn counted() -> LocalGeometrySettings {
    let mut settings = LocalGeometrySettings::default();
    settings.planner.budget_ms = config::MAX_BUDGET_MS;
    settings
}

#[test]
fn an_explored_grasp_that_holds_on_its_patches_is_kept_against_a_plan_not_clearly_better() {
    // The tea box's own grasp, no pose error: it holds, and nothing planned near it is 1.5
    // times better.
    let found = exploration("novel:box", "default", PoseError::default());
    let settings = counted();
    let patches = fitted_patches(&found, &settings);
    match plan_on_patches(&found, &patches, &settings) {
        Err(LocalGeometryError::NotBetter { kept, planned }) => {
            assert!(kept > 0.05, "kept epsilon {kept}");
            assert!(
                planned < settings.min_gain * kept,
                "{planned} against {kept}"
            );
        }
        other => panic!("expected the explored grasp kept, got {other:?}"),
    }
    // With no gain asked for, the planned grasp is taken.
    let eager = LocalGeometrySettings {
        min_gain: 0.0,
        ..settings
    };
    let plan = plan_on_patches(&found, &patches, &eager).unwrap();
    assert!(plan.epsilon > 0.0, "{plan:?}");
}

#[test]
fn a_plan_on_patches_is_taken_only_if_it_holds_under_their_uncertainty() {
    // Off the 60 mm cylinder's axis and turned: every grasp planned on what was felt fails
    // under at least one of the moves (the approach stopping 10 mm early, 5 mm aside).
    let found = exploration(
        "cylinder:diameter=60,height=150",
        "side",
        PoseError {
            x_mm: -20.0,
            y_mm: -10.0,
            theta_deg: -20.0,
        },
    );
    let settings = counted();
    let patches = fitted_patches(&found, &settings);
    let Err(LocalGeometryError::Uncertain {
        needed,
        moves,
        best,
        ..
    }) = plan_on_patches(&found, &patches, &settings)
    else {
        panic!("expected no plan that holds under every move");
    };
    assert_eq!(
        (needed, moves),
        (PATCH_UNCERTAINTY.len(), PATCH_UNCERTAINTY.len())
    );
    assert!(best < needed, "best {best}");
    // Asking one move fewer, the plan taken is one that holds under that many.
    let lenient = LocalGeometrySettings {
        min_held_under_uncertainty: best,
        min_gain: 0.0,
        ..settings
    };
    let plan = plan_on_patches(&found, &patches, &lenient).unwrap();
    let target = PatchTarget::new(&patches, &found, &lenient).unwrap();
    let spread = found.spread + plan.spread_change;
    let closures = under_uncertainty(&target, &plan.motion, spread, &lenient);
    let at_goal = closures[0].expect("the plan holds closed again where it was planned");
    assert!(
        (at_goal.epsilon - plan.epsilon).abs() < 1e-9,
        "{} against {}",
        at_goal.epsilon,
        plan.epsilon
    );
    assert!(closures.iter().flatten().count() >= best);
}
