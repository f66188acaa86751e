//! `grasp_planner`: turns each object pose estimate into a grasp command from the object's
//! predefined grasp, or one planned on its model (objects and grasp source as the experiment
//! config says). Waits by its idle strategy
//! (`--idle`); SIGTERM or SIGINT stop it with exit code 0.

use anyhow::Result;
use clap::Parser;
use grasp_planner::GraspPlanner;
use ipc::{GraspCommand, ObjectPoseEstimate, Receiver, Sender};

// The hand executor's arguments too (the duplicates tool pairs them): the two processes that
// read the experiment config; a shared struct would be a crate edge for two fields.
#[derive(Parser, Debug)]
#[command(
    name = "grasp_planner",
    about = "Plans the hand pose of each trial's grasp"
)]
struct Args {
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
    #[command(flatten)]
    experiment: config::ExperimentArgs,
}

fn run(args: &Args) -> Result<()> {
    let (experiment, dir) = args.experiment.load()?;
    let settings = planner::PlannerSettings {
        seed: experiment.planner.seed,
        budget_ms: experiment.planner.budget_ms,
        ..planner::PlannerSettings::default()
    };
    let planner = GraspPlanner::from_experiment(
        &experiment.objects,
        &dir,
        experiment.grasp,
        settings,
        &experiment.checked_grasps,
    )?;
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    let poses: Receiver<ObjectPoseEstimate> = Receiver::open(&node, &names.object_pose())?;
    let commands: Sender<GraspCommand> = Sender::open(&node, &names.grasp_command())?;
    tracing::info!(prefix = %args.service.prefix, objects = experiment.objects.len(), "grasp_planner ready");
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        tick: None,
    };
    let (mut planned, mut rejected) = (0u64, 0u64);
    ipc::serve(&[&poses], options, || {
        for pose in poses.drain()? {
            match planner.on_pose(&pose, ipc::now_ns()) {
                Ok(c) => {
                    commands.send(c)?;
                    planned += 1;
                }
                Err(e) => {
                    rejected += 1;
                    tracing::warn!("grasp_planner: dropped a pose estimate: {e}");
                }
            }
        }
        Ok(())
    })?;
    tracing::info!(planned, rejected, "grasp_planner stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    pipeline_process::main("grasp_planner", || run(&args))
}
