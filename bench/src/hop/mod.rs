//! One IPC hop between two processes, ping-pong: what shared memory buys over a socket.
//!
//! `hop`: a TactileFrame goes to an echo process and comes back, through
//! - iceoryx2 (the pipeline's own `ipc::Sender`/`Receiver` and `ipc::serve` loop) under each
//!   idle strategy, back to back and paced at the pipeline's rate;
//! - a Unix domain socket carrying the frame serialised with postcard (blocking reads);
//! - a crossbeam channel between two threads of one process (the floor);
//! - iceoryx2's wake-up options under `block` on raw ports (`wakeup`): the default event
//!   waited on alone, without a time-out or on a WaitSet, and a semaphore event.
//!
//! One hop is half the round trip. CPU time is each side's main thread on the CPU
//! (/proc/.../schedstat) per round trip.
//!
//! `sweep`: a payload of 64 B .. 1 MB goes out, a small acknowledgement comes back. The
//! payload is written before the clock starts (a producer has its data in hand either way):
//! iceoryx2 then publishes a pointer, the socket copies every byte twice through the kernel.
//!
//! The files: `iceoryx` (the pipeline's transport, frames and byte payloads), `socket` (a
//! Unix socket and its message format), `crossbeam` (two threads, the floor), `echo` (the
//! other process), `echo_process` (starting and stopping it), `sweep` (the payload sweep),
//! `wakeup` (the wake-up options, both halves).
//! This one measures and reports the hop.

mod crossbeam;
mod echo;
mod echo_process;
mod iceoryx;
mod socket;
mod sweep;
mod wakeup;

pub use echo::echo;
pub use echo_process::EchoKind;
pub use sweep::run_sweep;
pub use wakeup::{echo as wakeup_echo, WakeUp};

use self::crossbeam::crossbeam_frames;
use crate::report::{self, Percentiles};
use anyhow::Result;
use iceoryx::iceoryx2_frames;
use ipc::{Header, IdleStrategy, TactileFrame};
use serde::Serialize;
use socket::{socket_frames, WireFrame};
use std::path::Path;
use std::time::{Duration, Instant};
use wakeup::wakeup_frames;

fn names(prefix: &str) -> [String; 4] {
    ["ping", "pong", "bytes", "ack"].map(|n| format!("{prefix}/bench/{n}"))
}

/// Round-trip times and each side's CPU time.
struct Measured {
    round_trips: Vec<Duration>,
    wall: Duration,
    cpu_ping: Duration,
    cpu_echo: Duration,
}

fn measure(echo_pid: Option<u32>, run: impl FnOnce() -> Result<Vec<Duration>>) -> Result<Measured> {
    let me = std::process::id();
    let (c0, e0, t0) = (
        report::cpu_of(me),
        echo_pid.map(report::cpu_of),
        Instant::now(),
    );
    let round_trips = run()?;
    let wall = t0.elapsed();
    Ok(Measured {
        round_trips,
        wall,
        cpu_ping: report::cpu_of(me) - c0,
        cpu_echo: match (echo_pid, e0) {
            (Some(pid), Some(e0)) => report::cpu_of(pid) - e0,
            _ => Duration::ZERO,
        },
    })
}

/// A realistic frame: what the hand feels closing on a cylinder.
pub fn sample_frame() -> Result<TactileFrame> {
    let item = world::load_object(
        "cylinder:diameter=60,height=150",
        &world::default_objects_dir(),
    )?;
    let g = item.grasp(None)?.to_pose()?;
    let sim = sim_world::SimWorld::new(
        item.object.clone(),
        Default::default(),
        false,
        Default::default(),
    );
    let out = sim.execute(&g.hand_in_object, g.spread)?;
    Ok(sim_hand::tactile_frame(Header::default(), &out))
}

#[derive(Serialize, Debug)]
pub struct HopResult {
    pub transport: String,
    /// "back to back" or the pause between round trips.
    pub pacing: String,
    pub round_trips: usize,
    /// One hop: half the round trip.
    pub one_way: Percentiles,
    pub round_trip: Percentiles,
    /// CPU per round trip on each side, microseconds.
    pub cpu_ping_us_per_round_trip: f64,
    pub cpu_echo_us_per_round_trip: f64,
    /// Share of a core each side used during the run.
    pub cpu_ping_share: f64,
    pub cpu_echo_share: f64,
    #[serde(skip)]
    pub distribution: Vec<(f64, f64)>,
}

