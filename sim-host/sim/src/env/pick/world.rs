//! The pick task's rapier3d world: one small physics scene per env (docs/reference/simulation.md
//! §2.2a, §4).
//!
//! | body | kind | collides with |
//! |---|---|---|
//! | floor (z < 0), table (a solid box from the floor to its top) | fixed | cube, pads |
//! | cube (7.5 cm, 0.3 kg) | dynamic | floor, table, palm, pads |
//! | palm (the `palm` box of [`crate::robot::hsr::COLLISION`]) | kinematic, posed from FK | cube |
//! | two finger pads | dynamic, on prismatic impulse joints to the palm | floor, table, cube |
//!
//! The HSR's rotary fingers are simplified to two pads sliding symmetrically along the palm's y
//! axis (`hsr_facts.yaml: gripper.rl_sim_simplification`): the left pad opens towards palm −y,
//! the right towards +y, and the gap between their inner faces is the gripper opening, 0 to
//! [`max_opening`] (0.137 m). Each pad's joint has a force-based position motor
//! ([`rp::MotorModel::ForceBased`]) whose target is the opening
//! [`opening_width`] of the hand motor angle, force-limited to
//! [`PickPhysics::grip_force`]: closing on the cube, the target runs on past the cube's faces and
//! the motor saturates, so the grip is that force. Pad centres sit at the authors' TCP
//! ([`PAD_Z`] along palm z).
//!
//! Every 120 Hz substep the caller poses the palm from the robot's forward kinematics
//! ([`PickWorld::drive`]: `set_next_kinematic_position` and the motor targets), then
//! [`PickWorld::step`]s. The arm's other links are not in the world (they cannot push the
//! cube); the base–table collision is a kinematic check of the task.
//!
//! Contact tuning: rapier's default soft contacts (30 Hz) let a 10 N grip sink about 14 mm into
//! the cube; 60 Hz contact softness and a 1 mm allowed linear error ([`PickPhysics`] defaults)
//! keep it to a few millimetres (measured in `tests/pick.rs`).
//!
//! **Grasp rule** (the paper's reward table, ManiSkill's `is_grasping`): per finger, the contact
//! force on the pad from the cube, `F = ±impulse / dt` — rapier's
//! [`ContactPair::total_impulse`](rp::ContactPair::total_impulse) is the impulse on the pair's
//! `collider2`, so the sign is flipped when the pad is `collider1` — must exceed
//! [`GraspRule::min_force`] and lie within [`GraspRule::max_angle_deg`] of that finger's opening
//! direction (the cube pushes a squeezing finger open). Both fingers must pass.
//!
//! The world is rebuilt on every episode reset ([`PickWorld::new`] takes 8–70 µs); nothing
//! carries over between episodes, so a trajectory is a function of its initial state only.

use rapier3d::parry;
use rapier3d::prelude as rp;

use super::config::{GraspRule, PickPhysics};
use crate::geometry::{Pose, Quat, Shape, Vec3};
use crate::robot::{LinkShape, hsr, opening_width};

/// Half extents of a finger pad in the palm frame (m): across the finger (x), the pad's
/// thickness along the opening axis (y), along the finger (z). The HSR's distal link is
/// 0.039 × 0.034 × 0.043 m (`hsr_facts.yaml: collision.hand_l_distal_link`); only the inner
/// face matters here, so the pad is thin.
pub const PAD_HALF: [f32; 3] = [0.019, 0.005, 0.02];
/// Pad centres along palm z (m): the authors' TCP, `ee_tcp` = palm + 0.065 z.
pub const PAD_Z: f32 = 0.065;
/// Floor slab half thickness (m); its top is z = 0.
const FLOOR_HALF: [f32; 3] = [20.0, 20.0, 0.05];
/// Substep length (s): rapier's dt.
pub const DT: f32 = crate::robot::SUBSTEP_DT;

