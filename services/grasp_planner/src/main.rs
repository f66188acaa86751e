//! `grasp_planner`: turns each object pose estimate into a grasp command from the object's
//! predefined grasp (objects as listed in the experiment config). Waits by its idle strategy
//! (`--idle`); SIGTERM or SIGINT stop it with exit code 0.

use anyhow::Result;
use clap::Parser;
use grasp_planner::GraspPlanner;
use ipc::{GraspCommand, ObjectPoseEstimate, Receiver, Sender};
use std::path::PathBuf;

#[derive(Parser, Debug)]
#[command(
    name = "grasp_planner",
    about = "Plans the hand pose of each trial's grasp"
)]
struct Args {
    #[command(flatten)]
    service: ipc::ServiceArgs,
    /// The experiment config: its object list gives each object's predefined grasp.
    #[arg(long, default_value = "configs/experiment.toml")]
    experiment: PathBuf,
    /// Folder with the novel-object files.
    #[arg(long)]
    objects_dir: Option<PathBuf>,
}

fn run(args: &Args) -> Result<()> {
    let experiment = config::ExperimentConfig::load(&args.experiment)?;
    let dir = args
        .objects_dir
        .clone()
        .unwrap_or_else(world::default_objects_dir);
    let planner = GraspPlanner::from_objects(&experiment.objects, &dir)?;
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let poses: Receiver<ObjectPoseEstimate> = Receiver::open(&node, &names.object_pose())?;
    let commands: Sender<GraspCommand> = Sender::open(&node, &names.grasp_command())?;
    tracing::info!(prefix = %args.service.prefix, objects = experiment.objects.len(), "grasp_planner ready");
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    ipc::serve(&[&poses], options, || {
        for pose in poses.drain()? {
            match planner.on_pose(&pose, ipc::now_ns()) {
                Ok(c) => commands.send(c)?,
                Err(e) => tracing::warn!("grasp_planner: dropped a pose estimate: {e}"),
            }
        }
        Ok(())
    })?;
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    ipc::process::main("grasp_planner", || run(&args))
}
