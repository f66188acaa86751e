//! Objects from triangle meshes: Wavefront OBJ files set on the table, and surfaces given in
//! the object frame (the local-geometry path's patches). A mesh is refused when it cannot
//! stand for a solid object (degenerate, flat, empty, or of an absurd size).

use crate::geometry::ObjectShape;
use crate::object::{Object, ObjectError};
use hand::parry_bridge::{from_glam_point, to_glam_point};
use nalgebra::Point3;
use parry3d::math::Vector;
use parry3d::shape::SharedShape;
use std::path::Path;

/// Largest extent of a mesh object, mm: beyond it the scale is surely wrong (a mesh in
/// millimetres given `scale=1000`), and no hand could grasp it anyway.
pub const MAX_MESH_EXTENT_MM: f32 = 2000.0;
/// Smallest extent along any axis and smallest enclosed volume: a flat or empty mesh has no
/// solid for the physics engine to hold (its convex decomposition would find nothing).
pub const MIN_MESH_EXTENT_MM: f32 = 1.0;
pub const MIN_MESH_VOLUME_MM3: f32 = 1.0;

/// Refuses a mesh that cannot stand for a solid object: every triangle degenerate, flat,
/// enclosing no volume, or of an absurd size. `extent` is the bounding box's size, mm.
fn check_mesh_solid(
    vertices: &[Vector],
    indices: &[[u32; 3]],
    extent: Vector,
    scale: f32,
) -> Result<(), String> {
    let largest = extent.max_element();
    if largest > MAX_MESH_EXTENT_MM {
        return Err(format!(
            "is {largest:.0} mm across (scale {scale}): larger than {MAX_MESH_EXTENT_MM} mm; is the scale right?"
        ));
    }
    // In f64: a large mesh's small triangles must not round to zero area.
    // (nalgebra's f64 vectors: glam's `as_dvec3` needs a glam feature this crate does not ask for.)
    let corners = |t: &[u32; 3]| {
        t.map(|i| {
            let v = vertices[i as usize];
            nalgebra::Vector3::new(v.x as f64, v.y as f64, v.z as f64)
        })
    };
    let real = indices
        .iter()
        .map(corners)
        .filter(|[a, b, c]| (b - a).cross(&(c - a)).norm() > 1e-9)
        .count();
    if real == 0 {
        return Err(format!(
            "all {} triangles are degenerate (zero area)",
            indices.len()
        ));
    }
    let smallest = extent.min_element();
    if smallest < MIN_MESH_EXTENT_MM {
        return Err(format!(
            "is flat: {smallest} mm along its thinnest axis (at least {MIN_MESH_EXTENT_MM} mm)"
        ));
    }
    // The divergence theorem over the triangles: the volume a closed surface encloses (an
    // open one gives roughly that of its closure).
    let volume = indices
        .iter()
        .map(corners)
        .map(|[a, b, c]| a.dot(&b.cross(&c)))
        .sum::<f64>()
        .abs()
        / 6.0;
    if volume < MIN_MESH_VOLUME_MM3 as f64 {
        return Err(format!(
            "encloses no volume ({volume:.3} mm^3 from {real} triangles): not a solid"
        ));
    }
    Ok(())
}

