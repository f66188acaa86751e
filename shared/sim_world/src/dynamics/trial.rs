//! The trial's motions in the dynamic world, and the measured outcome.
//!
//! - Guarded approach: the open hand is put `backoff` behind its goal (the arm moving through
//!   free space is not simulated) and the palm then moves along its normal at
//!   `approach_speed_mm_s`, each step no farther than its clearance to the object as it
//!   stands now (and the table), so it stops touching, not pushing.
//! - Closure to touch (`close_to_touch`): every finger closes slowly with a light torque and
//!   each link stops once the object lies within the tactile cells' reach (or the light drive
//!   stalls), so the object is felt where it stands; the tactile frame is read then. How far
//!   the object moved in the world meanwhile is measured (`ClosureMotion`).
//! - Opening (before an adjustment): the fingers open while the palm backs off, and the
//!   object is left to settle.
//! - Squeeze, lift and shake (`squeeze_lift_and_shake`): the fingers close on at the full
//!   drive torque from where they touched, the palm rises `lift_mm`, then the wrist turns
//!   about the approach axis to +`shake_deg` and -`shake_deg`, `shake_cycles` times, and back.
//!   The object's pose in the palm frame is tracked from the start of the squeeze; it is
//!   dropped once it touches the table again after leaving it, touches no link for
//!   `lost_contact_s`, or moves farther than `dropped_displacement_mm` in the hand.
//! - The paper's score: 0 dropped; 0.5 held, but the object moved more than the thresholds
//!   during the last closure to touch (in the world), the squeeze, the lift or the shake (in
//!   the hand); 1 otherwise. `moved_during` names the first phase where it did.

use super::bodies::Physics;
use super::fingers::{Closing, DrivePhase, FingerDrive};
use super::{DynamicsSettings, ScoreThresholds};
use crate::execute::{GraspOutcome, WorldSettings};
use crate::PoseError;
use grasp_quality::GraspAnalysis;
use hand::Finger;
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::Serialize;
use std::sync::Arc;
use world::closure::{FingerStop, HandSimulator, MotionError};
use world::scene::Scene;
use world::Object;

/// A phase of the grasp's end: where the object moved too much, or fell (only in the lift or
/// the shake).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// The closure to touch (the object on the table, measured in the world).
    Closure,
    /// The full-torque squeeze (measured in the hand, as from here on).
    Squeeze,
    Lift,
    Shake,
}

/// How far a closure moved the object in the world: the displacement of its origin and its turn,
/// from where it stood when the closure began to where the closure left it.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ClosureMotion {
    pub push_mm: f32,
    pub turn_deg: f32,
}

impl ClosureMotion {
    fn exceeds(&self, thresholds: &ScoreThresholds) -> bool {
        self.push_mm > thresholds.held_max_displacement_mm
            || self.turn_deg > thresholds.held_max_rotation_deg
    }
}

/// What the squeeze, the lift and the shake did to the object.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct DynamicOutcome {
    /// The paper's score: 1 held, moving at most the thresholds; 0.5 held to the end but
    /// moved more (during the last closure, the squeeze, the lift or the shake); 0 dropped.
    pub score: f32,
    pub lifted: bool,
    pub held_through_shake: bool,
    /// Largest displacement of the object's centre of mass in the palm frame from the start
    /// of the squeeze to the end of the shake, mm.
    pub max_displacement_mm: f32,
    /// Largest rotation of the object in the palm frame over the same time, deg.
    pub max_rotation_deg: f32,
    /// How far the last closure to touch moved the object (zero when no closure preceded).
    pub closure: ClosureMotion,
    /// The first phase in which the object moved more than the thresholds, if it did.
    pub moved_during: Option<Phase>,
    /// Where it fell, if it did (`Lift` or `Shake`).
    pub dropped_at: Option<Phase>,
}

/// One trial's world in rapier: the object on the table, the hand, and the simulated time.
#[derive(Debug)]
pub struct DynamicWorld {
    physics: Physics,
    object: Arc<Object>,
    table_blocks_hand: bool,
    pub settings: DynamicsSettings,
    pub world_settings: WorldSettings,
    simulator: HandSimulator,
    fingers: [FingerDrive; 3],
    spread: f32,
    /// How far the last closure to touch moved the object.
    last_closure: Option<ClosureMotion>,
    /// Simulated time, s.
    time_s: f32,
    steps: u64,
}

