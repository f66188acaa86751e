//! Naming an object: the SPEC strings of the command line (`cylinder:diameter=60,height=150`,
//! `novel:mug`, `mesh:path/to.obj,scale=1000,mass_g=250`) and the novel-object files in
//! `configs/objects/`.

use crate::grasp::{primitive_grasp, GraspSpec, PRIMITIVE_GRASPS};
use crate::object::{Object, ObjectError, Part, Primitive};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// The novel objects of the paper's experiment (Fig. 5).
pub const NOVEL_OBJECTS: [&str; 5] = ["box", "paint_bottle", "wineglass", "mug", "canteen"];

/// An object ready to grasp: its geometry and its named grasps (the first is the default).
#[derive(Clone, Debug)]
pub struct CatalogObject {
    pub spec: String,
    pub object: Arc<Object>,
    pub grasps: Vec<(String, GraspSpec)>,
    /// Whether the table blocks the hand when grasping this object. Novel objects and meshes
    /// stand on the table as in the paper's experiment. Primitives are grasped alone, as the
    /// paper's GraspIt! primitive models were: they still rest on the table plane (their
    /// frame), but a table under a 50 mm sphere would leave the Barrett no force-closure grasp.
    pub on_table: bool,
    /// Turning the object about its vertical axis leaves it unchanged (cylinders, spheres,
    /// bottles): a pose error's turn cannot be felt, nor does it need undoing.
    pub vertical_symmetry: bool,
}

impl CatalogObject {
    /// The grasp of that name, or the default one.
    pub fn grasp(&self, name: Option<&str>) -> Result<&GraspSpec, SpecError> {
        match name {
            None => Ok(&self.grasps[0].1),
            Some(name) => self
                .grasps
                .iter()
                .find(|(n, _)| n == name)
                .map(|(_, g)| g)
                .ok_or_else(|| SpecError::UnknownGrasp {
                    object: self.spec.clone(),
                    name: name.to_string(),
                    known: self
                        .grasps
                        .iter()
                        .map(|(n, _)| n.clone())
                        .collect::<Vec<_>>()
                        .join(", "),
                }),
        }
    }
}

/// What is wrong with an object SPEC or an object file.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    #[error("object spec {spec:?}: {why}")]
    BadSpec { spec: String, why: String },
    #[error("object {object}: no grasp named {name:?} (known: {known})")]
    UnknownGrasp {
        object: String,
        name: String,
        known: String,
    },
    #[error("novel object {name:?}: no file {path} (known novel objects: {known})")]
    UnknownNovel {
        name: String,
        path: PathBuf,
        known: String,
    },
    #[error("{path}: {why}")]
    BadFile { path: PathBuf, why: String },
    #[error(transparent)]
    Object(#[from] ObjectError),
}

/// The folder with the novel-object files: `$TGRASP_OBJECTS_DIR`, else `configs/objects`
/// in the current directory, else the one in this source tree.
pub fn default_objects_dir() -> PathBuf {
    if let Some(dir) = std::env::var_os("TGRASP_OBJECTS_DIR") {
        return PathBuf::from(dir);
    }
    let local = PathBuf::from("configs/objects");
    if local.is_dir() {
        return local;
    }
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/objects")
}

fn bad(spec: &str, why: impl Into<String>) -> SpecError {
    SpecError::BadSpec {
        spec: spec.to_string(),
        why: why.into(),
    }
}

/// The `key=value` pairs of a spec.
type SpecFields = BTreeMap<String, String>;

/// `key=value` pairs of a spec, each key once.
fn parse_fields(spec: &str, body: &str) -> Result<SpecFields, SpecError> {
    let mut fields = BTreeMap::new();
    for item in body.split(',').filter(|s| !s.trim().is_empty()) {
        let (k, v) = item
            .split_once('=')
            .ok_or_else(|| bad(spec, format!("expected key=value, got {item:?}")))?;
        if fields
            .insert(k.trim().to_string(), v.trim().to_string())
            .is_some()
        {
            return Err(bad(spec, format!("{} is given twice", k.trim())));
        }
    }
    Ok(fields)
}

