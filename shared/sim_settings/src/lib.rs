//! The simulated world's settings as plain data: the closure's tolerances, the pads'
//! sensing, the quasi-static analysis (`WorldSettings`), the dynamic trial and the score's
//! thresholds (`dynamics`), each with its defaults and the ranges where the simulation means
//! something (`validate`). The configs read them without linking the simulator
//! (`sim_world`, which uses them); the processes that know no truth link only this.

mod check;
pub mod dynamics;

pub use check::BadSetting;
pub use dynamics::{DynamicsSettings, ScoreThresholds};

use grasp_quality::QualitySettings;
use serde::{Deserialize, Serialize};
use world::closure::ClosureSettings;

/// All the parameters of the simulated world.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldSettings {
    pub closure: ClosureSettings,
    pub tactile: TactileSettings,
    pub quality: QualitySettings,
}

/// Parameters of the simulated tactile pads.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TactileSettings {
    /// A cell is active when the object surface is within this distance of it, mm. Its
    /// reading falls from 1 (touching) to 0 at this distance.
    pub active_distance_mm: f32,
}

impl Default for TactileSettings {
    fn default() -> Self {
        TactileSettings {
            active_distance_mm: 1.0,
        }
    }
}