/// The widest gripper opening (m), `opening_width(HAND_MOTOR_UPPER)` ≈ 0.137.
pub fn max_opening() -> f32 {
    opening_width(hsr::HAND_MOTOR_UPPER)
}

/// A finger.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Finger {
    /// `hand_l_*` (at palm −y; opens towards palm −y).
    Left = 0,
    /// `hand_r_*` (at palm +y; opens towards palm +y).
    Right = 1,
}

impl Finger {
    /// Both fingers, in index order.
    pub const BOTH: [Finger; 2] = [Finger::Left, Finger::Right];

    /// The opening direction in the palm frame.
    pub fn opening_axis(self) -> Vec3 {
        match self {
            Finger::Left => Vec3::NEG_Y,
            Finger::Right => Vec3::Y,
        }
    }
}

/// The table: an axis-aligned box standing on the floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table {
    /// Centre of the top face's footprint (x, y) (m).
    pub centre: [f32; 2],
    /// Half extents of the footprint (x, y) (m).
    pub half: [f32; 2],
    /// Height of the top face (m).
    pub top: f32,
}

impl Table {
    /// A table `depth × width` whose near edge lies on x = 0, centred on y = 0, top at `top`.
    pub fn at_origin(depth: f32, width: f32, top: f32) -> Self {
        Self { centre: [0.5 * depth, 0.0], half: [0.5 * depth, 0.5 * width], top }
    }

    /// The table as a box primitive: centre and half extents.
    pub fn cuboid(&self) -> (Vec3, Vec3) {
        (
            Vec3::new(self.centre[0], self.centre[1], 0.5 * self.top),
            Vec3::new(self.half[0], self.half[1], 0.5 * self.top),
        )
    }

    /// Whether a disc of radius `r` centred at `(x, y)` overlaps the table's footprint (the
    /// base–table collision: the table is solid from the floor up, so every base height
    /// overlaps it and the test is planar).
    pub fn overlaps_disc(&self, x: f32, y: f32, r: f32) -> bool {
        let dx = ((x - self.centre[0]).abs() - self.half[0]).max(0.0);
        let dy = ((y - self.centre[1]).abs() - self.half[1]).max(0.0);
        dx * dx + dy * dy < r * r
    }
}

/// Converts a pose to rapier's.
pub fn to_rapier(p: &Pose) -> rp::Pose {
    let (t, q) = (p.translation, p.rotation);
    rp::Pose::from_parts(
        rp::Vector::new(t.x, t.y, t.z),
        rp::Rotation::from_xyzw(q.x, q.y, q.z, q.w),
    )
}

/// Converts a rapier pose to ours.
pub fn from_rapier(p: &rp::Pose) -> Pose {
    let (t, q) = (p.translation, p.rotation);
    Pose::new(Vec3::new(t.x, t.y, t.z), Quat::from_xyzw(q.x, q.y, q.z, q.w))
}

fn vec(v: rp::Vector) -> Vec3 {
    Vec3::new(v.x, v.y, v.z)
}

fn rvec(v: Vec3) -> rp::Vector {
    rp::Vector::new(v.x, v.y, v.z)
}

/// The palm box in the hand_palm_link frame: the `palm` entry of [`hsr::COLLISION`] (given in
/// wrist_roll_link) moved through [`hsr::HAND_PALM_ORIGIN`].
pub fn palm_box() -> (Pose, Vec3) {
    let spec = hsr::COLLISION.iter().find(|s| s.name == "palm").expect("the palm shape");
    let shape = LinkShape::from_spec(spec);
    let local = hsr::HAND_PALM_ORIGIN.inverse().mul(&shape.local);
    let half = match shape.shape {
        Shape::Cuboid { half } => half,
        _ => unreachable!("the palm is an AABB in hsr::COLLISION"),
    };
    (local, half)
}

