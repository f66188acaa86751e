//! The hand executor's logic: the hand it drives (`hand`: a trait, and the simulated hand),
//! the trial loop (`executor`: messages in, messages out), and turning what the hand felt
//! into the `TactileFrame` the pipeline exchanges. The process, with deadlines and retries,
//! comes with the rest of the pipeline issue.

pub mod executor;
pub mod hand;

pub use executor::{Executor, ExecutorSettings, Outgoing};
pub use hand::{score, Hand, HandError, SimHand};

use ipc::{Header, TactileFrame, CELLS};
use world::GraspOutcome;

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
