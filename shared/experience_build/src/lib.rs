//! Building the experience database (the `experience` crate's schema): find the stable grasps on every primitive model, then simulate the
//! grasps perturbed around each one on the configured grid, on every core.
//!
//! Deterministic: the simulation has no randomness and every result lands at the index of
//! its job, whatever thread ran it, so the same config gives the same bytes.

use config::DbConfig;
use experience::schema::{
    quantise_normal, quantise_reading, ExperienceData, ModelRecord, StableGraspRecord, READINGS,
};
use hand::pose_to_array;
use nalgebra::Isometry3;
use sim_world::{GraspOutcome, PoseError, SimWorld};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;
use world::grasp::primitive_grasp;
use world::{GraspPose, Object, Primitive};

mod resimulate;
pub use resimulate::{
    resimulate_sample, sampled_grasps, Drift, SampledGrasp, RESIMULATED_STABLE_GRASPS,
};

/// A build that cannot go on.
#[derive(Debug, thiserror::Error)]
pub enum BuildError {
    #[error("model {model}: {why}")]
    Model { model: String, why: String },
    #[error("no stable grasp on {0}: every candidate failed force closure, lift or shake")]
    NoStableGrasp(String),
}

/// Counts finished simulations, for a progress bar on another thread.
#[derive(Debug, Default)]
pub struct Progress {
    pub done: AtomicUsize,
    pub total: AtomicUsize,
}

/// One simulated grasp as stored.
#[derive(Clone, Debug, PartialEq)]
pub struct GraspRecord {
    pub joints: [f32; 7],
    pub readings: [u8; READINGS],
    pub contacts: Vec<[f32; 3]>,
    pub normals: Vec<[i8; 3]>,
    /// The tactile cell of each contact.
    pub cells: Vec<u8>,
}

impl GraspRecord {
    pub fn from_outcome(outcome: &GraspOutcome) -> Self {
        let mut readings = [0u8; READINGS];
        for (r, &v) in readings.iter_mut().zip(&outcome.tactile.readings) {
            *r = quantise_reading(v);
        }
        GraspRecord {
            joints: outcome.joints.recorded(),
            readings,
            contacts: outcome
                .tactile
                .contacts
                .iter()
                .map(|c| c.position.coords.into())
                .collect(),
            cells: outcome
                .tactile
                .contacts
                .iter()
                .map(|c| c.cell as u8)
                .collect(),
            normals: outcome
                .tactile
                .contacts
                .iter()
                .map(|c| {
                    [
                        quantise_normal(c.normal.x),
                        quantise_normal(c.normal.y),
                        quantise_normal(c.normal.z),
                    ]
                })
                .collect(),
        }
    }

    /// A grasp that could not be made (the approach was blocked): no contacts, hand open.
    fn blocked(spread: f32) -> Self {
        GraspRecord {
            joints: hand::HandJoints::open(spread).recorded(),
            readings: [0; READINGS],
            contacts: Vec::new(),
            normals: Vec::new(),
            cells: Vec::new(),
        }
    }
}

/// The model `spec` (one of the database's: `ExperienceData::model_spec`) closed on with its
/// own grasp and a pose error, in the quasi-static world at its default settings, recorded as
/// the builder records a grasp (None when the approach is blocked): how checks ask the query
/// about a situation the database knows.
pub fn replay_grasp(spec: &str, error: PoseError) -> Option<GraspRecord> {
    let item = world::load_object(spec, &world::default_objects_dir()).ok()?;
    let grasp = item.grasp(None).ok()?.to_pose().ok()?;
    let sim = SimWorld::of_item(&item, error);
    let outcome = sim.execute(&grasp.hand_in_object, grasp.spread).ok()?;
    Some(GraspRecord::from_outcome(&outcome))
}

/// Builds the database of `config` (its text stored for `inspect`) and writes it to `path`
/// atomically.
pub fn build_database_file(
    config: &DbConfig,
    config_text: &str,
    threads: usize,
    progress: &Progress,
    path: &std::path::Path,
) -> Result<(), BuildFileError> {
    let data = build(config, config_text, threads, progress)?;
    experience::write_database(&data, path)?;
    Ok(())
}

