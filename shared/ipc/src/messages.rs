//! The pipeline's messages: fixed size, `#[repr(C)]`, no pointers, so that iceoryx2 can hand
//! them between processes in shared memory without copying or serialising. Each carries a
//! [`Header`] (trial, attempt, seq) so that a late or repeated message is recognised and
//! dropped, and a restarted process can pick up where the trial is.
//!
//! Units: mm, radians, nanoseconds since the UNIX epoch (CLOCK_REALTIME, shared by every
//! process on the machine). Poses are `[x, y, z, qw, qx, qy, qz]`.

use crate::codes::{AttemptDecision, ClosurePhase, Decision, FailReason, MotionPhase, PlanOutcome};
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
/// list), whether adjustment is on. Perception and the grasp planner receive this, and it has
/// no field that could carry the injected pose error: that travels in [`TrialSetup`], to the
/// hand executor alone.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::TrialStart")]
#[repr(C)]
pub struct TrialStart {
    pub header: Header,
    pub object: u32,
    /// 1: adjust on unstable grasps; 0: the conventional pipeline, no adjustment.
    pub adjust: u32,
}

/// What only the hand executor receives when a trial starts: the trial as [`TrialStart`] has
/// it, plus the simulated world's truth, the injected pose error. No other process subscribes
/// to its service (`ServiceNames::trial_setup`); a real robot's executor would ignore the
/// error.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::TrialSetup")]
#[repr(C)]
pub struct TrialSetup {
    pub header: Header,
    pub object: u32,
    /// 1: adjust on unstable grasps; 0: no adjustment.
    pub adjust: u32,
    /// Injected pose error <x mm, y mm, theta rad> of the object in the table plane.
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
    /// A [`PlanOutcome`] as u32: a grasp (0), or none found (1, pose and spread unused).
    pub plan: u32,
    pub _pad: u32,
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
    /// A [`ClosurePhase`] as u32: read at touch (0, what the pipeline judges) or after the
    /// squeeze (1).
    pub closure_phase: u32,
}

/// The stability classifier's verdict on a frame.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::StabilityVerdict")]
#[repr(C)]
pub struct StabilityVerdict {
    pub header: Header,
    /// 1 stable, 0 unstable.
    pub stable: u32,
    /// 1: unstable, and the judge is confident of it (the classifier: a decision below the
    /// level its training chose for 95% truly unstable; the analytic estimate and the
    /// simulated truth: whenever unstable). Only then is letting go of the object to explore
    /// its local geometry worth the risk of dropping it.
    pub confidently_unstable: u32,
    pub _pad: u32,
    /// The classifier's confidence or margin (analytic estimate: its score).
    pub score: f32,
    /// When the frame it judges was sent, ns (for the latency breakdown).
    pub frame_sent_ns: u64,
    /// When the stability process took that frame from its queue, ns.
    pub frame_received_ns: u64,
}

/// A hand adjustment <p, o, s> in the hand frame, with the decision that produced it.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::Adjustment")]
#[repr(C)]
pub struct Adjustment {
    pub header: Header,
    /// A [`Decision`] as u32.
    pub decision: u32,
    /// Eq. 1 to the nearest stable grasp (`f32::MAX`: infinite).
    pub nearest_stable_distance: f32,
    /// Eq. 1 to the nearest experience searched, stable grasp or local entry (what "no
    /// similar experience" compares with t2; `f32::MAX`: infinite).
    pub nearest_experience_distance: f32,
    pub _pad: u32,
    pub position: [f32; 3],
    /// Quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
    pub spread: f32,
    /// When the frame it answers was sent, ns.
    pub frame_sent_ns: u64,
    /// When the query process took the verdict (or the exploration) that started the
    /// query, ns.
    pub verdict_received_ns: u64,
    /// Local geometry (decisions `LocalGeometry`, and `NoSimilarExperience` after an
    /// exploration): patches fitted, the first `patch_count` of their residuals (mm), and
    /// how long fitting and planning took, ns. Zero otherwise.
    pub patch_count: u32,
    pub patch_residual_mm: [f32; MAX_PATCHES],
    pub _pad2: u32,
    pub local_geometry_ns: u64,
}

/// Patches of local geometry a trace or an answer describes.
pub const MAX_PATCHES: usize = 4;
/// Points one exploration can report: 13 moves of about 30 active cells fit with room.
pub const MAX_FELT_POINTS: usize = 1024;

