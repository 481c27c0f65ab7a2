//! The navigation task: reach a 3-D end-effector target in a procedural room with static
//! obstacles and a randomly moving cylinder.
//!
//! One [`NavTask`] is one env. Per 30 Hz step: the raw 8-D action goes through `ramm-core`'s
//! [`Postprocessor`] (the exact code the robot runs), then 4 substeps at 120 Hz move the base,
//! the arm servos and the cylinder, checking every robot link against the world after each
//! substep. The episode **terminates** on success (end effector within the success radius of the
//! goal, checked after the step) or on a collision of any robot link with a wall, an obstacle,
//! the moving cylinder, or (for links other than the base) the floor; it is **truncated** at
//! `episode_steps`.
//!
//! Observations (layouts from [`ramm_core::obs`]):
//! - **actor** (teacher, 168): the student proprio block written by
//!   [`ramm_core::obs::write_student_proprio`] from the *noisy* robot state (U(±0.01) on joint
//!   positions, velocities and the EE pose), the masked noisy cylinder xy in the base frame
//!   (U(±0.05); zero when the cylinder's centre is outside the camera's view), the height scan;
//! - **critic** (167): the same blocks noise-free, without β, with the true cylinder xy;
//! - **student** (5091): the noisy proprio block and the 87×58 depth image, rendered every third
//!   step (10 Hz) and held in between, with U(±0.1 m) noise.
//!
//! Domain randomisation per episode: room size, obstacle count, shapes and placement, the
//! cylinder's top speed (×U(0.5, 1)), the start heading, the initial arm pose (±0.1 around the
//! authors' init pose) and the servo lag τ (×U(0.7, 1.3)).

use super::config::{NavConfig, NavRewardWeights};
use super::curriculum::Curriculum;
use super::nav_scene::NavScene;
use super::reward::{NavStepFacts, NavTerms, nav_terms};
use super::rng::Rng;
use super::vec_env::{Dims, Env, Groups, StepResult};
use crate::geometry::{Primitive, Scene, Tag, TagSet, Vec3, overlaps_floor};
use crate::robot::{self, LinkPoses, Planar, Robot, RobotBody, SUBSTEP_DT, SUBSTEPS};
use crate::sensors::{DepthCamera, HeightScanner, add_depth_noise, drop_returns};
use glam::Vec2;
use ramm_core::action::{HSR, Postprocessor};
use ramm_core::obs::{self, DEPTH_LEN, NAV_ACTIONS, RobotState, SCAN_LEN, TaskInput, nav};
use std::sync::Arc;

/// The authors' initial arm pose (lift, flex, roll, wrist flex, wrist roll).
pub const INIT_ARM: [f32; 5] = [0.3, -std::f32::consts::FRAC_PI_2, 0.0, 0.0, 0.0];
/// Control period.
pub const CONTROL_DT: f32 = 1.0 / 30.0;

/// How an episode ended (for metrics).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum NavOutcome {
    /// Still running.
    Running,
    /// The end effector reached the goal.
    Success,
    /// A robot link hit the moving cylinder.
    HitCylinder,
    /// A robot link hit a wall, an obstacle or the floor.
    HitEnvironment,
    /// The time limit.
    TimeOut,
}

/// The contact that ended an episode: which robot link touched what, and where that thing stood.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// The link: its index in [`NavTask::robot_primitives`] (`RobotBody::BASE`, 0, is the base).
    pub link: usize,
    /// What it touched: a wall, an obstacle, the moving cylinder or (an arm link) the floor.
    pub tag: Tag,
    /// The world position of the centre of what it touched, at the substep of the contact
    /// (`None` for the floor).
    pub centre: Option<Vec3>,
}

