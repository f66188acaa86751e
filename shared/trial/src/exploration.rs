//! Exploring the local geometry around a grasp (the paper's Section IV-C): a pattern of small
//! hand motions around the current grasp, each a guarded approach and a light closure
//! (`Hand::close`, to touch), and the points the tactile cells felt, with the pads' normals from the
//! joints (never from the object), all in the hand frame of the grasp being explored.
//!
//! The pattern shifts the hand across the pads (along the palm's x), along the fingers'
//! closing plane (the palm's y), and away from the object along the approach (so that the
//! fingertips land further round it), and turns it a little about the approach axis: each
//! move makes the flat pads touch the surface somewhere else, and together they cover a
//! patch of it rather than a line.

use crate::hand::{Hand, HandError};
use ipc::{ExplorationResult, Header, TactileFrame};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One exploration move: the goal shifted and turned in the hand frame of the grasp.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ExplorationMove {
    /// Shift of the hand, mm, in the grasp's hand frame (z: along the approach; negative is
    /// away from the object).
    pub offset_mm: [f32; 3],
    /// Turn about the approach axis, deg.
    pub turn_deg: f32,
}

/// The pattern of moves, and how far behind each goal the guarded approach starts.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ExplorationPattern {
    pub moves: Vec<ExplorationMove>,
    pub backoff_mm: f32,
    /// How far from a cell the surface is when its reading falls to 0, mm: the pads' sensing
    /// range (the simulated pads': 1 mm, `sim_world::TactileSettings::active_distance_mm`).
    pub sensing_range_mm: f32,
}

impl Default for ExplorationPattern {
    /// Fifteen moves: the grasp itself, across the pads +-10 mm, along the closing plane
    /// +-8, +-16 and +-24 mm (the fingertips land further round a curved side), away from the object 8 and 16 mm, turned +-10 deg, and two diagonals.
    fn default() -> Self {
        let m = |x: f32, y: f32, z: f32, t: f32| ExplorationMove {
            offset_mm: [x, y, z],
            turn_deg: t,
        };
        ExplorationPattern {
            moves: vec![
                m(0.0, 0.0, 0.0, 0.0),
                m(10.0, 0.0, 0.0, 0.0),
                m(-10.0, 0.0, 0.0, 0.0),
                m(0.0, 8.0, 0.0, 0.0),
                m(0.0, -8.0, 0.0, 0.0),
                m(0.0, 16.0, 0.0, 0.0),
                m(0.0, -16.0, 0.0, 0.0),
                m(0.0, 24.0, 0.0, 0.0),
                m(0.0, -24.0, 0.0, 0.0),
                m(0.0, 0.0, -8.0, 0.0),
                m(0.0, 0.0, -16.0, 0.0),
                m(0.0, 0.0, 0.0, 10.0),
                m(0.0, 0.0, 0.0, -10.0),
                m(8.0, 8.0, -8.0, 0.0),
                m(-8.0, -8.0, -8.0, 0.0),
            ],
            backoff_mm: 30.0,
            sensing_range_mm: 1.0,
        }
    }
}

impl ExplorationMove {
    /// The move as a hand motion in the grasp's hand frame.
    pub fn motion(&self) -> Isometry3<f32> {
        let [x, y, z] = self.offset_mm;
        Isometry3::from_parts(
            Translation3::new(x, y, z),
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.turn_deg.to_radians()),
        )
    }
}

/// A point the pads felt, in the explored grasp's hand frame: the active cell's face on the
/// pad surface, the pad's outward normal there (from the joints), and the pad (0..=2 the
/// fingertips of F1..F3, 3 the palm).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FeltPoint {
    pub position: [f32; 3],
    pub pad_normal: [f32; 3],
    pub pad: u8,
}

/// What an exploration found: every point felt, and how many moves could be made.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct Exploration {
    pub points: Vec<FeltPoint>,
    pub moves: usize,
    pub blocked_moves: usize,
}

