//! Contact wrenches and the grasp analysis that uses them.
//!
//! Each contact is a soft finger (Barrett links are rubber): its friction cone is linearised
//! by `cone_edges` unit-normal forces `n + mu t_k` plus two pure-torsion edges `n +- mu r n`
//! (r = `torsional_radius_mm`, the contact patch radius) about the normal. Torques are taken
//! about the object's centre of mass and divided by its max radius, as GraspIt! does, so
//! forces and torques share one unit (newtons per newton of normal force).

use crate::hull::{origin_depth, Wrench};
use crate::resist::{resist_wrench, ResistOutcome};
use hand::LinkId;
use nalgebra::{Point3, Rotation3, Vector3};
use serde::{Deserialize, Serialize};

/// A contact between a hand link and the object, in the hand frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ObjectContact {
    pub link: LinkId,
    /// Contact point on the object surface, mm.
    pub position: Point3<f32>,
    /// The object's outward surface normal there (the finger pushes along its opposite).
    pub normal: Vector3<f32>,
}

/// Parameters of the quasi-static analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct QualitySettings {
    /// Coulomb friction coefficient between the rubber links and the object. GraspIt! gives
    /// rubber on wood/plastic/metal 1.0; we default to 0.5 to stay on the safe side.
    pub friction: f32,
    /// Edges of the linearised friction cone (GraspIt!: 8).
    pub cone_edges: usize,
    /// Radius of the soft contact patch that gives torsional friction, mm (0: hard finger).
    pub torsional_radius_mm: f32,
    /// Largest total normal force one finger can apply, N.
    pub finger_force_limit_n: f32,
    /// Largest normal force the palm (pushed by the arm) can apply, N.
    pub palm_force_limit_n: f32,
    /// The shake turns the wrist through +-this many degrees about the palm normal.
    pub shake_deg: f32,
    /// Number of wrist angles checked over the shake range (ends included).
    pub shake_steps: usize,
    /// Epsilon at or below this is not force closure (numerical zero).
    pub force_closure_min_epsilon: f64,
}

impl Default for QualitySettings {
    fn default() -> Self {
        QualitySettings {
            friction: 0.5,
            cone_edges: 8,
            torsional_radius_mm: 5.0,
            finger_force_limit_n: 15.0,
            palm_force_limit_n: 30.0,
            shake_deg: 60.0,
            shake_steps: 13,
            force_closure_min_epsilon: 1e-5,
        }
    }
}

/// Result of the grasp analysis.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct GraspAnalysis {
    /// Ferrari-Canny epsilon (L1 grasp wrench space); <= 0 when not force closure.
    pub epsilon: f64,
    pub force_closure: bool,
    /// The contacts hold the weight while the object is lifted.
    pub lift_ok: bool,
    /// The contacts hold the weight at every wrist angle of the shake.
    pub shake_ok: bool,
    /// Total normal force needed to hold the object during the lift, N (None: cannot).
    pub lift_force_n: Option<f64>,
    /// The largest total normal force needed over the shake, N (None: cannot).
    pub shake_force_n: Option<f64>,
}

/// Any unit vector orthogonal to `n`.
fn tangent_basis(n: &Vector3<f64>) -> (Vector3<f64>, Vector3<f64>) {
    let helper = if n.x.abs() < 0.9 {
        Vector3::x()
    } else {
        Vector3::y()
    };
    let t1 = n.cross(&helper).normalize();
    (t1, n.cross(&t1))
}

/// Which force-limit group a contact belongs to: palm 0, fingers 1..=3.
pub fn force_group(link: LinkId) -> usize {
    link.finger().map_or(0, |f| 1 + f.index())
}

/// The primitive wrenches of every contact, with the contact index each came from.
pub fn contact_wrenches(
    contacts: &[ObjectContact],
    centre_of_mass: &Point3<f32>,
    max_radius_mm: f32,
    settings: &QualitySettings,
) -> Vec<(usize, Wrench)> {
    let mu = settings.friction as f64;
    let rho = max_radius_mm.max(1e-3) as f64;
    let com = centre_of_mass.cast::<f64>();
    let mut out = Vec::new();
    for (i, c) in contacts.iter().enumerate() {
        // The finger pushes into the object: against the outward normal.
        let push = -c.normal.cast::<f64>().normalize();
        let arm = c.position.cast::<f64>() - com;
        let (t1, t2) = tangent_basis(&push);
        let mut add = |force: Vector3<f64>, torsion: f64| {
            let torque = arm.cross(&force) + push * torsion;
            out.push((
                i,
                Wrench::from_column_slice(&[
                    force.x,
                    force.y,
                    force.z,
                    torque.x / rho,
                    torque.y / rho,
                    torque.z / rho,
                ]),
            ));
        };
        for k in 0..settings.cone_edges {
            let angle = 2.0 * std::f64::consts::PI * k as f64 / settings.cone_edges as f64;
            add(push + (t1 * angle.cos() + t2 * angle.sin()) * mu, 0.0);
        }
        if settings.torsional_radius_mm > 0.0 {
            let torsion = mu * settings.torsional_radius_mm as f64;
            add(push, torsion);
            add(push, -torsion);
        }
    }
    out
}

