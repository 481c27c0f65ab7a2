//! The pick task as an [`Env`]: grasp the cube on the table and hold it at the goal above it.
//!
//! Per 30 Hz step: the raw 9-D action (base twist 3, arm 5, gripper 1) goes through `ramm-core`'s
//! [`Postprocessor`] (the robot's own code); then 4 substeps at 120 Hz move the base, the arm
//! servos and the hand motor, pose the rapier palm from forward kinematics, set the finger
//! targets from the hand's opening, step the physics, and check the base against the table.
//!
//! **Episode end.** A pick episode **terminates** (a failure, `−20`) when
//! - the base cylinder (r 0.22 m) overlaps the table at any substep (a planar disc–rectangle
//!   test: the table is a solid box from the floor up, so every base height meets it);
//! - the cube is **dropped**: its centre falls more than `drop_below` (0.05 m) under the table
//!   top, i.e. it left the table;
//! - the cube is **displaced**: its centre is more than `displace_limit` (0.45 m) in xy from its
//!   start. Goals lie within 0.28 m (xy) of the start, so only a cube pushed or carried well past
//!   any goal trips it; a cube dropped back onto the table is recoverable and does not end the
//!   episode.
//!
//! Success does **not** end the episode: it runs to `episode_steps` (default 300 steps = 10 s,
//! a choice: the scripted controller first holds the cube at the goal after a median 1.7 s at
//! level 0 and 4.4 s (at most 5.3 s) at the top level, leaving time to collect the hold reward)
//! and is then **truncated**. [`StepResult::success`] at the
//! truncation is the pick-success indicator at that last step (cube at rest within 0.15 m of
//! the goal); it is false on a termination.
//!
//! **Curriculum** (20 levels, [`Curriculum`]): +1 after an episode with a grasp that did not
//! terminate, −1 otherwise; the task keeps its own grasp record, so the `success` argument of
//! [`Env::end_episode`] is not used. Difficulty `s = level / 19` scales the initial EE offset
//! from the grasp point (`U[0, 0.5·s]` m, back/up/sideways from the cube), the cube's xy
//! perturbation (`U(±0.2·s)` m) and the start joint perturbation (`U(±0.5·s)` rad on the four
//! revolute joints, `U(±0.1·s)` m on the lift). Level 0 starts with the open hand around the
//! cube. A start whose hand would touch the table or the cube, or whose base would touch the
//! table, is redrawn (up to 16 times, then the level-0 start is used).
//!
//! **Scene randomisation** per episode: table top `U[0.4, 0.8]` m, depth `U[0.5, 0.7]` m, width
//! `U[0.7, 0.9]` m; the cube 0.2 m from the near edge (before perturbation, clamped to
//! 0.06–0.38 m), yaw `U(±π/4)`; the goal `U[0.3, 0.4]` m from the cube's resting centre at an
//! elevation of `U[45°, 90°]` in a uniform azimuth, its xy clamped to the table (0.06 m from the
//! edges, no deeper than the arm reaches from a base 5 cm clear of the table) and its height then
//! re-solved to keep the distance. The goal starts beyond the static-velocity radius (0.25 m):
//! the paper's generous 0.15/0.25 m radii would otherwise pay the pick-success and static terms
//! to a policy that never touches a cube resting just under its goal.
//!
//! **Observations** (layouts from [`ramm_core::obs::pick`]; positions in the current base frame):
//! - **actor** (teacher, 171): [`write_student_proprio`] of the noisy state (joint positions,
//!   velocities and EE pose `U(±0.01)`), the masked object (`U(±0.03)` m per axis; zeros when
//!   the cube's centre is outside the head camera's view: a frustum test with the camera pose
//!   from FK, occlusion ignored), then [`pick::GRASP`], then the 11×11 height scan;
//! - **critic** (170): the same blocks noise-free with the *true* object position, the true
//!   visibility flag, the grasp flag in β's slot (no β), then the scan;
//! - **student** (5095): the noisy proprio block, then the 87×58 depth image rendered every
//!   third step (10 Hz) with `U(±0.1)` m noise.
//!
//! The height scan ([`HeightScanner`], default filter: it sees the floor, the table and the
//! cube, not the robot) and the depth image ([`DepthCamera`]: everything, the robot's own links
//! included) come from [`crate::sensors`], cast against [`PickTask::fill_scene`]'s primitives.
//! A depth frame falls due every third step and is rendered lazily, only when the student
//! group is requested.

