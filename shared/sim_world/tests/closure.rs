//! Guarded closure on the paper's objects: symmetry, no penetration, force closure of every
//! default grasp, and the shake check's dependence on friction.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::Point3;
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::sync::Arc;
use world::{load_object, CatalogObject, GraspSpec, Primitive};

/// The paper's Fig. 4 primitive ranges as configs/db.toml has them (the dimensions the paper
/// leaves open, and boxes to 95 mm: see `a_box_as_wide_as_the_knuckle_span_has_no_side_grasp`).
fn fig4_primitives() -> Vec<Primitive> {
    let steps = |from: u32, to: u32| (from..=to).step_by(5).map(|v| v as f32);
    let mut out = Vec::new();
    out.extend(steps(30, 95).map(|width| Primitive::Box {
        width,
        depth: 50.0,
        height: 150.0,
    }));
    out.extend(steps(30, 100).map(|diameter| Primitive::Cylinder {
        diameter,
        height: 150.0,
    }));
    out.extend(steps(30, 100).map(|b| Primitive::Ellipsoid {
        a: 100.0,
        b,
        c: 40.0,
    }));
    out.extend(steps(50, 100).map(|diameter| Primitive::Sphere { diameter }));
    out
}

fn catalog(spec: &str) -> CatalogObject {
    load_object(spec, &world::default_objects_dir()).expect(spec)
}

fn all_objects() -> Vec<CatalogObject> {
    let mut out: Vec<CatalogObject> = fig4_primitives()
        .iter()
        .map(|p| catalog(&p.spec()))
        .collect();
    out.extend(
        world::NOVEL_OBJECTS
            .iter()
            .map(|n| catalog(&format!("novel:{n}"))),
    );
    out
}

fn world_for(item: &CatalogObject, error: PoseError) -> SimWorld {
    SimWorld::of_item(item, error)
}

#[test]
fn fig4_set_has_55_models() {
    assert_eq!(fig4_primitives().len(), 55);
}

#[test]
fn a_box_as_wide_as_the_knuckle_span_has_no_side_grasp() {
    // F3's knuckle and F1/F2's stand 100 mm apart: on a 100 mm box the proximal links land on
    // its front face beside the palm and the fingers cannot close round it; 95 mm still wraps.
    let grasp_on = |width: f32| {
        let item = catalog(&format!("box:width={width},depth=50,height=150"));
        let grasp = item.grasp(None).unwrap().to_pose().unwrap();
        let sim = world_for(&item, PoseError::default());
        let out = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
        (sim.analyse(&out), out.finger_stops)
    };
    let (wide, stops) = grasp_on(100.0);
    assert!(!wide.force_closure, "{wide:?}");
    assert_eq!(stops, [world::FingerStop::ProximalOnly; 3]);
    let (fits, _) = grasp_on(95.0);
    assert!(fits.force_closure && fits.epsilon > 0.05, "{fits:?}");
}

#[test]
fn closure_on_a_centred_cylinder_is_left_right_symmetric() {
    let item = catalog("cylinder:diameter=60,height=150");
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let sim = world_for(&item, PoseError::default());
    let out = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
    // F1 and F2 mirror each other about the hand's x = 0 plane.
    let (p1, p2) = (out.joints.proximal[0], out.joints.proximal[1]);
    let tip1 = hand::kinematics::fingertip(hand::Finger::F1, &out.joints);
    let tip2 = hand::kinematics::fingertip(hand::Finger::F2, &out.joints);
    let mirrored = Point3::new(-tip2.x, tip2.y, tip2.z);
    assert!(
        (tip1 - mirrored).norm() < 1.0,
        "fingertips {tip1:?} vs mirrored {mirrored:?}"
    );
    assert!((p1 - p2).abs().to_degrees() < 0.5, "proximal {p1} vs {p2}");
    // F1's and F2's contacts, and the palm's, are mirror images within 1 mm. F3 sits on the
    // mirror plane but 0.6 mm off it (GraspIt!'s F3 base at x = 0.8, distal offset -0.2), and
    // its pad columns are 0.025 mm off centre: its contacts centre on x = 0.6 instead.
    let cells = hand::tactile_cells();
    let on = |link: hand::LinkId| -> Vec<Point3<f32>> {
        out.tactile
            .contacts
            .iter()
            .filter(|c| cells[c.cell].link == link)
            .map(|c| c.position)
            .collect()
    };
    let mirrored_within = |a: &[Point3<f32>], b: &[Point3<f32>]| {
        assert_eq!(a.len(), b.len(), "{a:?} vs {b:?}");
        for p in a {
            let m = Point3::new(-p.x, p.y, p.z);
            let nearest = b
                .iter()
                .map(|q| (q - m).norm())
                .fold(f32::INFINITY, f32::min);
            assert!(
                nearest < 1.0,
                "contact {p:?} has no mirror image (nearest {nearest} mm)"
            );
        }
    };
    let (f1, f2, palm, f3) = (
        on(hand::LinkId::Distal(hand::Finger::F1)),
        on(hand::LinkId::Distal(hand::Finger::F2)),
        on(hand::LinkId::Palm),
        on(hand::LinkId::Distal(hand::Finger::F3)),
    );
    assert!(f1.len() >= 2 && !f3.is_empty(), "f1 {f1:?} f3 {f3:?}");
    mirrored_within(&f1, &f2);
    mirrored_within(&palm, &palm);
    let f3_centre = f3.iter().map(|p| p.x).sum::<f32>() / f3.len() as f32;
    assert!(
        (f3_centre - 0.6).abs() < 1.0,
        "F3 contacts centre on x = {f3_centre}"
    );
}

