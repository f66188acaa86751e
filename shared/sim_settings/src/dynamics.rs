//! The dynamic trial's figures (`DynamicsSettings`) and the score's thresholds
//! (`ScoreThresholds`), each with its default and its ranges.

use crate::check::within;
use crate::BadSetting;
use serde::{Deserialize, Serialize};

/// Parameters of the dynamic trial, with the source of each figure.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DynamicsSettings {
    /// Fixed time step, s. 2 ms with 8 solver iterations (0.25 ms substeps) keeps a 100 g
    /// link's motor at its torque bound against a 0.05 to 1 kg object.
    pub dt_s: f32,
    /// Solver iterations (substeps) per step.
    pub solver_iterations: usize,
    /// Largest torque the motor drives a proximal joint with, N m. 1.8 N m is 15 N at the tip
    /// of a straight finger (120 mm), the quasi-static analysis's finger force limit; Barrett
    /// gives 2 kg (about 20 N) as the load limit of a finger (BH-262 "Safety and Cautions").
    pub proximal_torque_nm: f32,
    /// Largest torque on a distal joint, N m: 15 N at the middle of the distal pad (60 mm).
    /// Barrett's fingertip torque sensor spans +-1 N m ("2 kg at the finger tip is about
    /// 20 N @ 5 cm").
    pub distal_torque_nm: f32,
    /// Torque that holds a proximal joint after the TorqueSwitch broke away, N m. The drive is
    /// a worm gear that the link cannot turn back: modelled as a stiff hold of this strength.
    pub hold_torque_nm: f32,
    /// Closing speed of the proximal joint, rad/s (the BH8-280 closes fully, 140 deg, in about
    /// one second: 2.4 rad/s; a bit slower here so that the first touch pushes gently).
    pub closing_speed_rad_s: f32,
    /// The closure to touch: largest torque on a proximal joint, N m (0.03 N m is about 0.3 N
    /// at the fingertip, under the 0.5 N a 100 g object on a table with friction 0.5 needs
    /// to slide: the first finger to touch does not push the object). The real hand stops
    /// its motors on the pads' first reading; this light drive is the stall that ends a
    /// closure where no cell reads anything (at 0.1 N m a 400 g canteen on its 30 mm foot
    /// rocked between touches).
    pub touch_proximal_torque_nm: f32,
    /// The closure to touch: largest torque on a distal joint, N m (half the proximal's, as
    /// the full drive's 0.9 to 1.8).
    pub touch_distal_torque_nm: f32,
    /// The closure to touch: closing speed of the proximal joint, rad/s (slower than the full
    /// closure's, so that a link reaching the object stops within a step or two: at 0.8 rad/s
    /// and 2 ms a fingertip 150 mm out moves 0.24 mm a step).
    pub touch_closing_speed_rad_s: f32,
    /// Mass of each finger link, kg (GraspIt!'s BarrettBH8_280_Tactile: 100 g).
    pub link_mass_kg: f32,
    /// Rotational inertia added to each finger link for its motor and gears seen through the
    /// reduction ("armature"), kg mm^2 (1e-3 kg m^2). Without it a 100 g link cannot build its
    /// stall torque within a substep.
    pub link_armature_kg_mm2: f32,
    /// Coulomb friction between the rubber links and the object (as the quasi-static
    /// analysis's default).
    pub hand_friction: f32,
    /// Friction between the object and the table.
    pub table_friction: f32,
    /// Speed of the guarded approach, mm/s.
    pub approach_speed_mm_s: f32,
    /// A joint whose angle moved less than this over `stall_window_s` is blocked, deg.
    pub stall_progress_deg: f32,
    /// The window over which a joint's progress is judged, s (the instantaneous speed jitters
    /// with the contacts).
    pub stall_window_s: f32,
    /// The closure gives up after this long, s.
    pub max_closure_s: f32,
    /// Time the object is left to settle on the table before anything touches it, and after
    /// the hand opens, s.
    pub settle_s: f32,
    /// The lift raises the palm this far, mm (the paper: 100 mm).
    pub lift_mm: f32,
    /// Speed of the lift, mm/s.
    pub lift_speed_mm_s: f32,
    /// The shake turns the wrist about the approach axis to +this and -this, deg (the paper:
    /// 60).
    pub shake_deg: f32,
    /// Wrist speed during the shake, deg/s.
    pub shake_speed_deg_s: f32,
    /// Times the wrist goes to +shake_deg and -shake_deg.
    pub shake_cycles: u32,
}

impl Default for DynamicsSettings {
    fn default() -> Self {
        DynamicsSettings {
            dt_s: 0.002,
            solver_iterations: 8,
            proximal_torque_nm: 1.8,
            distal_torque_nm: 0.9,
            hold_torque_nm: 10.0,
            closing_speed_rad_s: 1.5,
            touch_proximal_torque_nm: 0.03,
            touch_distal_torque_nm: 0.015,
            touch_closing_speed_rad_s: 0.8,
            link_mass_kg: 0.1,
            link_armature_kg_mm2: 1000.0,
            hand_friction: 0.5,
            table_friction: 0.5,
            approach_speed_mm_s: 200.0,
            stall_progress_deg: 0.2,
            stall_window_s: 0.05,
            max_closure_s: 3.0,
            settle_s: 0.2,
            lift_mm: 100.0,
            lift_speed_mm_s: 100.0,
            shake_deg: 60.0,
            shake_speed_deg_s: 120.0,
            shake_cycles: 2,
        }
    }
}

