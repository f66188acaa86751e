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
    #[command(flatten)]
    service: ipc::ServiceArgs,
}

fn run(args: &Args) -> Result<()> {
    let db = experience::ExperienceDb::open(&args.db)?;
    // Pages mapped in now, not faulted in by the first queries.
    let pages = db.prefault();
    tracing::debug!(pages, "experience database mapped in");
    let local = (!args.no_local_geometry).then(Default::default);
    let mut service =
        ExperienceQueryService::new(db, QuerySettings::default()).with_local_geometry(local);
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Receiver<StabilityVerdict> = Receiver::open(&node, &names.stability_verdict())?;
    let explorations: Receiver<ExplorationResult> = Receiver::open(&node, &names.exploration())?;
    let adjustments: Sender<Adjustment> = Sender::open(&node, &names.adjustment())?;
    tracing::info!(prefix = %args.service.prefix, db = %args.db.display(), "experience_query ready");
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
    ipc::process::main("experience_query", || run(&args))
}
