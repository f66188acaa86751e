//! Reading a recording back: its channels with their schemas and message counts, and every
//! message in file order, from a finished file or from one whose recorder was killed (then
//! up to the last chunk written whole).

use crate::message::{Message, Service};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A recording that cannot be read.
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    #[error("reading {}: {error}", .path.display())]
    Io {
        path: PathBuf,
        error: std::io::Error,
    },
    #[error("{}: not an MCAP file, or damaged before its first chunk: {error}", .path.display())]
    Mcap {
        path: PathBuf,
        error: mcap::McapError,
    },
    #[error("{}: message {index} on {topic}: {why}", .path.display())]
    Message {
        path: PathBuf,
        index: usize,
        topic: String,
        why: String,
    },
}

/// One channel as the file has it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChannelInfo {
    pub topic: String,
    pub message_encoding: String,
    pub schema_name: String,
    pub schema_encoding: String,
    pub metadata: BTreeMap<String, String>,
    /// Messages read on it.
    pub messages: u64,
}

/// One message as recorded.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedMessage {
    pub topic: String,
    pub log_time: u64,
    pub publish_time: u64,
    pub json: serde_json::Value,
}

/// A recording read back.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// By topic.
    pub channels: BTreeMap<String, ChannelInfo>,
    /// In file order.
    pub messages: Vec<RecordedMessage>,
    /// The file has its summary: the recorder finished it. False for a recorder that was
    /// killed: `messages` then holds what the chunks written whole held.
    pub finished: bool,
    /// Messages per channel as the summary's statistics count them (finished files).
    pub summary_counts: Option<BTreeMap<String, u64>>,
}

impl Recording {
    /// The pipeline's messages (not the scene) in file order, decoded.
    pub fn pipeline_messages(&self) -> impl Iterator<Item = Result<Message, ReadError>> + '_ {
        self.messages.iter().enumerate().filter_map(|(index, m)| {
            let service = Service::from_topic(&m.topic)?;
            Some(
                Message::from_json(service, &m.json).map_err(|e| ReadError::Message {
                    path: PathBuf::new(),
                    index,
                    topic: m.topic.clone(),
                    why: e.to_string(),
                }),
            )
        })
    }
}

/// Reads `path` whole.
pub fn read_recording(path: &Path) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).map_err(|error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    let summary = mcap::Summary::read(&bytes).ok().flatten();
    let finished = summary.is_some();
    // A killed recorder's file has no end magic: scan what is there.
    let stream =
        mcap::MessageStream::new_with_options(&bytes, mcap::read::Options::IgnoreEndMagic.into())
            .map_err(|error| ReadError::Mcap {
            path: path.to_path_buf(),
            error,
        })?;
    let mut channels: BTreeMap<String, ChannelInfo> = BTreeMap::new();
    let mut messages = Vec::new();
    for item in stream {
        let m = match item {
            Ok(m) => m,
            // Unfinished: the scan ends at the chunk the kill cut short.
            Err(_) if !finished => break,
            Err(error) => {
                return Err(ReadError::Mcap {
                    path: path.to_path_buf(),
                    error,
                })
            }
        };
        let topic = m.channel.topic.clone();
        let json = serde_json::from_slice(&m.data).map_err(|e| ReadError::Message {
            path: path.to_path_buf(),
            index: messages.len(),
            topic: topic.clone(),
            why: format!("not JSON: {e}"),
        })?;
        channels
            .entry(topic.clone())
            .or_insert_with(|| ChannelInfo {
                topic: topic.clone(),
                message_encoding: m.channel.message_encoding.clone(),
                schema_name: m
                    .channel
                    .schema
                    .as_ref()
                    .map_or(String::new(), |s| s.name.clone()),
                schema_encoding: m
                    .channel
                    .schema
                    .as_ref()
                    .map_or(String::new(), |s| s.encoding.clone()),
                metadata: m.channel.metadata.clone(),
                messages: 0,
            })
            .messages += 1;
        messages.push(RecordedMessage {
            topic,
            log_time: m.log_time,
            publish_time: m.publish_time,
            json,
        });
    }
    let summary_counts = summary.as_ref().map(|s| {
        let mut counts = BTreeMap::new();
        for (id, c) in &s.channels {
            let n = s
                .stats
                .as_ref()
                .and_then(|st| st.channel_message_counts.get(id).copied())
                .unwrap_or(0);
            counts.insert(c.topic.clone(), n);
        }
        counts
    });
    // Channels with no messages are in the summary only.
    if let Some(s) = &summary {
        for c in s.channels.values() {
            channels
                .entry(c.topic.clone())
                .or_insert_with(|| ChannelInfo {
                    topic: c.topic.clone(),
                    message_encoding: c.message_encoding.clone(),
                    schema_name: c.schema.as_ref().map_or(String::new(), |s| s.name.clone()),
                    schema_encoding: c
                        .schema
                        .as_ref()
                        .map_or(String::new(), |s| s.encoding.clone()),
                    metadata: c.metadata.clone(),
                    messages: 0,
                });
        }
    }
    Ok(Recording {
        channels,
        messages,
        finished,
        summary_counts,
    })
}
