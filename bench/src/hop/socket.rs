//! A Unix domain socket, what a robotics engineer would use without shared memory: the
//! frame serialised with postcard as a length-prefixed message, blocking reads both ways.

use super::echo_process::{EchoKind, EchoProcess};
use super::{measure, Measured};
use anyhow::{bail, Context, Result};
use ipc::{Header, IdleStrategy, TactileFrame};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// What a robotics engineer would send over a socket: the frame as a serde struct, only the
/// contacts in use.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
pub(super) struct WireFrame {
    trial: u32,
    attempt: u32,
    seq: u32,
    sent_ns: u64,
    joints: Vec<f32>,
    readings: Vec<f32>,
    contacts: Vec<[f32; 3]>,
    contact_cells: Vec<u8>,
    hand_pose: [f32; 7],
}

impl From<&TactileFrame> for WireFrame {
    fn from(f: &TactileFrame) -> Self {
        let (contacts, cells) = f.active_contacts();
        WireFrame {
            trial: f.header.trial,
            attempt: f.header.attempt,
            seq: f.header.seq,
            sent_ns: f.header.sent_ns,
            joints: f.joints.to_vec(),
            readings: f.readings.to_vec(),
            contacts: contacts.to_vec(),
            contact_cells: cells.to_vec(),
            hand_pose: f.hand_pose,
        }
    }
}

impl WireFrame {
    pub(super) fn to_frame(&self) -> TactileFrame {
        let mut f = TactileFrame::empty(Header {
            trial: self.trial,
            attempt: self.attempt,
            seq: self.seq,
            _reserved: 0,
            sent_ns: self.sent_ns,
        });
        f.joints
            .iter_mut()
            .zip(&self.joints)
            .for_each(|(a, b)| *a = *b);
        f.readings
            .iter_mut()
            .zip(&self.readings)
            .for_each(|(a, b)| *a = *b);
        let n = self.contacts.len().min(ipc::CELLS);
        f.contacts[..n].copy_from_slice(&self.contacts[..n]);
        f.contact_cells[..n].copy_from_slice(&self.contact_cells[..n]);
        f.contact_count = n as u32;
        f.hand_pose = self.hand_pose;
        f
    }
}

pub(super) fn write_message(stream: &mut UnixStream, bytes: &[u8]) -> std::io::Result<()> {
    stream.write_all(&(bytes.len() as u32).to_le_bytes())?;
    stream.write_all(bytes)
}

/// Reads one length-prefixed message into `buf`; false at the end of the stream.
pub(super) fn read_message(stream: &mut UnixStream, buf: &mut Vec<u8>) -> std::io::Result<bool> {
    let mut len = [0u8; 4];
    match stream.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => return Ok(false),
        Err(e) => return Err(e),
    }
    buf.resize(u32::from_le_bytes(len) as usize, 0);
    stream.read_exact(buf)?;
    Ok(true)
}

fn socket_path(tag: &str) -> PathBuf {
    std::env::temp_dir().join(format!("tgrasp-bench-{tag}-{}.sock", std::process::id()))
}

fn connect(path: &Path) -> Result<UnixStream> {
    let stream =
        UnixStream::connect(path).with_context(|| format!("connecting {}", path.display()))?;
    Ok(stream)
}

/// Ping-pong of serialised frames over a Unix socket, blocking.
pub(super) fn socket_frames(frame: TactileFrame, n: usize, gap: Duration) -> Result<Measured> {
    let path = socket_path("frames");
    let _ = std::fs::remove_file(&path);
    let prefix = ipc::testing::unique_prefix("bench_sock");
    let echo = EchoProcess::start(EchoKind::SocketFrames, IdleStrategy::Block, &prefix, &path)?;
    let mut stream = connect(&path)?;
    let pid = echo.process.pid();
    let result = measure(Some(pid), || {
        let mut rtts = Vec::with_capacity(n);
        let mut buf = Vec::new();
        let mut frame = frame;
        for _ in 0..n {
            frame.header.seq = frame.header.seq.wrapping_add(1);
            let t0 = Instant::now();
            write_message(&mut stream, &postcard::to_stdvec(&WireFrame::from(&frame))?)?;
            if !read_message(&mut stream, &mut buf)? {
                bail!("the echo process closed the socket");
            }
            let back: WireFrame = postcard::from_bytes(&buf)?;
            std::hint::black_box(back.to_frame());
            rtts.push(t0.elapsed());
            if !gap.is_zero() {
                std::thread::sleep(gap);
            }
        }
        Ok(rtts)
    });
    drop(stream);
    echo.stop()?;
    let _ = std::fs::remove_file(&path);
    result
}

/// Payload out over a Unix socket (in a buffer before the clock starts), acknowledgement back.
pub(super) fn socket_bytes(sizes: &[usize], n: usize) -> Result<Vec<Measured>> {
    let path = socket_path("bytes");
    let _ = std::fs::remove_file(&path);
    let prefix = ipc::testing::unique_prefix("bench_sock");
    let echo = EchoProcess::start(EchoKind::SocketBytes, IdleStrategy::Block, &prefix, &path)?;
    let mut stream = connect(&path)?;
    let pid = echo.process.pid();
    let mut out = Vec::new();
    for &size in sizes {
        let mut payload: Vec<u8> = (0..size).map(|k| (k & 0xff) as u8).collect();
        let mut buf = Vec::new();
        out.push(measure(Some(pid), || {
            let mut rtts = Vec::with_capacity(n);
            for i in 0..n {
                payload[..4].copy_from_slice(&(i as u32).to_le_bytes());
                let t0 = Instant::now();
                write_message(&mut stream, &payload)?;
                if !read_message(&mut stream, &mut buf)? {
                    bail!("the echo process closed the socket");
                }
                rtts.push(t0.elapsed());
            }
            Ok(rtts)
        })?);
    }
    drop(stream);
    echo.stop()?;
    let _ = std::fs::remove_file(&path);
    Ok(out)
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]
    use super::*;

    #[test]
    fn a_frame_survives_the_socket_format() {
        let mut frame = TactileFrame::empty(Header {
            trial: 3,
            attempt: 1,
            seq: 9,
            _reserved: 0,
            sent_ns: 77,
        });
        frame.contact_count = 2;
        frame.contacts[0] = [1.0, 2.0, 3.0];
        frame.contacts[1] = [-4.0, 5.5, 6.0];
        frame.contact_cells[..2].copy_from_slice(&[7, 80]);
        frame.readings[7] = 0.5;
        frame.joints[0] = 0.25;
        let bytes = postcard::to_stdvec(&WireFrame::from(&frame)).unwrap();
        let back: WireFrame = postcard::from_bytes(&bytes).unwrap();
        assert_eq!(back.to_frame(), frame);
        // Only the contacts in use travel: far less than the fixed 1720 bytes.
        assert!(bytes.len() < 500, "{}", bytes.len());
    }
}
