//! `tgrasp-db plan`: plan grasps on one object with the eigengrasp planner.

use anyhow::{Context, Result};
use clap::Args;
use nalgebra::Isometry3;
use planner::{ObjectTarget, PlannerSettings};
use serde::Serialize;
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::path::PathBuf;

#[derive(Args, Debug)]
pub struct PlanArgs {
    /// The object: box:width=W,depth=D,height=H | cylinder:diameter=D,height=H |
    /// ellipsoid:a=A,b=B,c=C | sphere:diameter=D | novel:NAME | mesh:PATH[,scale=S].
    #[arg(long, value_name = "SPEC")]
    pub object: String,
    /// Seed of the search (the same seed gives the same plan).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Wall-clock cap of the search, ms.
    #[arg(long, value_name = "N", default_value_t = PlannerSettings::default().budget_ms, value_parser = config::parse_budget_ms)]
    pub budget_ms: u64,
    /// How many distinct grasps to report, best first.
    #[arg(long, value_name = "K", default_value_t = 3)]
    pub top: usize,
    #[command(flatten)]
    pub placement: crate::probe::ObjectPlacement,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also draw the best grasp (hand, object, active cells) in three views to this SVG file.
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Also run each grasp in the dynamic world, the object where it was planned on (rapier:
    /// close to touch, squeeze, lift 100 mm, shake +-60 deg twice), and report the paper's
    /// score beside the quasi-static analysis the planner judged it by.
    #[arg(long)]
    pub physics: bool,
}

#[derive(Serialize)]
struct GraspJson {
    /// Hand (palm) pose in the object frame.
    hand_pose: crate::probe::PoseJson,
    /// Spread of F1/F2, radians.
    spread: f32,
    epsilon: f64,
    force_closure: bool,
    lift_ok: bool,
    shake_ok: bool,
    /// Share of the object displacements it still holds under (null: not checked).
    robustness: Option<f32>,
    /// The dynamic world's outcome (with --physics).
    #[serde(skip_serializing_if = "Option::is_none")]
    physics: Option<crate::probe::PhysicsReport>,
}

#[derive(Serialize)]
struct PlanJson {
    grasps: Vec<GraspJson>,
    /// The whole search, ms.
    planning_ms: f64,
    /// When the first grasp that holds was found, ms.
    first_grasp_ms: f64,
    /// The budget cut the search short.
    budget_reached: bool,
    closures: usize,
    /// Of the grasps, how many score 1 in the dynamic world (with --physics).
    #[serde(skip_serializing_if = "Option::is_none")]
    dynamic_score_1: Option<usize>,
}

pub fn run(args: &PlanArgs) -> Result<()> {
    let (item, table) = args.placement.load(&args.object)?;
    let world_settings = WorldSettings::default();
    let settings = PlannerSettings {
        seed: args.seed,
        budget_ms: args.budget_ms,
        top_k: args.top,
        quality: world_settings.quality,
        ..PlannerSettings::default()
    };
    let target = ObjectTarget::new(
        item.object.clone(),
        Isometry3::identity(),
        table,
        world_settings.closure,
    );
    let plan = target
        .plan(&settings)
        .with_context(|| format!("planning on {}", item.spec))?;
    if let Some(path) = &args.svg {
        let best = &plan.grasps[0];
        let sim = SimWorld::new(
            item.object.clone(),
            PoseError::default(),
            table,
            world_settings,
        );
        let outcome = sim
            .execute(&best.hand_pose, best.spread)
            .with_context(|| format!("replaying the best grasp on {}", item.spec))?;
        let drawing = crate::svg::draw_grasp(
            &sim.scene,
            &outcome,
            &format!("{} / planned (seed {})", item.spec, args.seed),
        );
        std::fs::write(path, drawing).with_context(|| format!("writing {}", path.display()))?;
    }
    let physics: Vec<Option<crate::probe::PhysicsReport>> = plan
        .grasps
        .iter()
        .map(|g| {
            args.physics
                .then(|| {
                    crate::probe::run_physics(
                        &item,
                        PoseError::default(),
                        table,
                        world_settings,
                        &g.hand_pose,
                        g.spread,
                    )
                    .map(|(report, _, _)| report)
                })
                .transpose()
        })
        .collect::<Result<_>>()?;
    let dynamic_score_1 = args
        .physics
        .then(|| physics.iter().flatten().filter(|p| p.score == 1.0).count());
    if args.json {
        let report = PlanJson {
            grasps: plan
                .grasps
                .iter()
                .zip(physics)
                .map(|(g, physics)| GraspJson {
                    hand_pose: crate::probe::pose_json(&g.hand_pose),
                    spread: g.spread,
                    epsilon: g.analysis.epsilon,
                    force_closure: g.analysis.force_closure,
                    lift_ok: g.analysis.lift_ok,
                    shake_ok: g.analysis.shake_ok,
                    robustness: g.robustness,
                    physics,
                })
                .collect(),
            planning_ms: plan.planning_ms,
            first_grasp_ms: plan.first_grasp_ms,
            budget_reached: plan.budget_reached,
            closures: plan.closures,
            dynamic_score_1,
        };
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "object        {}  (seed {}, table {})",
            item.spec,
            args.seed,
            if table { "on" } else { "off" }
        );
        println!(
            "search        {:.0} ms, {} chains, {} closures ({} on the convex stand-in); first grasp at {:.0} ms{}",
            plan.planning_ms,
            plan.chains,
            plan.closures,
            plan.screening_closures,
            plan.first_grasp_ms,
            if plan.budget_reached { " (budget reached)" } else { "" }
        );
        for (i, (g, physics)) in plan.grasps.iter().zip(&physics).enumerate() {
            let t = g.hand_pose.translation.vector;
            let z = g.hand_pose.rotation * nalgebra::Vector3::z();
            println!(
                "grasp {}       palm ({:.1}, {:.1}, {:.1}) mm, approach ({:.2}, {:.2}, {:.2}), spread {:.1} deg, epsilon {:.4}, force closure {}, lift {}, shake {}, holds displaced {}",
                i + 1,
                t.x, t.y, t.z, z.x, z.y, z.z,
                g.spread.to_degrees(),
                g.analysis.epsilon,
                g.analysis.force_closure,
                g.analysis.lift_ok,
                g.analysis.shake_ok,
                g.robustness.map_or("not checked".to_string(), |r| format!("{:.0}%", 100.0 * r))
            );
            if let Some(p) = physics {
                println!("  physics     {}", p.describe());
            }
        }
        if let Some(n) = dynamic_score_1 {
            println!(
                "dynamic       {n} of {} grasps score 1 in the dynamic world",
                plan.grasps.len()
            );
        }
    }
    Ok(())
}
