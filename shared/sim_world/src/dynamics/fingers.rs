//! One finger's drive, as the BH8-280's single motor and TorqueSwitch drive it: the proximal
//! joint closes with a bounded torque and the distal follows at 1/3 of it (the coupling is a
//! rigid linkage); when the proximal link is blocked the TorqueSwitch breaks away, the
//! proximal holds where it is (its worm gear cannot be turned back) and the distal closes on
//! alone with its own bounded torque; when the distal is blocked first, the finger stops.
//! A stopped finger holds: it keeps its drive torque on the object near where it stopped
//! and resists being pushed open up to `hold_torque_nm`.
//!
//! Blocking is judged from a joint's progress over a short window, not from its speed, which
//! jitters with the contacts.
//!
//! A closure is one of two kinds (`Closing`): *to touch*, where a link also stops as soon as
//! the object lies within the tactile cells' reach of it (a real Barrett stops its motor on
//! the pads' first reading), or the *squeeze*, which closes on from where the fingers stand
//! until the drive torque is blocked.

use super::bodies::Physics;
use super::{DynamicsSettings, N_M};
use hand::{barrett, Finger, LinkId};
use rapier3d::prelude::{ImpulseJointHandle, JointAxis, MotorModel};
use std::collections::VecDeque;
use world::closure::FingerStop;

/// A held joint pushes on with its drive torque when this far short of its hold angle, rad:
/// the hold is a spring that gives the drive torque at this offset.
const HOLD_PRELOAD_RAD: f32 = 0.02;
/// Gain of a velocity motor: high enough that the torque bound, not the gain, sets the torque.
const VELOCITY_GAIN: f32 = 1e7;
/// The distal lags its coupled angle by more than this when its link is blocked, rad.
const COUPLING_LAG_RAD: f32 = 0.02;
/// A closing joint pushed back open by more than this is blocked at once, rad (0.3 deg, half
/// a millimetre at the fingertip): the BH8's worm gear cannot be turned back, so what pushes
/// a closing finger open meets a stalled motor, not a yielding one.
const PUSHED_BACK_RAD: f32 = 0.005;

/// Where a finger is in its closure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DrivePhase {
    /// Held open (joints driven to 0).
    Open,
    /// Closing with the distal coupled to the proximal.
    Coupled,
    /// The proximal is blocked and held; the distal closes alone.
    Breakaway,
    /// Stopped: both joints hold.
    Holding,
}

/// What ends a closure besides a blocked drive.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Closing {
    /// Each link also stops when the object comes within this distance of it, mm (the
    /// tactile cells' reach): the object is felt, not pushed.
    ToTouch { within_mm: f32 },
    /// On from where the finger stands until its drive is blocked.
    Squeeze,
}

/// The drive of one finger.
#[derive(Clone, Debug)]
pub struct FingerDrive {
    pub finger: Finger,
    pub phase: DrivePhase,
    pub stop: FingerStop,
    closing: Closing,
    /// The distal's coupled angle never goes below this (its angle when this closure began:
    /// a squeeze after a touch must not open a distal that closed alone).
    distal_floor: f32,
    /// (time s, angle rad) of the joint being watched for blocking.
    window: VecDeque<(f32, f32)>,
    proximal: ImpulseJointHandle,
    distal: ImpulseJointHandle,
}

fn set_velocity(physics: &mut Physics, joint: ImpulseJointHandle, speed: f32, torque_nm: f32) {
    if let Some(j) = physics.world.impulse_joints.get_mut(joint, true) {
        j.data
            .set_motor_model(JointAxis::AngX, MotorModel::AccelerationBased)
            .set_motor_velocity(JointAxis::AngX, speed, VELOCITY_GAIN)
            .set_motor_max_force(JointAxis::AngX, torque_nm * N_M);
    }
}