/// One navigation env.
#[derive(Clone, Debug)]
pub struct NavTask {
    cfg: Arc<NavConfig>,
    weights: NavRewardWeights,
    robot: Robot,
    links: LinkPoses,
    body: RobotBody,
    post: Postprocessor,
    scene: NavScene,
    world: Scene,
    robot_prims: Vec<Primitive>,
    goal: Vec3,
    start: Planar,
    curriculum: Curriculum,
    beta: f32,
    t: u32,
    prev_raw: [f32; NAV_ACTIONS],
    prev_ee_dist: f32,
    prev_arm_vel: [f32; 5],
    prev_base_twist: [f32; 3],
    prev_ee_world: Vec3,
    prev_ee_vel: Vec3,
    outcome: NavOutcome,
    /// The contact that ended the episode, if one did.
    contact: Option<Contact>,
    terms: NavTerms,
    camera: DepthCamera,
    scanner: HeightScanner,
    /// The critic's scan ([`NavConfig::critic_scan_ahead`]).
    critic_scanner: HeightScanner,
    depth: Box<[f32; DEPTH_LEN]>,
    depth_noisy: Box<[f32; DEPTH_LEN]>,
    /// A new depth frame is due (every third step); it is rendered lazily, when the student
    /// observation of that step is requested, from the state at that step.
    depth_due: bool,
}

fn noisy<const N: usize>(v: [f32; N], a: f32, rng: &mut Rng) -> [f32; N] {
    v.map(|x| x + rng.symmetric(a))
}

impl NavTask {
    /// A navigation env with configuration `cfg`.
    pub fn new(cfg: Arc<NavConfig>) -> Self {
        let weights = cfg.weights_at(0);
        let levels = cfg.levels;
        let camera = cfg.camera;
        let critic_ahead = cfg.critic_scan_ahead;
        Self {
            cfg,
            weights,
            robot: Robot::new(),
            links: LinkPoses::new(),
            body: RobotBody::hsr(),
            post: Postprocessor::new(HSR),
            scene: NavScene::default(),
            world: Scene::default(),
            robot_prims: Vec::with_capacity(RobotBody::COUNT),
            goal: Vec3::ZERO,
            start: Planar::new(0.0, 0.0, 0.0),
            curriculum: Curriculum::new(levels),
            beta: 0.0,
            t: 0,
            prev_raw: [0.0; NAV_ACTIONS],
            prev_ee_dist: 0.0,
            prev_arm_vel: [0.0; 5],
            prev_base_twist: [0.0; 3],
            prev_ee_world: Vec3::ZERO,
            prev_ee_vel: Vec3::ZERO,
            outcome: NavOutcome::Running,
            contact: None,
            terms: NavTerms::default(),
            camera: DepthCamera::new(
                camera.intrinsics(),
                crate::sensors::DEFAULT_TILE,
                crate::geometry::TagSet::ALL,
            ),
            scanner: HeightScanner::default(),
            critic_scanner: HeightScanner::default().with_ahead(critic_ahead),
            depth: Box::new([obs::DEPTH_MAX; DEPTH_LEN]),
            depth_noisy: Box::new([obs::DEPTH_MAX; DEPTH_LEN]),
            depth_due: true,
        }
    }

    /// `n` envs sharing one configuration.
    pub fn many(cfg: &NavConfig, n: usize) -> Vec<Self> {
        let cfg = Arc::new(cfg.clone());
        (0..n).map(|_| Self::new(cfg.clone())).collect()
    }

    /// The goal in the world frame.
    pub fn goal(&self) -> Vec3 {
        self.goal
    }
    /// The room.
    pub fn scene(&self) -> &NavScene {
        &self.scene
    }
    /// The robot.
    pub fn robot(&self) -> &Robot {
        &self.robot
    }
    /// Link poses in the base frame.
    pub fn links(&self) -> &LinkPoses {
        &self.links
    }
    /// The robot's collision primitives in the world (as of the last step).
    pub fn robot_primitives(&self) -> &[Primitive] {
        &self.robot_prims
    }
    /// How the current (or just-ended) episode stands.
    pub fn outcome(&self) -> NavOutcome {
        self.outcome
    }
    /// The contact that ended the current (or just-ended) episode: `Some` exactly when
    /// [`NavTask::outcome`] is a hit.
    pub fn contact(&self) -> Option<Contact> {
        self.contact
    }
    /// The reward terms of the last step.
    pub fn terms(&self) -> &NavTerms {
        &self.terms
    }
    /// The held (noise-free) depth frame, as of the last student observation.
    pub fn depth(&self) -> &[f32; DEPTH_LEN] {
        &self.depth
    }
    /// Renders the depth frame of the current state now (for pictures).
    pub fn render_depth_now(&mut self) {
        self.render_depth();
    }
    /// The end effector in the world.
    pub fn ee_world(&self) -> Vec3 {
        self.robot.base.world_pose().transform_point(self.links.ee_tcp().translation)
    }
    /// Overrides the episode's β (evaluation at a fixed β; call after `reset`).
    pub fn set_beta(&mut self, beta: f32) {
        self.beta = beta;
    }
    /// Forces the curriculum level (evaluation at a fixed level; distillation at the top).
    pub fn set_level(&mut self, level: u32) {
        self.curriculum = Curriculum::at_level(self.cfg.levels, level);
    }

