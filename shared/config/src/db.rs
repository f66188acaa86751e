//! `configs/db.toml`: what the experience database is built from.

use crate::ConfigError;
use serde::{Deserialize, Serialize};
use sim_settings::WorldSettings;
use std::path::Path;
use world::Primitive;

/// Most local entries (grid points times models) a database may hold.
pub const MAX_ENTRIES: u64 = 100_000_000;

/// Largest |bound| of a range (mm or degrees).
pub const MAX_GRID_VALUE: f32 = 1000.0;

/// An inclusive range of values: `{ from = 30, to = 100, step = 5 }`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Range {
    pub from: f32,
    pub to: f32,
    pub step: f32,
}

impl Range {
    /// The values from `from` to `to` (inclusive, within a hundredth of a step).
    pub fn values(&self) -> Vec<f32> {
        let n = ((self.to - self.from) / self.step + 0.01).floor() as usize;
        (0..=n).map(|i| self.from + self.step * i as f32).collect()
    }

    fn check(&self, path: &Path, field: &str) -> Result<(), ConfigError> {
        let invalid = |why: &str| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: field.to_string(),
            value: format!(
                "{{ from = {}, to = {}, step = {} }}",
                self.from, self.to, self.step
            ),
            why: why.to_string(),
        };
        if !(self.from.is_finite() && self.to.is_finite() && self.step.is_finite()) {
            return Err(invalid("every bound must be a number"));
        }
        if self.step <= 0.0 {
            return Err(invalid("step must be positive"));
        }
        if self.to < self.from {
            return Err(invalid("to must not be below from"));
        }
        if self.from.abs() > MAX_GRID_VALUE || self.to.abs() > MAX_GRID_VALUE {
            return Err(invalid("every bound must be within +-1000"));
        }
        if (self.to - self.from) / self.step > 10_000.0 {
            return Err(invalid("more than 10 000 values"));
        }
        Ok(())
    }
}

/// The shape primitives of the paper's Fig. 4. The varied dimension is a range; the ones the
/// paper leaves open are fixed here.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveSet {
    /// Box widths (across the pinch), mm. Paper: 30..100 step 5.
    pub box_width_mm: Range,
    /// Box depth (along the approach), mm: shallow enough for the fingers to reach round
    /// the back of the widest box.
    pub box_depth_mm: f32,
    /// Box height, mm.
    pub box_height_mm: f32,
    /// Cylinder diameters, mm. Paper: 30..100 step 5.
    pub cylinder_diameter_mm: Range,
    /// Cylinder height, mm.
    pub cylinder_height_mm: f32,
    /// Ellipsoid semi-axis b (along the approach), mm. Paper: 30..100 step 5.
    pub ellipsoid_b_mm: Range,
    /// Ellipsoid semi-axis a (vertical), mm. Paper: 100.
    pub ellipsoid_a_mm: f32,
    /// Ellipsoid semi-axis c (across the fingers), mm.
    pub ellipsoid_c_mm: f32,
    /// Sphere diameters, mm. Paper: 50..100 step 5.
    pub sphere_diameter_mm: Range,
}

impl PrimitiveSet {
    /// Every model, boxes first, then cylinders, ellipsoids and spheres.
    pub fn models(&self) -> Vec<Primitive> {
        let mut out = Vec::new();
        out.extend(
            self.box_width_mm
                .values()
                .into_iter()
                .map(|width| Primitive::Box {
                    width,
                    depth: self.box_depth_mm,
                    height: self.box_height_mm,
                }),
        );
        out.extend(
            self.cylinder_diameter_mm
                .values()
                .into_iter()
                .map(|diameter| Primitive::Cylinder {
                    diameter,
                    height: self.cylinder_height_mm,
                }),
        );
        out.extend(
            self.ellipsoid_b_mm
                .values()
                .into_iter()
                .map(|b| Primitive::Ellipsoid {
                    a: self.ellipsoid_a_mm,
                    b,
                    c: self.ellipsoid_c_mm,
                }),
        );
        out.extend(
            self.sphere_diameter_mm
                .values()
                .into_iter()
                .map(|diameter| Primitive::Sphere { diameter }),
        );
        out
    }
}

/// Which grasps become stable grasps.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StableGraspConfig {
    /// Named primitive grasps tried on every model that has them (`world::grasp::PRIMITIVE_GRASPS`);
    /// each one that is force closure, holds through lift and shake and is distinct from
    /// those kept before it is kept.
    pub candidates: Vec<String>,
    /// Whether the table blocks the hand while the database is built.
    pub table: bool,
    /// Whether a candidate must also hold in the dynamic world (approach, close to touch,
    /// squeeze, lift, shake with the object on the table, no pose error) and score 1 there:
    /// the experiment's own test of a grasp. The quasi-static analysis alone keeps grasps
    /// that the squeeze would shove. Models that cannot stand on a table by themselves (the
    /// ellipsoids, on their pole) get the quasi-static analysis alone.
    #[serde(default = "yes")]
    pub dynamic_check: bool,
    /// Two grasps on one model closer than all of these are one: the later is not kept.
    #[serde(default)]
    pub distinct: DistinctGrasps,
}

fn yes() -> bool {
    true
}

/// How far apart two stable grasps of one model must be (in any one of these) to be kept
/// both: palm position, palm orientation, spread.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistinctGrasps {
    pub position_mm: f32,
    pub turn_deg: f32,
    pub spread_deg: f32,
}

