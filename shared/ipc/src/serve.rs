//! A process's service loop and how it waits for messages (its idle strategy). The loop is
//! the same under every strategy: `step` runs whenever a message is pending (and at every
//! tick); only the waiting in between differs.
//!
//! Notifications: a sender publishes, then notifies; iceoryx2 skips the notifying system
//! call while the listener still holds an unconsumed notification. So a polling loop leaves
//! notifications alone (senders then pay no system call) and consumes them only before it
//! blocks, after which it looks once more for samples: a sample published before that last
//! look is seen by it, one published after notifies a listener that is now clear and wakes
//! the WaitSet. No message waits for the next one.

use crate::node::Transport;
use crate::TransportError;
use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::{CallbackProgression, WaitSetBuilder};
use iceoryx2_bb_posix::signal::SignalHandler;
use std::fmt::Debug;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// Set once SIGTERM or SIGINT came: iceoryx2's signal handler forgets a signal once asked
/// (and a later signal of another kind overwrites it), so the answer is kept here.
static STOP: AtomicBool = AtomicBool::new(false);

/// Installs the process's SIGTERM and SIGINT handling (iceoryx2's signal handler: it records
/// the signal instead of dying). A pipeline process calls this first, before it opens
/// anything, so that a signal at any point is an orderly stop with exit code 0.
pub fn install_signal_handling() {
    stop_requested();
}

/// Whether SIGTERM or SIGINT came (ever, in this process).
pub fn stop_requested() -> bool {
    if STOP.load(Ordering::Relaxed) {
        return true;
    }
    if SignalHandler::termination_requested() {
        STOP.store(true, Ordering::Relaxed);
        return true;
    }
    false
}

/// Longest a blocked loop sleeps before it looks for a stop request itself: a signal that
/// lands between the last look and the system call that blocks does not wake the process,
/// so the wait is bounded. Ten wake-ups a second cost nothing measurable.
pub const STOP_CHECK: Duration = Duration::from_millis(100);

/// How the service loop waits between messages.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum IdleStrategy {
    /// Block on a WaitSet until a notification (or a tick) wakes the process.
    #[default]
    Block,
    /// Poll for `spin` after the last message, then block.
    SpinThenBlock { spin: Duration },
    /// Poll forever.
    BusyPoll,
}

impl std::str::FromStr for IdleStrategy {
    type Err = String;

    /// `block`, `busy-poll`, or `spin-then-block:<microseconds>`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "block" => Ok(IdleStrategy::Block),
            "busy-poll" => Ok(IdleStrategy::BusyPoll),
            _ => {
                let us = s
                    .strip_prefix("spin-then-block:")
                    .and_then(|us| us.parse::<u64>().ok())
                    .filter(|us| (1..=1_000_000).contains(us))
                    .ok_or_else(|| {
                        format!(
                            "idle strategy {s:?}: expected block, busy-poll or \
                             spin-then-block:<1..=1000000 microseconds>"
                        )
                    })?;
                Ok(IdleStrategy::SpinThenBlock {
                    spin: Duration::from_micros(us),
                })
            }
        }
    }
}

impl std::fmt::Display for IdleStrategy {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IdleStrategy::Block => write!(f, "block"),
            IdleStrategy::SpinThenBlock { spin } => {
                write!(f, "spin-then-block:{}", spin.as_micros())
            }
            IdleStrategy::BusyPoll => write!(f, "busy-poll"),
        }
    }
}

/// Where messages arrive: a listener to block on and a cheap check for pending samples.
pub trait Inbox {
    fn listener(&self) -> &Listener<Transport>;
    /// Whether a sample waits (shared memory only: no system call).
    fn has_pending(&self) -> Result<bool, TransportError>;
}

/// How a loop runs: its idle strategy, and a tick that runs `step` even without messages
/// (for deadlines).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ServeOptions {
    pub idle: IdleStrategy,
    pub tick: Option<Duration>,
}

fn fail(what: &str, e: &dyn Debug) -> TransportError {
    TransportError {
        what: what.to_string(),
        why: format!("{e:?}"),
    }
}

/// A pipeline process's main loop: prints `ready` (the launcher waits for it), then runs
/// `step` whenever messages are pending (and at every tick) until SIGTERM or SIGINT (then
/// `Ok`) or until `step` fails.
pub fn serve(
    inboxes: &[&dyn Inbox],
    options: ServeOptions,
    mut step: impl FnMut() -> Result<(), TransportError>,
) -> Result<(), TransportError> {
    println!("ready");
    serve_until(inboxes, options, || step().map(|()| true))
}

