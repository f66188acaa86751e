//! The training data: grasps run in the dynamic world, each kept as the tactile frame the
//! pipeline would have judged and the outcome of its lift and shake (stable = score 1).
//!
//! Grasps on the database's primitives (`configs/db.toml`), perturbed half by a point of the
//! database's grid and half by a random error off the grid over a wider range (so that the
//! set holds failures as well as successes), each with or without the table under the hand;
//! and, apart, the five novel objects under random errors of the same wider range: never
//! used in training, they are the held-out test. Optionally, grasps on shapes of the shape
//! library (drawn with a seed of their own, trained on beside the primitives) and on the
//! novel evaluation set (held out like the five novel objects, reported per family): the
//! caller names those objects (`tgrasp-db stability-data --library N --evaluation N`
//! writes their meshes). Every grasp goes through the simulated hand
//! the pipeline uses (`sim_hand::SimHand`, the trial loop's first approach), so the
//! frames are the pipeline's frames.

use crate::TrainError;
use nalgebra::{Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use sim_hand::SimHand;
use sim_world::dynamics::{DynamicsSettings, ScoreThresholds};
use sim_world::PoseError;
use stability::file::{self, FileKind};
use stability::{FrameRecord, StabilityEstimate};
use std::path::Path;
use std::sync::atomic::{AtomicUsize, Ordering};
use trial::Hand;
use world::{load_object, CatalogObject};

/// The data set file: "TGSTABDT", version 2 (each grasp names its set and family).
pub const DATA_FILE: FileKind = FileKind {
    magic: *b"TGSTABDT",
    version: 2,
    what: "stability data set",
};

/// The random errors off the grid (and on the novel objects): +-x, +-y mm, +-theta deg,
/// +-spread deg. Wider than the experiment's (30 mm, 20 deg) so that grasps fail too.
pub const OFF_GRID: [f32; 4] = [45.0, 45.0, 30.0, 15.0];
/// Off the grid the planned grasp itself is off too: raised or lowered along the object's
/// vertical by up to these mm (down, up), and turned about the approach axis by up to this
/// many degrees either way (a planner's error; in the dynamic world the closing fingers
/// push the light objects into the hand, so pose errors in the plane alone rarely fail).
pub const GRASP_OFFSET: [f32; 3] = [30.0, 60.0, 35.0];

/// Which part of the data a grasp is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SampleSet {
    /// Trained and cross-validated on: the primitives and the library's training shapes.
    Training,
    /// The five novel objects (held out).
    Novel,
    /// The novel evaluation set (held out).
    Evaluation,
}

/// One grasp: where it came from, what the hand felt, how it held.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// The object's spec (`box:...`, `novel:mug`, `mesh:...`).
    pub object: String,
    pub set: SampleSet,
    /// The object's family, for the per-family figures: the primitive's kind (`box`,
    /// `cylinder`, ...), the library's family (`torus`, `mug`, ...), `novel`, `mesh`.
    pub family: String,
    /// The table blocked the hand.
    pub table: bool,
    /// A point of the database's grid (else a random error off it).
    pub on_grid: bool,
    /// x mm, y mm, theta deg.
    pub pose_error: [f32; 3],
    pub spread_offset_deg: f32,
    /// The planned grasp raised by this, mm, and turned about its approach axis by this, deg.
    pub grasp_offset: [f32; 2],
    pub frame: FrameRecord,
    /// The dynamic trial's score: 1, 0.5 or 0.
    pub score: f32,
    /// The analytic estimate's epsilon of the frame (judged stable at its `min_epsilon`).
    pub analytic_epsilon: f32,
}

impl Sample {
    /// The label: held firmly through lift and shake.
    pub fn stable(&self) -> bool {
        self.score >= 1.0
    }

    /// Trained on (else held out).
    pub fn training(&self) -> bool {
        self.set == SampleSet::Training
    }
}

/// The data set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StabilityData {
    pub seed: u64,
    /// Grasps whose approach could not start (no frame; not kept).
    pub blocked: usize,
    pub samples: Vec<Sample>,
}

impl StabilityData {
    pub fn save(&self, path: &Path) -> Result<(), TrainError> {
        let payload = postcard::to_allocvec(self).map_err(|e| TrainError::Encode {
            path: path.to_path_buf(),
            why: e.to_string(),
        })?;
        file::write(path, &DATA_FILE, &payload)?;
        Ok(())
    }

    pub fn load(path: &Path) -> Result<Self, TrainError> {
        let payload = file::read(path, &DATA_FILE)?;
        postcard::from_bytes(&payload).map_err(|e| TrainError::Decode {
            path: path.to_path_buf(),
            why: e.to_string(),
        })
    }

