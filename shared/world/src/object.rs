//! Objects on the table: the paper's shape primitives, objects built from convex parts (the
//! novel objects), and Wavefront OBJ meshes.
//!
//! Object frame: z up, origin at the centre of the object's footprint on the table plane
//! (z = 0), so that a pose error <x, y, theta> turns the object about its own vertical axis.

use crate::geometry::ObjectShape;
use hand::parry_bridge::{from_glam_point, to_pose, to_vec};
use nalgebra::{Isometry3, Point3, Vector3};
use parry3d::math::Vector;
use parry3d::shape::{Shape, SharedShape};
use serde::{Deserialize, Serialize};
use std::f32::consts::PI;
use std::path::PathBuf;
use std::sync::{Arc, OnceLock};

/// Density used when an object does not give its mass: 0.5 g/cm^3 (a hollow plastic or
/// cardboard object), in kg/mm^3.
pub const DEFAULT_DENSITY_KG_PER_MM3: f32 = 0.5e-6;

/// Facets around a curved convex part (ellipsoid, frustum): the chord error is
/// `r (1 - cos(pi / N))`, 0.2 mm on a 100 mm radius.
const ROUND_SEGMENTS: usize = 48;

/// The paper's four shape primitives (Fig. 4), dimensions in mm.
///
/// Placement: box width along x, depth along y, height along z; cylinder axis along z;
/// ellipsoid semi-axis `a` along z (standing), `b` along y, `c` along x; all resting on the
/// table.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Primitive {
    Box { width: f32, depth: f32, height: f32 },
    Cylinder { diameter: f32, height: f32 },
    Ellipsoid { a: f32, b: f32, c: f32 },
    Sphere { diameter: f32 },
}

impl Primitive {
    /// Whether the model stands still on a table by itself. An ellipsoid stands on the pole
    /// of its vertical axis `a`, a balance the first touch tips over: the dynamic world
    /// cannot try a grasp on it as it lies (the database's GraspIt!-style models float).
    pub fn stands_on_table(&self) -> bool {
        !matches!(self, Primitive::Ellipsoid { .. })
    }

    pub fn kind(&self) -> &'static str {
        match self {
            Primitive::Box { .. } => "box",
            Primitive::Cylinder { .. } => "cylinder",
            Primitive::Ellipsoid { .. } => "ellipsoid",
            Primitive::Sphere { .. } => "sphere",
        }
    }

    /// The parts the primitive is made of (one).
    pub fn part(&self) -> Part {
        match *self {
            Primitive::Box {
                width,
                depth,
                height,
            } => Part {
                shape: PartShape::Box {
                    size_mm: [width, depth, height],
                },
                centre_mm: [0.0, 0.0, height / 2.0],
            },
            Primitive::Cylinder { diameter, height } => Part {
                shape: PartShape::Cylinder {
                    diameter_mm: diameter,
                    height_mm: height,
                },
                centre_mm: [0.0, 0.0, height / 2.0],
            },
            Primitive::Ellipsoid { a, b, c } => Part {
                shape: PartShape::Ellipsoid {
                    semi_axes_mm: [c, b, a],
                },
                centre_mm: [0.0, 0.0, a],
            },
            Primitive::Sphere { diameter } => Part {
                shape: PartShape::Sphere {
                    diameter_mm: diameter,
                },
                centre_mm: [0.0, 0.0, diameter / 2.0],
            },
        }
    }

    /// A one-line description, e.g. `cylinder:diameter=60,height=150`.
    pub fn spec(&self) -> String {
        match self {
            Primitive::Box {
                width,
                depth,
                height,
            } => format!("box:width={width},depth={depth},height={height}"),
            Primitive::Cylinder { diameter, height } => {
                format!("cylinder:diameter={diameter},height={height}")
            }
            Primitive::Ellipsoid { a, b, c } => format!("ellipsoid:a={a},b={b},c={c}"),
            Primitive::Sphere { diameter } => format!("sphere:diameter={diameter}"),
        }
    }
}

