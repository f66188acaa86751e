//! The planner on primitives and novel objects: force closure on a 60 mm cylinder that the
//! simulated executor reproduces, determinism per seed, no table-blocked approach, a clear
//! "no grasp found" on a box too large for the hand, and contacts kept to an allowed region.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use nalgebra::{Isometry3, Point3, Translation3};
use planner::{
    holding_at, plan, CloseError, ClosedHand, ObjectTarget, PlanError, PlannerSettings,
    PlanningTarget, SupportPlane, SurfacePoint, TargetLoad,
};
use sim_world::{PoseError, SimWorld, WorldSettings};
use world::load_object;

/// A budget no test machine reaches, so that the counts, not the clock, end every search.
fn settings(seed: u64) -> PlannerSettings {
    PlannerSettings {
        seed,
        budget_ms: 120_000,
        ..PlannerSettings::default()
    }
}

fn target(spec: &str, table: Option<bool>) -> (ObjectTarget, world::CatalogObject) {
    let item = load_object(spec, &world::default_objects_dir()).unwrap();
    let table = table.unwrap_or(item.on_table);
    let t = ObjectTarget::new(
        item.object.clone(),
        Isometry3::identity(),
        table,
        WorldSettings::default().closure,
    );
    (t, item)
}

#[test]
fn best_grasp_on_a_60_mm_cylinder_is_force_closure_and_the_executor_reproduces_it() {
    for table in [false, true] {
        let (t, item) = target("cylinder:diameter=60,height=150", Some(table));
        let p = plan(&t, &settings(1)).unwrap();
        let best = &p.grasps[0];
        assert!(
            best.analysis.force_closure && best.analysis.lift_ok && best.analysis.shake_ok,
            "table {table}: {:?}",
            best.analysis
        );
        assert!(
            best.analysis.epsilon > 0.02,
            "epsilon {}",
            best.analysis.epsilon
        );
        // Best first: those that hold under more displacements of the object (every one
        // checked here), then palm grasps, then by epsilon.
        let held = |g: &planner::PlannedGrasp| g.robustness.expect("checked");
        for pair in p.grasps.windows(2) {
            let (a, b) = (&pair[0], &pair[1]);
            assert!(
                held(a) > held(b)
                    || (held(a) == held(b) && a.palm_contact && !b.palm_contact)
                    || (held(a) == held(b)
                        && a.palm_contact == b.palm_contact
                        && a.analysis.epsilon >= b.analysis.epsilon),
                "out of order: {:?} then {:?}",
                (held(a), a.palm_contact, a.analysis.epsilon),
                (held(b), b.palm_contact, b.analysis.epsilon)
            );
        }
        assert!(held(best) >= 0.5, "the best holds under {}", held(best));
        // The hand executor's world, run from the planned pose, closes on the same grasp.
        let sim = SimWorld::new(
            item.object.clone(),
            PoseError::default(),
            table,
            WorldSettings::default(),
        );
        let outcome = sim.execute(&best.hand_pose, best.spread).unwrap();
        let analysis = sim.analyse(&outcome);
        assert!(analysis.force_closure && analysis.lift_ok && analysis.shake_ok);
        assert!(
            (analysis.epsilon - best.analysis.epsilon).abs() < 0.1 * best.analysis.epsilon,
            "replayed epsilon {} against planned {}",
            analysis.epsilon,
            best.analysis.epsilon
        );
        assert!(
            (outcome.hand_pose.translation.vector - best.hand_pose.translation.vector).norm() < 0.5
        );
        // The planner's own judgement of a given grasp agrees: closed again where the search
        // stopped it holds, as the executor's replay does; 300 mm off the object, nothing.
        let again = holding_at(&t, &best.hand_pose, best.spread, &settings(1))
            .expect("the planned grasp holds closed again");
        assert!(
            (again.epsilon - analysis.epsilon).abs() < 0.1 * analysis.epsilon,
            "closed again {} against replayed {}",
            again.epsilon,
            analysis.epsilon
        );
        let away = best.hand_pose * Translation3::new(0.0, 0.0, -300.0);
        assert_eq!(holding_at(&t, &away, best.spread, &settings(1)), None);
    }
}

#[test]
fn the_same_seed_gives_the_same_plan_and_another_seed_another() {
    let (t, _) = target("novel:mug", None);
    let a = plan(&t, &settings(7)).unwrap();
    let b = plan(&t, &settings(7)).unwrap();
    assert!(!a.budget_reached && !b.budget_reached);
    assert_eq!((a.closures, a.chains), (b.closures, b.chains));
    assert_eq!(a.grasps.len(), b.grasps.len());
    for (ga, gb) in a.grasps.iter().zip(&b.grasps) {
        assert_eq!(ga.hand_pose, gb.hand_pose);
        assert_eq!(ga.spread, gb.spread);
        assert_eq!(ga.analysis.epsilon, gb.analysis.epsilon);
    }
    let c = plan(&t, &settings(8)).unwrap();
    assert_ne!(a.grasps[0].hand_pose, c.grasps[0].hand_pose);
}

