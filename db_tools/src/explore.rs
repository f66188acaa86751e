//! `tgrasp-db explore`: the hand grasps an object (with a pose error), explores the local
//! geometry around the grasp with the exploration pattern, and fits the paper's quadratic
//! patches to what it felt (Section IV-C, Fig. 3).

use anyhow::{Context, Result};
use clap::Args;
use local_geometry::{fit_patches, ContactPoint, FitSettings, Patch, RegionSettings};
use nalgebra::{Point3, Vector3};
use serde::Serialize;
use sim_hand::SimHand;
use sim_world::{PoseError, WorldSettings};
use std::path::PathBuf;
use trial::exploration::{explore, ExplorationPattern, FeltPoint};
use trial::Hand;
use world::load_object;

#[derive(Args, Debug)]
pub struct ExploreArgs {
    /// The object (see `probe --help`).
    #[arg(long, value_name = "SPEC")]
    pub object: String,
    /// Which of the object's grasps (default: its default grasp).
    #[arg(long)]
    pub grasp: Option<String>,
    /// Pose error of the object: x mm, y mm, theta degrees.
    #[arg(long, value_name = "X,Y,THETA_DEG", value_parser = crate::probe::parse_pose_error, allow_hyphen_values = true)]
    pub pose_error: Option<PoseError>,
    /// Explore in the dynamic world (light touches that can still nudge the object) rather
    /// than the quasi-static one.
    #[arg(long)]
    pub physics: bool,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Draw the points felt and the patches (three views of the hand frame) to this SVG.
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
}

#[derive(Serialize)]
struct PatchReport {
    /// `[a20, a11, a02, a10, a01, a00]` of Eq. 2 in the patch frame, mm.
    coefficients: [f64; 6],
    /// The patch's pose in the hand frame: position mm, quaternion `[w, x, y, z]`.
    frame: FrameReport,
    residual_mm: f64,
    /// Points of its region, and those kept (the rest were outliers).
    points: usize,
    inliers: usize,
    /// The region the inliers cover in the patch frame, `[u_min, u_max, v_min, v_max]`, mm.
    region_mm: [f64; 4],
    /// Principal curvatures at its centre, 1/mm (negative: convex, seen from outside).
    principal_curvatures: [f64; 2],
    /// Pads that felt it (0..=2 fingertips F1..F3, 3 the palm).
    pads: Vec<u8>,
}

#[derive(Serialize)]
struct FrameReport {
    position_mm: [f64; 3],
    quaternion_wxyz: [f64; 4],
}

#[derive(Serialize)]
struct ExploreReport {
    object: String,
    pose_error: PoseError,
    physics: bool,
    moves: usize,
    blocked_moves: usize,
    points_felt: usize,
    patches: Vec<PatchReport>,
    /// Regions that gave no patch, and why.
    failed_regions: Vec<String>,
    /// The grasp planned on the patches, as the local-geometry path would answer: the hand
    /// motion from the explored grasp's goal (hand frame).
    plan: PlanReport,
}

#[derive(Serialize)]
#[serde(rename_all = "snake_case", tag = "outcome")]
enum PlanReport {
    Planned {
        position_mm: [f32; 3],
        quaternion_wxyz: [f32; 4],
        spread_change_rad: f32,
        epsilon_on_patches: f64,
        planning_ms: f64,
    },
    None {
        why: String,
        planning_ms: f64,
    },
}

fn report(p: &Patch) -> PatchReport {
    let q = p.frame.rotation.quaternion();
    let (k1, k2) = p.principal_curvatures();
    PatchReport {
        coefficients: p.quadratic.coefficients,
        frame: FrameReport {
            position_mm: p.frame.translation.vector.into(),
            quaternion_wxyz: [q.w, q.i, q.j, q.k],
        },
        residual_mm: p.residual_mm,
        points: p.points,
        inliers: p.inliers,
        region_mm: p.region,
        principal_curvatures: [k1, k2],
        pads: p.pads.clone(),
    }
}