impl DynamicWorld {
    /// The object at its nominal pose (the world origin) shifted by `pose_error`, left to
    /// settle on the table; the hand parked far above.
    pub fn new(
        object: Arc<Object>,
        pose_error: PoseError,
        table_blocks_hand: bool,
        world_settings: WorldSettings,
        settings: DynamicsSettings,
    ) -> Self {
        let pose = pose_error.apply_to(&Isometry3::identity());
        let physics = Physics::new(&object, &pose, table_blocks_hand, &settings);
        let fingers = Finger::ALL.map(|f| FingerDrive::new(f, &physics));
        let mut world = DynamicWorld {
            physics,
            object,
            table_blocks_hand,
            settings,
            simulator: HandSimulator::new(world_settings.closure),
            world_settings,
            fingers,
            spread: 0.0,
            last_closure: None,
            time_s: 0.0,
            steps: 0,
        };
        for f in 0..3 {
            world.fingers[f].open(&mut world.physics, &settings);
        }
        world.run_for(settings.settle_s);
        world
    }

    /// Simulated time so far, s, and steps taken.
    pub fn elapsed(&self) -> (f32, u64) {
        (self.time_s, self.steps)
    }

    /// The object's pose now (world).
    pub fn object_pose(&self) -> Isometry3<f32> {
        self.physics.object_pose()
    }

    /// The palm's pose now (world).
    pub fn hand_pose(&self) -> Isometry3<f32> {
        self.physics.palm_pose()
    }

    /// The scene as it stands now: the object where the physics put it.
    pub fn scene(&self) -> Scene {
        Scene::new(
            Arc::clone(&self.object),
            self.object_pose(),
            self.table_blocks_hand,
        )
    }

    fn step(&mut self) -> bool {
        let mut done = true;
        for f in 0..3 {
            done &= self.fingers[f].update(self.time_s, &mut self.physics, &self.settings);
        }
        self.physics.step();
        self.time_s += self.settings.dt_s;
        self.steps += 1;
        done
    }

    fn steps_for(&self, seconds: f32) -> usize {
        (seconds / self.settings.dt_s).ceil().max(0.0) as usize
    }

    fn run_for(&mut self, seconds: f32) {
        for _ in 0..self.steps_for(seconds) {
            self.step();
        }
    }

    /// Opens the fingers while the palm backs off along its normal, then lets the object
    /// settle.
    fn open_and_back_off(&mut self) {
        for f in 0..3 {
            self.fingers[f].open(&mut self.physics, &self.settings);
        }
        let start = self.hand_pose();
        let backoff_mm = 30.0;
        let n = self.steps_for(backoff_mm / self.settings.approach_speed_mm_s);
        for k in 1..=n {
            let along = -backoff_mm * k as f32 / n as f32;
            self.physics
                .move_palm(&(start * Translation3::new(0.0, 0.0, along)));
            self.step();
        }
        self.run_for(self.settings.settle_s);
    }

    /// The guarded approach to `goal` (world) with the fingers open at `spread`, from
    /// `backoff_mm` behind it; the hand opens and backs off first if it holds anything.
    /// Returns where the palm stopped.
    pub fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<Isometry3<f32>, MotionError> {
        if self.fingers.iter().any(|f| f.phase != DrivePhase::Open)
            || self.physics.hand_touches_object()
        {
            self.open_and_back_off();
        }
        let tolerance = self.world_settings.closure.contact_tolerance_mm;
        let at = |travelled: f32| goal * Translation3::new(0.0, 0.0, travelled - backoff_mm);
        let scene = self.scene();
        if self.simulator.open_hand_clearance(&scene, &at(0.0), spread) <= tolerance {
            return Err(MotionError::ApproachStartBlocked { backoff_mm });
        }
        self.spread = spread;
        self.physics.place_hand(&at(0.0), spread);
        let max_step = self.settings.approach_speed_mm_s * self.settings.dt_s;
        let mut travelled = 0.0;
        // The approach cannot take more steps than at full speed plus a margin for the slow
        // steps near contact.
        let budget = (backoff_mm / max_step).ceil() as usize + 200;
        for _ in 0..budget {
            if travelled >= backoff_mm {
                break;
            }
            let clearance =
                self.simulator
                    .open_hand_clearance(&self.scene(), &at(travelled), spread);
            if clearance <= tolerance {
                break;
            }
            travelled = (travelled + (clearance - tolerance / 2.0).min(max_step)).min(backoff_mm);
            self.physics.move_palm(&at(travelled));
            self.step();
        }
        Ok(at(travelled))
    }

    /// Closes every finger the way `closing` says until all have stopped (or
    /// `max_closure_s` passed), calling `each_step` after every step.
    fn run_closure(&mut self, closing: Closing, mut each_step: impl FnMut(&Self)) {
        for f in 0..3 {
            self.fingers[f].close(&mut self.physics, &self.settings, closing);
        }
        for _ in 0..self.steps_for(self.settings.max_closure_s) {
            let done = self.step();
            each_step(self);
            if done {
                break;
            }
        }
    }

