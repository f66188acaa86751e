//! Contacts between the hand's links and an object in a scene, hand frame: what the grasp
//! analysis takes, for a model closed on by the planner as for the true scene. Not what the
//! pads sense (that is the simulated world's `sensing`).

use crate::closure::HandSimulator;
use crate::scene::Scene;
use grasp_quality::{spread_out, ObjectContact};
use hand::parry_bridge::{from_glam_point, from_vec, to_glam_point, to_pose};
use hand::{HandJoints, LinkId};
use nalgebra::Isometry3;

/// A gripping-surface sample this close to the object is part of the contact patch, mm.
const PATCH_DISTANCE_MM: f32 = 1.0;

impl HandSimulator {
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