#[test]
fn no_link_ends_inside_any_object() {
    let errors = [
        PoseError::default(),
        PoseError {
            x_mm: 30.0,
            y_mm: 30.0,
            theta_deg: 20.0,
        },
        PoseError {
            x_mm: -25.0,
            y_mm: 10.0,
            theta_deg: -15.0,
        },
        PoseError {
            x_mm: 5.0,
            y_mm: -30.0,
            theta_deg: 10.0,
        },
    ];
    let mut worst: f32 = 0.0;
    let mut runs = 0;
    for item in all_objects() {
        let grasp = item.grasp(None).unwrap().to_pose().unwrap();
        for error in errors {
            let sim = world_for(&item, error);
            let Ok(out) = sim.execute(&grasp.hand_in_object, grasp.spread) else {
                continue;
            };
            let depth = sim
                .simulator
                .max_penetration(&sim.scene, &out.hand_pose, &out.joints);
            assert!(
                depth < 0.05,
                "{} at {error}: links {depth} mm inside",
                item.spec
            );
            worst = worst.max(depth);
            runs += 1;
        }
    }
    assert!(runs >= 230, "only {runs} closures ran");
    eprintln!("deepest penetration over {runs} closures: {worst} mm");
}

#[test]
fn every_default_grasp_is_force_closure_at_zero_pose_error() {
    let mut failures = Vec::new();
    let mut weakest = f64::INFINITY;
    for item in all_objects() {
        let grasp = item.grasp(None).unwrap().to_pose().unwrap();
        let sim = world_for(&item, PoseError::default());
        let out = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
        let a = sim.analyse(&out);
        weakest = weakest.min(a.epsilon);
        if !(a.force_closure && a.lift_ok && a.shake_ok) {
            failures.push(format!("{}: {a:?}", item.spec));
        }
    }
    assert!(failures.is_empty(), "not stable:\n{}", failures.join("\n"));
    eprintln!("weakest default grasp epsilon: {weakest:.4}");
}

#[test]
fn pose_error_changes_the_contacts() {
    let item = catalog("cylinder:diameter=60,height=150");
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let centred = world_for(&item, PoseError::default())
        .execute(&grasp.hand_in_object, grasp.spread)
        .unwrap();
    let error = PoseError {
        x_mm: 30.0,
        y_mm: 30.0,
        theta_deg: 20.0,
    };
    let moved = world_for(&item, error)
        .execute(&grasp.hand_in_object, grasp.spread)
        .unwrap();
    assert_ne!(centred.tactile.active_cells(), moved.tactile.active_cells());
}

#[test]
fn a_grasp_that_holds_its_weight_fails_the_shake_with_little_friction() {
    // A box held from the side with F3 under it and F1/F2 over it (the hand's y axis up):
    // the weight rests on F3's proximal link, but turning the wrist swings gravity along the
    // fingers' width, where only friction holds.
    let item = catalog("box:width=60,depth=50,height=84");
    let spec = GraspSpec {
        position_mm: [0.0, -25.0, 42.0],
        approach: [0.0, 1.0, 0.0],
        palm_y: [0.0, 0.0, 1.0],
        spread_deg: 0.0,
    };
    let grasp = spec.to_pose().unwrap();
    let sim = SimWorld::new(
        Arc::clone(&item.object),
        PoseError::default(),
        false,
        WorldSettings::default(),
    );
    let out = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
    let at = |mu: f32| {
        let mut q = sim.settings.quality;
        q.friction = mu;
        sim.analyse_with(&out, &q)
    };
    let grippy = at(1.0);
    assert!(grippy.lift_ok && grippy.shake_ok, "{grippy:?}");
    let mut found = None;
    for step in 1..=20 {
        let mu = 0.8f32.powi(step);
        let a = at(mu);
        if a.lift_ok && !a.shake_ok {
            found = Some(mu);
            break;
        }
    }
    let mu = found.expect("no friction at which the lift holds and the shake does not");
    eprintln!("lift holds but shake fails at friction {mu}");
}

#[test]
fn the_shipped_mesh_object_is_grasped_without_penetration() {
    let item = catalog("novel:hex_can");
    let grasp = item.grasp(None).unwrap().to_pose().unwrap();
    let sim = world_for(&item, PoseError::default());
    let out = sim.execute(&grasp.hand_in_object, grasp.spread).unwrap();
    assert!(
        out.tactile.contacts.len() >= 3,
        "{}",
        out.tactile.contacts.len()
    );
    let depth = sim
        .simulator
        .max_penetration(&sim.scene, &out.hand_pose, &out.joints);
    assert!(depth < 0.05, "penetration {depth} mm");
}
