//! A picture of one grasp, the way the paper's Fig. 1 shows it: the object, the hand's links
//! and the tactile cells (active ones in red), in three orthographic views of the world.

use nalgebra::Point3;
use sim_world::GraspOutcome;
use std::fmt::Write;
use world::Scene;

const PANEL: f32 = 320.0;
const MARGIN: f32 = 14.0;
/// Three panels side by side, a caption line below.
const FIGURE_WIDTH: f32 = 3.0 * (PANEL + 2.0 * MARGIN);
const FIGURE_HEIGHT: f32 = PANEL + 2.0 * MARGIN + 40.0;

/// Projects a world point to (right, up) in a view.
type Projection = fn(&Point3<f32>) -> (f32, f32);

/// The three views: name and projection.
const VIEWS: [(&str, Projection); 3] = [
    ("top (x right, y up)", |p| (p.x, p.y)),
    ("front (x right, z up)", |p| (p.x, p.z)),
    ("side (y right, z up)", |p| (p.y, p.z)),
];

/// Convex hull of 2D points (monotone chain), counter-clockwise.
fn hull_2d(mut pts: Vec<(f32, f32)>) -> Vec<(f32, f32)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f32, f32), a: (f32, f32), b: (f32, f32)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut hull: Vec<(f32, f32)> = Vec::new();
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &(f32, f32)>> = if pass == 0 {
            Box::new(pts.iter())
        } else {
            Box::new(pts.iter().rev())
        };
        for &p in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0
            {
                hull.pop();
            }
            hull.push(p);
        }
        hull.pop();
    }
    hull
}

struct Frame {
    min: (f32, f32),
    max: (f32, f32),
    scale: f32,
    offset_x: f32,
}

impl Frame {
    /// The frame of panel `panel` that fits `points` (projected), with the panel's title.
    fn fitting(points: &[(f32, f32)], panel: usize, name: &str, out: &mut String) -> Frame {
        let (mut lo, mut hi) = ((f32::MAX, f32::MAX), (f32::MIN, f32::MIN));
        for &(u, v) in points {
            lo = (lo.0.min(u), lo.1.min(v));
            hi = (hi.0.max(u), hi.1.max(v));
        }
        let span = (hi.0 - lo.0).max(hi.1 - lo.1).max(1.0);
        let frame = Frame {
            min: lo,
            max: hi,
            scale: PANEL / span,
            offset_x: panel as f32 * (PANEL + 2.0 * MARGIN),
        };
        let _ = writeln!(
            out,
            r#"<text x="{:.0}" y="16">{name}</text>"#,
            frame.offset_x + MARGIN
        );
        frame
    }

    fn map(&self, (u, v): (f32, f32)) -> (f32, f32) {
        (
            self.offset_x + MARGIN + (u - self.min.0) * self.scale,
            MARGIN + 20.0 + PANEL - (v - self.min.1) * self.scale,
        )
    }