/// The points of one frame, in the hand frame `base` (world) of the grasp being explored:
/// for each active cell, the surface point its reading says, `(1 - reading) * range_mm`
/// out from the cell's face along the pad's normal.
///
/// A flat pad tangent to a curved surface has every cell within the sensing range active
/// (on a 50 mm radius, a strip 20 mm wide within 1 mm): the cells themselves lie on the pad,
/// and a patch fitted to them comes out flatter than the object. The reading says how far
/// each cell is from the surface, which puts the points back on it.
pub fn felt_points(frame: &TactileFrame, base: &Isometry3<f32>, range_mm: f32) -> Vec<FeltPoint> {
    let joints = hand::HandJoints::from_recorded(frame.joints);
    let links = hand::kinematics::link_poses(&joints);
    let cells = hand::tactile_cells();
    let to_base = base.inverse() * hand::pose_from_array(&frame.hand_pose);
    let (_, ids) = frame.active_contacts();
    let pad_of = |index: usize| (index / hand::CELLS_PER_PAD).min(3);
    let mut strongest = [0.0f32; 4];
    for &id in ids {
        let i = id as usize;
        if let Some(r) = frame.readings.get(i) {
            strongest[pad_of(i)] = strongest[pad_of(i)].max(*r);
        }
    }
    ids.iter()
        .filter_map(|&id| cells.get(id as usize))
        .filter(|cell| {
            let r = frame.readings[cell.index];
            r > 0.0 && r >= MIN_READING.min(MIN_SHARE_OF_STRONGEST * strongest[pad_of(cell.index)])
        })
        .map(|cell| {
            let link = links[cell.link.index()];
            let gap = (1.0 - frame.readings[cell.index]).clamp(0.0, 1.0) * range_mm;
            let face = cell.centre + cell.normal.component_mul(&cell.half_extents);
            let surface = face + cell.normal * gap;
            let position = to_base * (link * Point3::from(surface.coords));
            let normal = to_base.rotation * (link.rotation * cell.normal);
            FeltPoint {
                position: position.coords.into(),
                pad_normal: normal.into(),
                pad: pad_of(cell.index) as u8,
            }
        })
        .collect()
}

/// A move blocked from close by starts this far back, mm (the trial's first approach).
const FAR_BACKOFF_MM: f32 = 120.0;

/// Cells read below this are left out: a reading is the distance to the nearest point of the
/// cell, which on a pad tilted to the surface is its edge, not its centre; the weaker the
/// reading, the farther the centre may be from where the reading puts the surface.
const MIN_READING: f32 = 0.5;

/// ... unless the pad's strongest reading is itself weak: then the cells within this share
/// of it are kept. Closing to touch in the dynamic world stops each finger at its first
/// contact, with readings of 0.1 to 0.35: the fixed 0.5 alone left out every cell, and every
/// exploration there felt nothing. A closure that presses reads near 1, where this share
/// asks more than 0.5 and the fixed floor decides.
const MIN_SHARE_OF_STRONGEST: f32 = 0.6;

/// Explores around the grasp at `goal` (world) with `spread`: for every move of the pattern,
/// open, guarded approach to the moved goal, a light closure, the points felt. `base` is the
/// hand pose (world) of the grasp being explored, whose frame the points are given in. The
/// hand is left open; a move whose approach cannot start is skipped.
pub fn explore<H: Hand>(
    hand: &mut H,
    goal: &Isometry3<f32>,
    base: &Isometry3<f32>,
    spread: f32,
    pattern: &ExplorationPattern,
) -> Result<Exploration, HandError> {
    let mut out = Exploration::default();
    for m in &pattern.moves {
        hand.open();
        let target = goal * m.motion();
        // From close by, or (the object may stand nearer than the goal expects) from as far
        // back as a first approach starts.
        let moved = hand
            .guarded_move(&target, spread, pattern.backoff_mm)
            .or_else(|_| hand.guarded_move(&target, spread, FAR_BACKOFF_MM));
        match moved {
            Ok(()) => {}
            Err(HandError::Blocked { .. }) => {
                out.blocked_moves += 1;
                continue;
            }
            Err(e) => return Err(e),
        }
        let frame = hand.close()?;
        out.points
            .extend(felt_points(&frame, base, pattern.sensing_range_mm));
        out.moves += 1;
    }
    hand.open();
    Ok(out)
}

impl Exploration {
    /// The exploration as the wire carries it to the experience query: the points (as many as
    /// fit), the moves, and the world's vertical and table in the explored grasp's hand frame
    /// `goal` (world).
    pub fn to_message(
        &self,
        header: Header,
        spread: f32,
        goal: &Isometry3<f32>,
        on_table: bool,
    ) -> ExplorationResult {
        let mut result = ExplorationResult::empty(header, spread);
        let to_hand = goal.inverse();
        result.gravity = (to_hand.rotation * -Vector3::z()).into();
        result.on_table = on_table as u32;
        result.table_point_mm = (to_hand * Point3::origin()).coords.into();
        result.table_normal = (to_hand.rotation * Vector3::z()).into();
        result.moves = self.moves as u32;
        result.blocked_moves = self.blocked_moves as u32;
        for p in &self.points {
            if !result.push(p.position, p.pad_normal, p.pad) {
                break;
            }
        }
        result
    }
}
