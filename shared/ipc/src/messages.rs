//! The pipeline's messages: fixed size, `#[repr(C)]`, no pointers, so that iceoryx2 can hand
//! them between processes in shared memory without copying or serialising. Each carries a
//! [`Header`] (trial, attempt, seq) so that a late or repeated message is recognised and
//! dropped, and a restarted process can pick up where the trial is.
//!
//! Units: mm, radians, nanoseconds since the UNIX epoch (CLOCK_REALTIME, shared by every
//! process on the machine). Poses are `[x, y, z, qw, qx, qy, qz]`.

use iceoryx2::prelude::ZeroCopySend;

/// Tactile cells on the Barrett hand (K = 96).
pub const CELLS: usize = 96;
/// Recorded joint values (N = 7): spread, proximal F1..F3, distal F1..F3.
pub const JOINTS: usize = 7;

/// Now, in the messages' clock: ns since the UNIX epoch (CLOCK_REALTIME, one clock for every
/// process on the machine).
pub fn now_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

/// Which trial, which attempt (grasp or adjustment) within it, and which message of it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, ZeroCopySend)]
#[type_name("tgrasp::Header")]
#[repr(C)]
pub struct Header {
    pub trial: u32,
    pub attempt: u32,
    pub seq: u32,
    pub _reserved: u32,
    /// When the sender published it, ns (stamped just before publishing).
    pub sent_ns: u64,
}

/// The experiment runner starts a trial: which object (index in the experiment's object
/// list), whether adjustment is on. The pose error goes only to the hand executor's world.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::TrialStart")]
#[repr(C)]
pub struct TrialStart {
    pub header: Header,
    pub object: u32,
    /// 1: adjust on unstable grasps; 0: the conventional pipeline, no adjustment.
    pub adjust: u32,
    /// Injected pose error <x mm, y mm, theta rad>, for the hand executor's world only.
    pub pose_error: [f32; 3],
    pub _reserved: u32,
}

/// Perception's estimate of the object's pose (the nominal pose: it does not know the error).
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::ObjectPoseEstimate")]
#[repr(C)]
pub struct ObjectPoseEstimate {
    pub header: Header,
    pub object: u32,
    pub _reserved: u32,
    pub pose: [f32; 7],
    pub _pad: u32,
}

/// The grasp planner's command: where the hand goes (world) and its spread.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::GraspCommand")]
#[repr(C)]
pub struct GraspCommand {
    pub header: Header,
    pub hand_pose: [f32; 7],
    pub spread: f32,
}

/// What the hand felt after a closure.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::TactileFrame")]
#[repr(C)]
pub struct TactileFrame {
    pub header: Header,
    pub joints: [f32; JOINTS],
    /// Cell readings in [0, 1].
    pub readings: [f32; CELLS],
    /// Contacts in use: the first `contact_count` of `contacts` and `contact_cells`.
    pub contact_count: u32,
    /// Active cell centres, hand frame, mm.
    pub contacts: [[f32; 3]; CELLS],
    /// The cell of each contact.
    pub contact_cells: [u8; CELLS],
    /// Where the hand is (world) when it felt this.
    pub hand_pose: [f32; 7],
    pub _pad: u32,
}

/// The stability classifier's verdict on a frame.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::StabilityVerdict")]
#[repr(C)]
pub struct StabilityVerdict {
    pub header: Header,
    /// 1 stable, 0 unstable.
    pub stable: u32,
    /// The classifier's confidence or margin (analytic estimate: its score).
    pub score: f32,
    /// When the frame it judges was sent, ns (for the latency breakdown).
    pub frame_sent_ns: u64,
    /// When the stability process took that frame from its queue, ns.
    pub frame_received_ns: u64,
}

/// What the experience query answers (the paper's Fig. 2 and Algorithm 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Decision {
    CloseEnough = 0,
    Adjust = 1,
    NoSimilarExperience = 2,
}