/// A database that could not be built or written.
#[derive(Debug, thiserror::Error)]
pub enum BuildFileError {
    #[error(transparent)]
    Build(#[from] BuildError),
    #[error(transparent)]
    Write(#[from] experience::DbError),
}

/// The adjustment that undoes a pose error for a hand planned at `hand` (object frame, the
/// object nominally at the world origin): `Adj = hand^-1 * E * hand`, the hand motion in its
/// own frame after which the hand is back at `hand` relative to the moved object.
pub fn undoing_adjustment(hand: &Isometry3<f32>, error: &PoseError) -> Isometry3<f32> {
    hand.inverse() * error.apply_to(&Isometry3::identity()) * hand
}

fn model_record(p: &Primitive) -> ModelRecord {
    let (kind, dims_mm) = match *p {
        Primitive::Box {
            width,
            depth,
            height,
        } => (0, [width, depth, height]),
        Primitive::Cylinder { diameter, height } => (1, [diameter, height, 0.0]),
        Primitive::Ellipsoid { a, b, c } => (2, [a, b, c]),
        Primitive::Sphere { diameter } => (3, [diameter, 0.0, 0.0]),
    };
    ModelRecord { kind, dims_mm }
}

/// Whether the grasp holds in the dynamic world with the object on the table where it
/// should be: approach, close to touch, squeeze, lift and shake, scored 1 (held, moving less
/// than the thresholds).
fn holds_in_dynamic_world(
    object: Arc<Object>,
    pose: &GraspPose,
    table: bool,
    settings: sim_world::WorldSettings,
) -> bool {
    use sim_world::dynamics::{DynamicWorld, DynamicsSettings, ScoreThresholds};
    let backoff = settings.closure.approach_backoff_mm;
    let mut world = DynamicWorld::new(
        object,
        PoseError::default(),
        table,
        settings,
        DynamicsSettings::default(),
    );
    if world
        .guarded_move(&pose.hand_in_object, pose.spread, backoff)
        .is_err()
    {
        return false;
    }
    world.close_to_touch();
    world
        .squeeze_lift_and_shake(&ScoreThresholds::default())
        .score
        >= 1.0
}

/// Whether two grasps on one model are one by `distinct`: nearer than all its limits.
pub fn same_grasp(a: &GraspPose, b: &GraspPose, distinct: &config::DistinctGrasps) -> bool {
    let shift = (a.hand_in_object.translation.vector - b.hand_in_object.translation.vector).norm();
    let turn = a
        .hand_in_object
        .rotation
        .angle_to(&b.hand_in_object.rotation)
        .to_degrees();
    let spread = (a.spread - b.spread).abs().to_degrees();
    shift < distinct.position_mm && turn < distinct.turn_deg && spread < distinct.spread_deg
}

/// The grasps that hold, in model then candidate order, less each one that is the same as
/// one of its model's kept before it.
fn distinct_grasps(holding: Vec<Stable>, distinct: &config::DistinctGrasps) -> Vec<Stable> {
    let mut kept: Vec<Stable> = Vec::with_capacity(holding.len());
    for s in holding {
        let repeats = kept
            .iter()
            .any(|k| k.model == s.model && same_grasp(&k.pose, &s.pose, distinct));
        if !repeats {
            kept.push(s);
        }
    }
    kept
}

struct Stable {
    model: usize,
    grasp_index: usize,
    pose: GraspPose,
    object: Arc<Object>,
    record: GraspRecord,
    epsilon: f32,
}

/// The grid points of the config, in storage order (x slowest, then y, theta, spread).
pub fn grid_points(config: &DbConfig) -> Vec<[f32; 4]> {
    let g = &config.grid;
    let mut out = Vec::with_capacity(g.len());
    for x in g.x_mm.values() {
        for y in g.y_mm.values() {
            for t in g.theta_deg.values() {
                for &s in &g.spread_deg {
                    out.push([x, y, t.to_radians(), s.to_radians()]);
                }
            }
        }
    }
    out
}

/// Runs `work(i)` for every `i < n` on `threads` threads and returns the results in order.
fn parallel_map<T: Send>(n: usize, threads: usize, work: impl Fn(usize) -> T + Sync) -> Vec<T> {
    let next = AtomicUsize::new(0);
    let chunk = 64;
    let mut parts: Vec<Vec<(usize, T)>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (0..threads.max(1))
            .map(|_| {
                scope.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let start = next.fetch_add(chunk, Ordering::Relaxed);
                        if start >= n {
                            break;
                        }
                        for i in start..(start + chunk).min(n) {
                            mine.push((i, work(i)));
                        }
                    }
                    mine
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| h.join().expect("a build worker panicked"))
            .collect()
    });
    let mut all: Vec<(usize, T)> = parts.drain(..).flatten().collect();
    all.sort_by_key(|(i, _)| *i);
    all.into_iter().map(|(_, t)| t).collect()
}

