//! The object's collision geometry as a list of parts, each queried on its own.
//!
//! Not parry's `Compound`: while chasing a finger that closed into a box we saw its distance
//! disagree with the same query on its one part (the cause was parry 0.31's cuboid-cuboid
//! distance, see `hand::links`). Objects have a handful of parts, so a loop with an AABB cut
//! is as fast, keeps every query a plain convex-convex one, and names the part it hit.

use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::mass_properties::MassProperties;
use parry3d::math::{Pose, Vector};
use parry3d::query::{Contact, PointProjection};
use parry3d::shape::{Shape, SharedShape};

/// Distances up to this are exact; beyond it a mesh part answers with the distance to its
/// convex hull, a lower bound that costs a few microseconds where the mesh costs tens to
/// hundreds, mm. Every caller either steps by the clearance (a lower bound is safe) or
/// compares it with a contact or sensing distance, all under 1 mm.
pub const EXACT_WITHIN_MM: f32 = 3.0;

/// Parts in the object frame.
#[derive(Clone)]
pub struct ObjectShape {
    parts: Vec<(Pose, SharedShape)>,
    /// The convex hull of each mesh part (None for convex parts).
    hulls: Vec<Option<SharedShape>>,
}

impl std::fmt::Debug for ObjectShape {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "ObjectShape({} parts)", self.parts.len())
    }
}

impl ObjectShape {
    pub fn new(parts: Vec<(Pose, SharedShape)>) -> Self {
        let hulls = parts
            .iter()
            .map(|(_, s)| {
                s.as_trimesh()
                    .and_then(|mesh| SharedShape::convex_hull(mesh.vertices()))
            })
            .collect();
        ObjectShape { parts, hulls }
    }

    pub fn parts(&self) -> &[(Pose, SharedShape)] {
        &self.parts
    }

    /// Mass properties of the union at a density (overlapping parts count twice).
    pub fn mass_properties(&self, density: f32) -> MassProperties {
        self.parts
            .iter()
            .map(|(pose, shape)| shape.mass_properties(density).transform_by(pose))
            .sum()
    }

    /// Bounds in the object frame.
    pub fn local_aabb(&self) -> Aabb {
        let mut parts = self.parts.iter().map(|(p, s)| s.compute_aabb(p));
        let first = parts
            .next()
            .unwrap_or_else(|| Aabb::new(Vector::ZERO, Vector::ZERO));
        parts.fold(first, |a, b| a.merged(&b))
    }

    /// Distance from `shape` at `pose` to the object at `object_pose` (0 when they overlap):
    /// exact up to `EXACT_WITHIN_MM`, a lower bound beyond.
    pub fn distance(&self, object_pose: &Pose, shape: &dyn Shape, pose: &Pose) -> f32 {
        // Parts are skipped by their boxes' gap to the shape's; with one part nothing can be
        // skipped, so no boxes (the shape's costs a pass over its vertices, a tenth of the
        // database build's time).
        let shape_aabb = (self.parts.len() > 1).then(|| shape.compute_aabb(pose));
        let mut best = f32::MAX;
        let between = |a: &dyn Shape, pose_a: &Pose| {
            parry3d::query::distance(pose, shape, pose_a, a)
                .map(|d| d.distance)
                .unwrap_or(0.0)
        };
        for ((local, part), hull) in self.parts.iter().zip(&self.hulls) {
            let part_pose = *object_pose * *local;
            if let Some(shape_aabb) = &shape_aabb {
                if aabb_gap(&part.compute_aabb(&part_pose), shape_aabb) >= best {
                    continue;
                }
            }
            let d = match hull {
                Some(hull) => {
                    let lower = between(hull.as_ref(), &part_pose);
                    if lower > EXACT_WITHIN_MM {
                        lower
                    } else {
                        between(part.as_ref(), &part_pose)
                    }
                }
                None => between(part.as_ref(), &part_pose),
            };
            best = best.min(d);
        }
        best
    }

    /// The deepest (or nearest, within `prediction`) contact between `shape` at `pose` and
    /// the object; shape 1 is `shape`, shape 2 the object.
    pub fn contact(
        &self,
        object_pose: &Pose,
        shape: &dyn Shape,
        pose: &Pose,
        prediction: f32,
    ) -> Option<Contact> {
        let shape_aabb = shape.compute_aabb(pose).loosened(prediction);
        let mut best: Option<Contact> = None;
        for (local, part) in &self.parts {
            let part_pose = *object_pose * *local;
            if !part.compute_aabb(&part_pose).intersects(&shape_aabb) {
                continue;
            }
            if let Ok(Some(c)) =
                parry3d::query::contact(pose, shape, &part_pose, part.as_ref(), prediction)
            {
                if best.as_ref().is_none_or(|b| c.dist < b.dist) {
                    best = Some(c);
                }
            }
        }
        best
    }

    /// The nearest surface point to `point` (world), and whether `point` is inside a part.
    pub fn project_point(&self, object_pose: &Pose, point: Vector) -> PointProjection {
        let mut best: Option<(f32, PointProjection)> = None;
        for (local, part) in &self.parts {
            let part_pose = *object_pose * *local;
            let p = part.project_point(&part_pose, point, false);
            let d = (p.point - point).length();
            // Inside any convex part is inside the union: prefer that answer.
            let key = if p.is_inside { -1.0 / (1.0 + d) } else { d };
            if best.as_ref().is_none_or(|(k, _)| key < *k) {
                best = Some((key, p));
            }
        }
        best.map_or(PointProjection::new(false, point), |(_, p)| p)
    }
}

/// Gap between two boxes (0 when they overlap): a lower bound on the distance of what they hold.
fn aabb_gap(a: &Aabb, b: &Aabb) -> f32 {
    let gap = (a.mins - b.maxs).max(b.mins - a.maxs).max(Vector::ZERO);
    gap.length()
}
