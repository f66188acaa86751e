//! Exploring the local geometry with the simulated hand, and fitting the paper's quadratic
//! patches to what the pads felt: a cylinder's side comes out with its curvature, a box's
//! face flat.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use hand_executor::SimHand;
use local_geometry::{fit_patches, ContactPoint, FitSettings, Patch, RegionSettings};
use trial::exploration::{explore, ExplorationPattern};
use trial::Hand;
use world::{load_object, PoseError, WorldSettings};

/// Grasps `spec` with `grasp`, explores with the default pattern, fits: the patches.
fn explored_patches(spec: &str, grasp: &str) -> Vec<Patch> {
    let item = load_object(spec, &world::default_objects_dir()).unwrap();
    let g = item.grasp(Some(grasp)).unwrap().to_pose().unwrap();
    let mut hand = SimHand::new(
        item.object.clone(),
        PoseError::default(),
        item.on_table,
        WorldSettings::default(),
    );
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
    let points: Vec<ContactPoint> = found
        .points
        .iter()
        .map(|p| ContactPoint {
            position: p.position.into(),
            pad_normal: p.pad_normal.into(),
            pad: p.pad,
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
fn a_box_face_is_flat() {
    // The fingertips pinch the 40 mm faces of the box from above; the palm lies on its top.
    let patches = explored_patches("box:width=40,depth=100,height=150", "top");
    assert!(patches.len() >= 3, "{} patches", patches.len());
    for p in &patches {
        let (k1, _) = p.principal_curvatures();
        assert!(k1.abs() < 0.002, "pads {:?}: curvature {k1:.4} /mm", p.pads);
    }
}