fn spread_in_range(spread: f32) -> f32 {
    spread.clamp(hand::barrett::SPREAD_RANGE.0, hand::barrett::SPREAD_RANGE.1)
}

/// The grasp `pose` on `object` closed with the object where the grasp was planned (a
/// stable grasp's own record comes from this), and the world it closed in.
fn closed_as_planned(
    object: &Arc<Object>,
    pose: &GraspPose,
    table: bool,
    settings: sim_world::WorldSettings,
) -> Option<(SimWorld, GraspOutcome)> {
    let sim = SimWorld::new(object.clone(), PoseError::default(), table, settings);
    let outcome = sim.execute(&pose.hand_in_object, pose.spread).ok()?;
    Some((sim, outcome))
}

/// One local entry: the stable grasp `pose` closed with the object moved by grid point `g`
/// (x mm, y mm, theta rad, spread change rad), and the adjustment that undoes the move.
fn local_entry(
    object: &Arc<Object>,
    pose: &GraspPose,
    g: [f32; 4],
    table: bool,
    settings: sim_world::WorldSettings,
) -> ([f32; 8], GraspRecord) {
    let error = PoseError {
        x_mm: g[0],
        y_mm: g[1],
        theta_deg: g[2].to_degrees(),
    };
    let spread = spread_in_range(pose.spread + g[3]);
    let sim = SimWorld::new(object.clone(), error, table, settings);
    let record = match sim.execute(&pose.hand_in_object, spread) {
        Ok(outcome) => GraspRecord::from_outcome(&outcome),
        Err(_) => GraspRecord::blocked(spread),
    };
    let adj = undoing_adjustment(&pose.hand_in_object, &error);
    let mut adjustment = [0f32; 8];
    adjustment[..7].copy_from_slice(&pose_to_array(&adj));
    adjustment[7] = pose.spread - spread;
    (adjustment, record)
}

/// `build` on a worker thread, calling `report(done, total)` every `every` until it ends:
/// for callers that show progress (a progress bar) while the grasps are simulated.
pub fn build_reporting(
    config: &DbConfig,
    config_text: &str,
    threads: usize,
    every: std::time::Duration,
    mut report: impl FnMut(usize, usize),
) -> Result<ExperienceData, BuildError> {
    use std::sync::atomic::Ordering;
    let progress = Progress::default();
    std::thread::scope(|scope| {
        let worker = scope.spawn(|| build(config, config_text, threads, &progress));
        while !worker.is_finished() {
            report(
                progress.done.load(Ordering::Relaxed),
                progress.total.load(Ordering::Relaxed),
            );
            std::thread::sleep(every);
        }
        worker.join().expect("the build thread panicked")
    })
}