impl Default for DistinctGrasps {
    fn default() -> Self {
        // About the database's own perturbation steps times three: grasps nearer than that
        // lie in each other's local experience.
        DistinctGrasps {
            position_mm: 15.0,
            turn_deg: 15.0,
            spread_deg: 15.0,
        }
    }
}

/// The perturbation grid of the local experience (paper: 13 x 13 x 9 x 3 = 4563).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GridConfig {
    /// Object shift along world x, mm.
    pub x_mm: Range,
    /// Object shift along world y, mm.
    pub y_mm: Range,
    /// Object turn about the table normal, degrees.
    pub theta_deg: Range,
    /// Spread offsets from the stable grasp's spread, degrees (clamped to the hand's range).
    pub spread_deg: Vec<f32>,
}

impl GridConfig {
    pub fn len(&self) -> usize {
        self.x_mm.values().len()
            * self.y_mm.values().len()
            * self.theta_deg.values().len()
            * self.spread_deg.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The whole of `configs/db.toml`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DbConfig {
    pub primitives: PrimitiveSet,
    pub stable_grasps: StableGraspConfig,
    pub grid: GridConfig,
    /// Simulation settings (closure, tactile, quality); omitted keys take their defaults.
    #[serde(default)]
    pub world: WorldSettings,
}

impl DbConfig {
    pub fn load(path: &Path) -> Result<Self, ConfigError> {
        let config: DbConfig = crate::load_toml(path)?;
        config.validate(path)?;
        Ok(config)
    }

    pub fn parse(text: &str, path: &Path) -> Result<Self, ConfigError> {
        let config: DbConfig = crate::parse_toml(text, path)?;
        config.validate(path)?;
        Ok(config)
    }

    fn validate(&self, path: &Path) -> Result<(), ConfigError> {
        let p = &self.primitives;
        p.box_width_mm.check(path, "primitives.box_width_mm")?;
        p.cylinder_diameter_mm
            .check(path, "primitives.cylinder_diameter_mm")?;
        p.ellipsoid_b_mm.check(path, "primitives.ellipsoid_b_mm")?;
        p.sphere_diameter_mm
            .check(path, "primitives.sphere_diameter_mm")?;
        for (field, v) in [
            ("primitives.box_depth_mm", p.box_depth_mm),
            ("primitives.box_height_mm", p.box_height_mm),
            ("primitives.cylinder_height_mm", p.cylinder_height_mm),
            ("primitives.ellipsoid_a_mm", p.ellipsoid_a_mm),
            ("primitives.ellipsoid_c_mm", p.ellipsoid_c_mm),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= MAX_GRID_VALUE) {
                return Err(ConfigError::Invalid {
                    path: path.to_path_buf(),
                    field: field.to_string(),
                    value: v.to_string(),
                    why: "must be more than 0 and at most 1000 mm".to_string(),
                });
            }
        }
        self.world.validate().map_err(|e| ConfigError::Invalid {
            path: path.to_path_buf(),
            field: format!("world.{}", e.field),
            value: e.value.to_string(),
            why: e.why.to_string(),
        })?;
        self.grid.x_mm.check(path, "grid.x_mm")?;
        self.grid.y_mm.check(path, "grid.y_mm")?;
        self.grid.theta_deg.check(path, "grid.theta_deg")?;
        if self.grid.spread_deg.is_empty()
            || self.grid.spread_deg.len() > 100
            || self
                .grid
                .spread_deg
                .iter()
                .any(|s| !(s.is_finite() && s.abs() <= 180.0))
        {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "grid.spread_deg".to_string(),
                value: format!("{:?}", self.grid.spread_deg),
                why: "needs 1 to 100 offsets, each within +-180 degrees".to_string(),
            });
        }
        // At most every candidate kept on every model.
        let entries = self.grid.len() as u64
            * self.primitives.models().len() as u64
            * self.stable_grasps.candidates.len().max(1) as u64;
        if entries > MAX_ENTRIES {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "grid".to_string(),
                value: format!("{entries} entries"),
                why: "at most 100 000 000 local entries (the file's offsets are u32)".to_string(),
            });
        }
        let d = self.stable_grasps.distinct;
        for (field, v) in [
            ("stable_grasps.distinct.position_mm", d.position_mm),
            ("stable_grasps.distinct.turn_deg", d.turn_deg),
            ("stable_grasps.distinct.spread_deg", d.spread_deg),
        ] {
            if !(v.is_finite() && (0.0..=180.0).contains(&v)) {
                return Err(ConfigError::Invalid {
                    path: path.to_path_buf(),
                    field: field.to_string(),
                    value: v.to_string(),
                    why: "must be 0 to 180 (0: every grasp that holds is kept)".to_string(),
                });
            }
        }
        for name in &self.stable_grasps.candidates {
            if !world::grasp::PRIMITIVE_GRASPS.contains(&name.as_str()) {
                return Err(ConfigError::Invalid {
                    path: path.to_path_buf(),
                    field: "stable_grasps.candidates".to_string(),
                    value: format!("{name:?}"),
                    why: format!(
                        "not a primitive grasp (known: {})",
                        world::grasp::PRIMITIVE_GRASPS.join(", ")
                    ),
                });
            }
        }
        if self.stable_grasps.candidates.is_empty() {
            return Err(ConfigError::Invalid {
                path: path.to_path_buf(),
                field: "stable_grasps.candidates".to_string(),
                value: "[]".to_string(),
                why: "needs at least one grasp".to_string(),
            });
        }
        Ok(())
    }
}
