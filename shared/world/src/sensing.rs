//! What the hand senses once closed: the 96 tactile readings with the contacts of the
//! active cells, and (for the grasp analysis, not visible to the pipeline) the contacts of
//! every link with the object.

use crate::closure::HandSimulator;
use crate::scene::Scene;
use grasp_quality::{spread_out, ObjectContact};
use hand::parry_bridge::{from_glam_point, from_vec, to_glam_point, to_pose};
use hand::{tactile_cells, HandJoints, LinkId, CELL_COUNT};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::shape::Cuboid;
use serde::{Deserialize, Serialize};

/// A gripping-surface sample this close to the object is part of the contact patch, mm.
const PATCH_DISTANCE_MM: f32 = 1.0;

/// Parameters of the simulated tactile pads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TactileSettings {
    /// A cell is active when the object surface is within this distance of it, mm. Its
    /// reading falls from 1 (touching) to 0 at this distance.
    pub active_distance_mm: f32,
}

impl Default for TactileSettings {
    fn default() -> Self {
        TactileSettings {
            active_distance_mm: 1.0,
        }
    }
}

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

impl HandSimulator {
    /// Reads the tactile pads of a hand at `hand_pose` (world) with `joints`.
    pub fn read_tactile(
        &self,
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
            let c = &self.colliders[link.index()];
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

    /// Contacts between the links and the object, hand frame: for each touching link, the
    /// patch where its gripping surface lies within `patch_distance_mm` of the object, as up
    /// to three of its points spread as far apart as possible (a line or face contact must
    /// resist torques about it, which one point cannot); a link touching with an edge away
    /// from its gripping surface gives its single nearest point.
    pub fn object_contacts(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        joints: &HandJoints,
    ) -> Vec<ObjectContact> {
        let link_poses = hand::kinematics::link_poses(joints);
        let world_to_hand = hand_pose.inverse();
        let object_pose = to_pose(&scene.object_pose);
        let object = &scene.object.shape;
        let touching = 2.0 * self.settings.contact_tolerance_mm;
        let mut out = Vec::new();
        for link in LinkId::ALL {
            let c = &self.colliders[link.index()];
            let link_in_world = hand_pose * link_poses[link.index()];
            let pose = c.shape_pose(&link_in_world);
            let Some(nearest) = object.contact(&object_pose, c.shape.as_ref(), &pose, touching)
            else {
                continue;
            };
            let mut patch = Vec::new();
            for sample in &c.surface_samples {
                let p = to_glam_point(&(link_in_world * sample));
                let projection = object.project_point(&object_pose, p);
                let offset = p - projection.point;
                let distance = offset.length();
                if distance > PATCH_DISTANCE_MM {
                    continue;
                }
                let outward = if distance > 1e-4 {
                    let n = offset / distance;
                    if projection.is_inside {
                        -n
                    } else {
                        n
                    }
                } else {
                    nearest.normal2
                };
                patch.push(ObjectContact {
                    link,
                    position: world_to_hand * from_glam_point(projection.point),
                    normal: world_to_hand.rotation * from_vec(outward),
                });
            }
            if patch.is_empty() {
                patch.push(ObjectContact {
                    link,
                    position: world_to_hand * from_glam_point(nearest.point2),
                    normal: world_to_hand.rotation * from_vec(nearest.normal2),
                });
            }
            out.extend(spread_out(patch, 3));
        }
        out
    }

    /// The deepest overlap between any link and the object, mm (0 when none overlaps).
    pub fn max_penetration(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        joints: &HandJoints,
    ) -> f32 {
        let link_poses = hand::kinematics::link_poses(joints);
        let object_pose = to_pose(&scene.object_pose);
        LinkId::ALL
            .iter()
            .filter_map(|&link| {
                let c = &self.colliders[link.index()];
                let pose = c.shape_pose(&(hand_pose * link_poses[link.index()]));
                scene
                    .object
                    .shape
                    .contact(&object_pose, c.shape.as_ref(), &pose, 0.0)
                    .map(|contact| (-contact.dist).max(0.0))
            })
            .fold(0.0, f32::max)
    }
}