/// A convex piece of an object, placed in the object frame.
// No `deny_unknown_fields` here: serde cannot combine it with `flatten`. `PartShape` denies
// them instead, and `centre_mm` is taken before the rest reaches it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Part {
    #[serde(flatten)]
    pub shape: PartShape,
    /// Centre of the part in the object frame, mm (the base of the part is below it).
    pub centre_mm: [f32; 3],
}

/// Shapes a part can have. Axes of revolution are vertical (z).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "shape", rename_all = "snake_case", deny_unknown_fields)]
pub enum PartShape {
    Box {
        size_mm: [f32; 3],
    },
    Cylinder {
        diameter_mm: f32,
        height_mm: f32,
    },
    /// A truncated cone (a bottle's shoulder, a glass's foot).
    Frustum {
        bottom_diameter_mm: f32,
        top_diameter_mm: f32,
        height_mm: f32,
    },
    /// Semi-axes along x, y, z.
    Ellipsoid {
        semi_axes_mm: [f32; 3],
    },
    Sphere {
        diameter_mm: f32,
    },
    /// An arc of a torus in the x-z plane, centred on `centre_mm` (a mug's handle), built
    /// from capsules; angles measured from +x towards +z.
    TorusArc {
        major_radius_mm: f32,
        minor_radius_mm: f32,
        start_deg: f32,
        end_deg: f32,
        segments: usize,
    },
}

/// An object failed to build: a dimension that is not a positive number, or a bad mesh.
#[derive(Debug, thiserror::Error)]
pub enum ObjectError {
    #[error("{what} must be a positive number of mm, got {value}")]
    BadDimension { what: String, value: f32 },
    #[error("{what}: {why}")]
    BadPart { what: String, why: String },
    #[error("cannot read mesh {path}: {why}")]
    Mesh { path: PathBuf, why: String },
}

fn positive(what: &str, value: f32) -> Result<f32, ObjectError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(ObjectError::BadDimension {
            what: what.to_string(),
            value,
        })
    }
}

fn hull(points: &[Vector3<f32>], what: &str) -> Result<SharedShape, ObjectError> {
    let points: Vec<Vector> = points.iter().map(to_vec).collect();
    SharedShape::convex_hull(&points).ok_or_else(|| ObjectError::BadPart {
        what: what.to_string(),
        why: "its points do not span a volume".to_string(),
    })
}

fn circle(radius: f32, z: f32) -> impl Iterator<Item = Vector3<f32>> {
    (0..ROUND_SEGMENTS).map(move |i| {
        let t = 2.0 * PI * i as f32 / ROUND_SEGMENTS as f32;
        Vector3::new(radius * t.cos(), radius * t.sin(), z)
    })
}

