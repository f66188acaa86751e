//! A recording written and read back: the channels, schemas and counts, frames bit for bit,
//! and what survives a recorder that dies without finishing the file.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, StabilityVerdict, TactileFrame, TrialSetup};
use recording::{read_recording, Message, RecordingWriter, SceneBuilder, Service};
use std::sync::Arc;

fn header(trial: u32, attempt: u32) -> Header {
    Header {
        trial,
        attempt,
        seq: 0,
        _reserved: 0,
        sent_ns: 1_765_000_000_123_456_789 + trial as u64 * 1000 + attempt as u64,
    }
}

/// A frame with awkward numbers: every cell reads, contacts at thirds of a mm.
fn frame(trial: u32, attempt: u32) -> TactileFrame {
    let mut f = TactileFrame::empty(header(trial, attempt));
    f.joints = [0.1, 1.234_567_9, 0.7, 0.3, 0.41, 1.0 / 3.0, 0.2];
    for (i, r) in f.readings.iter_mut().enumerate() {
        *r = if i % 3 == 0 {
            (i as f32 / 97.0).sqrt()
        } else {
            0.0
        };
    }
    f.contact_count = 5;
    for i in 0..5 {
        f.contacts[i] = [i as f32 / 3.0, -7.1, 40.0 + i as f32 * 0.1];
        f.contact_cells[i] = (i * 3) as u8;
    }
    f.hand_pose = [-120.5, 3.25, 60.0, 0.707_106_77, 0.0, 0.707_106_77, 0.0];
    f
}

fn verdict(trial: u32, attempt: u32, stable: bool) -> StabilityVerdict {
    StabilityVerdict {
        header: header(trial, attempt),
        stable: stable as u32,
        confidently_unstable: !stable as u32,
        _pad: 0,
        score: if stable { 0.062 } else { -0.013 },
        frame_sent_ns: 5,
        frame_received_ns: 6,
    }
}

fn cylinder() -> Arc<world::Object> {
    let spec = "cylinder:diameter=60,height=150";
    world::load_object(spec, &world::default_objects_dir())
        .unwrap()
        .object
}

/// A recording of the hand alone (no objects) in a fresh folder, trials 1 and 2 written:
/// (folder, file, writer).
fn hand_only_recording(name: &str) -> (std::path::PathBuf, std::path::PathBuf, RecordingWriter) {
    let dir = std::env::temp_dir().join(ipc::testing::unique_prefix(name));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut w = RecordingWriter::create(&path, "p", SceneBuilder::new(Vec::new())).unwrap();
    write_messages(&mut w, 1..3);
    (dir, path, w)
}

/// The recording's first 3-D scene message.
fn first_scene(rec: &recording::Recording) -> &serde_json::Value {
    &rec.messages
        .iter()
        .find(|m| m.topic == "/scene")
        .unwrap()
        .json
}

fn write_messages(w: &mut RecordingWriter, trials: std::ops::Range<u32>) {
    for t in trials {
        w.write(
            &Message::TrialSetup(TrialSetup {
                header: header(t, 0),
                object: 0,
                adjust: 1,
                pose_error: [10.0, -5.0, 0.1],
                _reserved: 0,
            }),
            0,
        )
        .unwrap();
        for a in 0..2 {
            w.write(&Message::TactileFrame(frame(t, a)), 0).unwrap();
            w.write(&Message::StabilityVerdict(verdict(t, a, a == 1)), 0)
                .unwrap();
        }
    }
}

