//! Grasps defined in the object frame: a hand pose and a spread. The planner turns one into
//! a hand pose in the world from the object's (estimated) pose.

use crate::object::Primitive;
use nalgebra::{Isometry3, Matrix3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A grasp: where the hand goes relative to the object, and its spread.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspPose {
    /// Hand (palm) frame in the object frame. The hand approaches along its z axis and
    /// stops there, or earlier at first contact.
    pub hand_in_object: Isometry3<f32>,
    /// Spread of F1/F2, radians.
    pub spread: f32,
}

/// A grasp as written in a config file: the palm centre, the approach direction (the palm
/// normal, hand z) and the hand's y axis (from F3 towards F1/F2), all in the object frame.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GraspSpec {
    /// Palm centre in the object frame, mm.
    pub position_mm: [f32; 3],
    /// Approach direction (hand z) in the object frame; need not be unit length.
    pub approach: [f32; 3],
    /// Hand y axis in the object frame (F3 on its negative side); made orthogonal to
    /// `approach`.
    pub palm_y: [f32; 3],
    /// Spread of F1/F2, degrees (0..180).
    #[serde(default)]
    pub spread_deg: f32,
}

/// A grasp spec that does not define a pose.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum GraspError {
    #[error("grasp {field} = {value:?} is not a usable direction (zero, not finite, or parallel to approach)")]
    BadAxis {
        field: &'static str,
        value: [f32; 3],
    },
    #[error("grasp position_mm = {0:?} is not finite")]
    BadPosition([f32; 3]),
    #[error("grasp spread_deg = {0} is outside 0..180")]
    BadSpread(f32),
}

impl GraspSpec {
    pub fn to_pose(&self) -> Result<GraspPose, GraspError> {
        let z = Vector3::from(self.approach);
        if !z.iter().all(|v| v.is_finite()) || z.norm() < 1e-6 {
            return Err(GraspError::BadAxis {
                field: "approach",
                value: self.approach,
            });
        }
        let z = z.normalize();
        let y_raw = Vector3::from(self.palm_y);
        let y = y_raw - z * z.dot(&y_raw);
        if !y.iter().all(|v| v.is_finite()) || y.norm() < 1e-3 * y_raw.norm().max(1e-6) {
            return Err(GraspError::BadAxis {
                field: "palm_y",
                value: self.palm_y,
            });
        }
        let y = y.normalize();
        if !self.position_mm.iter().all(|v| v.is_finite()) {
            return Err(GraspError::BadPosition(self.position_mm));
        }
        if !(0.0..=180.0).contains(&self.spread_deg) {
            return Err(GraspError::BadSpread(self.spread_deg));
        }
        let x = y.cross(&z);
        let rotation = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
        Ok(GraspPose {
            hand_in_object: Isometry3::from_parts(
                Translation3::from(Vector3::from(self.position_mm)),
                UnitQuaternion::from_rotation_matrix(&rotation),
            ),
            spread: self.spread_deg.to_radians(),
        })
    }
}

/// Names of the grasps a primitive may have, the default first; `primitive_grasp` says
/// which ones a given primitive has.
pub const PRIMITIVE_GRASPS: [&str; 10] = [
    "side",
    "side_spread",
    "side_wide",
    "pinch",
    "side_tilt",
    "side_across",
    "side_low",
    "side_high",
    "top",
    "top_spread",
];

/// How far the palm stands off the surface in `pinch`, mm: far enough that the fingertips,
/// not the palm or the proximal links, make the grasp (a Barrett's distal pads reach about
/// 110 mm from the palm; the planned grasps on meshes look like this).
pub const PINCH_STANDOFF_MM: f32 = 25.0;

/// A named grasp on a primitive, after the paper's Fig. 4, or None when the primitive does
/// not have it (a grasp that its symmetry makes the same as another, or that does not fit).
///
/// `side` (the default): the hand approaches horizontally (+y) at mid-height with the palm
/// against the object and closes its fingers around it in the horizontal plane; on a box this
/// pinches across the width. On a sphere, F1 and F2 are spread to 90 deg so that they wrap
/// the equator from both sides while F3 closes over the top: a spread-0 side grasp would put
/// the lower finger under the table for spheres below 75 mm. `top`: from above, palm down.
///
/// The others are the side grasp varied, for a database with several stable grasps per
/// model (each kept only when it holds): `side_spread` and `side_wide` spread F1 and F2 by
/// 30 and 60 deg (on a sphere 60 and 120); `pinch` stands the palm off by
/// `PINCH_STANDOFF_MM` (a fingertip grasp); `side_tilt` rolls the hand 30 deg about its
/// approach, so the fingers close on a slant (not on a sphere, where it is the side grasp
/// again); `side_across` (boxes) approaches the narrow face along +x and pinches across the
/// depth; `side_low` and `side_high` (ellipsoids, whose section changes with height) grasp
/// at 30% and 70% of the height; `top_spread` is the top grasp with F1 and F2 spread by
/// 60 deg, three fingers round the rim. Every grasp on a cylinder or sphere at another azimuth is
/// one of these turned about the vertical: the same touch.
pub fn primitive_grasp(primitive: &Primitive, name: &str) -> Option<GraspSpec> {
    let (depth_half, height) = match *primitive {
        Primitive::Box { depth, height, .. } => (depth / 2.0, height),
        Primitive::Cylinder { diameter, height } => (diameter / 2.0, height),
        Primitive::Ellipsoid { a, b, .. } => (b, 2.0 * a),
        Primitive::Sphere { diameter } => (diameter / 2.0, diameter),
    };
    let sphere = matches!(primitive, Primitive::Sphere { .. });
    let side = |height_fraction: f32, standoff: f32, spread_deg: f32| GraspSpec {
        position_mm: [0.0, -depth_half - standoff, height * height_fraction],
        approach: [0.0, 1.0, 0.0],
        palm_y: if sphere {
            [0.0, 0.0, -1.0]
        } else {
            [1.0, 0.0, 0.0]
        },
        spread_deg,
    };
    let spread_deg = if sphere { 90.0 } else { 0.0 };
    match name {
        "side" => Some(side(0.5, 0.0, spread_deg)),
        "side_spread" => Some(side(0.5, 0.0, if sphere { 60.0 } else { 30.0 })),
        "side_wide" => Some(side(0.5, 0.0, if sphere { 120.0 } else { 60.0 })),
        "pinch" => Some(side(0.5, PINCH_STANDOFF_MM, spread_deg)),
        "side_tilt" if !sphere => {
            let roll = 30f32.to_radians();
            Some(GraspSpec {
                palm_y: [roll.cos(), 0.0, roll.sin()],
                ..side(0.5, 0.0, spread_deg)
            })
        }
        "side_across" => match *primitive {
            Primitive::Box { width, height, .. } => Some(GraspSpec {
                position_mm: [-width / 2.0, 0.0, height / 2.0],
                approach: [1.0, 0.0, 0.0],
                palm_y: [0.0, 1.0, 0.0],
                spread_deg: 0.0,
            }),
            _ => None,
        },
        "side_low" | "side_high" if matches!(primitive, Primitive::Ellipsoid { .. }) => Some(side(
            if name == "side_low" { 0.3 } else { 0.7 },
            0.0,
            spread_deg,
        )),
        "top" | "top_spread" => Some(GraspSpec {
            position_mm: [0.0, 0.0, height],
            approach: [0.0, 0.0, -1.0],
            palm_y: [1.0, 0.0, 0.0],
            spread_deg: if name == "top" { 0.0 } else { 60.0 },
        }),
        _ => None,
    }
}