    fn refresh_kinematics(&mut self) {
        robot::forward(&self.robot.joints(), &mut self.links);
        self.robot_prims.clear();
        self.body.append_world(&self.robot.base.world_pose(), &self.links, &mut self.robot_prims);
    }

    fn rebuild_world(&mut self) {
        self.world.prims.clear();
        self.world.prims.extend_from_slice(&self.scene.statics);
        if let Some(c) = self.scene.cylinder_primitive() {
            self.world.prims.push(c);
        }
    }

    /// First collision of the robot with the world: the first link (in primitive order) that
    /// overlaps a wall, an obstacle or the cylinder, or (not the base) the floor.
    fn collision(&self) -> Option<Contact> {
        let tags = TagSet::only(Tag::Wall).with(Tag::Obstacle).with(Tag::MovingCylinder);
        for (link, p) in self.robot_prims.iter().enumerate() {
            if let Some(q) = self.world.first_overlap(p, tags).and_then(|j| self.world.prims.get(j))
            {
                return Some(Contact { link, tag: q.tag, centre: Some(q.pose.translation) });
            }
            if link != RobotBody::BASE && overlaps_floor(p) {
                return Some(Contact { link, tag: Tag::Floor, centre: None });
            }
        }
        None
    }

    /// The goal in the current base frame.
    fn goal_in_base(&self) -> Vec3 {
        self.robot.base.world_pose().inverse().transform_point(self.goal)
    }

    fn cylinder_in_base(&self) -> Option<Vec2> {
        let c = self.scene.cylinder?;
        let p = self
            .robot
            .base
            .world_pose()
            .inverse()
            .transform_point(Vec3::new(c.pos.x, c.pos.y, 0.0));
        Some(Vec2::new(p.x, p.y))
    }

    /// Whether the cylinder's centre projects inside the camera image, in front of the camera and
    /// within the depth range.
    fn cylinder_visible(&self) -> bool {
        let Some(c) = self.scene.cylinder else { return false };
        let cam = self.robot.base.world_pose().mul(self.links.camera_optical());
        let p =
            cam.inverse().transform_point(Vec3::new(c.pos.x, c.pos.y, self.scene.cylinder_shape.2));
        if p.z < obs::DEPTH_MIN || p.z > obs::DEPTH_MAX {
            return false;
        }
        let k = self.camera.intrinsics();
        let (u, v) = (k.fx * p.x / p.z + k.cx, k.fy * p.y / p.z + k.cy);
        (0.0..obs::DEPTH_W as f32).contains(&u) && (0.0..obs::DEPTH_H as f32).contains(&v)
    }

    fn true_state(&self) -> RobotState {
        self.robot.state(&self.links)
    }

    fn noisy_state(&self, rng: &mut Rng) -> RobotState {
        let a = self.cfg.proprio_noise;
        let mut s = self.true_state();
        s.joint_pos = noisy(s.joint_pos, a, rng);
        s.joint_vel = noisy(s.joint_vel, a, rng);
        s.ee_pose = noisy(s.ee_pose, a, rng);
        s
    }

    fn task_input(&self) -> TaskInput {
        TaskInput::Navigation { ee_target: self.goal_in_base().to_array() }
    }

    fn render_depth(&mut self) {
        // The camera sees the room, the cylinder and the robot itself.
        let n = self.world.prims.len();
        self.world.prims.extend_from_slice(&self.robot_prims);
        let cam = self.robot.base.world_pose().mul(self.links.camera_optical());
        self.camera.render(&self.world, &cam, &mut self.depth);
        self.world.prims.truncate(n);
    }
}

