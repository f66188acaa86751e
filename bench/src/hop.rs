//! One IPC hop between two processes, ping-pong: what shared memory buys over a socket.
//!
//! `hop`: a TactileFrame goes to an echo process and comes back, through
//! - iceoryx2 (the pipeline's own `ipc::Sender`/`Receiver` and `ipc::serve` loop) under each
//!   idle strategy, back to back and paced at the pipeline's rate;
//! - a Unix domain socket carrying the frame serialised with postcard (blocking reads);
//! - a crossbeam channel between two threads of one process (the floor).
//!
//! One hop is half the round trip. CPU time is each side's main thread on the CPU
//! (/proc/.../schedstat) per round trip.
//!
//! `sweep`: a payload of 64 B .. 1 MB goes out, a small acknowledgement comes back. The
//! payload is written before the clock starts (a producer has its data in hand either way):
//! iceoryx2 then publishes a pointer, the socket copies every byte twice through the kernel.

use crate::report::{self, Percentiles};
use anyhow::{bail, Context, Result};
use ipc::{Header, IdleStrategy, Receiver, Sender, ServeOptions, TactileFrame, Transport};
use serde::{Deserialize, Serialize};
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// The echo process's half of a benchmark (the hidden `echo` subcommand).
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum EchoKind {
    /// TactileFrames back over iceoryx2.
    Frames,
    /// TactileFrames back over a Unix socket, postcard both ways.
    SocketFrames,
    /// Byte payloads over iceoryx2, acknowledged.
    Bytes,
    /// Byte payloads over a Unix socket, acknowledged.
    SocketBytes,
}

/// The largest payload of the sweep.
pub const MAX_PAYLOAD: usize = 1 << 20;
const SWEEP_SIZES: [usize; 8] = [64, 256, 1024, 4096, 16384, 65536, 262_144, MAX_PAYLOAD];

fn names(prefix: &str) -> [String; 4] {
    ["ping", "pong", "bytes", "ack"].map(|n| format!("{prefix}/bench/{n}"))
}

