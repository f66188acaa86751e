//! The Barrett's two eigengrasps and the hand's virtual contacts.
//!
//! The BH8-280 has one spread joint and three coupled fingers, so its posture space is
//! already two-dimensional: spread, and closure (every proximal joint at the same fraction of
//! its range, each distal at 1/3 of its proximal, as the free-closing TorqueSwitch drives
//! it). GraspIt!'s eigengrasp planner searches the same two amplitudes for this hand.
//!
//! Virtual contacts are the points where the hand wants to touch: the palm centre, the middle
//! of each proximal link's inner face and of each fingertip pad, each with the outward normal
//! of its surface (in the hand frame). The contact energy pulls them onto the surface with
//! their normals facing it.

use hand::{barrett, kinematics, Finger, HandJoints, LinkId};
use nalgebra::{Isometry3, Point3, Vector3};

/// The hand's posture in eigengrasp amplitudes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Posture {
    /// Spread of F1/F2, radians (0..pi).
    pub spread: f32,
    /// Closure, 0 (open flat) .. 1 (every proximal at its limit).
    pub closure: f32,
}

impl Posture {
    pub fn clamped(self) -> Self {
        Posture {
            spread: self
                .spread
                .clamp(barrett::SPREAD_RANGE.0, barrett::SPREAD_RANGE.1),
            closure: self.closure.clamp(0.0, 1.0),
        }
    }

    /// The joints of this posture.
    pub fn joints(&self) -> HandJoints {
        let proximal = self.closure * barrett::PROXIMAL_RANGE.1;
        let distal = (proximal * barrett::DISTAL_COUPLING).min(barrett::DISTAL_RANGE.1);
        HandJoints {
            spread: self.spread,
            proximal: [proximal; 3],
            distal: [distal; 3],
        }
    }
}

/// A point of the hand that should touch the object, in its link's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct VirtualContact {
    pub link: LinkId,
    pub point: Point3<f32>,
    /// Outward normal of the link surface there (towards the object when grasping).
    pub normal: Vector3<f32>,
    /// Its weight in the energy.
    pub weight: f32,
}

/// Weight of a proximal link's contact: a wrap uses them, a fingertip grasp does not.
const PROXIMAL_WEIGHT: f32 = 0.3;

/// The seven virtual contacts: palm, then each finger's proximal and fingertip.
pub fn virtual_contacts() -> Vec<VirtualContact> {
    let mut out = vec![VirtualContact {
        link: LinkId::Palm,
        point: Point3::origin(),
        normal: Vector3::z(),
        weight: 1.0,
    }];
    // Middle of the fingertip pad's long rows (19.5 .. 49 mm along the link), on its face.
    let pad_x = (barrett::FINGERTIP_ROWS_X_MM[0].0 + barrett::FINGERTIP_ROWS_X_MM[4].1) / 2.0;
    let pad_y = barrett::FINGERTIP_ROWS_Y_MM[0].1;
    for finger in Finger::ALL {
        out.push(VirtualContact {
            link: LinkId::Proximal(finger),
            point: Point3::new(
                barrett::PROXIMAL_LENGTH_MM / 2.0,
                barrett::PROXIMAL_INNER_FACE_MM,
                0.0,
            ),
            normal: Vector3::y(),
            weight: PROXIMAL_WEIGHT,
        });
        out.push(VirtualContact {
            link: LinkId::Distal(finger),
            point: Point3::new(pad_x, pad_y, 0.0),
            normal: Vector3::y(),
            weight: 1.0,
        });
    }
    out
}

/// The virtual contacts placed in the target frame for a hand pose and posture: (point,
/// normal, weight) each.
pub fn place_contacts(
    contacts: &[VirtualContact],
    hand_pose: &Isometry3<f32>,
    joints: &HandJoints,
) -> Vec<(Point3<f32>, Vector3<f32>, f32)> {
    let poses = kinematics::link_poses(joints);
    contacts
        .iter()
        .map(|c| {
            let pose = hand_pose * poses[c.link.index()];
            (pose * c.point, pose.rotation * c.normal, c.weight)
        })
        .collect()
}
