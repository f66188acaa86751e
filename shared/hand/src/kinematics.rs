//! Forward kinematics of the BH8-280: spread, proximal and distal joints to link frames.
//!
//! The hand (palm) frame is GraspIt!'s: origin at the palm centre, z out of the palm (the
//! approach direction), F3 on the -y side, F1 (+x) and F2 (-x) on the +y side at spread 0.
//!
//! Each finger gets a base frame at its knuckle: x points outward along the open finger,
//! y = palm z (the side the finger closes towards, where its pad faces), z = the proximal
//! joint axis. This is the frame GraspIt!'s DH chain reaches after the spread joint, written
//! out directly so that every finger shares one chain:
//! `proximal = base * Rz(theta_p) * Tz(d_p)` (no offset: see `barrett::PROXIMAL_THETA_OFFSET`),
//! `distal = proximal * Tx(70) * Rz(theta_d + 42.46 deg) * Tz(0.2)`.

use crate::barrett;
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One of the three fingers. F1 and F2 share the spread joint; F3 has none.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Finger {
    F1,
    F2,
    F3,
}

impl Finger {
    pub const ALL: [Finger; 3] = [Finger::F1, Finger::F2, Finger::F3];

    pub fn index(self) -> usize {
        self as usize
    }
}

/// The seven rigid links that can touch an object.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum LinkId {
    Palm,
    Proximal(Finger),
    Distal(Finger),
}

impl LinkId {
    /// Palm, then proximal and distal link of F1, F2, F3; `index()` follows this order.
    pub const ALL: [LinkId; 7] = [
        LinkId::Palm,
        LinkId::Proximal(Finger::F1),
        LinkId::Distal(Finger::F1),
        LinkId::Proximal(Finger::F2),
        LinkId::Distal(Finger::F2),
        LinkId::Proximal(Finger::F3),
        LinkId::Distal(Finger::F3),
    ];

    pub fn index(self) -> usize {
        match self {
            LinkId::Palm => 0,
            LinkId::Proximal(f) => 1 + 2 * f.index(),
            LinkId::Distal(f) => 2 + 2 * f.index(),
        }
    }

    pub fn finger(self) -> Option<Finger> {
        match self {
            LinkId::Palm => None,
            LinkId::Proximal(f) | LinkId::Distal(f) => Some(f),
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            LinkId::Palm => "palm",
            LinkId::Proximal(Finger::F1) => "f1_proximal",
            LinkId::Distal(Finger::F1) => "f1_distal",
            LinkId::Proximal(Finger::F2) => "f2_proximal",
            LinkId::Distal(Finger::F2) => "f2_distal",
            LinkId::Proximal(Finger::F3) => "f3_proximal",
            LinkId::Distal(Finger::F3) => "f3_distal",
        }
    }
}

/// Number of joint values the paper records for the Barrett hand (N = 7).
pub const RECORDED_JOINTS: usize = 7;

/// Joint state of the hand, radians. `distal` is the distal joint angle relative to its
/// constant 42.46 deg offset; it equals `proximal / 3` while a finger closes freely and grows
/// beyond that after the TorqueSwitch breakaway.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct HandJoints {
    pub spread: f32,
    pub proximal: [f32; 3],
    pub distal: [f32; 3],
}

/// A joint value outside the hand's range, or not a number.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum JointError {
    #[error("joint {name} = {value} rad is outside {min}..{max} rad")]
    OutOfRange {
        name: &'static str,
        value: f32,
        min: f32,
        max: f32,
    },
}

impl HandJoints {
    /// Fingers fully open (flat) at the given spread.
    pub fn open(spread: f32) -> Self {
        HandJoints {
            spread,
            proximal: [0.0; 3],
            distal: [0.0; 3],
        }
    }

    /// The 7 recorded values: spread, proximal F1..F3, distal F1..F3.
    pub fn recorded(&self) -> [f32; RECORDED_JOINTS] {
        let [p1, p2, p3] = self.proximal;
        let [d1, d2, d3] = self.distal;
        [self.spread, p1, p2, p3, d1, d2, d3]
    }

    pub fn from_recorded(v: [f32; RECORDED_JOINTS]) -> Self {
        HandJoints {
            spread: v[0],
            proximal: [v[1], v[2], v[3]],
            distal: [v[4], v[5], v[6]],
        }
    }

