//! `experience_query`: maps the experience database once, then answers every unstable
//! stability verdict with Algorithm 1 on the frame it judged. Waits by its idle strategy
//! (`--idle`, default block); SIGTERM or SIGINT stop it cleanly with exit code 0.

use anyhow::Result;
use clap::Parser;
use experience::query::QuerySettings;
use experience_query::ExperienceQueryService;
use ipc::{Adjustment, ExplorationResult, Receiver, Sender, StabilityVerdict, TactileFrame};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "experience_query",
    about = "Answers unstable tactile frames with hand adjustments from the experience database"
)]
struct Args {
    /// The experience database (tgrasp-db build).
    #[arg(long, default_value = "data/experience.rkyv")]
    db: PathBuf,
    /// Far from all experience, answer "no similar experience" at once instead of asking
    /// the hand to explore and planning on the local geometry it feels (the paper's Section
    /// IV-C).
    #[arg(long)]
    no_local_geometry: bool,
    /// Algorithm 1's t1: closer than this (Eq. 1) to a stable grasp is close enough.
    #[arg(long, default_value_t = QuerySettings::default().t1)]
    t1: f32,
    /// Algorithm 1's t2: farther than this from all experience is no similar experience.
    #[arg(long, default_value_t = QuerySettings::default().t2)]
    t2: f32,
    /// Compare only with stable grasps whose approach made an angle with gravity within this
    /// many degrees of the actual grasp's (from its frame's hand pose; 180: with all).
    #[arg(long, default_value_t = QuerySettings::default().max_approach_tilt_deg)]
    max_approach_tilt_deg: f32,
    /// Threads one query searches on (default: 2, or 1 on a one-core machine). The
    /// pipeline's stages run one after another, so while the query runs the other
    /// processes wait for it and a second core is free; the answer does not depend on it.
    #[arg(long)]
    threads: Option<usize>,
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
}

fn run(args: &Args) -> Result<()> {
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get().min(2)));
    let settings = QuerySettings {
        t1: args.t1,
        t2: args.t2,
        max_approach_tilt_deg: args.max_approach_tilt_deg,
        threads,
        ..QuerySettings::default()
    };
    if let Err((field, why)) = settings.validate() {
        anyhow::bail!("--{field} {why}");
    }
    // Checked whole (checksum, build hash, offsets) before anything is served; the check
    // reads every byte, which also maps the pages in before the first query.
    let db = experience::ExperienceDb::open(&args.db)?;
    let local = (!args.no_local_geometry).then(Default::default);
    let mut service = ExperienceQueryService::new(db, settings).with_local_geometry(local);
    tracing::debug!(limits = ?service.limits(), "experience database verified");
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Receiver<StabilityVerdict> = Receiver::open(&node, &names.stability_verdict())?;
    let explorations: Receiver<ExplorationResult> = Receiver::open(&node, &names.exploration())?;
    let adjustments: Sender<Adjustment> = Sender::open(&node, &names.adjustment())?;
    tracing::info!(prefix = %args.service.prefix, db = %args.db.display(), t1 = args.t1, t2 = args.t2, threads, "experience_query ready");
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    ipc::serve(&[&frames, &verdicts, &explorations], options, || {
        // Whatever woke us, frames first: a verdict refers to a frame sent before it.
        for f in frames.drain()? {
            if let Err(e) = service.on_frame(&f) {
                tracing::warn!("experience_query: dropped a tactile frame: {e}");
            }
        }
        for v in verdicts.drain()? {
            match service.on_verdict(&v, ipc::now_ns()) {
                Ok(Some(mut a)) => {
                    // Stamped when published: sent - verdict_received is the query.
                    a.header.sent_ns = ipc::now_ns();
                    adjustments.send(a)?
                }
                Ok(None) => {}
                Err(e) => tracing::warn!("experience_query: dropped a verdict: {e}"),
            }
        }
        for e in explorations.drain()? {
            match service.on_exploration(&e, ipc::now_ns()) {
                Ok(mut a) => {
                    a.header.sent_ns = ipc::now_ns();
                    adjustments.send(a)?
                }
                Err(e) => tracing::warn!("experience_query: dropped an exploration: {e}"),
            }
        }
        Ok(())
    })?;
    tracing::info!(counters = ?service.counters, "experience_query stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    pipeline_process::main("experience_query", || run(&args))
}
