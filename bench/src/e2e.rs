//! End to end through the real processes: this benchmark plays the hand executor, publishes
//! TactileFrames of unstable grasps, and times each until the Adjustment it receives, through
//! the stability and experience_query processes (on the full database), under each idle
//! strategy. The stages come from the timestamps in the messages (one clock on the machine):
//! frame hop, classification, verdict hop, query, adjustment hop.

use crate::report::{self, Percentiles};
use anyhow::{bail, Context, Result};
use ipc::{Adjustment, Header, IdleStrategy, Receiver, Sender, ServeOptions, StabilityVerdict};
use ipc::{TactileFrame, TrialStart};
use rand::SeedableRng;
use serde::Serialize;
use std::path::Path;
use std::time::Duration;

/// Frames of grasps on the novel objects that the classifier judges unstable, random pose
/// errors in the paper's ranges.
fn unstable_frames(count: usize, model: &Path) -> Result<Vec<TactileFrame>> {
    let estimate = stability::StabilityModel::load(model)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let objects = world::NOVEL_OBJECTS;
    let dir = world::default_objects_dir();
    let mut out = Vec::new();
    let mut tried = 0;
    while out.len() < count && tried < 20 * count {
        tried += 1;
        let item = world::load_object(&format!("novel:{}", objects[tried % objects.len()]), &dir)?;
        let g = item.grasp(None)?.to_pose()?;
        let error = sim_world::PoseError::sample_paper_ranges(&mut rng);
        let sim = sim_world::SimWorld::of_item(&item, error);
        let Ok(o) = sim.execute(&g.hand_in_object, g.spread) else {
            continue;
        };
        let frame = sim_hand::tactile_frame(Header::default(), &o);
        if frame.contact_count > 0 && estimate.judge(&frame, 0).is_ok_and(|v| v.stable == 0) {
            out.push(frame);
        }
    }
    if out.is_empty() {
        bail!("no unstable grasp found in {tried} tries");
    }
    Ok(out)
}

/// Picks one stage's time out of a frame's stages.
type StageOf = fn(&Stages) -> u64;

/// One frame's way through the pipeline, ns.
#[derive(Clone, Copy, Debug, Default)]
struct Stages {
    frame_hop: u64,
    classification: u64,
    verdict_hop: u64,
    query: u64,
    adjustment_hop: u64,
    total: u64,
    decision: u32,
}

fn stages(frame_sent: u64, v: &StabilityVerdict, a: &Adjustment, received: u64) -> Stages {
    let d = |later: u64, earlier: u64| later.saturating_sub(earlier);
    Stages {
        frame_hop: d(v.frame_received_ns, frame_sent),
        classification: d(v.header.sent_ns, v.frame_received_ns),
        verdict_hop: d(a.verdict_received_ns, v.header.sent_ns),
        query: d(a.header.sent_ns, a.verdict_received_ns),
        adjustment_hop: d(received, a.header.sent_ns),
        total: d(received, frame_sent),
        decision: a.decision,
    }
}

/// Two bridges on loopback (`tgrasp-bridge`): `pipeline@server` listening, `pipeline@robot`
/// connecting, as `tgrasp run --host` starts them.
fn start_bridges(pipeline: &str) -> Result<[ipc::testing::ServiceProcess; 2]> {
    let port = std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let exe = pipeline_process::sibling_binary(config::BRIDGE_BINARY)?
        .display()
        .to_string();
    let start = |host: &str, how: &str| {
        let prefix = format!("{pipeline}@{host}");
        ipc::testing::ServiceProcess::start(&exe, &["--prefix", &prefix, how, &endpoint], &prefix)
            .with_context(|| format!("starting the bridge of {host}"))
    };
    Ok([start("server", "--listen")?, start("robot", "--connect")?])
}

