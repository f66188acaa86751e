//! Two threads of one process over crossbeam channels, the frame moved by value: the floor
//! under any inter-process hop.

use super::Measured;
use anyhow::Result;
use ipc::TactileFrame;
use std::time::{Duration, Instant};

/// Ping-pong between two threads over crossbeam channels (the frame moved by value).
pub(super) fn crossbeam_frames(frame: TactileFrame, n: usize) -> Result<Measured> {
    let (to_echo, echo_rx) = crossbeam::channel::bounded::<TactileFrame>(1);
    let (echo_tx, back) = crossbeam::channel::bounded::<TactileFrame>(1);
    let echo = std::thread::spawn(move || {
        let t0 = thread_cpu();
        while let Ok(f) = echo_rx.recv() {
            if echo_tx.send(f).is_err() {
                break;
            }
        }
        thread_cpu() - t0
    });
    let (c0, t0) = (thread_cpu(), Instant::now());
    let mut rtts = Vec::with_capacity(n);
    let mut frame = frame;
    for _ in 0..n {
        frame.header.seq = frame.header.seq.wrapping_add(1);
        let t = Instant::now();
        to_echo.send(frame)?;
        std::hint::black_box(back.recv()?);
        rtts.push(t.elapsed());
    }
    let (wall, cpu_ping) = (t0.elapsed(), thread_cpu() - c0);
    drop(to_echo);
    let cpu_echo = echo
        .join()
        .map_err(|_| anyhow::anyhow!("echo thread panicked"))?;
    Ok(Measured {
        round_trips: rtts,
        wall,
        cpu_ping,
        cpu_echo,
    })
}

/// CPU time of the calling thread.
fn thread_cpu() -> Duration {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<u64>().ok())
        .map(Duration::from_nanos)
        .unwrap_or_default()
}
