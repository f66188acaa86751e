//! iceoryx2, the pipeline's transport: frames ping-ponged through `ipc::Sender`/`Receiver`
//! and the `ipc::serve` loop, and byte payloads out (written in shared memory before the
//! clock starts) with a small acknowledgement back.

use super::echo_process::{EchoKind, EchoProcess};
use super::{measure, names, Measured};
use anyhow::Result;
use ipc::{Header, IdleStrategy, Receiver, Sender, ServeOptions, TactileFrame, Transport};
use std::path::Path;
use std::time::{Duration, Instant};

/// The largest payload the byte services are sized for (the sweep's last size), bytes.
pub(super) const MAX_PAYLOAD: usize = 1 << 20;

/// A byte-payload subscriber of iceoryx2 as an inbox of the service loop.
pub(super) struct BytesInbox {
    pub(super) subscriber: iceoryx2::port::subscriber::Subscriber<Transport, [u8], ()>,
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

pub(super) fn transport(what: &str, e: &dyn std::fmt::Debug) -> ipc::TransportError {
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

pub(super) fn bytes_inbox(
    node: &iceoryx2::node::Node<Transport>,
    name: &str,
) -> Result<BytesInbox> {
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

/// Ping-pong over iceoryx2 with `idle` on both sides; `gap` between round trips.
pub(super) fn iceoryx2_frames(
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

/// Payload out over iceoryx2 (written before the clock starts), acknowledgement back.
pub(super) fn iceoryx2_bytes(
    idle: IdleStrategy,
    sizes: &[usize],
    n: usize,
) -> Result<Vec<Measured>> {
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
