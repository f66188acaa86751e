//! What the database holds, as flat arrays of plain numbers (contacts as one array plus
//! offsets), not a Vec per record: rkyv then validates it in microseconds and the query reads
//! it in place.
//!
//! Units: mm, radians. Poses are `[x, y, z, qw, qx, qy, qz]`. Tactile readings are quantised
//! to u8 (reading * 255). Contact normals are quantised to i8 (component * 127).

use rkyv::{Archive, Deserialize, Serialize};

/// Tactile readings per grasp (K = 96).
pub const READINGS: usize = hand::CELL_COUNT;
/// Joint values per grasp (N = 7).
pub const JOINTS: usize = hand::RECORDED_JOINTS;
/// Numbers per adjustment: position (3), orientation quaternion wxyz (4), spread (1).
pub const ADJUSTMENT_LEN: usize = 8;
/// Numbers per grid perturbation: x mm, y mm, theta rad, spread offset rad.
pub const PERTURBATION_LEN: usize = 4;
/// Tactile pads: F1, F2, F3 fingertips, palm (cell index / 24).
pub const PADS: usize = 4;
/// Numbers per entry's pad boxes: for each pad min x, y, z, max x, y, z.
pub const PAD_BOUNDS_LEN: usize = 6 * PADS;
/// Local entries per block of the query's block bounds (3 turns x 3 spreads on the default
/// grid).
pub const BLOCK_ENTRIES: usize = 9;

/// Blocks per group: a second level of bounds, so that a query skips most of the database
/// without looking at every block.
pub const GROUP_BLOCKS: usize = 16;

/// One shape primitive model.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
#[rkyv(derive(Debug))]
#[derive(serde::Serialize, serde::Deserialize)] // `inspect --json`
pub struct ModelRecord {
    /// 0 box (width, depth, height), 1 cylinder (diameter, height, 0), 2 ellipsoid (a, b, c),
    /// 3 sphere (diameter, 0, 0).
    pub kind: u32,
    pub dims_mm: [f32; 3],
}

/// One stable grasp and where its local experience lies in the entry arrays.
#[derive(Archive, Serialize, Deserialize, Debug, Clone, Copy, PartialEq)]
#[rkyv(derive(Debug))]
#[derive(serde::Serialize, serde::Deserialize)] // `inspect --json`
pub struct StableGraspRecord {
    /// Index into `models`.
    pub model: u32,
    /// Index of the candidate grasp name in the build config (`stable_grasps.candidates`).
    pub grasp: u32,
    /// Planned hand pose in the object frame.
    pub hand_pose: [f32; 7],
    /// The 7 joint values after closure.
    pub joints: [f32; JOINTS],
    /// Ferrari-Canny epsilon of the grasp.
    pub epsilon: f32,
    /// First local entry and number of entries.
    pub local_start: u32,
    pub local_count: u32,
}

