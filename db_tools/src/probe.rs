//! `tgrasp-db probe`: one grasp on one object, with an optional pose error.

use anyhow::{Context, Result};
use clap::Args;
use nalgebra::Isometry3;
use serde::Serialize;
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::path::PathBuf;
use world::{load_object, CatalogObject};

#[derive(Args, Debug)]
pub struct ProbeArgs {
    /// The object: box:width=W,depth=D,height=H | cylinder:diameter=D,height=H |
    /// ellipsoid:a=A,b=B,c=C | sphere:diameter=D | novel:NAME | mesh:PATH[,scale=S]
    /// (dimensions in mm).
    #[arg(long, value_name = "SPEC")]
    pub object: String,
    /// Which of the object's grasps (primitives: side, top; novel objects: as in their file).
    /// Default: the object's default grasp.
    #[arg(long, value_name = "NAME")]
    pub grasp: Option<String>,
    /// Pose error of the object: x mm, y mm, theta degrees (about the table normal).
    #[arg(long, value_name = "X,Y,THETA_DEG", value_parser = parse_pose_error, allow_hyphen_values = true)]
    pub pose_error: Option<PoseError>,
    /// Override the grasp's spread, degrees.
    #[arg(long, value_name = "D", allow_hyphen_values = true)]
    pub spread_deg: Option<f32>,
    /// Friction coefficient between the hand and the object.
    #[arg(long, value_name = "MU")]
    pub friction: Option<f32>,
    #[command(flatten)]
    pub placement: ObjectPlacement,
    /// Print the result as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Also draw the grasp (hand, object, active cells) in three views to this SVG file
    /// (with --physics: the dynamic closure, the object where the fingers left it).
    #[arg(long, value_name = "FILE")]
    pub svg: Option<PathBuf>,
    /// Also run the grasp in the dynamic world (rapier: closure that can push the object,
    /// lift 100 mm, shake +-60 deg twice) and print its measured outcome beside the
    /// quasi-static one.
    #[arg(long)]
    pub physics: bool,
}

/// Where the object's files are and whether the table is there: probe's and plan's.
#[derive(Args, Debug, Clone)]
pub struct ObjectPlacement {
    /// Whether the table (z = 0) blocks the hand: on or off. Default: on for novel objects
    /// and meshes, off for primitives (grasped alone, as the paper's database was built).
    #[arg(long, value_name = "on|off", value_parser = parse_on_off)]
    pub table: Option<bool>,
    /// Folder with the novel-object files.
    #[arg(long, value_name = "DIR")]
    pub objects_dir: Option<PathBuf>,
}

impl ObjectPlacement {
    /// The object of `spec` and whether the table blocks the hand (the catalog's default
    /// unless `--table` says).
    pub fn load(&self, spec: &str) -> Result<(CatalogObject, bool)> {
        let dir = self
            .objects_dir
            .clone()
            .unwrap_or_else(world::default_objects_dir);
        let item = load_object(spec, &dir)?;
        let table = self.table.unwrap_or(item.on_table);
        Ok((item, table))
    }
}

/// The dynamic world's outcome of the same grasp.
#[derive(Serialize)]
pub(crate) struct PhysicsReport {
    /// The paper's score, measured: 1 held, moving at most 5 mm / 5 deg during the closure
    /// (in the world) and from the squeeze to the end of the shake (in the hand); 0.5 held but
    /// moving more; 0 dropped.
    pub(crate) score: f32,
    /// Largest displacement and rotation in the hand from the start of the squeeze on.
    max_displacement_mm: f32,
    max_rotation_deg: f32,
    /// How far the closure to touch pushed the object (its centre of mass), mm, and turned
    /// it, deg, in the world.
    closure_push_mm: f32,
    closure_turn_deg: f32,
    /// `closure`, `squeeze`, `lift` or `shake`: where the object first moved more than the
    /// thresholds; null when it did not.
    moved_during: Option<sim_world::dynamics::Phase>,
    /// `lift` or `shake` when the object fell; null when it was held to the end.
    dropped_at: Option<sim_world::dynamics::Phase>,
    finger_stops: [world::FingerStop; 3],
    active_cells: Vec<usize>,
    /// The quasi-static analysis of the dynamic closure, where the object ended up.
    epsilon: f64,
    force_closure: bool,
    lift_ok: bool,
    shake_ok: bool,
    /// Simulated time of the whole trial, s.
    simulated_s: f32,
}

impl PhysicsReport {
    /// The outcome in one line.
    pub(crate) fn describe(&self) -> String {
        let phase = |p: Option<sim_world::dynamics::Phase>| {
            p.map_or("-".to_string(), |d| format!("{d:?}").to_lowercase())
        };
        format!(
            "score {} (moved {:.1} mm / {:.1} deg in the hand from the squeeze on, past the thresholds during {}, dropped at {}), closure to touch pushed it {:.1} mm / {:.1} deg, {} cells active at touch, fingers {:?}",
            self.score,
            self.max_displacement_mm,
            self.max_rotation_deg,
            phase(self.moved_during),
            phase(self.dropped_at),
            self.closure_push_mm,
            self.closure_turn_deg,
            self.active_cells.len(),
            self.finger_stops
        )
    }
}