impl NavTask {
    /// The draws an evaluation holds fixed across the rollouts of one environment: β (an
    /// evaluation overrides it), the start yaw, the goal, the room and the cylinder's speed.
    fn draw_instance(&mut self, rng: &mut Rng) {
        let cfg = self.cfg.clone();
        self.beta = rng.range(cfg.beta.min, cfg.beta.max);
        let yaw = rng.range(-std::f32::consts::PI, std::f32::consts::PI);
        self.start = Planar::new(0.0, 0.0, yaw);
        let range = cfg.goal_range(self.curriculum.level());
        let g_local = Vec2::new(rng.symmetric(range), rng.symmetric(range));
        let g = Vec2::from_angle(yaw).rotate(g_local);
        self.goal = Vec3::new(g.x, g.y, rng.range(cfg.goal_z[0], cfg.goal_z[1]));
        self.scene.generate(&cfg, rng, Vec2::ZERO, g);
        self.scene.cylinder_speed = cfg.cylinder_speed * rng.range(0.5, 1.0);
    }

    /// The draws of one rollout: the arm's start posture and servo time constants, then the
    /// robot's reset.
    fn draw_rollout(&mut self, rng: &mut Rng) {
        let arm = INIT_ARM.map(|q| q + rng.symmetric(0.1));
        let tau = robot::hsr::ARM_TAU.map(|t| t * rng.range(0.7, 1.3));
        self.robot = Robot::new();
        self.robot.arm = robot::ArmServo::with_params(HSR, tau);
        self.robot.base.reset(self.start);
        self.robot.arm.reset(&arm);
        self.post.reset();
        self.t = 0;
        self.prev_raw = [0.0; NAV_ACTIONS];
        self.prev_arm_vel = [0.0; 5];
        self.prev_base_twist = [0.0; 3];
        self.outcome = NavOutcome::Running;
        self.contact = None;
        self.terms = NavTerms::default();
        self.refresh_kinematics();
        self.rebuild_world();
        self.prev_ee_world = self.ee_world();
        self.prev_ee_vel = Vec3::ZERO;
        self.prev_ee_dist = (self.prev_ee_world - self.goal).length();
        self.depth_due = true;
    }
}

impl Env for NavTask {
    fn dims(&self) -> Dims {
        Dims {
            actor: obs::obs_len(obs::Task::Navigation, obs::Role::Teacher),
            critic: nav::CRITIC_LEN,
            student: obs::obs_len(obs::Task::Navigation, obs::Role::Student),
            action: NAV_ACTIONS,
        }
    }

    fn reset(&mut self, rng: &mut Rng) {
        self.draw_instance(rng);
        self.draw_rollout(rng);
    }

    fn reset_split(&mut self, instance: &mut Rng, rollout: &mut Rng) {
        self.draw_instance(instance);
        self.draw_rollout(rollout);
    }

