//! The bounds a message's numbers must keep: poses within reach, object indices, injected
//! pose errors, and the adjustment a database can give before it may reach the hand.

use crate::error::MessageError;
use crate::messages::Adjustment;

/// Largest |position| a pose in the pipeline's messages may have, mm: the workspace of a hand
/// on an arm over a table is well under this; anything beyond is a damaged or forged number.
pub const MAX_POSITION_MM: f32 = 10_000.0;
/// Largest object index a trial may name (an experiment's list is far shorter; the receiver
/// checks its own list as well).
pub const MAX_OBJECTS: u32 = 1024;
/// Largest injected pose error a trial set-up may carry: mm in x and y, rad in theta.
pub const MAX_POSE_ERROR: [f32; 3] = [1000.0, 1000.0, std::f32::consts::PI];

/// The largest adjustment a database can give: its synthesised adjustments are weighted
/// averages of the stored ones, so none is larger than the largest stored (plus rounding).
/// Anything beyond came from a damaged database or a forged message and must never reach
/// the hand.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdjustmentLimits {
    /// Largest |position|, mm.
    pub position_mm: f32,
    /// Largest rotation angle, rad.
    pub rotation_rad: f32,
    /// Largest |spread change|, rad.
    pub spread_rad: f32,
}

impl AdjustmentLimits {
    /// The envelope without a database at hand (the hand executor's default): ten times the
    /// paper's perturbation grid (+-30 mm, +-20 deg, +-5 deg spread) in position, and the
    /// joint's range in angle. Still stops a damaged number from throwing the hand.
    pub const HAND: AdjustmentLimits = AdjustmentLimits {
        position_mm: 300.0,
        rotation_rad: std::f32::consts::FRAC_PI_2,
        spread_rad: std::f32::consts::FRAC_PI_2,
    };

    /// Rounding allowed over the envelope (the eigenvector average, f32 arithmetic).
    const SLACK: f32 = 1e-3;

    /// The rotation angle of a unit quaternion `[w, x, y, z]`, rad.
    pub fn rotation_angle(q: &[f32; 4]) -> f32 {
        let v = (q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
        2.0 * v.atan2(q[0].abs())
    }

    /// Checks an adjustment (already `validate`d) against the envelope.
    pub fn check(&self, a: &Adjustment) -> Result<(), MessageError> {
        const M: &str = "Adjustment";
        let out = |field, value: f32, range| {
            Err(MessageError::OutOfRange {
                message: M,
                field,
                value: value as f64,
                range,
            })
        };
        let p = a.position;
        let norm = (p[0] * p[0] + p[1] * p[1] + p[2] * p[2]).sqrt();
        if norm.is_nan() || norm > self.position_mm * (1.0 + Self::SLACK) + Self::SLACK {
            return out(
                "position",
                norm,
                "|position| within the database's largest adjustment",
            );
        }
        let angle = Self::rotation_angle(&a.orientation);
        if angle.is_nan() || angle > self.rotation_rad * (1.0 + Self::SLACK) + Self::SLACK {
            return out(
                "orientation",
                angle,
                "rotation within the database's largest adjustment",
            );
        }
        if a.spread.is_nan() || a.spread.abs() > self.spread_rad * (1.0 + Self::SLACK) + Self::SLACK
        {
            return out(
                "spread",
                a.spread,
                "|spread| within the database's largest adjustment",
            );
        }
        Ok(())
    }
}