/// The database content.
#[derive(
    Archive,
    Serialize,
    Deserialize,
    Debug,
    Clone,
    PartialEq,
    Default,
    serde::Serialize,
    serde::Deserialize,
)] // for `inspect --json`
pub struct ExperienceData {
    /// The build config (TOML) the file was built from.
    pub build_config: String,
    pub models: Vec<ModelRecord>,
    pub stable: Vec<StableGraspRecord>,
    /// READINGS per stable grasp.
    pub stable_readings: Vec<u8>,
    /// Contacts of stable grasp i: `stable_contact_offsets[i] .. [i + 1]` (len stable + 1).
    pub stable_contact_offsets: Vec<u32>,
    /// x, y, z per contact, hand frame.
    pub stable_contacts: Vec<f32>,
    pub stable_normals: Vec<i8>,
    /// PAD_BOUNDS_LEN per stable grasp: the box around each pad's contacts (as
    /// `local_pad_bounds`), so that the nearest stable grasp is found without computing
    /// every distance.
    pub stable_pad_bounds: Vec<f32>,
    /// PADS per stable grasp: its contacts on each pad.
    pub stable_pad_counts: Vec<u8>,
    /// PERTURBATION_LEN per local entry: the grid point that made it.
    pub local_perturbations: Vec<f32>,
    /// ADJUSTMENT_LEN per local entry: Adj, the hand motion (hand frame) that undoes it.
    pub local_adjustments: Vec<f32>,
    /// JOINTS per local entry.
    pub local_joints: Vec<f32>,
    /// READINGS per local entry.
    pub local_readings: Vec<u8>,
    /// Contacts of entry j: `local_contact_offsets[j] .. [j + 1]` (len entries + 1).
    pub local_contact_offsets: Vec<u32>,
    /// x, y, z per contact, hand frame.
    pub local_contacts: Vec<f32>,
    pub local_normals: Vec<i8>,
    /// PAD_BOUNDS_LEN per local entry: for each pad (F1, F2, F3 tips, palm) the box around
    /// its contacts (min x y z, max x y z), for the query's lower bounds. A pad without
    /// contacts has an empty box (min = +inf, max = -inf).
    pub local_pad_bounds: Vec<f32>,
    /// PADS per local entry: contacts on each pad. Contacts are stored in cell order, so
    /// they come pad by pad.
    pub local_pad_counts: Vec<u8>,
    /// Entries grouped BLOCK_ENTRIES at a time (in storage order: neighbouring grid points):
    /// per block, the union of its entries' pad boxes (PAD_BOUNDS_LEN), ...
    pub block_pad_bounds: Vec<f32>,
    /// ... the fewest contacts any of its entries with contacts has on each pad (PADS; 0
    /// also when no entry has any: the boxes tell that) ...
    pub block_pad_counts: Vec<u8>,
    /// ... the smallest and largest spread of its entries (2) ...
    pub block_spreads: Vec<f32>,
    /// ... and the most contacts any of its entries has (1). A block whose lower bound
    /// cannot beat the query's current bar is skipped whole.
    pub block_max_contacts: Vec<u8>,
    /// The same four bounds per group of GROUP_BLOCKS consecutive blocks.
    pub group_pad_bounds: Vec<f32>,
    pub group_pad_counts: Vec<u8>,
    pub group_spreads: Vec<f32>,
    pub group_max_contacts: Vec<u8>,
    /// And per stable grasp, over its whole local experience: a neighbourhood whose bound
    /// exceeds t2 is not searched at all.
    pub neighbourhood_pad_bounds: Vec<f32>,
    pub neighbourhood_pad_counts: Vec<u8>,
    pub neighbourhood_spreads: Vec<f32>,
    pub neighbourhood_max_contacts: Vec<u8>,
}

// Layouts are part of the file format: a change here must bump FORMAT_VERSION.
const _: () = assert!(std::mem::size_of::<ArchivedModelRecord>() == 16);
const _: () = assert!(std::mem::size_of::<ArchivedStableGraspRecord>() == 76);

/// Describes the archived layout; its hash goes into the header so that a reader built from a
/// different schema refuses the file.
pub const SCHEMA_DESCRIPTION: &str = "relptr:i64;ModelRecord{kind:u32,dims_mm:[f32;3]}=16;\
StableGraspRecord{model:u32,grasp:u32,hand_pose:[f32;7],joints:[f32;7],epsilon:f32,local_start:u32,local_count:u32}=76;\
ExperienceData{build_config:String,models,stable,stable_readings:u8x96,stable_contact_offsets:u32,stable_contacts:f32x3,\
stable_normals:i8x3,stable_pad_bounds:f32x24,stable_pad_counts:u8x4,local_perturbations:f32x4,local_adjustments:f32x8,local_joints:f32x7,local_readings:u8x96,\
local_contact_offsets:u32,local_contacts:f32x3,local_normals:i8x3,local_pad_bounds:f32x24,local_pad_counts:u8x4,block9_pad_bounds:f32x24,block_pad_counts:u8x4,block_spreads:f32x2,block_max_contacts:u8,group16_pad_bounds:f32x24,group_pad_counts:u8x4,group_spreads:f32x2,group_max_contacts:u8,neighbourhood_pad_bounds:f32x24,neighbourhood_pad_counts:u8x4,neighbourhood_spreads:f32x2,neighbourhood_max_contacts:u8}";