/// A hand adjustment <p, o, s> in the hand frame, with the decision that produced it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::Adjustment")]
#[repr(C)]
pub struct Adjustment {
    pub header: Header,
    /// A [`Decision`] as u32.
    pub decision: u32,
    pub nearest_distance: f32,
    pub position: [f32; 3],
    /// Quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
    pub spread: f32,
    /// When the frame it answers was sent, ns.
    pub frame_sent_ns: u64,
    /// When the query process took the verdict that started the query, ns.
    pub verdict_received_ns: u64,
}

/// The hand executor's report of a finished trial.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::TrialReport")]
#[repr(C)]
pub struct TrialReport {
    pub header: Header,
    pub object: u32,
    pub adjust: u32,
    /// 1, 0.5 or 0 as in the paper.
    pub score: f32,
    pub adjustments: u32,
    /// 1 when the object was lifted (held through the lift).
    pub lifted: u32,
    /// 0 none; otherwise a reason the trial failed (see `FailReason`).
    pub fail_reason: u32,
}

// Layouts are the wire format between processes built from this crate: pin them.
const _: () = assert!(size_of::<Header>() == 24);
const _: () = assert!(size_of::<TrialStart>() == 48);
const _: () = assert!(size_of::<ObjectPoseEstimate>() == 64);
const _: () = assert!(size_of::<GraspCommand>() == 56);
const _: () = assert!(size_of::<TactileFrame>() == 1720);
const _: () = assert!(size_of::<StabilityVerdict>() == 48);
const _: () = assert!(size_of::<Adjustment>() == 80);
const _: () = assert!(size_of::<TrialReport>() == 48);

/// A message that must not go further: what is wrong with it.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MessageError {
    #[error("{message}.{field} = {value} is not a finite number")]
    NotFinite {
        message: &'static str,
        field: &'static str,
        value: f32,
    },
    #[error("{message}.{field} = {value} is out of range ({range})")]
    OutOfRange {
        message: &'static str,
        field: &'static str,
        value: f64,
        range: &'static str,
    },
}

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

impl TactileFrame {
    /// A frame with no contacts (all zero), for a sender to fill.
    pub fn empty(header: Header) -> Self {
        TactileFrame {
            header,
            joints: [0.0; JOINTS],
            readings: [0.0; CELLS],
            contact_count: 0,
            contacts: [[0.0; 3]; CELLS],
            contact_cells: [0; CELLS],
            hand_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            _pad: 0,
        }
    }

    /// The contacts in use.
    pub fn active_contacts(&self) -> (&[[f32; 3]], &[u8]) {
        let n = (self.contact_count as usize).min(CELLS);
        (&self.contacts[..n], &self.contact_cells[..n])
    }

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
        unit_quaternion(M, "hand_pose", &self.hand_pose[3..])?;
        finite(M, "hand_pose", &self.hand_pose)
    }
}

impl Adjustment {
    pub fn decision(&self) -> Option<Decision> {
        match self.decision {
            0 => Some(Decision::CloseEnough),
            1 => Some(Decision::Adjust),
            2 => Some(Decision::NoSimilarExperience),
            _ => None,
        }
    }

    pub fn validate(&self) -> Result<(), MessageError> {
        const M: &str = "Adjustment";
        if self.decision().is_none() {
            return Err(MessageError::OutOfRange {
                message: M,
                field: "decision",
                value: self.decision as f64,
                range: "0..=2",
            });
        }
        finite(M, "position", &self.position)?;
        finite(M, "spread", &[self.spread])?;
        unit_quaternion(M, "orientation", &self.orientation)
    }
}

impl GraspCommand {
    pub fn validate(&self) -> Result<(), MessageError> {
        finite("GraspCommand", "hand_pose", &self.hand_pose)?;
        unit_quaternion("GraspCommand", "hand_pose", &self.hand_pose[3..])?;
        finite("GraspCommand", "spread", &[self.spread])
    }
}
