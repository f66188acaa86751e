//! `configs/evaluation.toml`: the project's own novel evaluation set, shapes of the library
//! and meshes that no database build, training or calibration ever sees.

use crate::ConfigError;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// Most shapes drawn from one family.
pub const MAX_PER_FAMILY: usize = 1000;

/// The evaluation set: how many shapes of each library family (drawn with `seed`) and which
/// object specs besides.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EvaluationSet {
    /// The library's seed for this set; no training or build draws with it.
    pub seed: u64,
    /// Shapes per family (`shapes::Family` names), drawn in name order.
    pub families: BTreeMap<String, usize>,
    /// Object specs (`mesh:...`, `novel:...`) evaluated beside the drawn shapes.
    #[serde(default)]
    pub objects: Vec<String>,
}

impl EvaluationSet {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let set: EvaluationSet = crate::load_toml(path)?;
        set.validate(path)?;
        Ok(set)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let invalid = |field: String, value: String, why: String| ConfigError::Invalid {
            path: path.to_path_buf(),
            field,
            value,
            why,
        };
        for (name, &count) in &self.families {
            if shapes::Family::from_name(name).is_none() {
                let known: Vec<&str> = shapes::Family::ALL.iter().map(|f| f.name()).collect();
                return Err(invalid(
                    format!("families.{name}"),
                    name.clone(),
                    format!("not a library family (known: {})", known.join(", ")),
                ));
            }
            if !(1..=MAX_PER_FAMILY).contains(&count) {
                return Err(invalid(
                    format!("families.{name}"),
                    count.to_string(),
                    format!("must be 1 to {MAX_PER_FAMILY} shapes"),
                ));
            }
        }
        if self.families.is_empty() && self.objects.is_empty() {
            return Err(invalid(
                "families".into(),
                "{}".into(),
                "the set needs shapes or objects".into(),
            ));
        }
        Ok(())
    }
}
