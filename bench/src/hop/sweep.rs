//! The payload sweep: 64 B .. 1 MB out, a small acknowledgement back, over iceoryx2 (busy-poll
//! and block) and a Unix socket; round-trip percentiles and CPU per size.

use super::iceoryx::{iceoryx2_bytes, MAX_PAYLOAD};
use super::socket::socket_bytes;
use crate::report::{self, Percentiles};
use anyhow::Result;
use ipc::IdleStrategy;
use serde::Serialize;
use std::path::Path;

/// The largest payload of the sweep.
const SWEEP_SIZES: [usize; 8] = [64, 256, 1024, 4096, 16384, 65536, 262_144, MAX_PAYLOAD];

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
