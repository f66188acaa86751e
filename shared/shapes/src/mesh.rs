//! Closed triangle meshes of the families: built on parameter grids (poles and cap centres as
//! single vertices, so every edge is shared by exactly two triangles), turned outward by the
//! sign of their volume, and written as Wavefront OBJ.

use hand::parry_bridge::{from_glam_point, to_glam_point};
use nalgebra::Point3;
use std::collections::HashMap;
use std::f32::consts::{FRAC_PI_2, PI, TAU};
use std::fmt::Write;

/// A triangle mesh in mm, triangles counter-clockwise seen from outside.
#[derive(Clone, Debug, PartialEq)]
pub struct TriangleMesh {
    pub vertices: Vec<Point3<f32>>,
    pub triangles: Vec<[u32; 3]>,
}

impl TriangleMesh {
    /// The volume it encloses, mm^3 (divergence theorem; positive when the triangles face
    /// outward).
    pub fn volume_mm3(&self) -> f64 {
        self.triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| self.vertices[i as usize].coords.cast::<f64>());
                a.dot(&b.cross(&c))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Why the mesh is not a closed surface, if it is not: every directed edge must appear
    /// once and its reverse once, and no triangle may be degenerate.
    pub fn closed_surface_error(&self) -> Option<String> {
        let mut edges: HashMap<(u32, u32), usize> = HashMap::new();
        for (k, t) in self.triangles.iter().enumerate() {
            if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
                return Some(format!("triangle {k} {t:?} repeats a vertex"));
            }
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            if (b - a).cross(&(c - a)).norm() <= 1e-9 {
                return Some(format!("triangle {k} {t:?} has no area"));
            }
            for e in [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])] {
                *edges.entry(e).or_default() += 1;
            }
        }
        for (&(a, b), &n) in &edges {
            if n != 1 || edges.get(&(b, a)) != Some(&1) {
                return Some(format!(
                    "edge {a}-{b} is used {n} times one way and {} the other",
                    edges.get(&(b, a)).copied().unwrap_or(0)
                ));
            }
        }
        None
    }

    /// Closes a stack of rings (each counter-clockwise seen from its top side, all with the
    /// same count) with side quads, a bottom fan around `bottom` and a top fan around `top`
    /// (one ring: a double cone, the top fan its side).
    pub fn loft(rings: &[Vec<Point3<f32>>], bottom: Point3<f32>, top: Point3<f32>) -> Self {
        let n = rings[0].len();
        let mut vertices: Vec<Point3<f32>> = rings.iter().flatten().copied().collect();
        let at = |i: usize, j: usize| (i * n + j % n) as u32;
        let mut triangles = Vec::with_capacity(2 * n * rings.len());
        for i in 0..rings.len() - 1 {
            for j in 0..n {
                triangles.push([at(i, j), at(i, j + 1), at(i + 1, j)]);
                triangles.push([at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)]);
            }
        }
        let b = vertices.len() as u32;
        vertices.push(bottom);
        let t = vertices.len() as u32;
        vertices.push(top);
        let last = rings.len() - 1;
        for j in 0..n {
            triangles.push([b, at(0, j + 1), at(0, j)]);
            triangles.push([t, at(last, j), at(last, j + 1)]);
        }
        TriangleMesh {
            vertices,
            triangles,
        }
    }

    /// Wavefront OBJ text: `header` as comment lines, then the vertices (mm, to 0.1 um) and
    /// the triangles (1-based).
    pub fn to_obj(&self, header: &[&str]) -> String {
        let mut out = String::new();
        for line in header {
            let _ = writeln!(out, "# {line}");
        }
        for v in &self.vertices {
            let _ = writeln!(out, "v {:.4} {:.4} {:.4}", v.x, v.y, v.z);
        }
        for t in &self.triangles {
            let _ = writeln!(out, "f {} {} {}", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        out
    }

    /// The same surface with its triangles facing outward.
    fn outward(mut self) -> Self {
        if self.volume_mm3() < 0.0 {
            for t in &mut self.triangles {
                t.swap(1, 2);
            }
        }
        self
    }
}

/// A closed surface over a grid of `rings` latitudes (poles excluded) and `segments`
/// longitudes, with a single vertex at each pole: `point(latitude, longitude)` with latitude
/// in (-pi/2, pi/2), and the poles given.
fn latitude_grid(
    rings: usize,
    segments: usize,
    bottom: Point3<f32>,
    top: Point3<f32>,
    point: impl Fn(f32, f32) -> Point3<f32>,
) -> TriangleMesh {
    let stack: Vec<Vec<Point3<f32>>> = (0..rings)
        .map(|r| {
            let latitude = -FRAC_PI_2 + PI * (r + 1) as f32 / (rings + 1) as f32;
            (0..segments)
                .map(|s| point(latitude, TAU * s as f32 / segments as f32))
                .collect()
        })
        .collect();
    TriangleMesh::loft(&stack, bottom, top).outward()
}

/// `sign(w) |w|^m`: the superquadric's signed power.
fn signed_power(w: f32, m: f32) -> f32 {
    w.signum() * w.abs().powf(m)
}

/// A superquadric of semi-axes `a`, `b`, `c` (x, y, z) and exponents `e1` (latitude: 1 round,
/// towards 0 a flat top and bottom) and `e2` (longitude: 1 round, towards 0 square).
pub fn superquadric(
    semi_axes: [f32; 3],
    exponents: [f32; 2],
    rings: usize,
    segments: usize,
) -> TriangleMesh {
    let [a, b, c] = semi_axes;
    let [e1, e2] = exponents;
    latitude_grid(
        rings,
        segments,
        Point3::new(0.0, 0.0, -c),
        Point3::new(0.0, 0.0, c),
        |eta, omega| {
            let ce = signed_power(eta.cos(), e1);
            Point3::new(
                a * ce * signed_power(omega.cos(), e2),
                b * ce * signed_power(omega.sin(), e2),
                c * signed_power(eta.sin(), e1),
            )
        },
    )
}

/// A frustum standing on z = 0: radius `bottom` there, `top` at `height` (0: a cone, its apex
/// a single vertex).
pub fn frustum(bottom: f32, top: f32, height: f32, segments: usize) -> TriangleMesh {
    let mut stack = vec![circle(bottom, 0.0, segments)];
    if top > 0.0 {
        stack.push(circle(top, height, segments));
    }
    TriangleMesh::loft(&stack, Point3::origin(), Point3::new(0.0, 0.0, height)).outward()
}

/// A torus about the z axis (lying flat on the table): `major` from the axis to
/// the tube's centre, `minor` the tube's radius.
pub fn torus(major: f32, minor: f32, rings: usize, segments: usize) -> TriangleMesh {
    let mut vertices = Vec::with_capacity(rings * segments);
    for s in 0..segments {
        let u = TAU * s as f32 / segments as f32;
        for r in 0..rings {
            let v = TAU * r as f32 / rings as f32;
            let radius = major + minor * v.cos();
            vertices.push(Point3::new(
                radius * u.cos(),
                radius * u.sin(),
                minor * v.sin(),
            ));
        }
    }
    let at = |s: usize, r: usize| ((s % segments) * rings + r % rings) as u32;
    let mut triangles = Vec::with_capacity(2 * rings * segments);
    for s in 0..segments {
        for r in 0..rings {
            triangles.push([at(s, r), at(s + 1, r), at(s + 1, r + 1)]);
            triangles.push([at(s, r), at(s + 1, r + 1), at(s, r + 1)]);
        }
    }
    TriangleMesh {
        vertices,
        triangles,
    }
    .outward()
}

/// The convex hull of `points` (parry3d's), outward.
pub fn convex_hull(points: &[Point3<f32>]) -> TriangleMesh {
    let glam: Vec<_> = points.iter().map(to_glam_point).collect();
    let (vertices, triangles) = parry3d::transformation::convex_hull(&glam);
    TriangleMesh {
        vertices: vertices.into_iter().map(from_glam_point).collect(),
        triangles,
    }
    .outward()
}

/// A ring of `segments` points of `radius` at height `z`, counter-clockwise from above.
fn circle(radius: f32, z: f32, segments: usize) -> Vec<Point3<f32>> {
    (0..segments)
        .map(|s| {
            let angle = TAU * s as f32 / segments as f32;
            Point3::new(radius * angle.cos(), radius * angle.sin(), z)
        })
        .collect()
}

/// A bottle standing on z = 0: a body of `body_radius` to `body_height`, a shoulder narrowing
/// to the neck over `shoulder_height`, a neck of `neck_radius` for `neck_height`.
pub fn bottle(
    body_radius: f32,
    body_height: f32,
    shoulder_height: f32,
    neck_radius: f32,
    neck_height: f32,
    segments: usize,
) -> TriangleMesh {
    let shoulder_top = body_height + shoulder_height;
    let top = shoulder_top + neck_height;
    let stack = [
        circle(body_radius, 0.0, segments),
        circle(body_radius, body_height, segments),
        circle(neck_radius, shoulder_top, segments),
        circle(neck_radius, top, segments),
    ];
    TriangleMesh::loft(&stack, Point3::origin(), Point3::new(0.0, 0.0, top)).outward()
}

/// A box of `size` (x, y, z) standing on z = 0 with a second box of `top_size` (x, y, z)
/// centred on its top face: wider, a lid; narrower, a stem.
pub fn stepped_box(size: [f32; 3], top_size: [f32; 3]) -> TriangleMesh {
    let rectangle = |x: f32, y: f32, z: f32| -> Vec<Point3<f32>> {
        let (hx, hy) = (x / 2.0, y / 2.0);
        vec![
            Point3::new(-hx, -hy, z),
            Point3::new(hx, -hy, z),
            Point3::new(hx, hy, z),
            Point3::new(-hx, hy, z),
        ]
    };
    let top = size[2] + top_size[2];
    let stack = [
        rectangle(size[0], size[1], 0.0),
        rectangle(size[0], size[1], size[2]),
        rectangle(top_size[0], top_size[1], size[2]),
        rectangle(top_size[0], top_size[1], top),
    ];
    TriangleMesh::loft(&stack, Point3::origin(), Point3::new(0.0, 0.0, top)).outward()
}

/// A mug: a cylinder of `radius` and `height` standing on z = 0, and a handle, a torus of
/// `handle_major` and `handle_minor` standing in the xz plane, its centre on the body's +x
/// wall at mid-height (its inner half inside the body). Two closed surfaces in one mesh, as
/// a mug modelled in parts is: the enclosed volume counts the handle's inner half twice, a
/// few per cent of the whole.
pub fn mug(
    radius: f32,
    height: f32,
    handle_major: f32,
    handle_minor: f32,
    rings: usize,
    segments: usize,
) -> TriangleMesh {
    let body = frustum(radius, radius, height, segments);
    let handle = torus(handle_major, handle_minor, rings, segments);
    let offset = body.vertices.len() as u32;
    let mut vertices = body.vertices;
    // Torus about z turned to stand about y: (x, y, z) -> (x, z, -y), then moved to the wall.
    vertices.extend(
        handle
            .vertices
            .iter()
            .map(|p| Point3::new(p.x + radius, p.z, -p.y + height / 2.0)),
    );
    let mut triangles = body.triangles;
    triangles.extend(handle.triangles.iter().map(|t| t.map(|i| i + offset)));
    TriangleMesh {
        vertices,
        triangles,
    }
}
