//! The families, the parameters of one shape and the ranges they are drawn from. Sizes are
//! what a Barrett hand can close around (about 20 to 110 mm across its grasp); masses come
//! from a density range over the enclosed volume, as real objects' do.

use crate::mesh::{self, TriangleMesh};
use nalgebra::Point3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Mesh resolution: rings (latitudes, or the tube's circle) and segments (around the axis).
const RINGS: usize = 24;
const SEGMENTS: usize = 48;

/// Density of the material, kg/m^3 (light foam-filled plastic to solid wood and water).
pub const DENSITY_KG_M3: [f32; 2] = [300.0, 1500.0];
/// Friction with the hand's pads (slippery plastic to rubbery).
pub const FRICTION: [f32; 2] = [0.3, 0.8];

/// A family of shapes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    /// Between an ellipsoid, a box and a cylinder: semi-axes and two roundness exponents.
    Superquadric,
    /// A truncated cone standing on its larger or smaller end.
    Frustum,
    Cone,
    Torus,
    /// The convex hull of random points in an ellipsoid: faceted, irregular.
    ConvexHull,
    /// A cylinder with a ring handle on its side.
    Mug,
    /// A box with a wider, flat lid on top.
    BoxWithLid,
    /// A box with a narrow stem (a knob, a spout) on top.
    BoxWithStem,
    /// A cylinder, a shoulder and a neck.
    Bottle,
}

impl Family {
    pub const ALL: [Family; 9] = [
        Family::Superquadric,
        Family::Frustum,
        Family::Cone,
        Family::Torus,
        Family::ConvexHull,
        Family::Mug,
        Family::BoxWithLid,
        Family::BoxWithStem,
        Family::Bottle,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Family::Superquadric => "superquadric",
            Family::Frustum => "frustum",
            Family::Cone => "cone",
            Family::Torus => "torus",
            Family::ConvexHull => "convex_hull",
            Family::Mug => "mug",
            Family::BoxWithLid => "box_lid",
            Family::BoxWithStem => "box_stem",
            Family::Bottle => "bottle",
        }
    }

    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// Each parameter's name and range (inclusive), in the order `ShapeParams::values` gives
    /// them.
    pub fn ranges(self) -> &'static [(&'static str, f32, f32)] {
        match self {
            Family::Superquadric => &[
                ("semi_axis_x_mm", 20.0, 50.0),
                ("semi_axis_y_mm", 20.0, 50.0),
                ("semi_axis_z_mm", 25.0, 90.0),
                ("exponent_latitude", 0.3, 1.5),
                ("exponent_longitude", 0.3, 1.5),
            ],
            Family::Frustum => &[
                ("bottom_radius_mm", 15.0, 50.0),
                ("top_radius_mm", 10.0, 50.0),
                ("height_mm", 60.0, 200.0),
            ],
            Family::Cone => &[("radius_mm", 25.0, 55.0), ("height_mm", 60.0, 180.0)],
            Family::Torus => &[
                ("major_radius_mm", 30.0, 60.0),
                ("minor_radius_mm", 10.0, 25.0),
            ],
            Family::ConvexHull => &[
                ("semi_axis_x_mm", 25.0, 60.0),
                ("semi_axis_y_mm", 25.0, 60.0),
                ("semi_axis_z_mm", 25.0, 80.0),
                ("points", 8.0, 40.0),
            ],
            // Ranges that keep the parts apart: the handle within the body's height, the
            // stem and the neck narrower than what they stand on.
            Family::Mug => &[
                ("radius_mm", 30.0, 50.0),
                ("height_mm", 80.0, 130.0),
                ("handle_major_mm", 15.0, 25.0),
                ("handle_minor_mm", 5.0, 8.0),
            ],
            Family::BoxWithLid => &[
                ("width_mm", 40.0, 90.0),
                ("depth_mm", 40.0, 90.0),
                ("height_mm", 60.0, 160.0),
                ("lid_overhang_mm", 3.0, 10.0),
                ("lid_height_mm", 10.0, 30.0),
            ],
            Family::BoxWithStem => &[
                ("width_mm", 40.0, 90.0),
                ("depth_mm", 40.0, 90.0),
                ("height_mm", 60.0, 160.0),
                ("stem_width_mm", 15.0, 30.0),
                ("stem_height_mm", 20.0, 60.0),
            ],
            Family::Bottle => &[
                ("body_radius_mm", 20.0, 45.0),
                ("body_height_mm", 80.0, 170.0),
                ("shoulder_height_mm", 10.0, 40.0),
                ("neck_radius_mm", 8.0, 16.0),
                ("neck_height_mm", 20.0, 60.0),
            ],
        }
    }
}

