//! The simulated hand behind `trial::Hand`: one object at its true pose, in the quasi-static
//! world (the object never moves; lift and shake are the resistance program's) or the
//! dynamic one (rapier: the object is pushed, lifted and shaken, and its motion in the hand is
//! measured). It alone (with the oracle judge beside it) touches the truth.

use crate::tactile_frame;
use ipc::{Header, MotionPhase, StabilityVerdict, TactileFrame};
use nalgebra::Isometry3;
use sim_world::dynamics::{DynamicWorld, DynamicsSettings, Phase, ScoreThresholds};
use sim_world::{GraspOutcome, PoseError, SimWorld, WorldSettings};
use std::sync::{Arc, Mutex};
use trial::{ClosureMotion, Hand, HandError, HoldOutcome};
use world::{GraspAnalysis, Object, Scene};

/// Which world the simulated hand acts in.
#[derive(Debug)]
enum Model {
    QuasiStatic {
        world: SimWorld,
        at: Option<(Isometry3<f32>, f32)>,
    },
    Dynamic {
        world: Box<DynamicWorld>,
        thresholds: ScoreThresholds,
    },
}

/// The simulated hand: one object at its true pose.
#[derive(Debug)]
pub struct SimHand {
    model: Model,
    /// The truth the oracle judges by: the scene as the last closure left it.
    truth: Arc<Mutex<Scene>>,
    closed: Option<GraspOutcome>,
}

impl SimHand {
    /// The hand in the quasi-static world.
    pub fn new(
        object: Arc<Object>,
        error: PoseError,
        table: bool,
        settings: WorldSettings,
    ) -> Self {
        let world = SimWorld::new(object, error, table, settings);
        SimHand {
            truth: Arc::new(Mutex::new(world.scene.clone())),
            model: Model::QuasiStatic { world, at: None },
            closed: None,
        }
    }

    /// The hand in the default world, dynamic or quasi-static: the offline tools' and the
    /// tests' choice, with every figure at its default.
    pub fn in_default_world(
        object: Arc<Object>,
        error: PoseError,
        table: bool,
        dynamic: bool,
    ) -> Self {
        let settings = WorldSettings::default();
        if dynamic {
            Self::dynamic(
                object,
                error,
                table,
                settings,
                Default::default(),
                Default::default(),
            )
        } else {
            Self::new(object, error, table, settings)
        }
    }

    /// The hand in the dynamic world.
    pub fn dynamic(
        object: Arc<Object>,
        error: PoseError,
        table: bool,
        settings: WorldSettings,
        dynamics: DynamicsSettings,
        thresholds: ScoreThresholds,
    ) -> Self {
        let world = DynamicWorld::new(object, error, table, settings, dynamics);
        SimHand {
            truth: Arc::new(Mutex::new(world.scene())),
            model: Model::Dynamic {
                world: Box::new(world),
                thresholds,
            },
            closed: None,
        }
    }

    /// The scene as the last closure left it (the simulated truth).
    pub fn scene(&self) -> Scene {
        self.truth
            .lock()
            .map_or_else(|e| e.into_inner().clone(), |s| s.clone())
    }

    /// The last closure, with what the simulator knows of it.
    pub fn closed(&self) -> Option<&GraspOutcome> {
        self.closed.as_ref()
    }

    /// The quasi-static analysis of the last closure, with the object where it was then.
    pub fn analysis(&self) -> Option<GraspAnalysis> {
        let closed = self.closed.as_ref()?;
        Some(match &self.model {
            Model::QuasiStatic { world, .. } => world.analyse(closed),
            Model::Dynamic { world, .. } => world.analyse(closed),
        })
    }

    /// A judge that asks the simulated truth instead of the tactile estimate (an upper bound
    /// for what a stability classifier can do): the quasi-static analysis of the frame's grasp
    /// with the object where the hand's last closure left it.
    pub fn oracle_judge(&self) -> OracleJudge {
        let settings = match &self.model {
            Model::QuasiStatic { world, .. } => world.settings,
            Model::Dynamic { world, .. } => world.world_settings,
        };
        OracleJudge {
            truth: Arc::clone(&self.truth),
            settings,
        }
    }

    fn remember(&mut self, outcome: GraspOutcome, scene: Scene) -> TactileFrame {
        let frame = tactile_frame(Header::default(), &outcome);
        self.closed = Some(outcome);
        if let Ok(mut truth) = self.truth.lock() {
            *truth = scene;
        }
        frame
    }
}

// The trait's signatures, repeated by every hand (the scripted test hand's too).
impl Hand for SimHand {
    fn guarded_move(
        &mut self,
        goal: &Isometry3<f32>,
        spread: f32,
        backoff_mm: f32,
    ) -> Result<(), HandError> {
        self.closed = None;
        let blocked = |e: world::MotionError| HandError::Blocked { why: e.to_string() };
        match &mut self.model {
            Model::QuasiStatic { world, at } => {
                let pose = world
                    .simulator
                    .guarded_approach_from(&world.scene, goal, spread, backoff_mm)
                    .map_err(blocked)?;
                *at = Some((pose, spread));
            }
            Model::Dynamic { world, .. } => {
                world
                    .guarded_move(goal, spread, backoff_mm)
                    .map_err(blocked)?;
            }
        }
        Ok(())
    }