    /// The checksum of the encoded data (recorded in the model it trains).
    pub fn crc(&self) -> u32 {
        crc32fast::hash(&postcard::to_allocvec(self).unwrap_or_default())
    }
}

/// Where `tgrasp-db stability-data` writes the data set by default.
pub const DEFAULT_DATA: &str = "data/stability-train.bin";

/// An object the caller adds to the data: its spec and its family.
#[derive(Clone, Debug)]
pub struct PlanObject {
    pub spec: String,
    pub family: String,
}

/// Grasps on listed objects, dealt out in turn, each under a random error off the grid.
#[derive(Clone, Debug, Default)]
pub struct ObjectDraws {
    pub objects: Vec<PlanObject>,
    pub draws: usize,
}

/// How many grasps, drawn how.
#[derive(Clone, Debug)]
pub struct DataPlan {
    /// Grasps on the primitives (training and cross-validation).
    pub primitives: usize,
    /// Grasps on the novel objects (held out).
    pub novel: usize,
    /// Grasps on the library's training shapes (trained on, beside the primitives).
    pub library: ObjectDraws,
    /// Grasps on the novel evaluation set (held out).
    pub evaluation: ObjectDraws,
    pub seed: u64,
    /// Rounds of `primitives` draws: the first with `seed`, the novel objects', the
    /// library's and the evaluation set's after it;
    /// round k (from 0) with `seed + k`, primitives only. More rounds, more training grasps,
    /// and the first round's grasps stay what they were.
    pub rounds: usize,
    pub threads: usize,
}

impl Default for DataPlan {
    /// The plan of the committed model's data set (3700 dynamic trials, 0.3 s each): three
    /// rounds of primitive grasps, since one left the novel objects' balanced accuracy at
    /// 0.837 and two at 0.847 (README "Stability from touch").
    fn default() -> Self {
        DataPlan {
            primitives: 1100,
            novel: 400,
            library: ObjectDraws::default(),
            evaluation: ObjectDraws::default(),
            seed: 1,
            rounds: 3,
            threads: 1,
        }
    }
}

impl DataPlan {
    /// Grasps drawn in all (some will not start their approach).
    pub fn draws(&self) -> usize {
        self.primitives * self.rounds.max(1)
            + self.novel
            + self.library.draws
            + self.evaluation.draws
    }
}

/// What to grasp and how it is perturbed.
struct Draw {
    item: CatalogObject,
    set: SampleSet,
    family: String,
    table: bool,
    on_grid: bool,
    error: PoseError,
    spread_offset: f32,
    grasp_offset: [f32; 2],
}

fn draws(db_config: &config::DbConfig, plan: &DataPlan) -> Result<Vec<Draw>, TrainError> {
    let models = db_config.primitives.models();
    let grid = experience_build::grid_points(db_config);
    if models.is_empty() || grid.is_empty() {
        return Err(TrainError::NoGrasps);
    }
    let dir = world::default_objects_dir();
    let off_grid = |rng: &mut rand_chacha::ChaCha8Rng| {
        let [x, y, t, s] = OFF_GRID;
        let [down, up, roll] = GRASP_OFFSET;
        (
            PoseError {
                x_mm: rng.random_range(-x..=x),
                y_mm: rng.random_range(-y..=y),
                theta_deg: rng.random_range(-t..=t),
            },
            rng.random_range(-s..=s).to_radians(),
            [rng.random_range(-down..=up), rng.random_range(-roll..=roll)],
        )
    };
    let mut out = Vec::with_capacity(plan.draws());
    for round in 0..plan.rounds.max(1) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(plan.seed + round as u64);
        primitive_draws(
            plan.primitives,
            &models,
            &grid,
            &dir,
            &mut rng,
            &off_grid,
            &mut out,
        )?;
        if round > 0 {
            continue;
        }
        let novel: Vec<PlanObject> = world::NOVEL_OBJECTS
            .iter()
            .map(|name| PlanObject {
                spec: format!("novel:{name}"),
                family: "novel".to_string(),
            })
            .collect();
        for (objects, count, set) in [
            (&novel, plan.novel, SampleSet::Novel),
            (
                &plan.library.objects,
                plan.library.draws,
                SampleSet::Training,
            ),
            (
                &plan.evaluation.objects,
                plan.evaluation.draws,
                SampleSet::Evaluation,
            ),
        ] {
            if count > 0 && objects.is_empty() {
                return Err(TrainError::NoGrasps);
            }
            let items = objects
                .iter()
                .map(|o| Ok((load_object(&o.spec, &dir)?, o.family.clone())))
                .collect::<Result<Vec<_>, TrainError>>()?;
            for k in 0..count {
                let (item, family) = &items[k % items.len()];
                let (error, spread_offset, grasp_offset) = off_grid(&mut rng);
                out.push(Draw {
                    table: item.on_table,
                    item: item.clone(),
                    set,
                    family: family.clone(),
                    on_grid: false,
                    error,
                    spread_offset,
                    grasp_offset,
                });
            }
        }
    }
    Ok(out)
}

