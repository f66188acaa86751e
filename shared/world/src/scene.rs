//! A scene: one object at its true pose on the table (the plane z = 0 of the world frame).

use crate::object::Object;
use hand::parry_bridge::to_pose;
use nalgebra::Isometry3;
use parry3d::math::Vector;
use parry3d::shape::{HalfSpace, Shape};
use std::sync::Arc;

/// The world the simulated hand acts in. Only the hand executor knows `object_pose`.
#[derive(Clone, Debug)]
pub struct Scene {
    pub object: Arc<Object>,
    /// True object pose in the world frame.
    pub object_pose: Isometry3<f32>,
    /// Whether the table plane z = 0 blocks the hand.
    pub table: bool,
}

/// The table plane as a parry shape.
pub(crate) fn table_shape() -> HalfSpace {
    HalfSpace::new(Vector::Z)
}

impl Scene {
    pub fn new(object: Arc<Object>, object_pose: Isometry3<f32>, table: bool) -> Self {
        Scene {
            object,
            object_pose,
            table,
        }
    }

    /// Distance from a shape at a world pose to the nearest obstacle (object or table),
    /// 0 when they touch or overlap.
    pub fn clearance(&self, shape: &dyn Shape, pose: &parry3d::math::Pose) -> f32 {
        let object = self.object_distance(shape, pose);
        if !self.table {
            return object;
        }
        let table = parry3d::query::distance(
            pose,
            shape,
            &parry3d::math::Pose::identity(),
            &table_shape(),
        )
        .map(|d| d.distance)
        .unwrap_or(0.0);
        object.min(table)
    }

    /// Distance from a shape at a world pose to the object alone.
    pub fn object_distance(&self, shape: &dyn Shape, pose: &parry3d::math::Pose) -> f32 {
        self.object
            .shape
            .distance(&to_pose(&self.object_pose), shape, pose)
    }
}