/// Takes the numeric fields `keys` (all required) and rejects any other.
fn take_numbers<const N: usize>(
    spec: &str,
    body: &str,
    keys: [&str; N],
) -> Result<[f32; N], SpecError> {
    let mut fields = parse_fields(spec, body)?;
    let mut out = [0.0; N];
    for (o, key) in out.iter_mut().zip(keys) {
        let text = fields
            .remove(key)
            .ok_or_else(|| bad(spec, format!("missing {key}= (needs {})", keys.join(", "))))?;
        let value: f32 = text
            .parse()
            .map_err(|_| bad(spec, format!("{key}={text} is not a number")))?;
        if !(value.is_finite() && value > 0.0) {
            return Err(bad(
                spec,
                format!("{key}={text} must be a positive number of mm"),
            ));
        }
        *o = value;
    }
    if let Some(extra) = fields.keys().next() {
        return Err(bad(
            spec,
            format!("unknown field {extra:?} (expected {})", keys.join(", ")),
        ));
    }
    Ok(out)
}

/// Parses a primitive spec such as `box:width=60,depth=90,height=150`.
pub fn parse_primitive(spec: &str) -> Result<Primitive, SpecError> {
    let (kind, body) = spec.split_once(':').unwrap_or((spec, ""));
    Ok(match kind {
        "box" => {
            let [width, depth, height] = take_numbers(spec, body, ["width", "depth", "height"])?;
            Primitive::Box {
                width,
                depth,
                height,
            }
        }
        "cylinder" => {
            let [diameter, height] = take_numbers(spec, body, ["diameter", "height"])?;
            Primitive::Cylinder { diameter, height }
        }
        "ellipsoid" => {
            let [a, b, c] = take_numbers(spec, body, ["a", "b", "c"])?;
            Primitive::Ellipsoid { a, b, c }
        }
        "sphere" => {
            let [diameter] = take_numbers(spec, body, ["diameter"])?;
            Primitive::Sphere { diameter }
        }
        _ => {
            return Err(bad(
                spec,
                format!(
                "unknown object kind {kind:?}: use box, cylinder, ellipsoid, sphere, novel or mesh"
            ),
            ))
        }
    })
}

/// Resolves any object spec; novel objects are read from `objects_dir`.
pub fn load_object(spec: &str, objects_dir: &Path) -> Result<CatalogObject, SpecError> {
    let (kind, body) = spec.split_once(':').unwrap_or((spec, ""));
    match kind {
        "novel" => load_novel(body, objects_dir),
        "mesh" => load_mesh_spec(spec, body),
        _ => {
            let primitive = parse_primitive(spec)?;
            let object = Object::from_primitive(&primitive)?;
            let vertical_symmetry = object.symmetric_about_vertical;
            let object = Arc::new(object);
            let grasps = PRIMITIVE_GRASPS
                .iter()
                .filter_map(|&n| primitive_grasp(&primitive, n).map(|g| (n.to_string(), g)))
                .collect();
            Ok(CatalogObject {
                spec: primitive.spec(),
                object,
                grasps,
                on_table: false,
                vertical_symmetry,
            })
        }
    }
}

/// A side grasp on a mesh's bounding box: palm against its -y side at mid-height, or high
/// enough for the palm (vertical, 89 mm across) to clear the table.
fn bounding_box_grasp(object: &Object) -> GraspSpec {
    let clear_of_table = hand::barrett::PALM_HALF_EXTENTS_MM[0] + 2.0;
    let height = ((object.aabb_min.z + object.aabb_max.z) / 2.0).max(clear_of_table);
    GraspSpec {
        position_mm: [0.0, object.aabb_min.y, height],
        approach: [0.0, 1.0, 0.0],
        palm_y: [1.0, 0.0, 0.0],
        spread_deg: 0.0,
    }
}

fn load_mesh_spec(spec: &str, body: &str) -> Result<CatalogObject, SpecError> {
    let (path, rest) = body.split_once(',').unwrap_or((body, ""));
    if path.is_empty() {
        return Err(bad(
            spec,
            "mesh needs a path: mesh:path/to.obj[,scale=S][,mass_g=M]",
        ));
    }
    let mut fields = parse_fields(spec, rest)?;
    let mut number = |key: &str| -> Result<Option<f32>, SpecError> {
        fields
            .remove(key)
            .map(|text| match text.parse::<f32>() {
                Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
                _ => Err(bad(spec, format!("{key}={text} must be a positive number"))),
            })
            .transpose()
    };
    let scale = number("scale")?.unwrap_or(1.0);
    // Omitted: from the volume at 0.5 g/cm^3, as for an object file without mass_g.
    let mass_kg = number("mass_g")?.map(|g| g / 1000.0);
    if let Some(extra) = fields.keys().next() {
        return Err(bad(
            spec,
            format!("unknown field {extra:?} (expected scale, mass_g)"),
        ));
    }
    let path = PathBuf::from(path);
    if !path.is_file() {
        return Err(bad(
            spec,
            format!("mesh file {} does not exist", path.display()),
        ));
    }
    let object = Arc::new(Object::from_obj_file(&path, scale, mass_kg)?);
    let grasp = bounding_box_grasp(&object);
    Ok(CatalogObject {
        spec: spec.to_string(),
        object,
        grasps: vec![("side".to_string(), grasp)],
        on_table: true,
        vertical_symmetry: false,
    })
}