/// What the hand felt while exploring the local geometry around the grasp of the frame
/// whose header it carries: the active cells' faces and the pads' outward normals (from the
/// joints, not the object), in the hand frame of that grasp's goal, mm.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::ExplorationResult")]
#[repr(C)]
pub struct ExplorationResult {
    pub header: Header,
    /// Moves made, and moves whose approach could not start.
    pub moves: u32,
    pub blocked_moves: u32,
    /// Points in use: the first `point_count` of `points`, `normals` and `pads`.
    pub point_count: u32,
    /// The hand's spread during the exploration, rad.
    pub spread: f32,
    /// Gravity's direction (unit) in the same hand frame: the robot knows its arm's pose.
    pub gravity: [f32; 3],
    /// 1 when the object stands on a table, whose plane is then `table_point_mm` and
    /// `table_normal` (into free space), hand frame.
    pub on_table: u32,
    pub table_point_mm: [f32; 3],
    pub table_normal: [f32; 3],
    /// How long the exploration took, ns.
    pub exploration_ns: u64,
    pub points: [[f32; 3]; MAX_FELT_POINTS],
    pub normals: [[f32; 3]; MAX_FELT_POINTS],
    /// 0..=2 the fingertips of F1..F3, 3 the palm.
    pub pads: [u8; MAX_FELT_POINTS],
}

/// Attempts a trial report can describe: the first grasp and up to 7 adjustments.
pub const MAX_ATTEMPTS: usize = 8;

/// One closure of a trial as the report traces it: what the stability process said, what the
/// experience query decided and how far the nearest experience was, the adjustment applied.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("tgrasp::AttemptTrace")]
#[repr(C)]
pub struct AttemptTrace {
    /// The verdict: 1 stable, 0 unstable, 2 none came.
    pub stable: u32,
    /// The verdict's score (analytic estimate: its epsilon); NaN when none came.
    pub score: f32,
    /// An [`AttemptDecision`] as u32.
    pub decision: u32,
    /// Eq. 1 to the nearest stable grasp; NaN when the query was not asked; `f32::MAX` when
    /// infinite (no contacts on one side).
    pub nearest_distance: f32,
    /// Eq. 1 to the nearest experience searched (stable grasp or local entry); NaN and
    /// `f32::MAX` as for `nearest_distance`.
    pub nearest_experience: f32,
    /// The adjustment applied after this attempt (hand frame, mm), when `adjusted` is 1.
    pub position: [f32; 3],
    /// Quaternion `[w, x, y, z]`.
    pub orientation: [f32; 4],
    /// Spread change, rad.
    pub spread: f32,
    /// 1 when the adjustment fields hold the adjustment applied after this attempt.
    pub adjusted: u32,
    /// Active tactile cells of this attempt's frame.
    pub contacts: u32,
    /// The local-geometry path, when this attempt took it: exploration moves made, patches
    /// fitted and the first `patches` of their residuals (mm), and the path's time (explore,
    /// fit, plan), ms; zero otherwise.
    pub exploration_moves: u32,
    pub patches: u32,
    pub patch_residual_mm: [f32; MAX_PATCHES],
    pub local_geometry_ms: f32,
    /// How far this attempt's closure to touch moved the object in the world: its centre of
    /// mass, mm, and its orientation, deg; NaN when not measured.
    pub closure_push_mm: f32,
    pub closure_turn_deg: f32,
}

impl AttemptTrace {
    /// A trace slot before anything is known of the attempt.
    pub const EMPTY: AttemptTrace = AttemptTrace {
        stable: 2,
        score: f32::NAN,
        decision: AttemptDecision::NoAnswer as u32,
        nearest_distance: f32::NAN,
        nearest_experience: f32::NAN,
        position: [0.0; 3],
        orientation: [1.0, 0.0, 0.0, 0.0],
        spread: 0.0,
        adjusted: 0,
        contacts: 0,
        exploration_moves: 0,
        patches: 0,
        patch_residual_mm: [0.0; MAX_PATCHES],
        local_geometry_ms: 0.0,
        closure_push_mm: f32::NAN,
        closure_turn_deg: f32::NAN,
    };
}