/// Runs `n` frames (after a warm-up round of every distinct frame) through stability and
/// experience_query started with `idle`, this side waiting with `idle` too. `bridged`: this
/// side on host "robot", the two processes on "server", the bridges between them.
fn run_strategy(
    idle: IdleStrategy,
    frames: &[TactileFrame],
    n: usize,
    gap: Duration,
    db: &Path,
    model: &Path,
    bridged: bool,
) -> Result<Vec<Stages>> {
    let pipeline = ipc::testing::unique_prefix("bench_e2e");
    let (prefix, own_prefix) = if bridged {
        (format!("{pipeline}@server"), format!("{pipeline}@robot"))
    } else {
        (pipeline.clone(), pipeline.clone())
    };
    let bridges = if bridged {
        Some(start_bridges(&pipeline)?)
    } else {
        None
    };
    let (node, names) = ipc::open_node(&own_prefix)?;
    let tx: Sender<TactileFrame> = Sender::open(&node, &names.tactile_frame())?;
    let verdicts: Receiver<StabilityVerdict> = Receiver::open(&node, &names.stability_verdict())?;
    let answers: Receiver<Adjustment> = Receiver::open(&node, &names.adjustment())?;
    // Unused here, but opened so that the services' view of the pipeline is complete.
    let _starts: Sender<TrialStart> = Sender::open(&node, &names.trial_start())?;
    let idle_arg = idle.to_string();
    let db_arg = db.display().to_string();
    let start = |binary: &str, extra: &[&str]| -> Result<ipc::testing::ServiceProcess> {
        let exe = pipeline_process::sibling_binary(binary)?;
        let mut args = vec!["--prefix", prefix.as_str(), "--idle", idle_arg.as_str()];
        args.extend_from_slice(extra);
        ipc::testing::ServiceProcess::start(&exe.display().to_string(), &args, &prefix)
            .with_context(|| format!("starting {binary}"))
    };
    let model_arg = model.display().to_string();
    let stability = start(
        "stability",
        &["--judge", "classifier", "--model", model_arg.as_str()],
    )?;
    let query = start("experience_query", &["--db", &db_arg])?;
    let options = ServeOptions {
        idle,
        tick: Some(Duration::from_millis(500)),
    };
    // Over the bridge the warm-up also spans the bridges' first discovery rounds (a service
    // whose bridge is re-opened as the other side's ports appear may drop what is in it).
    let warmup = if bridged {
        frames.len() + 1_000
    } else {
        frames.len()
    };
    let mut out = Vec::with_capacity(n);
    for i in 0..warmup + n {
        let mut frame = frames[i % frames.len()];
        frame.header = Header {
            trial: 1,
            attempt: 0,
            seq: i as u32,
            _reserved: 0,
            sent_ns: ipc::now_ns(),
        };
        tx.send(frame)?;
        let mut verdict = None;
        let mut answer = None;
        let deadline = std::time::Instant::now() + Duration::from_secs(10);
        // Over the bridge, a warm-up frame goes again until it is answered.
        let mut resend_at = std::time::Instant::now() + Duration::from_millis(500);
        ipc::serve_until(&[&verdicts, &answers], options, || {
            if bridged && i < warmup && answer.is_none() && std::time::Instant::now() >= resend_at {
                resend_at += Duration::from_millis(500);
                tx.send(frame)?;
            }
            let now = ipc::now_ns();
            for v in verdicts.drain()? {
                if v.header.seq == frame.header.seq {
                    verdict = Some(v);
                }
            }
            for a in answers.drain()? {
                if a.header.seq == frame.header.seq {
                    answer = Some((a, now));
                }
            }
            Ok(answer.is_none() && std::time::Instant::now() < deadline)
        })?;
        let (Some(v), Some((a, received))) = (verdict, answer) else {
            bail!("frame {i}: no adjustment within 10 s (verdict {verdict:?})");
        };
        if i >= warmup {
            out.push(stages(frame.header.sent_ns, &v, &a, received));
        }
        if !gap.is_zero() {
            std::thread::sleep(gap);
        }
    }
    for (name, p) in [("stability", stability), ("experience_query", query)] {
        if p.terminate()? != Some(0) {
            bail!("{name} did not stop cleanly");
        }
    }
    drop((tx, verdicts, answers, _starts, node));
    if let Some(bridges) = bridges {
        for b in bridges {
            if b.terminate()? != Some(0) {
                bail!("a bridge did not stop cleanly");
            }
        }
    }
    for p in [&prefix, &own_prefix] {
        ipc::remove_pipeline_files(Path::new("/dev/shm"), p)?;
    }
    Ok(out)
}

#[derive(Serialize)]
struct StageShare {
    stage: &'static str,
    p50_us: f64,
    p99_us: f64,
    mean_us: f64,
    /// Mean of the stage over mean of the total.
    share: f64,
}

#[derive(Serialize)]
struct StrategyResult {
    idle: String,
    frames: usize,
    total: Percentiles,
    /// The total less the classification stage (what the IPC and the query cost).
    without_classification: Percentiles,
    stages: Vec<StageShare>,
    decisions_adjust: usize,
    decisions_no_similar_experience: usize,
    decisions_close_enough: usize,
    #[serde(skip)]
    distribution: Vec<(f64, f64)>,
}

#[derive(Serialize)]
struct E2eReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    database: String,
    distinct_frames: usize,
    gap_us: u128,
    results: Vec<StrategyResult>,
}

/// The database the parts need, or an error that says how to get it.
pub fn require_database(db: &Path) -> Result<()> {
    if !db.is_file() {
        bail!(
            "{} is missing: build it with `cargo run --release -p db_tools -- build` \
             (or run the README's main command once)",
            db.display()
        );
    }
    Ok(())
}