    /// The closure to touch: the fingers close slowly with a light torque
    /// (`touch_proximal_torque_nm`) and each link stops where the object comes within the
    /// tactile cells' reach, so that the object is felt where it stands, not pushed. Reads the
    /// pads, and measures how far the object moved in the world (`last_closure_motion`).
    pub fn close_to_touch(&mut self) -> GraspOutcome {
        let full = self.settings;
        self.settings.proximal_torque_nm = full.touch_proximal_torque_nm;
        self.settings.distal_torque_nm = full.touch_distal_torque_nm;
        self.settings.closing_speed_rad_s = full.touch_closing_speed_rad_s;
        let start = self.object_pose();
        let within_mm = self.world_settings.tactile.active_distance_mm;
        self.run_closure(Closing::ToTouch { within_mm }, |_| {});
        // The object's pose where the closure left it against where it stood (its origin on
        // the table, as the pose error is given, and its orientation): a tall object on a
        // small foot jitters by a degree or two while touched, which a maximum over the steps,
        // or its high centre of mass, would count as a push.
        let now = self.object_pose();
        let motion = ClosureMotion {
            push_mm: (now.translation.vector - start.translation.vector).norm(),
            turn_deg: self.turn_deg(&start.rotation, &now.rotation),
        };
        self.settings = full;
        self.last_closure = Some(motion);
        self.outcome()
    }

    /// How far the last closure to touch moved the object in the world (None before any).
    pub fn last_closure_motion(&self) -> Option<ClosureMotion> {
        self.last_closure
    }

    /// What the hand feels now: joints, finger stops, the tactile reading.
    pub fn outcome(&self) -> GraspOutcome {
        let hand_pose = self.hand_pose();
        let joints = self.physics.joints(self.spread);
        let finger_stops: [FingerStop; 3] = [0, 1, 2].map(|f| self.fingers[f].stop);
        let tactile = crate::sensing::read_tactile(
            &self.simulator,
            &self.scene(),
            &hand_pose,
            &joints,
            &self.world_settings.tactile,
        );
        GraspOutcome {
            hand_pose,
            joints,
            finger_stops,
            tactile,
        }
    }

    /// The quasi-static analysis of a grasp, with the object where it is now (the truth).
    pub fn analyse(&self, outcome: &GraspOutcome) -> GraspAnalysis {
        crate::execute::analyse_in_scene(
            &self.simulator,
            &self.scene(),
            &outcome.hand_pose,
            &outcome.joints,
            &self.world_settings.quality,
        )
    }

    /// How far the object turned from `from` to `to`, deg; for a body of revolution, only
    /// how far its axis tipped (a spin about the axis leaves it where it was: fingertips
    /// sliding round a cylinder spin it by a few degrees).
    fn turn_deg(&self, from: &UnitQuaternion<f32>, to: &UnitQuaternion<f32>) -> f32 {
        let angle = if self.object.symmetric_about_vertical {
            let axis = Vector3::z_axis();
            (from * axis).angle(&(to * axis))
        } else {
            to.angle_to(from)
        };
        angle.to_degrees()
    }

    /// The object's centre of mass and orientation in the palm frame.
    fn object_in_palm(&self) -> (Point3<f32>, UnitQuaternion<f32>) {
        let rel = self.hand_pose().inverse() * self.object_pose();
        (rel * self.object.centre_of_mass, rel.rotation)
    }

