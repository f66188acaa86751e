//! Recording the pipeline: every message of its iceoryx2 services, with its publish time,
//! into an MCAP file that Foxglove opens (`write`): one channel per service, JSON messages
//! with a JSON Schema per message type (`json`), and a 3-D channel in Foxglove's
//! `foxglove.SceneUpdate` (`scene`); the recorder that watches a running pipeline (`record`,
//! `tap`); reading a recording back (`read`), which `tgrasp replay` does.

pub mod json;
pub mod message;
pub mod read;
pub mod record;
pub mod scene;
pub mod tap;
pub mod write;

pub use message::{Message, Service};
pub use read::{read_recording, ReadError, RecordedMessage, Recording};
pub use record::{RecordError, Recorder};
pub use scene::{SceneBuilder, SCENE_SCHEMA, SCENE_TOPIC};
pub use write::{RecordingWriter, WriteError};
