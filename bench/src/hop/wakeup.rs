//! The wake-up under `block`: iceoryx2 0.10's event implementations and ways of waiting, on
//! raw ports (no service loop, so that the rows differ in the waiting alone), each a
//! ping-pong of TactileFrames with the echo process.
//!
//! iceoryx2 picks the event implementation with the service type, not with its config file
//! (whose event settings are ids and limits only): `ipc::Service`, the pipeline's transport,
//! wakes a listener with a datagram on a Unix socket of its own; [`SemaphoreService`] is the
//! same service type with its events on an unnamed semaphore in shared memory (a futex),
//! which a WaitSet cannot watch (it has no file descriptor).

use super::echo_process::EchoProcess;
use super::{measure, names, Measured};
use anyhow::{anyhow, Result};
use iceoryx2::node::Node;
use iceoryx2::port::listener::{Listener, ListenerWaitError};
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::prelude::{CallbackProgression, NodeBuilder, ServiceName, WaitSetBuilder};
use iceoryx2::service::Service;
use iceoryx2_bb_elementary_traits::testing::abandonable::Abandonable;
use iceoryx2_cal::shm_allocator::bump_allocator::BumpAllocator;
use iceoryx2_cal::shm_allocator::pool_allocator::PoolAllocator;
use ipc::{TactileFrame, Transport, STOP_CHECK};
use std::fmt::Debug;
use std::path::Path;
use std::time::{Duration, Instant};

/// How a side waits for the other's message.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
pub enum WakeUp {
    /// The pipeline's single-inbox loop: the default event (a Unix datagram socket), the
    /// listener alone, a blocking read bounded by the stop check's time-out.
    SocketTimed,
    /// The default event, a blocking read without a time-out.
    SocketBlocking,
    /// The default event, the listener on a WaitSet (epoll): the pipeline's loop with
    /// several inboxes or a tick.
    SocketWaitset,
    /// A semaphore in shared memory, `blocking_wait` (sem_wait: a futex).
    Semaphore,
    /// A semaphore, `timed_wait`: on a monotonic clock iceoryx2 0.10 polls the semaphore
    /// with an adaptive wait (spinning, yielding, then sleeping) instead of a timed futex.
    SemaphoreTimed,
}

impl WakeUp {
    pub const ALL: [WakeUp; 5] = [
        WakeUp::SocketTimed,
        WakeUp::SocketBlocking,
        WakeUp::SocketWaitset,
        WakeUp::Semaphore,
        WakeUp::SemaphoreTimed,
    ];

    /// The row's name in the hop table.
    pub fn label(self) -> &'static str {
        match self {
            WakeUp::SocketTimed => "raw ports: socket event, listener timed read",
            WakeUp::SocketBlocking => "raw ports: socket event, listener blocking read",
            WakeUp::SocketWaitset => "raw ports: socket event, WaitSet (epoll)",
            WakeUp::Semaphore => "raw ports: semaphore event, blocking wait (futex)",
            WakeUp::SemaphoreTimed => "raw ports: semaphore event, timed wait (adaptive poll)",
        }
    }

    pub fn arg(self) -> &'static str {
        match self {
            WakeUp::SocketTimed => "socket-timed",
            WakeUp::SocketBlocking => "socket-blocking",
            WakeUp::SocketWaitset => "socket-waitset",
            WakeUp::Semaphore => "semaphore",
            WakeUp::SemaphoreTimed => "semaphore-timed",
        }
    }
}

/// `ipc::Service` with its events on a semaphore in shared memory: every other concept is
/// the one iceoryx2 0.10 recommends for inter-process services.
#[derive(Debug, Clone)]
pub struct SemaphoreService {}

