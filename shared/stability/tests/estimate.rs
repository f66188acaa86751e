//! The analytic estimate on simulated frames: the default grasps are judged stable, poor
//! grasps are not, and the estimate agrees with the ground-truth analysis most of the time.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, TactileFrame};
use sim_world::{PoseError, SimWorld};
use stability::StabilityEstimate;
use world::load_object;

fn frame(out: &sim_world::GraspOutcome) -> TactileFrame {
    sim_hand::tactile_frame(
        Header {
            trial: 1,
            attempt: 0,
            seq: 0,
            _reserved: 0,
            sent_ns: 9,
        },
        out,
    )
}

#[test]
fn default_grasps_are_stable_and_an_empty_frame_is_not() {
    let est = StabilityEstimate::default();
    for spec in [
        "cylinder:diameter=60,height=150",
        "box:width=60,depth=50,height=150",
        "novel:mug",
        "novel:wineglass",
    ] {
        let item = load_object(spec, &world::default_objects_dir()).unwrap();
        let g = item.grasp(None).unwrap().to_pose().unwrap();
        let sim = SimWorld::of_item(&item, PoseError::default());
        let out = sim.execute(&g.hand_in_object, g.spread).unwrap();
        let v = est.judge(&frame(&out), 10).unwrap();
        assert_eq!(v.stable, 1, "{spec}: epsilon {}", v.score);
        assert_eq!((v.header.sent_ns, v.frame_sent_ns), (10, 9));
    }
    let empty = TactileFrame::empty(Header::default());
    assert_eq!(est.judge(&empty, 0).unwrap().stable, 0);
    let mut bad = empty;
    bad.joints[1] = f32::NAN;
    assert!(est.judge(&bad, 0).is_err());
}

#[test]
fn estimate_agrees_with_ground_truth_force_closure_on_most_perturbed_grasps() {
    let est = StabilityEstimate::default();
    let item = load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )
    .unwrap();
    let g = item.grasp(None).unwrap().to_pose().unwrap();
    let (mut agree, mut total) = (0, 0);
    for i in 0..30 {
        let e = PoseError {
            x_mm: (i % 7) as f32 * 10.0 - 30.0,
            y_mm: (i % 5) as f32 * 15.0 - 30.0,
            theta_deg: 0.0,
        };
        let sim = SimWorld::of_item(&item, e);
        let Ok(out) = sim.execute(&g.hand_in_object, g.spread) else {
            continue;
        };
        let truth = sim.analyse(&out).force_closure;
        let judged = est.judge(&frame(&out), 0).unwrap().stable == 1;
        agree += (truth == judged) as usize;
        total += 1;
    }
    eprintln!("estimate agrees with ground truth on {agree} of {total}");
    assert!(total >= 25 && agree * 10 >= total * 7, "{agree} of {total}");
}
