//! The rapier world of one trial: the table (fixed), the object (dynamic: its convex parts as
//! colliders, its mass and inertia), the palm (kinematic: it goes where the arm puts it) and
//! the six finger links (dynamic), each hung on a revolute joint whose motor the finger drive
//! commands.
//!
//! Joint frames: rapier's revolute joint turns about its frames' x axis; our joints turn about
//! the link frames' z axis (`hand::kinematics`). Each joint frame is the kinematic frame at
//! angle 0 turned by `Z_TO_X` (x onto z), so that rapier's joint angle is exactly our joint
//! value, and a link body's pose is its kinematic link frame.

use super::{DynamicsSettings, GRAVITY_MM_S2};
use hand::barrett;
use hand::kinematics::{finger_base, link_poses};
use hand::parry_bridge::{from_pose, to_pose};
use hand::{Finger, HandJoints, LinkId};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rapier3d::prelude::*;
use world::object::Object;

/// Collision groups: the table, the object, the hand.
const TABLE: Group = Group::GROUP_1;
const OBJECT: Group = Group::GROUP_2;
const HAND: Group = Group::GROUP_3;

/// Half extents of the table slab (its top is the plane z = 0), mm.
const TABLE_HALF_EXTENTS_MM: [f32; 3] = [1000.0, 1000.0, 50.0];

/// Where the hand waits before its first approach: far above everything, mm.
pub const PARKED_HEIGHT_MM: f32 = 2000.0;

/// Turns a frame's x axis onto its z axis (see the module doc).
fn z_to_x() -> UnitQuaternion<f32> {
    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -std::f32::consts::FRAC_PI_2)
}

/// The finger links' slots: proximal and distal of F1, F2, F3 (`LinkId::index() - 1`).
pub fn link_slot(link: LinkId) -> usize {
    link.index() - 1
}

/// The bodies, colliders and joints of the hand.
#[derive(Debug, Clone)]
pub struct HandBodies {
    pub palm: RigidBodyHandle,
    /// Finger link bodies by `link_slot`.
    pub links: [RigidBodyHandle; 6],
    /// Every hand collider with its link, palm first.
    pub colliders: Vec<(LinkId, ColliderHandle)>,
    pub proximal_joints: [ImpulseJointHandle; 3],
    pub distal_joints: [ImpulseJointHandle; 3],
}

/// The object's body and colliders.
#[derive(Debug, Clone)]
pub struct ObjectBody {
    pub body: RigidBodyHandle,
    pub colliders: Vec<ColliderHandle>,
}

/// Everything rapier simulates in one trial.
pub struct Physics {
    pub world: PhysicsWorld,
    pub hand: HandBodies,
    pub object: ObjectBody,
    pub table: ColliderHandle,
}

impl std::fmt::Debug for Physics {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Physics")
            .field("bodies", &self.world.bodies.len())
            .field("colliders", &self.world.colliders.len())
            .finish()
    }
}

/// The frame of a finger's proximal joint on the palm, at spread `spread`.
pub fn proximal_joint_frame(finger: Finger, spread: f32) -> Isometry3<f32> {
    finger_base(finger, spread)
        * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), barrett::PROXIMAL_THETA_OFFSET)
        * z_to_x()
}

/// The frame of a finger's distal joint on its proximal link.
fn distal_joint_frame(finger: Finger) -> Isometry3<f32> {
    let side = if finger == Finger::F1 { -1.0 } else { 1.0 };
    Isometry3::from_parts(
        Translation3::new(
            barrett::PROXIMAL_LENGTH_MM,
            0.0,
            side * barrett::DISTAL_AXIS_OFFSET_MM,
        ),
        UnitQuaternion::from_axis_angle(&Vector3::z_axis(), barrett::DISTAL_THETA_OFFSET),
    ) * z_to_x()
}

fn revolute(frame1: Isometry3<f32>, limits: (f32, f32)) -> GenericJoint {
    let mut joint = GenericJoint::new(JointAxesMask::LOCKED_REVOLUTE_AXES);
    joint
        .set_local_frame1(to_pose(&frame1))
        .set_local_frame2(to_pose(&Isometry3::from_parts(
            Translation3::identity(),
            z_to_x(),
        )))
        .set_limits(JointAxis::AngX, [limits.0, limits.1])
        .set_contacts_enabled(false);
    joint
}

fn groups(member: Group, filter: Group) -> InteractionGroups {
    InteractionGroups::new(member, filter, InteractionTestMode::And)
}

