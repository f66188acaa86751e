//! The ranges where the simulation's settings mean something, checked when a config is read:
//! one check (`within`) for the world's and the dynamics' settings.

use crate::WorldSettings;

/// A setting out of its range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field} = {value}: {why}")]
pub struct BadSetting {
    pub field: &'static str,
    pub value: f64,
    pub why: &'static str,
}

/// `value` within `lo..=hi` (finite), or the error naming the field.
pub(crate) fn within(
    field: &'static str,
    value: f64,
    lo: f64,
    hi: f64,
    why: &'static str,
) -> Result<(), BadSetting> {
    if value.is_finite() && (lo..=hi).contains(&value) {
        Ok(())
    } else {
        Err(BadSetting { field, value, why })
    }
}

impl WorldSettings {
    /// Checks the closure's, the pads' and the analysis' figures (fields named as in the
    /// config's `[world]` table).
    pub fn validate(&self) -> Result<(), BadSetting> {
        let ranges: [(&'static str, f64, f64, f64, &'static str); 14] = [
            (
                "closure.contact_tolerance_mm",
                self.closure.contact_tolerance_mm as f64,
                1e-4,
                10.0,
                "must be 0.0001 to 10 mm",
            ),
            (
                "closure.min_step_deg",
                self.closure.min_step_deg as f64,
                1e-3,
                10.0,
                "must be 0.001 to 10 degrees",
            ),
            (
                "closure.approach_backoff_mm",
                self.closure.approach_backoff_mm as f64,
                0.0,
                1000.0,
                "must be 0 to 1000 mm",
            ),
            (
                "closure.adjustment_backoff_mm",
                self.closure.adjustment_backoff_mm as f64,
                0.0,
                1000.0,
                "must be 0 to 1000 mm",
            ),
            (
                "closure.bisection_steps",
                self.closure.bisection_steps as f64,
                0.0,
                64.0,
                "must be 0 to 64",
            ),
            (
                "tactile.active_distance_mm",
                self.tactile.active_distance_mm as f64,
                1e-3,
                20.0,
                "must be 0.001 to 20 mm",
            ),
            (
                "quality.friction",
                self.quality.friction as f64,
                1e-3,
                5.0,
                "a friction coefficient of 0.001 to 5",
            ),
            (
                "quality.cone_edges",
                self.quality.cone_edges as f64,
                3.0,
                64.0,
                "must be 3 to 64 edges",
            ),
            (
                "quality.torsional_radius_mm",
                self.quality.torsional_radius_mm as f64,
                0.0,
                50.0,
                "must be 0 to 50 mm",
            ),
            (
                "quality.finger_force_limit_n",
                self.quality.finger_force_limit_n as f64,
                1e-3,
                1000.0,
                "must be 0.001 to 1000 N",
            ),
            (
                "quality.palm_force_limit_n",
                self.quality.palm_force_limit_n as f64,
                1e-3,
                1000.0,
                "must be 0.001 to 1000 N",
            ),
            (
                "quality.shake_deg",
                self.quality.shake_deg as f64,
                0.0,
                180.0,
                "must be 0 to 180 degrees",
            ),
            (
                "quality.shake_steps",
                self.quality.shake_steps as f64,
                1.0,
                1000.0,
                "must be 1 to 1000",
            ),
            (
                "quality.force_closure_min_epsilon",
                self.quality.force_closure_min_epsilon,
                0.0,
                1.0,
                "must be 0 to 1",
            ),
        ];
        for (field, value, lo, hi, why) in ranges {
            within(field, value, lo, hi, why)?;
        }
        Ok(())
    }
}