    fn polygon(&self, out: &mut String, pts: &[(f32, f32)], style: &str) {
        let mut d = String::new();
        for p in pts {
            let (x, y) = self.map(*p);
            let _ = write!(d, "{x:.1},{y:.1} ");
        }
        let _ = writeln!(out, r#"<polygon points="{}" {style}/>"#, d.trim_end());
    }
}

/// An SVG document of the grasp.
/// `scene` has the object where the grasp found it.
pub fn draw_grasp(scene: &Scene, outcome: &GraspOutcome, title: &str) -> String {
    let object = &scene.object;
    let object_triangles: Vec<[Point3<f32>; 3]> = object
        .outline
        .iter()
        .map(|t| t.map(|p| scene.object_pose * p))
        .collect();
    let link_poses = hand::kinematics::link_poses(&outcome.joints);
    let colliders = hand::hand_colliders();
    let links: Vec<Vec<Point3<f32>>> = colliders
        .iter()
        .map(|c| {
            let pose = outcome.hand_pose * link_poses[c.link.index()];
            c.corners.iter().map(|p| pose * p).collect()
        })
        .collect();
    let active: std::collections::HashSet<usize> =
        outcome.tactile.active_cells().into_iter().collect();
    let cells: Vec<(bool, Vec<Point3<f32>>)> = hand::tactile_cells()
        .iter()
        .map(|cell| {
            let pose = outcome.hand_pose * cell.pose_in_hand(&link_poses[cell.link.index()]);
            let h = cell.half_extents;
            let mut corners = Vec::new();
            for sx in [-1.0, 1.0] {
                for sy in [-1.0, 1.0] {
                    for sz in [-1.0, 1.0] {
                        corners.push(pose * Point3::new(sx * h.x, sy * h.y, sz * h.z));
                    }
                }
            }
            (active.contains(&cell.index), corners)
        })
        .collect();

    let mut out = three_panel_header();
    for (i, (name, project)) in VIEWS.iter().enumerate() {
        let all: Vec<(f32, f32)> = object_triangles
            .iter()
            .flatten()
            .chain(links.iter().flatten())
            .map(project)
            .collect();
        let frame = Frame::fitting(&all, i, name, &mut out);
        if i > 0 && scene.table {
            let (x0, y) = frame.map((frame.min.0, 0.0));
            let (x1, _) = frame.map((frame.max.0, 0.0));
            let _ = writeln!(
                out,
                r##"<line x1="{x0:.1}" y1="{y:.1}" x2="{x1:.1}" y2="{y:.1}" stroke="#8b6d4a" stroke-width="2"/>"##
            );
        }
        for t in &object_triangles {
            let pts: Vec<_> = t.iter().map(project).collect();
            frame.polygon(&mut out, &pts, r##"fill="#b8b8b8" stroke="none""##);
        }
        for link in &links {
            let pts = hull_2d(link.iter().map(project).collect());
            frame.polygon(
                &mut out,
                &pts,
                r##"fill="#4a78b5" fill-opacity="0.35" stroke="#1d3b66" stroke-width="1""##,
            );
        }
        for (is_active, corners) in &cells {
            let pts = hull_2d(corners.iter().map(project).collect());
            let style = if *is_active {
                r##"fill="#e0201b" stroke="#7a0000" stroke-width="0.5""##
            } else {
                r##"fill="none" stroke="#1d3b66" stroke-opacity="0.4" stroke-width="0.4""##
            };
            frame.polygon(&mut out, &pts, style);
        }
    }
    let _ = writeln!(
        out,
        r#"<text x="{MARGIN}" y="{:.0}">{title}: {} active cells (red)</text>"#,
        FIGURE_HEIGHT - 8.0,
        active.len()
    );
    out.push_str("</svg>\n");
    out
}

/// The paper's Fig. 3: what exploration felt and the patches fitted to it, in three
/// orthographic views of the explored grasp's hand frame. Points are coloured by pad (F1
/// red, F2 green, F3 blue, palm black), patches drawn as their mesh's grid lines.
pub fn draw_patches(
    points: &[trial::exploration::FeltPoint],
    patches: &[local_geometry::Patch],
    title: &str,
) -> String {
    const HAND_VIEWS: [(&str, Projection); 3] = [
        ("palm (x right, y up)", |p| (p.x, p.y)),
        ("across (x right, z up)", |p| (p.x, p.z)),
        ("along (y right, z up)", |p| (p.y, p.z)),
    ];
    let colour = |pad: u8| ["#d62728", "#2ca02c", "#1f77b4", "#000000"][pad.min(3) as usize];
    let meshes: Vec<local_geometry::PatchMesh> = patches
        .iter()
        .map(|p| local_geometry::PatchMesh::of(p, 3.0, 8))
        .collect();
    let felt: Vec<(Point3<f32>, u8)> = points
        .iter()
        .map(|p| (Point3::from(p.position), p.pad))
        .collect();
    let mut out = three_panel_header();
    for (i, (name, project)) in HAND_VIEWS.iter().enumerate() {
        let all: Vec<(f32, f32)> = felt
            .iter()
            .map(|(p, _)| project(p))
            .chain(meshes.iter().flat_map(|m| m.vertices.iter().map(project)))
            .collect();
        let frame = Frame::fitting(&all, i, name, &mut out);
        for m in &meshes {
            for t in &m.triangles {
                let pts: Vec<_> = t
                    .iter()
                    .map(|&k| project(&m.vertices[k as usize]))
                    .collect();
                frame.polygon(
                    &mut out,
                    &pts,
                    r##"fill="#9ab" fill-opacity="0.15" stroke="#567" stroke-width="0.4""##,
                );
            }
        }
        for (p, pad) in &felt {
            let (x, y) = frame.map(project(p));
            let _ = writeln!(
                out,
                r#"<circle cx="{x:.1}" cy="{y:.1}" r="1.6" fill="{}"/>"#,
                colour(*pad)
            );
        }
    }
    let _ = writeln!(
        out,
        r#"<text x="{MARGIN}" y="{:.0}">{title}: {} points felt, {} patches</text>"#,
        FIGURE_HEIGHT - 8.0,
        points.len(),
        patches.len()
    );
    out.push_str("</svg>\n");
    out
}

/// The opening of a figure of three panels side by side (one per view), white background.
fn three_panel_header() -> String {
    let (width, height) = (FIGURE_WIDTH, FIGURE_HEIGHT);
    let mut out = String::new();
    let _ = writeln!(
        out,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(out, r#"<rect width="100%" height="100%" fill="white"/>"#);
    out
}