/// The hand executor's report of a finished trial: its score, how the final grasp held, and
/// the trace of every attempt.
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
    /// 1 when the object was held through the lift.
    pub lifted: u32,
    /// 1 when it was held to the end of the shake.
    pub held_through_shake: u32,
    /// Force closure of the final grasp (the simulated truth): 1 yes, 0 no, 2 unknown (a
    /// real hand, or no grasp).
    pub force_closure: u32,
    /// Ferrari-Canny epsilon of the final grasp (the simulated truth); NaN when unknown.
    pub epsilon: f32,
    /// Largest displacement of the object in the hand from the end of the closure to the end
    /// of the shake, mm; NaN when not measured (the quasi-static world).
    pub max_displacement_mm: f32,
    /// Largest rotation of the object in the hand over the same time, deg; NaN when not
    /// measured.
    pub max_rotation_deg: f32,
    /// A [`FailReason`] as u32: why the score is below 1 (0 when it is 1).
    pub fail_reason: u32,
    /// Attempts traced: the first `attempt_count` of `attempts`.
    pub attempt_count: u32,
    /// A [`MotionPhase`] as u32: the first phase of the final attempt in which the object
    /// moved more than the score's thresholds (its closure, the squeeze, the lift, the
    /// shake), `Never`, or `Unknown`.
    pub moved_during: u32,
    /// A [`MotionPhase`] as u32: where the object fell (`Lift`, `Shake`), or `Never`.
    pub dropped_at: u32,
    pub attempts: [AttemptTrace; MAX_ATTEMPTS],
}

impl TrialReport {
    /// The attempts traced.
    pub fn traced_attempts(&self) -> &[AttemptTrace] {
        &self.attempts[..(self.attempt_count as usize).min(MAX_ATTEMPTS)]
    }

    pub fn reason(&self) -> Option<FailReason> {
        FailReason::from_u32(self.fail_reason)
    }

    /// Where the object moved more than the thresholds (None: the field is damaged).
    pub fn moved_during(&self) -> Option<MotionPhase> {
        MotionPhase::from_u32(self.moved_during)
    }

    /// Where the object fell (None: the field is damaged).
    pub fn dropped_at(&self) -> Option<MotionPhase> {
        MotionPhase::from_u32(self.dropped_at)
    }
}

// Layouts are the wire format between processes built from this crate: pin them.
const _: () = assert!(size_of::<Header>() == 24);
const _: () = assert!(size_of::<TrialStart>() == 32);
const _: () = assert!(size_of::<TrialSetup>() == 48);
const _: () = assert!(size_of::<ObjectPoseEstimate>() == 64);
const _: () = assert!(size_of::<GraspCommand>() == 64);
const _: () = assert!(size_of::<TactileFrame>() == 1720);
const _: () = assert!(size_of::<StabilityVerdict>() == 56);
const _: () = assert!(size_of::<Adjustment>() == 120);
const _: () = assert!(size_of::<ExplorationResult>() == 88 + 25 * MAX_FELT_POINTS);
const _: () = assert!(size_of::<AttemptTrace>() == 96);
const _: () = assert!(size_of::<TrialReport>() == 848);

/// The messages' layout version: raise it when a message's fields change, even at the same
/// size, so that hosts built from different versions refuse each other (`services/bridge`).
pub const LAYOUT_VERSION: u32 = 1;

/// The version and every message's size and alignment, as one short text: two builds whose
/// texts differ cannot exchange messages.
pub fn layout_fingerprint() -> String {
    let layouts = [
        (size_of::<TrialStart>(), align_of::<TrialStart>()),
        (size_of::<TrialSetup>(), align_of::<TrialSetup>()),
        (
            size_of::<ObjectPoseEstimate>(),
            align_of::<ObjectPoseEstimate>(),
        ),
        (size_of::<GraspCommand>(), align_of::<GraspCommand>()),
        (size_of::<TactileFrame>(), align_of::<TactileFrame>()),
        (
            size_of::<StabilityVerdict>(),
            align_of::<StabilityVerdict>(),
        ),
        (size_of::<Adjustment>(), align_of::<Adjustment>()),
        (
            size_of::<ExplorationResult>(),
            align_of::<ExplorationResult>(),
        ),
        (size_of::<TrialReport>(), align_of::<TrialReport>()),
    ];
    // FNV-1a over the sizes and alignments.
    let mut hash: u32 = 0x811c_9dc5;
    for (size, align) in layouts {
        for byte in (size as u64).to_le_bytes().into_iter().chain([align as u8]) {
            hash = (hash ^ u32::from(byte)).wrapping_mul(0x0100_0193);
        }
    }
    format!("v{LAYOUT_VERSION}-{hash:08x}")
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
            closure_phase: ClosurePhase::Touch as u32,
        }
    }

    /// The contacts in use.
    pub fn active_contacts(&self) -> (&[[f32; 3]], &[u8]) {
        let n = (self.contact_count as usize).min(CELLS);
        (&self.contacts[..n], &self.contact_cells[..n])
    }
}