/// A force-based spring at `angle`: `torque_nm` at `HOLD_PRELOAD_RAD` from it, at most
/// `max_nm`.
fn set_hold(
    physics: &mut Physics,
    joint: ImpulseJointHandle,
    angle: f32,
    torque_nm: f32,
    max_nm: f32,
) {
    if let Some(j) = physics.world.impulse_joints.get_mut(joint, true) {
        let stiffness = torque_nm.max(0.05) * N_M / HOLD_PRELOAD_RAD;
        j.data
            .set_motor_model(JointAxis::AngX, MotorModel::ForceBased)
            .set_motor_position(JointAxis::AngX, angle, stiffness, 0.05 * stiffness)
            .set_motor_max_force(JointAxis::AngX, max_nm * N_M);
    }
}

fn set_coupled(physics: &mut Physics, distal: ImpulseJointHandle, target: f32, max_nm: f32) {
    if let Some(j) = physics.world.impulse_joints.get_mut(distal, true) {
        // The linkage is rigid: pushed off its coupled angle by `PUSHED_BACK_RAD`, the distal
        // meets the whole hold torque, as a worm gear would. An acceleration-based motor
        // scales its torque by the link's small inertia, so the object pushed the fingertip
        // open while the proximal closed on (0.08 rad in a squeeze on the canteen, which
        // carried the object 5 mm in the palm); with the linkage rigid, 2.8 mm.
        let stiffness = max_nm * N_M / PUSHED_BACK_RAD;
        j.data
            .set_motor_model(JointAxis::AngX, MotorModel::ForceBased)
            .set_motor_position(JointAxis::AngX, target, stiffness, 0.05 * stiffness)
            .set_motor_max_force(JointAxis::AngX, max_nm * N_M);
    }
}

impl FingerDrive {
    pub fn new(finger: Finger, physics: &Physics) -> Self {
        FingerDrive {
            finger,
            phase: DrivePhase::Open,
            stop: FingerStop::Free,
            closing: Closing::Squeeze,
            distal_floor: 0.0,
            window: VecDeque::new(),
            proximal: physics.hand.proximal_joints[finger.index()],
            distal: physics.hand.distal_joints[finger.index()],
        }
    }

    /// Drives both joints open (to 0), stiffly.
    pub fn open(&mut self, physics: &mut Physics, settings: &DynamicsSettings) {
        self.phase = DrivePhase::Open;
        self.stop = FingerStop::Free;
        self.window.clear();
        for joint in [self.proximal, self.distal] {
            set_hold(
                physics,
                joint,
                0.0,
                settings.hold_torque_nm,
                settings.hold_torque_nm,
            );
        }
    }

    /// Starts closing from where the finger stands.
    pub fn close(&mut self, physics: &mut Physics, settings: &DynamicsSettings, closing: Closing) {
        self.phase = DrivePhase::Coupled;
        self.closing = closing;
        self.window.clear();
        self.distal_floor = physics.joint_angle(self.distal);
        set_velocity(
            physics,
            self.proximal,
            settings.closing_speed_rad_s,
            settings.proximal_torque_nm,
        );
        let p = physics.joint_angle(self.proximal);
        set_coupled(
            physics,
            self.distal,
            (p * barrett::DISTAL_COUPLING).max(self.distal_floor),
            settings.hold_torque_nm,
        );
    }

    /// Whether this closure stops at touch and `link` is within reach of the object.
    fn touched(&self, physics: &Physics, link: LinkId) -> bool {
        match self.closing {
            Closing::ToTouch { within_mm } => physics.link_within_mm(link, within_mm),
            Closing::Squeeze => false,
        }
    }

    /// Whether the watched joint advanced less than the stall threshold over the window, or
    /// is being pushed back open.
    fn blocked(&mut self, t: f32, angle: f32, settings: &DynamicsSettings) -> bool {
        let furthest = self.window.iter().map(|w| w.1).fold(angle, f32::max);
        if furthest - angle > PUSHED_BACK_RAD {
            return true;
        }
        self.window.push_back((t, angle));
        while self
            .window
            .front()
            .is_some_and(|(t0, _)| t - t0 > settings.stall_window_s)
        {
            self.window.pop_front();
        }
        let Some(&(t0, a0)) = self.window.front() else {
            return false;
        };
        t - t0 >= settings.stall_window_s * 0.9
            && angle - a0 < settings.stall_progress_deg.to_radians()
    }

