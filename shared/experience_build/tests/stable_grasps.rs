//! Several stable grasps per model: each candidate is kept only when it holds, in the dynamic
//! world too, and only when it is not the same grasp as one kept before it.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use config::{DbConfig, DistinctGrasps};
use experience_build::{build, same_grasp, Progress};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::path::Path;
use world::GraspPose;

/// One 60 mm box, one grid point, the given candidates and checks.
fn one_box(candidates: &str, extra: &str) -> DbConfig {
    let text = format!(
        r#"
[primitives]
box_width_mm = {{ from = 60, to = 60, step = 5 }}
box_depth_mm = 50.0
box_height_mm = 150.0
cylinder_diameter_mm = {{ from = 60, to = 60, step = 5 }}
cylinder_height_mm = 150.0
ellipsoid_b_mm = {{ from = 50, to = 50, step = 5 }}
ellipsoid_a_mm = 100.0
ellipsoid_c_mm = 40.0
sphere_diameter_mm = {{ from = 70, to = 70, step = 5 }}

[stable_grasps]
candidates = {candidates}
table = false
{extra}

[grid]
x_mm = {{ from = 0, to = 0, step = 5 }}
y_mm = {{ from = 0, to = 0, step = 5 }}
theta_deg = {{ from = 0, to = 0, step = 5 }}
spread_deg = [0.0]
"#
    );
    DbConfig::parse(&text, Path::new("test.toml")).unwrap()
}

/// Stable grasps on the box (model 0) by candidate index.
fn box_grasps(config: &DbConfig) -> Vec<u32> {
    let data = build(config, "", 2, &Progress::default()).unwrap();
    data.stable
        .iter()
        .filter(|s| s.model == 0)
        .map(|s| s.grasp)
        .collect()
}

#[test]
fn a_fingertip_pinch_that_holds_quasi_statically_is_refused_by_the_dynamic_world() {
    // The pinch stands the palm 25 mm off: quasi-statically force closure and held; in the
    // dynamic world the squeeze pulls the box into the palm (0.5), so it is not kept.
    let quasi_static = box_grasps(&one_box(r#"["side", "pinch"]"#, "dynamic_check = false"));
    assert_eq!(quasi_static, vec![0, 1]);
    let dynamic = box_grasps(&one_box(r#"["side", "pinch"]"#, ""));
    assert_eq!(dynamic, vec![0]);
}

#[test]
fn a_grasp_nearer_than_the_distinct_limits_to_a_kept_one_is_not_kept_again() {
    // "side" twice: the second is the first; with the limits at 0, both are kept.
    let repeated = r#"["side", "side_spread", "side"]"#;
    assert_eq!(box_grasps(&one_box(repeated, "")), vec![0, 1]);
    let all = "[stable_grasps.distinct]\nposition_mm = 0\nturn_deg = 0\nspread_deg = 0";
    // The table keys follow [stable_grasps] in the text, so the sub-table comes last.
    assert_eq!(
        box_grasps(&one_box(repeated, &format!("dynamic_check = true\n{all}"))),
        vec![0, 1, 2]
    );
}

#[test]
fn two_grasps_are_one_only_when_near_in_position_turn_and_spread_alike() {
    let limits = DistinctGrasps::default();
    let at = |x: f32, turn_deg: f32, spread_deg: f32| GraspPose {
        hand_in_object: Isometry3::from_parts(
            Translation3::new(x, 0.0, 100.0),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), turn_deg.to_radians()),
        ),
        spread: spread_deg.to_radians(),
    };
    let base = at(0.0, 0.0, 0.0);
    assert!(same_grasp(&base, &at(14.0, 14.0, 14.0), &limits));
    assert!(!same_grasp(&base, &at(16.0, 0.0, 0.0), &limits));
    assert!(!same_grasp(&base, &at(0.0, 16.0, 0.0), &limits));
    assert!(!same_grasp(&base, &at(0.0, 0.0, 16.0), &limits));
}