/// Analyses a grasp: contacts and the object's centre of mass in the hand frame, the
/// object's max radius and mass, and the direction of gravity in the hand frame while the
/// hand holds the object (the shake turns it about the palm normal, the hand's z axis).
pub fn analyse_grasp(
    contacts: &[ObjectContact],
    centre_of_mass: &Point3<f32>,
    max_radius_mm: f32,
    mass_kg: f32,
    gravity_in_hand: &Vector3<f32>,
    settings: &QualitySettings,
) -> GraspAnalysis {
    let problem = HoldProblem::new(contacts, centre_of_mass, max_radius_mm, mass_kg, settings);
    let epsilon = origin_depth(&problem.points);
    let lift = problem.lift(gravity_in_hand);
    let shake = problem.shake(gravity_in_hand, settings);
    problem.analysis(epsilon, lift, shake, settings)
}

/// The same analysis, cheapest part first, stopping at the first failure: the lift program
/// (one LP), the shake programs, then the epsilon (a 6-D hull, the dearest part). Some only
/// for a grasp that holds through lift and shake in force closure, and then equal to
/// `analyse_grasp`'s. A planner screening many closures calls this.
// The same inputs as `analyse_grasp` (the duplicates tool pairs the two signatures): two
// entry points to one analysis, both on `HoldProblem`.
pub fn analyse_grasp_if_holds(
    contacts: &[ObjectContact],
    centre_of_mass: &Point3<f32>,
    max_radius_mm: f32,
    mass_kg: f32,
    gravity_in_hand: &Vector3<f32>,
    settings: &QualitySettings,
) -> Option<GraspAnalysis> {
    let problem = HoldProblem::new(contacts, centre_of_mass, max_radius_mm, mass_kg, settings);
    let lift = problem.lift(gravity_in_hand);
    lift.total_force_n?;
    let shake = problem.shake(gravity_in_hand, settings);
    shake?;
    let epsilon = origin_depth(&problem.points);
    let analysis = problem.analysis(epsilon, lift, shake, settings);
    analysis.force_closure.then_some(analysis)
}

/// The wrenches of a grasp with their force-limit groups, and the weight to hold.
struct HoldProblem {
    points: Vec<Wrench>,
    groups: Vec<usize>,
    limits: [f64; 4],
    weight_n: f64,
}

impl HoldProblem {
    fn new(
        contacts: &[ObjectContact],
        centre_of_mass: &Point3<f32>,
        max_radius_mm: f32,
        mass_kg: f32,
        settings: &QualitySettings,
    ) -> Self {
        let wrenches = contact_wrenches(contacts, centre_of_mass, max_radius_mm, settings);
        HoldProblem {
            points: wrenches.iter().map(|(_, w)| *w).collect(),
            groups: wrenches
                .iter()
                .map(|(i, _)| force_group(contacts[*i].link))
                .collect(),
            limits: [
                settings.palm_force_limit_n as f64,
                settings.finger_force_limit_n as f64,
                settings.finger_force_limit_n as f64,
                settings.finger_force_limit_n as f64,
            ],
            weight_n: mass_kg as f64 * 9.81,
        }
    }

    fn hold(&self, gravity: Vector3<f64>) -> ResistOutcome {
        let external = Wrench::from_column_slice(&[gravity.x, gravity.y, gravity.z, 0.0, 0.0, 0.0]);
        resist_wrench(&self.points, &self.groups, &self.limits, &external)
    }

    fn weight(&self, gravity_in_hand: &Vector3<f32>) -> Vector3<f64> {
        gravity_in_hand.cast::<f64>().normalize() * self.weight_n
    }

    fn lift(&self, gravity_in_hand: &Vector3<f32>) -> ResistOutcome {
        self.hold(self.weight(gravity_in_hand))
    }

    /// The largest total normal force over the shake's wrist angles; None when one cannot
    /// be held.
    fn shake(&self, gravity_in_hand: &Vector3<f32>, settings: &QualitySettings) -> Option<f64> {
        let weight = self.weight(gravity_in_hand);
        let mut shake_force: Option<f64> = Some(0.0);
        let steps = settings.shake_steps.max(2);
        for s in 0..steps {
            let angle = (-1.0 + 2.0 * s as f64 / (steps - 1) as f64) * settings.shake_deg as f64;
            let wrist = Rotation3::from_axis_angle(&Vector3::z_axis(), angle.to_radians());
            match (self.hold(wrist * weight).total_force_n, shake_force) {
                (Some(f), Some(worst)) => shake_force = Some(worst.max(f)),
                _ => shake_force = None,
            }
        }
        shake_force
    }

    fn analysis(
        &self,
        epsilon: f64,
        lift: ResistOutcome,
        shake_force: Option<f64>,
        settings: &QualitySettings,
    ) -> GraspAnalysis {
        GraspAnalysis {
            epsilon,
            force_closure: epsilon > settings.force_closure_min_epsilon,
            lift_ok: lift.total_force_n.is_some(),
            shake_ok: lift.total_force_n.is_some() && shake_force.is_some(),
            lift_force_n: lift.total_force_n,
            shake_force_n: shake_force,
        }
    }
}
