//! The pose error the experiment draws: where the object truly is against where perception
//! said it was. Only the simulated world knows it.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A pose error as the paper parameterises it: a shift in the table plane and a turn about
/// the table normal through the object's origin.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PoseError {
    pub x_mm: f32,
    pub y_mm: f32,
    pub theta_deg: f32,
}

impl std::fmt::Display for PoseError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "<x {} mm, y {} mm, theta {} deg>",
            self.x_mm, self.y_mm, self.theta_deg
        )
    }
}

impl PoseError {
    /// A pose error drawn uniformly over the paper's ranges, x and y within +-30 mm and
    /// theta within +-20 deg (in that order, bounds included): the offline tools' trials.
    pub fn sample_paper_ranges(rng: &mut impl rand::Rng) -> Self {
        PoseError {
            x_mm: rng.random_range(-30.0..=30.0),
            y_mm: rng.random_range(-30.0..=30.0),
            theta_deg: rng.random_range(-20.0..=20.0),
        }
    }

    /// The true object pose for a nominal one: shifted in the table plane and turned about
    /// the vertical through the object's origin.
    pub fn apply_to(&self, nominal: &Isometry3<f32>) -> Isometry3<f32> {
        let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.theta_deg.to_radians());
        Isometry3::from_parts(
            Translation3::from(
                nominal.translation.vector + Vector3::new(self.x_mm, self.y_mm, 0.0),
            ),
            turn * nominal.rotation,
        )
    }
}