impl ExperienceData {
    pub fn local_entries(&self) -> usize {
        self.local_joints.len() / JOINTS
    }

    /// The bytes of its arrays (the archive is these and a few hundred bytes more: what
    /// writing it costs in memory). Every field is named, so a new one does not go uncounted.
    pub fn array_bytes(&self) -> u64 {
        fn of<T>(v: &[T]) -> u64 {
            std::mem::size_of_val(v) as u64
        }
        let ExperienceData {
            build_config,
            models,
            stable,
            stable_readings,
            stable_contact_offsets,
            stable_contacts,
            stable_normals,
            stable_pad_bounds,
            stable_pad_counts,
            local_perturbations,
            local_adjustments,
            local_joints,
            local_readings,
            local_contact_offsets,
            local_contacts,
            local_normals,
            local_pad_bounds,
            local_pad_counts,
            block_pad_bounds,
            block_pad_counts,
            block_spreads,
            block_max_contacts,
            group_pad_bounds,
            group_pad_counts,
            group_spreads,
            group_max_contacts,
            neighbourhood_pad_bounds,
            neighbourhood_pad_counts,
            neighbourhood_spreads,
            neighbourhood_max_contacts,
        } = self;
        [
            build_config.len() as u64,
            of(models),
            of(stable),
            of(stable_readings),
            of(stable_contact_offsets),
            of(stable_contacts),
            of(stable_normals),
            of(stable_pad_bounds),
            of(stable_pad_counts),
            of(local_perturbations),
            of(local_adjustments),
            of(local_joints),
            of(local_readings),
            of(local_contact_offsets),
            of(local_contacts),
            of(local_normals),
            of(local_pad_bounds),
            of(local_pad_counts),
            of(block_pad_bounds),
            of(block_pad_counts),
            of(block_spreads),
            of(block_max_contacts),
            of(group_pad_bounds),
            of(group_pad_counts),
            of(group_spreads),
            of(group_max_contacts),
            of(neighbourhood_pad_bounds),
            of(neighbourhood_pad_counts),
            of(neighbourhood_spreads),
            of(neighbourhood_max_contacts),
        ]
        .iter()
        .sum()
    }
}

/// The box around each pad's contacts, and the count per pad, for contacts tagged with their
/// tactile cell.
pub fn pad_bounds(contacts: &[[f32; 3]], cells: &[u8]) -> ([f32; PAD_BOUNDS_LEN], [u8; PADS]) {
    let mut b = [0f32; PAD_BOUNDS_LEN];
    for p in 0..PADS {
        b[6 * p..6 * p + 3].fill(f32::INFINITY);
        b[6 * p + 3..6 * p + 6].fill(f32::NEG_INFINITY);
    }
    let mut counts = [0u8; PADS];
    for (c, &cell) in contacts.iter().zip(cells) {
        let p = (cell as usize / hand::CELLS_PER_PAD).min(PADS - 1);
        counts[p] = counts[p].saturating_add(1);
        for k in 0..3 {
            b[6 * p + k] = b[6 * p + k].min(c[k]);
            b[6 * p + 3 + k] = b[6 * p + 3 + k].max(c[k]);
        }
    }
    (b, counts)
}

/// Quantises a tactile reading in [0, 1].
pub fn quantise_reading(r: f32) -> u8 {
    (r.clamp(0.0, 1.0) * 255.0).round() as u8
}

/// Quantises a unit-vector component.
pub fn quantise_normal(c: f32) -> i8 {
    (c.clamp(-1.0, 1.0) * 127.0).round() as i8
}