/// What a robotics engineer would send over a socket: the frame as a serde struct, only the
/// contacts in use.
#[derive(Serialize, Deserialize, Debug, Clone, PartialEq)]
struct WireFrame {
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
    fn to_frame(&self) -> TactileFrame {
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

fn write_message(stream: &mut UnixStream, bytes: &[u8]) -> std::io::Result<()> {
    stream.write_all(&(bytes.len() as u32).to_le_bytes())?;
    stream.write_all(bytes)
}

/// Reads one length-prefixed message into `buf`; false at the end of the stream.
fn read_message(stream: &mut UnixStream, buf: &mut Vec<u8>) -> std::io::Result<bool> {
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

/// A byte-payload subscriber of iceoryx2 as an inbox of the service loop.
struct BytesInbox {
    subscriber: iceoryx2::port::subscriber::Subscriber<Transport, [u8], ()>,
    listener: iceoryx2::port::listener::Listener<Transport>,
}

impl ipc::Inbox for BytesInbox {
    fn listener(&self) -> &iceoryx2::port::listener::Listener<Transport> {
        &self.listener
    }
    fn has_pending(&self) -> Result<bool, ipc::TransportError> {
        self.subscriber
            .has_samples()
            .map_err(|e| transport("checking for samples", &e))
    }
}

fn transport(what: &str, e: &dyn std::fmt::Debug) -> ipc::TransportError {
    ipc::TransportError {
        what: what.to_string(),
        why: format!("{e:?}"),
    }
}

type BytesPubSub =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<Transport, [u8], ()>;
type BytesEvent = iceoryx2::service::port_factory::event::PortFactory<Transport>;

type BytesPublisher = (
    iceoryx2::port::publisher::Publisher<Transport, [u8], ()>,
    iceoryx2::port::notifier::Notifier<Transport>,
);

fn bytes_service(
    node: &iceoryx2::node::Node<Transport>,
    name: &str,
) -> Result<(BytesPubSub, BytesEvent)> {
    let n = iceoryx2::prelude::ServiceName::new(name).map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let ps = node
        .service_builder(&n)
        .publish_subscribe::<[u8]>()
        .subscriber_max_buffer_size(4)
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("opening {name}: {e:?}"))?;
    let ev = node
        .service_builder(&n)
        .event()
        .open_or_create()
        .map_err(|e| anyhow::anyhow!("opening {name}: {e:?}"))?;
    Ok((ps, ev))
}

fn bytes_publisher(node: &iceoryx2::node::Node<Transport>, name: &str) -> Result<BytesPublisher> {
    let (ps, ev) = bytes_service(node, name)?;
    let publisher = ps
        .publisher_builder()
        .initial_max_slice_len(MAX_PAYLOAD)
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    let notifier = ev
        .notifier_builder()
        .create()
        .map_err(|e| anyhow::anyhow!("{e:?}"))?;
    Ok((publisher, notifier))
}

fn bytes_inbox(node: &iceoryx2::node::Node<Transport>, name: &str) -> Result<BytesInbox> {
    let (ps, ev) = bytes_service(node, name)?;
    Ok(BytesInbox {
        subscriber: ps
            .subscriber_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?,
        listener: ev
            .listener_builder()
            .create()
            .map_err(|e| anyhow::anyhow!("{e:?}"))?,
    })
}

/// The echo process: answers until SIGTERM (iceoryx2) or the end of the stream (socket).
pub fn echo(kind: EchoKind, idle: IdleStrategy, prefix: &str, socket: Option<&Path>) -> Result<()> {
    let options = ServeOptions { idle, tick: None };
    let [ping, pong, bytes, ack] = names(prefix);
    match kind {
        EchoKind::Frames => {
            let (node, _) = ipc::open_node(prefix)?;
            let rx: Receiver<TactileFrame> = Receiver::open(&node, &ping)?;
            let tx: Sender<TactileFrame> = Sender::open(&node, &pong)?;
            ipc::serve(&[&rx], options, || {
                rx.for_each(|f| tx.send(*f))?;
                Ok(())
            })?;
        }
        EchoKind::Bytes => {
            let (node, _) = ipc::open_node(prefix)?;
            let rx = bytes_inbox(&node, &bytes)?;
            let tx: Sender<Header> = Sender::open(&node, &ack)?;
            ipc::serve(&[&rx], options, || {
                while let Some(sample) = rx
                    .subscriber
                    .receive()
                    .map_err(|e| transport("receive", &e))?
                {
                    // Read in place: the sequence number at the front, a byte at the end.
                    let p = sample.payload();
                    let seq = u32::from_le_bytes([p[0], p[1], p[2], p[3]]);
                    let last = p[p.len() - 1] as u32;
                    tx.send(Header {
                        seq,
                        _reserved: last,
                        ..Header::default()
                    })?;
                }
                Ok(())
            })?;
        }
        EchoKind::SocketFrames | EchoKind::SocketBytes => {
            let socket = socket.context("a socket echo needs --socket")?;
            let listener = UnixListener::bind(socket)
                .with_context(|| format!("binding {}", socket.display()))?;
            println!("ready");
            let (mut stream, _) = listener.accept()?;
            let mut buf = Vec::new();
            while read_message(&mut stream, &mut buf)? {
                if kind == EchoKind::SocketFrames {
                    let wire: WireFrame = postcard::from_bytes(&buf)?;
                    let frame = wire.to_frame();
                    write_message(&mut stream, &postcard::to_stdvec(&WireFrame::from(&frame))?)?;
                } else {
                    let mut reply = [0u8; 8];
                    reply[..4].copy_from_slice(&buf[..4]);
                    reply[4] = buf[buf.len() - 1];
                    write_message(&mut stream, &reply)?;
                }
            }
        }
    }
    Ok(())
}

/// The echo process of a run, killed and cleaned up when dropped.
struct EchoProcess {
    process: ipc::testing::ServiceProcess,
}

impl EchoProcess {
    fn start(kind: EchoKind, idle: IdleStrategy, prefix: &str, socket: &Path) -> Result<Self> {
        let exe = std::env::current_exe()?;
        let kind_arg = match kind {
            EchoKind::Frames => "frames",
            EchoKind::SocketFrames => "socket-frames",
            EchoKind::Bytes => "bytes",
            EchoKind::SocketBytes => "socket-bytes",
        };
        let idle_arg = idle.to_string();
        let socket_arg = socket.display().to_string();
        let mut args = vec![
            "echo", "--kind", kind_arg, "--idle", &idle_arg, "--prefix", prefix,
        ];
        if !socket_arg.is_empty() {
            args.extend(["--socket", socket_arg.as_str()]);
        }
        let process =
            ipc::testing::ServiceProcess::start(&exe.display().to_string(), &args, prefix)?;
        Ok(EchoProcess { process })
    }

    /// SIGTERM, so that the echo leaves iceoryx2's records clean (dropping kills it).
    fn stop(self) -> Result<()> {
        match self.process.terminate()? {
            Some(0) => Ok(()),
            code => bail!("the echo process exited with {code:?}"),
        }
    }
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
    let sim = world::SimWorld::new(
        item.object.clone(),
        Default::default(),
        false,
        Default::default(),
    );
    let out = sim.execute(&g.hand_in_object, g.spread)?;
    Ok(hand_executor::tactile_frame(Header::default(), &out))
}

/// Ping-pong over iceoryx2 with `idle` on both sides; `gap` between round trips.
fn iceoryx2_frames(
    idle: IdleStrategy,
    frame: TactileFrame,
    n: usize,
    gap: Duration,
) -> Result<Measured> {
    let prefix = ipc::testing::unique_prefix("bench_hop");
    let [ping, pong, _, _] = names(&prefix);
    let (node, _) = ipc::open_node(&prefix)?;
    let tx: Sender<TactileFrame> = Sender::open(&node, &ping)?;
    let rx: Receiver<TactileFrame> = Receiver::open(&node, &pong)?;
    let echo = EchoProcess::start(EchoKind::Frames, idle, &prefix, Path::new(""))?;
    let options = ServeOptions { idle, tick: None };
    let pid = echo.process.pid();
    let result = measure(Some(pid), || {
        let mut rtts = Vec::with_capacity(n);
        let mut frame = frame;
        let mut t0 = Instant::now();
        tx.send(frame)?;
        ipc::serve_until(&[&rx], options, || {
            // Read in place: the pong is looked at, not copied.
            let mut done = false;
            rx.for_each(|pong| {
                std::hint::black_box(pong.header.seq);
                rtts.push(t0.elapsed());
                if rtts.len() == n {
                    done = true;
                    return Ok(());
                }
                if !gap.is_zero() {
                    std::thread::sleep(gap);
                }
                frame.header.seq = frame.header.seq.wrapping_add(1);
                t0 = Instant::now();
                tx.send(frame)
            })?;
            Ok(!done)
        })?;
        Ok(rtts)
    });
    echo.stop()?;
    drop((tx, rx, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix)?;
    result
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
fn socket_frames(frame: TactileFrame, n: usize, gap: Duration) -> Result<Measured> {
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

/// Ping-pong between two threads over crossbeam channels (the frame moved by value).
fn crossbeam_frames(frame: TactileFrame, n: usize) -> Result<Measured> {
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

#[derive(Serialize, Debug)]
struct SweepPoint {
    transport: String,
    payload_bytes: usize,
    round_trip: Percentiles,
    cpu_ping_us_per_round_trip: f64,
    cpu_echo_us_per_round_trip: f64,
}

#[derive(Serialize)]
struct SweepReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    round_trips_per_size: usize,
    points: Vec<SweepPoint>,
}

/// Payload out over iceoryx2 (written before the clock starts), acknowledgement back.
fn iceoryx2_bytes(idle: IdleStrategy, sizes: &[usize], n: usize) -> Result<Vec<Measured>> {
    let prefix = ipc::testing::unique_prefix("bench_sweep");
    let [_, _, bytes, ack] = names(&prefix);
    let (node, _) = ipc::open_node(&prefix)?;
    let (publisher, notifier) = bytes_publisher(&node, &bytes)?;
    let acks: Receiver<Header> = Receiver::open(&node, &ack)?;
    let echo = EchoProcess::start(EchoKind::Bytes, idle, &prefix, Path::new(""))?;
    let options = ServeOptions { idle, tick: None };
    let pid = echo.process.pid();
    let mut out = Vec::new();
    for &size in sizes {
        // Writes payload `seq` into shared memory, then starts the clock and publishes.
        let send = |seq: u32| -> Result<Instant, ipc::TransportError> {
            let sample = publisher
                .loan_slice_uninit(size)
                .map_err(|e| transport("loan", &e))?;
            let sample = sample.write_from_fn(|k| match k {
                0..4 => seq.to_le_bytes()[k],
                _ => (k & 0xff) as u8,
            });
            let t0 = Instant::now();
            sample.send().map_err(|e| transport("send", &e))?;
            notifier.notify().map_err(|e| transport("notify", &e))?;
            Ok(t0)
        };
        out.push(measure(Some(pid), || {
            let mut rtts = Vec::with_capacity(n);
            let mut t0 = send(0)?;
            ipc::serve_until(&[&acks], options, || {
                for h in acks.drain()? {
                    if h.seq as usize != rtts.len() {
                        continue;
                    }
                    rtts.push(t0.elapsed());
                    if rtts.len() == n {
                        return Ok(false);
                    }
                    t0 = send(rtts.len() as u32)?;
                }
                Ok(true)
            })?;
            Ok(rtts)
        })?);
    }
    echo.stop()?;
    drop((publisher, notifier, acks, node));
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix)?;
    Ok(out)
}

/// Payload out over a Unix socket (in a buffer before the clock starts), acknowledgement back.
fn socket_bytes(sizes: &[usize], n: usize) -> Result<Vec<Measured>> {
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

pub fn run_sweep(out: &Path, n: usize) -> Result<()> {
    let mut points = Vec::new();
    let runs: [(&str, Option<IdleStrategy>); 3] = [
        ("iceoryx2 busy-poll", Some(IdleStrategy::BusyPoll)),
        ("iceoryx2 block", Some(IdleStrategy::Block)),
        ("unix socket", None),
    ];
    for (name, idle) in runs {
        eprintln!("sweep: {name}");
        // The first size twice: its first run warms the pages and connections up.
        let mut sizes = vec![SWEEP_SIZES[0]];
        sizes.extend(SWEEP_SIZES);
        let measured = match idle {
            Some(idle) => iceoryx2_bytes(idle, &sizes, n)?,
            None => socket_bytes(&sizes, n)?,
        };
        for (size, m) in sizes.iter().zip(&measured).skip(1) {
            let k = m.round_trips.len().max(1) as f64;
            points.push(SweepPoint {
                transport: name.to_string(),
                payload_bytes: *size,
                round_trip: report::percentiles(&m.round_trips),
                cpu_ping_us_per_round_trip: m.cpu_ping.as_secs_f64() * 1e6 / k,
                cpu_echo_us_per_round_trip: m.cpu_echo.as_secs_f64() * 1e6 / k,
            });
        }
    }
    let report = SweepReport {
        stamp: report::Stamp::now("sweep"),
        round_trips_per_size: n,
        points,
    };
    let mut md = format!(
        "### Payload sweep: payload out, 8-byte acknowledgement back (round trip)\n\n{}; {} round trips per size; \
         the payload is written before the clock starts\n\n\
         | payload | {} |\n|---|---|---|---|\n",
        report.stamp.provenance(),
        n,
        runs.map(|r| format!("{} p50 / p99 (us), CPU ping+echo", r.0))
            .join(" | ")
    );
    for size in SWEEP_SIZES {
        let cells: Vec<String> = runs
            .iter()
            .map(|(name, _)| {
                report
                    .points
                    .iter()
                    .find(|p| p.transport == *name && p.payload_bytes == size)
                    .map_or("-".to_string(), |p| {
                        format!(
                            "{} / {}, {:.1}",
                            report::fmt_us(p.round_trip.p50_us),
                            report::fmt_us(p.round_trip.p99_us),
                            p.cpu_ping_us_per_round_trip + p.cpu_echo_us_per_round_trip
                        )
                    })
            })
            .collect();
        md += &format!("| {} | {} |\n", human_bytes(size), cells.join(" | "));
    }
    let growth = |name: &str| {
        let at = |size| {
            report
                .points
                .iter()
                .find(|p| p.transport == name && p.payload_bytes == size)
                .map(|p| p.round_trip.p50_us)
        };
        match (at(SWEEP_SIZES[0]), at(MAX_PAYLOAD)) {
            (Some(a), Some(b)) => b / a,
            _ => f64::NAN,
        }
    };
    md += &format!(
        "\np50 at 1 MB over p50 at 64 B: iceoryx2 busy-poll {:.2}x, iceoryx2 block {:.2}x, unix socket {:.1}x.\n",
        growth("iceoryx2 busy-poll"),
        growth("iceoryx2 block"),
        growth("unix socket")
    );
    let series: Vec<crate::plot::Series> = runs
        .iter()
        .map(|(name, _)| {
            (
                name.to_string(),
                report
                    .points
                    .iter()
                    .filter(|p| p.transport == *name)
                    .map(|p| (p.payload_bytes as f64, p.round_trip.p50_us))
                    .collect(),
            )
        })
        .collect();
    crate::plot::lines(
        &out.join("sweep.svg"),
        "Payload sweep: round trip p50",
        ("payload (bytes)", "round trip p50 (us)"),
        &series,
    )?;
    md += "\n![payload sweep](sweep.svg)\n";
    report::write(out, "sweep", &report, &md)
}

fn human_bytes(n: usize) -> String {
    match n {
        n if n >= 1 << 20 => format!("{} MB", n >> 20),
        n if n >= 1 << 10 => format!("{} KB", n >> 10),
        n => format!("{n} B"),
    }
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