/// A novel object file (`configs/objects/NAME.toml`).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NovelObjectFile {
    /// What real object this stands for, and where its dimensions come from.
    #[allow(dead_code)]
    description: String,
    /// Mass in grams; omitted: from the volume at 0.5 g/cm^3.
    mass_g: Option<f32>,
    /// Convex parts (give these or `mesh`).
    #[serde(default)]
    parts: Vec<Part>,
    /// A mesh instead of parts; `path` relative to the object file.
    mesh: Option<MeshRef>,
    /// Named grasps, hand pose in the object frame; `default` is used unless named.
    grasps: BTreeMap<String, GraspSpec>,
    /// The object looks the same turned about its vertical axis (a bottle, a glass).
    #[serde(default)]
    symmetric_about_vertical: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct MeshRef {
    path: PathBuf,
    #[serde(default = "one")]
    scale: f32,
}

fn one() -> f32 {
    1.0
}

/// Reads one novel object file.
pub fn load_novel_file(name: &str, path: &Path) -> Result<CatalogObject, SpecError> {
    let file_error = |why: String| SpecError::BadFile {
        path: path.to_path_buf(),
        why,
    };
    let text = std::fs::read_to_string(path).map_err(|e| file_error(e.to_string()))?;
    let file: NovelObjectFile = toml::from_str(&text).map_err(|e| file_error(e.to_string()))?;
    let mass_kg = file.mass_g.map(|g| g / 1000.0);
    let object = match (&file.mesh, file.parts.is_empty()) {
        (Some(mesh), true) => {
            let mesh_path = path.parent().unwrap_or(Path::new(".")).join(&mesh.path);
            Object::from_obj_file(&mesh_path, mesh.scale, mass_kg)?
        }
        (None, false) => Object::from_parts(name, &file.parts, mass_kg)?,
        _ => {
            return Err(file_error(
                "give either [[parts]] or mesh, not both or neither".to_string(),
            ))
        }
    };
    let mut object = object;
    object.name = name.to_string();
    let mut grasps: Vec<(String, GraspSpec)> = file.grasps.into_iter().collect();
    let default_at = grasps
        .iter()
        .position(|(n, _)| n == "default")
        .ok_or_else(|| file_error("needs a [grasps.default] table".to_string()))?;
    grasps.swap(0, default_at);
    for (n, g) in &grasps {
        g.to_pose()
            .map_err(|e| file_error(format!("grasps.{n}: {e}")))?;
    }
    object.symmetric_about_vertical = file.symmetric_about_vertical;
    Ok(CatalogObject {
        spec: format!("novel:{name}"),
        object: Arc::new(object),
        grasps,
        on_table: true,
        vertical_symmetry: file.symmetric_about_vertical,
    })
}

fn load_novel(name: &str, objects_dir: &Path) -> Result<CatalogObject, SpecError> {
    let path = objects_dir.join(format!("{name}.toml"));
    if name.is_empty() || name.contains(['/', '\\']) || !path.is_file() {
        let mut known: Vec<String> = std::fs::read_dir(objects_dir)
            .into_iter()
            .flatten()
            .flatten()
            .filter_map(|e| {
                let p = e.path();
                if p.extension()? != "toml" {
                    return None;
                }
                Some(p.file_stem()?.to_string_lossy().into_owned())
            })
            .collect();
        known.sort();
        return Err(SpecError::UnknownNovel {
            name: name.to_string(),
            path,
            known: if known.is_empty() {
                format!("none in {}", objects_dir.display())
            } else {
                known.join(", ")
            },
        });
    }
    load_novel_file(name, &path)
}
