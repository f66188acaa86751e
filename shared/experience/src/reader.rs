//! Reading the archive in place: shape checks run once at open, then plain slice accessors.

use crate::schema::{
    ArchivedExperienceData, ADJUSTMENT_LEN, BLOCK_ENTRIES, GROUP_BLOCKS, JOINTS, PADS,
    PAD_BOUNDS_LEN, PERTURBATION_LEN, READINGS,
};
use rkyv::Archived;

/// The largest stored adjustment: |position| mm, rotation angle rad, |spread| rad.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AdjustmentEnvelope {
    pub position_mm: f32,
    pub rotation_rad: f32,
    pub spread_rad: f32,
}

/// An archived f32 (little-endian; free to read on little-endian machines).
pub type F32 = Archived<f32>;

/// An archive whose arrays disagree with one another: which array, and how. Any of these
/// means a damaged or hand-edited file: rebuild the database.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum ShapeError {
    /// An array's length is not what the counts of the others imply.
    #[error("{array} has {len} values, expected {expected}")]
    Length {
        array: &'static str,
        len: usize,
        expected: usize,
    },
    /// A contact array's length is not a multiple of three.
    #[error("{array} has {len} values, not x, y, z triples")]
    NotTriples { array: &'static str, len: usize },
    /// An offset array has not one offset more than there are records.
    #[error("{array}: {len} contact offsets for {records} records")]
    OffsetCount {
        array: &'static str,
        len: usize,
        records: usize,
    },
    /// Offset `index` is smaller than the one before it.
    #[error("{array} go backwards at offset {index}")]
    OffsetsBackwards { array: &'static str, index: usize },
    /// The offsets do not run from 0 to the number of contacts.
    #[error("{array} run from {first} to {last}, there are {contacts} contacts")]
    OffsetsSpan {
        array: &'static str,
        first: u32,
        last: u32,
        contacts: usize,
    },
    /// A stable grasp's local entries do not follow the previous grasp's, or run past the end.
    #[error("stable grasp {stable}: local entries {start}..{end} do not follow on")]
    LocalEntries { stable: usize, start: u64, end: u64 },
    /// A stable grasp names a model the archive does not have.
    #[error("stable grasp {stable}: model {model} does not exist")]
    MissingModel { stable: usize, model: u32 },
    /// The stable grasps' local entries do not cover all of them.
    #[error("stable grasps cover {covered} of {entries} local entries")]
    Uncovered { covered: u64, entries: usize },
}

fn offsets_ok(
    array: &'static str,
    offsets: &[Archived<u32>],
    records: usize,
    contacts: usize,
) -> Result<(), ShapeError> {
    if offsets.len() != records + 1 {
        return Err(ShapeError::OffsetCount {
            array,
            len: offsets.len(),
            records,
        });
    }
    let mut last = 0u32;
    for (index, o) in offsets.iter().enumerate() {
        let o = o.to_native();
        if o < last {
            return Err(ShapeError::OffsetsBackwards { array, index });
        }
        last = o;
    }
    let first = offsets[0].to_native();
    if first != 0 || last as usize != contacts {
        return Err(ShapeError::OffsetsSpan {
            array,
            first,
            last,
            contacts,
        });
    }
    Ok(())
}

/// Walks every contact offset: each record's contacts follow the previous one's and the last
/// ends at the end of the contact array. O(entries): `verify` runs it, `open` does not need
/// to, since the accessors slice with checked ranges.
pub fn check_offsets(d: &ArchivedExperienceData) -> Result<(), ShapeError> {
    let entries = d.local_joints.len() / JOINTS;
    let stable = d.stable.len();
    offsets_ok(
        "stable_contact_offsets",
        &d.stable_contact_offsets,
        stable,
        d.stable_contacts.len() / 3,
    )?;
    offsets_ok(
        "local_contact_offsets",
        &d.local_contact_offsets,
        entries,
        d.local_contacts.len() / 3,
    )?;
    Ok(())
}

/// Checks, in time independent of the number of entries, that every array has the length
/// the others imply, so that no accessor can index out of bounds.
pub fn check_shape(d: &ArchivedExperienceData) -> Result<(), ShapeError> {
    let stable = d.stable.len();
    let entries = d.local_joints.len() / JOINTS;
    let expect = |array: &'static str, len: usize, expected: usize| {
        if len == expected {
            Ok(())
        } else {
            Err(ShapeError::Length {
                array,
                len,
                expected,
            })
        }
    };
    expect("local_joints", d.local_joints.len(), entries * JOINTS)?;
    expect(
        "stable_readings",
        d.stable_readings.len(),
        stable * READINGS,
    )?;
    expect("local_readings", d.local_readings.len(), entries * READINGS)?;
    expect(
        "local_adjustments",
        d.local_adjustments.len(),
        entries * ADJUSTMENT_LEN,
    )?;
    expect(
        "local_perturbations",
        d.local_perturbations.len(),
        entries * PERTURBATION_LEN,
    )?;
    for (array, len) in [
        ("stable_contacts", d.stable_contacts.len()),
        ("local_contacts", d.local_contacts.len()),
    ] {
        if !len.is_multiple_of(3) {
            return Err(ShapeError::NotTriples { array, len });
        }
    }
    expect(
        "stable_normals",
        d.stable_normals.len(),
        d.stable_contacts.len(),
    )?;
    expect(
        "local_pad_bounds",
        d.local_pad_bounds.len(),
        entries * PAD_BOUNDS_LEN,
    )?;
    expect("local_pad_counts", d.local_pad_counts.len(), entries * PADS)?;
    expect(
        "stable_pad_bounds",
        d.stable_pad_bounds.len(),
        stable * PAD_BOUNDS_LEN,
    )?;
    expect(
        "stable_pad_counts",
        d.stable_pad_counts.len(),
        stable * PADS,
    )?;
    let blocks = entries.div_ceil(BLOCK_ENTRIES);
    expect(
        "block_pad_bounds",
        d.block_pad_bounds.len(),
        blocks * PAD_BOUNDS_LEN,
    )?;
    expect("block_pad_counts", d.block_pad_counts.len(), blocks * PADS)?;
    expect("block_spreads", d.block_spreads.len(), blocks * 2)?;
    expect("block_max_contacts", d.block_max_contacts.len(), blocks)?;
    let groups = blocks.div_ceil(GROUP_BLOCKS);
    expect(
        "group_pad_bounds",
        d.group_pad_bounds.len(),
        groups * PAD_BOUNDS_LEN,
    )?;
    expect("group_pad_counts", d.group_pad_counts.len(), groups * PADS)?;
    expect("group_spreads", d.group_spreads.len(), groups * 2)?;
    expect("group_max_contacts", d.group_max_contacts.len(), groups)?;
    expect(
        "neighbourhood_pad_bounds",
        d.neighbourhood_pad_bounds.len(),
        stable * PAD_BOUNDS_LEN,
    )?;
    expect(
        "neighbourhood_pad_counts",
        d.neighbourhood_pad_counts.len(),
        stable * PADS,
    )?;
    expect(
        "neighbourhood_spreads",
        d.neighbourhood_spreads.len(),
        stable * 2,
    )?;
    expect(
        "neighbourhood_max_contacts",
        d.neighbourhood_max_contacts.len(),
        stable,
    )?;
    expect(
        "local_normals",
        d.local_normals.len(),
        d.local_contacts.len(),
    )?;
    expect(
        "stable_contact_offsets",
        d.stable_contact_offsets.len(),
        stable + 1,
    )?;
    expect(
        "local_contact_offsets",
        d.local_contact_offsets.len(),
        entries + 1,
    )?;
    let mut next = 0u64;
    for (i, s) in d.stable.iter().enumerate() {
        let (start, count) = (
            s.local_start.to_native() as u64,
            s.local_count.to_native() as u64,
        );
        if start != next || start + count > entries as u64 {
            return Err(ShapeError::LocalEntries {
                stable: i,
                start,
                end: start + count,
            });
        }
        if s.model.to_native() as usize >= d.models.len() {
            return Err(ShapeError::MissingModel {
                stable: i,
                model: s.model.to_native(),
            });
        }
        next = start + count;
    }
    if next != entries as u64 {
        return Err(ShapeError::Uncovered {
            covered: next,
            entries,
        });
    }
    Ok(())
}