impl PartShape {
    /// The part's parry shapes with their poses relative to the part centre.
    fn colliders(&self, what: &str) -> Result<Vec<(Isometry3<f32>, SharedShape)>, ObjectError> {
        let at_centre = Isometry3::identity();
        Ok(match *self {
            PartShape::Box { size_mm } => {
                let [x, y, z] = size_mm;
                let h = |name, v| positive(&format!("{what} {name}"), v).map(|v| v / 2.0);
                let (hx, hy, hz) = (h("size x", x)?, h("size y", y)?, h("size z", z)?);
                // A hull rather than parry's cuboid: see `hand::links` on parry 0.31's
                // cuboid-cuboid distance.
                let mut corners = Vec::new();
                for sx in [-hx, hx] {
                    for sy in [-hy, hy] {
                        for sz in [-hz, hz] {
                            corners.push(Vector3::new(sx, sy, sz));
                        }
                    }
                }
                vec![(at_centre, hull(&corners, what)?)]
            }
            PartShape::Cylinder {
                diameter_mm,
                height_mm,
            } => {
                let r = positive(&format!("{what} diameter"), diameter_mm)? / 2.0;
                let h = positive(&format!("{what} height"), height_mm)? / 2.0;
                // parry's cylinder stands along its local y axis; ours along z.
                let upright = Isometry3::rotation(Vector3::x() * (PI / 2.0));
                vec![(upright, SharedShape::cylinder(h, r))]
            }
            PartShape::Frustum {
                bottom_diameter_mm,
                top_diameter_mm,
                height_mm,
            } => {
                let rb = positive(&format!("{what} bottom diameter"), bottom_diameter_mm)? / 2.0;
                let rt = positive(&format!("{what} top diameter"), top_diameter_mm)? / 2.0;
                let h = positive(&format!("{what} height"), height_mm)? / 2.0;
                let points: Vec<_> = circle(rb, -h).chain(circle(rt, h)).collect();
                vec![(at_centre, hull(&points, what)?)]
            }
            PartShape::Ellipsoid { semi_axes_mm } => {
                let [a, b, c] = semi_axes_mm;
                let a = positive(&format!("{what} semi-axis x"), a)?;
                let b = positive(&format!("{what} semi-axis y"), b)?;
                let c = positive(&format!("{what} semi-axis z"), c)?;
                vec![(
                    at_centre,
                    SharedShape::new(crate::ellipsoid::Ellipsoid::new(a, b, c)),
                )]
            }
            PartShape::Sphere { diameter_mm } => {
                let r = positive(&format!("{what} diameter"), diameter_mm)? / 2.0;
                vec![(at_centre, SharedShape::ball(r))]
            }
            PartShape::TorusArc {
                major_radius_mm,
                minor_radius_mm,
                start_deg,
                end_deg,
                segments,
            } => {
                let major = positive(&format!("{what} major radius"), major_radius_mm)?;
                let minor = positive(&format!("{what} minor radius"), minor_radius_mm)?;
                if segments == 0
                    || end_deg.partial_cmp(&start_deg) != Some(std::cmp::Ordering::Greater)
                {
                    return Err(ObjectError::BadPart {
                        what: what.to_string(),
                        why: format!(
                            "needs segments >= 1 and end_deg > start_deg, got {segments} segments, {start_deg}..{end_deg} deg"
                        ),
                    });
                }
                let at = |i: usize| {
                    let t = (start_deg + (end_deg - start_deg) * i as f32 / segments as f32)
                        .to_radians();
                    Vector::new(major * t.cos(), 0.0, major * t.sin())
                };
                (0..segments)
                    .map(|i| (at_centre, SharedShape::capsule(at(i), at(i + 1), minor)))
                    .collect()
            }
        })
    }
}

/// A rigid object: its collision shape in the object frame, and what the grasp analysis
/// needs (mass, centre of mass, max radius).
#[derive(Clone)]
pub struct Object {
    pub name: String,
    /// Convex parts, or a triangle mesh, in the object frame.
    pub shape: ObjectShape,
    pub mass_kg: f32,
    pub centre_of_mass: Point3<f32>,
    /// Largest distance from the centre of mass to the surface, mm (GraspIt!'s torque scale).
    pub max_radius_mm: f32,
    /// Axis-aligned bounds in the object frame, mm (drawing).
    pub aabb_min: Point3<f32>,
    pub aabb_max: Point3<f32>,
    /// Triangles of the surface for drawing, object frame.
    pub outline: Arc<Vec<[Point3<f32>; 3]>>,
    /// A body of revolution about its z axis (cylinders, spheres, bottles): spinning about
    /// that axis leaves it where it was, so the score does not count that spin as motion.
    pub symmetric_about_vertical: bool,
    /// The parts as rigid-body colliders, made once on first use (`dynamic_parts`).
    dynamic: Arc<OnceLock<Vec<(parry3d::math::Pose, SharedShape)>>>,
}

impl std::fmt::Debug for Object {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Object")
            .field("name", &self.name)
            .field("mass_kg", &self.mass_kg)
            .field("centre_of_mass", &self.centre_of_mass)
            .field("max_radius_mm", &self.max_radius_mm)
            .finish()
    }
}

/// Directions on which the surface is sampled for the max radius.
fn sample_directions() -> Vec<Vector> {
    let mut dirs = Vec::new();
    let n = 16;
    for i in 0..=n {
        let polar = PI * i as f32 / n as f32;
        for j in 0..(2 * n) {
            let az = PI * j as f32 / n as f32;
            dirs.push(Vector::new(
                polar.sin() * az.cos(),
                polar.sin() * az.sin(),
                polar.cos(),
            ));
        }
    }
    dirs
}