/// Builds the database content from a config (and its text, stored for `inspect`).
pub fn build(
    config: &DbConfig,
    config_text: &str,
    threads: usize,
    progress: &Progress,
) -> Result<ExperienceData, BuildError> {
    let models = config.primitives.models();
    let candidates = &config.stable_grasps.candidates;
    let table = config.stable_grasps.table;
    let settings = config.world;
    let grid = grid_points(config);
    progress.total.store(
        models.len() * candidates.len() + models.len() * grid.len(),
        Ordering::Relaxed,
    );

    // Stable grasps: every candidate on every model, kept when it holds.
    let objects: Vec<Arc<Object>> = models
        .iter()
        .map(|m| {
            Object::from_primitive(m)
                .map(Arc::new)
                .map_err(|e| BuildError::Model {
                    model: m.spec(),
                    why: e.to_string(),
                })
        })
        .collect::<Result<_, _>>()?;
    let dynamic_check = config.stable_grasps.dynamic_check;
    let tries = parallel_map(models.len() * candidates.len(), threads, |i| {
        let (m, c) = (i / candidates.len(), i % candidates.len());
        let result = primitive_grasp(&models[m], &candidates[c])
            .and_then(|spec| spec.to_pose().ok())
            .and_then(|pose| {
                let (sim, outcome) = closed_as_planned(&objects[m], &pose, table, settings)?;
                let a = sim.analyse(&outcome);
                let holds = a.force_closure
                    && a.lift_ok
                    && a.shake_ok
                    && (!dynamic_check
                        || !models[m].stands_on_table()
                        || holds_in_dynamic_world(objects[m].clone(), &pose, table, settings));
                holds.then(|| Stable {
                    model: m,
                    grasp_index: c,
                    pose,
                    object: objects[m].clone(),
                    record: GraspRecord::from_outcome(&outcome),
                    epsilon: a.epsilon as f32,
                })
            });
        progress.done.fetch_add(1, Ordering::Relaxed);
        result
    });
    let stable = distinct_grasps(
        tries.into_iter().flatten().collect(),
        &config.stable_grasps.distinct,
    );
    for (m, model) in models.iter().enumerate() {
        if !stable.iter().any(|s| s.model == m) {
            return Err(BuildError::NoStableGrasp(model.spec()));
        }
    }
    // Jobs we will not run (models without as many stable grasps as candidates) are done.
    progress.total.store(
        models.len() * candidates.len() + stable.len() * grid.len(),
        Ordering::Relaxed,
    );

    // Local experience: every stable grasp perturbed at every grid point.
    let entries = parallel_map(stable.len() * grid.len(), threads, |i| {
        let (s, g) = (&stable[i / grid.len()], grid[i % grid.len()]);
        let (adjustment, record) = local_entry(&s.object, &s.pose, g, table, settings);
        progress.done.fetch_add(1, Ordering::Relaxed);
        (g, adjustment, record)
    });

    let mut data = ExperienceData {
        build_config: config_text.to_string(),
        models: models.iter().map(model_record).collect(),
        ..Default::default()
    };
    data.stable_contact_offsets.push(0);
    for (k, s) in stable.iter().enumerate() {
        data.stable.push(StableGraspRecord {
            model: s.model as u32,
            grasp: s.grasp_index as u32,
            hand_pose: pose_to_array(&s.pose.hand_in_object),
            joints: s.record.joints,
            epsilon: s.epsilon,
            local_start: (k * grid.len()) as u32,
            local_count: grid.len() as u32,
        });
        data.stable_readings.extend_from_slice(&s.record.readings);
        data.stable_contacts
            .extend(s.record.contacts.iter().flatten());
        data.stable_normals
            .extend(s.record.normals.iter().flatten());
        let (boxes, counts) = experience::schema::pad_bounds(&s.record.contacts, &s.record.cells);
        data.stable_pad_bounds.extend_from_slice(&boxes);
        data.stable_pad_counts.extend_from_slice(&counts);
        data.stable_contact_offsets
            .push((data.stable_contacts.len() / 3) as u32);
    }
    data.local_contact_offsets.push(0);
    for (g, adjustment, record) in &entries {
        data.local_perturbations.extend_from_slice(g);
        data.local_adjustments.extend_from_slice(adjustment);
        data.local_joints.extend_from_slice(&record.joints);
        data.local_readings.extend_from_slice(&record.readings);
        data.local_contacts.extend(record.contacts.iter().flatten());
        data.local_normals.extend(record.normals.iter().flatten());
        let (boxes, counts) = experience::schema::pad_bounds(&record.contacts, &record.cells);
        data.local_pad_bounds.extend_from_slice(&boxes);
        data.local_pad_counts.extend_from_slice(&counts);
        data.local_contact_offsets
            .push((data.local_contacts.len() / 3) as u32);
    }
    add_blocks(&mut data);
    Ok(data)
}

/// Union of bounds: boxes joined, fewest contacts per pad over the members that have any
/// contacts (0 on every pad when none has: the empty boxes tell that), spread range joined.
struct BoundsUnion {
    boxes: [f32; experience::schema::PAD_BOUNDS_LEN],
    min_counts: [u8; experience::schema::PADS],
    spreads: [f32; 2],
    max_contacts: u8,
    any: bool,
}

impl BoundsUnion {
    fn new() -> Self {
        use experience::schema::{PADS, PAD_BOUNDS_LEN};
        let mut boxes = [0f32; PAD_BOUNDS_LEN];
        for p in 0..PADS {
            boxes[6 * p..6 * p + 3].fill(f32::INFINITY);
            boxes[6 * p + 3..6 * p + 6].fill(f32::NEG_INFINITY);
        }
        BoundsUnion {
            boxes,
            min_counts: [u8::MAX; PADS],
            spreads: [f32::INFINITY, f32::NEG_INFINITY],
            max_contacts: 0,
            any: false,
        }
    }

    /// Adds one member: its boxes, per-pad counts, spread range, most contacts, and whether
    /// it has contacts.
    fn add(
        &mut self,
        boxes: &[f32],
        counts: &[u8],
        spreads: [f32; 2],
        max_contacts: u8,
        has_contacts: bool,
    ) {
        self.spreads[0] = self.spreads[0].min(spreads[0]);
        self.spreads[1] = self.spreads[1].max(spreads[1]);
        self.max_contacts = self.max_contacts.max(max_contacts);
        if !has_contacts {
            return;
        }
        self.any = true;
        for (m, &c) in self.min_counts.iter_mut().zip(counts) {
            *m = (*m).min(c);
        }
        for p in 0..experience::schema::PADS {
            for k in 0..3 {
                self.boxes[6 * p + k] = self.boxes[6 * p + k].min(boxes[6 * p + k]);
                self.boxes[6 * p + 3 + k] = self.boxes[6 * p + 3 + k].max(boxes[6 * p + 3 + k]);
            }
        }
    }