/// The contacts of record `i`; empty when the offsets are damaged (which `verify` reports).
fn contacts_of<'a>(contacts: &'a [F32], offsets: &[Archived<u32>], i: usize) -> &'a [F32] {
    let (Some(a), Some(b)) = (offsets.get(i), offsets.get(i + 1)) else {
        return &[];
    };
    contacts
        .get(a.to_native() as usize * 3..b.to_native() as usize * 3)
        .unwrap_or(&[])
}

impl ArchivedExperienceData {
    pub fn entry_count(&self) -> usize {
        self.local_joints.len() / JOINTS
    }

    /// Contacts of local entry `j` as x, y, z triples (hand frame, mm).
    pub fn entry_contacts(&self, j: usize) -> &[F32] {
        contacts_of(&self.local_contacts, &self.local_contact_offsets, j)
    }

    pub fn entry_contact_count(&self, j: usize) -> usize {
        self.entry_contacts(j).len() / 3
    }

    /// Block `b`'s union pad boxes, fewest contacts per pad, spread range and most contacts.
    pub fn block_bounds(&self, b: usize) -> RecordBounds {
        bounds_record(
            &self.block_pad_bounds,
            &self.block_pad_counts,
            &self.block_spreads,
            &self.block_max_contacts,
            b,
        )
    }

