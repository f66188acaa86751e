//! `tgrasp-db agreement`: how far the fast quasi-static analysis can be trusted. Runs the same
//! grasps both ways, the quasi-static closure and analysis ("stable": force closure, holds
//! through lift and shake) and the dynamic trial (the measured score 1 / 0.5 / 0), and counts
//! how they agree.
//!
//! The grasps: half are database perturbations (a primitive model of `configs/db.toml` with
//! a grid point of its perturbation grid, hand not blocked by the table, as the database was
//! built), half the five novel objects with pose errors drawn as the experiment draws them.

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use rand::{Rng, SeedableRng};
use serde::Serialize;
use sim_world::dynamics::{DynamicWorld, DynamicsSettings, ScoreThresholds};
use sim_world::{PoseError, SimWorld, WorldSettings};
use std::path::PathBuf;
use world::{load_object, CatalogObject};

#[derive(Args, Debug)]
pub struct AgreementArgs {
    /// Grasps to run both ways (half database perturbations, half novel-object pose errors).
    #[arg(long, default_value_t = 300)]
    pub samples: usize,
    /// Seed of the draw.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// The database build config whose primitives and grid are drawn from.
    #[arg(long, default_value = "configs/db.toml")]
    pub db_config: PathBuf,
    /// Threads (default: every core).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// One grasp run both ways.
#[derive(Serialize, Clone, Debug)]
struct Sample {
    object: String,
    pose_error: PoseError,
    spread_offset_deg: f32,
    /// The quasi-static verdict: force closure and holds through lift and shake.
    quasi_static_stable: bool,
    epsilon: f64,
    /// The dynamic trial's score, and what it measured.
    dynamic_score: f32,
    max_displacement_mm: f32,
    max_rotation_deg: f32,
    /// The kinematic approach could not start (counted apart, not in the matrix).
    blocked: bool,
}

/// Counts of quasi-static stable / not against dynamic 1 / 0.5 / 0.
#[derive(Serialize, Default, Debug, Clone, Copy)]
struct Confusion {
    stable_1: usize,
    stable_half: usize,
    stable_0: usize,
    not_stable_1: usize,
    not_stable_half: usize,
    not_stable_0: usize,
}

impl Confusion {
    fn add(&mut self, s: &Sample) {
        let slot = match (s.quasi_static_stable, s.dynamic_score) {
            (true, d) if d >= 1.0 => &mut self.stable_1,
            (true, d) if d >= 0.5 => &mut self.stable_half,
            (true, _) => &mut self.stable_0,
            (false, d) if d >= 1.0 => &mut self.not_stable_1,
            (false, d) if d >= 0.5 => &mut self.not_stable_half,
            (false, _) => &mut self.not_stable_0,
        };
        *slot += 1;
    }

    fn total(&self) -> usize {
        self.stable_1
            + self.stable_half
            + self.stable_0
            + self.not_stable_1
            + self.not_stable_half
            + self.not_stable_0
    }