    fn step(&mut self, action: &[f32], rng: &mut Rng) -> StepResult {
        let mut raw = [0.0f32; NAV_ACTIONS];
        raw.iter_mut().zip(action).for_each(|(r, &a)| *r = a);
        let sp = self.post.apply(&raw, self.robot.arm.positions(), CONTROL_DT);
        let mut hit = None;
        for _ in 0..SUBSTEPS {
            self.robot.substep(&sp);
            self.scene.step_cylinder(SUBSTEP_DT, rng);
            self.refresh_kinematics();
            self.rebuild_world();
            if hit.is_none() {
                hit = self.collision();
            }
        }
        self.t += 1;
        let ee = self.ee_world();
        let ee_dist = (ee - self.goal).length();
        let ee_vel = (ee - self.prev_ee_world) / CONTROL_DT;
        let arm_vel = *self.robot.arm.velocities();
        let tw = self.robot.base.twist();
        let norm = |v: &[f32]| v.iter().map(|x| x * x).sum::<f32>().sqrt();
        let diff = |a: &[f32], b: &[f32]| {
            a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>().sqrt()
        };
        let succeeded = hit.is_none() && ee_dist < self.cfg.success_radius;
        let failed = hit.is_some();
        let timed_out = !failed && !succeeded && self.t >= self.cfg.episode_steps;
        let facts = NavStepFacts {
            ee_dist,
            ee_dist_prev: self.prev_ee_dist,
            failed,
            succeeded,
            steps_left: self.cfg.episode_steps.saturating_sub(self.t),
            action_rate: diff(&raw, &self.prev_raw),
            arm_vel: norm(&arm_vel),
            arm_acc: diff(&arm_vel, &self.prev_arm_vel) / CONTROL_DT,
            base_vel: norm(tw),
            base_acc: diff(tw, &self.prev_base_twist) / CONTROL_DT,
            ee_acc: (ee_vel - self.prev_ee_vel).length() / CONTROL_DT,
        };
        let dt = if self.cfg.reward_dt_is_control_period { CONTROL_DT } else { SUBSTEP_DT };
        self.terms = nav_terms(&self.weights, &facts, self.cfg.success_radius, dt);
        self.contact = hit;
        self.outcome = match (hit.map(|c| c.tag), succeeded, timed_out) {
            (Some(Tag::MovingCylinder), _, _) => NavOutcome::HitCylinder,
            (Some(_), _, _) => NavOutcome::HitEnvironment,
            (None, true, _) => NavOutcome::Success,
            (None, false, true) => NavOutcome::TimeOut,
            _ => NavOutcome::Running,
        };
        self.prev_raw = raw;
        self.prev_ee_dist = ee_dist;
        self.prev_arm_vel = arm_vel;
        self.prev_base_twist = *tw;
        self.prev_ee_world = ee;
        self.prev_ee_vel = ee_vel;
        if self.t.is_multiple_of(ramm_core::obs::DEPTH_EVERY_TICKS) {
            self.depth_due = true;
        }
        StepResult {
            reward: self.terms.total(),
            terminated: failed || succeeded,
            truncated: timed_out,
            success: succeeded,
        }
    }

    fn observe(
        &mut self,
        g: Groups,
        rng: &mut Rng,
        actor: &mut [f32],
        critic: &mut [f32],
        student: &mut [f32],
    ) {
        let task = self.task_input();
        let sp = nav::STUDENT_PROPRIO;
        if g.actor || g.student {
            let state = self.noisy_state(rng);
            let mut proprio = [0.0f32; nav::STUDENT_PROPRIO];
            let _ =
                obs::write_student_proprio(&state, &self.prev_raw, &task, self.beta, &mut proprio);
            if g.actor {
                actor[..sp].copy_from_slice(&proprio);
                let cyl = match self.cylinder_in_base() {
                    Some(c) if self.cylinder_visible() => {
                        let a = self.cfg.cylinder_noise;
                        [c.x + rng.symmetric(a), c.y + rng.symmetric(a)]
                    }
                    _ => [0.0, 0.0],
                };
                actor[nav::CYLINDER_MASKED.range()].copy_from_slice(&cyl);
                let scan: &mut [f32; SCAN_LEN] =
                    (&mut actor[nav::TEACHER_PROPRIO..]).try_into().expect("scan slot");
                self.scanner.scan(&self.world, &self.robot.base.world_pose(), scan);
            }
            if g.student {
                student[..sp].copy_from_slice(&proprio);
                if self.depth_due {
                    self.depth_due = false;
                    self.render_depth();
                    self.depth_noisy.copy_from_slice(&self.depth[..]);
                    add_depth_noise(&mut self.depth_noisy[..], self.cfg.depth_noise, &mut || {
                        rng.uniform()
                    });
                    let (range, dropout) = (self.cfg.camera.range(), self.cfg.camera.dropout());
                    drop_returns(&mut self.depth_noisy[..], range, dropout, &mut || rng.uniform());
                }
                student[sp..].copy_from_slice(&self.depth_noisy[..]);
            }
        }
        if g.critic {
            let mut proprio = [0.0f32; nav::STUDENT_PROPRIO];
            let _ = obs::write_student_proprio(
                &self.true_state(),
                &self.prev_raw,
                &task,
                0.0,
                &mut proprio,
            );
            let n = nav::EE_GOAL.end();
            critic[..n].copy_from_slice(&proprio[..n]);
            let cyl = self.cylinder_in_base().map_or([0.0, 0.0], |c| [c.x, c.y]);
            critic[nav::CRITIC_CYLINDER.range()].copy_from_slice(&cyl);
            let scan: &mut [f32; SCAN_LEN] =
                (&mut critic[nav::CRITIC_SCAN.range()]).try_into().expect("scan slot");
            self.critic_scanner.scan(&self.world, &self.robot.base.world_pose(), scan);
        }
    }