/// The loop of `serve` without the `ready` line, also ending when `step` returns false.
pub fn serve_until(
    inboxes: &[&dyn Inbox],
    options: ServeOptions,
    mut step: impl FnMut() -> Result<bool, TransportError>,
) -> Result<(), TransportError> {
    // One inbox and no tick: wait in the listener itself (a blocking read of its socket,
    // which the kernel wakes like a socket reader, often on the waker's core), not in a
    // WaitSet (epoll, whose wake-ups cost about twice as much here).
    if options.idle == IdleStrategy::Block && inboxes.len() == 1 && options.tick.is_none() {
        use iceoryx2::port::listener::ListenerWaitError;
        loop {
            if stop_requested() {
                return Ok(());
            }
            match inboxes[0].listener().timed_wait(|_| {}, STOP_CHECK) {
                Ok(_) | Err(ListenerWaitError::InterruptSignal) => {}
                Err(e) => return Err(fail("waiting for messages", &e)),
            }
            if stop_requested() {
                return Ok(());
            }
            // A time-out with nothing pending is no message: wait again.
            if inboxes[0].has_pending()? && !step()? {
                return Ok(());
            }
        }
    }
    let waitset = WaitSetBuilder::new()
        .create::<Transport>()
        .map_err(|e| fail("creating the WaitSet", &e))?;
    let mut guards = Vec::with_capacity(inboxes.len());
    for inbox in inboxes {
        guards.push(
            waitset
                .attach_notification(inbox.listener())
                .map_err(|e| fail("attaching a listener", &e))?,
        );
    }
    let _tick_guard = match options.tick {
        Some(every) => Some(
            waitset
                .attach_interval(every)
                .map_err(|e| fail("attaching a tick", &e))?,
        ),
        None => None,
    };
    let consume_notifications = || -> Result<(), TransportError> {
        for inbox in inboxes {
            inbox
                .listener()
                .try_wait(|_| {})
                .map_err(|e| fail("consuming notifications", &e))?;
        }
        Ok(())
    };
    let pending = || -> Result<bool, TransportError> {
        for inbox in inboxes {
            if inbox.has_pending()? {
                return Ok(true);
            }
        }
        Ok(false)
    };
    // Blocks until a notification, a tick or a signal: false on a signal.
    let block = || -> Result<bool, TransportError> {
        use iceoryx2::waitset::WaitSetRunResult;
        if stop_requested() {
            return Ok(false);
        }
        let result = waitset
            .wait_and_process_once_with_timeout(|_| CallbackProgression::Continue, STOP_CHECK)
            .map_err(|e| fail("waiting for messages", &e))?;
        if matches!(result, WaitSetRunResult::TerminationRequest) {
            STOP.store(true, Ordering::Relaxed);
        }
        Ok(!stop_requested())
    };
    // Polling loops read the clock only when there is a tick to keep.
    let mut next_tick = options.tick.map(|t| Instant::now() + t);
    let mut tick_due = || match (next_tick.as_mut(), options.tick) {
        (Some(at), Some(every)) => {
            let now = Instant::now();
            let due = now >= *at;
            if due {
                *at = now + every;
            }
            due
        }
        _ => false,
    };
    // Polling loops ask the signal handler now and then, not every poll: it takes a lock.
    let mut polls = 0u32;
    let mut signal_came = || {
        polls = polls.wrapping_add(1);
        polls.is_multiple_of(1024) && stop_requested()
    };
    match options.idle {
        IdleStrategy::Block => loop {
            if !block()? {
                return Ok(());
            }
            consume_notifications()?;
            if !step()? {
                return Ok(());
            }
        },
        IdleStrategy::BusyPoll => loop {
            if pending()? || tick_due() {
                if !step()? {
                    return Ok(());
                }
            } else {
                std::hint::spin_loop();
            }
            if signal_came() {
                return Ok(());
            }
        },
        IdleStrategy::SpinThenBlock { spin } => {
            // Only messages restart the spin budget: a tick alone goes back to sleep.
            let mut last_message = Instant::now();
            loop {
                if pending()? {
                    if !step()? {
                        return Ok(());
                    }
                    last_message = Instant::now();
                } else if tick_due() {
                    if !step()? {
                        return Ok(());
                    }
                } else if last_message.elapsed() < spin {
                    std::hint::spin_loop();
                } else {
                    consume_notifications()?;
                    if pending()? {
                        continue;
                    }
                    if !block()? {
                        return Ok(());
                    }
                    // Woken by a message or the tick: step either way, as `Block` does.
                    let message = pending()?;
                    if !step()? {
                        return Ok(());
                    }
                    if message {
                        last_message = Instant::now();
                    }
                    continue;
                }
                if signal_came() {
                    return Ok(());
                }
            }
        }
    }
}