/// The felt points as the fitting takes them.
pub fn contact_points(points: &[FeltPoint]) -> Vec<ContactPoint> {
    points
        .iter()
        .map(|p| ContactPoint {
            position: Point3::from(p.position),
            pad_normal: Vector3::from(p.pad_normal),
            pad: p.pad,
        })
        .collect()
}

pub fn run(args: &ExploreArgs) -> Result<()> {
    let item = load_object(&args.object, &world::default_objects_dir())?;
    let grasp = item.grasp(args.grasp.as_deref())?.to_pose()?;
    let error = args.pose_error.unwrap_or_default();
    let mut hand =
        SimHand::in_default_world(item.object.clone(), error, item.on_table, args.physics);
    hand.guarded_move(
        &grasp.hand_in_object,
        grasp.spread,
        WorldSettings::default().closure.approach_backoff_mm,
    )
    .with_context(|| format!("grasping {} with pose error {error}", item.spec))?;
    hand.close()?;
    // As the trial loop does: the points in the hand frame of the grasp's goal (world; the
    // object's nominal pose is the origin).
    let goal = grasp.hand_in_object;
    let found = explore(
        &mut hand,
        &goal,
        &goal,
        grasp.spread,
        &ExplorationPattern::default(),
    )?;
    let (patches, failures) = fit_patches(
        &contact_points(&found.points),
        &RegionSettings::default(),
        &FitSettings::default(),
    );
    let message = found.to_message(ipc::Header::default(), grasp.spread, &goal, item.on_table);
    let (plan, _, took_ns) =
        advice::patches::answer_exploration(&message, &advice::LocalGeometrySettings::default());
    let plan = match plan {
        Ok(p) => {
            let q = p.motion.rotation.quaternion();
            PlanReport::Planned {
                position_mm: p.motion.translation.vector.into(),
                quaternion_wxyz: [q.w, q.i, q.j, q.k],
                spread_change_rad: p.spread_change,
                epsilon_on_patches: p.epsilon,
                planning_ms: took_ns as f64 / 1e6,
            }
        }
        Err(e) => PlanReport::None {
            why: e.to_string(),
            planning_ms: took_ns as f64 / 1e6,
        },
    };
    if let Some(path) = &args.svg {
        let drawing = crate::svg::draw_patches(&found.points, &patches, &item.spec);
        std::fs::write(path, drawing).with_context(|| format!("writing {}", path.display()))?;
    }
    let out = ExploreReport {
        object: item.spec.clone(),
        pose_error: error,
        physics: args.physics,
        moves: found.moves,
        blocked_moves: found.blocked_moves,
        points_felt: found.points.len(),
        patches: patches.iter().map(report).collect(),
        failed_regions: failures.iter().map(|e| e.to_string()).collect(),
        plan,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        println!(
            "{}: {} moves ({} blocked), {} points felt, {} patches",
            out.object,
            out.moves,
            out.blocked_moves,
            out.points_felt,
            out.patches.len()
        );
        for (i, p) in out.patches.iter().enumerate() {
            println!(
                "  patch {i}: pads {:?}, {} of {} points, residual {:.2} mm, curvatures {:.4} {:.4} /mm",
                p.pads,
                p.inliers,
                p.points,
                p.residual_mm,
                p.principal_curvatures[0],
                p.principal_curvatures[1]
            );
        }
        for f in &out.failed_regions {
            println!("  no patch: {f}");
        }
        match &out.plan {
            PlanReport::Planned {
                position_mm,
                epsilon_on_patches,
                planning_ms,
                ..
            } => println!(
                "  planned on the patches: move {position_mm:?} mm, epsilon {epsilon_on_patches:.3} ({planning_ms:.0} ms)"
            ),
            PlanReport::None { why, planning_ms } => {
                println!("  no plan ({planning_ms:.0} ms): {why}")
            }
        }
    }
    Ok(())
}
