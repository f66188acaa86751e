//! Local geometry from touch (the paper's Section IV-C and Fig. 3): the points the hand's
//! tactile cells felt while exploring, grouped into contact regions (`regions`), each given a
//! local frame by PCA (`frame`), fitted with the paper's quadratic patch
//! z = a20 x^2 + a11 xy + a02 y^2 + a10 x + a01 y + a00 (Eq. 2, `quadratic`) by linear least
//! squares and refined by Levenberg-Marquardt on orthogonal distances with outliers rejected
//! (`fit`), and turned into triangle meshes over the region they cover (`mesh`), which a
//! planner can grasp.
//!
//! Everything is in the hand frame of the grasp being explored, in mm; the fitting works in
//! f64 (faer for the dense linear algebra).

pub mod error;
pub mod fit;
pub mod frame;
pub mod mesh;
pub mod quadratic;
pub mod regions;

pub use fit::{fit_patch, fit_patch_in_frame, fit_patches, FitError, FitSettings, Patch};
pub use frame::local_frame;
pub use mesh::PatchMesh;
pub use quadratic::Quadratic;
pub use regions::{group_regions, RegionSettings};

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

/// A point the hand felt: where on the pad's surface (hand frame, mm) and the pad's outward
/// normal there (from the joints, not from the object), and which pad it was.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ContactPoint {
    pub position: Point3<f32>,
    pub pad_normal: Vector3<f32>,
    /// 0..=2 the fingertips of F1..F3, 3 the palm.
    pub pad: u8,
}
