//! Guarded motions of the simulated hand: the approach along the palm normal, and the
//! finger closure with the BH8-280's TorqueSwitch.
//!
//! Both use conservative advancement: from a clearance `d` and a bound `v` on how fast any
//! point of the moving links travels per unit of motion, a step of `d / v` cannot pass
//! through anything. Steps shrink as the links near the object, so a closure costs a few
//! dozen distance queries, not hundreds of small steps. When a step would be shorter than
//! `min_step_deg`, the full minimum step is taken and, if it overlaps, bisected back to the
//! last free angle, so a closure ends touching (within `contact_tolerance_mm`) and never
//! inside the object.

use crate::scene::Scene;
use hand::barrett;
use hand::kinematics::{distal_frame, proximal_frame};
use hand::{Finger, HandJoints, LinkCollider, LinkId};
use nalgebra::{Isometry3, Translation3};
use serde::{Deserialize, Serialize};

/// Parameters of the guarded motions.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ClosureSettings {
    /// A link is in contact when its clearance is at most this, mm.
    pub contact_tolerance_mm: f32,
    /// Smallest joint step, degrees (at 150 mm from the axis, 0.25 deg is 0.65 mm).
    pub min_step_deg: f32,
    /// The first approach starts this far behind the goal along the palm normal, mm.
    pub approach_backoff_mm: f32,
    /// After an adjustment the hand moves to this far from the new goal, with the goal's
    /// orientation, then approaches guarded (the paper: 50 mm).
    pub adjustment_backoff_mm: f32,
    /// Bisection steps when a minimum step overlaps.
    pub bisection_steps: u32,
}

impl Default for ClosureSettings {
    fn default() -> Self {
        ClosureSettings {
            contact_tolerance_mm: 0.1,
            min_step_deg: 0.25,
            approach_backoff_mm: 120.0,
            adjustment_backoff_mm: 50.0,
            bisection_steps: 12,
        }
    }
}

/// A guarded motion that cannot start.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MotionError {
    #[error("the hand already touches the object or the table {backoff_mm} mm before its goal pose; the approach cannot start")]
    ApproachStartBlocked { backoff_mm: f32 },
}

/// How a finger ended its closure.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FingerStop {
    /// Both links blocked (proximal first, then the distal after breakaway).
    Wrapped,
    /// The distal link was blocked first; the proximal stops with it.
    TipOnly,
    /// The proximal link was blocked and the distal reached its limit without contact.
    ProximalOnly,
    /// Reached the joint limit without touching anything.
    Free,
}

/// The hand's links as they move: colliders plus speed bounds.
#[derive(Clone, Debug)]
pub struct HandSimulator {
    pub colliders: Vec<LinkCollider>,
    pub settings: ClosureSettings,
    /// Bound on point speed of the proximal link per radian of its joint, mm/rad.
    proximal_speed: f32,
    /// Bound on point speed of the distal link per radian of the proximal joint while the
    /// distal joint follows at 1/3, mm/rad.
    coupled_distal_speed: f32,
    /// Bound on point speed of the distal link per radian of its own joint, mm/rad.
    distal_speed: f32,
}

impl HandSimulator {
    pub fn new(settings: ClosureSettings) -> Self {
        let colliders = hand::hand_colliders();
        let proximal = colliders[LinkId::Proximal(Finger::F1).index()].max_radius();
        let distal = colliders[LinkId::Distal(Finger::F1).index()].max_radius();
        HandSimulator {
            proximal_speed: proximal,
            coupled_distal_speed: barrett::PROXIMAL_LENGTH_MM
                + distal
                + barrett::DISTAL_COUPLING * distal,
            distal_speed: distal,
            colliders,
            settings,
        }
    }

    fn collider(&self, link: LinkId) -> &LinkCollider {
        &self.colliders[link.index()]
    }

    /// Clearance of one link (pose in the hand frame) for a hand pose in the world.
    pub fn link_clearance(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        link: LinkId,
        link_in_hand: &Isometry3<f32>,
    ) -> f32 {
        let c = self.collider(link);
        scene.clearance(c.shape.as_ref(), &c.shape_pose(&(hand_pose * link_in_hand)))
    }

    /// Smallest clearance of all links of an open hand.
    pub fn open_hand_clearance(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        spread: f32,
    ) -> f32 {
        let poses = hand::kinematics::link_poses(&HandJoints::open(spread));
        LinkId::ALL
            .iter()
            .map(|&l| self.link_clearance(scene, hand_pose, l, &poses[l.index()]))
            .fold(f32::INFINITY, f32::min)
    }

    /// Moves the open hand along its palm normal towards `goal`, from `approach_backoff_mm`
    /// behind it, until a link touches something or the goal is reached. Returns the pose
    /// where it stopped.
    pub fn guarded_approach(
        &self,
        scene: &Scene,
        goal: &Isometry3<f32>,
        spread: f32,
    ) -> Result<Isometry3<f32>, MotionError> {
        self.guarded_approach_from(scene, goal, spread, self.settings.approach_backoff_mm)
    }

