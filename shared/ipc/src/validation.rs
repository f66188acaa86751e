//! What a receiver checks before it uses a message: counts in range, numbers finite, unit
//! quaternions and vectors, codes it knows, poses within reach. Each failure names the
//! message, the field and the value ([`MessageError`]); the bounds are in `limits`.

use crate::codes::{ClosurePhase, MotionPhase, PlanOutcome};
use crate::error::MessageError;
use crate::limits::{MAX_OBJECTS, MAX_POSE_ERROR, MAX_POSITION_MM};
use crate::messages::{
    Adjustment, ExplorationResult, GraspCommand, ObjectPoseEstimate, StabilityVerdict,
    TactileFrame, TrialReport, TrialSetup, TrialStart, CELLS, MAX_ATTEMPTS, MAX_FELT_POINTS,
    MAX_PATCHES,
};

fn finite(message: &'static str, field: &'static str, values: &[f32]) -> Result<(), MessageError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(&value) => Err(MessageError::NotFinite {
            message,
            field,
            value,
        }),
        None => Ok(()),
    }
}

fn unit_quaternion(
    message: &'static str,
    field: &'static str,
    q: &[f32],
) -> Result<(), MessageError> {
    finite(message, field, q)?;
    let norm = q.iter().map(|v| v * v).sum::<f32>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(MessageError::OutOfRange {
            message,
            field,
            value: norm as f64,
            range: "a unit quaternion",
        });
    }
    Ok(())
}

fn unit_vector(message: &'static str, field: &'static str, v: &[f32]) -> Result<(), MessageError> {
    finite(message, field, v)?;
    let norm = v.iter().map(|x| x * x).sum::<f32>().sqrt();
    if (norm - 1.0).abs() > 1e-3 {
        return Err(MessageError::OutOfRange {
            message,
            field,
            value: norm as f64,
            range: "a unit vector",
        });
    }
    Ok(())
}

impl TactileFrame {
    /// Checks what a receiver relies on: counts in range, numbers finite, readings in [0, 1].
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "TactileFrame";
        if self.contact_count as usize > CELLS {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "contact_count",
                value: self.contact_count as f64,
                range: "0..=96",
            });
        }
        finite(M, "joints", &self.joints)?;
        finite(M, "readings", &self.readings)?;
        if let Some(&r) = self.readings.iter().find(|r| !(0.0..=1.0).contains(*r)) {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "readings",
                value: r as f64,
                range: "0..=1",
            });
        }
        let (contacts, cells) = self.active_contacts();
        finite(M, "contacts", contacts.as_flattened())?;
        if let Some(&c) = cells.iter().find(|&&c| c as usize >= CELLS) {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "contact_cells",
                value: c as f64,
                range: "0..96",
            });
        }
        if ClosurePhase::from_u32(self.closure_phase).is_none() {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "closure_phase",
                value: self.closure_phase as f64,
                range: "a ClosurePhase (0 touch, 1 squeeze)",
            });
        }
        unit_quaternion(M, "hand_pose", &self.hand_pose[3..])?;
        finite(M, "hand_pose", &self.hand_pose)
    }
}

impl Adjustment {
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "Adjustment";
        if self.decision().is_none() {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "decision",
                value: self.decision as f64,
                range: "0..=4",
            });
        }
        if self.patch_count as usize > MAX_PATCHES {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "patch_count",
                value: self.patch_count as f64,
                range: "0..=4",
            });
        }
        finite(M, "position", &self.position)?;
        finite(M, "spread", &[self.spread])?;
        unit_quaternion(M, "orientation", &self.orientation)
    }
}

fn bounded(
    message: &'static str,
    field: &'static str,
    values: &[f32],
    limit: f32,
    range: &'static str,
) -> Result<(), MessageError> {
    finite(message, field, values)?;
    match values.iter().find(|v| v.abs() > limit) {
        Some(&v) => Err(MessageError::OutOfRange {
            message,
            field,
            value: v as f64,
            range,
        }),
        None => Ok(()),
    }
}

fn flag(message: &'static str, field: &'static str, value: u32) -> Result<(), MessageError> {
    if value > 1 {
        return Err(MessageError::OutOfRange {
            message,
            field,
            value: value as f64,
            range: "0 or 1",
        });
    }
    Ok(())
}

fn object_index(message: &'static str, object: u32) -> Result<(), MessageError> {
    if object >= MAX_OBJECTS {
        return Err(MessageError::OutOfRange {
            message,
            field: "object",
            value: object as f64,
            range: "0..1024",
        });
    }
    Ok(())
}