/// The pose of a pad in the palm frame for the opening `width`.
fn pad_local(finger: Finger, width: f32) -> Pose {
    let offset = 0.5 * width.max(0.0).min(max_opening()) + PAD_HALF[1];
    Pose::from_translation(Vec3::new(0.0, 0.0, PAD_Z) + finger.opening_axis() * offset)
}

/// The joint coordinate of a pad (offset of its centre from the palm axis) for `width`.
fn pad_target(width: f32) -> f32 {
    0.5 * width.max(0.0) + PAD_HALF[1]
}

const STATIC: rp::Group = rp::Group::GROUP_1;
const CUBE: rp::Group = rp::Group::GROUP_2;
const PALM: rp::Group = rp::Group::GROUP_3;
const PAD: rp::Group = rp::Group::GROUP_4;

fn groups(member: rp::Group, filter: rp::Group) -> rp::InteractionGroups {
    rp::InteractionGroups::new(member, filter, rp::InteractionTestMode::And)
}

/// The contact between one pad and the cube after the last step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerContact {
    /// Force on the pad from the cube (N, world frame).
    pub force: Vec3,
    /// The finger's opening direction (unit, world frame).
    pub opening: Vec3,
    /// Deepest penetration of the pad into the cube (m, ≥ 0).
    pub penetration: f32,
}

impl FingerContact {
    /// Angle between the force and the opening direction (rad; π/2 without a force).
    pub fn angle(&self) -> f32 {
        let n = self.force.length();
        if n == 0.0 {
            core::f32::consts::FRAC_PI_2
        } else {
            (self.force.dot(self.opening) / n).clamp(-1.0, 1.0).acos()
        }
    }
}

/// One finger's half of the grasp rule: `‖F‖ > min_force` and `∠(F, d) ≤ max_angle`.
pub fn finger_grasps(c: &FingerContact, rule: &GraspRule) -> bool {
    let n = c.force.length();
    n > rule.min_force && c.force.dot(c.opening) >= n * rule.max_angle_deg.to_radians().cos()
}

/// The grasp rule: both fingers pass [`finger_grasps`].
pub fn grasp_rule(contacts: &[FingerContact; 2], rule: &GraspRule) -> bool {
    contacts.iter().all(|c| finger_grasps(c, rule))
}

/// One env's physics: floor, table, cube, palm and pads.
pub struct PickWorld {
    world: rp::PhysicsWorld,
    physics: PickPhysics,
    table: Table,
    cube: rp::RigidBodyHandle,
    cube_collider: rp::ColliderHandle,
    palm: rp::RigidBodyHandle,
    pads: [rp::RigidBodyHandle; 2],
    pad_colliders: [rp::ColliderHandle; 2],
    joints: [rp::ImpulseJointHandle; 2],
    cube_start: Vec3,
    /// Pad asymmetry at the last [`PickWorld::drive`] (m), for the centring damper.
    asym: f32,
}

impl std::fmt::Debug for PickWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PickWorld")
            .field("table", &self.table)
            .field("cube", &self.cube_pose())
            .field("cube_start", &self.cube_start)
            .finish()
    }
}