    /// One control step at time `t`, s, before the physics step. Returns whether the finger is
    /// done closing.
    pub fn update(&mut self, t: f32, physics: &mut Physics, settings: &DynamicsSettings) -> bool {
        let p = physics.joint_angle(self.proximal);
        let d = physics.joint_angle(self.distal);
        match self.phase {
            DrivePhase::Open | DrivePhase::Holding => true,
            DrivePhase::Coupled => {
                let coupled = (p * barrett::DISTAL_COUPLING)
                    .max(self.distal_floor)
                    .min(barrett::DISTAL_RANGE.1);
                set_coupled(physics, self.distal, coupled, settings.hold_torque_nm);
                let tip_touched = self.touched(physics, LinkId::Distal(self.finger));
                let proximal_touched = self.touched(physics, LinkId::Proximal(self.finger));
                if !tip_touched && !proximal_touched && !self.blocked(t, p, settings) {
                    return false;
                }
                self.window.clear();
                if tip_touched || (!proximal_touched && coupled - d > COUPLING_LAG_RAD) {
                    // The distal link is blocked: the finger stops, pushing with its motor.
                    self.stop = FingerStop::TipOnly;
                    self.hold(physics, settings, p, settings.proximal_torque_nm, d);
                    return true;
                }
                // TorqueSwitch: the proximal holds, the distal closes on alone.
                self.phase = DrivePhase::Breakaway;
                set_hold(
                    physics,
                    self.proximal,
                    p,
                    settings.proximal_torque_nm,
                    settings.hold_torque_nm,
                );
                set_velocity(
                    physics,
                    self.distal,
                    settings.closing_speed_rad_s,
                    settings.distal_torque_nm,
                );
                false
            }
            DrivePhase::Breakaway => {
                let at_limit = d >= barrett::DISTAL_RANGE.1 - 1e-3;
                let tip_touched = self.touched(physics, LinkId::Distal(self.finger));
                if !at_limit && !tip_touched && !self.blocked(t, d, settings) {
                    return false;
                }
                let touches = |l| physics.link_touches_object(l);
                self.stop = match (
                    touches(LinkId::Distal(self.finger)),
                    touches(LinkId::Proximal(self.finger)),
                ) {
                    (true, _) => FingerStop::Wrapped,
                    (false, true) => FingerStop::ProximalOnly,
                    (false, false) => FingerStop::Free,
                };
                // The broken-away proximal only holds (no drive torque through the clutch).
                self.hold(physics, settings, p, 0.0, d);
                true
            }
        }
    }

    /// Both joints hold where they are, pushing on with `proximal_nm` and the distal drive.
    fn hold(
        &mut self,
        physics: &mut Physics,
        settings: &DynamicsSettings,
        p: f32,
        proximal_nm: f32,
        d: f32,
    ) {
        self.phase = DrivePhase::Holding;
        // The worm gear holds: a stiff spring that gives the whole hold torque once pushed
        // back `PUSHED_BACK_RAD`. A finger stopped at touch stays where it touched (the motor
        // stopped); after a squeeze it presses on with its drive torque where it stopped.
        let stiffness = settings.hold_torque_nm / PUSHED_BACK_RAD;
        let pressing = self.closing == Closing::Squeeze;
        let lead = |nm: f32| if pressing { nm / stiffness } else { 0.0 };
        set_hold(
            physics,
            self.proximal,
            p + lead(proximal_nm),
            stiffness * HOLD_PRELOAD_RAD,
            settings.hold_torque_nm,
        );
        set_hold(
            physics,
            self.distal,
            (d + lead(settings.distal_torque_nm)).min(barrett::DISTAL_RANGE.1),
            stiffness * HOLD_PRELOAD_RAD,
            settings.hold_torque_nm,
        );
    }
}
