//! The novel evaluation set of `configs/evaluation.toml` as objects: the library's shapes
//! drawn with the set's seed, written as OBJ files under `data/evaluation/` and loaded as
//! `mesh:` objects, then the set's other objects.

use anyhow::{Context, Result};
use config::EvaluationSet;
use std::path::{Path, PathBuf};
use world::{load_object, CatalogObject};

/// The committed evaluation set.
pub const EVALUATION_SET: &str = "configs/evaluation.toml";
/// Where its drawn shapes are written.
pub const EVALUATION_MESHES: &str = "data/evaluation";

/// One object of the set: its spec (how `load_object` and an experiment name it) and its
/// library family, or "mesh" / "novel" for the set's other objects.
#[derive(Clone, Debug)]
pub struct EvaluationObject {
    pub spec: String,
    pub family: String,
}

/// The set's objects in order (families by name, each family's shapes in draw order, then
/// the listed objects), their meshes written under `meshes_dir` where missing or different.
pub fn evaluation_specs(set_path: &Path, meshes_dir: &Path) -> Result<Vec<EvaluationObject>> {
    let set = EvaluationSet::load(set_path)?;
    let families = set
        .families
        .iter()
        .map(|(name, &count)| {
            let family = shapes::Family::from_name(name).context("checked by the set's load")?;
            Ok((family, count))
        })
        .collect::<Result<Vec<_>>>()?;
    let what = format!("the evaluation set's shape ({})", set_path.display());
    let mut out = drawn_shapes(&families, set.seed, meshes_dir, &what)?;
    for spec in set.objects {
        let family = spec.split(':').next().unwrap_or("object").to_string();
        out.push(EvaluationObject { spec, family });
    }
    Ok(out)
}

/// Shapes of the library drawn with `seed`, `count` of each family in order, written under
/// `dir` as OBJ files (where missing or different) and named as `mesh:` objects with their
/// mass; `what` goes in each file's header.
pub fn drawn_shapes(
    families: &[(shapes::Family, usize)],
    seed: u64,
    dir: &Path,
    what: &str,
) -> Result<Vec<EvaluationObject>> {
    std::fs::create_dir_all(dir).with_context(|| format!("making {}", dir.display()))?;
    let mut out = Vec::new();
    for &(family, count) in families {
        for shape in shapes::draw(family, count, seed) {
            let path: PathBuf = dir.join(format!("{}.obj", shape.name));
            let header = format!("{}: {what}, mm", shape.name);
            let text = shape.mesh.to_obj(&[&header]);
            if std::fs::read_to_string(&path).ok().as_deref() != Some(text.as_str()) {
                std::fs::write(&path, &text)
                    .with_context(|| format!("writing {}", path.display()))?;
            }
            out.push(EvaluationObject {
                spec: format!(
                    "mesh:{},mass_g={:.1}",
                    path.display(),
                    shape.mass_kg * 1000.0
                ),
                family: family.name().to_string(),
            });
        }
    }
    Ok(out)
}

/// The evaluation set loaded as catalog objects, with each one's family.
pub fn evaluation_objects() -> Result<Vec<(CatalogObject, String)>> {
    let objects_dir = world::default_objects_dir();
    evaluation_specs(Path::new(EVALUATION_SET), Path::new(EVALUATION_MESHES))?
        .into_iter()
        .map(|o| {
            let item = load_object(&o.spec, &objects_dir)
                .with_context(|| format!("loading {} of {EVALUATION_SET}", o.spec))?;
            Ok((item, o.family))
        })
        .collect()
}