/// The grasp in the dynamic world: its report, the scene after the closure and the closure.
pub(crate) fn run_physics(
    item: &world::CatalogObject,
    pose_error: PoseError,
    table: bool,
    settings: WorldSettings,
    goal: &Isometry3<f32>,
    spread: f32,
) -> Result<(PhysicsReport, world::Scene, sim_world::GraspOutcome)> {
    let mut dynamic = sim_world::dynamics::DynamicWorld::new(
        item.object.clone(),
        pose_error,
        table,
        settings,
        sim_world::dynamics::DynamicsSettings::default(),
    );
    dynamic
        .guarded_move(goal, spread, settings.closure.approach_backoff_mm)
        .with_context(|| {
            format!(
                "the dynamic approach to {} with pose error {pose_error}",
                item.spec
            )
        })?;
    let closed = dynamic.close_to_touch();
    let scene = dynamic.scene();
    let analysis = dynamic.analyse(&closed);
    let outcome = dynamic.squeeze_lift_and_shake(&sim_world::dynamics::ScoreThresholds::default());
    Ok((
        PhysicsReport {
            score: outcome.score,
            max_displacement_mm: outcome.max_displacement_mm,
            max_rotation_deg: outcome.max_rotation_deg,
            closure_push_mm: outcome.closure.push_mm,
            closure_turn_deg: outcome.closure.turn_deg,
            moved_during: outcome.moved_during,
            dropped_at: outcome.dropped_at,
            finger_stops: closed.finger_stops,
            active_cells: closed.tactile.active_cells(),
            epsilon: analysis.epsilon,
            force_closure: analysis.force_closure,
            lift_ok: analysis.lift_ok,
            shake_ok: analysis.shake_ok,
            simulated_s: dynamic.elapsed().0,
        },
        scene,
        closed,
    ))
}

pub fn parse_on_off(text: &str) -> Result<bool, String> {
    match text {
        "on" => Ok(true),
        "off" => Ok(false),
        _ => Err(format!("expected on or off, got {text:?}")),
    }
}

pub fn parse_pose_error(text: &str) -> Result<PoseError, String> {
    let values: Vec<&str> = text.split(',').map(str::trim).collect();
    let [x, y, theta] = values.as_slice() else {
        return Err(format!(
            "expected X,Y,THETA_DEG (three numbers), got {text:?}"
        ));
    };
    let number = |name: &str, v: &str| {
        v.parse::<f32>()
            .ok()
            .filter(|n| n.is_finite())
            .ok_or_else(|| format!("{name} = {v:?} is not a number"))
    };
    Ok(PoseError {
        x_mm: number("x", x)?,
        y_mm: number("y", y)?,
        theta_deg: number("theta", theta)?,
    })
}

#[derive(Serialize, Debug)]
pub struct PoseJson {
    position_mm: [f32; 3],
    quaternion_wxyz: [f32; 4],
}

pub fn pose_json(p: &Isometry3<f32>) -> PoseJson {
    let q = p.rotation.quaternion();
    PoseJson {
        position_mm: p.translation.vector.into(),
        quaternion_wxyz: [q.w, q.i, q.j, q.k],
    }
}

#[derive(Serialize)]
struct ProbeReport {
    object: String,
    grasp: String,
    pose_error: PoseError,
    spread_deg: f32,
    /// spread, proximal F1..F3, distal F1..F3 (radians).
    joints_rad: [f32; 7],
    finger_stops: [world::FingerStop; 3],
    active_cells: Vec<usize>,
    /// Active cell centres in the hand frame.
    contacts_mm: Vec<[f32; 3]>,
    contact_normals: Vec<[f32; 3]>,
    /// Contact fingers or palm seen by the tactile pads.
    contact_pads: Vec<&'static str>,
    /// Links touching the object (ground truth, as used by the analysis).
    touching_links: Vec<&'static str>,
    /// Where each touching link meets the object (hand frame, mm) and the object's normal.
    link_contacts_mm: Vec<[f32; 3]>,
    link_contact_normals: Vec<[f32; 3]>,
    epsilon: f64,
    force_closure: bool,
    lift_ok: bool,
    shake_ok: bool,
    lift_force_n: Option<f64>,
    shake_force_n: Option<f64>,
    max_penetration_mm: f32,
    hand_pose_world: PoseJson,
    object_pose_world: PoseJson,
    object_mass_kg: f32,
    /// The dynamic world's outcome (with --physics).
    #[serde(skip_serializing_if = "Option::is_none")]
    physics: Option<PhysicsReport>,
}

