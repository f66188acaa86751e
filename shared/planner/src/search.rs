//! The search: simulated annealing chains over hand pose, spread and closure on the contact
//! energy; the lowest-energy states of each chain are checked by a guarded closure, and the
//! closures that touch with two links or more by the quasi-static analysis (epsilon first,
//! the lift and shake programs only on force-closure grasps).
//!
//! Deterministic for a seed: one random stream, a fixed order of chains, closures and
//! analyses, and a stopping rule on counts. The time budget only cuts a search short (the
//! plan says so in `budget_reached`).

use crate::eigengrasp::Posture;
use crate::energy::{ContactEnergy, HandState};
use crate::settings::{
    Neighbourhood, Plan, PlanError, PlannedGrasp, PlannerSettings, PoseRobustness,
};
use crate::target::ClosedHand;
use crate::target::PlanningTarget;
use grasp_quality::{analyse_grasp_if_holds, GraspAnalysis, QualitySettings};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::time::Instant;

/// Annealing temperatures, start and end (energies are O(1) per virtual contact).
const TEMPERATURE_START: f32 = 1.0;
const TEMPERATURE_END: f32 = 0.01;
/// Step sizes at the start temperature; they shrink with its square root, to a tenth.
const STEP_POSITION_MM: f32 = 10.0;
const STEP_ROTATION_RAD: f32 = 0.25;
const STEP_SPREAD_RAD: f32 = 0.25;
const STEP_CLOSURE: f32 = 0.08;
/// Tries to find a chain's start whose approach the support does not block.
const START_TRIES: usize = 50;
/// Two hand poses closer than these (and spreads within `SAME_SPREAD_RAD`) are one grasp.
const SAME_POSITION_MM: f32 = 8.0;
const SAME_ROTATION_RAD: f32 = 0.15;
const SAME_SPREAD_RAD: f32 = 0.15;
/// The closure's goal lies this far past the palm's surface point, so the approach ends at
/// contact rather than in the air, mm.
const APPROACH_OVERSHOOT_MM: f32 = 10.0;
/// The palm starts a chain this far off the surface, mm: the first of these whose approach
/// the support does not block.
const START_STANDOFFS_MM: [f32; 5] = [2.0, 20.0, 40.0, 70.0, 100.0];

fn gaussian(rng: &mut ChaCha8Rng) -> f32 {
    // Box-Muller.
    let u: f32 = rng.random_range(f32::EPSILON..1.0);
    let v: f32 = rng.random();
    (-2.0 * u.ln()).sqrt() * (2.0 * std::f32::consts::PI * v).cos()
}

fn gaussian3(rng: &mut ChaCha8Rng) -> Vector3<f32> {
    Vector3::new(gaussian(rng), gaussian(rng), gaussian(rng))
}

fn unit_vector(rng: &mut ChaCha8Rng) -> Vector3<f32> {
    loop {
        let v = gaussian3(rng);
        let n = v.norm();
        if n > 1e-3 {
            return v / n;
        }
    }
}

/// A rotation whose z axis is `z`, turned by `roll` about it.
fn frame_with_z(z: &Vector3<f32>, roll: f32) -> UnitQuaternion<f32> {
    let helper = if z.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let x = helper.cross(z).normalize();
    let y = z.cross(&x);
    let m = nalgebra::Matrix3::from_columns(&[x, y, *z]);
    let base = UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_matrix_unchecked(m));
    base * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), roll)
}

fn same_grasp(a: &Isometry3<f32>, sa: f32, b: &Isometry3<f32>, sb: f32) -> bool {
    (a.translation.vector - b.translation.vector).norm() < SAME_POSITION_MM
        && a.rotation.angle_to(&b.rotation) < SAME_ROTATION_RAD
        && (sa - sb).abs() < SAME_SPREAD_RAD
}

/// One search on one target.
struct Search<'a, T: PlanningTarget + ?Sized, S: PlanningTarget + ?Sized> {
    target: &'a T,
    /// A faster stand-in whose closures screen candidates before the target's.
    screen: Option<&'a S>,
    settings: PlannerSettings,
    energy: ContactEnergy<'a, T>,
    rng: ChaCha8Rng,
    started: Instant,
    found: Vec<PlannedGrasp>,
    closures: usize,
    screening_closures: usize,
    first_grasp_ms: Option<f64>,
    budget_reached: bool,
}