    /// The share where "stable" meets score 1 and "not stable" meets less.
    fn agreement(&self) -> f32 {
        let agree = self.stable_1 + self.not_stable_half + self.not_stable_0;
        agree as f32 / self.total().max(1) as f32
    }
}

/// What to grasp: the object, its pose error, the spread offset from its default grasp.
struct Draw {
    item: CatalogObject,
    error: PoseError,
    spread_offset: f32,
    table_blocks_hand: bool,
}

fn draws(args: &AgreementArgs) -> Result<Vec<Draw>> {
    let config = config::DbConfig::load(&args.db_config)?;
    let models = config.primitives.models();
    let grid = experience_build::grid_points(&config);
    anyhow::ensure!(
        !models.is_empty() && !grid.is_empty(),
        "{}: no models or no grid points",
        args.db_config.display()
    );
    let dir = world::default_objects_dir();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(args.seed);
    let mut out = Vec::with_capacity(args.samples);
    for k in 0..args.samples {
        if k % 2 == 0 {
            let model = &models[rng.random_range(0..models.len())];
            let [x, y, theta, spread] = grid[rng.random_range(0..grid.len())];
            out.push(Draw {
                item: load_object(&model.spec(), &dir)?,
                error: PoseError {
                    x_mm: x,
                    y_mm: y,
                    theta_deg: theta.to_degrees(),
                },
                spread_offset: spread,
                table_blocks_hand: config.stable_grasps.table,
            });
        } else {
            let name = world::NOVEL_OBJECTS[rng.random_range(0..world::NOVEL_OBJECTS.len())];
            let item = load_object(&format!("novel:{name}"), &dir)?;
            let table = item.on_table;
            out.push(Draw {
                item,
                error: PoseError::sample_paper_ranges(&mut rng),
                spread_offset: 0.0,
                table_blocks_hand: table,
            });
        }
    }
    Ok(out)
}

fn run_both(d: &Draw) -> Result<Sample> {
    let grasp = d.item.grasp(None)?.to_pose()?;
    let spread = (grasp.spread + d.spread_offset)
        .clamp(hand::barrett::SPREAD_RANGE.0, hand::barrett::SPREAD_RANGE.1);
    let mut sample = Sample {
        object: d.item.spec.clone(),
        pose_error: d.error,
        spread_offset_deg: d.spread_offset.to_degrees(),
        quasi_static_stable: false,
        epsilon: 0.0,
        dynamic_score: 0.0,
        max_displacement_mm: f32::NAN,
        max_rotation_deg: f32::NAN,
        blocked: false,
    };
    let sim = SimWorld::new(
        d.item.object.clone(),
        d.error,
        d.table_blocks_hand,
        WorldSettings::default(),
    );
    let Ok(closed) = sim.execute(&grasp.hand_in_object, spread) else {
        sample.blocked = true;
        return Ok(sample);
    };
    let a = sim.analyse(&closed);
    sample.quasi_static_stable = a.force_closure && a.lift_ok && a.shake_ok;
    sample.epsilon = a.epsilon;
    let mut dynamic = DynamicWorld::new(
        d.item.object.clone(),
        d.error,
        d.table_blocks_hand,
        WorldSettings::default(),
        DynamicsSettings::default(),
    );
    let backoff = WorldSettings::default().closure.approach_backoff_mm;
    if dynamic
        .guarded_move(&grasp.hand_in_object, spread, backoff)
        .is_err()
    {
        sample.blocked = true;
        return Ok(sample);
    }
    dynamic.close_to_touch();
    let out = dynamic.squeeze_lift_and_shake(&ScoreThresholds::default());
    sample.dynamic_score = out.score;
    sample.max_displacement_mm = out.max_displacement_mm;
    sample.max_rotation_deg = out.max_rotation_deg;
    Ok(sample)
}

pub fn run(args: &AgreementArgs) -> Result<()> {
    anyhow::ensure!(args.samples >= 1, "--samples must be at least 1");
    let draws = draws(args)?;
    let threads = args
        .threads
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .max(1);
    let bar = ProgressBar::new(draws.len() as u64);
    bar.set_style(ProgressStyle::with_template(
        "agreement [{elapsed_precise}] {wide_bar} {pos}/{len} grasps (ETA {eta})",
    )?);
    let next = std::sync::atomic::AtomicUsize::new(0);
    let mut results: Vec<(usize, Result<Sample>)> = std::thread::scope(|scope| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                scope.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                        let Some(d) = draws.get(i) else { break };
                        done.push((i, run_both(d)));
                        bar.inc(1);
                    }
                    done
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| w.join().unwrap_or_default())
            .collect()
    });
    bar.finish_and_clear();
    results.sort_by_key(|(i, _)| *i);
    let samples: Vec<Sample> = results
        .into_iter()
        .map(|(i, r)| r.with_context(|| format!("grasp {i}")))
        .collect::<Result<_>>()?;
    let mut confusion = Confusion::default();
    let mut by_set = [Confusion::default(), Confusion::default()];
    let mut blocked = 0;
    for (k, s) in samples.iter().enumerate() {
        if s.blocked {
            blocked += 1;
            continue;
        }
        confusion.add(s);
        by_set[k % 2].add(s);
    }
    #[derive(Serialize)]
    struct Out<'a> {
        samples: usize,
        seed: u64,
        blocked: usize,
        /// Quasi-static stable / not against the dynamic score 1 / 0.5 / 0.
        confusion: Confusion,
        agreement: f32,
        database_perturbations: Confusion,
        novel_objects: Confusion,
        per_sample: &'a [Sample],
    }
    let out = Out {
        samples: samples.len(),
        seed: args.seed,
        blocked,
        confusion,
        agreement: confusion.agreement(),
        database_perturbations: by_set[0],
        novel_objects: by_set[1],
        per_sample: &samples,
    };
    if args.json {
        println!("{}", serde_json::to_string_pretty(&out)?);
    } else {
        let c = &confusion;
        println!("| quasi-static \\ dynamic | 1 | 0.5 | 0 |\n|---|---|---|---|");
        println!(
            "| stable | {} | {} | {} |",
            c.stable_1, c.stable_half, c.stable_0
        );
        println!(
            "| not stable | {} | {} | {} |",
            c.not_stable_1, c.not_stable_half, c.not_stable_0
        );
        println!(
            "\nagreement {:.2} over {} grasps ({} blocked, not counted)",
            out.agreement,
            c.total(),
            blocked
        );
    }
    Ok(())
}
