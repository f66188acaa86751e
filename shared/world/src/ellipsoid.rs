//! An exact ellipsoid for parry, as a support map: parry has none, and a tessellated hull
//! fine enough for the tactile cells (1 mm) costs a linear scan of ~1000 vertices per support
//! query, which made ellipsoid closures ten times slower than the other primitives.
//!
//! The support point of the ellipsoid `x^T D^-2 x <= 1`, `D = diag(a, b, c)`, in direction
//! `d` is `D^2 d / |D d|`. GJK and EPA (distance, contact) only need that; point projection
//! and ray casts go through parry's support-map helpers.

use parry3d::bounding_volume::{Aabb, BoundingSphere};
use parry3d::mass_properties::MassProperties;
use parry3d::math::{Pose, Real, Vector};
use parry3d::query::details::local_point_projection_on_support_map;
use parry3d::query::gjk::VoronoiSimplex;
use parry3d::query::{PointProjection, PointQuery, Ray, RayCast, RayIntersection};
use parry3d::shape::{FeatureId, Shape, ShapeType, SupportMap, TypedShape};

/// An ellipsoid centred on its frame's origin, semi-axes along x, y, z (mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    pub semi_axes: Vector,
}

impl Ellipsoid {
    pub fn new(a: f32, b: f32, c: f32) -> Self {
        Ellipsoid {
            semi_axes: Vector::new(a, b, c),
        }
    }
}

impl SupportMap for Ellipsoid {
    fn local_support_point(&self, dir: Vector) -> Vector {
        let scaled = dir * self.semi_axes;
        let norm = scaled.length();
        if norm <= Real::EPSILON {
            return Vector::new(self.semi_axes.x, 0.0, 0.0);
        }
        scaled * self.semi_axes / norm
    }
}

impl PointQuery for Ellipsoid {
    fn project_local_point(&self, point: Vector, solid: bool) -> PointProjection {
        local_point_projection_on_support_map(self, &mut VoronoiSimplex::new(), point, solid)
    }

    fn project_local_point_and_get_feature(&self, point: Vector) -> (PointProjection, FeatureId) {
        (self.project_local_point(point, false), FeatureId::Unknown)
    }
}

impl RayCast for Ellipsoid {
    fn cast_local_ray_and_get_normal(
        &self,
        ray: &Ray,
        max_time_of_impact: Real,
        solid: bool,
    ) -> Option<RayIntersection> {
        parry3d::query::details::local_ray_intersection_with_support_map_with_params(
            self,
            &mut VoronoiSimplex::new(),
            ray,
            max_time_of_impact,
            solid,
        )
    }
}

impl Shape for Ellipsoid {
    fn compute_local_aabb(&self) -> Aabb {
        Aabb::new(-self.semi_axes, self.semi_axes)
    }

    fn compute_local_bounding_sphere(&self) -> BoundingSphere {
        BoundingSphere::new(Vector::ZERO, self.semi_axes.max_element())
    }

    fn compute_aabb(&self, position: &Pose) -> Aabb {
        // The extent along each world axis e is the support distance |D R^T e|.
        let r = glam_rotation_matrix(position);
        let half = Vector::new(
            (r.row(0) * self.semi_axes).length(),
            (r.row(1) * self.semi_axes).length(),
            (r.row(2) * self.semi_axes).length(),
        );
        Aabb::new(position.translation - half, position.translation + half)
    }

    fn clone_dyn(&self) -> Box<dyn Shape> {
        Box::new(*self)
    }

    fn scale_dyn(&self, scale: Vector, _num_subdivisions: u32) -> Option<Box<dyn Shape>> {
        Some(Box::new(Ellipsoid {
            semi_axes: self.semi_axes * scale.abs(),
        }))
    }

    fn mass_properties(&self, density: Real) -> MassProperties {
        let [a, b, c] = self.semi_axes.to_array();
        let mass = density * 4.0 / 3.0 * std::f32::consts::PI * a * b * c;
        let inertia = Vector::new(b * b + c * c, a * a + c * c, a * a + b * b) * (mass / 5.0);
        MassProperties::new(Vector::ZERO, mass, inertia)
    }

    fn is_convex(&self) -> bool {
        true
    }

    fn shape_type(&self) -> ShapeType {
        ShapeType::Custom
    }

    fn as_typed_shape(&self) -> TypedShape<'_> {
        TypedShape::Custom(self)
    }

    fn ccd_thickness(&self) -> Real {
        self.semi_axes.min_element()
    }

    fn ccd_angular_thickness(&self) -> Real {
        std::f32::consts::FRAC_PI_2
    }

    fn as_support_map(&self) -> Option<&dyn SupportMap> {
        Some(self as &dyn SupportMap)
    }
}

fn glam_rotation_matrix(pose: &Pose) -> parry3d::math::Matrix {
    parry3d::math::Matrix::from_quat(pose.rotation)
}
