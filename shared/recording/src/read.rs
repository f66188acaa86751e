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
    /// A chunk whose bytes are not what its CRC says: the file was changed after it was
    /// written.
    #[error("{}: the chunk at byte {offset} (channels {channels}) fails its CRC (stored {stored:#010x}, computed {computed:#010x}): the file is damaged", .path.display())]
    BadChunk {
        path: PathBuf,
        offset: usize,
        channels: String,
        stored: u32,
        computed: u32,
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

/// Checks every whole chunk's CRC (the writer computes them), walking the records' framing
/// from the start: op (1 byte), length (u64), body. A chunk cut short (a killed recorder's
/// last) ends the walk; the message stream then stops there as well.
fn check_chunk_crcs(path: &Path, bytes: &[u8]) -> Result<(), ReadError> {
    use mcap::records::{op, Record};
    let mut topics: BTreeMap<u16, String> = BTreeMap::new();
    let mut at = mcap::MAGIC.len();
    while let Some(frame) = bytes.get(at..at + 9) {
        let mut len = [0u8; 8];
        len.copy_from_slice(&frame[1..9]);
        let start = at + 9;
        let Some(end) = usize::try_from(u64::from_le_bytes(len))
            .ok()
            .and_then(|n| start.checked_add(n))
            .filter(|&e| e <= bytes.len())
        else {
            break;
        };
        match (
            frame[0],
            mcap::read::parse_record(frame[0], &bytes[start..end]),
        ) {
            (op::CHANNEL, Ok(Record::Channel(c))) => {
                topics.insert(c.id, c.topic);
            }
            (op::CHUNK, Ok(Record::Chunk { header, data })) => {
                let (stored, uncompressed) =
                    (header.uncompressed_crc, header.compression.is_empty());
                let mut in_chunk = std::collections::BTreeSet::new();
                if let Ok(reader) = mcap::read::ChunkReader::new(header, &data) {
                    for record in reader {
                        match record {
                            Ok(Record::Channel(c)) => {
                                topics.insert(c.id, c.topic);
                            }
                            Ok(Record::Message { header, .. }) => {
                                in_chunk.insert(header.channel_id);
                            }
                            Ok(_) => {}
                            Err(_) => break,
                        }
                    }
                }
                // 0: the writer did not compute one.
                let computed = crc32fast::hash(&data);
                if uncompressed && stored != 0 && computed != stored {
                    let channels: Vec<String> = in_chunk
                        .iter()
                        .map(|id| topics.get(id).cloned().unwrap_or_else(|| format!("#{id}")))
                        .collect();
                    return Err(ReadError::BadChunk {
                        path: path.to_path_buf(),
                        offset: at,
                        channels: if channels.is_empty() {
                            "unreadable".into()
                        } else {
                            channels.join(", ")
                        },
                        stored,
                        computed,
                    });
                }
            }
            (op::DATA_END, _) => break,
            _ => {}
        }
        at = end;
    }
    Ok(())
}

/// Reads `path` whole. Every chunk's CRC is checked first: a damaged chunk is refused,
/// never replayed.
pub fn read_recording(path: &Path) -> Result<Recording, ReadError> {
    let bytes = std::fs::read(path).map_err(|error| ReadError::Io {
        path: path.to_path_buf(),
        error,
    })?;
    check_chunk_crcs(path, &bytes)?;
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