fn triangles_of(shape: &dyn Shape, pose: &parry3d::math::Pose) -> Vec<[Point3<f32>; 3]> {
    let (vertices, indices) = shape
        .as_convex_polyhedron()
        .map(|c| c.to_trimesh())
        .or_else(|| shape.as_cuboid().map(|c| c.to_trimesh()))
        .or_else(|| shape.as_cylinder().map(|c| c.to_trimesh(24)))
        .or_else(|| shape.as_ball().map(|b| b.to_trimesh(12, 24)))
        .or_else(|| shape.as_capsule().map(|c| c.to_trimesh(8, 8)))
        .or_else(|| {
            shape.as_shape::<crate::ellipsoid::Ellipsoid>().map(|e| {
                let (v, i) = parry3d::shape::Ball::new(1.0).to_trimesh(12, 24);
                (v.into_iter().map(|p| p * e.semi_axes).collect(), i)
            })
        })
        .or_else(|| {
            shape
                .as_trimesh()
                .map(|t| (t.vertices().to_vec(), t.indices().to_vec()))
        })
        .unwrap_or_default();
    indices
        .iter()
        .map(|t| t.map(|i| from_glam_point(pose.transform_point(vertices[i as usize]))))
        .collect()
}

impl Object {
    /// Builds an object from parts. `mass_kg` None: from the volume at the default density.
    pub fn from_parts(
        name: &str,
        parts: &[Part],
        mass_kg: Option<f32>,
    ) -> Result<Self, ObjectError> {
        if parts.is_empty() {
            return Err(ObjectError::BadPart {
                what: name.to_string(),
                why: "has no parts".to_string(),
            });
        }
        let mut shapes = Vec::new();
        for (i, part) in parts.iter().enumerate() {
            let what = format!("{name} part {}", i + 1);
            for c in part.centre_mm {
                if !c.is_finite() {
                    return Err(ObjectError::BadPart {
                        what,
                        why: format!("centre_mm {:?} is not finite", part.centre_mm),
                    });
                }
            }
            let [x, y, z] = part.centre_mm;
            let centre = Isometry3::translation(x, y, z);
            for (local, shape) in part.shape.colliders(&what)? {
                shapes.push((to_pose(&(centre * local)), shape));
            }
        }
        let outline: Vec<_> = shapes
            .iter()
            .flat_map(|(pose, s)| triangles_of(s.as_ref(), pose))
            .collect();
        Self::finish(name, ObjectShape::new(shapes), mass_kg, outline)
    }

    /// The primitive as an object, its symmetry about the vertical known (cylinders and
    /// spheres: a turn about their axis is no motion).
    pub fn from_primitive(primitive: &Primitive) -> Result<Self, ObjectError> {
        let mut object = Self::from_parts(&primitive.spec(), &[primitive.part()], None)?;
        object.symmetric_about_vertical = matches!(
            primitive,
            Primitive::Cylinder { .. } | Primitive::Sphere { .. }
        );
        Ok(object)
    }

    pub(crate) fn finish(
        name: &str,
        shape: ObjectShape,
        mass_kg: Option<f32>,
        outline: Vec<[Point3<f32>; 3]>,
    ) -> Result<Self, ObjectError> {
        let props = shape.mass_properties(DEFAULT_DENSITY_KG_PER_MM3);
        let com = from_glam_point(props.local_com);
        let centre_of_mass = if com.coords.iter().all(|c| c.is_finite()) {
            com
        } else {
            Point3::origin()
        };
        let mass = match mass_kg {
            Some(m) if m.is_finite() && m > 0.0 => m,
            Some(m) => {
                return Err(ObjectError::BadPart {
                    what: name.to_string(),
                    why: format!("mass must be a positive number of kg, got {m}"),
                })
            }
            None if props.mass() > 0.0 && props.mass().is_finite() => props.mass(),
            None => 0.2,
        };
        let aabb = shape.local_aabb();
        let mut max_radius: f32 = 0.0;
        for p in outline.iter().flatten() {
            max_radius = max_radius.max((p - centre_of_mass).norm());
        }
        for (pose, part) in shape.parts() {
            if let Some(support) = part.as_support_map() {
                for d in sample_directions() {
                    let local = pose.inverse_transform_vector(d);
                    let p =
                        from_glam_point(pose.transform_point(support.local_support_point(local)));
                    max_radius = max_radius.max((p - centre_of_mass).norm());
                }
            }
        }
        Ok(Object {
            name: name.to_string(),
            shape,
            mass_kg: mass,
            centre_of_mass,
            max_radius_mm: max_radius,
            aabb_min: from_glam_point(aabb.mins),
            aabb_max: from_glam_point(aabb.maxs),
            outline: Arc::new(outline),
            symmetric_about_vertical: false,
            dynamic: Arc::new(OnceLock::new()),
        })
    }

