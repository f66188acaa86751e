//! Every number of the Barrett BH8-280 model, in one place, with its source.
//!
//! Sources (see `../shared/reference/barrett-bh8-280.md`):
//! - [G] GraspIt! `models/robots/BarrettBH8_280/BarrettBH8_280.xml` (kinematics, DH rows),
//! - [GT] GraspIt! `BarrettBH8_280_Tactile.xml` (tactile cell boxes),
//! - [R] ROS `bh282.urdf.xacro` (joint ranges of the distal joint).
//!
//! Where [G] and the older GraspIt! model disagree we take [G] (the BH8-280 is the hand the
//! paper used). Lengths in mm, angles in radians.

use std::f32::consts::PI;

const DEG: f32 = PI / 180.0;

/// Knuckle (spread axis) positions of F1 and F2, and the proximal joint of F3, in the palm
/// frame [G]: F1 (+25, 0, -3.32), F2 (-25, 0, -3.32), F3 (0.8, -50, -3.05).
pub const F1_BASE: [f32; 3] = [25.0, 0.0, -3.32];
pub const F2_BASE: [f32; 3] = [-25.0, 0.0, -3.32];
pub const F3_BASE: [f32; 3] = [0.8, -50.0, -3.05];

/// Offset from the spread axis to the proximal joint of F1 and F2 (DH `a` of the spread
/// joint) [G].
pub const SPREAD_LINK_MM: f32 = 50.0;

/// Offset of the proximal joint along its own axis (DH `d` of the proximal joint of F1/F2) [G].
pub const PROXIMAL_AXIS_OFFSET_MM: f32 = -0.8;

/// Length of the proximal link, knuckle to distal joint (DH `a` of the proximal joint) [G].
pub const PROXIMAL_LENGTH_MM: f32 = 70.0;

/// Offset of the distal link along its axis (DH `d` of the distal joint) [G].
pub const DISTAL_AXIS_OFFSET_MM: f32 = 0.2;

/// How far the distal link's geometry reaches past its joint [G, link3 geometry].
pub const DISTAL_REACH_MM: f32 = 59.0;

/// Constant angle offset of the proximal joint: 0. [G] writes `d1-2.46`, but GraspIt!'s
/// parser (`RevoluteJoint::initJointFromXml`) reads only a `*` ratio and a `+` offset after
/// the DOF, so GraspIt! itself runs the proximal with no offset; Barrett's own DH table has
/// 0 too. We follow both.
pub const PROXIMAL_THETA_OFFSET: f32 = 0.0;

/// Constant angle offset of the distal joint: theta = d/3 + 42.46 deg [G].
pub const DISTAL_THETA_OFFSET: f32 = 42.46 * DEG;

/// Distal joint follows the proximal one with this ratio while the finger closes freely:
/// GraspIt!'s `d/3`, and Barrett's drive ratios 125 : 93.75 give the same 1/3 [G].
pub const DISTAL_COUPLING: f32 = 1.0 / 3.0;

/// Spread range of F1/F2: 0..180 deg [G].
pub const SPREAD_RANGE: (f32, f32) = (0.0, PI);

/// Proximal joint range: 0..140 deg [G, R].
pub const PROXIMAL_RANGE: (f32, f32) = (0.0, 140.0 * DEG);

/// Distal joint range, relative to its constant offset: 0..0.84 rad (48 deg) [R]. The coupled
/// value d/3 reaches 46.7 deg at the proximal limit, so the TorqueSwitch breakaway has a few
/// degrees left even then.
pub const DISTAL_RANGE: (f32, f32) = (0.0, 0.84);

/// Palm: about 89 mm across x [G]; the extent along y and the thickness are ours (the palm
/// reaches the knuckles of F1/F2 and F3 at y = +-50). The palm surface is the plane z = 0.
pub const PALM_HALF_EXTENTS_MM: [f32; 3] = [44.5, 45.0, 15.0];

/// Proximal link cross-section, ours: 25 mm wide along the joint axis, 18 mm thick.
pub const PROXIMAL_HALF_WIDTH_MM: f32 = 12.5;
pub const PROXIMAL_HALF_THICKNESS_MM: f32 = 9.0;
/// How far the proximal link's inner (pad-side) face lies in front of its joint axis, ours:
/// the axes sit 3.05 to 3.32 mm behind the palm surface [G], so an inner face 3.3 mm in front
/// of the axis lies flush with the palm when the finger is open flat (as GraspIt! runs it,
/// with no proximal offset) and the palm can lie flat on a face wider than itself.
pub const PROXIMAL_INNER_FACE_MM: f32 = 3.3;

/// Fingertip pad rows along the distal link, from its joint [GT]: five rows of 5.5 from
/// x = 19.5 to 49, then rows of 3.0, 2.5 and 1.75 ending at 57.5 (denser towards the tip).
pub const FINGERTIP_ROWS_X_MM: [(f32, f32); 8] = [
    (19.5, 25.0),
    (25.5, 31.0),
    (31.5, 37.0),
    (37.5, 43.0),
    (43.5, 49.0),
    (49.5, 52.5),
    (53.0, 55.5),
    (55.75, 57.5),
];

/// Height band (distance from the link axis towards the pad side) of each fingertip row, as
/// [GT] gives every one: y 9..12 along the straight part, then 8..11, 6.5..9.5, 2..8 and
/// 0.5..5.5 as the pad curves towards the tip.
pub const FINGERTIP_ROWS_Y_MM: [(f32, f32); 8] = [
    (9.0, 12.0),
    (9.0, 12.0),
    (9.0, 12.0),
    (9.0, 12.0),
    (8.0, 11.0),
    (6.5, 9.5),
    (2.0, 8.0),
    (0.5, 5.5),
];

/// Fingertip pad columns across the link, along its joint axis [GT].
pub const FINGERTIP_COLUMNS_Z_MM: [(f32, f32); 3] = [(-7.5, -2.85), (-2.35, 2.35), (2.85, 7.55)];

/// Palm cells: 10 x 10 mm with 1 mm gaps, in rows of 5, 7, 7, 5, spanning x +-38 and
/// y +-21.5 [GT]. Rows run along x; the outer rows (y = +-16.5) hold five cells.
pub const PALM_CELL_MM: f32 = 10.0;
pub const PALM_CELL_GAP_MM: f32 = 1.0;
pub const PALM_ROW_COUNTS: [usize; 4] = [5, 7, 7, 5];

/// Thickness we give a palm cell below the palm surface. [GT]'s palm boxes span z -1..3: they
/// collect GraspIt!'s contact points, which lie on the link surface, with 3 mm of tolerance
/// outside it. Our cells sense by distance instead (active when the object is within
/// `TactileSettings::active_distance_mm` of the box), so a box reaching 3 mm proud of the
/// palm would sense objects 4 mm away from it; the box stops at the surface (-1..0) and the
/// active distance is the tolerance.
pub const PALM_CELL_DEPTH_MM: f32 = 1.0;
