//! `stability`: judges every tactile frame (the analytic estimate until the classifier lands)
//! and publishes a verdict. Blocks on a WaitSet between frames; SIGTERM or SIGINT stop it
//! cleanly with exit code 0. Invalid frames are dropped, logged and counted.

use anyhow::Result;
use clap::Parser;
use iceoryx2::prelude::{CallbackProgression, NodeBuilder, WaitSetBuilder};
use ipc::{Receiver, Sender, ServiceNames, StabilityVerdict, TactileFrame, Transport};
use stability::StabilityEstimate;
use std::time::{SystemTime, UNIX_EPOCH};

#[derive(Parser, Debug)]
#[command(name = "stability", about = "Judges tactile frames: stable or not")]
struct Args {
    /// Prefix of the pipeline's service names and shared-memory files.
    #[arg(long, default_value = "tgrasp")]
    prefix: String,
    /// Judged stable at or above this estimated epsilon.
    #[arg(long, default_value_t = stability::EstimateSettings::default().min_epsilon)]
    min_epsilon: f64,
}

fn now_ns() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_nanos() as u64)
}

fn run(args: &Args) -> Result<()> {
    let estimate = StabilityEstimate::new(stability::EstimateSettings {
        min_epsilon: args.min_epsilon,
        ..Default::default()
    });
    let names = ServiceNames::new(&args.prefix).map_err(anyhow::Error::msg)?;
    let config = ipc::pipeline_config(&args.prefix).map_err(anyhow::Error::msg)?;
    let node = NodeBuilder::new()
        .config(&config)
        .create::<Transport>()
        .map_err(|e| anyhow::anyhow!("creating the iceoryx2 node: {e:?}"))?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Sender<StabilityVerdict> = Sender::open(&node, &names.stability_verdict())?;
    let waitset = WaitSetBuilder::new()
        .create::<Transport>()
        .map_err(|e| anyhow::anyhow!("creating the WaitSet: {e:?}"))?;
    let _guard = waitset
        .attach_notification(&frames.listener)
        .map_err(|e| anyhow::anyhow!("attaching frames: {e:?}"))?;
    println!("ready");
    tracing::info!(prefix = %args.prefix, "stability ready");
    let (mut judged, mut rejected) = (0u64, 0u64);
    let mut failure: Option<anyhow::Error> = None;
    let result = waitset.wait_and_process(|_| {
        let mut step = || -> Result<()> {
            for f in frames.drain()? {
                match estimate.judge(&f, now_ns()) {
                    Ok(v) => {
                        verdicts.send(v)?;
                        judged += 1;
                    }
                    Err(e) => {
                        rejected += 1;
                        tracing::warn!("stability: dropped a tactile frame: {e}");
                    }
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
    result.map_err(|e| anyhow::anyhow!("waiting for frames: {e:?}"))?;
    tracing::info!(judged, rejected, "stability stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "info".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(&Args::parse()) {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("stability: error: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}
