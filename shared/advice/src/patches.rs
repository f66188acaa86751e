//! The local-geometry path (the paper's Section IV-C): far from all experience, the hand
//! explored around its grasp; the points its pads felt are grouped into contact regions,
//! fitted with the quadratic patches of Eq. 2 (`local_geometry`), each made a mesh over the
//! region it covers, and a grasp is planned on those meshes with the eigengrasp planner
//! (`planner`). The answer is the hand motion from the explored grasp to the planned one,
//! given only when the planned grasp holds under the patches' uncertainty
//! ([`PATCH_UNCERTAINTY`]) and is clearly better than the explored grasp on the same patches.
//!
//! Here, beside Algorithm 1, rather than in `planner` or `local_geometry`: it answers the
//! same question the database does ("this grasp is unstable: how should the hand move?") from
//! the exploration message the executor sends, while those two crates know nothing of the
//! wire. The experience-query process serves it; the offline tools call it in-process.

use hand::parry_bridge::{from_glam_point, to_glam_point};
use ipc::{ExplorationResult, MAX_PATCHES};
use local_geometry::{fit_patches, ContactPoint, FitSettings, Patch, PatchMesh, RegionSettings};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use planner::{
    CloseError, ClosedHand, Neighbourhood, ObjectTarget, PlannerSettings, PlanningTarget,
    SupportPlane, SurfacePoint, TargetLoad,
};
use std::sync::Arc;
use std::time::Instant;

/// Parameters of the path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LocalGeometrySettings {
    pub regions: RegionSettings,
    pub fit: FitSettings,
    /// Each patch's mesh reaches this far beyond the region its points cover, mm: the planner
    /// may place a contact only there.
    pub margin_mm: f64,
    /// Grid cells per side of a patch's mesh.
    pub mesh_cells: usize,
    /// The object's mass for the lift and shake checks: unknown, so a heavy guess, kg.
    pub assumed_mass_kg: f32,
    /// The planner's search on the patches.
    pub planner: PlannerSettings,
    /// A planned grasp farther than this from the explored one is not taken: the patches
    /// say nothing of the object beyond the explored neighbourhood, mm and rad.
    pub max_shift_mm: f32,
    pub max_turn_rad: f32,
    /// The planned grasp replaces the explored one only when its epsilon on the patches is at
    /// least this many times the explored grasp's (when that holds on them at all): moving
    /// costs a new approach, and the patches are not the object.
    pub min_gain: f64,
    /// Of the planned grasp's goal moved by each of [`PATCH_UNCERTAINTY`], at least this
    /// many must still hold on the patches: the patches are known to a fraction of a mm
    /// where they were felt and not at all beyond, and the hand's approach on the object
    /// stops where the object is, not where the patches end.
    pub min_held_under_uncertainty: usize,
}

/// Moves of a planned grasp's goal in its hand frame, mm: none (the grasp closed again where
/// the search's approach stopped, as the executor will close it), the approach stopping
/// 10 mm early (on a surface the exploration did not reach), and 5 mm to either side along
/// and across the pads.
pub const PATCH_UNCERTAINTY: [[f32; 3]; 6] = [
    [0.0, 0.0, 0.0],
    [0.0, 0.0, -10.0],
    [5.0, 0.0, 0.0],
    [-5.0, 0.0, 0.0],
    [0.0, 5.0, 0.0],
    [0.0, -5.0, 0.0],
];

impl Default for LocalGeometrySettings {
    fn default() -> Self {
        LocalGeometrySettings {
            regions: RegionSettings::default(),
            fit: FitSettings::default(),
            margin_mm: 5.0,
            mesh_cells: 8,
            assumed_mass_kg: 0.4,
            planner: PlannerSettings {
                // The counts end the search (deterministic); the budget is a cap for a loaded
                // machine, within the executor's deadline for the answer.
                budget_ms: 5000,
                top_k: 4,
                max_chains: 8,
                min_chains: 4,
                neighbourhood: Some(Neighbourhood {
                    max_shift_mm: 40.0,
                    max_turn_rad: 0.6,
                }),
                ..PlannerSettings::default()
            },
            max_shift_mm: 60.0,
            max_turn_rad: 0.8,
            min_gain: 1.5,
            min_held_under_uncertainty: PATCH_UNCERTAINTY.len(),
        }
    }
}

