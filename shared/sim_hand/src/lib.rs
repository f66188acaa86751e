//! The simulated hand: the Barrett hand and one object at its true pose, behind the
//! `trial::Hand` trait the trial loop drives (a real hand's driver sits behind the same
//! trait), with the oracle judge that reads the simulation's truth, and the `TactileFrame`
//! of what the simulated hand felt. Used by the hand executor, the offline tools, the
//! classifier's data generation and the benchmarks; only they build a simulated world.

pub mod hand;

pub use hand::{hold_outcome, OracleJudge, SimHand};

use ipc::{Header, TactileFrame, CELLS};
use sim_world::GraspOutcome;

/// The frame of a closed grasp: joints, readings, active cells and the hand pose (world).
pub fn tactile_frame(header: Header, outcome: &GraspOutcome) -> TactileFrame {
    let mut frame = TactileFrame::empty(header);
    frame.joints = outcome.joints.recorded();
    for (r, &v) in frame.readings.iter_mut().zip(&outcome.tactile.readings) {
        *r = v.clamp(0.0, 1.0);
    }
    let contacts = &outcome.tactile.contacts[..outcome.tactile.contacts.len().min(CELLS)];
    frame.contact_count = contacts.len() as u32;
    for (k, c) in contacts.iter().enumerate() {
        frame.contacts[k] = c.position.coords.into();
        frame.contact_cells[k] = c.cell as u8;
    }
    let p = &outcome.hand_pose;
    let q = p.rotation.quaternion();
    let t = p.translation.vector;
    frame.hand_pose = [t.x, t.y, t.z, q.w, q.i, q.j, q.k];
    frame
}

/// The simulated world of a trial set-up: the object at its true pose (the set-up's pose
/// error, theta in radians on the wire).
pub fn pose_error_of(setup: &ipc::TrialSetup) -> sim_world::PoseError {
    let [x, y, theta] = setup.pose_error;
    sim_world::PoseError {
        x_mm: x,
        y_mm: y,
        theta_deg: theta.to_degrees(),
    }
}