/// What an off-grid draw perturbs: the pose error, the spread's offset, the grasp's.
type OffGrid = (PoseError, f32, [f32; 2]);

/// `count` grasps on the primitive models, every other one on the database's grid.
fn primitive_draws(
    count: usize,
    models: &[world::Primitive],
    grid: &[[f32; 4]],
    dir: &std::path::Path,
    rng: &mut rand_chacha::ChaCha8Rng,
    off_grid: &dyn Fn(&mut rand_chacha::ChaCha8Rng) -> OffGrid,
    out: &mut Vec<Draw>,
) -> Result<(), TrainError> {
    for k in 0..count {
        let model = &models[rng.random_range(0..models.len())];
        let on_grid = k % 2 == 0;
        let (error, spread_offset, grasp_offset) = if on_grid {
            let [x, y, theta, spread] = grid[rng.random_range(0..grid.len())];
            (
                PoseError {
                    x_mm: x,
                    y_mm: y,
                    theta_deg: theta.to_degrees(),
                },
                spread,
                [0.0, 0.0],
            )
        } else {
            off_grid(rng)
        };
        let item = load_object(&model.spec(), dir)?;
        out.push(Draw {
            family: item
                .spec
                .split(':')
                .next()
                .unwrap_or("primitive")
                .to_string(),
            item,
            set: SampleSet::Training,
            table: rng.random_bool(0.5),
            on_grid,
            error,
            spread_offset,
            grasp_offset,
        });
    }
    Ok(())
}

/// Runs one grasp: the trial loop's first approach, the closure, the lift and the shake.
/// `None` when the approach could not start.
fn run(d: &Draw, estimate: &StabilityEstimate) -> Result<Option<Sample>, TrainError> {
    let grasp = d.item.grasp(None)?.to_pose()?;
    let spread = (grasp.spread + d.spread_offset)
        .clamp(hand::barrett::SPREAD_RANGE.0, hand::barrett::SPREAD_RANGE.1);
    let mut hand = SimHand::dynamic(
        d.item.object.clone(),
        d.error,
        d.table,
        sim_world::WorldSettings::default(),
        DynamicsSettings::default(),
        ScoreThresholds::default(),
    );
    let [up, roll] = d.grasp_offset;
    let goal = Translation3::new(0.0, 0.0, up)
        * grasp.hand_in_object
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll.to_radians());
    let backoff = trial::LoopSettings::default().approach_backoff_mm;
    if hand.guarded_move(&goal, spread, backoff).is_err() {
        return Ok(None);
    }
    let (Ok(frame), Ok(hold)) = (hand.close(), hand.squeeze_lift_and_shake()) else {
        return Ok(None);
    };
    Ok(Some(Sample {
        object: d.item.spec.clone(),
        set: d.set,
        family: d.family.clone(),
        table: d.table,
        on_grid: d.on_grid,
        pose_error: [d.error.x_mm, d.error.y_mm, d.error.theta_deg],
        spread_offset_deg: d.spread_offset.to_degrees(),
        grasp_offset: d.grasp_offset,
        analytic_epsilon: estimate.epsilon(&frame) as f32,
        frame: FrameRecord::of(&frame),
        score: hold.score(),
    }))
}

