//! `query`: close the hand on an object with a pose error and query the database
//! (Algorithm 1): the decision, the nearest distance, the chosen stable grasp, the adjustment.

use anyhow::{Context, Result};
use clap::Args;
use experience::query::{
    down_in_hand, ActualGrasp, Decision, DistanceScale, ExperienceQuery, QuerySettings,
    PER_CONTACT_T1, PER_CONTACT_T2,
};
use experience::ExperienceDb;
use serde::Serialize;
use sim_world::{GraspOutcome, PoseError, SimWorld};
use std::path::PathBuf;
use std::time::Instant;
use world::load_object;

/// The query's inputs from a closed grasp: tactile contact positions and their cells.
pub fn tactile_contacts(outcome: &GraspOutcome) -> (Vec<[f32; 3]>, Vec<u8>) {
    let c = &outcome.tactile.contacts;
    (
        c.iter().map(|c| c.position.coords.into()).collect(),
        c.iter().map(|c| c.cell as u8).collect(),
    )
}

#[derive(Args, Debug)]
pub struct QueryArgs {
    /// The experience database.
    #[arg(long, default_value = "data/experience.rkyv")]
    pub db: PathBuf,
    /// The object (see `probe --help`).
    #[arg(long, value_name = "SPEC")]
    pub object: String,
    /// Which of the object's grasps (default: its default grasp).
    #[arg(long)]
    pub grasp: Option<String>,
    /// Pose error of the object: x mm, y mm, theta degrees.
    #[arg(long, value_name = "X,Y,THETA_DEG", value_parser = crate::probe::parse_pose_error, allow_hyphen_values = true)]
    pub pose_error: PoseError,
    #[command(flatten)]
    pub query: QueryFlags,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Overrides of the query parameters (defaults: the paper's).
#[derive(Args, Debug, Clone, Copy)]
pub struct QueryFlags {
    /// Weight of the spread term per radian.
    #[arg(long, default_value_t = QuerySettings::default().alpha)]
    pub alpha: f32,
    /// Nearest stable grasps searched.
    #[arg(long, default_value_t = QuerySettings::default().k)]
    pub k: usize,
    /// Close enough to experience below this distance [default: 10, per contact 1.7].
    #[arg(long)]
    pub t1: Option<f32>,
    /// No similar experience above this distance [default: 30, per contact 5.0].
    #[arg(long)]
    pub t2: Option<f32>,
    /// What t1 and t2 are measured in: `paper` (Eq. 1's sums) or `per-contact` (mm per
    /// contact of the frame, their defaults calibrated on the primitives).
    #[arg(long, value_enum, default_value_t = Scale::Paper)]
    pub distance_scale: Scale,
    /// Compare only with stable grasps whose approach made an angle with gravity within this
    /// many degrees of the actual grasp's (0 from above, 90 from the side; 180: with all).
    #[arg(long, default_value_t = QuerySettings::default().max_approach_tilt_deg)]
    pub max_approach_tilt_deg: f32,
}

/// `--distance-scale`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Scale {
    Paper,
    PerContact,
}

impl QueryFlags {
    pub fn settings(&self) -> Result<QuerySettings> {
        let paper = QuerySettings::default();
        let (scale, t1, t2) = match self.distance_scale {
            Scale::Paper => (DistanceScale::Paper, paper.t1, paper.t2),
            Scale::PerContact => (DistanceScale::PerContact, PER_CONTACT_T1, PER_CONTACT_T2),
        };
        let (t1, t2) = (self.t1.unwrap_or(t1), self.t2.unwrap_or(t2));
        let settings = QuerySettings {
            alpha: self.alpha,
            k: self.k,
            t1,
            t2,
            scale,
            max_approach_tilt_deg: self.max_approach_tilt_deg,
            ..paper
        };
        if let Err((field, why)) = settings.validate() {
            anyhow::bail!("--{field} {why}");
        }
        Ok(settings)
    }
}

#[derive(Serialize)]
struct QueryReport {
    object: String,
    pose_error: PoseError,
    contacts: usize,
    decision: Decision,
    nearest_distance: f32,
    nearest_stable_distance: f32,
    chosen_stable: Option<usize>,
    chosen_model: Option<String>,
    reference_distance: f32,
    best_entries: Vec<(usize, f32)>,
    adjustment_position_mm: [f32; 3],
    adjustment_orientation_wxyz: [f32; 4],
    adjustment_spread_deg: f32,
    query_time_us: f64,
}

pub fn query(args: &QueryArgs) -> Result<()> {
    let db = ExperienceDb::open(&args.db)?;
    let item = load_object(&args.object, &world::default_objects_dir())?;
    let grasp = item.grasp(args.grasp.as_deref())?.to_pose()?;
    let sim = SimWorld::of_item(&item, args.pose_error);
    let outcome = sim
        .execute(&grasp.hand_in_object, grasp.spread)
        .with_context(|| format!("grasping {} with pose error {}", item.spec, args.pose_error))?;
    let (contacts, cells) = tactile_contacts(&outcome);
    let q = ExperienceQuery::new(db.data(), args.query.settings()?);
    let started = Instant::now();
    let r = q.query(&ActualGrasp {
        spread: outcome.joints.spread,
        contacts: &contacts,
        cells: &cells,
        down: down_in_hand(&hand::pose_to_array(&outcome.hand_pose)),
    });
    let took = started.elapsed();
    let o = r.adjustment.orientation.quaternion();
    let report = QueryReport {
        object: item.spec.clone(),
        pose_error: args.pose_error,
        contacts: contacts.len(),
        decision: r.decision,
        nearest_distance: r.nearest_distance,
        nearest_stable_distance: r.nearest_stable_distance,
        chosen_stable: r.chosen_stable,
        chosen_model: r.chosen_stable.map(|s| db.data().model_spec(s)),
        reference_distance: r.reference_distance,
        best_entries: r.best_entries.clone(),
        adjustment_position_mm: r.adjustment.position_mm.into(),
        adjustment_orientation_wxyz: [o.w, o.i, o.j, o.k],
        adjustment_spread_deg: r.adjustment.spread_rad.to_degrees(),
        query_time_us: took.as_secs_f64() * 1e6,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        println!(
            "object            {}  (pose error {})",
            report.object, report.pose_error
        );
        println!("contacts          {}", report.contacts);
        println!("decision          {:?}", report.decision);
        println!(
            "nearest distance  {:.2} (to a stable grasp {:.2})",
            report.nearest_distance, report.nearest_stable_distance
        );
        if let Some(m) = &report.chosen_model {
            println!(
                "chosen            stable grasp {} on {m}",
                report.chosen_stable.unwrap_or(0)
            );
        }
        let p = report.adjustment_position_mm;
        println!(
            "adjustment        p [{:.1}, {:.1}, {:.1}] mm, o {:.1} deg, s {:.1} deg",
            p[0],
            p[1],
            p[2],
            r.adjustment.orientation.angle().to_degrees(),
            report.adjustment_spread_deg
        );
        println!("query time        {:.0} us", report.query_time_us);
    }
    Ok(())
}