/// Why the path gave no adjustment.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LocalGeometryError {
    #[error("explored {points} points, fitted {patches} patches: a grasp needs two at least")]
    TooFewPatches { points: usize, patches: usize },
    #[error("the patches make no mesh: {0}")]
    Mesh(String),
    // Shown in the message, so not a `source` too (anyhow's chain would say it twice).
    #[error("planning on the patches: {0}")]
    Plan(planner::PlanError),
    #[error("the grasp planned on the patches is {shift_mm:.0} mm and {turn_deg:.0} deg from the explored one: beyond what was explored")]
    TooFar { shift_mm: f32, turn_deg: f32 },
    #[error("the explored grasp holds on the patches (epsilon {kept:.3}) and the planned one is not clearly better (epsilon {planned:.3}): kept")]
    NotBetter { kept: f64, planned: f64 },
    #[error("of {grasps} grasps planned on the patches none holds under {needed} of the {moves} moves of the patches' uncertainty (best: {best})")]
    Uncertain {
        grasps: usize,
        needed: usize,
        moves: usize,
        best: usize,
    },
}

impl From<planner::PlanError> for LocalGeometryError {
    fn from(e: planner::PlanError) -> Self {
        LocalGeometryError::Plan(e)
    }
}

/// What the path planned: the motion and spread change from the explored grasp's goal, the
/// patches it planned on, and the grasp's quality on them.
#[derive(Debug, Clone, PartialEq)]
pub struct LocalPlan {
    pub motion: Isometry3<f32>,
    pub spread_change: f32,
    pub epsilon: f64,
}

/// The patches fitted to an exploration, and how long fitting took.
pub fn fitted_patches(
    exploration: &ExplorationResult,
    settings: &LocalGeometrySettings,
) -> Vec<Patch> {
    let (points, normals, pads) = exploration.felt();
    let contacts: Vec<ContactPoint> = points
        .iter()
        .zip(normals)
        .zip(pads)
        .map(|((p, n), &pad)| ContactPoint {
            position: Point3::from(*p),
            pad_normal: Vector3::from(*n),
            pad,
        })
        .collect();
    let (mut patches, _) = fit_patches(&contacts, &settings.regions, &settings.fit);
    // The best-supported first, if more than the wire can carry.
    patches.sort_by_key(|p| std::cmp::Reverse(p.inliers));
    patches
}

/// The explored patches as a planning target, in the explored grasp's hand frame: the
/// patches' meshes closed on by the simulated hand, the table and gravity as the executor
/// sent them, a guessed load at the middle of what was felt.
#[derive(Debug)]
pub struct PatchTarget {
    meshes: ObjectTarget,
    load: TargetLoad,
    support: Option<SupportPlane>,
    /// Contacts farther than this from a patch are off what was explored, mm.
    on_patch_mm: f32,
}

impl PatchTarget {
    pub fn new(
        patches: &[Patch],
        exploration: &ExplorationResult,
        settings: &LocalGeometrySettings,
    ) -> Result<Self, LocalGeometryError> {
        let (mut vertices, mut triangles) = (Vec::new(), Vec::new());
        for p in patches {
            let mesh = PatchMesh::of(p, settings.margin_mm, settings.mesh_cells);
            let base = vertices.len() as u32;
            vertices.extend(mesh.vertices);
            triangles.extend(mesh.triangles.iter().map(|t| t.map(|i| i + base)));
        }
        let object = world::Object::from_surface_mesh(
            "local geometry",
            &vertices,
            &triangles,
            Some(settings.assumed_mass_kg),
        )
        .map_err(|e| LocalGeometryError::Mesh(e.to_string()))?;
        // The object lies between the patches: its centre, for the load, is their middle.
        let centre = patches
            .iter()
            .map(|p| p.frame.translation.vector.cast::<f32>())
            .sum::<Vector3<f32>>()
            / patches.len().max(1) as f32;
        let max_radius_mm = vertices
            .iter()
            .map(|v| (v.coords - centre).norm())
            .fold(1.0, f32::max);
        let load = TargetLoad {
            centre_of_mass: Point3::from(centre),
            max_radius_mm,
            mass_kg: settings.assumed_mass_kg,
            gravity: Vector3::from(exploration.gravity),
        };
        let support = (exploration.on_table != 0).then(|| SupportPlane {
            point: Point3::from(exploration.table_point_mm),
            normal: Vector3::from(exploration.table_normal),
        });
        Ok(PatchTarget {
            meshes: ObjectTarget::new(
                Arc::new(object),
                Isometry3::identity(),
                false,
                world::ClosureSettings::default(),
            ),
            load,
            support,
            on_patch_mm: 1.0,
        })
    }

    /// Distance of `point` to the nearest patch mesh, mm.
    fn distance_to_patches(&self, point: &Point3<f32>) -> f32 {
        let scene = self.meshes.scene();
        scene
            .object
            .shape
            .parts()
            .iter()
            .map(|(pose, shape)| {
                let p = shape.project_point(pose, to_glam_point(point), false);
                (from_glam_point(p.point) - point).norm()
            })
            .fold(f32::INFINITY, f32::min)
    }
}