fn hop_result(transport: &str, pacing: &str, m: &Measured, warmup: usize) -> HopResult {
    let kept = &m.round_trips[warmup.min(m.round_trips.len())..];
    let halves: Vec<Duration> = kept.iter().map(|d| *d / 2).collect();
    let n = m.round_trips.len().max(1) as f64;
    let wall = m.wall.as_secs_f64().max(1e-9);
    HopResult {
        transport: transport.to_string(),
        pacing: pacing.to_string(),
        round_trips: kept.len(),
        one_way: report::percentiles(&halves),
        round_trip: report::percentiles(kept),
        cpu_ping_us_per_round_trip: m.cpu_ping.as_secs_f64() * 1e6 / n,
        cpu_echo_us_per_round_trip: m.cpu_echo.as_secs_f64() * 1e6 / n,
        cpu_ping_share: m.cpu_ping.as_secs_f64() / wall,
        cpu_echo_share: m.cpu_echo.as_secs_f64() / wall,
        distribution: report::distribution(&halves),
    }
}

/// The paced runs' pause: frames at the pipeline's rate, 1 kHz.
pub const PACED_GAP: Duration = Duration::from_millis(1);
/// The spin budget of spin-then-block in these runs (longer than the pause, as configured
/// for the pipeline).
pub const SPIN: Duration = Duration::from_millis(5);

#[derive(Serialize)]
struct HopReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    frame_bytes: usize,
    serialised_bytes: usize,
    contacts: u32,
    back_to_back_round_trips: usize,
    paced_round_trips: usize,
    paced_gap_us: u128,
    spin_us: u128,
    results: Vec<HopResult>,
}

