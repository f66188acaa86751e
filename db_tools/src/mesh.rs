//! `tgrasp-db mesh`: the project's own test meshes, generated (Wavefront OBJ, mm, closed,
//! outward-facing triangles): a bottle of revolution, a torus lying on the table, a box
//! bent part-way up. `tests/data/meshes/` holds the files this writes.

use anyhow::{Context, Result};
use clap::{Args, ValueEnum};
use nalgebra::{Point3, Vector3};
use shapes::TriangleMesh;
use std::f32::consts::{PI, TAU};
use std::path::PathBuf;

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum MeshShape {
    /// A 220 mm bottle of revolution: a 70 mm body with a rounded foot, a shoulder, a 26 mm
    /// neck.
    Bottle,
    /// A torus lying flat: tube 36 mm thick on an 80 mm centre circle (116 mm across, 44 mm
    /// hole).
    Torus,
    /// A 50 x 40 mm box, 160 mm of centre line: straight to 70 mm, then bent 30 deg about
    /// its depth axis over a 100 mm radius, then straight again.
    BentBox,
}

#[derive(Args, Debug)]
pub struct MeshArgs {
    #[arg(long, value_enum)]
    pub shape: MeshShape,
    /// Where to write the OBJ file.
    #[arg(long, value_name = "FILE")]
    pub out: PathBuf,
    /// Resolution: facets around the bottle and the torus, and (divided by 8) across each
    /// side of the box; rings along each shape grow with it.
    #[arg(long, value_name = "N", default_value_t = 48)]
    pub segments: usize,
}

/// Radius of the bottle at height z (mm): a foot rounded over 4 mm, the 35 mm body to 130,
/// a cosine shoulder to the 13 mm neck at 175, the neck to 220.
fn bottle_radius(z: f32) -> f32 {
    let (body, neck) = (35.0, 13.0);
    if z < 4.0 {
        let d = 4.0 - z;
        body - 4.0 + (16.0 - d * d).sqrt()
    } else if z <= 130.0 {
        body
    } else if z <= 175.0 {
        let t = (z - 130.0) / 45.0;
        neck + (body - neck) * (1.0 + (PI * t).cos()) / 2.0
    } else {
        neck
    }
}

fn bottle(segments: usize) -> TriangleMesh {
    let around = segments.max(8);
    let heights = (segments * 3 / 4).max(8);
    let height = 220.0;
    // Denser near the foot, where the radius turns fast.
    let mut zs = vec![0.0, 0.5, 1.5, 3.0];
    zs.extend((0..=heights).map(|i| 4.0 + (height - 4.0) * i as f32 / heights as f32));
    let rings: Vec<Vec<Point3<f32>>> = zs
        .iter()
        .map(|&z| {
            let r = bottle_radius(z);
            (0..around)
                .map(|j| {
                    let a = TAU * j as f32 / around as f32;
                    Point3::new(r * a.cos(), r * a.sin(), z)
                })
                .collect()
        })
        .collect();
    TriangleMesh::loft(&rings, Point3::origin(), Point3::new(0.0, 0.0, height))
}

fn torus(segments: usize) -> TriangleMesh {
    let (major, minor) = (40.0, 18.0);
    let nu = segments.max(8);
    let nv = (segments / 2).max(6);
    let mut mesh = TriangleMesh {
        vertices: Vec::new(),
        triangles: Vec::new(),
    };
    for i in 0..nu {
        let u = TAU * i as f32 / nu as f32;
        for j in 0..nv {
            let v = TAU * j as f32 / nv as f32;
            let r = major + minor * v.cos();
            mesh.vertices.push(Point3::new(
                r * u.cos(),
                r * u.sin(),
                minor + minor * v.sin(),
            ));
        }
    }
    let at = |i: usize, j: usize| ((i % nu) * nv + j % nv) as u32;
    for i in 0..nu {
        for j in 0..nv {
            // d/du x d/dv points out of the tube.
            mesh.triangles.push([at(i, j), at(i + 1, j), at(i, j + 1)]);
            mesh.triangles
                .push([at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)]);
        }
    }
    mesh
}

/// The bent box's centre line at arc length s: the point, and the cross-section's x axis.
fn bent_centre(s: f32) -> (Point3<f32>, Vector3<f32>) {
    let (straight, radius, bend) = (70.0f32, 100.0f32, 30.0f32.to_radians());
    if s <= straight {
        return (Point3::new(0.0, 0.0, s), Vector3::x());
    }
    let arc = (s - straight).min(radius * bend);
    let a = arc / radius;
    // About a centre at x = -radius: the upper part leans towards -x.
    let p = Point3::new(-radius + radius * a.cos(), 0.0, straight + radius * a.sin());
    let tangent = Vector3::new(-a.sin(), 0.0, a.cos());
    let beyond = s - straight - arc;
    (p + tangent * beyond, Vector3::new(a.cos(), 0.0, a.sin()))
}

fn bent_box(segments: usize) -> TriangleMesh {
    let (width, depth, length) = (50.0f32, 40.0f32, 160.0f32);
    let across = (segments / 8).max(1);
    let levels = (segments * 2).max(16);
    // The rectangle's perimeter, counter-clockwise seen from above, corners included.
    let corners = [
        (width / 2.0, -depth / 2.0),
        (width / 2.0, depth / 2.0),
        (-width / 2.0, depth / 2.0),
        (-width / 2.0, -depth / 2.0),
    ];
    let mut outline = Vec::new();
    for k in 0..4 {
        let (a, b) = (corners[k], corners[(k + 1) % 4]);
        for i in 0..across {
            let t = i as f32 / across as f32;
            outline.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
        }
    }
    let rings: Vec<Vec<Point3<f32>>> = (0..=levels)
        .map(|i| {
            let (c, x_axis) = bent_centre(length * i as f32 / levels as f32);
            outline
                .iter()
                .map(|&(x, y)| c + x_axis * x + Vector3::y() * y)
                .collect()
        })
        .collect();
    TriangleMesh::loft(&rings, Point3::origin(), bent_centre(length).0)
}

pub fn run(args: &MeshArgs) -> Result<()> {
    anyhow::ensure!(
        (8..=400).contains(&args.segments),
        "--segments {} must be between 8 and 400",
        args.segments
    );
    let (mesh, title) = match args.shape {
        MeshShape::Bottle => (bottle(args.segments), "bottle of revolution"),
        MeshShape::Torus => (torus(args.segments), "torus lying flat"),
        MeshShape::BentBox => (bent_box(args.segments), "box bent 30 deg part-way up"),
    };
    let title = format!("{title}, --segments {}", args.segments);
    let made = format!(
        "generated by `tgrasp-db mesh`; mm, z up, {} vertices, {} triangles",
        mesh.vertices.len(),
        mesh.triangles.len()
    );
    std::fs::write(&args.out, mesh.to_obj(&[&title, &made]))
        .with_context(|| format!("writing {}", args.out.display()))?;
    eprintln!("{}: {} triangles", args.out.display(), mesh.triangles.len());
    Ok(())
}