impl Object {
    /// Loads a Wavefront OBJ mesh, scales it (e.g. 1000 for a mesh in metres) and sets it on
    /// the table: its lowest point at z = 0, its footprint centred on the origin.
    pub fn from_obj_file(
        path: &Path,
        scale: f32,
        mass_kg: Option<f32>,
    ) -> Result<Self, ObjectError> {
        let mesh_error = |why: String| ObjectError::Mesh {
            path: path.to_path_buf(),
            why,
        };
        if !(scale.is_finite() && scale > 0.0) {
            return Err(mesh_error(format!(
                "scale must be a positive number, got {scale}"
            )));
        }
        let (models, _) = tobj::load_obj(
            path,
            &tobj::LoadOptions {
                triangulate: true,
                single_index: true,
                ..Default::default()
            },
        )
        .map_err(|e| mesh_error(e.to_string()))?;
        let mut vertices: Vec<Vector> = Vec::new();
        let mut indices: Vec<[u32; 3]> = Vec::new();
        for model in &models {
            let base = vertices.len() as u32;
            let m = &model.mesh;
            vertices.extend(
                m.positions
                    .chunks_exact(3)
                    .map(|p| Vector::new(p[0], p[1], p[2]) * scale),
            );
            indices.extend(
                m.indices
                    .chunks_exact(3)
                    .map(|t| [base + t[0], base + t[1], base + t[2]]),
            );
        }
        if indices.is_empty() {
            return Err(mesh_error("has no triangles".to_string()));
        }
        if vertices.iter().any(|v| !v.is_finite()) {
            return Err(mesh_error(
                "has a vertex that is not a finite number".to_string(),
            ));
        }
        if let Some(t) = indices
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(mesh_error(format!(
                "triangle {t:?} names a vertex that is not there ({} vertices)",
                vertices.len()
            )));
        }
        let (mut lo, mut hi) = (vertices[0], vertices[0]);
        for v in &vertices {
            lo = lo.min(*v);
            hi = hi.max(*v);
        }
        check_mesh_solid(&vertices, &indices, hi - lo, scale).map_err(mesh_error)?;
        let shift = Vector::new(-(lo.x + hi.x) / 2.0, -(lo.y + hi.y) / 2.0, -lo.z);
        for v in &mut vertices {
            *v += shift;
        }
        let outline = indices
            .iter()
            .map(|t| t.map(|i| from_glam_point(vertices[i as usize])))
            .collect();
        let mesh = parry3d::shape::TriMesh::with_flags(
            vertices,
            indices,
            parry3d::shape::TriMeshFlags::ORIENTED
                | parry3d::shape::TriMeshFlags::MERGE_DUPLICATE_VERTICES,
        )
        .map_err(|e| mesh_error(e.to_string()))?;
        let name = path
            .file_stem()
            .map_or("mesh".to_string(), |s| s.to_string_lossy().into_owned());
        Self::finish(
            &name,
            ObjectShape::new(vec![(
                parry3d::math::Pose::identity(),
                SharedShape::new(mesh),
            )]),
            mass_kg,
            outline,
        )
    }

    /// An object of one triangle mesh given in the object frame as it is (no recentring): a
    /// reconstructed surface, which need not be closed. `mass_kg` None: 0.2 kg.
    pub fn from_surface_mesh(
        name: &str,
        vertices: &[Point3<f32>],
        triangles: &[[u32; 3]],
        mass_kg: Option<f32>,
    ) -> Result<Self, ObjectError> {
        let mesh_error = |why: String| ObjectError::BadPart {
            what: name.to_string(),
            why,
        };
        if triangles.is_empty() {
            return Err(mesh_error("has no triangles".to_string()));
        }
        if vertices
            .iter()
            .any(|v| !v.coords.iter().all(|c| c.is_finite()))
        {
            return Err(mesh_error(
                "has a vertex that is not a finite number".to_string(),
            ));
        }
        if let Some(t) = triangles
            .iter()
            .find(|t| t.iter().any(|&i| i as usize >= vertices.len()))
        {
            return Err(mesh_error(format!(
                "triangle {t:?} names a vertex that is not there"
            )));
        }
        let points: Vec<Vector> = vertices.iter().map(to_glam_point).collect();
        let outline = triangles
            .iter()
            .map(|t| t.map(|i| vertices[i as usize]))
            .collect();
        let mesh = parry3d::shape::TriMesh::new(points, triangles.to_vec())
            .map_err(|e| mesh_error(e.to_string()))?;
        Self::finish(
            name,
            ObjectShape::new(vec![(
                parry3d::math::Pose::identity(),
                SharedShape::new(mesh),
            )]),
            Some(mass_kg.unwrap_or(0.2)),
            outline,
        )
    }
}