    /// Appends the union to one level's arrays: boxes, counts, spreads, most contacts.
    fn push_into(
        mut self,
        (boxes, counts, spreads, max_contacts): (
            &mut Vec<f32>,
            &mut Vec<u8>,
            &mut Vec<f32>,
            &mut Vec<u8>,
        ),
    ) {
        if !self.any {
            self.min_counts = [0; experience::schema::PADS];
        }
        boxes.extend_from_slice(&self.boxes);
        counts.extend_from_slice(&self.min_counts);
        spreads.extend_from_slice(&self.spreads);
        max_contacts.push(self.max_contacts);
    }
}

/// The per-block, per-group and per-neighbourhood bounds of the query (see
/// `ExperienceData::block_pad_bounds`), made again from the entries (any earlier ones are
/// replaced).
pub fn add_blocks(data: &mut ExperienceData) {
    use experience::schema::{BLOCK_ENTRIES, GROUP_BLOCKS, JOINTS, PADS, PAD_BOUNDS_LEN};
    for boxes in [
        &mut data.block_pad_bounds,
        &mut data.block_spreads,
        &mut data.group_pad_bounds,
        &mut data.group_spreads,
        &mut data.neighbourhood_pad_bounds,
        &mut data.neighbourhood_spreads,
    ] {
        boxes.clear();
    }
    for counts in [
        &mut data.block_pad_counts,
        &mut data.block_max_contacts,
        &mut data.group_pad_counts,
        &mut data.group_max_contacts,
        &mut data.neighbourhood_pad_counts,
        &mut data.neighbourhood_max_contacts,
    ] {
        counts.clear();
    }
    let entries = data.local_entries();
    let union_of_entries = |data: &ExperienceData, range: std::ops::Range<usize>| {
        let mut union = BoundsUnion::new();
        for j in range {
            let spread = data.local_joints[j * JOINTS];
            let counts = &data.local_pad_counts[j * PADS..(j + 1) * PADS];
            let contacts = data.local_contact_offsets[j + 1] - data.local_contact_offsets[j];
            union.add(
                &data.local_pad_bounds[j * PAD_BOUNDS_LEN..(j + 1) * PAD_BOUNDS_LEN],
                counts,
                [spread, spread],
                contacts.min(u8::MAX as u32) as u8,
                counts.iter().any(|&c| c > 0),
            );
        }
        union
    };
    for start in (0..entries).step_by(BLOCK_ENTRIES) {
        union_of_entries(data, start..(start + BLOCK_ENTRIES).min(entries)).push_into((
            &mut data.block_pad_bounds,
            &mut data.block_pad_counts,
            &mut data.block_spreads,
            &mut data.block_max_contacts,
        ));
    }
    for i in 0..data.stable.len() {
        let start = data.stable[i].local_start as usize;
        let end = start + data.stable[i].local_count as usize;
        union_of_entries(data, start..end).push_into((
            &mut data.neighbourhood_pad_bounds,
            &mut data.neighbourhood_pad_counts,
            &mut data.neighbourhood_spreads,
            &mut data.neighbourhood_max_contacts,
        ));
    }
    let blocks = entries.div_ceil(BLOCK_ENTRIES);
    for start in (0..blocks).step_by(GROUP_BLOCKS) {
        let mut group = BoundsUnion::new();
        for b in start..(start + GROUP_BLOCKS).min(blocks) {
            let boxes = &data.block_pad_bounds[b * PAD_BOUNDS_LEN..(b + 1) * PAD_BOUNDS_LEN];
            group.add(
                boxes,
                &data.block_pad_counts[b * PADS..(b + 1) * PADS],
                [data.block_spreads[2 * b], data.block_spreads[2 * b + 1]],
                data.block_max_contacts[b],
                (0..PADS).any(|q| boxes[6 * q] <= boxes[6 * q + 3]),
            );
        }
        group.push_into((
            &mut data.group_pad_bounds,
            &mut data.group_pad_counts,
            &mut data.group_spreads,
            &mut data.group_max_contacts,
        ));
    }
}
