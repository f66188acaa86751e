//! Inter-process communication of the pipeline: the messages (`messages`), their service
//! names (`names`). Services are iceoryx2 publish-subscribe services in shared memory.

pub mod channel;
pub mod messages;
pub mod names;
pub mod node;
pub mod process;
pub mod serve;
#[cfg(feature = "testing")]
pub mod testing;

pub use channel::{open_node, Receiver, Sender, Tap, TransportError};
pub use messages::*;
pub use names::{PrefixError, ServiceNames};
pub use node::{
    leftover_files, pipeline_config, remove_pipeline_files, PipelineConfigError, Transport,
};
pub use serve::{serve, serve_until, IdleStrategy, Inbox, ServeOptions, ServiceArgs};
