//! Idle strategies: the `--idle` argument parses as the launcher writes it, and a loop under
//! each strategy handles every message in order and ends when told to.

#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly by design

use ipc::{Header, IdleStrategy, Receiver, Sender, ServeOptions, TrialStart};
use std::time::Duration;

#[test]
fn idle_arguments_parse_and_print_back() {
    for (arg, want) in [
        ("block", IdleStrategy::Block),
        ("busy-poll", IdleStrategy::BusyPoll),
        (
            "spin-then-block:250",
            IdleStrategy::SpinThenBlock {
                spin: Duration::from_micros(250),
            },
        ),
    ] {
        let got: IdleStrategy = arg.parse().unwrap();
        assert_eq!(got, want);
        assert_eq!(got.to_string(), arg);
    }
    for bad in [
        "spin",
        "spin-then-block",
        "spin-then-block:0",
        "spin-then-block:x",
        "",
    ] {
        let e = bad.parse::<IdleStrategy>().unwrap_err();
        assert!(e.contains(&format!("{bad:?}")), "{e}");
    }
}

fn start(seq: u32) -> TrialStart {
    TrialStart {
        header: Header {
            trial: 1,
            attempt: 0,
            seq,
            _reserved: 0,
            sent_ns: 0,
        },
        object: 0,
        adjust: 1,
    }
}

/// A loop under `idle` in one thread receives 200 messages sent from another in bursts
/// smaller than the queue, in order, none lost. The sender sends the next burst once the
/// loop has taken the last one (a loaded machine may starve the loop for longer than a queue
/// lasts, which is not what this tests), after a pause that lets spin-then-block go from
/// spinning to blocking.
fn every_message_arrives(idle: IdleStrategy, tag: &str) {
    let prefix = ipc::testing::unique_prefix(tag);
    let sender_prefix = prefix.clone();
    let (ready_tx, ready_rx) = std::sync::mpsc::channel();
    let (taken_tx, taken_rx) = std::sync::mpsc::channel::<usize>();
    let (done_tx, done_rx) = std::sync::mpsc::channel::<()>();
    let sender = std::thread::spawn(move || {
        let (node, names) = ipc::open_node(&sender_prefix).unwrap();
        let tx: Sender<TrialStart> = Sender::open(&node, &names.trial_start()).unwrap();
        ready_rx.recv().unwrap();
        for seq in 0..200u32 {
            tx.send(start(seq)).unwrap();
            if seq % 5 == 4 {
                // Wait until the loop holds this burst, then pause.
                while taken_rx.recv().is_ok_and(|n| n < seq as usize + 1) {}
                std::thread::sleep(Duration::from_millis(2));
            }
        }
        // Keep the publisher alive until the receiver is done with its samples.
        let _ = done_rx.recv();
    });
    let (node, names) = ipc::open_node(&prefix).unwrap();
    let rx: Receiver<TrialStart> = Receiver::open(&node, &names.trial_start()).unwrap();
    ready_tx.send(()).unwrap();
    let mut seen = Vec::new();
    let options = ServeOptions {
        idle,
        tick: Some(Duration::from_millis(100)),
    };
    let give_up = std::time::Instant::now() + Duration::from_secs(20);
    ipc::serve_until(&[&rx], options, || {
        seen.extend(rx.drain()?.iter().map(|s| s.header.seq));
        let _ = taken_tx.send(seen.len());
        Ok(seen.len() < 200 && std::time::Instant::now() < give_up)
    })
    .unwrap();
    done_tx.send(()).unwrap();
    sender.join().unwrap();
    assert_eq!(seen, (0..200).collect::<Vec<_>>(), "{idle}");
    drop((rx, node));
    ipc::remove_pipeline_files(std::path::Path::new("/dev/shm"), &prefix).unwrap();
}

#[test]
fn blocking_loop_gets_every_message() {
    every_message_arrives(IdleStrategy::Block, "idle_block");
}

#[test]
fn spin_then_block_loop_gets_every_message() {
    every_message_arrives(
        IdleStrategy::SpinThenBlock {
            spin: Duration::from_micros(500),
        },
        "idle_spin",
    );
}

#[test]
fn busy_polling_loop_gets_every_message() {
    every_message_arrives(IdleStrategy::BusyPoll, "idle_busy");
}