use std::sync::Arc;

use ramm_core::action::{HSR, Postprocessor, Setpoint};
use ramm_core::obs::{
    self, DEPTH_LEN, PICK_ACTIONS, RobotState, SCAN_LEN, TaskInput, pick, write_student_proprio,
};

use super::config::{PickConfig, PickRewardWeights};
use super::reach::{GRASP_HEIGHT, side_grasp_arm, tcp_in_base};
use super::reward::{PickStepFacts, PickTerms, PickThresholds, pick_success, pick_terms};
use super::world::{PickWorld, Table, max_opening};
use crate::env::curriculum::Curriculum;
use crate::env::rng::Rng;
use crate::env::vec_env::{Dims, Env, Groups, StepResult};
use crate::geometry::{Pose, Primitive, Quat, Scene, Shape, Tag, Vec3};
use crate::robot::{
    self, LinkPoses, Planar, Robot, RobotBody, SUBSTEP_DT, SUBSTEPS, hsr, opening_width,
};
use crate::sensors::{DepthCamera, HeightScanner, add_depth_noise};

/// Control period (s).
pub const CONTROL_DT: f32 = 1.0 / 30.0;
/// Start draws tried before falling back to the level-0 start.
const START_ATTEMPTS: u32 = 16;
/// Clearance a start needs between the hand and the table or cube, and between the base and
/// the table (m).
const START_CLEARANCE: f32 = 0.01;
/// Clearance between the base and the table the goal's reach check keeps (m).
const GOAL_BASE_MARGIN: f32 = 0.05;
/// Height above its resting centre at which a grasped cube counts as lifted (m).
pub const LIFT_HEIGHT: f32 = 0.05;

/// The base cylinder's radius (m), from [`hsr::COLLISION`].
pub fn base_radius() -> f32 {
    match hsr::COLLISION.iter().find(|s| s.name == "base").map(|s| s.shape) {
        Some(hsr::ShapeSpec::Cylinder { r, .. }) => r,
        _ => unreachable!("the base is a cylinder in hsr::COLLISION"),
    }
}

/// How an episode ended (for metrics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PickOutcome {
    /// Still running.
    Running,
    /// The base hit the table.
    BaseCollision,
    /// The cube fell off the table.
    CubeDropped,
    /// The cube was pushed or carried too far from its start.
    CubeDisplaced,
    /// The time limit (the normal end of a pick episode).
    TimeOut,
}

/// What happened in the current episode so far.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PickEpisode {
    /// Steps taken.
    pub steps: u32,
    /// The grasp rule held on at least one step.
    pub grasped_ever: bool,
    /// First step (1-based) the grasp rule held.
    pub first_grasp: Option<u32>,
    /// The cube was grasped at least [`LIFT_HEIGHT`] above its resting height on some step.
    pub lifted_ever: bool,
    /// Steps on which the pick-success indicator held.
    pub success_steps: u32,
    /// First step the pick-success indicator held.
    pub first_success: Option<u32>,
    /// TCP–cube distance at the start (m).
    pub start_ee_obj_dist: f32,
}

/// One pick env.
#[derive(Debug)]
pub struct PickTask {
    cfg: Arc<PickConfig>,
    weights: PickRewardWeights,
    thresholds: PickThresholds,
    robot: Robot,
    links: LinkPoses,
    body: RobotBody,
    post: Postprocessor,
    world: PickWorld,
    /// The table of the episode (depth, width, top), drawn before the rest of the start.
    table_draw: [f32; 3],
    goal: Vec3,
    curriculum: Curriculum,
    beta: f32,
    t: u32,
    prev_raw: [f32; PICK_ACTIONS],
    grasped: bool,
    outcome: PickOutcome,
    terms: PickTerms,
    episode: PickEpisode,
    scene: Scene,
    scanner: HeightScanner,
    camera: DepthCamera,
    depth: Box<[f32; DEPTH_LEN]>,
    depth_noisy: Box<[f32; DEPTH_LEN]>,
    /// A depth frame is due (every third step), rendered at the next student observation.
    depth_due: bool,
}