    /// Group `g`'s bounds, as `block_bounds` over its GROUP_BLOCKS blocks.
    pub fn group_bounds(&self, g: usize) -> RecordBounds {
        bounds_record(
            &self.group_pad_bounds,
            &self.group_pad_counts,
            &self.group_spreads,
            &self.group_max_contacts,
            g,
        )
    }

    /// Stable grasp `i`'s neighbourhood bounds, as `block_bounds` over all its local entries.
    pub fn neighbourhood_bounds(&self, i: usize) -> RecordBounds {
        bounds_record(
            &self.neighbourhood_pad_bounds,
            &self.neighbourhood_pad_counts,
            &self.neighbourhood_spreads,
            &self.neighbourhood_max_contacts,
            i,
        )
    }

    /// Stable grasp `i`'s pad boxes, contacts per pad, spread (as a range of one) and
    /// contacts.
    pub fn stable_bounds(&self, i: usize) -> RecordBounds {
        let boxes = &self.stable_pad_bounds[i * PAD_BOUNDS_LEN..(i + 1) * PAD_BOUNDS_LEN];
        let counts = &self.stable_pad_counts[i * PADS..(i + 1) * PADS];
        let spread = self.stable[i].joints[0].to_native();
        RecordBounds {
            boxes: std::array::from_fn(|k| boxes[k].to_native()),
            min_counts: std::array::from_fn(|k| counts[k]),
            spreads: [spread, spread],
            max_contacts: (self.stable_contacts_of(i).len() / 3).min(u8::MAX as usize) as u8,
        }
    }

    /// The boxes around entry `j`'s contacts on each pad, and the count per pad.
    pub fn entry_pad_bounds(&self, j: usize) -> ([f32; PAD_BOUNDS_LEN], [u8; PADS]) {
        let boxes = &self.local_pad_bounds[j * PAD_BOUNDS_LEN..(j + 1) * PAD_BOUNDS_LEN];
        let counts = &self.local_pad_counts[j * PADS..(j + 1) * PADS];
        (
            std::array::from_fn(|k| boxes[k].to_native()),
            std::array::from_fn(|k| counts[k]),
        )
    }

