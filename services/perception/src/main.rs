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
    service: ipc::ServiceArgs,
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
    ipc::serve(&[&starts], options, || {
        for start in starts.drain()? {
            poses.send(perception.on_trial_start(&start, ipc::now_ns()))?;
        }
        Ok(())
    })?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    ipc::process::main("perception", || run(&args))
}
