//! What the simulated pads sense once the hand is closed in the true scene: the 96 tactile
//! readings with the contacts of the active cells. (The contacts of every link with the
//! object, for the grasp analysis, are `world::contacts`: any model can be closed on.)

use hand::parry_bridge::{from_vec, to_pose};
use hand::{tactile_cells, HandJoints, LinkId, CELL_COUNT};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::shape::Cuboid;
use serde::Serialize;
use world::closure::HandSimulator;
use world::scene::Scene;

pub use sim_settings::TactileSettings;

/// One active cell, in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TactileContact {
    pub cell: usize,
    /// Cell centre, mm.
    pub position: Point3<f32>,
    /// The object's outward surface normal nearest the cell.
    pub normal: Vector3<f32>,
}

/// The 96 readings and the contacts they imply.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct TactileReading {
    pub readings: Vec<f32>,
    pub contacts: Vec<TactileContact>,
}

impl TactileReading {
    pub fn active_cells(&self) -> Vec<usize> {
        self.contacts.iter().map(|c| c.cell).collect()
    }
}

/// Reads the tactile pads of `simulator`'s hand at `hand_pose` (world) with `joints`, in the
/// true scene.
pub fn read_tactile(
    simulator: &HandSimulator,
    scene: &Scene,
    hand_pose: &Isometry3<f32>,
    joints: &HandJoints,
    settings: &TactileSettings,
) -> TactileReading {
    let link_poses = hand::kinematics::link_poses(joints);
    let world_to_hand = hand_pose.inverse();
    let object_pose = to_pose(&scene.object_pose);
    let reach = settings.active_distance_mm;
    let mut near = [false; 7];
    for link in LinkId::ALL {
        let c = &simulator.colliders[link.index()];
        let pose = c.shape_pose(&(hand_pose * link_poses[link.index()]));
        near[link.index()] = scene.object_distance(c.shape.as_ref(), &pose) <= reach;
    }
    let mut readings = vec![0.0; CELL_COUNT];
    let mut contacts = Vec::new();
    for cell in tactile_cells() {
        if !near[cell.link.index()] {
            continue;
        }
        let cell_in_hand = cell.pose_in_hand(&link_poses[cell.link.index()]);
        let pose = to_pose(&(hand_pose * cell_in_hand));
        let h = cell.half_extents;
        let shape = Cuboid::new(parry3d::math::Vector::new(h.x, h.y, h.z));
        let Some(contact) = scene
            .object
            .shape
            .contact(&object_pose, &shape, &pose, reach)
        else {
            continue;
        };
        let distance = contact.dist.max(0.0);
        if distance > reach {
            continue;
        }
        readings[cell.index] = (1.0 - distance / reach).max(1e-3);
        contacts.push(TactileContact {
            cell: cell.index,
            position: Point3::from(cell_in_hand.translation.vector),
            normal: world_to_hand.rotation * from_vec(contact.normal2),
        });
    }
    TactileReading { readings, contacts }
}
