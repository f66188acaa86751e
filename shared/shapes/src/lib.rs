//! A library of shapes beyond the database's primitives, for training, evaluation and tests
//! (the paper's premise is that a novel object shares local geometry with some stored grasp:
//! the more kinds of surface the experience and the classifier see, the more is shared).
//!
//! - `family`: the families, their parameters and the ranges each parameter is drawn from
//!   (`Family::ranges`); a shape outside its ranges is refused with the field named.
//! - `mesh`: closed triangle meshes of each family (outward triangles, every edge shared by
//!   two), their volume, and the OBJ text.
//!
//! Deterministic: `draw(family, count, seed)` gives the same shapes for the same seed on
//! any machine (one ChaCha8 stream per family and seed). Units: mm, kg.

pub mod family;
pub mod mesh;

pub use family::{draw, shape, Family, Shape, ShapeError, ShapeParams};
pub use mesh::TriangleMesh;