impl PickWorld {
    /// A world with `table`, the cube resting at `cube` (its centre), and the hand at `palm`
    /// (hand_palm_link in the world) opened to `width`, everything at rest.
    pub fn new(physics: &PickPhysics, table: Table, cube: &Pose, palm: &Pose, width: f32) -> Self {
        let mut world = rp::PhysicsWorld::new();
        world.gravity = rp::Vector::new(0.0, 0.0, -9.81);
        let ip = &mut world.integration_parameters;
        ip.dt = DT;
        ip.contact_softness.natural_frequency = physics.contact_hz;
        ip.normalized_allowed_linear_error = physics.allowed_linear_error;
        ip.num_solver_iterations = physics.solver_iterations as usize;

        let statics = groups(STATIC, CUBE | PAD);
        world.insert(
            rp::RigidBodyBuilder::fixed().translation(rp::Vector::new(0.0, 0.0, -FLOOR_HALF[2])),
            rp::ColliderBuilder::cuboid(FLOOR_HALF[0], FLOOR_HALF[1], FLOOR_HALF[2])
                .friction(physics.table_friction)
                .collision_groups(statics),
        );
        let (tc, th) = table.cuboid();
        world.insert(
            rp::RigidBodyBuilder::fixed().translation(rvec(tc)),
            rp::ColliderBuilder::cuboid(th.x, th.y, th.z)
                .friction(physics.table_friction)
                .collision_groups(statics),
        );

        let h = 0.5 * physics.cube_size;
        let cube_start = cube.translation;
        let (cube, cube_collider) = world.insert(
            rp::RigidBodyBuilder::dynamic().pose(to_rapier(cube)).can_sleep(false),
            rp::ColliderBuilder::cuboid(h, h, h)
                .mass(physics.cube_mass)
                .friction(physics.cube_friction)
                .friction_combine_rule(rp::CoefficientCombineRule::Max)
                .restitution(0.0)
                .collision_groups(groups(CUBE, STATIC | PALM | PAD)),
        );

        let (palm_local, palm_half) = palm_box();
        let (palm_body, _) = world.insert(
            rp::RigidBodyBuilder::kinematic_position_based().pose(to_rapier(palm)),
            rp::ColliderBuilder::cuboid(palm_half.x, palm_half.y, palm_half.z)
                .position(to_rapier(&palm_local))
                .friction(physics.pad_friction)
                .friction_combine_rule(rp::CoefficientCombineRule::Max)
                .collision_groups(groups(PALM, CUBE)),
        );

        let mut pads = [rp::RigidBodyHandle::invalid(); 2];
        let mut pad_colliders = [rp::ColliderHandle::invalid(); 2];
        let mut joints = [rp::ImpulseJointHandle::invalid(); 2];
        for f in Finger::BOTH {
            let i = f as usize;
            let pose = palm.mul(&pad_local(f, width));
            let (body, collider) = world.insert(
                rp::RigidBodyBuilder::dynamic().pose(to_rapier(&pose)).can_sleep(false),
                rp::ColliderBuilder::cuboid(PAD_HALF[0], PAD_HALF[1], PAD_HALF[2])
                    .mass(physics.pad_mass)
                    .friction(physics.pad_friction)
                    .friction_combine_rule(rp::CoefficientCombineRule::Max)
                    .restitution(0.0)
                    .collision_groups(groups(PAD, STATIC | CUBE)),
            );
            let joint = rp::PrismaticJointBuilder::new(rvec(f.opening_axis()))
                .local_anchor1(rp::Vector::new(0.0, 0.0, PAD_Z))
                .local_anchor2(rp::Vector::ZERO)
                .limits([pad_target(0.0), pad_target(max_opening())])
                .motor_model(rp::MotorModel::ForceBased)
                .motor_position(pad_target(width), physics.finger_stiffness, physics.finger_damping)
                .motor_max_force(physics.grip_force);
            joints[i] = world.impulse_joints.insert(palm_body, body, joint, true);
            pads[i] = body;
            pad_colliders[i] = collider;
        }

        Self {
            world,
            physics: *physics,
            table,
            cube,
            cube_collider,
            palm: palm_body,
            pads,
            pad_colliders,
            joints,
            cube_start,
            asym: 0.0,
        }
    }

