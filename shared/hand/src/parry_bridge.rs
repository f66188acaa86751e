//! Conversions between the domain's nalgebra types and parry3d's glam types. Domain code
//! speaks nalgebra; only code that calls parry converts, through these functions.

use nalgebra::{Isometry3, Point3, Quaternion, Translation3, UnitQuaternion, Vector3};
use parry3d::math::{Pose, Rotation, Vector};

pub fn to_vec(v: &Vector3<f32>) -> Vector {
    Vector::new(v.x, v.y, v.z)
}

pub fn to_glam_point(p: &Point3<f32>) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

pub fn from_vec(v: Vector) -> Vector3<f32> {
    Vector3::new(v.x, v.y, v.z)
}

pub fn from_glam_point(v: Vector) -> Point3<f32> {
    Point3::new(v.x, v.y, v.z)
}

pub fn to_pose(iso: &Isometry3<f32>) -> Pose {
    let q = iso.rotation.quaternion();
    Pose::from_parts(
        to_vec(&iso.translation.vector),
        Rotation::from_xyzw(q.i, q.j, q.k, q.w),
    )
}

pub fn from_pose(pose: &Pose) -> Isometry3<f32> {
    let r = pose.rotation;
    Isometry3::from_parts(
        Translation3::from(from_vec(pose.translation)),
        UnitQuaternion::from_quaternion(Quaternion::new(r.w, r.x, r.y, r.z)),
    )
}