/// The row of one strategy's frames.
fn summarise(idle: String, s: &[Stages]) -> StrategyResult {
    let of = |f: fn(&Stages) -> u64| -> Vec<Duration> {
        s.iter().map(|x| Duration::from_nanos(f(x))).collect()
    };
    let total = of(|x| x.total);
    let mean_total = report::percentiles(&total).mean_us;
    let stage_list: [(&'static str, StageOf); 5] = [
        ("frame hop (IPC)", |x| x.frame_hop),
        ("classification", |x| x.classification),
        ("verdict hop (IPC)", |x| x.verdict_hop),
        ("query", |x| x.query),
        ("adjustment hop (IPC)", |x| x.adjustment_hop),
    ];
    let stages = stage_list
        .iter()
        .map(|(stage, f)| {
            let p = report::percentiles(&of(*f));
            StageShare {
                stage,
                p50_us: p.p50_us,
                p99_us: p.p99_us,
                mean_us: p.mean_us,
                share: p.mean_us / mean_total,
            }
        })
        .collect();
    let count = |d: ipc::Decision| s.iter().filter(|x| x.decision == d as u32).count();
    StrategyResult {
        idle,
        frames: s.len(),
        total: report::percentiles(&total),
        without_classification: report::percentiles(&of(|x| x.total - x.classification)),
        stages,
        decisions_adjust: count(ipc::Decision::Adjust),
        decisions_no_similar_experience: count(ipc::Decision::NoSimilarExperience),
        decisions_close_enough: count(ipc::Decision::CloseEnough),
        distribution: report::distribution(&total),
    }
}

/// The label of the row through the bridge.
const BRIDGED: &str = "block, over the bridge";

pub fn run(db: &Path, model: &Path, out: &Path, n: usize, bridge: bool) -> Result<()> {
    require_database(db)?;
    let bridge_binary = bridge.then_some(config::BRIDGE_BINARY);
    pipeline_process::build::build_pipeline_binaries(
        env!("CARGO_PKG_NAME"),
        crate::PIPELINE_BINARIES.into_iter().chain(bridge_binary),
    )?;
    let frames = unstable_frames(40, model)?;
    let gap = crate::hop::PACED_GAP;
    let mut results = Vec::new();
    let strategies = [
        IdleStrategy::Block,
        IdleStrategy::SpinThenBlock {
            spin: crate::hop::SPIN,
        },
        IdleStrategy::BusyPoll,
    ];
    for idle in strategies {
        eprintln!("e2e: {idle}");
        let s = run_strategy(idle, &frames, n, gap, db, model, false)?;
        results.push(summarise(idle.to_string(), &s));
    }
    if bridge {
        eprintln!("e2e: block, over the bridge");
        let s = run_strategy(IdleStrategy::Block, &frames, n, gap, db, model, true)?;
        results.push(summarise(BRIDGED.to_string(), &s));
    }
    let report = E2eReport {
        stamp: report::Stamp::now("e2e"),
        database: db.display().to_string(),
        distinct_frames: frames.len(),
        gap_us: gap.as_micros(),
        results,
    };
    let mut md = format!(
        "### End to end: TactileFrame published to Adjustment received, through stability (the classifier) and experience_query\n\n\
         {}; full database; {} unstable frames of the novel objects ({} distinct), one every {} ms\n\n\
         | idle strategy | frame to adjustment p50 / p99 / p99.9 / max (us) | less classification | frame hop | classification | verdict hop | query | adjustment hop | decisions adjust / no experience / close enough |\n|---|---|---|---|---|---|---|---|---|\n",
        report.stamp.provenance(),
        n,
        report.distinct_frames,
        gap.as_millis()
    );
    for r in &report.results {
        let stage = |i: usize| {
            let s = &r.stages[i];
            format!(
                "{} us p50, {:.0}%",
                report::fmt_us(s.p50_us),
                100.0 * s.share
            )
        };
        md += &format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} / {} / {} |\n",
            r.idle,
            report::cells(&r.total),
            report::cells(&r.without_classification),
            stage(0),
            stage(1),
            stage(2),
            stage(3),
            stage(4),
            r.decisions_adjust,
            r.decisions_no_similar_experience,
            r.decisions_close_enough
        );
    }
    md += "\nStage cells: the stage's p50 and its share of the mean total; 'less classification' is the total without the stability stage (IPC and query). Target: p99 under 2 ms on the full database.\n";
    if bridge {
        md += &format!("\n'{BRIDGED}': this side on host robot, stability and experience_query on host server, each host's shared memory its own and a `tgrasp-bridge` for each (iceoryx2's zenoh tunnel over TCP on loopback): the frame hop and the adjustment hop each cross both bridges.\n");
    }
    let series: Vec<crate::plot::Series> = report
        .results
        .iter()
        .map(|r| (r.idle.clone(), r.distribution.clone()))
        .collect();
    crate::plot::distributions(
        &out.join("e2e.svg"),
        "Frame to adjustment through the real processes",
        &series,
    )?;
    md += "\n![end to end, latency distributions](e2e.svg)\n";
    report::write(out, "e2e", &report, &md)
}