    /// Squeezes at the full drive torque from where the fingers touched, lifts and shakes,
    /// and measures what happened to the object (with the last closure's motion, the paper's
    /// score).
    pub fn squeeze_lift_and_shake(&mut self, thresholds: &ScoreThresholds) -> DynamicOutcome {
        let closure = self.last_closure.unwrap_or_default();
        let mut track = Tracker::new(self.object_in_palm());
        if closure.exceeds(thresholds) {
            track.moved_during = Some(Phase::Closure);
        }
        // The object still stands on the table: only its motion counts here, not a drop.
        let mut squeezed = Vec::new();
        self.run_closure(Closing::Squeeze, |w| squeezed.push(track.offset(w)));
        for at in squeezed {
            track.record_motion(at, Phase::Squeeze, thresholds);
        }
        let s = self.settings;
        let start = self.hand_pose();
        let lift_steps = self.steps_for(s.lift_mm / s.lift_speed_mm_s);
        let mut dropped = None;
        for k in 1..=lift_steps {
            let up = s.lift_mm * k as f32 / lift_steps as f32;
            self.physics
                .move_palm(&(Translation3::new(0.0, 0.0, up) * start));
            self.step();
            if track.update(self, Phase::Lift, thresholds) {
                dropped = Some(Phase::Lift);
                break;
            }
        }
        // Still on the table at the top of the lift: it did not come up with the hand.
        if dropped.is_none() && self.physics.object_touches_table() {
            dropped = Some(Phase::Lift);
        }
        if dropped.is_none() {
            let lifted = self.hand_pose();
            let wrist = |deg: f32| {
                lifted * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), deg.to_radians())
            };
            let mut angle = 0.0f32;
            let mut targets = Vec::new();
            for _ in 0..s.shake_cycles {
                targets.extend([s.shake_deg, -s.shake_deg]);
            }
            targets.push(0.0);
            let per_step = s.shake_speed_deg_s * s.dt_s;
            'shake: for target in targets {
                while (target - angle).abs() > 1e-4 {
                    angle += (target - angle).clamp(-per_step, per_step);
                    self.physics.move_palm(&wrist(angle));
                    self.step();
                    if track.update(self, Phase::Shake, thresholds) {
                        dropped = Some(Phase::Shake);
                        break 'shake;
                    }
                }
            }
        }
        let lifted = dropped != Some(Phase::Lift);
        let held = dropped.is_none();
        DynamicOutcome {
            score: match (held, track.moved_during.is_some()) {
                (false, _) => 0.0,
                (true, true) => 0.5,
                (true, false) => 1.0,
            },
            lifted,
            held_through_shake: held,
            max_displacement_mm: track.max_displacement_mm,
            max_rotation_deg: track.max_rotation_deg,
            closure,
            moved_during: track.moved_during,
            dropped_at: dropped,
        }
    }
}

/// The object in the hand, from the start of the squeeze on.
struct Tracker {
    start: (Point3<f32>, UnitQuaternion<f32>),
    max_displacement_mm: f32,
    max_rotation_deg: f32,
    /// The first phase in which it moved more than the thresholds.
    moved_during: Option<Phase>,
    /// It has been off the table for `lost_contact_s` since the lift began (a squeezed object
    /// can leave the table for a step or two before the lift: that is not leaving it).
    left_table: bool,
    /// Time off the table so far, s.
    off_table_s: f32,
    /// Time without any link touching it, s.
    untouched_s: f32,
}

impl Tracker {
    fn new(start: (Point3<f32>, UnitQuaternion<f32>)) -> Self {
        Tracker {
            start,
            max_displacement_mm: 0.0,
            max_rotation_deg: 0.0,
            moved_during: None,
            left_table: false,
            off_table_s: 0.0,
            untouched_s: 0.0,
        }
    }

    /// How far the object is in the palm from where it started: its centre of mass, mm, and
    /// its turn, deg.
    fn offset(&self, world: &DynamicWorld) -> (f32, f32) {
        let (com, rotation) = world.object_in_palm();
        (
            (com - self.start.0).norm(),
            world.turn_deg(&self.start.1, &rotation),
        )
    }

    /// Records how far the object is in the palm during `phase`; returns how far it is from
    /// where it started, mm.
    fn record_motion(
        &mut self,
        (moved, turned): (f32, f32),
        phase: Phase,
        thresholds: &ScoreThresholds,
    ) -> f32 {
        self.max_displacement_mm = self.max_displacement_mm.max(moved);
        self.max_rotation_deg = self.max_rotation_deg.max(turned);
        if self.moved_during.is_none()
            && (self.max_displacement_mm > thresholds.held_max_displacement_mm
                || self.max_rotation_deg > thresholds.held_max_rotation_deg)
        {
            self.moved_during = Some(phase);
        }
        moved
    }

    /// Records a step of the lift or the shake; true when the object has been dropped.
    fn update(&mut self, world: &DynamicWorld, phase: Phase, thresholds: &ScoreThresholds) -> bool {
        let moved = self.record_motion(self.offset(world), phase, thresholds);
        let on_table = world.physics.object_touches_table();
        let back_on_table = self.left_table && on_table;
        self.off_table_s = if on_table {
            0.0
        } else {
            self.off_table_s + world.settings.dt_s
        };
        self.left_table |= self.off_table_s > thresholds.lost_contact_s;
        if world.physics.hand_touches_object() {
            self.untouched_s = 0.0;
        } else {
            self.untouched_s += world.settings.dt_s;
        }
        back_on_table
            || self.untouched_s > thresholds.lost_contact_s
            || moved > thresholds.dropped_displacement_mm
    }
}
