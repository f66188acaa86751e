//! Writing a recording: an MCAP file with one channel per service (JSON messages, a JSON
//! Schema per message type) and the 3-D channel (`/scene`, `foxglove.SceneUpdate`).
//!
//! Crash safety: messages go into chunks; `flush` closes the open chunk and writes it to the
//! file, and the recorder flushes at the end of every trial and at least every second. A
//! recorder that is killed leaves a file without its summary and end magic: every chunk
//! flushed before the kill is intact and is read back by `read::read_recording` (a linear
//! scan, which Foxglove also does; `mcap recover` rewrites such a file whole); what was in
//! the open chunk, at most the last second, is lost. A recorder that is stopped by SIGTERM
//! or SIGINT finishes the file: summary, statistics and indexes.

use crate::message::{Message, Service};
use crate::scene::{scene_schema, SceneBuilder, SCENE_SCHEMA, SCENE_TOPIC};
use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

/// A recording that cannot be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    #[error("creating {}: {error}", .path.display())]
    Create {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("writing {}: {error}", .path.display())]
    Mcap {
        path: PathBuf,
        error: mcap::McapError,
    },
}

/// An MCAP recording being written.
pub struct RecordingWriter {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    channels: BTreeMap<Service, u16>,
    scene_channel: u16,
    scene: SceneBuilder,
    /// Messages written per topic.
    counts: BTreeMap<String, u64>,
    sequence: u32,
}

impl std::fmt::Debug for RecordingWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RecordingWriter")
            .field("path", &self.path)
            .field("counts", &self.counts)
            .finish()
    }
}

impl RecordingWriter {
    /// Creates `path` with its schemas and channels; `prefix` is the pipeline's (kept in each
    /// channel's metadata), `scene` draws the 3-D channel. An existing file is never
    /// overwritten: it is an error (an earlier recording).
    pub fn create(path: &Path, prefix: &str, scene: SceneBuilder) -> Result<Self, WriteError> {
        let file = File::create_new(path).map_err(|error| WriteError::Create {
            path: path.to_path_buf(),
            error,
        })?;
        let fail = |error| WriteError::Mcap {
            path: path.to_path_buf(),
            error,
        };
        // Uncompressed chunks: the compressors would bring C libraries; 1 MiB chunks keep a
        // frame's loss after a kill to what was not yet flushed.
        let mut writer = mcap::WriteOptions::new()
            .compression(None)
            .chunk_size(Some(1 << 20))
            // `read_recording` checks them: a changed byte is refused, never replayed.
            .calculate_chunk_crcs(true)
            .profile("")
            .library(concat!("tgrasp recording ", env!("CARGO_PKG_VERSION")))
            .create(BufWriter::new(file))
            .map_err(fail)?;
        let names = ipc::ServiceNames::new(prefix).map_err(|e| WriteError::Create {
            path: path.to_path_buf(),
            error: std::io::Error::other(e.to_string()),
        })?;
        let mut channels = BTreeMap::new();
        for service in Service::ALL {
            let schema = service.schema().to_string();
            let schema_id = writer
                .add_schema(service.schema_name(), "jsonschema", schema.as_bytes())
                .map_err(fail)?;
            let metadata = BTreeMap::from([
                ("prefix".to_string(), prefix.to_string()),
                ("iceoryx2_service".to_string(), service.service_name(&names)),
            ]);
            let id = writer
                .add_channel(schema_id, &service.topic(), "json", &metadata)
                .map_err(fail)?;
            channels.insert(service, id);
        }
        let schema_id = writer
            .add_schema(
                SCENE_SCHEMA,
                "jsonschema",
                scene_schema().to_string().as_bytes(),
            )
            .map_err(fail)?;
        let scene_channel = writer
            .add_channel(schema_id, SCENE_TOPIC, "json", &BTreeMap::new())
            .map_err(fail)?;
        Ok(RecordingWriter {
            path: path.to_path_buf(),
            writer,
            channels,
            scene_channel,
            scene,
            counts: BTreeMap::new(),
            sequence: 0,
        })
    }

    fn fail(&self) -> impl Fn(mcap::McapError) -> WriteError + '_ {
        |error| WriteError::Mcap {
            path: self.path.clone(),
            error,
        }
    }

    fn put(
        &mut self,
        channel: u16,
        topic: String,
        time_ns: u64,
        data: &[u8],
    ) -> Result<(), WriteError> {
        self.sequence = self.sequence.wrapping_add(1);
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: self.sequence,
            log_time: time_ns,
            publish_time: time_ns,
        };
        let result = self.writer.write_to_known_channel(&header, data);
        result.map_err(self.fail())?;
        *self.counts.entry(topic).or_insert(0) += 1;
        Ok(())
    }

    /// Writes one message, at its publish time (the sender's stamp; `received_ns` when it
    /// has none); a tactile frame also gets its scene.
    pub fn write(&mut self, message: &Message, received_ns: u64) -> Result<(), WriteError> {
        let service = message.service();
        let time = match message.header().sent_ns {
            0 => received_ns,
            t => t,
        };
        match message {
            Message::TrialSetup(s) => self.scene.on_setup(s),
            Message::ObjectPose(p) => self.scene.on_pose(p),
            _ => {}
        }
        let data = message.to_json().to_string();
        self.put(
            self.channels[&service],
            service.topic(),
            time,
            data.as_bytes(),
        )?;
        if let Message::TactileFrame(f) = message {
            let scene = self.scene.scene(f).to_string();
            self.put(
                self.scene_channel,
                SCENE_TOPIC.to_string(),
                time,
                scene.as_bytes(),
            )?;
        }
        Ok(())
    }

    /// Closes the open chunk and writes it out: all written so far survives a kill.
    pub fn flush(&mut self) -> Result<(), WriteError> {
        let result = self.writer.flush();
        result.map_err(self.fail())
    }

    /// Messages written per topic.
    pub fn counts(&self) -> &BTreeMap<String, u64> {
        &self.counts
    }

    /// Writes the summary (statistics, indexes) and the end of the file.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, WriteError> {
        let result = self.writer.finish();
        result.map_err(self.fail())?;
        Ok(std::mem::take(&mut self.counts))
    }
}
