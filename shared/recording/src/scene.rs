//! The 3-D view of a tactile frame in Foxglove's `foxglove.SceneUpdate` schema (JSON): the
//! hand's links at the frame's joint values, its active tactile cells coloured by reading,
//! and the object where the simulation placed it (marked as simulation truth: the injected
//! pose error applied to perception's nominal pose; in the dynamic world the closing fingers
//! may since have pushed it). Foxglove works in metres: the pipeline's mm are divided by 1000.

use hand::kinematics::{link_poses, HandJoints, LinkId};
use hand::parry_bridge::from_glam_point;
use ipc::{ObjectPoseEstimate, TactileFrame, TrialSetup};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion};
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::sync::Arc;
use world::Object;

/// The schema's name, as Foxglove knows it.
pub const SCENE_SCHEMA: &str = "foxglove.SceneUpdate";
/// The topic of the 3-D channel.
pub const SCENE_TOPIC: &str = "/scene";
/// The frame every entity is given in.
pub const WORLD_FRAME: &str = "world";

const M_PER_MM: f32 = 1e-3;

fn time(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

fn pose_json(p: &Isometry3<f32>) -> Value {
    let t = p.translation.vector * M_PER_MM;
    let q = p.rotation.quaternion();
    json!({
        "position": {"x": t.x, "y": t.y, "z": t.z},
        "orientation": {"x": q.i, "y": q.j, "z": q.k, "w": q.w},
    })
}

fn point_json(p: &Point3<f32>) -> Value {
    json!({"x": p.x * M_PER_MM, "y": p.y * M_PER_MM, "z": p.z * M_PER_MM})
}

fn colour(r: f32, g: f32, b: f32, a: f32) -> Value {
    json!({"r": r, "g": g, "b": b, "a": a})
}

/// A link's surface as triangles in the link frame.
#[derive(Debug, Clone)]
struct LinkMesh {
    points: Vec<Point3<f32>>,
    indices: Vec<u32>,
}

fn link_mesh(link: LinkId) -> LinkMesh {
    let collider = hand::links::link_collider(link);
    let shape = &collider.shape;
    let (vertices, triangles) = shape
        .as_cuboid()
        .map(|c| c.to_trimesh())
        .or_else(|| shape.as_convex_polyhedron().map(|c| c.to_trimesh()))
        .unwrap_or_default();
    LinkMesh {
        points: vertices
            .into_iter()
            .map(|v| collider.local * from_glam_point(v))
            .collect(),
        indices: triangles.into_iter().flatten().collect(),
    }
}

/// What the scene knows of a trial: the object and where it truly stands.
#[derive(Debug, Clone, Copy)]
struct TrialTruth {
    object: u32,
    pose_error: [f32; 3],
    nominal: Option<[f32; 7]>,
}

/// Turns tactile frames into scene updates; learns each trial's object and truth from the
/// set-ups and pose estimates it is shown.
#[derive(Debug)]
pub struct SceneBuilder {
    objects: Vec<Arc<Object>>,
    links: Vec<(LinkId, LinkMesh)>,
    trials: BTreeMap<u32, TrialTruth>,
}

impl SceneBuilder {
    /// `objects`: the experiment's objects in its order (a trial names one by index); empty
    /// when unknown: the scene then shows the hand alone.
    pub fn new(objects: Vec<Arc<Object>>) -> Self {
        SceneBuilder {
            objects,
            links: LinkId::ALL.iter().map(|&l| (l, link_mesh(l))).collect(),
            trials: BTreeMap::new(),
        }
    }

    pub fn on_setup(&mut self, setup: &TrialSetup) {
        let nominal = self.trials.get(&setup.header.trial).and_then(|t| t.nominal);
        self.trials.insert(
            setup.header.trial,
            TrialTruth {
                object: setup.object,
                pose_error: setup.pose_error,
                nominal,
            },
        );
        // A long experiment: keep the trials still running, not all of them.
        while self.trials.len() > 64 {
            self.trials.pop_first();
        }
    }

    pub fn on_pose(&mut self, pose: &ObjectPoseEstimate) {
        if let Some(t) = self.trials.get_mut(&pose.header.trial) {
            t.nominal = Some(pose.pose);
        }
    }

    /// The scene of one frame, as a `foxglove.SceneUpdate` in JSON.
    pub fn scene(&self, frame: &TactileFrame) -> Value {
        let stamp = time(frame.header.sent_ns);
        let hand_pose = hand::pose_from_array(&frame.hand_pose);
        let links = link_poses(&HandJoints::from_recorded(frame.joints));
        let link_triangles: Vec<Value> = self
            .links
            .iter()
            .map(|(link, mesh)| {
                json!({
                    "pose": pose_json(&(hand_pose * links[link.index()])),
                    "points": mesh.points.iter().map(point_json).collect::<Vec<_>>(),
                    "color": colour(0.35, 0.45, 0.75, 0.6),
                    "colors": [],
                    "indices": mesh.indices,
                })
            })
            .collect();
        let cells: Vec<Value> = hand::tactile::tactile_cells()
            .iter()
            .filter(|c| frame.readings[c.index] > 0.0)
            .map(|c| {
                let reading = frame.readings[c.index].clamp(0.0, 1.0);
                let pose = hand_pose * c.pose_in_hand(&links[c.link.index()]);
                let size = c.half_extents * 2.0 * M_PER_MM;
                json!({
                    "pose": pose_json(&pose),
                    "size": {"x": size.x, "y": size.y, "z": size.z},
                    // Yellow for a light touch to red for a full reading.
                    "color": colour(1.0, 1.0 - reading, 0.0, 1.0),
                })
            })
            .collect();
        let h = &frame.header;
        let hand = json!({
            "timestamp": stamp,
            "frame_id": WORLD_FRAME,
            "id": "hand",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [
                {"key": "trial", "value": h.trial.to_string()},
                {"key": "attempt", "value": h.attempt.to_string()},
                {"key": "active_cells", "value": cells.len().to_string()},
            ],
            "arrows": [], "cubes": cells, "spheres": [], "cylinders": [], "lines": [],
            "triangles": link_triangles, "texts": [], "models": [],
        });
        let mut entities = vec![hand];
        if let Some(object) = self.object_entity(frame, &stamp) {
            entities.push(object);
        }
        json!({"deletions": [], "entities": entities})
    }

    fn object_entity(&self, frame: &TactileFrame, stamp: &Value) -> Option<Value> {
        let truth = self.trials.get(&frame.header.trial)?;
        let object = self.objects.get(truth.object as usize)?;
        let nominal = truth
            .nominal
            .map_or_else(Isometry3::identity, |p| hand::pose_from_array(&p));
        let [x, y, theta] = truth.pose_error;
        let placed = sim_world::PoseError {
            x_mm: x,
            y_mm: y,
            theta_deg: theta.to_degrees(),
        }
        .apply_to(&nominal);
        let points: Vec<Value> = object.outline.iter().flatten().map(point_json).collect();
        let label_at = placed * Point3::new(0.0, 0.0, object.aabb_max.z + 20.0);
        Some(json!({
            "timestamp": stamp,
            "frame_id": WORLD_FRAME,
            "id": "object",
            "lifetime": {"sec": 0, "nsec": 0},
            "frame_locked": false,
            "metadata": [
                {"key": "source", "value": "simulation truth"},
                {"key": "object", "value": object.name},
                {"key": "pose_error", "value": format!("x {x} mm, y {y} mm, theta {} deg", theta.to_degrees())},
            ],
            "arrows": [], "cubes": [], "spheres": [], "cylinders": [], "lines": [],
            "triangles": [{
                "pose": pose_json(&placed),
                "points": points,
                "color": colour(0.3, 0.8, 0.3, 0.5),
                "colors": [],
                "indices": [],
            }],
            "texts": [{
                "pose": pose_json(&Isometry3::from_parts(Translation3::from(label_at.coords), UnitQuaternion::identity())),
                "billboard": true,
                "font_size": 14.0,
                "scale_invariant": true,
                "color": colour(1.0, 1.0, 1.0, 1.0),
                "text": format!("{} (simulation truth)", object.name),
            }],
            "models": [],
        }))
    }
}

fn vector3_schema() -> Value {
    json!({"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}}})
}

/// The JSON Schema of `foxglove.SceneUpdate`: the fields of Foxglove's own schema (the
/// primitives this recording does not use are left open).
pub fn scene_schema() -> Value {
    let time = json!({"type": "object", "properties": {"sec": {"type": "integer", "minimum": 0}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999_999_999}}});
    let color = json!({"type": "object", "properties": {"r": {"type": "number"}, "g": {"type": "number"}, "b": {"type": "number"}, "a": {"type": "number"}}});
    let pose = json!({"type": "object", "properties": {
        "position": vector3_schema(),
        "orientation": {"type": "object", "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}, "w": {"type": "number"}}},
    }});
    let open = json!({"type": "array", "items": {"type": "object"}});
    json!({
        "title": SCENE_SCHEMA,
        "description": "An update to the entities displayed in a 3D scene",
        "type": "object",
        "properties": {
            "deletions": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time, "type": {"type": "integer"}, "id": {"type": "string"}}}},
            "entities": {"type": "array", "items": {"type": "object", "properties": {
                "timestamp": time,
                "frame_id": {"type": "string"},
                "id": {"type": "string"},
                "lifetime": time,
                "frame_locked": {"type": "boolean"},
                "metadata": {"type": "array", "items": {"type": "object", "properties": {"key": {"type": "string"}, "value": {"type": "string"}}}},
                "arrows": open, "spheres": open, "cylinders": open, "lines": open, "models": open,
                "cubes": {"type": "array", "items": {"type": "object", "properties": {
                    "pose": pose, "size": vector3_schema(), "color": color}}},
                "triangles": {"type": "array", "items": {"type": "object", "properties": {
                    "pose": pose,
                    "points": {"type": "array", "items": vector3_schema()},
                    "color": color,
                    "colors": {"type": "array", "items": color},
                    "indices": {"type": "array", "items": {"type": "integer", "minimum": 0}}}}},
                "texts": {"type": "array", "items": {"type": "object", "properties": {
                    "pose": pose, "billboard": {"type": "boolean"}, "font_size": {"type": "number"},
                    "scale_invariant": {"type": "boolean"}, "color": color, "text": {"type": "string"}}}},
            }}},
        },
    })
}