pub fn run_hop(out: &Path, back_to_back: usize, paced: usize) -> Result<()> {
    let frame = sample_frame()?;
    let strategies = [
        ("iceoryx2 busy-poll", IdleStrategy::BusyPoll),
        (
            "iceoryx2 spin-then-block",
            IdleStrategy::SpinThenBlock { spin: SPIN },
        ),
        ("iceoryx2 block", IdleStrategy::Block),
    ];
    let warmup = back_to_back / 20;
    let mut results = Vec::new();
    for (name, idle) in strategies {
        eprintln!("hop: {name}, back to back");
        let m = iceoryx2_frames(idle, frame, back_to_back + warmup, Duration::ZERO)?;
        results.push(hop_result(name, "back to back", &m, warmup));
    }
    for how in WakeUp::ALL {
        eprintln!("hop: {}, back to back", how.label());
        let m = wakeup_frames(how, frame, back_to_back + warmup, Duration::ZERO)?;
        results.push(hop_result(how.label(), "back to back", &m, warmup));
    }
    eprintln!("hop: unix socket + postcard, back to back");
    let m = socket_frames(frame, back_to_back + warmup, Duration::ZERO)?;
    results.push(hop_result(
        "unix socket + postcard",
        "back to back",
        &m,
        warmup,
    ));
    eprintln!("hop: crossbeam, back to back");
    let m = crossbeam_frames(frame, back_to_back + warmup)?;
    results.push(hop_result(
        "crossbeam (threads)",
        "back to back",
        &m,
        warmup,
    ));
    let paced_label = format!("every {} ms", PACED_GAP.as_millis());
    let paced_warmup = paced / 20;
    for (name, idle) in strategies {
        eprintln!("hop: {name}, {paced_label}");
        let m = iceoryx2_frames(idle, frame, paced + paced_warmup, PACED_GAP)?;
        results.push(hop_result(name, &paced_label, &m, paced_warmup));
    }
    for how in WakeUp::ALL {
        eprintln!("hop: {}, {paced_label}", how.label());
        let m = wakeup_frames(how, frame, paced + paced_warmup, PACED_GAP)?;
        results.push(hop_result(how.label(), &paced_label, &m, paced_warmup));
    }
    eprintln!("hop: unix socket + postcard, {paced_label}");
    let m = socket_frames(frame, paced + paced_warmup, PACED_GAP)?;
    results.push(hop_result(
        "unix socket + postcard",
        &paced_label,
        &m,
        paced_warmup,
    ));

    let report = HopReport {
        stamp: report::Stamp::now("hop"),
        frame_bytes: size_of::<TactileFrame>(),
        serialised_bytes: postcard::to_stdvec(&WireFrame::from(&frame))?.len(),
        contacts: frame.contact_count,
        back_to_back_round_trips: back_to_back,
        paced_round_trips: paced,
        paced_gap_us: PACED_GAP.as_micros(),
        spin_us: SPIN.as_micros(),
        results,
    };
    let mut md = format!(
        "### One hop of a TactileFrame between two processes (ping-pong, one way = half the round trip)\n\n{}; \
         frame {} B in shared memory, {} B serialised ({} contacts); spin budget {} us\n\n\
         | transport | pacing | one way p50 / p99 / p99.9 / max (us) | CPU per round trip, ping / echo (us) | core share, ping / echo |\n|---|---|---|---|---|\n",
        report.stamp.provenance(),
        report.frame_bytes,
        report.serialised_bytes,
        report.contacts,
        report.spin_us,
    );
    for r in &report.results {
        md += &format!(
            "| {} | {} | {} | {:.1} / {:.1} | {:.0}% / {:.0}% |\n",
            r.transport,
            r.pacing,
            report::cells(&r.one_way),
            r.cpu_ping_us_per_round_trip,
            r.cpu_echo_us_per_round_trip,
            100.0 * r.cpu_ping_share,
            100.0 * r.cpu_echo_share
        );
    }
    let find = |t: &str, p: &str| {
        report
            .results
            .iter()
            .find(|r| r.transport == t && r.pacing == p)
            .map(|r| r.one_way.p50_us)
    };
    let b2b = "back to back";
    if let (Some(busy), Some(block), Some(sock), Some(spin_paced), Some(busy_paced)) = (
        find("iceoryx2 busy-poll", b2b),
        find("iceoryx2 block", b2b),
        find("unix socket + postcard", b2b),
        find("iceoryx2 spin-then-block", &paced_label),
        find("iceoryx2 busy-poll", &paced_label),
    ) {
        md += &format!(
            "\nTargets: busy-poll p50 {}x lower than the socket's (target >= 10x); spin-then-block p50 at \
             the pipeline's rate {:.2}x busy-poll's (target <= 2x); block p50 {:.2}x the socket's \
             (target <= 1x).\n",
            fmt_ratio(sock / busy),
            spin_paced / busy_paced,
            block / sock
        );
    }
    let futex = WakeUp::Semaphore.label();
    if let (Some(f), Some(sock), Some(block_paced), Some(f_paced), Some(sock_paced)) = (
        find(futex, b2b),
        find("unix socket + postcard", b2b),
        find("iceoryx2 block", &paced_label),
        find(futex, &paced_label),
        find("unix socket + postcard", &paced_label),
    ) {
        md += &format!(
            "\nThe fastest wake-up that idles (semaphore event, blocking wait): p50 {:.2}x the socket's \
             back to back, {:.2}x at the pipeline's rate (the pipeline's block there: {:.2}x).\n",
            f / sock,
            f_paced / sock_paced,
            block_paced / sock_paced
        );
    }
    let series: Vec<crate::plot::Series> = report
        .results
        .iter()
        .filter(|r| r.pacing == b2b)
        .map(|r| (r.transport.clone(), r.distribution.clone()))
        .collect();
    crate::plot::distributions(
        &out.join("hop.svg"),
        "One hop of a TactileFrame, back to back (one way)",
        &series,
    )?;
    md += "\n![one hop, latency distributions](hop.svg)\n";
    report::write(out, "hop", &report, &md)
}

fn fmt_ratio(r: f64) -> String {
    if r >= 10.0 {
        format!("{r:.0}")
    } else {
        format!("{r:.1}")
    }
}