pub fn run(args: &ProbeArgs) -> Result<()> {
    let (item, table) = args.placement.load(&args.object)?;
    let grasp_spec = item.grasp(args.grasp.as_deref())?;
    let grasp_name = args
        .grasp
        .clone()
        .unwrap_or_else(|| item.grasps[0].0.clone());
    let mut grasp_spec = grasp_spec.clone();
    if let Some(spread) = args.spread_deg {
        grasp_spec.spread_deg = spread;
    }
    let grasp = grasp_spec
        .to_pose()
        .with_context(|| format!("grasp {grasp_name:?} of {}", item.spec))?;
    let mut settings = WorldSettings::default();
    if let Some(mu) = args.friction {
        anyhow::ensure!(
            mu.is_finite() && mu >= 0.0,
            "--friction {mu} must be a number >= 0"
        );
        settings.quality.friction = mu;
    }
    let pose_error = args.pose_error.unwrap_or_default();
    let sim = SimWorld::new(item.object.clone(), pose_error, table, settings);
    let goal = SimWorld::planned_hand_pose(&grasp);
    let outcome = sim
        .execute(&goal, grasp.spread)
        .with_context(|| format!("grasping {} with pose error {pose_error}", item.spec))?;
    let analysis = sim.analyse(&outcome);
    let object_contacts = sim.object_contacts(&outcome);
    let cells = hand::tactile_cells();
    let mut contact_pads: Vec<&'static str> =
        outcome
            .tactile
            .contacts
            .iter()
            .map(|c| match cells[c.cell].link {
                hand::LinkId::Palm => "palm",
                hand::LinkId::Distal(hand::Finger::F1)
                | hand::LinkId::Proximal(hand::Finger::F1) => "f1",
                hand::LinkId::Distal(hand::Finger::F2)
                | hand::LinkId::Proximal(hand::Finger::F2) => "f2",
                _ => "f3",
            })
            .collect();
    contact_pads.dedup();
    let report = ProbeReport {
        object: item.spec.clone(),
        grasp: grasp_name,
        pose_error,
        spread_deg: grasp_spec.spread_deg,
        joints_rad: outcome.joints.recorded(),
        finger_stops: outcome.finger_stops,
        active_cells: outcome.tactile.active_cells(),
        contacts_mm: outcome
            .tactile
            .contacts
            .iter()
            .map(|c| c.position.coords.into())
            .collect(),
        contact_normals: outcome
            .tactile
            .contacts
            .iter()
            .map(|c| c.normal.into())
            .collect(),
        contact_pads,
        touching_links: object_contacts.iter().map(|c| c.link.name()).collect(),
        link_contacts_mm: object_contacts
            .iter()
            .map(|c| c.position.coords.into())
            .collect(),
        link_contact_normals: object_contacts.iter().map(|c| c.normal.into()).collect(),
        epsilon: analysis.epsilon,
        force_closure: analysis.force_closure,
        lift_ok: analysis.lift_ok,
        shake_ok: analysis.shake_ok,
        lift_force_n: analysis.lift_force_n,
        shake_force_n: analysis.shake_force_n,
        max_penetration_mm: sim.simulator.max_penetration(
            &sim.scene,
            &outcome.hand_pose,
            &outcome.joints,
        ),
        hand_pose_world: pose_json(&outcome.hand_pose),
        object_pose_world: pose_json(&sim.scene.object_pose),
        object_mass_kg: item.object.mass_kg,
        physics: None,
    };
    let mut report = report;
    let mut drawn = (sim.scene.clone(), outcome.clone());
    if args.physics {
        let (physics, scene, closed) =
            run_physics(&item, pose_error, table, settings, &goal, grasp.spread)?;
        report.physics = Some(physics);
        drawn = (scene, closed);
    }
    if let Some(path) = &args.svg {
        let drawing = crate::svg::draw_grasp(
            &drawn.0,
            &drawn.1,
            &format!("{} / {}", report.object, report.grasp),
        );
        std::fs::write(path, drawing).with_context(|| format!("writing {}", path.display()))?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let deg = |r: f32| r.to_degrees();
        let j = report.joints_rad;
        println!("object        {}  (grasp {})", report.object, report.grasp);
        println!("pose error    {pose_error}");
        println!(
            "joints (deg)  spread {:.1} | proximal {:.1} {:.1} {:.1} | distal {:.1} {:.1} {:.1}",
            deg(j[0]),
            deg(j[1]),
            deg(j[2]),
            deg(j[3]),
            deg(j[4]),
            deg(j[5]),
            deg(j[6])
        );
        println!("fingers       {:?}", report.finger_stops);
        println!(
            "active cells  {} on {:?}",
            report.active_cells.len(),
            report.contact_pads
        );
        println!("touching      {:?}", report.touching_links);
        println!(
            "quality       epsilon {:.4}, force closure {}, lift {}, shake {}",
            report.epsilon, report.force_closure, report.lift_ok, report.shake_ok
        );
        if let Some(p) = &report.physics {
            println!("physics       {}", p.describe());
        }
    }
    Ok(())
}
