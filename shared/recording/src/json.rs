//! The pipeline's messages as JSON, and a JSON Schema for each (MCAP's `jsonschema` encoding,
//! which Foxglove reads to show and plot every field). Written out per message type, field by
//! field, so that a recording says what each number is.
//!
//! Numbers: integers stay integers (u64 nanoseconds exactly); an `f32` becomes the shortest
//! decimal that reads back to the same `f32`, so a tactile frame read back from a recording
//! is bit for bit the frame that was published. NaN and infinities (unknown distances in a
//! trial report) become `null` and read back as NaN.

use ipc::{
    Adjustment, AttemptTrace, ExplorationResult, GraspCommand, Header, ObjectPoseEstimate,
    StabilityVerdict, TactileFrame, TrialReport, TrialSetup, TrialStart,
};
use serde_json::{json, Map, Value};

/// A field that is missing or not what its schema says.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{path}: expected {expected}, got {got}")]
pub struct DecodeError {
    pub path: String,
    pub expected: &'static str,
    pub got: String,
}

fn decode_error(path: &str, expected: &'static str, got: Option<&Value>) -> DecodeError {
    DecodeError {
        path: path.to_string(),
        expected,
        got: got.map_or("nothing".to_string(), |v| {
            let mut s = v.to_string();
            s.truncate(60);
            s
        }),
    }
}

/// A value with a JSON form and a JSON Schema.
pub trait Json: Sized {
    fn to_json(&self) -> Value;
    /// `path` names the field in errors (`TactileFrame.joints[3]`).
    fn from_json(value: &Value, path: &str) -> Result<Self, DecodeError>;
    fn schema() -> Value;
}

macro_rules! json_integer {
    ($($t:ty),*) => {$(
        impl Json for $t {
            fn to_json(&self) -> Value {
                json!(*self)
            }
            fn from_json(value: &Value, path: &str) -> Result<Self, DecodeError> {
                value
                    .as_u64()
                    .and_then(|n| <$t>::try_from(n).ok())
                    .ok_or_else(|| decode_error(path, stringify!($t), Some(value)))
            }
            fn schema() -> Value {
                json!({"type": "integer", "minimum": 0, "maximum": <$t>::MAX})
            }
        }
    )*};
}
json_integer!(u8, u32, u64);

impl Json for f32 {
    fn to_json(&self) -> Value {
        if self.is_finite() {
            // serde_json writes an f32 as its shortest round-trip decimal.
            json!(*self)
        } else {
            Value::Null
        }
    }
    fn from_json(value: &Value, path: &str) -> Result<Self, DecodeError> {
        match value {
            Value::Null => Ok(f32::NAN),
            // Parsed as the decimal it was written from: the same f32.
            // The nearest f64 to the shortest decimal of an f32 rounds back to that f32.
            Value::Number(n) => n
                .as_f64()
                .map(|x| x as f32)
                .ok_or_else(|| decode_error(path, "a number", Some(value))),
            _ => Err(decode_error(path, "a number or null", Some(value))),
        }
    }
    fn schema() -> Value {
        json!({"type": ["number", "null"]})
    }
}

impl<T: Json, const N: usize> Json for [T; N] {
    fn to_json(&self) -> Value {
        Value::Array(self.iter().map(Json::to_json).collect())
    }
    fn from_json(value: &Value, path: &str) -> Result<Self, DecodeError> {
        let items = value
            .as_array()
            .filter(|a| a.len() == N)
            .ok_or_else(|| decode_error(path, "an array of the schema's length", Some(value)))?;
        let out = items
            .iter()
            .enumerate()
            .map(|(i, v)| T::from_json(v, &format!("{path}[{i}]")))
            .collect::<Result<Vec<T>, _>>()?;
        out.try_into()
            .map_err(|_| decode_error(path, "an array of the schema's length", Some(value)))
    }
    fn schema() -> Value {
        json!({"type": "array", "items": T::schema(), "minItems": N, "maxItems": N})
    }
}

fn field<T: Json>(object: &Value, name: &str, path: &str) -> Result<T, DecodeError> {
    let path = format!("{path}.{name}");
    match object.get(name) {
        Some(v) => T::from_json(v, &path),
        None => Err(decode_error(&path, "a field", None)),
    }
}

/// `Json` for a message struct: the listed fields with their descriptions; the `padding`
/// fields (reserved, alignment) are left out of the JSON and read back as zero.
macro_rules! json_struct {
    ($t:ident, $title:literal, { $($f:ident : $ft:ty = $doc:literal),* $(,)? } $(, padding { $($p:ident),* })?) => {
        impl Json for $t {
            fn to_json(&self) -> Value {
                let mut m = Map::new();
                $( m.insert(stringify!($f).to_string(), self.$f.to_json()); )*
                Value::Object(m)
            }
            fn from_json(value: &Value, path: &str) -> Result<Self, DecodeError> {
                if !value.is_object() {
                    return Err(decode_error(path, "an object", Some(value)));
                }
                Ok($t {
                    $( $f: field::<$ft>(value, stringify!($f), path)?, )*
                    $($( $p: Default::default(), )*)?
                })
            }
            fn schema() -> Value {
                let mut properties = Map::new();
                $({
                    let mut s = <$ft as Json>::schema();
                    s["description"] = json!($doc);
                    properties.insert(stringify!($f).to_string(), s);
                })*
                json!({
                    "title": $title,
                    "type": "object",
                    "properties": properties,
                    "required": [$(stringify!($f)),*],
                })
            }
        }
    };
}