/// How much the object may move in the hand and still count as held firmly (the paper's
/// score 1), and what counts as dropped.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ScoreThresholds {
    /// Largest displacement of the object in the palm frame for a score of 1, mm.
    pub held_max_displacement_mm: f32,
    /// Largest rotation of the object in the palm frame for a score of 1, deg.
    pub held_max_rotation_deg: f32,
    /// The object has left the hand once it moved this far from where the closure left it,
    /// or touched no link for `lost_contact_s`, mm.
    pub dropped_displacement_mm: f32,
    /// ... or touched no link for this long, s.
    pub lost_contact_s: f32,
}

impl Default for ScoreThresholds {
    fn default() -> Self {
        ScoreThresholds {
            held_max_displacement_mm: 5.0,
            held_max_rotation_deg: 5.0,
            dropped_displacement_mm: 50.0,
            lost_contact_s: 0.1,
        }
    }
}

impl DynamicsSettings {
    /// Checks every figure against the range where the simulation means something.
    pub fn validate(&self) -> Result<(), BadSetting> {
        within(
            "dt_s",
            self.dt_s as f64,
            1e-5,
            0.01,
            "a time step of 0.01 ms to 10 ms",
        )?;
        within(
            "solver_iterations",
            self.solver_iterations as f64,
            1.0,
            64.0,
            "1 to 64",
        )?;
        for (field, v) in [
            ("proximal_torque_nm", self.proximal_torque_nm),
            ("distal_torque_nm", self.distal_torque_nm),
            ("hold_torque_nm", self.hold_torque_nm),
        ] {
            within(field, v as f64, 0.01, 100.0, "a torque of 0.01 to 100 N m")?;
        }
        for (field, v) in [
            ("touch_proximal_torque_nm", self.touch_proximal_torque_nm),
            ("touch_distal_torque_nm", self.touch_distal_torque_nm),
        ] {
            within(field, v as f64, 0.001, 10.0, "a torque of 0.001 to 10 N m")?;
        }
        within(
            "touch_closing_speed_rad_s",
            self.touch_closing_speed_rad_s as f64,
            0.01,
            20.0,
            "0.01 to 20 rad/s",
        )?;
        within(
            "closing_speed_rad_s",
            self.closing_speed_rad_s as f64,
            0.01,
            20.0,
            "0.01 to 20 rad/s",
        )?;
        within(
            "link_mass_kg",
            self.link_mass_kg as f64,
            0.001,
            10.0,
            "1 g to 10 kg",
        )?;
        within(
            "link_armature_kg_mm2",
            self.link_armature_kg_mm2 as f64,
            0.0,
            1e6,
            "0 to 1e6 kg mm^2",
        )?;
        within(
            "hand_friction",
            self.hand_friction as f64,
            0.0,
            5.0,
            "a friction coefficient of 0 to 5",
        )?;
        within(
            "table_friction",
            self.table_friction as f64,
            0.0,
            5.0,
            "a friction coefficient of 0 to 5",
        )?;
        within(
            "approach_speed_mm_s",
            self.approach_speed_mm_s as f64,
            1.0,
            2000.0,
            "1 to 2000 mm/s",
        )?;
        within(
            "stall_progress_deg",
            self.stall_progress_deg as f64,
            1e-3,
            10.0,
            "0.001 to 10 deg",
        )?;
        within(
            "stall_window_s",
            self.stall_window_s as f64,
            self.dt_s as f64 * 2.0,
            1.0,
            "at least two steps, at most 1 s",
        )?;
        within(
            "max_closure_s",
            self.max_closure_s as f64,
            0.1,
            60.0,
            "0.1 to 60 s",
        )?;
        within("settle_s", self.settle_s as f64, 0.0, 10.0, "0 to 10 s")?;
        within("lift_mm", self.lift_mm as f64, 1.0, 1000.0, "1 to 1000 mm")?;
        within(
            "lift_speed_mm_s",
            self.lift_speed_mm_s as f64,
            1.0,
            2000.0,
            "1 to 2000 mm/s",
        )?;
        within(
            "shake_deg",
            self.shake_deg as f64,
            0.0,
            180.0,
            "0 to 180 deg",
        )?;
        within(
            "shake_speed_deg_s",
            self.shake_speed_deg_s as f64,
            1.0,
            3600.0,
            "1 to 3600 deg/s",
        )?;
        within(
            "shake_cycles",
            self.shake_cycles as f64,
            0.0,
            100.0,
            "0 to 100",
        )?;
        Ok(())
    }
}

impl ScoreThresholds {
    pub fn validate(&self) -> Result<(), BadSetting> {
        within(
            "held_max_displacement_mm",
            self.held_max_displacement_mm as f64,
            0.0,
            1000.0,
            "0 to 1000 mm",
        )?;
        within(
            "held_max_rotation_deg",
            self.held_max_rotation_deg as f64,
            0.0,
            180.0,
            "0 to 180 deg",
        )?;
        within(
            "dropped_displacement_mm",
            self.dropped_displacement_mm as f64,
            self.held_max_displacement_mm as f64,
            10000.0,
            "at least held_max_displacement_mm",
        )?;
        within(
            "lost_contact_s",
            self.lost_contact_s as f64,
            0.0,
            10.0,
            "0 to 10 s",
        )?;
        Ok(())
    }
}