/// Lowest point of the open hand at `pose`, mm above the table.
fn lowest_open(pose: &Isometry3<f32>, spread: f32) -> f32 {
    let poses = hand::kinematics::link_poses(&hand::HandJoints::open(spread));
    hand::hand_colliders()
        .iter()
        .flat_map(|c| {
            let link = pose * poses[c.link.index()];
            c.corners.iter().map(move |p| (link * p).z)
        })
        .fold(f32::INFINITY, f32::min)
}

#[test]
fn no_returned_grasp_has_an_approach_the_table_blocks() {
    // A box on the table: every side approach below 45 mm puts the palm in the table, and
    // many tilted ones sweep through it.
    let (t, item) = target("box:width=60,depth=60,height=100", Some(true));
    let sim = SimWorld::new(
        item.object.clone(),
        PoseError::default(),
        true,
        WorldSettings::default(),
    );
    let mut checked = 0;
    for seed in 1..=3 {
        let p = plan(
            &t,
            &PlannerSettings {
                top_k: 5,
                ..settings(seed)
            },
        )
        .unwrap();
        for g in &p.grasps {
            let start = g.hand_pose * Translation3::new(0.0, 0.0, -120.0);
            assert!(
                lowest_open(&g.hand_pose, g.spread) > 0.0,
                "seed {seed}: {:?}",
                g.hand_pose
            );
            assert!(
                lowest_open(&start, g.spread) > 0.0,
                "seed {seed}: start {start:?}"
            );
            // The executor's approach starts and ends on the object, not on the table.
            let outcome = sim.execute(&g.hand_pose, g.spread).unwrap();
            assert!(lowest_open(&outcome.hand_pose, g.spread) > 0.0);
            checked += 1;
        }
    }
    assert!(checked >= 3, "only {checked} grasps planned");
    // And the energy rules such an approach out: a palm under the table facing up.
    let energy = planner::ContactEnergy::new(&t, 120.0);
    let from_below = planner::HandState {
        pose: Isometry3::translation(0.0, 0.0, -5.0),
        posture: planner::Posture {
            spread: 0.0,
            closure: 0.3,
        },
    };
    assert!(energy.approach_blocked(&from_below.pose, 0.0));
    assert!(energy.energy(&from_below).is_infinite());
}

#[test]
fn a_box_too_large_for_the_hand_gives_no_grasp_found() {
    let (t, _) = target("box:width=300,depth=300,height=300", None);
    match plan(&t, &settings(1)) {
        Err(PlanError::NoGraspFound {
            closures, chains, ..
        }) => {
            assert!(closures > 0 && chains == PlannerSettings::default().max_chains);
        }
        other => panic!("expected no grasp found, got {other:?}"),
    }
}

/// A target that admits contacts only above a height: what a set of reconstructed patches
/// does with `allowed`.
struct UpperHalf {
    inner: ObjectTarget,
    above_mm: f32,
}

impl PlanningTarget for UpperHalf {
    fn nearest_surface(&self, point: &Point3<f32>) -> Option<SurfacePoint> {
        self.inner.nearest_surface(point)
    }
    fn bounds(&self) -> (Point3<f32>, Point3<f32>) {
        self.inner.bounds()
    }
    fn load(&self) -> TargetLoad {
        self.inner.load()
    }
    fn support(&self) -> Option<SupportPlane> {
        self.inner.support()
    }
    fn close_hand(&self, goal: &Isometry3<f32>, spread: f32) -> Result<ClosedHand, CloseError> {
        self.inner.close_hand(goal, spread)
    }
    fn allowed(&self, point: &Point3<f32>) -> bool {
        point.z > self.above_mm
    }
}

#[test]
fn contacts_stay_in_the_allowed_region() {
    let (inner, _) = target("cylinder:diameter=60,height=150", Some(true));
    let t = UpperHalf {
        inner,
        above_mm: 90.0,
    };
    let p = plan(&t, &settings(3)).unwrap();
    for g in &p.grasps {
        let closed = t.close_hand(&g.hand_pose, g.spread).unwrap();
        assert!(closed.contacts.len() >= 2);
        for c in &closed.contacts {
            let z = (closed.hand_pose * c.position).z;
            assert!(z > 90.0, "contact at z = {z}");
        }
    }
}
