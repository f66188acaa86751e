//! The scripted hand the trial-loop tests drive and the messages they feed the loop: one
//! place for the script, so every test of `trial_loop.rs` reads as the path it takes.

use ipc::{
    Adjustment, Decision, GraspCommand, Header, MotionPhase, StabilityVerdict, TactileFrame,
    TrialStart,
};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use trial::{ClosureMotion, Hand, HandError, HoldOutcome, LoopSettings, Step};

/// A hand that records its goals, feels `contacts` cells on every closure and holds as told.
#[derive(Debug, Default)]
pub struct ScriptedHand {
    pub goals: Vec<(Isometry3<f32>, f32, f32)>,
    /// The guarded moves with these indices are blocked.
    pub blocked_moves: Vec<usize>,
    pub contacts: u32,
    pub opened: usize,
    pub lifted: usize,
    /// Every call, in order: `move`, `close`, `open`, `squeeze`.
    pub log: Vec<&'static str>,
}

const FIRM: HoldOutcome = HoldOutcome {
    lifted: true,
    held_through_shake: true,
    moved_in_hand: false,
    force_closure: Some(true),
    epsilon: Some(0.2),
    max_displacement_mm: None,
    max_rotation_deg: None,
    moved_during: Some(MotionPhase::Never),
    dropped_at: MotionPhase::Never,
};

impl Hand for ScriptedHand {
    fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<(), HandError> {
        self.goals.push((*goal, spread, backoff_mm));
        self.log.push("move");
        if self.blocked_moves.contains(&(self.goals.len() - 1)) {
            return Err(HandError::Blocked {
                why: "scripted".into(),
            });
        }
        Ok(())
    }

    fn close(&mut self) -> Result<TactileFrame, HandError> {
        let mut f = TactileFrame::empty(Header::default());
        f.contact_count = self.contacts;
        for k in 0..self.contacts as usize {
            f.contacts[k] = [k as f32, 0.0, 1.0];
            f.contact_cells[k] = k as u8;
        }
        // Each closure feels one more cell, so attempts can be told apart.
        self.contacts += 1;
        self.log.push("close");
        Ok(f)
    }

    /// The n-th closure pushed the object n mm.
    fn last_closure_motion(&self) -> Option<ClosureMotion> {
        Some(ClosureMotion {
            push_mm: self.contacts as f32,
            turn_deg: 0.5,
        })
    }

    fn open(&mut self) {
        self.opened += 1;
        self.log.push("open");
    }

    fn squeeze_lift_and_shake(&mut self) -> Result<HoldOutcome, HandError> {
        self.lifted += 1;
        self.log.push("squeeze");
        Ok(FIRM)
    }
}

pub fn start(adjust: bool) -> TrialStart {
    TrialStart {
        header: Header {
            trial: 4,
            ..Header::default()
        },
        object: 2,
        adjust: adjust as u32,
    }
}

pub fn command() -> GraspCommand {
    GraspCommand::planned(
        start(true).header,
        [0.0, -100.0, 80.0, 1.0, 0.0, 0.0, 0.0],
        0.2,
    )
}

pub fn verdict(frame: &TactileFrame, stable: bool) -> StabilityVerdict {
    StabilityVerdict {
        header: frame.header,
        stable: stable as u32,
        confidently_unstable: !stable as u32,
        _pad: 0,
        score: if stable { 0.3 } else { 0.01 },
        frame_sent_ns: 0,
        frame_received_ns: 0,
    }
}

/// An answer moving the hand 10 mm along x, turning it 0.1 rad about z, spread +0.05.
pub fn answer(frame: &TactileFrame, decision: Decision) -> Adjustment {
    let q = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), 0.1);
    Adjustment {
        nearest_stable_distance: 17.5,
        nearest_experience_distance: 12.5,
        ..Adjustment::moving(
            frame.header,
            decision,
            [10.0, 0.0, 0.0],
            [q.w, q.i, q.j, q.k],
            0.05,
        )
    }
}

pub fn frame_of(step: Step) -> TactileFrame {
    match step {
        Step::Frame(f) => f,
        other => panic!("expected a frame, got {other:?}"),
    }
}

pub fn record_of(step: Step) -> trial::TrialRecord {
    match step {
        Step::Done(r) => r,
        other => panic!("expected the end, got {other:?}"),
    }
}

pub fn settings(max_adjustments: u32) -> LoopSettings {
    LoopSettings {
        max_adjustments,
        ..LoopSettings::default()
    }
}

pub fn exploration_of(step: Step) -> Box<ipc::ExplorationResult> {
    match step {
        Step::Explored(e) => e,
        other => panic!("expected an exploration, got {other:?}"),
    }
}

/// The answer planned on the local geometry of an exploration: 20 mm along y, 2 patches.
pub fn local_answer(e: &ipc::ExplorationResult) -> Adjustment {
    let mut a = Adjustment::no_local_plan(e);
    a.decision = Decision::LocalGeometry as u32;
    a.position = [0.0, 20.0, 0.0];
    a.patch_count = 2;
    a.patch_residual_mm[..2].copy_from_slice(&[0.2, 0.3]);
    a.local_geometry_ns = 40_000_000;
    a
}