impl Physics {
    /// The table, the object at `object_pose` resting on it, and the open hand parked far
    /// above. The hand collides with the table only when `table_blocks_hand`.
    pub fn new(
        object: &Object,
        object_pose: &Isometry3<f32>,
        table_blocks_hand: bool,
        settings: &DynamicsSettings,
    ) -> Self {
        let mut world = PhysicsWorld::new();
        world.gravity = Vector::new(0.0, 0.0, -GRAVITY_MM_S2);
        let p = &mut world.integration_parameters;
        p.dt = settings.dt_s;
        p.num_solver_iterations = settings.solver_iterations;
        p.length_unit = 1000.0;
        // rapier's defaults are for objects a metre across: a 5 mm slop and 20 mm of
        // predictive contact are far too coarse for fingertips on a 60 mm object.
        p.normalized_allowed_linear_error = 0.0002;
        p.normalized_prediction_distance = 0.002;
        // Recycled contacts may be stale by up to the recycle distance: the tactile frame is
        // read from where things really are.
        p.contact_recycling = false;
        // Friction solved in the biased pass too: without it a squeezed object creeps in the
        // fingers (a 300 g cylinder turned 7 deg in a firm power grasp over a shake).
        p.friction_in_bias_pass = true;
        // Stiffer contacts than rapier's 30 Hz: a finger holding with 1-2 N m sank up to 4 mm
        // into the object at 30 Hz, under 0.2 mm at 300 Hz (the tactile cells sense within
        // 1 mm).
        p.contact_softness.natural_frequency = 300.0;
        p.static_contact_softness.natural_frequency = 600.0;
        let hand_table = if table_blocks_hand {
            TABLE
        } else {
            Group::NONE
        };

        let [hx, hy, hz] = TABLE_HALF_EXTENTS_MM;
        let table_body = world
            .bodies
            .insert(RigidBodyBuilder::fixed().translation(Vector::new(0.0, 0.0, -hz)));
        let table = world.colliders.insert_with_parent(
            ColliderBuilder::cuboid(hx, hy, hz)
                .friction(settings.table_friction)
                .collision_groups(groups(TABLE, OBJECT | HAND)),
            table_body,
            &mut world.bodies,
        );

        let mut mass = object
            .shape
            .mass_properties(world::object::DEFAULT_DENSITY_KG_PER_MM3);
        mass.set_mass(object.mass_kg, true);
        let object_body = world.bodies.insert(
            RigidBodyBuilder::dynamic()
                .pose(to_pose(object_pose))
                .additional_mass_properties(mass)
                .can_sleep(false),
        );
        let object_colliders = object
            .dynamic_parts()
            .iter()
            .map(|(pose, shape)| {
                world.colliders.insert_with_parent(
                    ColliderBuilder::new(shape.clone())
                        .position(*pose)
                        .density(0.0)
                        .friction(settings.hand_friction)
                        .collision_groups(groups(OBJECT, TABLE | HAND)),
                    object_body,
                    &mut world.bodies,
                )
            })
            .collect();

        let hand = Self::insert_hand(&mut world, settings, hand_table);
        let mut physics = Physics {
            world,
            hand,
            object: ObjectBody {
                body: object_body,
                colliders: object_colliders,
            },
            table,
        };
        let parked = Isometry3::translation(0.0, 0.0, PARKED_HEIGHT_MM);
        physics.place_hand(&parked, 0.0);
        physics
    }

    fn insert_hand(
        world: &mut PhysicsWorld,
        settings: &DynamicsSettings,
        hand_table: Group,
    ) -> HandBodies {
        let hand_groups = groups(HAND, OBJECT | hand_table);
        let palm = world
            .bodies
            .insert(RigidBodyBuilder::kinematic_position_based().can_sleep(false));
        let palm_collider = hand::link_collider(LinkId::Palm);
        let mut colliders = vec![(
            LinkId::Palm,
            world.colliders.insert_with_parent(
                ColliderBuilder::new(palm_collider.shape.clone())
                    .position(to_pose(&palm_collider.local))
                    .friction(settings.hand_friction)
                    .collision_groups(hand_groups),
                palm,
                &mut world.bodies,
            ),
        )];
        let armature = MassProperties::new(
            Vector::ZERO,
            0.0,
            Vector::splat(settings.link_armature_kg_mm2),
        );
        let mut links = [palm; 6];
        for link in &LinkId::ALL[1..] {
            let body = world.bodies.insert(
                RigidBodyBuilder::dynamic()
                    .additional_mass_properties(armature)
                    .can_sleep(false),
            );
            let c = hand::link_collider(*link);
            colliders.push((
                *link,
                world.colliders.insert_with_parent(
                    ColliderBuilder::new(c.shape.clone())
                        .position(to_pose(&c.local))
                        .mass(settings.link_mass_kg)
                        .friction(settings.hand_friction)
                        .collision_groups(hand_groups),
                    body,
                    &mut world.bodies,
                ),
            ));
            links[link_slot(*link)] = body;
        }
        let mut proximal_joints = Vec::new();
        let mut distal_joints = Vec::new();
        for finger in Finger::ALL {
            let proximal = links[link_slot(LinkId::Proximal(finger))];
            let distal = links[link_slot(LinkId::Distal(finger))];
            proximal_joints.push(world.impulse_joints.insert(
                palm,
                proximal,
                revolute(proximal_joint_frame(finger, 0.0), barrett::PROXIMAL_RANGE),
                true,
            ));
            distal_joints.push(world.impulse_joints.insert(
                proximal,
                distal,
                revolute(distal_joint_frame(finger), barrett::DISTAL_RANGE),
                true,
            ));
        }
        HandBodies {
            palm,
            links,
            colliders,
            proximal_joints: [proximal_joints[0], proximal_joints[1], proximal_joints[2]],
            distal_joints: [distal_joints[0], distal_joints[1], distal_joints[2]],
        }
    }