json_struct!(Header, "tgrasp.Header", {
    trial: u32 = "trial number",
    attempt: u32 = "attempt within the trial (0: the first grasp, then one per adjustment)",
    seq: u32 = "message of the attempt",
    sent_ns: u64 = "when the sender published it, ns since the UNIX epoch",
}, padding { _reserved });

json_struct!(TrialStart, "tgrasp.TrialStart", {
    header: Header = "trial, attempt, seq, publish time",
    object: u32 = "index in the experiment's object list",
    adjust: u32 = "1: adjust on unstable grasps; 0: no adjustment",
});

json_struct!(TrialSetup, "tgrasp.TrialSetup", {
    header: Header = "trial, attempt, seq, publish time",
    object: u32 = "index in the experiment's object list",
    adjust: u32 = "1: adjust on unstable grasps; 0: no adjustment",
    pose_error: [f32; 3] = "injected pose error (simulation truth): x mm, y mm, theta rad",
}, padding { _reserved });

json_struct!(ObjectPoseEstimate, "tgrasp.ObjectPoseEstimate", {
    header: Header = "trial, attempt, seq, publish time",
    object: u32 = "index in the experiment's object list",
    pose: [f32; 7] = "estimated object pose, world: x, y, z mm, qw, qx, qy, qz",
}, padding { _reserved, _pad });

json_struct!(GraspCommand, "tgrasp.GraspCommand", {
    header: Header = "trial, attempt, seq, publish time",
    hand_pose: [f32; 7] = "where the hand goes, world: x, y, z mm, qw, qx, qy, qz",
    spread: f32 = "spread, rad",
    plan: u32 = "0 a grasp (hand_pose, spread), 1 no grasp found",
}, padding { _pad });

json_struct!(TactileFrame, "tgrasp.TactileFrame", {
    header: Header = "trial, attempt, seq, publish time",
    joints: [f32; 7] = "joint values, rad: spread, proximal F1..F3, distal F1..F3",
    readings: [f32; 96] = "cell readings in [0, 1]",
    contact_count: u32 = "contacts in use: the first contact_count of contacts and contact_cells",
    contacts: [[f32; 3]; 96] = "active cell centres, hand frame, mm",
    contact_cells: [u8; 96] = "the cell of each contact",
    hand_pose: [f32; 7] = "where the hand is, world: x, y, z mm, qw, qx, qy, qz",
    closure_phase: u32 = "the closure it was read in: 0 touch (judged), 1 after the squeeze",
});

json_struct!(StabilityVerdict, "tgrasp.StabilityVerdict", {
    header: Header = "trial, attempt, seq, publish time",
    stable: u32 = "1 stable, 0 unstable",
    confidently_unstable: u32 = "1 unstable and the judge confident of it (worth exploring)",
    score: f32 = "the classifier's score (analytic estimate: epsilon)",
    frame_sent_ns: u64 = "when the judged frame was sent, ns",
    frame_received_ns: u64 = "when the stability process took the frame, ns",
}, padding { _pad });

json_struct!(Adjustment, "tgrasp.Adjustment", {
    header: Header = "trial, attempt, seq, publish time",
    decision: u32 = "0 close enough, 1 adjust, 2 no similar experience, 3 explore, 4 local geometry",
    nearest_stable_distance: f32 = "Eq. 1 to the nearest stable grasp (3.4e38: infinite)",
    nearest_experience_distance: f32 = "Eq. 1 to the nearest experience searched (3.4e38: infinite)",
    position: [f32; 3] = "adjustment of the hand position, hand frame, mm",
    orientation: [f32; 4] = "adjustment of the hand orientation, quaternion w, x, y, z",
    spread: f32 = "adjustment of the spread, rad",
    frame_sent_ns: u64 = "when the answered frame was sent, ns",
    verdict_received_ns: u64 = "when the query process took the verdict (or the exploration), ns",
    patch_count: u32 = "local geometry: patches fitted",
    patch_residual_mm: [f32; 4] = "local geometry: the first patch_count patches' residuals, mm",
    local_geometry_ns: u64 = "local geometry: time to fit and plan, ns",
}, padding { _pad, _pad2 });

