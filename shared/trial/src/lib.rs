//! The trial loop, written once. A trial: the hand moves to the planned grasp (guarded),
//! closes and sends its tactile frame; a judge says whether the grasp is stable; if not, an
//! advisor (the experience query) answers with an adjustment, which the hand applies before
//! it closes again, up to a cap; then the hand lifts and shakes and the trial is scored.
//!
//! - `hand`: what the loop asks of a hand (`Hand`), simulated or real, and how it held.
//! - `advice`: the two questions the loop asks about a frame (`Judge`, `Advisor`).
//! - `exploration`: the pattern of moves that explores the local geometry around a grasp,
//!   and the points the pads felt.
//! - `trial_loop`: the loop as a state machine, messages in and out (`TrialLoop`); the hand
//!   executor process drives it over iceoryx2, with deadlines and retries.
//! - `in_process`: the same loop with the judge and the advisor called directly
//!   (`run_in_process`), for `tgrasp-db eval-adjust` and tests.
//! - `record`: what a finished trial leaves (`TrialRecord`), its fixed-size wire form
//!   (`ipc::TrialReport`) and its JSON trace (`TrialTrace`).
//! - `summary`: how a set of trials ended (`Breakdown`), and how well the verdict agreed
//!   with the outcome.

pub mod advice;
pub mod exploration;
pub mod hand;
pub mod in_process;
pub mod record;
pub mod summary;
pub mod trial_loop;

pub use advice::{Advisor, Judge};
pub use hand::{ClosureMotion, Hand, HandError, HoldOutcome};
pub use in_process::run_in_process;
pub use record::{
    AdjustmentTrace, AttemptJson, AttemptRecord, OutcomeTrace, TrialRecord, TrialTrace,
};
pub use summary::{mean, wilson_ci95, AdjustmentGain, Breakdown, Ending, EndingCount};
pub use trial_loop::{LoopSettings, SettingsError, Step, TrialLoop};