    fn end_episode(&mut self, success: bool, rng: &mut Rng) {
        self.curriculum.update(success, rng);
    }

    fn beta(&self) -> f32 {
        self.beta
    }

    fn level(&self) -> u32 {
        self.curriculum.level()
    }

    fn set_level(&mut self, level: u32) {
        NavTask::set_level(self, level);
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

/// The scripted controller's arm posture (lift set per goal): flex −π/2, wrist flex −π/2.
const SCRIPTED_POSTURE: [f32; 5] =
    [0.0, -std::f32::consts::FRAC_PI_2, 0.0, -std::f32::consts::FRAC_PI_2, 0.0];

/// The end effector in the base frame at [`SCRIPTED_POSTURE`] with the lift at 0 (FK, once).
static SCRIPTED_EE_OFFSET: std::sync::LazyLock<Vec3> = std::sync::LazyLock::new(|| {
    LinkPoses::at(&robot::ArmJoints::new(SCRIPTED_POSTURE, 0.0)).ee_tcp().translation
});

/// The scripted navigation controller: privileged, hand-written, no learning. It reaches the goal
/// with the arm held horizontal (flex −π/2) and the lift set for the goal height, drives the base
/// so the end effector lands on the goal, and steers the base away from obstacles and the
/// cylinder with a repulsive field. It shows the task is solvable; its success rate is recorded
/// in `docs/results/scripted.md`.
pub fn scripted_action(task: &NavTask) -> [f32; NAV_ACTIONS] {
    let base = task.robot.base.world_pose();
    let inv = base.inverse();
    let goal_b = inv.transform_point(task.goal);
    let ee0 = *SCRIPTED_EE_OFFSET;
    let lift = (goal_b.z - ee0.z).clamp(HSR.joint_lower[0], HSR.joint_upper[0]);
    let mut q_des = SCRIPTED_POSTURE;
    q_des[0] = lift;
    let q = task.robot.arm.positions();
    // Base: move so the goal sits at the EE's offset, face the goal.
    let err = Vec2::new(goal_b.x - ee0.x, goal_b.y - ee0.y);
    let mut v = err * 1.5;
    // Repulsion from obstacles and the cylinder (world frame → base frame).
    let p = Vec2::new(base.translation.x, base.translation.y);
    let mut push = Vec2::ZERO;
    for f in &task.scene.footprints {
        let d = f.signed_distance(p);
        if d < 0.6 {
            let e = 1e-3;
            let gx = f.signed_distance(p + Vec2::X * e) - d;
            let gy = f.signed_distance(p + Vec2::Y * e) - d;
            push += Vec2::new(gx, gy).normalize_or_zero() * (0.6 - d) * 2.0;
        }
    }
    if let Some(c) = task.scene.cylinder {
        let d = p - c.pos;
        let dist = d.length() - task.scene.cylinder_shape.0;
        if dist < 1.0 {
            push += d.normalize_or_zero() * (1.0 - dist) * 2.5;
        }
    }
    let push_b = Vec2::from_angle(-task.robot.base.planar().yaw).rotate(push);
    v += push_b;
    let heading = goal_b.y.atan2(goal_b.x.max(1e-3));
    let wz = if err.length() > 0.3 { heading * 1.5 } else { 0.0 };
    let mut a = [0.0f32; NAV_ACTIONS];
    a[0] = (v.x / 0.5).clamp(-1.0, 1.0);
    a[1] = (v.y / 0.5).clamp(-1.0, 1.0);
    a[2] = (wz / 0.5).clamp(-1.0, 1.0);
    for j in 0..5 {
        a[3 + j] = ((q_des[j] - q[j]) / HSR.arm_scale).clamp(-1.0, 1.0);
    }
    a
}
