//! The eigengrasp planner on one core: for each of the five novel objects and the project's
//! own meshes (a bottle, a torus, a bent box, and the bottle at 9 828 triangles), the time to
//! the first grasp that holds (force closure, lift and shake) and to the end of the search,
//! with the default 2 s budget, over three seeds.

use crate::report;
use anyhow::Result;
use nalgebra::Isometry3;
use planner::{ObjectTarget, PlannerSettings};
use serde::Serialize;
use sim_world::WorldSettings;
use std::path::Path;
use world::load_object;

/// Seeds per object.
const SEEDS: [u64; 3] = [1, 2, 3];

/// The objects: the five novel ones and the meshes in tests/data/meshes.
fn objects() -> Vec<String> {
    let mut out: Vec<String> = world::NOVEL_OBJECTS
        .iter()
        .map(|n| format!("novel:{n}"))
        .collect();
    let meshes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/data/meshes");
    for m in ["bottle", "torus", "bent_box", "bottle_10k"] {
        out.push(format!(
            "mesh:{}",
            meshes.join(format!("{m}.obj")).display()
        ));
    }
    out
}

#[derive(Serialize)]
struct Run {
    seed: u64,
    /// A grasp that holds was found.
    found: bool,
    /// ms from the start to the first grasp that holds (null: none).
    first_grasp_ms: Option<f64>,
    /// ms to the end of the search (its counts, or the budget).
    planning_ms: f64,
    closures: usize,
    budget_reached: bool,
    best_epsilon: Option<f64>,
    /// Share of the object displacements the best grasp holds under (null: unchecked).
    best_robustness: Option<f32>,
}

#[derive(Serialize)]
struct ObjectResult {
    object: String,
    triangles: Option<usize>,
    runs: Vec<Run>,
}

#[derive(Serialize)]
struct PlanReport {
    #[serde(flatten)]
    stamp: report::Stamp,
    budget_ms: u64,
    top_k: usize,
    objects: Vec<ObjectResult>,
}

pub fn run(out: &Path) -> Result<()> {
    let dir = world::default_objects_dir();
    let base = PlannerSettings::default();
    let mut results = Vec::new();
    let mut md = String::new();
    for spec in objects() {
        let item = load_object(&spec, &dir)?;
        let triangles = spec.starts_with("mesh:").then(|| item.object.outline.len());
        let mut runs = Vec::new();
        for seed in SEEDS {
            // A fresh object each run: the mesh's convex stand-in is computed inside the time.
            let object = load_object(&spec, &dir)?.object;
            let target = ObjectTarget::new(
                object,
                Isometry3::identity(),
                item.on_table,
                WorldSettings::default().closure,
            );
            let settings = PlannerSettings { seed, ..base };
            let t0 = std::time::Instant::now();
            let run = match target.plan(&settings) {
                Ok(p) => Run {
                    seed,
                    found: true,
                    first_grasp_ms: Some(p.first_grasp_ms),
                    planning_ms: p.planning_ms,
                    closures: p.closures,
                    budget_reached: p.budget_reached,
                    best_epsilon: Some(p.grasps[0].analysis.epsilon),
                    best_robustness: p.grasps[0].robustness,
                },
                Err(planner::PlanError::NoGraspFound {
                    closures,
                    planning_ms,
                    ..
                }) => Run {
                    seed,
                    found: false,
                    first_grasp_ms: None,
                    planning_ms,
                    closures,
                    budget_reached: t0.elapsed().as_millis() as u64 >= base.budget_ms,
                    best_epsilon: None,
                    best_robustness: None,
                },
                Err(e) => return Err(e.into()),
            };
            runs.push(run);
        }
        let name = item
            .spec
            .rsplit('/')
            .next()
            .unwrap_or(&item.spec)
            .to_string();
        let cell = |f: &dyn Fn(&Run) -> String| runs.iter().map(f).collect::<Vec<_>>().join(" / ");
        md.push_str(&format!(
            "| {name} | {} | {} | {} ms | {} ms | {} | {} | {} |\n",
            triangles.map_or("-".to_string(), |t| t.to_string()),
            cell(&|r| if r.found { "yes".into() } else { "no".into() }),
            cell(&|r| r.first_grasp_ms.map_or("-".into(), |t| format!("{t:.0}"))),
            cell(&|r| format!("{:.0}", r.planning_ms)),
            cell(&|r| r.closures.to_string()),
            cell(&|r| r.best_epsilon.map_or("-".into(), |e| format!("{e:.3}"))),
            cell(&|r| r.best_robustness.map_or("-".into(), |h| format!("{h:.2}"))),
        ));
        results.push(ObjectResult {
            object: item.spec.clone(),
            triangles,
            runs,
        });
    }
    let report = PlanReport {
        stamp: report::Stamp::now("plan"),
        budget_ms: base.budget_ms,
        top_k: base.top_k,
        objects: results,
    };
    let md = format!(
        "### Eigengrasp planner, one core ({}; seeds {:?}, budget {} ms, top {})\n\n\
| object | triangles | found | first grasp that holds | end of search | closures | best epsilon | best holds displaced |\n\
|---|---|---|---|---|---|---|---|\n{md}\n\
Each cell gives the three seeds' figures. A mesh's time includes its convex decomposition (the screening stand-in); \
'holds displaced' is the share of the four displacements of the object (the planner's robustness check) under which the best grasp still holds.\n",
        report.stamp.provenance(),
        SEEDS,
        base.budget_ms,
        base.top_k,
    );
    report::write(out, "plan", &report, &md)
}
