//! A pose as the messages and the database carry it, `[x, y, z, qw, qx, qy, qz]` (mm, unit
//! quaternion), and back: one conversion for every crate that reads a frame's hand pose.

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};

/// The pose of an `[x, y, z, qw, qx, qy, qz]` array (the quaternion renormalised).
pub fn pose_from_array(p: &[f32; 7]) -> Isometry3<f32> {
    Isometry3::from_parts(
        Translation3::new(p[0], p[1], p[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(p[3], p[4], p[5], p[6])),
    )
}

/// The `[x, y, z, qw, qx, qy, qz]` array of a pose.
pub fn pose_to_array(p: &Isometry3<f32>) -> [f32; 7] {
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    [t.x, t.y, t.z, q.w, q.i, q.j, q.k]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pose_survives_the_round_trip_and_a_scaled_quaternion_is_renormalised() {
        let pose = Isometry3::new(
            nalgebra::Vector3::new(10.0, -20.0, 30.0),
            nalgebra::Vector3::new(0.1, 0.2, -0.3),
        );
        let back = pose_from_array(&pose_to_array(&pose));
        assert!((back.translation.vector - pose.translation.vector).norm() < 1e-5);
        assert!(back.rotation.angle_to(&pose.rotation) < 1e-5);
        let doubled = pose_from_array(&[0.0, 0.0, 0.0, 2.0, 0.0, 0.0, 0.0]);
        assert!(doubled.rotation.angle() < 1e-6);
        assert!((doubled.rotation.quaternion().norm() - 1.0).abs() < 1e-6);
    }
}
