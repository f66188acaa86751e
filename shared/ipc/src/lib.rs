//! Inter-process communication of the pipeline: the messages' layouts (`messages`), their
//! checks (`validation`) and bounds (`limits`), the wire codes (`codes`), their service
//! names (`names`). Services are iceoryx2 publish-subscribe services in shared memory.

pub mod channel;
pub mod codes;
pub mod error;
pub mod limits;
pub mod messages;
pub mod names;
pub mod node;
pub mod serve;
#[cfg(feature = "testing")]
pub mod testing;
pub mod validation;

pub use channel::{open_node, Receiver, Sender, Tap, TransportError, QUEUE_DEPTH};
pub use codes::{AttemptDecision, ClosurePhase, Decision, FailReason, MotionPhase, PlanOutcome};
pub use error::MessageError;
pub use limits::{AdjustmentLimits, MAX_OBJECTS, MAX_POSE_ERROR, MAX_POSITION_MM};
pub use messages::*;
pub use names::{split_host, PrefixError, ServiceNames};
pub use node::{
    claim_pipeline, file_prefix, leftover_files, live_nodes, lock_path, make_files_private,
    pipeline_config, remove_pipeline_files, Claim, ClaimError, Cleanup, PipelineConfigError,
    PipelineNode, PrefixLock, Transport,
};
pub use serve::{
    install_signal_handling, serve, serve_until, stop_requested, IdleStrategy, Inbox, ServeOptions,
    STOP_CHECK,
};