    /// Checks every joint against the BH8-280 ranges (and rejects NaN).
    pub fn validate(&self) -> Result<(), JointError> {
        const NAMES: [&str; RECORDED_JOINTS] = [
            "spread",
            "f1_proximal",
            "f2_proximal",
            "f3_proximal",
            "f1_distal",
            "f2_distal",
            "f3_distal",
        ];
        let tolerance = 1e-4;
        for (i, value) in self.recorded().into_iter().enumerate() {
            let (min, max) = match i {
                0 => barrett::SPREAD_RANGE,
                1..=3 => barrett::PROXIMAL_RANGE,
                _ => barrett::DISTAL_RANGE,
            };
            if value.is_nan() || value < min - tolerance || value > max + tolerance {
                return Err(JointError::OutOfRange {
                    name: NAMES[i],
                    value,
                    min,
                    max,
                });
            }
        }
        Ok(())
    }
}

/// The knuckle frame of a finger in the palm frame (see the module doc for its axes).
pub fn finger_base(finger: Finger, spread: f32) -> Isometry3<f32> {
    let (sin, cos) = spread.sin_cos();
    let (origin, outward) = match finger {
        Finger::F1 => {
            let [x, y, z] = barrett::F1_BASE;
            let out = Vector3::new(sin, cos, 0.0);
            (Vector3::new(x, y, z) + out * barrett::SPREAD_LINK_MM, out)
        }
        Finger::F2 => {
            let [x, y, z] = barrett::F2_BASE;
            let out = Vector3::new(-sin, cos, 0.0);
            (Vector3::new(x, y, z) + out * barrett::SPREAD_LINK_MM, out)
        }
        Finger::F3 => {
            let [x, y, z] = barrett::F3_BASE;
            (Vector3::new(x, y, z), Vector3::new(0.0, -1.0, 0.0))
        }
    };
    let closing_side = Vector3::z();
    let axis = outward.cross(&closing_side);
    let rotation = Rotation3::from_basis_unchecked(&[outward, closing_side, axis]);
    let mut base = Isometry3::from_parts(
        Translation3::from(origin),
        UnitQuaternion::from_rotation_matrix(&rotation),
    );
    // F3's chain in [G] has no DH `d` on its proximal joint; F1/F2 have -0.8.
    if finger != Finger::F3 {
        base *= Translation3::new(
            0.0,
            0.0,
            axis_offset_sign(finger) * barrett::PROXIMAL_AXIS_OFFSET_MM,
        );
    }
    base
}

/// Direction of the DH `d` offsets along a finger's joint axis. [G] applies them along +x for
/// both F1 and F2 at spread 0, which leaves its model 1.2 mm off the mirror symmetry of the
/// real hand; we mirror them for F1 so that F1 and F2 are exact mirror images.
fn axis_offset_sign(finger: Finger) -> f32 {
    if finger == Finger::F1 {
        -1.0
    } else {
        1.0
    }
}

/// Frame of the proximal link: origin on the joint axis at the knuckle, x along the link.
pub fn proximal_frame(finger: Finger, spread: f32, proximal: f32) -> Isometry3<f32> {
    finger_base(finger, spread)
        * UnitQuaternion::from_axis_angle(
            &Vector3::z_axis(),
            proximal + barrett::PROXIMAL_THETA_OFFSET,
        )
}

/// Frame of the distal link: origin on the distal joint axis, x along the link, y towards
/// the tactile pad, z along the joint axis.
pub fn distal_frame(finger: Finger, spread: f32, proximal: f32, distal: f32) -> Isometry3<f32> {
    proximal_frame(finger, spread, proximal)
        * Translation3::new(barrett::PROXIMAL_LENGTH_MM, 0.0, 0.0)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), distal + barrett::DISTAL_THETA_OFFSET)
        * Translation3::new(
            0.0,
            0.0,
            axis_offset_sign(finger) * barrett::DISTAL_AXIS_OFFSET_MM,
        )
}

/// Pose of every link in the hand frame, in `LinkId::ALL` order.
pub fn link_poses(joints: &HandJoints) -> [Isometry3<f32>; 7] {
    let mut poses = [Isometry3::identity(); 7];
    for finger in Finger::ALL {
        let i = finger.index();
        let (p, d) = (joints.proximal[i], joints.distal[i]);
        poses[LinkId::Proximal(finger).index()] = proximal_frame(finger, joints.spread, p);
        poses[LinkId::Distal(finger).index()] = distal_frame(finger, joints.spread, p, d);
    }
    poses
}

/// The fingertip point: the end of the distal link on its axis, in the hand frame.
pub fn fingertip(finger: Finger, joints: &HandJoints) -> Point3<f32> {
    let i = finger.index();
    distal_frame(finger, joints.spread, joints.proximal[i], joints.distal[i])
        * Point3::new(barrett::DISTAL_REACH_MM, 0.0, 0.0)
}