impl Service for SemaphoreService {
    type StaticStorage = iceoryx2_cal::static_storage::recommended::Ipc;
    type ConfigSerializer = iceoryx2_cal::serialize::recommended::Recommended;
    type PersistentDynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        iceoryx2_cal::dynamic_storage::recommended::PersistentIpc<T>;
    type Bag = iceoryx2_cal::bag::recommended::Recommended;
    type DynamicStorage<T: Debug + Send + Sync + ZeroCopySend + 'static> =
        iceoryx2_cal::dynamic_storage::recommended::Ipc<T>;
    type ServiceNameHasher = iceoryx2_cal::hash::recommended::Recommended;
    type SharedMemory = iceoryx2_cal::shared_memory::recommended::Ipc<PoolAllocator>;
    type ResizableSharedMemory =
        iceoryx2_cal::resizable_shared_memory::recommended::Ipc<PoolAllocator>;
    type Connection = iceoryx2_cal::zero_copy_connection::recommended::Ipc;
    type Event = iceoryx2_cal::event::SemaphoreShmCountingBitSet;
    type Monitoring = iceoryx2_cal::monitoring::recommended::Ipc;
    type Reactor = iceoryx2_cal::reactor::recommended::Ipc;
    type ArcThreadSafetyPolicy<T: Send + Debug + Abandonable> =
        iceoryx2_cal::arc_sync_policy::single_threaded::SingleThreaded<T>;
    type BlackboardMgmt<K: Send + Sync + Debug + ZeroCopySend + 'static> =
        iceoryx2_cal::dynamic_storage::recommended::Ipc<K>;
    type BlackboardPayload = iceoryx2_cal::shared_memory::recommended::Ipc<BumpAllocator>;
    type UniqueId = iceoryx2::unique_id_generator::unique_system_id::UniqueSystemId;
}

impl iceoryx2::service::internal::ServiceInternal<SemaphoreService> for SemaphoreService {}

/// The sequence number that ends the echo (a blocking read on a socket is restarted after
/// a signal, so SIGTERM alone would not end it).
const STOP_SEQ: u32 = u32::MAX;

/// One side's ports: it publishes on `out` and waits on `inbox`.
struct Ends<S: Service> {
    publisher: Publisher<S, TactileFrame, ()>,
    notifier: Notifier<S>,
    subscriber: Subscriber<S, TactileFrame, ()>,
    listener: Listener<S>,
}

fn fail(what: &str) -> impl Fn(&dyn Debug) -> anyhow::Error + '_ {
    move |e| anyhow!("{what}: {e:?}")
}

fn node<S: Service>(prefix: &str) -> Result<Node<S>> {
    let config = ipc::pipeline_config(prefix)?;
    NodeBuilder::new()
        .config(&config)
        .create::<S>()
        .map_err(|e| fail("creating the node")(&e))
}

fn ends<S: Service>(node: &Node<S>, out: &str, inbox: &str) -> Result<Ends<S>> {
    let open = |name: &str| -> Result<_> {
        let n = ServiceName::new(name).map_err(|e| fail(name)(&e))?;
        let ps = node
            .service_builder(&n)
            .publish_subscribe::<TactileFrame>()
            .subscriber_max_buffer_size(ipc::QUEUE_DEPTH)
            .open_or_create()
            .map_err(|e| fail(name)(&e))?;
        let ev = node
            .service_builder(&n)
            .event()
            .open_or_create()
            .map_err(|e| fail(name)(&e))?;
        Ok((ps, ev))
    };
    let ((out_ps, out_ev), (in_ps, in_ev)) = (open(out)?, open(inbox)?);
    Ok(Ends {
        publisher: out_ps
            .publisher_builder()
            .create()
            .map_err(|e| fail(out)(&e))?,
        notifier: out_ev
            .notifier_builder()
            .create()
            .map_err(|e| fail(out)(&e))?,
        subscriber: in_ps
            .subscriber_builder()
            .buffer_size(ipc::QUEUE_DEPTH)
            .create()
            .map_err(|e| fail(inbox)(&e))?,
        listener: in_ev
            .listener_builder()
            .create()
            .map_err(|e| fail(inbox)(&e))?,
    })
}

impl<S: Service> Ends<S> {
    fn send(&self, frame: TactileFrame) -> Result<()> {
        let sample = self.publisher.loan_uninit().map_err(|e| fail("loan")(&e))?;
        sample
            .write_payload(frame)
            .send()
            .map_err(|e| fail("send")(&e))?;
        self.notifier.notify().map_err(|e| fail("notify")(&e))?;
        Ok(())
    }

    /// Waits (by `wait`) until a frame is in, then hands over the next one.
    fn next(&self, wait: &dyn Fn() -> Result<()>) -> Result<TactileFrame> {
        loop {
            if let Some(sample) = self.subscriber.receive().map_err(|e| fail("receive")(&e))? {
                return Ok(*sample);
            }
            wait()?;
        }
    }
}

/// The listener's own waits; a signal's interruption is a wake-up like any other.
fn listener_wait<S: Service>(how: WakeUp, listener: &Listener<S>) -> Result<()> {
    let result = match how {
        WakeUp::SocketTimed | WakeUp::SemaphoreTimed => listener.timed_wait(|_| {}, STOP_CHECK),
        _ => listener.blocking_wait(|_| {}),
    };
    match result {
        Ok(_) | Err(ListenerWaitError::InterruptSignal) => Ok(()),
        Err(e) => Err(fail("waiting")(&e)),
    }
}