    /// Commands the next substep: the palm moves to `palm` (hand_palm_link in the world) over
    /// the step, and both finger motors target the opening `width` (m).
    ///
    /// The HSR drives both fingers from one motor through a linkage, so the pads stay
    /// symmetric about the palm. Two independent force-saturated motors would not: squeezing
    /// a cube, both push with the full grip force whatever their positions, and the cube and
    /// pads drift sideways together (measured: 1 cm per 2 s while lifting). The linkage is
    /// emulated by splitting the force limit: the pad further out gets up to
    /// [`PickPhysics::centring_stiffness`] · asymmetry (plus damping) more, the other as much
    /// less (at most half the grip force each way), which pulls the pair back to the centre
    /// while the mean squeeze stays the grip force.
    pub fn drive(&mut self, palm: &Pose, width: f32) {
        let asym = self.asymmetry();
        let rate = (asym - self.asym) / DT;
        self.asym = asym;
        let p = &self.physics;
        let f = p.grip_force;
        let c = (p.centring_stiffness * asym + p.centring_damping * rate).clamp(-0.5 * f, 0.5 * f);
        if let Some(b) = self.world.bodies.get_mut(self.palm) {
            b.set_next_kinematic_position(to_rapier(palm));
        }
        let target = pad_target(width.min(max_opening()));
        let (k, d) = (p.finger_stiffness, p.finger_damping);
        for (finger, &j) in Finger::BOTH.iter().zip(&self.joints) {
            let limit = match finger {
                Finger::Left => f - c,
                Finger::Right => f + c,
            };
            if let Some(j) = self.world.impulse_joints.get_mut(j, false) {
                j.data
                    .set_motor_position(rp::JointAxis::LinX, target, k, d)
                    .set_motor_max_force(rp::JointAxis::LinX, limit);
            }
        }
    }

    /// Half the difference of the pads' offsets from the palm's centre line (m): positive when
    /// the pair sits towards palm +y.
    pub fn asymmetry(&self) -> f32 {
        let palm = self.palm_pose();
        let centre = palm.transform_point(Vec3::new(0.0, 0.0, PAD_Z));
        let [l, r] = self.pad_poses();
        let y = palm.rotation * Vec3::Y;
        0.5 * ((r.translation - centre).dot(y) + (l.translation - centre).dot(y))
    }

    /// The rapier world (read-only; for diagnostics).
    pub fn rapier(&self) -> &rp::PhysicsWorld {
        &self.world
    }

    #[doc(hidden)]
    pub fn rapier_mut(&mut self) -> &mut rp::PhysicsWorld {
        &mut self.world
    }

    /// Advances the physics by one substep ([`DT`]).
    pub fn step(&mut self) {
        self.world.step();
    }

    /// The table.
    pub fn table(&self) -> &Table {
        &self.table
    }

    /// Cube edge length (m).
    pub fn cube_size(&self) -> f32 {
        self.physics.cube_size
    }

    /// The cube's pose (centre, orientation) in the world.
    pub fn cube_pose(&self) -> Pose {
        from_rapier(self.world.bodies[self.cube].position())
    }

    /// The cube's linear velocity (m/s).
    pub fn cube_velocity(&self) -> Vec3 {
        vec(self.world.bodies[self.cube].linvel())
    }

    /// The cube's angular velocity (rad/s).
    pub fn cube_angular_velocity(&self) -> Vec3 {
        vec(self.world.bodies[self.cube].angvel())
    }

    /// Where the cube's centre started.
    pub fn cube_start(&self) -> Vec3 {
        self.cube_start
    }

    /// The palm (hand_palm_link) pose rapier holds.
    pub fn palm_pose(&self) -> Pose {
        from_rapier(self.world.bodies[self.palm].position())
    }

    /// The pads' poses in the world.
    pub fn pad_poses(&self) -> [Pose; 2] {
        self.pads.map(|p| from_rapier(self.world.bodies[p].position()))
    }

    /// The gap between the pads' inner faces along the palm's y axis (m).
    pub fn pad_gap(&self) -> f32 {
        let palm = self.palm_pose();
        let y = palm.rotation * Vec3::Y;
        let [l, r] = self.pad_poses();
        (r.translation - l.translation).dot(y) - 2.0 * PAD_HALF[1]
    }

