//! The recorder: watches every service of a running pipeline, counts what each carries and,
//! when given a file, writes it all there (`write`). The launcher runs one for every pipeline
//! (the counts of `tgrasp status`); `tgrasp record` and `tgrasp experiment --record` give
//! it a file.

use crate::message::{Message, Service};
use crate::tap::PipelineTap;
use crate::write::{RecordingWriter, WriteError};
use std::collections::BTreeMap;
use std::time::{Duration, Instant};

/// Why recording stopped.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    // Shown in the message, so not a `source` too (anyhow's chain would say it twice).
    #[error("watching the pipeline: {0}")]
    Transport(ipc::TransportError),
    #[error(transparent)]
    Write(#[from] WriteError),
}

impl From<ipc::TransportError> for RecordError {
    fn from(e: ipc::TransportError) -> Self {
        RecordError::Transport(e)
    }
}

/// Longest a written message waits in the open chunk before it is flushed to the file.
pub const FLUSH_EVERY: Duration = Duration::from_secs(1);

/// A pipeline's watcher.
#[derive(Debug)]
pub struct Recorder {
    tap: PipelineTap,
    writer: Option<RecordingWriter>,
    counts: BTreeMap<Service, u64>,
    last_flush: Instant,
    unflushed: bool,
}

impl Recorder {
    /// Subscribes to every service of `prefix`: from now on nothing published is missed
    /// (as long as each poll comes before 16 messages of one service queue up).
    pub fn new(prefix: &str, writer: Option<RecordingWriter>) -> Result<Self, RecordError> {
        Ok(Recorder {
            tap: PipelineTap::open(prefix)?,
            writer,
            counts: Service::ALL.iter().map(|&s| (s, 0)).collect(),
            last_flush: Instant::now(),
            unflushed: false,
        })
    }

    /// Takes what arrived, counts and writes it; flushes the file at the end of a trial and
    /// when the oldest unflushed message is `FLUSH_EVERY` old. True when it flushed.
    pub fn poll(&mut self) -> Result<bool, RecordError> {
        let messages = self.tap.poll()?;
        let now = ipc::now_ns();
        let mut trial_ended = false;
        for m in &messages {
            *self.counts.entry(m.service()).or_insert(0) += 1;
            trial_ended |= matches!(m, Message::TrialReport(_));
            if let Some(w) = self.writer.as_mut() {
                w.write(m, now)?;
            }
        }
        if !self.unflushed && !messages.is_empty() {
            self.unflushed = true;
            self.last_flush = Instant::now();
        }
        if self.unflushed && (trial_ended || self.last_flush.elapsed() >= FLUSH_EVERY) {
            if let Some(w) = self.writer.as_mut() {
                w.flush()?;
            }
            self.unflushed = false;
            return Ok(self.writer.is_some());
        }
        Ok(false)
    }

    /// Messages seen per service since the start.
    pub fn counts(&self) -> &BTreeMap<Service, u64> {
        &self.counts
    }

    /// Takes what is still queued, then finishes the file (if any): messages written per
    /// topic.
    pub fn finish(mut self) -> Result<BTreeMap<String, u64>, RecordError> {
        self.poll()?;
        match self.writer.take() {
            Some(w) => Ok(w.finish()?),
            None => Ok(BTreeMap::new()),
        }
    }
}