/// The analysis of a closed hand on a target, when the closure is usable (not stopped by the
/// support, its approach clear of it, two links or more touching, every contact allowed) and
/// the grasp holds: force closure, lift and shake.
fn holding<T: PlanningTarget + ?Sized, U: PlanningTarget + ?Sized>(
    target: &T,
    energy: &ContactEnergy<'_, U>,
    closed: &ClosedHand,
    spread: f32,
    quality: &QualitySettings,
) -> Option<GraspAnalysis> {
    if closed.stopped_by_support || energy.approach_blocked(&closed.hand_pose, spread) {
        return None;
    }
    let mut links: Vec<usize> = closed.contacts.iter().map(|c| c.link.index()).collect();
    links.dedup();
    if links.len() < 2
        || !closed
            .contacts
            .iter()
            .all(|c| target.allowed(&(closed.hand_pose * c.position)))
    {
        return None;
    }
    // Everything in the hand frame, as the analysis takes it.
    let load = target.load();
    let to_hand = closed.hand_pose.inverse();
    analyse_grasp_if_holds(
        &closed.contacts,
        &(to_hand * load.centre_of_mass),
        load.max_radius_mm,
        load.mass_kg,
        &(to_hand.rotation * load.gravity),
        quality,
    )
}

impl<T: PlanningTarget + ?Sized, S: PlanningTarget + ?Sized> Search<'_, T, S> {
    fn elapsed_ms(&self) -> f64 {
        self.started.elapsed().as_secs_f64() * 1e3
    }

    fn out_of_time(&mut self) -> bool {
        if self.elapsed_ms() >= self.settings.budget_ms as f64 {
            self.budget_reached = true;
        }
        self.budget_reached
    }

    /// A chain's start: the palm just off the surface point nearest a random point around
    /// the target, facing it, at a random roll, spread and closure.
    fn start(&mut self) -> Option<(HandState, f32)> {
        if let Some(n) = self.settings.neighbourhood {
            return self.start_near(n);
        }
        let (lo, hi) = self.target.bounds();
        let centre = nalgebra::center(&lo, &hi);
        let radius = (hi - lo).norm() / 2.0;
        let support = self.target.support();
        for _ in 0..START_TRIES {
            let u = unit_vector(&mut self.rng);
            let roll = self.rng.random_range(0.0..std::f32::consts::TAU);
            let spread = self.rng.random_range(0.0..std::f32::consts::FRAC_PI_2);
            let closure = self.rng.random_range(0.1..0.7);
            if support.is_some_and(|s| u.dot(&s.normal) < -0.2) {
                continue;
            }
            let Some(surface) = self.target.nearest_surface(&(centre + u * (radius + 40.0))) else {
                continue;
            };
            if !self.target.allowed(&surface.point) {
                continue;
            }
            // Farther off when the open hand would cross the support: a low object is
            // reached by the fingertips, the palm held above it.
            for standoff in START_STANDOFFS_MM {
                let state = HandState {
                    pose: Isometry3::from_parts(
                        Translation3::from(surface.point.coords + surface.normal * standoff),
                        frame_with_z(&-surface.normal, roll),
                    ),
                    posture: Posture { spread, closure },
                };
                let e = self.energy.energy(&state);
                if e.is_finite() {
                    return Some((state, e));
                }
            }
        }
        None
    }

    /// A chain's start near the target frame's pose: a random shift and turn within a third
    /// of the neighbourhood, a random spread and closure.
    fn start_near(&mut self, n: Neighbourhood) -> Option<(HandState, f32)> {
        for _ in 0..START_TRIES {
            let shift = gaussian3(&mut self.rng) * (n.max_shift_mm / 3.0);
            let turn = gaussian3(&mut self.rng) * (n.max_turn_rad / 3.0);
            let state = HandState {
                pose: Isometry3::from_parts(
                    Translation3::from(shift),
                    UnitQuaternion::from_scaled_axis(turn),
                ),
                posture: Posture {
                    spread: self.rng.random_range(0.0..std::f32::consts::FRAC_PI_2),
                    closure: self.rng.random_range(0.1..0.7),
                },
            };
            if !n.contains(&state.pose) {
                continue;
            }
            let e = self.energy.energy(&state);
            if e.is_finite() {
                return Some((state, e));
            }
        }
        None
    }

    fn neighbour(&mut self, state: &HandState, temperature: f32) -> HandState {
        let f = (temperature / TEMPERATURE_START).sqrt().max(0.1);
        let dp = gaussian3(&mut self.rng) * (STEP_POSITION_MM * f);
        let turn = gaussian3(&mut self.rng) * (STEP_ROTATION_RAD * f);
        let spread = state.posture.spread + gaussian(&mut self.rng) * STEP_SPREAD_RAD * f;
        let closure = state.posture.closure + gaussian(&mut self.rng) * STEP_CLOSURE * f;
        HandState {
            pose: Isometry3::from_parts(
                Translation3::from(state.pose.translation.vector + dp),
                UnitQuaternion::from_scaled_axis(turn) * state.pose.rotation,
            ),
            posture: Posture { spread, closure }.clamped(),
        }
    }

    /// One annealing chain; its lowest-energy distinct states, lowest first.
    fn chain(&mut self) -> Vec<(f32, HandState)> {
        let Some((mut state, mut e)) = self.start() else {
            return Vec::new();
        };
        let keep = self.settings.closures_per_chain;
        let mut best: Vec<(f32, HandState)> = vec![(e, state)];
        let steps = self.settings.steps_per_chain;
        let cooling = (TEMPERATURE_END / TEMPERATURE_START).powf(1.0 / steps as f32);
        let mut temperature = TEMPERATURE_START;
        for _ in 0..steps {
            let candidate = self.neighbour(&state, temperature);
            let ec = match self.settings.neighbourhood {
                Some(n) if !n.contains(&candidate.pose) => f32::INFINITY,
                _ => self.energy.energy(&candidate),
            };
            let accept = ec < e || {
                let p = (-(ec - e) / temperature).exp();
                self.rng.random::<f32>() < p
            };
            if accept && ec.is_finite() {
                state = candidate;
                e = ec;
                offer(&mut best, keep, e, state);
            }
            temperature *= cooling;
        }
        best
    }

    /// Closes the hand from an annealed state and analyses what it holds (first on the
    /// stand-in, if any); the grasp when it is force closure and holds through lift and shake.
    fn check(&mut self, energy: f32, state: &HandState) -> Option<PlannedGrasp> {
        let palm = self.energy.palm_distance(&state.pose).unwrap_or(0.0);
        let depth = palm.max(0.0) + APPROACH_OVERSHOOT_MM;
        let goal = state.pose * Translation3::new(0.0, 0.0, depth);
        let spread = state.posture.spread;
        let quality = self.settings.quality;
        if let Some(screen) = self.screen {
            self.closures += 1;
            self.screening_closures += 1;
            let closed = screen.close_hand(&goal, spread).ok()?;
            holding(screen, &self.energy, &closed, spread, &quality)?;
        }
        self.closures += 1;
        let closed = self.target.close_hand(&goal, spread).ok()?;
        if self
            .settings
            .neighbourhood
            .is_some_and(|n| !n.contains(&closed.hand_pose))
        {
            return None;
        }
        let analysis = holding(self.target, &self.energy, &closed, spread, &quality)?;
        Some(PlannedGrasp {
            hand_pose: closed.hand_pose,
            spread,
            joints: closed.joints,
            analysis,
            energy,
            palm_contact: closed.contacts.iter().any(|c| c.link == hand::LinkId::Palm),
            robustness: None,
        })
    }

    /// The share of the displacements under which `grasp` still holds: the hand closed from
    /// where the grasp's approach starts, with the object displaced (the hand displaced the
    /// other way in the object's frame).
    fn robustness(&mut self, grasp: &PlannedGrasp, r: &PoseRobustness) -> f32 {
        let load = self.target.load();
        let up = -load.gravity.try_normalize(1e-6).unwrap_or_else(Vector3::z);
        let across = frame_with_z(&up, 0.0);
        let (ax, ay) = (across * Vector3::x(), across * Vector3::y());
        let pivot = load.centre_of_mass.coords;
        let displacements = [
            (ax * r.shift_mm, r.turn_rad),
            (-ax * r.shift_mm, -r.turn_rad),
            (ay * r.shift_mm, -r.turn_rad),
            (-ay * r.shift_mm, r.turn_rad),
        ];
        let goal = grasp.hand_pose * Translation3::new(0.0, 0.0, APPROACH_OVERSHOOT_MM);
        let quality = self.settings.quality;
        let mut held = 0;
        for (shift, turn) in displacements {
            let turn = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_unchecked(up), turn);
            let moved = Translation3::from(pivot + shift) * turn * Translation3::from(-pivot);
            self.closures += 1;
            let Ok(closed) = self
                .target
                .close_hand(&(moved.inverse() * goal), grasp.spread)
            else {
                continue;
            };
            if holding(self.target, &self.energy, &closed, grasp.spread, &quality).is_some() {
                held += 1;
            }
        }
        held as f32 / displacements.len() as f32
    }

    fn record(&mut self, grasp: PlannedGrasp) {
        if self.first_grasp_ms.is_none() {
            self.first_grasp_ms = Some(self.elapsed_ms());
        }
        match self
            .found
            .iter_mut()
            .find(|g| same_grasp(&g.hand_pose, g.spread, &grasp.hand_pose, grasp.spread))
        {
            Some(same) if same.analysis.epsilon < grasp.analysis.epsilon => *same = grasp,
            Some(_) => {}
            None => self.found.push(grasp),
        }
    }

    fn run(mut self) -> Result<Plan, PlanError> {
        // With the robustness check, enough grasps for it to choose from.
        let wanted = self
            .settings
            .robustness_check()
            .map_or(self.settings.top_k, |r| {
                self.settings.top_k.max(r.candidates)
            });
        let mut chains = 0;
        while chains < self.settings.max_chains && !self.out_of_time() {
            if chains >= self.settings.min_chains && self.found.len() >= wanted {
                break;
            }
            chains += 1;
            for (energy, state) in self.chain() {
                if self.out_of_time() {
                    break;
                }
                if let Some(grasp) = self.check(energy, &state) {
                    self.record(grasp);
                }
            }
        }
        let by_palm_then_epsilon = |a: &PlannedGrasp, b: &PlannedGrasp| {
            b.palm_contact
                .cmp(&a.palm_contact)
                .then(b.analysis.epsilon.total_cmp(&a.analysis.epsilon))
        };
        let mut grasps = std::mem::take(&mut self.found);
        grasps.sort_by(by_palm_then_epsilon);
        if let Some(r) = self.settings.robustness_check() {
            // The budget may cut this short too: the unchecked grasps keep their place
            // after the checked ones.
            grasps.truncate(r.candidates.max(self.settings.top_k));
            for i in 0..grasps.len().min(r.candidates) {
                if self.out_of_time() {
                    break;
                }
                grasps[i].robustness = Some(self.robustness(&grasps[i], &r));
            }
            let held = |g: &PlannedGrasp| g.robustness.unwrap_or(-1.0);
            grasps.sort_by(|a, b| held(b).total_cmp(&held(a)).then(by_palm_then_epsilon(a, b)));
        }
        let planning_ms = self.elapsed_ms();
        grasps.truncate(self.settings.top_k);
        match self.first_grasp_ms {
            Some(first_grasp_ms) if !grasps.is_empty() => Ok(Plan {
                grasps,
                closures: self.closures,
                screening_closures: self.screening_closures,
                chains,
                planning_ms,
                first_grasp_ms,
                budget_reached: self.budget_reached,
            }),
            _ => Err(PlanError::NoGraspFound {
                closures: self.closures,
                chains,
                planning_ms,
            }),
        }
    }
}