    /// Each finger's contact with the cube after the last step (see the module docs for the
    /// sign convention).
    pub fn finger_contacts(&self) -> [FingerContact; 2] {
        let palm = self.palm_pose();
        Finger::BOTH.map(|f| {
            let pad = self.pad_colliders[f as usize];
            let opening = palm.rotation * f.opening_axis();
            let Some(pair) = self.world.narrow_phase.contact_pair(pad, self.cube_collider) else {
                return FingerContact { force: Vec3::ZERO, opening, penetration: 0.0 };
            };
            let sign = if pair.collider1 == pad { -1.0 } else { 1.0 };
            let force = vec(pair.total_impulse()) * (sign / DT);
            FingerContact { force, opening, penetration: self.penetration(pad) }
        })
    }

    /// The geometric penetration depth of the pad collider `pad` into the cube (m, ≥ 0),
    /// from the bodies' current poses (rapier's manifold distances are from the start of the
    /// step).
    fn penetration(&self, pad: rp::ColliderHandle) -> f32 {
        let (a, b) = (&self.world.colliders[pad], &self.world.colliders[self.cube_collider]);
        parry::query::contact(a.position(), a.shape(), b.position(), b.shape(), 0.0)
            .ok()
            .flatten()
            .map_or(0.0, |c| (-c.dist).max(0.0))
    }

    /// The grasp rule on the last step's contacts.
    pub fn grasped(&self, rule: &GraspRule) -> bool {
        grasp_rule(&self.finger_contacts(), rule)
    }

    /// Whether the cube's centre is more than `below` under the table top (it fell off), or no
    /// longer finite.
    pub fn dropped(&self, below: f32) -> bool {
        let z = self.cube_pose().translation.z;
        // A non-finite state counts as dropped.
        z.is_nan() || z < self.table.top - below
    }

    /// Horizontal distance of the cube's centre from where it started (m; `∞` if the state is
    /// no longer finite).
    pub fn displacement_xy(&self) -> f32 {
        let d = self.cube_pose().translation - self.cube_start;
        let d = (d.x * d.x + d.y * d.y).sqrt();
        if d.is_finite() { d } else { f32::INFINITY }
    }

    /// The smallest distance from the hand (palm and pads at `width`, palm at `palm`) to the
    /// table and to a cube at `cube` (m; negative values are not reported: 0 means touching or
    /// overlapping). For rejecting start configurations before a world exists.
    pub fn hand_clearance(
        physics: &PickPhysics,
        table: &Table,
        cube: &Pose,
        palm: &Pose,
        width: f32,
    ) -> f32 {
        let (tc, th) = table.cuboid();
        let h = 0.5 * physics.cube_size;
        let obstacles = [
            (rp::Pose::from_translation(rvec(tc)), parry::shape::Cuboid::new(rvec(th))),
            (to_rapier(cube), parry::shape::Cuboid::new(rp::Vector::splat(h))),
        ];
        let (palm_local, palm_half) = palm_box();
        let mut hand = [(palm.mul(&palm_local), palm_half); 3];
        for f in Finger::BOTH {
            hand[1 + f as usize] = (palm.mul(&pad_local(f, width)), Vec3::from_array(PAD_HALF));
        }
        let mut best = f32::INFINITY;
        for (pose, half) in &hand {
            let shape = parry::shape::Cuboid::new(rvec(*half));
            for (opose, oshape) in &obstacles {
                let d = parry::query::distance(&to_rapier(pose), &shape, opose, oshape)
                    .map_or(0.0, |d| d.distance);
                best = best.min(d);
            }
            // The floor.
            best = best.min(lowest_corner(pose, *half).max(0.0));
        }
        best
    }
}

/// The lowest z of a box's corners.
fn lowest_corner(pose: &Pose, half: Vec3) -> f32 {
    let mut z = f32::INFINITY;
    for i in 0..8 {
        let s = Vec3::new(
            if i & 1 == 0 { -1.0 } else { 1.0 },
            if i & 2 == 0 { -1.0 } else { 1.0 },
            if i & 4 == 0 { -1.0 } else { 1.0 },
        );
        z = z.min(pose.transform_point(s * half).z);
    }
    z
}
