//! `tgrasp-db probe` as a user runs it: JSON output, pose errors, the picture, bad input.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use std::process::{Command, Output};

fn probe_command(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_tgrasp-db"));
    c.arg("probe").args(args);
    c
}

fn probe(args: &[&str]) -> Output {
    probe_command(args).output().expect("run tgrasp-db")
}

/// What `probe` printed with `--json` among `args`: one JSON object.
fn json(args: &[&str]) -> serde_json::Value {
    test_support::cli::json_ok(&mut probe_command(args))
}

const CYLINDER: &str = "cylinder:diameter=60,height=150";

#[test]
fn cylinder_grasp_is_stable_with_contacts_on_several_fingers() {
    let v = json(&["--object", CYLINDER, "--json"]);
    assert_eq!(v["joints_rad"].as_array().unwrap().len(), 7);
    assert_eq!(v["force_closure"], true);
    assert_eq!(v["lift_ok"], true);
    assert_eq!(v["shake_ok"], true);
    assert!(v["epsilon"].as_f64().unwrap() > 0.0);
    let pads: Vec<&str> = v["contact_pads"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p.as_str().unwrap())
        .collect();
    let fingers = ["f1", "f2", "f3"]
        .iter()
        .filter(|f| pads.contains(f))
        .count();
    assert!(fingers >= 2, "contacts on {pads:?}");
    let contacts = v["contacts_mm"].as_array().unwrap();
    assert_eq!(contacts.len(), v["active_cells"].as_array().unwrap().len());
    assert!(contacts.iter().all(|c| c.as_array().unwrap().len() == 3));
}

#[test]
fn pose_error_changes_the_contacts() {
    let centred = json(&["--object", CYLINDER, "--json"]);
    let moved = json(&["--object", CYLINDER, "--pose-error", "30,30,20", "--json"]);
    assert_ne!(centred["contacts_mm"], moved["contacts_mm"]);
    assert_eq!(moved["pose_error"]["theta_deg"], 20.0);
    // The world moved the object, not the hand's plan: the object pose shows the error.
    let p = &moved["object_pose_world"]["position_mm"];
    assert_eq!((p[0].as_f64(), p[1].as_f64()), (Some(30.0), Some(30.0)));
}

#[test]
fn negative_pose_errors_and_spread_override_are_accepted() {
    let v = json(&[
        "--object",
        "novel:box",
        "--pose-error",
        "-10,5,-8",
        "--spread-deg",
        "10",
        "--json",
    ]);
    assert!((v["joints_rad"][0].as_f64().unwrap() - 10f64.to_radians()).abs() < 1e-5);
}

#[test]
fn svg_picture_shows_the_hand_object_and_active_cells() {
    let path = std::env::temp_dir().join(format!("tgrasp-probe-{}.svg", std::process::id()));
    let out = probe(&["--object", CYLINDER, "--svg", path.to_str().unwrap()]);
    assert!(out.status.success());
    let svg = std::fs::read_to_string(&path).unwrap();
    std::fs::remove_file(&path).unwrap();
    assert!(svg.starts_with("<svg"));
    // Three views, each with 7 links and 96 cells drawn; active cells in red.
    assert_eq!(svg.matches("<text").count(), 4);
    assert!(svg.matches("fill=\"#e0201b\"").count() >= 3 * 6);
    assert!(svg.matches("<polygon").count() > 3 * (7 + 96));
}

fn fails_with(args: &[&str], needle: &str) {
    let out = probe(args);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(
        out.status.code(),
        Some(if args.contains(&"--pose-error") { 2 } else { 1 }),
        "{stderr}"
    );
    assert!(stderr.contains(needle), "expected {needle:?} in {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn bad_input_is_a_clear_error_with_a_non_zero_exit() {
    fails_with(&["--object", "cylinder:diameter=60"], "missing height=");
    fails_with(&["--object", "torus:r=3"], "unknown object kind");
    fails_with(
        &["--object", "mesh:/no/such.obj"],
        "/no/such.obj does not exist",
    );
    fails_with(&["--object", "novel:teapot"], "known novel objects");
    // Across a box's depth: a cylinder has no such grasp (its symmetry makes it the side).
    fails_with(
        &["--object", CYLINDER, "--grasp", "side_across"],
        "no grasp named \"side_across\"",
    );
    fails_with(
        &["--object", CYLINDER, "--pose-error", "1,2"],
        "X,Y,THETA_DEG",
    );
    fails_with(
        &["--object", CYLINDER, "--spread-deg", "200"],
        "spread_deg = 200",
    );
}

#[test]
fn physics_prints_the_dynamic_outcome_beside_the_quasi_static_one() {
    let v = json(&["--object", CYLINDER, "--physics", "--json"]);
    let p = &v["physics"];
    assert_eq!(p["score"], 1.0, "{p}");
    assert!(
        p["dropped_at"].is_null() && p["moved_during"].is_null(),
        "{p}"
    );
    assert!(p["max_displacement_mm"].as_f64().unwrap() < 5.0);
    assert!(p["max_rotation_deg"].as_f64().unwrap() < 5.0);
    // Closed to touch, the object felt where it stood.
    assert!(p["closure_push_mm"].as_f64().unwrap() < 1.0, "{p}");
    assert!(p["closure_turn_deg"].as_f64().unwrap() < 1.0, "{p}");
    // Lift (0.5 s at 100 mm/s... 1 s) and the shake (480 deg at 120 deg/s: 4 s) were simulated.
    assert!(p["simulated_s"].as_f64().unwrap() > 5.0, "{p}");
    assert_eq!(p["finger_stops"].as_array().unwrap().len(), 3);
    // The quasi-static fields are still there.
    assert_eq!(v["force_closure"], true);
    // 30 mm off-centre: the closure to touch leaves the cylinder where it stands, the
    // squeeze shoves it, and the score says when.
    let v = json(&[
        "--object",
        CYLINDER,
        "--physics",
        "--json",
        "--pose-error=30,0,0",
    ]);
    let p = &v["physics"];
    assert!(p["closure_push_mm"].as_f64().unwrap() < 2.0, "{p}");
    assert_eq!(
        (&p["score"], &p["moved_during"]),
        (&0.5.into(), &"squeeze".into()),
        "{p}"
    );
    // Without --physics there is no physics object.
    assert!(json(&["--object", CYLINDER, "--json"])["physics"].is_null());
}

#[test]
fn agreement_counts_every_grasp_once() {
    let v = test_support::cli::json_ok(
        Command::new(env!("CARGO_BIN_EXE_tgrasp-db"))
            .current_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/.."))
            .args(["agreement", "--samples", "6", "--seed", "3", "--json"]),
    );
    let c = &v["confusion"];
    let counted: u64 = [
        "stable_1",
        "stable_half",
        "stable_0",
        "not_stable_1",
        "not_stable_half",
        "not_stable_0",
    ]
    .iter()
    .map(|k| c[k].as_u64().unwrap())
    .sum();
    assert_eq!(counted + v["blocked"].as_u64().unwrap(), 6);
    let agree = c["stable_1"].as_u64().unwrap()
        + c["not_stable_half"].as_u64().unwrap()
        + c["not_stable_0"].as_u64().unwrap();
    let share = v["agreement"].as_f64().unwrap();
    assert!((share - agree as f64 / counted.max(1) as f64).abs() < 1e-6);
    // Three database perturbations and three novel-object pose errors.
    let samples = v["per_sample"].as_array().unwrap();
    let novel = samples
        .iter()
        .filter(|s| s["object"].as_str().unwrap().starts_with("novel:"))
        .count();
    assert_eq!((samples.len(), novel), (6, 3));
}