    pub fn entry_joints(&self, j: usize) -> [f32; JOINTS] {
        std::array::from_fn(|k| self.local_joints[j * JOINTS + k].to_native())
    }

    pub fn entry_adjustment(&self, j: usize) -> [f32; ADJUSTMENT_LEN] {
        std::array::from_fn(|k| self.local_adjustments[j * ADJUSTMENT_LEN + k].to_native())
    }

    /// The largest adjustment stored: a query's answer is a weighted average of stored
    /// adjustments, so it is never larger (up to rounding). What leaves the experience query
    /// is checked against this envelope. O(entries): computed once at start.
    pub fn adjustment_envelope(&self) -> AdjustmentEnvelope {
        let mut e = AdjustmentEnvelope::default();
        for a in self.local_adjustments.chunks_exact(ADJUSTMENT_LEN) {
            let a: [f32; ADJUSTMENT_LEN] = std::array::from_fn(|k| a[k].to_native());
            let position = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            let v = (a[4] * a[4] + a[5] * a[5] + a[6] * a[6]).sqrt();
            let rotation = 2.0 * v.atan2(a[3].abs());
            e.position_mm = e.position_mm.max(position);
            e.rotation_rad = e.rotation_rad.max(rotation);
            e.spread_rad = e.spread_rad.max(a[7].abs());
        }
        e
    }

    pub fn entry_perturbation(&self, j: usize) -> [f32; PERTURBATION_LEN] {
        std::array::from_fn(|k| self.local_perturbations[j * PERTURBATION_LEN + k].to_native())
    }

    /// The object spec of stable grasp `i`'s model, e.g. `cylinder:diameter=60,height=150`.
    pub fn model_spec(&self, i: usize) -> String {
        let Some(m) = self.models.get(self.stable[i].model.to_native() as usize) else {
            return "unknown".to_string();
        };
        let d = m.dims_mm.map(|v| v.to_native());
        match m.kind.to_native() {
            0 => format!("box:width={},depth={},height={}", d[0], d[1], d[2]),
            1 => format!("cylinder:diameter={},height={}", d[0], d[1]),
            2 => format!("ellipsoid:a={},b={},c={}", d[0], d[1], d[2]),
            _ => format!("sphere:diameter={}", d[0]),
        }
    }

    /// Contacts of stable grasp `i` as x, y, z triples (hand frame, mm).
    pub fn stable_contacts_of(&self, i: usize) -> &[F32] {
        contacts_of(&self.stable_contacts, &self.stable_contact_offsets, i)
    }
}

/// What a record (a neighbourhood, a group, a block, a stable grasp) says of the contacts of
/// all its entries, for the query's lower bounds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RecordBounds {
    /// Per pad the box around its entries' contacts (empty: min +inf, max -inf).
    pub boxes: [f32; PAD_BOUNDS_LEN],
    /// Per pad the fewest contacts an entry with contacts has there.
    pub min_counts: [u8; PADS],
    /// The smallest and largest spread.
    pub spreads: [f32; 2],
    /// The most contacts an entry has (saturating at 255).
    pub max_contacts: u8,
}

/// Record `i` of one level of bounds (PAD_BOUNDS_LEN box values, PADS counts, 2 spreads
/// and 1 count per record): one range check per array, then plain copies (this runs for
/// every block a query looks at).
fn bounds_record(
    boxes: &[F32],
    counts: &[u8],
    spreads: &[F32],
    max_contacts: &[u8],
    i: usize,
) -> RecordBounds {
    let b = &boxes[i * PAD_BOUNDS_LEN..(i + 1) * PAD_BOUNDS_LEN];
    let c = &counts[i * PADS..(i + 1) * PADS];
    let s = &spreads[2 * i..2 * i + 2];
    RecordBounds {
        boxes: std::array::from_fn(|k| b[k].to_native()),
        min_counts: std::array::from_fn(|k| c[k]),
        spreads: [s[0].to_native(), s[1].to_native()],
        max_contacts: max_contacts[i],
    }
}
