//! `experience_query`: maps the experience database once, then answers every unstable
//! stability verdict with Algorithm 1 on the frame it judged. Blocks on a WaitSet between
//! messages (no busy polling); SIGTERM or SIGINT stop it cleanly with exit code 0.

use anyhow::{Context, Result};
use clap::Parser;
use experience::query::QuerySettings;
use experience_query::ExperienceQueryService;
use iceoryx2::prelude::{CallbackProgression, NodeBuilder, WaitSetBuilder};
use ipc::{Adjustment, Receiver, Sender, ServiceNames, StabilityVerdict, TactileFrame, Transport};
use std::path::PathBuf;
use std::time::{SystemTime, UNIX_EPOCH};

#[derive(Parser, Debug)]
#[command(
    name = "experience_query",
    about = "Answers unstable tactile frames with hand adjustments from the experience database"
)]
struct Args {
    /// The experience database (tgrasp-db build).
    #[arg(long, default_value = "data/experience.rkyv")]
    db: PathBuf,
    /// Prefix of the pipeline's service names and shared-memory files.
    #[arg(long, default_value = "tgrasp")]
    prefix: String,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn run(args: &Args) -> Result<()> {
    let db = experience::ExperienceDb::open(&args.db)?;
    let mut service = ExperienceQueryService::new(db, QuerySettings::default());
    let names = ServiceNames::new(&args.prefix).map_err(anyhow::Error::msg)?;
    let config = ipc::pipeline_config(&args.prefix).map_err(anyhow::Error::msg)?;
    let node = NodeBuilder::new()
        .config(&config)
        .create::<Transport>()
        .map_err(|e| anyhow::anyhow!("creating the iceoryx2 node: {e:?}"))?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Receiver<StabilityVerdict> = Receiver::open(&node, &names.stability_verdict())?;
    let adjustments: Sender<Adjustment> = Sender::open(&node, &names.adjustment())?;
    let waitset = WaitSetBuilder::new()
        .create::<Transport>()
        .map_err(|e| anyhow::anyhow!("creating the WaitSet: {e:?}"))?;
    let _frame_guard = waitset
        .attach_notification(&frames.listener)
        .map_err(|e| anyhow::anyhow!("attaching frames: {e:?}"))?;
    let _verdict_guard = waitset
        .attach_notification(&verdicts.listener)
        .map_err(|e| anyhow::anyhow!("attaching verdicts: {e:?}"))?;
    // The launcher waits for this line before it starts the processes that depend on us.
    println!("ready");
    tracing::info!(prefix = %args.prefix, db = %args.db.display(), "experience_query ready");
    let mut failure: Option<anyhow::Error> = None;
    let result = waitset.wait_and_process(|_| {
        // Whatever woke us, frames first: a verdict refers to a frame sent before it.
        let mut step = || -> Result<()> {
            for f in frames.drain()? {
                if let Err(e) = service.on_frame(&f) {
                    tracing::warn!("experience_query: dropped a tactile frame: {e}");
                }
            }
            for v in verdicts.drain()? {
                match service.on_verdict(&v, now_ns()) {
                    Ok(Some(a)) => adjustments.send(a)?,
                    Ok(None) => {}
                    Err(e) => tracing::warn!("experience_query: dropped a verdict: {e}"),
                }
            }
            Ok(())
        };
        match step() {
            Ok(()) => CallbackProgression::Continue,
            Err(e) => {
                failure = Some(e);
                CallbackProgression::Stop
            }
        }
    });
    if let Some(e) = failure {
        return Err(e);
    }
    result.map_err(|e| anyhow::anyhow!("waiting for messages: {e:?}"))?;
    tracing::info!(counters = ?service.counters, "experience_query stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let args = Args::parse();
    match run(&args).with_context(|| "experience_query") {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("experience_query: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
