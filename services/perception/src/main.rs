//! `perception`: answers every trial start with the object's estimated pose (the nominal
//! pose). Waits by its idle strategy
//! (`--idle`); SIGTERM or SIGINT stop it with exit code 0.

use anyhow::Result;
use clap::Parser;
use ipc::{ObjectPoseEstimate, Receiver, Sender, TrialStart};
use perception::Perception;

#[derive(Parser, Debug)]
#[command(
    name = "perception",
    about = "Reports the object's estimated pose for each trial"
)]
struct Args {
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
}

fn run(args: &Args) -> Result<()> {
    let perception = Perception::default();
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let starts: Receiver<TrialStart> = Receiver::open(&node, &names.trial_start())?;
    let poses: Sender<ObjectPoseEstimate> = Sender::open(&node, &names.object_pose())?;
    tracing::info!(prefix = %args.service.prefix, "perception ready");
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    let (mut answered, mut rejected) = (0u64, 0u64);
    ipc::serve(&[&starts], options, || {
        for start in starts.drain()? {
            match start.validate() {
                Ok(()) => {
                    poses.send(perception.on_trial_start(&start, ipc::now_ns()))?;
                    answered += 1;
                }
                Err(e) => {
                    rejected += 1;
                    tracing::warn!("perception: dropped a trial start: {e}");
                }
            }
        }
        Ok(())
    })?;
    tracing::info!(answered, rejected, "perception stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    pipeline_process::main("perception", || run(&args))
}