/// Keeps the `keep` lowest-energy states that are distinct grasps, lowest first.
fn offer(best: &mut Vec<(f32, HandState)>, keep: usize, e: f32, state: HandState) {
    let same =
        |s: &HandState| same_grasp(&s.pose, s.posture.spread, &state.pose, state.posture.spread);
    if let Some(i) = best.iter().position(|(_, s)| same(s)) {
        if e < best[i].0 {
            best[i] = (e, state);
        } else {
            return;
        }
    } else {
        best.push((e, state));
    }
    best.sort_by(|a, b| a.0.total_cmp(&b.0));
    best.truncate(keep);
}

/// Plans grasps on `target`: the best distinct grasps that hold (force closure, lift and
/// shake), or `NoGraspFound`.
pub fn plan<T: PlanningTarget + ?Sized>(
    target: &T,
    settings: &PlannerSettings,
) -> Result<Plan, PlanError> {
    plan_screened::<T, T>(target, None, settings)
}

/// Plans on `target`, screening each candidate first by a closure on `screen` (a faster
/// stand-in of the same surface, e.g. a mesh's convex decomposition): only candidates that
/// hold there are closed on the target. The grasps are the target's.
pub fn plan_screened<T: PlanningTarget + ?Sized, S: PlanningTarget + ?Sized>(
    target: &T,
    screen: Option<&S>,
    settings: &PlannerSettings,
) -> Result<Plan, PlanError> {
    settings.validate()?;
    let search = Search {
        target,
        screen,
        settings: *settings,
        energy: ContactEnergy::new(target, settings.approach_backoff_mm),
        rng: ChaCha8Rng::seed_from_u64(settings.seed),
        started: Instant::now(),
        found: Vec::new(),
        closures: 0,
        screening_closures: 0,
        first_grasp_ms: None,
        budget_reached: false,
    };
    search.run()
}

/// How the grasp closed at `goal` with `spread` holds on `target`, judged as the search
/// judges its candidates (usable closure, force closure, lift and shake): its analysis, or
/// None when it does not hold or the approach cannot start. For comparing a planned grasp
/// with one the hand already has.
pub fn holding_at<T: PlanningTarget + ?Sized>(
    target: &T,
    goal: &Isometry3<f32>,
    spread: f32,
    settings: &PlannerSettings,
) -> Option<GraspAnalysis> {
    let closed = target.close_hand(goal, spread).ok()?;
    let energy = ContactEnergy::new(target, settings.approach_backoff_mm);
    holding(target, &energy, &closed, spread, &settings.quality)
}