fn noisy<const N: usize>(v: [f32; N], a: f32, rng: &mut Rng) -> [f32; N] {
    v.map(|x| x + rng.symmetric(a))
}

fn norm(v: &[f32]) -> f32 {
    v.iter().map(|x| x * x).sum::<f32>().sqrt()
}

impl PickTask {
    /// A pick env with configuration `cfg` (call [`Env::reset`] before stepping).
    pub fn new(cfg: Arc<PickConfig>) -> Self {
        let table = Table::at_origin(0.6, 0.8, 0.6);
        let h = 0.5 * cfg.physics.cube_size;
        let cube = Pose::from_translation(Vec3::new(cfg.cube_depth, 0.0, table.top + h));
        let palm = Pose::from_translation(Vec3::new(-0.5, 0.0, 1.0));
        let world = PickWorld::new(&cfg.physics, table, &cube, &palm, max_opening());
        Self {
            weights: cfg.weights_at(0),
            thresholds: PickThresholds {
                placed_static_radius: cfg.placed_static_radius,
                success_radius: cfg.success_radius,
                success_speed: cfg.success_speed,
                obj_goal_requires_grasp: cfg.obj_goal_requires_grasp,
            },
            curriculum: Curriculum::new(cfg.levels),
            cfg,
            robot: Robot::new(),
            links: LinkPoses::new(),
            body: RobotBody::hsr(),
            post: Postprocessor::new(HSR),
            world,
            goal: Vec3::ZERO,
            beta: 0.0,
            t: 0,
            prev_raw: [0.0; PICK_ACTIONS],
            grasped: false,
            outcome: PickOutcome::Running,
            terms: PickTerms::default(),
            episode: PickEpisode::default(),
            scene: Scene::default(),
            scanner: HeightScanner::default(),
            camera: DepthCamera::default(),
            depth: Box::new([obs::DEPTH_MAX; DEPTH_LEN]),
            depth_noisy: Box::new([obs::DEPTH_MAX; DEPTH_LEN]),
            depth_due: true,
            table_draw: [0.0; 3],
        }
    }

    /// `n` envs sharing one configuration.
    pub fn many(cfg: &PickConfig, n: usize) -> Vec<Self> {
        let cfg = Arc::new(cfg.clone());
        (0..n).map(|_| Self::new(cfg.clone())).collect()
    }

    /// The last step's raw action (zero after a reset).
    pub fn previous_action(&self) -> &[f32; PICK_ACTIONS] {
        &self.prev_raw
    }