    /// Puts the hand at `hand_pose` (world) with the fingers open at `spread`, at rest: the
    /// arm moving the open hand through free space, which the trial does not simulate.
    pub fn place_hand(&mut self, hand_pose: &Isometry3<f32>, spread: f32) {
        for finger in [Finger::F1, Finger::F2] {
            let h = self.hand.proximal_joints[finger.index()];
            if let Some(j) = self.world.impulse_joints.get_mut(h, true) {
                j.data
                    .set_local_frame1(to_pose(&proximal_joint_frame(finger, spread)));
            }
        }
        let palm = &mut self.world.bodies[self.hand.palm];
        palm.set_position(to_pose(hand_pose), true);
        palm.set_next_kinematic_position(to_pose(hand_pose));
        let poses = link_poses(&HandJoints::open(spread));
        for link in &LinkId::ALL[1..] {
            let body = &mut self.world.bodies[self.hand.links[link_slot(*link)]];
            body.set_position(to_pose(&(hand_pose * poses[link.index()])), true);
            body.set_linvel(Vector::ZERO, true);
            body.set_angvel(Vector::ZERO, true);
        }
    }

    /// Moves the palm to `hand_pose` over the next step (the links follow through their
    /// joints).
    pub fn move_palm(&mut self, hand_pose: &Isometry3<f32>) {
        self.world.bodies[self.hand.palm].set_next_kinematic_position(to_pose(hand_pose));
    }

    pub fn step(&mut self) {
        self.world.step();
    }

    pub fn palm_pose(&self) -> Isometry3<f32> {
        from_pose(self.world.bodies[self.hand.palm].position())
    }

    pub fn object_pose(&self) -> Isometry3<f32> {
        from_pose(self.world.bodies[self.object.body].position())
    }

    /// A joint's angle (our joint value: proximal, or distal relative to its offset).
    pub fn joint_angle(&self, joint: ImpulseJointHandle) -> f32 {
        let Some(j) = self.world.impulse_joints.get(joint) else {
            return 0.0;
        };
        let r1 = self.world.bodies[j.body1()].rotation();
        let r2 = self.world.bodies[j.body2()].rotation();
        let joint_rot1 = *r1 * j.data.local_frame1.rotation;
        let joint_rot2 = *r2 * j.data.local_frame2.rotation;
        let err = joint_rot1.inverse() * joint_rot2;
        let half = err.x.clamp(-1.0, 1.0).asin() * 2.0;
        if joint_rot1.dot(joint_rot2) < 0.0 {
            -half
        } else {
            half
        }
    }

    /// The hand's joint values as the bodies stand now.
    pub fn joints(&self, spread: f32) -> HandJoints {
        let mut joints = HandJoints::open(spread);
        for finger in Finger::ALL {
            let i = finger.index();
            joints.proximal[i] = self.joint_angle(self.hand.proximal_joints[i]);
            joints.distal[i] = self.joint_angle(self.hand.distal_joints[i]);
        }
        joints
    }

    /// Whether a hand link touches the object now.
    pub fn link_touches_object(&self, link: LinkId) -> bool {
        self.hand
            .colliders
            .iter()
            .filter(|(l, _)| *l == link)
            .any(|(_, c)| self.collider_touches_object(*c))
    }

    /// Whether the object lies within `mm` of a hand link now (a contact point of the
    /// narrow phase at most that far apart, touching or about to).
    pub fn link_within_mm(&self, link: LinkId, mm: f32) -> bool {
        self.hand
            .colliders
            .iter()
            .filter(|(l, _)| *l == link)
            .any(|(_, c)| {
                self.object.colliders.iter().any(|o| {
                    self.world
                        .narrow_phase
                        .contact_pair(*c, *o)
                        .is_some_and(|p| {
                            p.manifolds()
                                .iter()
                                .any(|m| m.points.iter().any(|pt| pt.dist <= mm))
                        })
                })
            })
    }

    fn collider_touches_object(&self, collider: ColliderHandle) -> bool {
        self.object.colliders.iter().any(|o| {
            self.world
                .narrow_phase
                .contact_pair(collider, *o)
                .is_some_and(|p| p.has_any_active_contact())
        })
    }

    /// Whether any hand link touches the object now.
    pub fn hand_touches_object(&self) -> bool {
        self.hand
            .colliders
            .iter()
            .any(|(_, c)| self.collider_touches_object(*c))
    }

    /// Whether the object touches the table now.
    pub fn object_touches_table(&self) -> bool {
        self.object.colliders.iter().any(|o| {
            self.world
                .narrow_phase
                .contact_pair(self.table, *o)
                .is_some_and(|p| p.has_any_active_contact())
        })
    }
}