/// Generates the data set on `plan.threads` threads; `progress(done, total)` after each grasp.
pub fn generate(
    db_config: &config::DbConfig,
    plan: &DataPlan,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<StabilityData, TrainError> {
    let draws = draws(db_config, plan)?;
    let estimate = StabilityEstimate::default();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let mut results: Vec<(usize, Result<Option<Sample>, TrainError>)> =
        std::thread::scope(|scope| {
            let workers: Vec<_> = (0..plan.threads.max(1))
                .map(|_| {
                    scope.spawn(|| {
                        let mut mine = Vec::new();
                        loop {
                            let i = next.fetch_add(1, Ordering::Relaxed);
                            let Some(d) = draws.get(i) else { break };
                            mine.push((i, run(d, &estimate)));
                            progress(done.fetch_add(1, Ordering::Relaxed) + 1, draws.len());
                        }
                        mine
                    })
                })
                .collect();
            workers
                .into_iter()
                .flat_map(|w| w.join().unwrap_or_default())
                .collect()
        });
    if results.len() != draws.len() {
        return Err(TrainError::WorkerPanicked);
    }
    results.sort_by_key(|(i, _)| *i);
    let mut samples = Vec::with_capacity(results.len());
    let mut blocked = 0;
    for (_, r) in results {
        match r? {
            Some(s) => samples.push(s),
            None => blocked += 1,
        }
    }
    Ok(StabilityData {
        seed: plan.seed,
        blocked,
        samples,
    })
}

#[cfg(test)]
mod tests {
    use super::{draws, DataPlan, Draw, ObjectDraws, PlanObject, SampleSet};

    fn key(d: &Draw) -> (String, bool, bool, [f32; 3], f32, [f32; 2]) {
        let e = d.error;
        (
            d.item.spec.clone(),
            d.set == SampleSet::Novel,
            d.table,
            [e.x_mm, e.y_mm, e.theta_deg],
            d.spread_offset,
            d.grasp_offset,
        )
    }

    #[test]
    fn more_rounds_keep_the_first_rounds_grasps_and_draw_primitives_with_the_next_seed() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/db.toml");
        let db = config::DbConfig::load(&path).unwrap();
        let plan = |primitives, novel, seed, rounds| DataPlan {
            primitives,
            novel,
            library: ObjectDraws::default(),
            evaluation: ObjectDraws::default(),
            seed,
            rounds,
            threads: 1,
        };
        let one: Vec<_> = draws(&db, &plan(6, 5, 1, 1))
            .unwrap()
            .iter()
            .map(key)
            .collect();
        let two: Vec<_> = draws(&db, &plan(6, 5, 1, 2))
            .unwrap()
            .iter()
            .map(key)
            .collect();
        let seed_two: Vec<_> = draws(&db, &plan(6, 0, 2, 1))
            .unwrap()
            .iter()
            .map(key)
            .collect();
        assert_eq!(two.len(), 17);
        assert_eq!(two[..11], one[..]);
        assert_eq!(two[11..], seed_two[..]);
        assert!(
            two[11..].iter().all(|k| !k.1),
            "the second round has no novel object"
        );
        assert_eq!(two.iter().filter(|k| k.1).count(), 5);
    }

    #[test]
    fn library_and_evaluation_draws_follow_the_novel_ones_in_their_sets_and_families() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/db.toml");
        let db = config::DbConfig::load(&path).unwrap();
        let objects = |specs: &[(&str, &str)]| {
            specs
                .iter()
                .map(|(spec, family)| PlanObject {
                    spec: spec.to_string(),
                    family: family.to_string(),
                })
                .collect()
        };
        let mut plan = DataPlan {
            primitives: 4,
            novel: 3,
            library: ObjectDraws {
                objects: objects(&[
                    ("box:width=60,depth=90,height=150", "slab"),
                    ("cylinder:diameter=70,height=120", "can"),
                ]),
                draws: 5,
            },
            evaluation: ObjectDraws {
                objects: objects(&[("novel:mug", "cup")]),
                draws: 2,
            },
            seed: 3,
            rounds: 2,
            threads: 1,
        };
        let all = draws(&db, &plan).unwrap();
        assert_eq!(all.len(), 4 + 3 + 5 + 2 + 4);
        let sets: Vec<SampleSet> = all.iter().map(|d| d.set).collect();
        let families: Vec<&str> = all.iter().map(|d| d.family.as_str()).collect();
        assert_eq!(sets[4..7], [SampleSet::Novel; 3]);
        assert_eq!(sets[7..12], [SampleSet::Training; 5]);
        assert_eq!(families[7..12], ["slab", "can", "slab", "can", "slab"]);
        assert_eq!(sets[12..14], [SampleSet::Evaluation; 2]);
        assert_eq!(families[12..14], ["cup", "cup"]);
        assert!(sets[14..].iter().all(|s| *s == SampleSet::Training));
        assert!(all[..4].iter().chain(&all[14..]).all(|d| [
            "box",
            "cylinder",
            "ellipsoid",
            "sphere"
        ]
        .contains(&d.family.as_str())));
        // The added objects do not move the primitives' and novel objects' draws.
        let before: Vec<_> = all.iter().map(key).collect();
        plan.library.draws = 0;
        plan.evaluation.draws = 0;
        let without: Vec<_> = draws(&db, &plan).unwrap().iter().map(key).collect();
        assert_eq!(before[..7], without[..7]);
        assert_eq!(before[14..], without[7..]);
        // Objects named with no draws asked are not needed; draws with no objects are refused.
        plan.evaluation = ObjectDraws {
            objects: Vec::new(),
            draws: 1,
        };
        assert!(draws(&db, &plan).is_err());
    }
}