/// A pose `[x, y, z, qw, qx, qy, qz]`: a finite position within reach, a unit quaternion.
fn pose(message: &'static str, field: &'static str, p: &[f32; 7]) -> Result<(), MessageError> {
    bounded(
        message,
        field,
        &p[..3],
        MAX_POSITION_MM,
        "|x|, |y|, |z| <= 10000 mm",
    )?;
    unit_quaternion(message, field, &p[3..])
}

impl TrialStart {
    pub fn validate(&self) -> Result<(), MessageError> {
        object_index("TrialStart", self.object)?;
        flag("TrialStart", "adjust", self.adjust)
    }
}

impl TrialSetup {
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "TrialSetup";
        object_index(M, self.object)?;
        flag(M, "adjust", self.adjust)?;
        finite(M, "pose_error", &self.pose_error)?;
        for (v, limit) in self.pose_error.iter().zip(MAX_POSE_ERROR) {
            if v.abs() > limit {
                return Err(MessageError::OutOfRange {
                    message: M,
                    field: "pose_error",
                    value: *v as f64,
                    range: "|x|, |y| <= 1000 mm, |theta| <= pi",
                });
            }
        }
        Ok(())
    }
}

impl ExplorationResult {
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "ExplorationResult";
        if self.point_count as usize > MAX_FELT_POINTS {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "point_count",
                value: self.point_count as f64,
                range: "0..=1024",
            });
        }
        let (points, normals, pads) = self.felt();
        finite(M, "points", points.as_flattened())?;
        finite(M, "normals", normals.as_flattened())?;
        finite(M, "spread", &[self.spread])?;
        unit_vector(M, "gravity", &self.gravity)?;
        unit_vector(M, "table_normal", &self.table_normal)?;
        finite(M, "table_point_mm", &self.table_point_mm)?;
        if let Some(&p) = pads.iter().find(|&&p| p > 3) {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "pads",
                value: p as f64,
                range: "0..=3",
            });
        }
        Ok(())
    }
}

impl ObjectPoseEstimate {
    pub fn validate(&self) -> Result<(), MessageError> {
        object_index("ObjectPoseEstimate", self.object)?;
        pose("ObjectPoseEstimate", "pose", &self.pose)
    }
}

impl StabilityVerdict {
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "StabilityVerdict";
        flag(M, "stable", self.stable)?;
        flag(M, "confidently_unstable", self.confidently_unstable)?;
        if self.stable != 0 && self.confidently_unstable != 0 {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "confidently_unstable",
                value: 1.0,
                range: "0 when stable is 1",
            });
        }
        finite(M, "score", &[self.score])
    }
}

impl GraspCommand {
    pub fn validate(&self) -> Result<(), MessageError> {
        if PlanOutcome::from_u32(self.plan).is_none() {
            return Err(MessageError::OutOfRange {
                message: "GraspCommand",
                field: "plan",
                value: self.plan as f64,
                range: "a PlanOutcome (0 planned, 1 no grasp found)",
            });
        }
        pose("GraspCommand", "hand_pose", &self.hand_pose)?;
        bounded(
            "GraspCommand",
            "spread",
            &[self.spread],
            std::f32::consts::PI,
            "|spread| <= pi rad",
        )
    }
}

impl TrialReport {
    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "TrialReport";
        object_index(M, self.object)?;
        flag(M, "adjust", self.adjust)?;
        if !(0.0..=1.0).contains(&self.score) {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "score",
                value: self.score as f64,
                range: "0..=1",
            });
        }
        if self.reason().is_none() {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "fail_reason",
                value: self.fail_reason as f64,
                range: "a FailReason (0..=10)",
            });
        }
        for (field, value) in [
            ("moved_during", self.moved_during),
            ("dropped_at", self.dropped_at),
        ] {
            if MotionPhase::from_u32(value).is_none() {
                return Err(MessageError::OutOfRange {
                    message: M,
                    field,
                    value: value as f64,
                    range: "a MotionPhase (0..=5)",
                });
            }
        }
        if self.attempt_count as usize > MAX_ATTEMPTS || self.adjustments as usize >= MAX_ATTEMPTS {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "attempt_count",
                value: self.attempt_count.max(self.adjustments) as f64,
                range: "0..=8",
            });
        }
        Ok(())
    }
}
