//! A small database built from a small config: determinism, contents, the adjustment.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use experience::ExperienceDb;
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion, Vector3};

mod common;
use common::{temp_dir, SMALL_CONFIG};

fn build_to(path: &std::path::Path, threads: usize) {
    common::build_to(SMALL_CONFIG, path, threads);
}

#[test]
fn same_config_gives_byte_identical_files_whatever_the_threads() {
    let dir = temp_dir("determinism");
    let (a, b) = (dir.join("a.rkyv"), dir.join("b.rkyv"));
    build_to(&a, 1);
    build_to(&b, 2);
    let (x, y) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    assert!(x.len() > 1000);
    assert!(
        x == y,
        "two builds of one config differ ({} vs {} bytes)",
        x.len(),
        y.len()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn small_database_holds_every_model_stable_grasp_and_entry() {
    let dir = temp_dir("contents");
    let path = dir.join("small.rkyv");
    build_to(&path, 2);
    let db = ExperienceDb::open(&path).unwrap();
    db.verify().unwrap();
    let d = db.data();
    assert_eq!(d.models.len(), 5);
    assert_eq!(d.stable.len(), 5, "one side grasp per model");
    let per_stable = 3 * 3 * 3 * 2;
    assert_eq!(d.entry_count(), 5 * per_stable);
    assert_eq!(db.header().local_entries as usize, d.entry_count());
    for (i, s) in d.stable.iter().enumerate() {
        assert_eq!(s.local_start.to_native() as usize, i * per_stable);
        assert!(s.epsilon.to_native() > 0.0);
        assert!(
            d.stable_contacts_of(i).len() >= 3 * 6,
            "stable grasp {i} has few contacts"
        );
    }
    // The zero-error entry of each stable grasp (x = y = theta = spread offset = 0) feels
    // what the stable grasp felt, and its adjustment is the identity.
    for (i, s) in d.stable.iter().enumerate() {
        let start = s.local_start.to_native() as usize;
        let j = (start..start + per_stable)
            .find(|&j| d.entry_perturbation(j).iter().all(|v| v.abs() < 1e-6))
            .expect("a zero perturbation on the grid");
        let stable: Vec<f32> = d
            .stable_contacts_of(i)
            .iter()
            .map(|v| v.to_native())
            .collect();
        let entry: Vec<f32> = d.entry_contacts(j).iter().map(|v| v.to_native()).collect();
        assert_eq!(stable, entry);
        let adj = d.entry_adjustment(j);
        assert!(
            adj[..3].iter().all(|v| v.abs() < 1e-4) && (adj[3].abs() - 1.0).abs() < 1e-6,
            "{adj:?}"
        );
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn adjustment_returns_the_hand_to_the_stable_pose_relative_to_the_moved_object() {
    use experience_build::undoing_adjustment;
    let hand = Isometry3::new(Vector3::new(0.0, -30.0, 75.0), Vector3::new(1.2, 0.3, -0.4));
    let error = sim_world::PoseError {
        x_mm: 25.0,
        y_mm: -10.0,
        theta_deg: 15.0,
    };
    let adj = undoing_adjustment(&hand, &error);
    let q = adj.rotation.quaternion();
    let t = adj.translation.vector;
    let adjusted = apply_adjustment(&hand, &[t.x, t.y, t.z, q.w, q.i, q.j, q.k, 0.0]);
    // Relative to the moved object, the adjusted hand is where the stable grasp had it.
    let object = error.apply_to(&Isometry3::identity());
    let relative = object.inverse() * adjusted;
    assert!((relative.translation.vector - hand.translation.vector).norm() < 1e-3);
    assert!(relative.rotation.angle_to(&hand.rotation) < 1e-5);
}

/// The hand pose (object frame) a stored adjustment leads to from a planned pose.
fn apply_adjustment(planned: &Isometry3<f32>, adjustment: &[f32; 8]) -> Isometry3<f32> {
    let [x, y, z, w, i, j, k, _] = *adjustment;
    let adj = Isometry3::from_parts(
        Translation3::from(Vector3::new(x, y, z)),
        UnitQuaternion::from_quaternion(Quaternion::new(w, i, j, k)),
    );
    planned * adj
}