impl StabilityVerdict {
    /// The verdict on `frame`, judged at `now_ns` (ns): the frame's header with the judge's
    /// timestamp, and both times the latency breakdown needs.
    pub fn on_frame(
        frame: &TactileFrame,
        now_ns: u64,
        stable: bool,
        confidently_unstable: bool,
        score: f32,
    ) -> Self {
        StabilityVerdict {
            header: Header {
                sent_ns: now_ns,
                ..frame.header
            },
            stable: stable as u32,
            confidently_unstable: confidently_unstable as u32,
            _pad: 0,
            score,
            frame_sent_ns: frame.header.sent_ns,
            frame_received_ns: now_ns,
        }
    }
}

impl Adjustment {
    /// An answer of `decision` that moves the hand by `position` (mm) and `orientation` (w,
    /// x, y, z) and changes its spread by `spread` (rad), in the hand frame: no experience
    /// near (distances infinite, as the wire carries them: `f32::MAX`), no patches, no
    /// timestamps. Callers set what they know besides.
    pub fn moving(
        header: Header,
        decision: Decision,
        position: [f32; 3],
        orientation: [f32; 4],
        spread: f32,
    ) -> Self {
        Adjustment {
            header,
            decision: decision as u32,
            nearest_stable_distance: f32::MAX,
            nearest_experience_distance: f32::MAX,
            _pad: 0,
            position,
            orientation,
            spread,
            frame_sent_ns: 0,
            verdict_received_ns: 0,
            patch_count: 0,
            patch_residual_mm: [0.0; MAX_PATCHES],
            _pad2: 0,
            local_geometry_ns: 0,
        }
    }

    /// The answer "nothing could be planned on what was felt" to an exploration: no similar
    /// experience, the identity motion.
    pub fn no_local_plan(exploration: &ExplorationResult) -> Self {
        Adjustment {
            frame_sent_ns: exploration.header.sent_ns,
            ..Adjustment::moving(
                exploration.header,
                Decision::NoSimilarExperience,
                [0.0; 3],
                [1.0, 0.0, 0.0, 0.0],
                0.0,
            )
        }
    }

    pub fn decision(&self) -> Option<Decision> {
        Decision::from_u32(self.decision)
    }
}

impl ExplorationResult {
    /// An exploration that felt nothing yet, for the executor to fill.
    pub fn empty(header: Header, spread: f32) -> Self {
        ExplorationResult {
            header,
            moves: 0,
            blocked_moves: 0,
            point_count: 0,
            spread,
            gravity: [0.0, 0.0, -1.0],
            on_table: 0,
            table_point_mm: [0.0; 3],
            table_normal: [0.0, 0.0, 1.0],
            exploration_ns: 0,
            points: [[0.0; 3]; MAX_FELT_POINTS],
            normals: [[0.0; 3]; MAX_FELT_POINTS],
            pads: [0; MAX_FELT_POINTS],
        }
    }

    /// Adds a point; false when full (the rest of the exploration is not reported).
    pub fn push(&mut self, position: [f32; 3], normal: [f32; 3], pad: u8) -> bool {
        let n = self.point_count as usize;
        if n >= MAX_FELT_POINTS {
            return false;
        }
        self.points[n] = position;
        self.normals[n] = normal;
        self.pads[n] = pad;
        self.point_count += 1;
        true
    }

    /// The points in use: positions, pad normals, pads.
    pub fn felt(&self) -> (&[[f32; 3]], &[[f32; 3]], &[u8]) {
        let n = (self.point_count as usize).min(MAX_FELT_POINTS);
        (&self.points[..n], &self.normals[..n], &self.pads[..n])
    }
}

impl TrialSetup {
    /// The part of a set-up that the trial loop (and every other process) may see: the
    /// set-up without the simulation's truth.
    pub fn start(&self) -> TrialStart {
        TrialStart {
            header: self.header,
            object: self.object,
            adjust: self.adjust,
        }
    }
}

impl GraspCommand {
    /// A grasp to make: the hand's pose (world: x, y, z mm, qw, qx, qy, qz) and spread.
    pub fn planned(header: Header, hand_pose: [f32; 7], spread: f32) -> GraspCommand {
        GraspCommand {
            header,
            hand_pose,
            spread,
            plan: PlanOutcome::Planned as u32,
            _pad: 0,
        }
    }

    /// The planner's answer that the object has no grasp it can find.
    pub fn no_grasp_found(header: Header) -> GraspCommand {
        GraspCommand {
            header,
            hand_pose: [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0],
            spread: 0.0,
            plan: PlanOutcome::NoGraspFound as u32,
            _pad: 0,
        }
    }
}