#[test]
fn a_finished_recording_reads_back_whole() {
    let dir = std::env::temp_dir().join(ipc::testing::unique_prefix("rec_file"));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("run.mcap");
    let mut w =
        RecordingWriter::create(&path, "somepipe", SceneBuilder::new(vec![cylinder()])).unwrap();
    write_messages(&mut w, 1..4);
    let written = w.finish().unwrap();
    assert_eq!(written["/tactile_frame"], 6);
    assert_eq!(written["/scene"], 6);

    let rec = read_recording(&path).unwrap();
    assert!(rec.finished);
    // One channel per service and the scene, each with its schema.
    assert_eq!(rec.channels.len(), Service::ALL.len() + 1);
    for s in Service::ALL {
        let c = &rec.channels[&s.topic()];
        assert_eq!(c.schema_name, s.schema_name());
        assert_eq!(c.schema_encoding, "jsonschema");
        assert_eq!(c.message_encoding, "json");
        assert_eq!(
            c.metadata["iceoryx2_service"],
            format!("somepipe/{}", s.name())
        );
    }
    assert_eq!(rec.channels["/scene"].schema_name, "foxglove.SceneUpdate");
    let counts: Vec<(&str, u64)> = rec
        .channels
        .values()
        .map(|c| (c.topic.as_str(), c.messages))
        .filter(|(_, n)| *n > 0)
        .collect();
    assert_eq!(
        counts,
        [
            ("/scene", 6),
            ("/stability_verdict", 6),
            ("/tactile_frame", 6),
            ("/trial_setup", 3)
        ]
    );
    let summary = rec.summary_counts.as_ref().unwrap();
    assert_eq!(summary["/tactile_frame"], 6);
    assert_eq!(summary["/trial_start"], 0);

    // Frames come back bit for bit; times are the senders' stamps.
    let frames: Vec<TactileFrame> = rec
        .pipeline_messages()
        .filter_map(|m| match m.unwrap() {
            Message::TactileFrame(f) => Some(f),
            _ => None,
        })
        .collect();
    assert_eq!(frames.len(), 6);
    assert_eq!(frames[0], frame(1, 0));
    assert_eq!(frames[5], frame(3, 1));
    let first = rec
        .messages
        .iter()
        .find(|m| m.topic == "/tactile_frame")
        .unwrap();
    assert_eq!(first.log_time, header(1, 0).sent_ns);
    assert_eq!(first.publish_time, header(1, 0).sent_ns);

    // The scene: the seven links, a cube per active cell (every third cell reads), the object.
    let scene = first_scene(&rec);
    let entities = scene["entities"].as_array().unwrap();
    assert_eq!(entities.len(), 2);
    assert_eq!(entities[0]["id"], "hand");
    assert_eq!(entities[0]["triangles"].as_array().unwrap().len(), 7);
    let active = frame(1, 0).readings.iter().filter(|r| **r > 0.0).count();
    assert_eq!(active, 31);
    assert_eq!(entities[0]["cubes"].as_array().unwrap().len(), active);
    assert_eq!(entities[1]["id"], "object");
    assert_eq!(entities[1]["metadata"][0]["value"], "simulation truth");
    // Placed at the pose error: 10 mm, -5 mm, in metres.
    let p = &entities[1]["triangles"][0]["pose"]["position"];
    assert!((p["x"].as_f64().unwrap() - 0.010).abs() < 1e-6, "{p}");
    assert!((p["y"].as_f64().unwrap() + 0.005).abs() < 1e-6, "{p}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_killed_recorder_leaves_what_it_flushed() {
    let (dir, path, mut w) = hand_only_recording("rec_kill");
    w.flush().unwrap();
    // Written after the last flush: lost with the process.
    write_messages(&mut w, 3..5);
    // The process dies here: no summary, no end of file, the open chunk never written.
    let snapshot = std::fs::read(&path).unwrap();
    std::mem::forget(w);
    let killed = dir.join("killed.mcap");
    std::fs::write(&killed, &snapshot).unwrap();
    let rec = read_recording(&killed).unwrap();
    assert!(!rec.finished);
    assert_eq!(rec.summary_counts, None);
    assert_eq!(rec.channels["/tactile_frame"].messages, 4);
    assert_eq!(rec.channels["/trial_setup"].messages, 2);
    // No object without the experiment's objects: the hand alone.
    let scene = first_scene(&rec);
    assert_eq!(scene["entities"].as_array().unwrap().len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_changed_reading_fails_its_chunks_crc_and_the_file_is_refused_naming_channel_and_offset() {
    // Before, a reading changed from 0.315 to 0.115 replayed and `replay --check` passed.
    let (dir, path, w) = hand_only_recording("rec_crc");
    w.finish().unwrap();
    assert!(read_recording(&path).is_ok());
    // An existing recording is never overwritten by a new writer.
    assert!(RecordingWriter::create(&path, "p", SceneBuilder::new(Vec::new())).is_err());
    let mut bytes = std::fs::read(&path).unwrap();
    // The first frame's first joint: "0.1" becomes "1.1", still valid JSON.
    let text = b"\"joints\":[0.1";
    let at = bytes
        .windows(text.len())
        .position(|w| w == text)
        .expect("the joint value is in the file as text")
        + text.len()
        - 3;
    bytes[at] = b'1';
    let damaged = dir.join("damaged.mcap");
    std::fs::write(&damaged, &bytes).unwrap();
    let e = read_recording(&damaged).unwrap_err().to_string();
    assert!(
        e.contains("damaged.mcap") && e.contains("fails its CRC") && e.contains("/tactile_frame"),
        "{e}"
    );
    // The offset named is that of a chunk record holding the changed byte.
    let offset: usize = e
        .split("chunk at byte ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .expect("an offset");
    assert_eq!(bytes[offset], 0x06, "a chunk's opcode at {offset}");
    assert!(offset < at, "the chunk starts before the byte changed");
    std::fs::remove_dir_all(&dir).unwrap();
}