    fn close(&mut self) -> Result<TactileFrame, HandError> {
        let (outcome, scene) = match &mut self.model {
            Model::QuasiStatic { world, at } => {
                let (pose, spread) = at.ok_or(HandError::NotClosed)?;
                (world.close_at(pose, spread), world.scene.clone())
            }
            Model::Dynamic { world, .. } => (world.close_to_touch(), world.scene()),
        };
        Ok(self.remember(outcome, scene))
    }

    fn last_closure_motion(&self) -> Option<ClosureMotion> {
        match &self.model {
            // The quasi-static object never moves.
            Model::QuasiStatic { .. } => None,
            Model::Dynamic { world, .. } => world.last_closure_motion().map(|m| ClosureMotion {
                push_mm: m.push_mm,
                turn_deg: m.turn_deg,
            }),
        }
    }

    fn open(&mut self) {
        // The dynamic hand opens (and backs off) at the start of its next guarded move.
        self.closed = None;
    }

    fn on_table(&self) -> bool {
        self.scene().table
    }

    fn squeeze_lift_and_shake(&mut self) -> Result<HoldOutcome, HandError> {
        let analysis = self.analysis().ok_or(HandError::NotClosed)?;
        match &mut self.model {
            Model::QuasiStatic { .. } => Ok(hold_outcome(&analysis)),
            Model::Dynamic { world, thresholds } => {
                let measured = world.squeeze_lift_and_shake(thresholds);
                Ok(HoldOutcome {
                    lifted: measured.lifted,
                    held_through_shake: measured.held_through_shake,
                    moved_in_hand: measured.score < 1.0 && measured.held_through_shake,
                    force_closure: Some(analysis.force_closure),
                    epsilon: Some(analysis.epsilon as f32),
                    max_displacement_mm: Some(measured.max_displacement_mm),
                    max_rotation_deg: Some(measured.max_rotation_deg),
                    moved_during: Some(measured.moved_during.map_or(MotionPhase::Never, phase)),
                    dropped_at: measured.dropped_at.map_or(MotionPhase::Never, phase),
                })
            }
        }
    }
}

/// The world's phase as the wire names it.
fn phase(p: Phase) -> MotionPhase {
    match p {
        Phase::Closure => MotionPhase::Closure,
        Phase::Squeeze => MotionPhase::Squeeze,
        Phase::Lift => MotionPhase::Lift,
        Phase::Shake => MotionPhase::Shake,
    }
}

/// The quasi-static world's answer to "how does it hold?": lift and shake are the resistance
/// program's; a grasp without force closure moves in the hand (the paper's 0.5).
pub fn hold_outcome(a: &GraspAnalysis) -> HoldOutcome {
    HoldOutcome {
        lifted: a.lift_ok,
        held_through_shake: a.lift_ok && a.shake_ok,
        moved_in_hand: !a.force_closure,
        force_closure: Some(a.force_closure),
        epsilon: Some(a.epsilon as f32),
        max_displacement_mm: None,
        max_rotation_deg: None,
        moved_during: None,
        dropped_at: match (a.lift_ok, a.shake_ok) {
            (false, _) => MotionPhase::Lift,
            (true, false) => MotionPhase::Shake,
            (true, true) => MotionPhase::Never,
        },
    }
}

/// Judges a frame by the simulated truth: the grasp at the frame's hand pose and joints,
/// analysed with the true contacts, the object where the hand's last closure left it.
/// Stable = force closure and holds through lift and shake.
#[derive(Debug, Clone)]
pub struct OracleJudge {
    truth: Arc<Mutex<Scene>>,
    settings: WorldSettings,
}

impl OracleJudge {
    /// The oracle of a scene that does not move.
    pub fn of_scene(scene: Scene, settings: WorldSettings) -> Self {
        OracleJudge {
            truth: Arc::new(Mutex::new(scene)),
            settings,
        }
    }

    /// The scene the oracle judges in now.
    pub fn scene(&self) -> Scene {
        self.truth
            .lock()
            .map_or_else(|e| e.into_inner().clone(), |s| s.clone())
    }

    /// The truth's analysis of the grasp a frame was read from.
    pub fn analyse(&self, frame: &TactileFrame) -> GraspAnalysis {
        let hand_pose = hand::pose_from_array(&frame.hand_pose);
        let joints = hand::HandJoints::from_recorded(frame.joints);
        let scene = self
            .truth
            .lock()
            .map_or_else(|e| e.into_inner().clone(), |s| s.clone());
        sim_world::analyse_in_scene(
            &world::HandSimulator::new(self.settings.closure),
            &scene,
            &hand_pose,
            &joints,
            &self.settings.quality,
        )
    }
}

impl trial::Judge for OracleJudge {
    fn judge(&mut self, frame: &TactileFrame) -> StabilityVerdict {
        let a = self.analyse(frame);
        let now = ipc::now_ns();
        let stable = a.force_closure && a.lift_ok && a.shake_ok;
        // The truth is sure of itself.
        StabilityVerdict::on_frame(frame, now, stable, !stable, a.epsilon as f32)
    }
}
