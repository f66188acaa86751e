//! `hand_executor`: owns the (simulated) world and runs each trial: grasps on command,
//! publishes what the hand feels, adjusts on answers, lifts, shakes and reports. Waits by
//! its idle strategy (`--idle`); SIGTERM or SIGINT stop it with exit code 0.

use anyhow::Result;
use clap::Parser;
use hand_executor::{Executor, Outgoing};
use ipc::{
    Adjustment, ExplorationResult, GraspCommand, Receiver, Sender, StabilityVerdict, TactileFrame,
    TrialReport, TrialSetup,
};
use sim_hand::SimHand;
use std::sync::Arc;
use trial::LoopSettings;

// The grasp planner's arguments too: see there.
#[derive(Parser, Debug)]
#[command(
    name = "hand_executor",
    about = "Runs trials on the simulated hand and world"
)]
struct Args {
    #[command(flatten)]
    service: pipeline_process::ServiceArgs,
    #[command(flatten)]
    experiment: config::ExperimentArgs,
}

fn run(args: &Args) -> Result<()> {
    let (experiment, dir) = args.experiment.load()?;
    let objects = experiment
        .objects
        .iter()
        .map(|spec| {
            world::load_object(spec, &dir).map(|item| (Arc::clone(&item.object), item.on_table))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let (physics, dynamics, thresholds) =
        (experiment.physics, experiment.dynamics, experiment.score);
    let make_hand = move |setup: &TrialSetup| {
        let (object, table) = objects.get(setup.object as usize)?;
        let (object, error) = (Arc::clone(object), sim_hand::pose_error_of(setup));
        Some(match physics {
            config::Physics::QuasiStatic => SimHand::new(object, error, *table, Default::default()),
            config::Physics::Dynamic => SimHand::dynamic(
                object,
                error,
                *table,
                Default::default(),
                dynamics,
                thresholds,
            ),
        })
    };
    let settings = LoopSettings {
        max_adjustments: experiment.max_adjustments as u32,
        ..Default::default()
    };
    settings.validate()?;
    let mut executor = Executor::new(make_hand, settings);
    let settings = executor.settings;
    let (node, names) = ipc::open_node(&args.service.prefix)?;
    // The set-up, with the simulated truth, comes on a service only this process reads.
    let setups: Receiver<TrialSetup> = Receiver::open(&node, &names.trial_setup())?;
    let commands: Receiver<GraspCommand> = Receiver::open(&node, &names.grasp_command())?;
    let verdicts: Receiver<StabilityVerdict> = Receiver::open(&node, &names.stability_verdict())?;
    let answers: Receiver<Adjustment> = Receiver::open(&node, &names.adjustment())?;
    let frames: Sender<TactileFrame> = Sender::open(&node, &names.tactile_frame())?;
    let explorations: Sender<ExplorationResult> = Sender::open(&node, &names.exploration())?;
    let reports: Sender<TrialReport> = Sender::open(&node, &names.trial_report())?;
    tracing::info!(prefix = %args.service.prefix, "hand_executor ready");
    let inboxes: [&dyn ipc::Inbox; 4] = [&setups, &commands, &verdicts, &answers];
    let options = ipc::ServeOptions {
        idle: args.service.idle,
        // Wake up often enough to notice an overdue reply within a tenth of its deadline.
        tick: Some(std::time::Duration::from_millis(
            (settings.reply_deadline_ms / 10).max(10),
        )),
    };
    ipc::serve(&inboxes, options, || {
        let mut out = executor.on_tick(ipc::now_ns());
        for s in setups.drain()? {
            out.extend(executor.on_trial_setup(&s));
        }
        for c in commands.drain()? {
            out.extend(executor.on_command(&c));
        }
        for v in verdicts.drain()? {
            out.extend(executor.on_verdict(&v));
        }
        for a in answers.drain()? {
            out.extend(executor.on_adjustment(&a));
        }
        for o in out {
            match o {
                Outgoing::Frame(f) => frames.send(f)?,
                Outgoing::Exploration(e) => {
                    tracing::debug!(
                        trial = e.header.trial,
                        moves = e.moves,
                        points = e.point_count,
                        "explored the local geometry"
                    );
                    explorations.send(*e)?
                }
                Outgoing::Report(r) => {
                    tracing::info!(
                        trial = r.header.trial,
                        score = r.score,
                        adjustments = r.adjustments,
                        reason = r.reason().map_or("?", |x| x.name()),
                        "trial done"
                    );
                    reports.send(r)?
                }
            }
        }
        Ok(())
    })?;
    tracing::info!(rejected = ?executor.rejected, "hand_executor stopping");
    Ok(())
}

fn main() -> std::process::ExitCode {
    let args = Args::parse();
    pipeline_process::main("hand_executor", || run(&args))
}