    /// The guarded approach from `backoff` mm behind the goal.
    pub fn guarded_approach_from(
        &self,
        scene: &Scene,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff: f32,
    ) -> Result<Isometry3<f32>, MotionError> {
        let tolerance = self.settings.contact_tolerance_mm;
        let at = |travelled: f32| goal * Translation3::new(0.0, 0.0, travelled - backoff);
        if self.open_hand_clearance(scene, &at(0.0), spread) <= tolerance {
            return Err(MotionError::ApproachStartBlocked {
                backoff_mm: backoff,
            });
        }
        let mut travelled = 0.0;
        while travelled < backoff {
            let clearance = self.open_hand_clearance(scene, &at(travelled), spread);
            if clearance <= tolerance {
                break;
            }
            // Pure translation: every point moves 1 mm per mm, so the clearance is a safe step.
            travelled = (travelled + clearance - tolerance / 2.0).min(backoff);
        }
        Ok(at(travelled))
    }

    /// Closes every finger from open (at `spread`) until blocked, with the TorqueSwitch:
    /// proximal and distal move together (distal = proximal / 3) until a link is blocked; a
    /// blocked proximal lets the distal close on alone; a blocked distal stops the finger.
    pub fn close(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        spread: f32,
    ) -> (HandJoints, [FingerStop; 3]) {
        let mut joints = HandJoints::open(spread);
        let mut stops = [FingerStop::Free; 3];
        for finger in Finger::ALL {
            let (proximal, distal, stop) = self.close_finger(scene, hand_pose, finger, spread);
            joints.proximal[finger.index()] = proximal;
            joints.distal[finger.index()] = distal;
            stops[finger.index()] = stop;
        }
        (joints, stops)
    }

    fn close_finger(
        &self,
        scene: &Scene,
        hand_pose: &Isometry3<f32>,
        finger: Finger,
        spread: f32,
    ) -> (f32, f32, FingerStop) {
        let prox = LinkId::Proximal(finger);
        let dist = LinkId::Distal(finger);
        let coupled = |p: f32| (p * barrett::DISTAL_COUPLING).min(barrett::DISTAL_RANGE.1);
        let clearances = |p: f32, d: f32| {
            (
                self.link_clearance(scene, hand_pose, prox, &proximal_frame(finger, spread, p)),
                self.link_clearance(scene, hand_pose, dist, &distal_frame(finger, spread, p, d)),
            )
        };
        // Phase 1: both links move with the proximal joint.
        let speed = self.proximal_speed.max(self.coupled_distal_speed);
        let (p_end, (cp, cd)) = self.advance(barrett::PROXIMAL_RANGE.1, speed, |p| {
            clearances(p, coupled(p))
        });
        let tolerance = self.settings.contact_tolerance_mm;
        let d_start = coupled(p_end);
        if cd <= tolerance {
            return (p_end, d_start, FingerStop::TipOnly);
        }
        if cp > tolerance {
            return (p_end, d_start, FingerStop::Free);
        }
        // Phase 2 (breakaway): the proximal is held, the distal closes alone.
        let (d_end, (_, cd)) =
            self.advance_from(d_start, barrett::DISTAL_RANGE.1, self.distal_speed, |d| {
                (f32::INFINITY, clearances(p_end, d).1)
            });
        let stop = if cd <= tolerance {
            FingerStop::Wrapped
        } else {
            FingerStop::ProximalOnly
        };
        (p_end, d_end, stop)
    }

    fn advance(
        &self,
        limit: f32,
        speed: f32,
        clearances: impl Fn(f32) -> (f32, f32),
    ) -> (f32, (f32, f32)) {
        self.advance_from(0.0, limit, speed, clearances)
    }

    /// Conservative advancement of one joint from `start` to `limit` (radians), with a bound
    /// `speed` (mm/rad) on the motion of every moving point; `clearances` gives the two
    /// link clearances at a joint value. Returns the joint value where it stopped and the
    /// clearances there.
    fn advance_from(
        &self,
        start: f32,
        limit: f32,
        speed: f32,
        clearances: impl Fn(f32) -> (f32, f32),
    ) -> (f32, (f32, f32)) {
        let tolerance = self.settings.contact_tolerance_mm;
        let min_step = self.settings.min_step_deg.to_radians();
        let mut angle = start;
        let mut c = clearances(angle);
        while angle < limit {
            let clearance = c.0.min(c.1);
            if clearance <= tolerance {
                break;
            }
            let safe = (clearance - tolerance / 2.0) / speed;
            if safe >= min_step {
                angle = (angle + safe).min(limit);
                c = clearances(angle);
                continue;
            }
            // Near contact: take the minimum step; if it overlaps, bisect back to touching.
            let next = (angle + min_step).min(limit);
            let cn = clearances(next);
            if cn.0.min(cn.1) > 0.0 {
                angle = next;
                c = cn;
                continue;
            }
            let (mut free, mut blocked) = (angle, next);
            for _ in 0..self.settings.bisection_steps {
                let mid = (free + blocked) / 2.0;
                let cm = clearances(mid);
                if cm.0.min(cm.1) > 0.0 {
                    free = mid;
                    c = cm;
                } else {
                    blocked = mid;
                }
            }
            angle = free;
            break;
        }
        (angle, c)
    }
}