    /// The object's parts as the physics engine collides them: convex pieces in the object
    /// frame. Boxes, cylinders, spheres, capsules and hulls serve as they are; the exact
    /// ellipsoid (a support map the contact generator cannot take) becomes a fine hull
    /// (chord error under 0.2 mm on a 100 mm semi-axis); a mesh becomes its convex
    /// decomposition (VHACD, resolution 64), computed once per object and shared by its
    /// clones.
    pub fn dynamic_parts(&self) -> &[(parry3d::math::Pose, SharedShape)] {
        self.dynamic.get_or_init(|| {
            self.shape
                .parts()
                .iter()
                .flat_map(|(pose, shape)| dynamic_pieces(pose, shape))
                .collect()
        })
    }
}

/// One part as convex pieces for the physics engine (see `Object::dynamic_parts`).
fn dynamic_pieces(
    pose: &parry3d::math::Pose,
    shape: &SharedShape,
) -> Vec<(parry3d::math::Pose, SharedShape)> {
    if let Some(e) = shape.as_shape::<crate::ellipsoid::Ellipsoid>() {
        let (vertices, _) = parry3d::shape::Ball::new(1.0).to_trimesh(24, 48);
        let points: Vec<Vector> = vertices.into_iter().map(|p| p * e.semi_axes).collect();
        if let Some(hull) = SharedShape::convex_hull(&points) {
            return vec![(*pose, hull)];
        }
    }
    if let Some(mesh) = shape.as_trimesh() {
        let params = parry3d::transformation::vhacd::VHACDParameters {
            resolution: 64,
            concavity: 0.01,
            ..Default::default()
        };
        // The decomposition's hulls, not parry's `convex_decomposition_with_params`: that
        // panics when the voxels give no hull (a mesh too thin for the voxel grid); then
        // the mesh's own convex hull stands in.
        let decomposition = parry3d::transformation::vhacd::VHACD::decompose(
            &params,
            mesh.vertices(),
            mesh.indices(),
            true,
        );
        let hulls: Vec<SharedShape> = decomposition
            .compute_exact_convex_hulls(mesh.vertices(), mesh.indices())
            .into_iter()
            .filter_map(|(vertices, indices)| SharedShape::convex_mesh(vertices, &indices))
            .collect();
        if !hulls.is_empty() {
            return hulls.into_iter().map(|h| (*pose, h)).collect();
        }
        if let Some(hull) = SharedShape::convex_hull(mesh.vertices()) {
            return vec![(*pose, hull)];
        }
    }
    vec![(*pose, shape.clone())]
}

impl Object {
    /// The same object with a mesh replaced by its convex decomposition (`dynamic_parts`):
    /// a stand-in that answers distance queries in microseconds where the mesh takes tens to
    /// hundreds (a planner screens candidate grasps on it, then checks the best on the mesh).
    /// None for an object of convex parts, which is fast already.
    pub fn convex_stand_in(&self) -> Option<Object> {
        let has_mesh = self
            .shape
            .parts()
            .iter()
            .any(|(_, s)| s.as_trimesh().is_some());
        has_mesh.then(|| Object {
            name: format!("{} (convex stand-in)", self.name),
            shape: ObjectShape::new(self.dynamic_parts().to_vec()),
            dynamic: self.dynamic.clone(),
            outline: self.outline.clone(),
            ..*self
        })
    }
}