json_struct!(ExplorationResult, "tgrasp.ExplorationResult", {
    header: Header = "trial, attempt, seq (of the frame explored around), publish time",
    moves: u32 = "exploration moves made",
    blocked_moves: u32 = "moves whose approach could not start",
    point_count: u32 = "points in use: the first point_count of points, normals and pads",
    spread: f32 = "the hand's spread during the exploration, rad",
    gravity: [f32; 3] = "gravity's direction, hand frame of the grasp's goal",
    on_table: u32 = "1 when the object stands on a table (table_point_mm, table_normal)",
    table_point_mm: [f32; 3] = "a point of the table plane, hand frame, mm",
    table_normal: [f32; 3] = "the table's normal into free space, hand frame",
    exploration_ns: u64 = "how long the exploration took, ns",
    points: [[f32; 3]; 1024] = "felt points: active cells' faces, hand frame, mm",
    normals: [[f32; 3]; 1024] = "the pads' outward normals at the points",
    pads: [u8; 1024] = "pad of each point: 0..=2 fingertips F1..F3, 3 the palm",
});

json_struct!(AttemptTrace, "tgrasp.AttemptTrace", {
    stable: u32 = "the verdict: 1 stable, 0 unstable, 2 none came",
    score: f32 = "the verdict's score; null when none came",
    decision: u32 = "ipc::AttemptDecision as a number",
    nearest_distance: f32 = "Eq. 1 to the nearest stable grasp; null when not queried",
    nearest_experience: f32 = "Eq. 1 to the nearest experience searched; null when not queried",
    position: [f32; 3] = "adjustment applied after this attempt, hand frame, mm",
    orientation: [f32; 4] = "its orientation, quaternion w, x, y, z",
    spread: f32 = "its spread change, rad",
    adjusted: u32 = "1 when the adjustment fields hold the adjustment applied",
    contacts: u32 = "active tactile cells of this attempt's frame",
    exploration_moves: u32 = "local geometry: exploration moves made",
    patches: u32 = "local geometry: patches fitted",
    patch_residual_mm: [f32; 4] = "local geometry: the first patches' residuals, mm",
    local_geometry_ms: f32 = "local geometry: time to explore, fit and plan, ms",
    closure_push_mm: f32 = "how far this attempt's closure to touch moved the object, mm; null when not measured",
    closure_turn_deg: f32 = "how far it turned the object, deg; null when not measured",
});

json_struct!(TrialReport, "tgrasp.TrialReport", {
    header: Header = "trial, attempt, seq, publish time",
    object: u32 = "index in the experiment's object list",
    adjust: u32 = "1: adjustment on",
    score: f32 = "1, 0.5 or 0 as in the paper",
    adjustments: u32 = "adjustments made",
    lifted: u32 = "1 when held through the lift",
    held_through_shake: u32 = "1 when held to the end of the shake",
    force_closure: u32 = "force closure of the final grasp: 1 yes, 0 no, 2 unknown",
    epsilon: f32 = "Ferrari-Canny epsilon of the final grasp; null when unknown",
    max_displacement_mm: f32 = "largest displacement in the hand, mm; null when not measured",
    max_rotation_deg: f32 = "largest rotation in the hand, deg; null when not measured",
    fail_reason: u32 = "ipc::FailReason as a number (0: held firmly)",
    attempt_count: u32 = "attempts traced: the first attempt_count of attempts",
    moved_during: u32 = "ipc::MotionPhase: where the object first moved past the thresholds (0 never)",
    dropped_at: u32 = "ipc::MotionPhase: where the object fell (0 never)",
    attempts: [AttemptTrace; 8] = "the trace of every attempt",
});

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn schemas_list_every_field_and_decoding_names_the_bad_one() {
        let s = TactileFrame::schema();
        assert_eq!(s["title"], "tgrasp.TactileFrame");
        assert_eq!(s["required"].as_array().map(Vec::len), Some(8));
        assert!(s["properties"]["closure_phase"]["description"]
            .as_str()
            .is_some_and(|d| d.contains("touch")));
        assert_eq!(s["properties"]["readings"]["maxItems"], 96);
        let mut v = TactileFrame::empty(Header::default()).to_json();
        v["joints"][3] = json!("x");
        let e = TactileFrame::from_json(&v, "TactileFrame").unwrap_err();
        assert_eq!(e.path, "TactileFrame.joints[3]");
        let report = TrialReport::schema();
        assert_eq!(
            report["properties"]["attempts"]["items"]["title"],
            "tgrasp.AttemptTrace"
        );
    }

    #[test]
    fn f32_round_trips_exactly_and_nan_as_null() {
        for x in [0.1f32, 1.0 / 3.0, 3.402_823_5e38, 1e-38, -0.013, 123_456.79] {
            let text = x.to_json().to_string();
            let back: Value = serde_json::from_str(&text).unwrap_or(Value::Null);
            assert_eq!(
                f32::from_json(&back, "x").map(f32::to_bits),
                Ok(x.to_bits()),
                "{text}"
            );
        }
        assert_eq!(f32::NAN.to_json(), Value::Null);
        assert!(f32::from_json(&Value::Null, "x").is_ok_and(f32::is_nan));
    }
}
