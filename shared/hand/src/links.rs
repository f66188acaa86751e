//! Collision geometry of each link, in the link's own frame (see `kinematics`).
//!
//! Shapes are convex so that parry's GJK answers distance queries in microseconds: the palm
//! and proximal links are boxes, the distal link is the convex hull of its side profile,
//! with the flat pad on its +y side tapering towards the tip as GraspIt!'s link3 does.

use crate::barrett;
use crate::kinematics::LinkId;
use crate::parry_bridge::{to_pose, to_vec};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use parry3d::shape::SharedShape;

/// A link's collision shape and where it sits in the link frame.
#[derive(Clone)]
pub struct LinkCollider {
    pub link: LinkId,
    /// Shape frame in the link frame.
    pub local: Isometry3<f32>,
    pub shape: SharedShape,
    /// Corner points of the shape in the link frame (drawing, motion bounds).
    pub corners: Vec<Point3<f32>>,
    /// Points on the gripping surface, link frame: where contact patches are sampled for
    /// the grasp analysis (the tactile cells' faces on the pads, a grid on the proximal
    /// link's inner face).
    pub surface_samples: Vec<Point3<f32>>,
}

impl std::fmt::Debug for LinkCollider {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LinkCollider")
            .field("link", &self.link)
            .field("local", &self.local)
            .field("corners", &self.corners.len())
            .finish()
    }
}

impl LinkCollider {
    /// The farthest any point of this link lies from its frame origin: with the joint axis
    /// through the origin, it bounds the speed of the link's points per radian of the joint.
    pub fn max_radius(&self) -> f32 {
        self.corners
            .iter()
            .map(|p| p.coords.norm())
            .fold(0.0, f32::max)
    }

    /// The parry pose of the shape for a given link pose in the hand (or world) frame.
    pub fn shape_pose(&self, link_pose: &Isometry3<f32>) -> parry3d::math::Pose {
        to_pose(&(link_pose * self.local))
    }
}

fn box_corners(centre: Vector3<f32>, half: Vector3<f32>) -> Vec<Point3<f32>> {
    let mut corners = Vec::with_capacity(8);
    for sx in [-1.0, 1.0] {
        for sy in [-1.0, 1.0] {
            for sz in [-1.0, 1.0] {
                corners.push(Point3::from(
                    centre + Vector3::new(sx * half.x, sy * half.y, sz * half.z),
                ));
            }
        }
    }
    corners
}

fn cuboid(
    link: LinkId,
    centre: Vector3<f32>,
    half: Vector3<f32>,
    surface_samples: Vec<Point3<f32>>,
) -> LinkCollider {
    LinkCollider {
        link,
        local: Isometry3::from_parts(Translation3::from(centre), Default::default()),
        // A convex hull, not `SharedShape::cuboid`: parry 0.31's dedicated cuboid-cuboid
        // distance returned 23.9 mm for a 0.76 mm gap between a link and a box object, where
        // GJK on the same boxes as polyhedra answers right (see world's closure tests).
        shape: SharedShape::convex_hull(
            &box_corners(Vector3::zeros(), half)
                .iter()
                .map(|p| to_vec(&p.coords))
                .collect::<Vec<_>>(),
        )
        .expect("a box with positive extents has a hull"),
        corners: box_corners(centre, half),
        surface_samples,
    }
}

/// The faces of a link's tactile cells that lie on its surface.
fn pad_samples(link: LinkId) -> Vec<Point3<f32>> {
    crate::tactile::tactile_cells()
        .iter()
        .filter(|c| c.link == link)
        .map(|c| c.centre + c.normal.component_mul(&c.half_extents))
        .collect()
}

/// Side profile of the distal link as (x along the link, y bottom, y top, half width): the
/// pad (top, +y) is flat at y = 12 over the four long rows (to x = 43), then follows the tops
/// of [GT]'s curving rows (11 at x = 49, 9.5 at 52.5, 8 at 55.5, 5.5 at 57.5) and rounds off at
/// the tip (x = 59). The top chain's slopes fall monotonically, so its hull keeps every cell's
/// top face on or just under the pad surface.
const DISTAL_PROFILE: [(f32, f32, f32, f32); 7] = [
    (-4.0, -9.0, 12.0, 12.5),
    (43.0, -7.5, 12.0, 10.5),
    (49.0, -7.0, 11.0, 10.0),
    (52.5, -5.5, 9.5, 9.5),
    (55.5, -4.0, 8.0, 9.0),
    (57.5, -3.0, 5.5, 8.5),
    (barrett::DISTAL_REACH_MM, -1.0, 3.0, 7.0),
];

fn distal_link(link: LinkId) -> LinkCollider {
    let mut points = Vec::new();
    for (x, y_bottom, y_top, half_width) in DISTAL_PROFILE {
        for y in [y_bottom, y_top] {
            for z in [-half_width, half_width] {
                points.push(Point3::new(x, y, z));
            }
        }
    }
    let glam_points: Vec<_> = points.iter().map(|p| to_vec(&p.coords)).collect();
    let shape = SharedShape::convex_hull(&glam_points)
        .expect("the distal profile is a fixed, full-dimensional point set");
    LinkCollider {
        link,
        local: Isometry3::identity(),
        shape,
        corners: points,
        surface_samples: pad_samples(link),
    }
}

/// The collider of one link.
pub fn link_collider(link: LinkId) -> LinkCollider {
    match link {
        LinkId::Palm => {
            let [hx, hy, hz] = barrett::PALM_HALF_EXTENTS_MM;
            // The palm surface is z = 0; the body lies behind it.
            let mut samples = pad_samples(link);
            // The palm reaches past its cells: sample its rim too.
            for (x, y) in [
                (-42.0, -42.0),
                (42.0, -42.0),
                (-42.0, 42.0),
                (42.0, 42.0),
                (0.0, 42.0),
                (0.0, -42.0),
            ] {
                samples.push(Point3::new(x, y, 0.0));
            }
            cuboid(
                link,
                Vector3::new(0.0, 0.0, -hz),
                Vector3::new(hx, hy, hz),
                samples,
            )
        }
        LinkId::Proximal(_) => {
            let half_length = barrett::PROXIMAL_LENGTH_MM / 2.0;
            let inner = barrett::PROXIMAL_INNER_FACE_MM;
            let mut samples = Vec::new();
            for i in 0..7 {
                for z in [-10.0, 0.0, 10.0] {
                    samples.push(Point3::new(5.0 + 10.0 * i as f32, inner, z));
                }
            }
            cuboid(
                link,
                Vector3::new(
                    half_length,
                    inner - barrett::PROXIMAL_HALF_THICKNESS_MM,
                    0.0,
                ),
                Vector3::new(
                    half_length,
                    barrett::PROXIMAL_HALF_THICKNESS_MM,
                    barrett::PROXIMAL_HALF_WIDTH_MM,
                ),
                samples,
            )
        }
        LinkId::Distal(_) => distal_link(link),
    }
}

/// Colliders of all seven links, in `LinkId::ALL` order. Made once per process: their
/// convex hulls were a fifth of the database build's time when every simulated grasp made
/// them again (the shapes are shared, not copied).
pub fn hand_colliders() -> Vec<LinkCollider> {
    static COLLIDERS: std::sync::OnceLock<Vec<LinkCollider>> = std::sync::OnceLock::new();
    COLLIDERS
        .get_or_init(|| LinkId::ALL.iter().map(|&l| link_collider(l)).collect())
        .clone()
}
