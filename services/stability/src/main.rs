//! `stability`: judges every tactile frame and publishes a verdict: `--judge classifier`
//! loads the learned model (`--model`, refused with a one-line error naming the file when
//! damaged or of another version), `--judge analytic` (the default of the binary alone; the
//! launcher passes the pipeline config's choice, the classifier by default) computes the
//! Ferrari-Canny estimate. Waits by its idle strategy
//! (`--idle`) between frames; SIGTERM or SIGINT stop it
//! cleanly with exit code 0. Invalid frames are dropped, logged and counted.

use anyhow::Result;
use clap::Parser;
use ipc::{Receiver, Sender, StabilityVerdict, TactileFrame};
use stability::{Judge, StabilityEstimate, StabilityModel};
use std::path::PathBuf;

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq)]
enum JudgeArg {
    /// The learned classifier (`--model`).
    Classifier,
    /// The analytic estimate (`--min-epsilon`).
    Analytic,
}

#[derive(Parser, Debug)]
#[command(name = "stability", about = "Judges tactile frames: stable or not")]
struct Args {
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
    /// How frames are judged.
    #[arg(long, value_enum, default_value_t = JudgeArg::Analytic)]
    judge: JudgeArg,
    /// The classifier's model file.
    #[arg(long, default_value = "models/stability-v2.model")]
    model: PathBuf,
    /// The analytic estimate: judged stable at or above this estimated epsilon.
    #[arg(long, default_value_t = stability::EstimateSettings::default().min_epsilon)]
    min_epsilon: f64,
}

fn run(args: &Args) -> Result<()> {
    let judge = match args.judge {
        JudgeArg::Classifier => Judge::Classifier(Box::new(StabilityModel::load(&args.model)?)),
        JudgeArg::Analytic => {
            Judge::Analytic(StabilityEstimate::new(stability::EstimateSettings {
                min_epsilon: args.min_epsilon,
                ..Default::default()
            }))
        }
    };
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let frames: Receiver<TactileFrame> = Receiver::open(&node, &names.tactile_frame())?;
    let verdicts: Sender<StabilityVerdict> = Sender::open(&node, &names.stability_verdict())?;
    tracing::info!(prefix = %args.service.prefix, judge = ?args.judge, "stability ready");
    let (mut judged, mut rejected) = (0u64, 0u64);
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    ipc::serve(&[&frames], options, || {
        // Judged in place in shared memory: the frame is never copied.
        frames.for_each(|f| {
            match judge.judge(f, ipc::now_ns()) {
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
    pipeline_process::main("stability", || run(&args))
}