impl PlanningTarget for PatchTarget {
    fn nearest_surface(&self, point: &Point3<f32>) -> Option<SurfacePoint> {
        self.meshes.nearest_surface(point)
    }

    fn bounds(&self) -> (Point3<f32>, Point3<f32>) {
        self.meshes.bounds()
    }

    fn load(&self) -> TargetLoad {
        self.load
    }

    fn support(&self) -> Option<SupportPlane> {
        self.support
    }

    fn close_hand(&self, goal: &Isometry3<f32>, spread: f32) -> Result<ClosedHand, CloseError> {
        self.meshes.close_hand(goal, spread)
    }

    fn allowed(&self, point: &Point3<f32>) -> bool {
        self.distance_to_patches(point) <= self.on_patch_mm
    }
}

/// The grasp at `hand_pose` with `spread` closed again on `target` with its goal moved by
/// each of [`PATCH_UNCERTAINTY`] (in its hand frame): the analysis of each closure that
/// holds.
pub fn under_uncertainty<T: PlanningTarget>(
    target: &T,
    hand_pose: &Isometry3<f32>,
    spread: f32,
    settings: &LocalGeometrySettings,
) -> Vec<Option<planner::GraspAnalysis>> {
    PATCH_UNCERTAINTY
        .iter()
        .map(|[x, y, z]| {
            let goal = hand_pose * Translation3::new(*x, *y, *z);
            planner::holding_at(target, &goal, spread, &settings.planner)
        })
        .collect()
}

/// Fits, plans and bounds: the adjustment planned on an exploration's local geometry.
pub fn plan_on_patches(
    exploration: &ExplorationResult,
    patches: &[Patch],
    settings: &LocalGeometrySettings,
) -> Result<LocalPlan, LocalGeometryError> {
    if patches.len() < 2 {
        return Err(LocalGeometryError::TooFewPatches {
            points: exploration.point_count as usize,
            patches: patches.len(),
        });
    }
    let target = PatchTarget::new(patches, exploration, settings)?;
    let plan = planner::plan(&target, &settings.planner)?;
    let within_reach = |g: &&planner::PlannedGrasp| {
        g.hand_pose.translation.vector.norm() <= settings.max_shift_mm
            && g.hand_pose.rotation.angle() <= settings.max_turn_rad
    };
    let reachable: Vec<&planner::PlannedGrasp> = plan.grasps.iter().filter(within_reach).collect();
    if reachable.is_empty() {
        let first = plan.grasps[0].hand_pose;
        return Err(LocalGeometryError::TooFar {
            shift_mm: first.translation.vector.norm(),
            turn_deg: first.rotation.angle().to_degrees(),
        });
    }
    // The first, in the planner's order, that holds under the patches' uncertainty; its
    // epsilon is the one closed again where the executor will close it. Candidates after it
    // are not closed.
    let mut most_held = 0;
    let mut chosen = None;
    for g in &reachable {
        let closures = under_uncertainty(&target, &g.hand_pose, g.spread, settings);
        let held = closures.iter().flatten().count();
        most_held = most_held.max(held);
        if let Some(at_goal) = closures[0].filter(|_| held >= settings.min_held_under_uncertainty) {
            chosen = Some((**g, at_goal));
            break;
        }
    }
    let Some((best, at_goal)) = chosen else {
        return Err(LocalGeometryError::Uncertain {
            grasps: reachable.len(),
            needed: settings.min_held_under_uncertainty,
            moves: PATCH_UNCERTAINTY.len(),
            best: most_held,
        });
    };
    let kept = planner::holding_at(
        &target,
        &Isometry3::identity(),
        exploration.spread,
        &settings.planner,
    );
    if let Some(kept) = kept.filter(|k| at_goal.epsilon < settings.min_gain * k.epsilon) {
        return Err(LocalGeometryError::NotBetter {
            kept: kept.epsilon,
            planned: at_goal.epsilon,
        });
    }
    Ok(LocalPlan {
        motion: best.hand_pose,
        spread_change: best.spread - exploration.spread,
        epsilon: at_goal.epsilon,
    })
}

/// The whole path on one exploration: the plan (or why none), the patches' residuals (at
/// most `MAX_PATCHES`, best supported first) and the time fitting and planning took.
pub fn answer_exploration(
    exploration: &ExplorationResult,
    settings: &LocalGeometrySettings,
) -> (Result<LocalPlan, LocalGeometryError>, Vec<f32>, u64) {
    let started = Instant::now();
    let patches = fitted_patches(exploration, settings);
    let plan = plan_on_patches(exploration, &patches, settings);
    let residuals = patches
        .iter()
        .take(MAX_PATCHES)
        .map(|p| p.residual_mm as f32)
        .collect();
    (plan, residuals, started.elapsed().as_nanos() as u64)
}