impl std::fmt::Display for Family {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One shape's parameters, in mm (`values` in the order of `Family::ranges`).
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeParams {
    pub family: Family,
    pub values: Vec<f32>,
    /// The hull's own point stream (ignored by the other families).
    pub seed: u64,
}

/// One shape of the library: its mesh in its own frame (mm), its mass and its friction.
#[derive(Debug, Clone, PartialEq)]
pub struct Shape {
    pub name: String,
    pub params: ShapeParams,
    pub mesh: TriangleMesh,
    pub mass_kg: f32,
    pub friction: f32,
}

/// A shape that cannot be made.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ShapeError {
    #[error("{family}.{field} = {value} is outside its range {lo} to {hi}")]
    OutOfRange {
        family: Family,
        field: &'static str,
        value: f32,
        lo: f32,
        hi: f32,
    },
    #[error("{family} takes {expected} parameters ({names}), not {given}")]
    WrongCount {
        family: Family,
        expected: usize,
        given: usize,
        names: String,
    },
    #[error("{family}.minor_radius_mm = {minor} must be under 0.6 x major_radius_mm = {major}: the tube would close its hole")]
    TorusWithoutHole {
        family: Family,
        minor: f32,
        major: f32,
    },
}

impl ShapeParams {
    /// Checks every value against its family's range, naming the first one outside.
    pub fn check(&self) -> Result<(), ShapeError> {
        let ranges = self.family.ranges();
        if self.values.len() != ranges.len() {
            return Err(ShapeError::WrongCount {
                family: self.family,
                expected: ranges.len(),
                given: self.values.len(),
                names: ranges.iter().map(|r| r.0).collect::<Vec<_>>().join(", "),
            });
        }
        for (&value, &(field, lo, hi)) in self.values.iter().zip(ranges) {
            if !(value.is_finite() && (lo..=hi).contains(&value)) {
                return Err(ShapeError::OutOfRange {
                    family: self.family,
                    field,
                    value,
                    lo,
                    hi,
                });
            }
        }
        if self.family == Family::Torus && self.values[1] >= 0.6 * self.values[0] {
            return Err(ShapeError::TorusWithoutHole {
                family: self.family,
                minor: self.values[1],
                major: self.values[0],
            });
        }
        Ok(())
    }

    /// The closed mesh of these parameters (checked first).
    pub fn mesh(&self) -> Result<TriangleMesh, ShapeError> {
        self.check()?;
        let v = &self.values;
        Ok(match self.family {
            Family::Superquadric => {
                mesh::superquadric([v[0], v[1], v[2]], [v[3], v[4]], RINGS, SEGMENTS)
            }
            Family::Frustum => mesh::frustum(v[0], v[1], v[2], SEGMENTS),
            Family::Cone => mesh::frustum(v[0], 0.0, v[1], SEGMENTS),
            Family::Torus => mesh::torus(v[0], v[1], RINGS, SEGMENTS),
            Family::ConvexHull => {
                let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
                let points: Vec<Point3<f32>> = (0..v[3] as usize)
                    .map(|_| loop {
                        let p: [f32; 3] = [0, 1, 2].map(|_| rng.random_range(-1.0..=1.0));
                        if p.iter().map(|c| c * c).sum::<f32>() <= 1.0 {
                            break Point3::new(v[0] * p[0], v[1] * p[1], v[2] * p[2]);
                        }
                    })
                    .collect();
                mesh::convex_hull(&points)
            }
            Family::Mug => mesh::mug(v[0], v[1], v[2], v[3], RINGS, SEGMENTS),
            Family::BoxWithLid => {
                let lid = [v[0] + 2.0 * v[3], v[1] + 2.0 * v[3], v[4]];
                mesh::stepped_box([v[0], v[1], v[2]], lid)
            }
            Family::BoxWithStem => mesh::stepped_box([v[0], v[1], v[2]], [v[3], v[3], v[4]]),
            Family::Bottle => mesh::bottle(v[0], v[1], v[2], v[3], v[4], SEGMENTS),
        })
    }
}

/// A shape of `params`, its mass from `density_kg_m3` over its volume.
pub fn shape(
    name: &str,
    params: ShapeParams,
    density_kg_m3: f32,
    friction: f32,
) -> Result<Shape, ShapeError> {
    let mesh = params.mesh()?;
    let mass_kg = (mesh.volume_mm3() * 1e-9 * density_kg_m3 as f64) as f32;
    Ok(Shape {
        name: name.to_string(),
        params,
        mesh,
        mass_kg,
        friction,
    })
}

/// `count` shapes of `family` drawn uniformly over its ranges, the same for the same seed:
/// named `family-seed-index`.
pub fn draw(family: Family, count: usize, seed: u64) -> Vec<Shape> {
    let family_index = Family::ALL.iter().position(|f| *f == family).unwrap_or(0) as u64;
    let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(31).wrapping_add(family_index));
    (0..count)
        .map(|i| {
            let mut values: Vec<f32> = family
                .ranges()
                .iter()
                .map(|&(_, lo, hi)| rng.random_range(lo..=hi))
                .collect();
            if family == Family::Torus {
                // Keep the hole open: the tube under 0.6 of the major radius.
                let (lo, hi) = (family.ranges()[1].1, family.ranges()[1].2);
                values[1] = lo + (values[1] - lo) / (hi - lo) * (hi.min(0.59 * values[0]) - lo);
            }
            if family == Family::ConvexHull {
                values[3] = values[3].round();
            }
            let params = ShapeParams {
                family,
                values,
                seed: rng.random(),
            };
            let density = rng.random_range(DENSITY_KG_M3[0]..=DENSITY_KG_M3[1]);
            let friction = rng.random_range(FRICTION[0]..=FRICTION[1]);
            shape(&format!("{family}-{seed}-{i}"), params, density, friction)
                .expect("drawn within the ranges")
        })
        .collect()
}