/// Which half of the ping-pong a process plays.
enum Side {
    Ping {
        frame: Box<TactileFrame>,
        n: usize,
        gap: Duration,
    },
    Echo,
}

/// Plays `side` with the wait `how` names, on the service type that wait needs.
fn run_side(how: WakeUp, prefix: &str, side: Side) -> Result<Option<Measured>> {
    let [ping, pong, _, _] = names(prefix);
    let (out, inbox) = match side {
        Side::Ping { .. } => (&ping, &pong),
        Side::Echo => (&pong, &ping),
    };
    match how {
        WakeUp::Semaphore | WakeUp::SemaphoreTimed => {
            let node = node::<SemaphoreService>(prefix)?;
            let ends = ends(&node, out, inbox)?;
            side.play(&ends, how, prefix, &|| listener_wait(how, &ends.listener))
        }
        WakeUp::SocketTimed | WakeUp::SocketBlocking => {
            let node = node::<Transport>(prefix)?;
            let ends = ends(&node, out, inbox)?;
            side.play(&ends, how, prefix, &|| listener_wait(how, &ends.listener))
        }
        WakeUp::SocketWaitset => {
            let node = node::<Transport>(prefix)?;
            let ends = ends(&node, out, inbox)?;
            let waitset = WaitSetBuilder::new()
                .create::<Transport>()
                .map_err(|e| fail("creating the WaitSet")(&e))?;
            let _guard = waitset
                .attach_notification(&ends.listener)
                .map_err(|e| fail("attaching the listener")(&e))?;
            // As the pipeline's loop: wait on the WaitSet, then consume the notification.
            side.play(&ends, how, prefix, &|| {
                waitset
                    .wait_and_process_once_with_timeout(
                        |_| CallbackProgression::Continue,
                        STOP_CHECK,
                    )
                    .map_err(|e| fail("waiting")(&e))?;
                ends.listener
                    .try_wait(|_| {})
                    .map_err(|e| fail("consuming notifications")(&e))?;
                Ok(())
            })
        }
    }
}

impl Side {
    fn play<S: Service>(
        self,
        ends: &Ends<S>,
        how: WakeUp,
        prefix: &str,
        wait: &dyn Fn() -> Result<()>,
    ) -> Result<Option<Measured>> {
        match self {
            Side::Echo => {
                println!("ready");
                loop {
                    let frame = ends.next(wait)?;
                    if frame.header.seq == STOP_SEQ {
                        return Ok(None);
                    }
                    ends.send(frame)?;
                }
            }
            Side::Ping { mut frame, n, gap } => {
                let frame = frame.as_mut();
                let echo = EchoProcess::start_wakeup(how.arg(), prefix)?;
                let measured = measure(Some(echo.process.pid()), || {
                    let mut rtts = Vec::with_capacity(n);
                    for seq in 0..n as u32 {
                        if !gap.is_zero() {
                            std::thread::sleep(gap);
                        }
                        frame.header.seq = seq;
                        let t0 = Instant::now();
                        ends.send(*frame)?;
                        let pong = ends.next(wait)?;
                        rtts.push(t0.elapsed());
                        anyhow::ensure!(
                            pong.header.seq == seq,
                            "pong {} for ping {seq}",
                            pong.header.seq
                        );
                    }
                    Ok(rtts)
                })?;
                frame.header.seq = STOP_SEQ;
                ends.send(*frame)?;
                echo.stop()?;
                Ok(Some(measured))
            }
        }
    }
}

/// `n` round trips (a pause of `gap` before each) with the echo process, both sides
/// waiting by `how`.
pub(super) fn wakeup_frames(
    how: WakeUp,
    frame: TactileFrame,
    n: usize,
    gap: Duration,
) -> Result<Measured> {
    let prefix = ipc::testing::unique_prefix("bench_wake");
    let measured = run_side(
        how,
        &prefix,
        Side::Ping {
            frame: Box::new(frame),
            n,
            gap,
        },
    );
    ipc::remove_pipeline_files(Path::new("/dev/shm"), &prefix)?;
    measured?.ok_or_else(|| anyhow!("the ping side measured nothing"))
}

/// The echo process's half: answers every frame until the stop frame.
pub fn echo(how: WakeUp, prefix: &str) -> Result<()> {
    // SIGTERM after the stop frame is then a recorded request, not a death.
    ipc::install_signal_handling();
    run_side(how, prefix, Side::Echo).map(|_| ())
}
