//! A patch as a triangle mesh over the region it covers (plus a margin), in the hand frame:
//! what a planner grasps when the object itself is unknown.

use crate::fit::Patch;
use nalgebra::Point3;

/// The triangles of a patch's surface: a grid of `cells` x `cells` squares, each split in
/// two, over the covered region widened by `margin_mm` on every side.
#[derive(Clone, Debug, PartialEq)]
pub struct PatchMesh {
    pub vertices: Vec<Point3<f32>>,
    pub triangles: Vec<[u32; 3]>,
}

impl PatchMesh {
    pub fn of(patch: &Patch, margin_mm: f64, cells: usize) -> Self {
        let cells = cells.max(1);
        let [u0, u1, v0, v1] = patch.region;
        let (u0, u1, v0, v1) = (
            u0 - margin_mm,
            u1 + margin_mm,
            v0 - margin_mm,
            v1 + margin_mm,
        );
        let mut vertices = Vec::with_capacity((cells + 1) * (cells + 1));
        for i in 0..=cells {
            for j in 0..=cells {
                let u = u0 + (u1 - u0) * i as f64 / cells as f64;
                let v = v0 + (v1 - v0) * j as f64 / cells as f64;
                vertices.push(patch.point(u, v).cast::<f32>());
            }
        }
        let at = |i: usize, j: usize| (i * (cells + 1) + j) as u32;
        let mut triangles = Vec::with_capacity(2 * cells * cells);
        for i in 0..cells {
            for j in 0..cells {
                // Counter-clockwise seen from +z (out of the object).
                triangles.push([at(i, j), at(i + 1, j), at(i + 1, j + 1)]);
                triangles.push([at(i, j), at(i + 1, j + 1), at(i, j + 1)]);
            }
        }
        PatchMesh {
            vertices,
            triangles,
        }
    }
}
