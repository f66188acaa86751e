//! The 96 tactile cells of the BH8-280: 24 on each fingertip pad and 24 on the palm, after
//! GraspIt!'s `BarrettBH8_280_Tactile.xml` [GT]. Cells are boxes fixed to their link.
//!
//! Cell order (the order of the 96 readings): F1 tip, F2 tip, F3 tip, palm; on a fingertip,
//! row by row from the distal joint towards the tip, three columns per row (-z, 0, +z); on
//! the palm, row by row from -y to +y, each row from -x to +x.

use crate::barrett;
use crate::kinematics::{Finger, HandJoints, LinkId};
use nalgebra::{Isometry3, Point3, Vector3};
use std::sync::LazyLock;

/// Number of tactile cells (K = 96).
pub const CELL_COUNT: usize = 96;
/// Cells per pad.
pub const CELLS_PER_PAD: usize = 24;

/// One tactile cell: a box on a link's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TactileCell {
    pub index: usize,
    pub link: LinkId,
    /// Box centre in the link frame.
    pub centre: Point3<f32>,
    pub half_extents: Vector3<f32>,
    /// Outward normal of the pad at this cell, in the link frame.
    pub normal: Vector3<f32>,
}

impl TactileCell {
    /// Box pose in the hand frame, given the pose of its link.
    pub fn pose_in_hand(&self, link_pose: &Isometry3<f32>) -> Isometry3<f32> {
        link_pose * Isometry3::translation(self.centre.x, self.centre.y, self.centre.z)
    }
}

fn fingertip_cells(finger: Finger, first_index: usize) -> impl Iterator<Item = TactileCell> {
    let link = LinkId::Distal(finger);
    barrett::FINGERTIP_ROWS_X_MM
        .iter()
        .zip(barrett::FINGERTIP_ROWS_Y_MM.iter())
        .flat_map(|(&(x0, x1), &(y0, y1))| {
            barrett::FINGERTIP_COLUMNS_Z_MM
                .iter()
                .map(move |&(z0, z1)| {
                    (
                        Point3::new((x0 + x1) / 2.0, (y0 + y1) / 2.0, (z0 + z1) / 2.0),
                        Vector3::new((x1 - x0) / 2.0, (y1 - y0) / 2.0, (z1 - z0) / 2.0),
                    )
                })
        })
        .enumerate()
        .map(move |(i, (centre, half_extents))| TactileCell {
            index: first_index + i,
            link,
            centre,
            half_extents,
            normal: Vector3::y(),
        })
}

fn palm_cells(first_index: usize) -> impl Iterator<Item = TactileCell> {
    let pitch = barrett::PALM_CELL_MM + barrett::PALM_CELL_GAP_MM;
    let rows = barrett::PALM_ROW_COUNTS.len();
    let half = barrett::PALM_CELL_MM / 2.0;
    let depth = barrett::PALM_CELL_DEPTH_MM / 2.0;
    barrett::PALM_ROW_COUNTS
        .iter()
        .enumerate()
        .flat_map(move |(row, &count)| {
            let y = (row as f32 - (rows as f32 - 1.0) / 2.0) * pitch;
            (0..count).map(move |col| {
                let x = (col as f32 - (count as f32 - 1.0) / 2.0) * pitch;
                Point3::new(x, y, -depth)
            })
        })
        .enumerate()
        .map(move |(i, centre)| TactileCell {
            index: first_index + i,
            link: LinkId::Palm,
            centre,
            half_extents: Vector3::new(half, half, depth),
            normal: Vector3::z(),
        })
}

static CELLS: LazyLock<Vec<TactileCell>> = LazyLock::new(|| {
    let mut cells: Vec<TactileCell> = Vec::with_capacity(CELL_COUNT);
    for finger in Finger::ALL {
        let first = cells.len();
        cells.extend(fingertip_cells(finger, first));
    }
    let first = cells.len();
    cells.extend(palm_cells(first));
    cells
});

/// All 96 cells, in reading order.
pub fn tactile_cells() -> &'static [TactileCell] {
    &CELLS
}

/// Cell centres in the hand frame for a joint state.
pub fn cell_centres_in_hand(joints: &HandJoints) -> Vec<Point3<f32>> {
    let poses = crate::kinematics::link_poses(joints);
    tactile_cells()
        .iter()
        .map(|c| poses[c.link.index()] * c.centre)
        .collect()
}
