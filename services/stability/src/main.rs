//! `stability`: judges every tactile frame (the analytic estimate until the classifier lands)
//! and publishes a verdict. Waits by its idle strategy
//! (`--idle`) between frames; SIGTERM or SIGINT stop it
//! cleanly with exit code 0. Invalid frames are dropped, logged and counted.

use anyhow::Result;
use clap::Parser;
use ipc::{Receiver, Sender, StabilityVerdict, TactileFrame};
use stability::StabilityEstimate;

#[derive(Parser, Debug)]
#[command(name = "stability", about = "Judges tactile frames: stable or not")]
struct Args {
    #[command(flatten)]
    service: ipc::ServiceArgs,
    /// Judged stable at or above this estimated epsilon.
    #[arg(long, default_value_t = stability::EstimateSettings::default().min_epsilon)]
    min_epsilon: f64,
}

fn run(args: &Args) -> Result<()> {
    let estimate = StabilityEstimate::new(stability::EstimateSettings {
        min_epsilon: args.min_epsilon,
        ..Default::default()
    });
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Sender<StabilityVerdict> = Sender::open(&node, &names.stability_verdict())?;
    tracing::info!(prefix = %args.service.prefix, "stability ready");
    let (mut judged, mut rejected) = (0u64, 0u64);
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    ipc::serve(&[&frames], options, || {
        // Judged in place in shared memory: the frame is never copied.
        frames.for_each(|f| {
            match estimate.judge(f, ipc::now_ns()) {
                Ok(mut v) => {
                    // Stamped when published: sent - frame_received is the judging.
                    v.header.sent_ns = ipc::now_ns();
                    verdicts.send(v)?;
                    judged += 1;
                }
                Err(e) => {
                    rejected += 1;
                    tracing::warn!("stability: dropped a tactile frame: {e}");
                }
            }
            Ok(())
        })?;
        Ok(())
    })?;
    tracing::info!(judged, rejected, "stability stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    ipc::process::main("stability", || run(&args))
}