    /// One 30 Hz step under a post-processed setpoint `sp` (what the HAL hands a robot:
    /// bounded, with [`Gripper::Hold`](ramm_core::action::Gripper::Hold) keeping the hand's
    /// target), `raw` the action it stands for (the action-rate term and the next observation's
    /// previous action). [`Env::step`] is this after `ramm-core`'s post-processing of the raw
    /// action.
    pub fn step_setpoint(&mut self, sp: &Setpoint, raw: [f32; PICK_ACTIONS]) -> StepResult {
        let sp = *sp;
        let table = *self.world.table();
        let r_base = base_radius();
        let mut collided = false;
        for _ in 0..SUBSTEPS {
            self.robot.substep(&sp);
            self.refresh_kinematics();
            let palm = self.palm_world();
            self.world.drive(&palm, opening_width(self.robot.hand.angle()));
            self.world.step();
            let b = self.robot.base.planar();
            collided |= table.overlaps_disc(b.x, b.y, r_base);
        }
        self.t += 1;
        let cfg = &self.cfg;
        self.grasped = self.world.grasped(&cfg.grasp);
        let cube = self.world.cube_pose().translation;
        let dropped = self.world.dropped(cfg.drop_below);
        let displaced = self.world.displacement_xy() > cfg.displace_limit;
        let failed = collided || dropped || displaced;
        let diff = raw.iter().zip(&self.prev_raw).map(|(a, b)| (a - b) * (a - b)).sum::<f32>();
        let facts = PickStepFacts {
            ee_obj_dist: (self.ee_world() - cube).length(),
            grasped: self.grasped,
            obj_goal_dist: (cube - self.goal).length(),
            obj_speed: self.world.cube_velocity().length(),
            arm_vel: norm(self.robot.arm.velocities()),
            base_vel: norm(self.robot.base.twist()),
            terminated: failed,
            action_rate: diff.sqrt(),
        };
        let dt = if cfg.reward_dt_is_control_period { CONTROL_DT } else { SUBSTEP_DT };
        self.terms = pick_terms(&self.weights, &facts, &self.thresholds, dt);
        let at_goal = pick_success(&facts, &self.thresholds);
        let timed_out = !failed && self.t >= cfg.episode_steps;
        self.outcome = if collided {
            PickOutcome::BaseCollision
        } else if dropped {
            PickOutcome::CubeDropped
        } else if displaced {
            PickOutcome::CubeDisplaced
        } else if timed_out {
            PickOutcome::TimeOut
        } else {
            PickOutcome::Running
        };
        let e = &mut self.episode;
        e.steps = self.t;
        if self.grasped {
            e.grasped_ever = true;
            e.first_grasp.get_or_insert(self.t);
            let rest = self.world.table().top + 0.5 * cfg.physics.cube_size;
            e.lifted_ever |= cube.z > rest + LIFT_HEIGHT;
        }
        if at_goal {
            e.success_steps += 1;
            e.first_success.get_or_insert(self.t);
        }
        self.prev_raw = raw;
        if self.t.is_multiple_of(ramm_core::obs::DEPTH_EVERY_TICKS) {
            self.depth_due = true;
        }
        StepResult {
            reward: self.terms.total(),
            terminated: failed,
            truncated: timed_out,
            success: timed_out && at_goal,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &PickConfig {
        &self.cfg
    }
    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Link poses in base_link for the current joints.
    pub fn links(&self) -> &LinkPoses {
        &self.links
    }
    /// The physics world.
    pub fn world(&self) -> &PickWorld {
        &self.world
    }
    /// The goal for the cube's centre (world).
    pub fn goal(&self) -> Vec3 {
        self.goal
    }
    /// The grasp rule held after the last step.
    pub fn grasped(&self) -> bool {
        self.grasped
    }
    /// How the episode stands.
    pub fn outcome(&self) -> PickOutcome {
        self.outcome
    }
    /// The episode's record so far.
    pub fn episode(&self) -> &PickEpisode {
        &self.episode
    }
    /// The reward terms of the last step.
    pub fn terms(&self) -> &PickTerms {
        &self.terms
    }
    /// The TCP in the world.
    pub fn ee_world(&self) -> Vec3 {
        self.robot.base.world_pose().transform_point(self.links.ee_tcp().translation)
    }
    /// The head camera's optical frame in the world.
    pub fn camera_world(&self) -> Pose {
        self.robot.base.world_pose().mul(self.links.camera_optical())
    }

    /// Overrides the episode's β (evaluation at a fixed β; call after `reset`).
    pub fn set_beta(&mut self, beta: f32) {
        self.beta = beta;
    }

    /// Forces the curriculum level (evaluation at a fixed level; distillation at the top).
    pub fn set_level(&mut self, level: u32) {
        self.curriculum = Curriculum::at_level(self.cfg.levels, level);
    }

    /// Whether the cube's centre projects inside the head camera's image, in front of the
    /// camera and within the depth range (occlusion is not modelled).
    pub fn cube_visible(&self) -> bool {
        let p = self.camera_world().inverse().transform_point(self.world.cube_pose().translation);
        if !(p.z >= obs::DEPTH_MIN && p.z <= obs::DEPTH_MAX) {
            return false;
        }
        let k = self.camera.intrinsics();
        let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
        (0.0..obs::DEPTH_W as f32).contains(&u) && (0.0..obs::DEPTH_H as f32).contains(&v)
    }

    /// The primitives the sensors cast against: the table ([`Tag::Table`]), the cube
    /// ([`Tag::Cube`]) and the robot's links ([`Tag::Robot`]); `scene` is cleared first.
    pub fn fill_scene(&self, scene: &mut Scene) {
        scene.prims.clear();
        let (c, half) = self.world.table().cuboid();
        scene.prims.push(Primitive {
            pose: Pose::from_translation(c),
            shape: Shape::Cuboid { half },
            tag: Tag::Table,
        });
        scene.prims.push(Primitive {
            pose: self.world.cube_pose(),
            shape: Shape::Cuboid { half: Vec3::splat(0.5 * self.cfg.physics.cube_size) },
            tag: Tag::Cube,
        });
        self.body.append_world(&self.robot.base.world_pose(), &self.links, &mut scene.prims);
    }

    /// The held (noise-free) depth frame, as of the last student observation.
    pub fn depth(&self) -> &[f32; DEPTH_LEN] {
        &self.depth
    }

    /// Rebuilds the sensor scene from the current state.
    fn refresh_scene(&mut self) {
        let mut scene = std::mem::take(&mut self.scene);
        self.fill_scene(&mut scene);
        self.scene = scene;
    }

    /// Writes the teacher's 11×11 height scan of the current sensor scene into `out`.
    fn height_scan(&mut self, out: &mut [f32; SCAN_LEN]) {
        self.scanner.scan(&self.scene, &self.robot.base.world_pose(), out);
    }

    /// Renders the noise-free 87×58 depth image of the current sensor scene into `self.depth`.
    pub fn render_depth(&mut self) {
        let cam = self.camera_world();
        self.camera.render(&self.scene, &cam, &mut self.depth);
    }

    fn refresh_kinematics(&mut self) {
        robot::forward(&self.robot.joints(), &mut self.links);
    }

    fn palm_world(&self) -> Pose {
        self.robot.base.world_pose().mul(self.links.hand_palm())
    }

    fn true_state(&self) -> RobotState {
        self.robot.state(&self.links)
    }

    fn to_base(&self, p: Vec3) -> [f32; 3] {
        self.robot.base.world_pose().inverse().transform_point(p).to_array()
    }

    /// Draws the episode's scene and start state from `rng` at the current level.
    /// The draws an evaluation holds fixed across one instance's rollouts: β (an evaluation
    /// overrides it) and the table's height, depth and width.
    fn draw_table(&mut self, rng: &mut Rng) {
        let cfg = &self.cfg;
        self.beta = rng.range(cfg.beta.min, cfg.beta.max);
        let top = rng.range(cfg.table_top[0], cfg.table_top[1]);
        let depth = rng.range(cfg.table_depth[0], cfg.table_depth[1]);
        let width = rng.range(cfg.table_width[0], cfg.table_width[1]);
        self.table_draw = [depth, width, top];
    }

    /// Zeroes the episode's counters and filters after the draws.
    fn clear_episode(&mut self) {
        self.post.reset();
        self.t = 0;
        self.prev_raw = [0.0; PICK_ACTIONS];
        self.grasped = false;
        self.outcome = PickOutcome::Running;
        self.terms = PickTerms::default();
        self.depth_due = true;
    }

    /// The draws of one rollout on the drawn table: the cube, the goal and the robot's start.
    fn draw_start(&mut self, rng: &mut Rng) {
        let cfg = self.cfg.clone();
        let s = cfg.difficulty(self.curriculum.level());
        let p = &cfg.physics;
        let h = 0.5 * p.cube_size;
        let [depth, width, top] = self.table_draw;
        let table = Table::at_origin(depth, width, top);
        let (m, max_y) = (cfg.edge_margin, 0.5 * width - cfg.edge_margin);
        let max_x = cfg.max_cube_depth.min(depth - m);
        let pert = cfg.obj_xy_perturbation * s;
        let cx = (cfg.cube_depth + rng.symmetric(pert)).max(m).min(max_x);
        let cy = rng.symmetric(pert).max(-max_y).min(max_y);
        let yaw = rng.symmetric(cfg.cube_yaw);
        let cube = Pose::new(Vec3::new(cx, cy, top + h), Quat::from_rotation_z(yaw));
        let rest = cube.translation;
        let r = rng.range(cfg.goal_distance[0], cfg.goal_distance[1]);
        let el = rng.range(cfg.goal_elevation_deg[0], cfg.goal_elevation_deg[1]).to_radians();
        let az = rng.range(cfg.goal_azimuth[0], cfg.goal_azimuth[1]);
        // The deepest goal the side grasp reaches, at the highest goal, from a base clear of
        // the table by GOAL_BASE_MARGIN.
        let high = rest.z + cfg.goal_distance[1] + GRASP_HEIGHT;
        let reach = tcp_in_base(&side_grasp_arm(high)).x - base_radius() - GOAL_BASE_MARGIN;
        let max_gx = cfg.max_goal_depth.min(depth - m).min(reach).max(m);
        let gx = (rest.x + r * el.cos() * az.cos()).max(m).min(max_gx);
        let gy = (rest.y + r * el.cos() * az.sin()).max(-max_y).min(max_y);
        let dxy = Vec3::new(gx - rest.x, gy - rest.y, 0.0).length();
        self.goal = Vec3::new(gx, gy, rest.z + (r * r - dxy * dxy).max(0.0).sqrt());

        // The robot faces the cube's face nearest to +x (cube yaw ±π/4 → base yaw = cube yaw).
        let base_yaw = robot::base::wrap_angle(yaw);
        let grasp = cube.translation + Vec3::Z * GRASP_HEIGHT;
        let (sy, cyaw) = base_yaw.sin_cos();
        let rot = |v: Vec3| Vec3::new(cyaw * v.x - sy * v.y, sy * v.x + cyaw * v.y, v.z);
        let width0 = max_opening();
        let mut start = None;
        for attempt in 0..=START_ATTEMPTS {
            let fallback = attempt == START_ATTEMPTS;
            let d = if fallback { 0.0 } else { rng.range(0.0, cfg.ee_obj_dist_max * s) };
            // A direction on the sphere, folded to point back (−x), up (+z) and to either side.
            let z = rng.range(-1.0, 1.0);
            let a = rng.range(-core::f32::consts::PI, core::f32::consts::PI);
            let r = (1.0 - z * z).max(0.0).sqrt();
            let u = Vec3::new(-(r * a.cos()).abs(), r * a.sin(), z.abs());
            let tcp = grasp + rot(u * d);
            let mut arm = side_grasp_arm(tcp.z);
            let off = tcp_in_base(&arm);
            let b = tcp - rot(Vec3::new(off.x, off.y, 0.0));
            if !fallback {
                arm[0] += rng.symmetric(cfg.lift_perturbation * s);
                for q in &mut arm[1..] {
                    *q += rng.symmetric(cfg.joint_perturbation * s);
                }
            }
            for (j, q) in arm.iter_mut().enumerate() {
                *q = q.max(HSR.joint_lower[j]).min(HSR.joint_upper[j]);
            }
            let base = Planar::new(b.x, b.y, base_yaw);
            let palm = base.pose().mul(LinkPoses::at(&robot::ArmJoints::new(arm, 0.0)).hand_palm());
            let clear = !table.overlaps_disc(b.x, b.y, base_radius() + START_CLEARANCE)
                && PickWorld::hand_clearance(p, &table, &cube, &palm, width0) >= START_CLEARANCE;
            if clear || fallback {
                start = Some((base, arm, palm));
                break;
            }
        }
        let (base, arm, palm) = start.expect("the last attempt always returns");
        self.robot = Robot::new();
        self.robot.base.reset(base);
        self.robot.arm.reset(&arm);
        self.robot.hand.reset(hsr::HAND_MOTOR_UPPER);
        self.refresh_kinematics();
        let palm_now = self.palm_world();
        debug_assert!((palm_now.translation - palm.translation).length() < 1e-4);
        self.world =
            PickWorld::new(p, table, &cube, &palm_now, opening_width(self.robot.hand.angle()));
        self.episode = PickEpisode {
            start_ee_obj_dist: (self.ee_world() - cube.translation).length(),
            ..PickEpisode::default()
        };
    }
}

impl Env for PickTask {
    fn dims(&self) -> Dims {
        Dims {
            actor: obs::obs_len(obs::Task::Pick, obs::Role::Teacher),
            critic: pick::CRITIC_LEN,
            student: obs::obs_len(obs::Task::Pick, obs::Role::Student),
            action: PICK_ACTIONS,
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        self.draw_table(rng);
        self.draw_start(rng);
        self.clear_episode();
    }

    fn reset_split(&mut self, instance: &mut Rng, rollout: &mut Rng) {
        self.draw_table(instance);
        self.draw_start(rollout);
        self.clear_episode();
    }

    fn step(&mut self, action: &[f32], _rng: &mut Rng) -> StepResult {
        let mut raw = [0.0f32; PICK_ACTIONS];
        raw.iter_mut().zip(action).for_each(|(r, &a)| *r = a);
        let sp = self.post.apply(&raw, self.robot.arm.positions(), CONTROL_DT);
        self.step_setpoint(&sp, raw)
    }

    fn observe(
        &mut self,
        g: Groups,
        rng: &mut Rng,
        actor: &mut [f32],
        critic: &mut [f32],
        student: &mut [f32],
    ) {
        let goal = self.to_base(self.goal);
        let cube = self.to_base(self.world.cube_pose().translation);
        let visible = self.cube_visible();
        let grasp = if self.grasped { 1.0 } else { 0.0 };
        let sp = pick::STUDENT_PROPRIO;
        let render = g.student && self.depth_due;
        let mut scan = [0.0f32; SCAN_LEN];
        if g.actor || g.critic || render {
            self.refresh_scene();
        }
        if g.actor || g.critic {
            self.height_scan(&mut scan);
        }
        if g.actor || g.student {
            let a = self.cfg.proprio_noise;
            let mut state = self.true_state();
            state.joint_pos = noisy(state.joint_pos, a, rng);
            state.joint_vel = noisy(state.joint_vel, a, rng);
            state.ee_pose = noisy(state.ee_pose, a, rng);
            let seen = noisy(cube, self.cfg.object_noise, rng);
            let task =
                TaskInput::Pick { obj_target: goal, obj_position: seen, obj_visible: visible };
            let mut proprio = [0.0f32; pick::STUDENT_PROPRIO];
            write_student_proprio(&state, &self.prev_raw, &task, self.beta, &mut proprio)
                .expect("the proprio buffer has the pick student length");
            if g.actor {
                actor[..sp].copy_from_slice(&proprio);
                actor[pick::GRASP.start] = grasp;
                actor[pick::TEACHER_PROPRIO..].copy_from_slice(&scan);
            }
            if g.student {
                student[..sp].copy_from_slice(&proprio);
                if render {
                    self.depth_due = false;
                    self.render_depth();
                    self.depth_noisy.copy_from_slice(&self.depth[..]);
                    add_depth_noise(&mut self.depth_noisy[..], self.cfg.depth_noise, &mut || {
                        rng.uniform()
                    });
                }
                student[sp..].copy_from_slice(&self.depth_noisy[..]);
            }
        }
        if g.critic {
            let task = TaskInput::Pick { obj_target: goal, obj_position: cube, obj_visible: true };
            write_student_proprio(&self.true_state(), &self.prev_raw, &task, 0.0, critic)
                .expect("the critic buffer holds the proprio block");
            critic[pick::OBJ_VISIBLE.start] = if visible { 1.0 } else { 0.0 };
            let g_at = pick::OBJ_GOAL_DIST.end();
            critic[g_at] = grasp;
            critic[g_at + 1..].copy_from_slice(&scan);
        }
    }

    /// The paper's rule: +1 after a grasp in an episode that did not terminate, −1 otherwise
    /// (`success` — the pick indicator at the time-out — is not what the curriculum follows).
    fn end_episode(&mut self, _success: bool, rng: &mut Rng) {
        let terminated = matches!(
            self.outcome,
            PickOutcome::BaseCollision | PickOutcome::CubeDropped | PickOutcome::CubeDisplaced
        );
        self.curriculum.update(self.episode.grasped_ever && !terminated, rng);
    }

    fn beta(&self) -> f32 {
        self.beta
    }

    fn level(&self) -> u32 {
        self.curriculum.level()
    }

    fn set_level(&mut self, level: u32) {
        PickTask::set_level(self, level);
    }

    fn set_env_steps(&mut self, env_steps: u64) {
        self.weights = self.cfg.weights_at(env_steps);
    }

    fn episode_steps(&self) -> u32 {
        self.cfg.episode_steps
    }

    fn set_elapsed(&mut self, elapsed: u32) {
        self.t = elapsed.min(self.cfg.episode_steps.saturating_sub(1));
    }
}

const _: () = assert!(pick::CRITIC_LEN == pick::OBJ_GOAL_DIST.end() + 1 + SCAN_LEN);
const _: () = assert!(pick::TEACHER_PROPRIO + SCAN_LEN == 171);
