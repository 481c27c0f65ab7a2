//! The simulator's tasks as [`SimWorld`]s for `ramm-hal`'s sim backend ([`NavWorld`],
//! [`PickWorld`]), so the HAL's [`SimBackend`](ramm_hal::sim::SimBackend),
//! [`Cycle`](ramm_hal::cycle::Cycle) and safety layer drive the simulated HSR exactly as they
//! drive the robot over CAN; [`student_episode`] runs a student through `ramm-core`'s control
//! loop and that path, for either task.
//!
//! - **Commands.** The HAL hands over a bounded [`Setpoint`]. [`NavTask`] steps on raw policy
//!   actions, which it post-processes with `ramm-core`'s [`Postprocessor`](ramm_core::action::Postprocessor)
//!   (the same code the control loop ran). [`raw_action_for`] inverts that post-processing:
//!   `raw = twist / base_scale`, `raw_j = (target_j − q_j) / arm_scale` against the simulator's
//!   true joint positions, clamped to `[−1, 1]`. For a setpoint that already respects the
//!   limits — anything that came out of the core and the HAL's safety layer — the simulator's
//!   post-processing then reproduces it (up to f32 rounding); an arm target more than
//!   `arm_scale` (0.1) from the joint is reached over several steps. [`PickTask`] takes the
//!   setpoint itself ([`PickTask::step_setpoint`]: the gripper's `Hold`, which the safe command
//!   sends, keeps the hand's target, which no raw action can say); the raw action it is told
//!   (for the action-rate term) is [`raw_action_for`]'s, the gripper `+1` open, `−1` close,
//!   unchanged on hold.
//! - **Measurements.** Joint positions and velocities, odometry and the depth image come from the
//!   task's *student* observation (the noisy proprioception and the 10 Hz depth image with its
//!   noise, as the student was trained on); the hand angle from the robot model.
//! - **Time.** One [`SimWorld::advance`] is one 30 Hz control step (4 substeps at 120 Hz). A
//!   depth frame is new after every [`DEPTH_EVERY_TICKS`]th step, as the tasks render it.

use crate::policy_file::LoopBuffers;
use ramm_core::action::{Gripper, HSR, Setpoint};
use ramm_core::obs::{
    ARM_JOINTS, BASE_ACTIONS, DEPTH_EVERY_TICKS, NAV_ACTIONS, PICK_ACTIONS, TaskInput, common, nav,
    pick,
};
use ramm_hal::sim::SimWorld;
use ramm_hal::types::{ArmPose, ArmRates, JointState, Odometry, Twist};
use ramm_hal::units::{Metres, Radians, RadiansPerSecond};
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavOutcome, NavTask};
use ramm_sim::env::pick::config::PickConfig;
use ramm_sim::env::pick::task::{PickOutcome, PickTask};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups, StepResult};
use ramm_sim::robot::Robot;
use std::sync::Arc;

/// The raw navigation action whose post-processing (from the same previous command, at the
/// measured joints `q`) gives `sp`.
pub fn raw_action_for(sp: &Setpoint, q: &[f32; ARM_JOINTS]) -> [f32; NAV_ACTIONS] {
    let mut raw = [0.0f32; NAV_ACTIONS];
    let (base, arm) = raw.split_at_mut(BASE_ACTIONS);
    for ((r, v), s) in base.iter_mut().zip(sp.base_twist).zip(HSR.base_scale) {
        *r = (v / s).clamp(-1.0, 1.0);
    }
    for ((r, t), q) in arm.iter_mut().zip(sp.arm_targets).zip(q) {
        *r = ((t - q) / HSR.arm_scale).clamp(-1.0, 1.0);
    }
    raw
}

/// The random streams of rollout `rollout` in instance `instance` of `seed`, for
/// [`Env::reset_split`]: the instance stream is the one a plain reset of episode `instance`
/// uses (so instance `i` is the room of `ramm run`'s episode `i` with the same seed), the
/// rollout stream is that episode's stream of env `1 + rollout` (`ramm run` uses env 0).
pub fn rollout_streams(seed: u64, instance: u64, rollout: u64) -> (Rng, Rng) {
    (Rng::for_episode(seed, 0, instance), Rng::for_episode(seed, 1 + rollout, instance))
}

/// The raw pick action standing for `sp` at the measured joints `q`: [`raw_action_for`]'s base
/// and arm, the gripper `+1` for open, `−1` for close and `prev` (the last raw gripper value)
/// for hold.
pub fn raw_pick_action_for(sp: &Setpoint, q: &[f32; ARM_JOINTS], prev: f32) -> [f32; PICK_ACTIONS] {
    let mut raw = [0.0f32; PICK_ACTIONS];
    raw[..NAV_ACTIONS].copy_from_slice(&raw_action_for(sp, q));
    raw[NAV_ACTIONS] = match sp.gripper {
        Gripper::Open => 1.0,
        Gripper::Close => -1.0,
        Gripper::Hold => prev,
    };
    raw
}

/// A simulated task the deployed student can drive: what [`TaskWorld`] needs of it beyond
/// [`Env`].
pub trait DeployTask: Env + Sized {
    /// The task's configuration.
    type Config;
    /// How an episode stands.
    type Outcome: Copy + PartialEq + std::fmt::Debug;
    /// A task with `cfg`.
    fn with_config(cfg: Arc<Self::Config>) -> Self;
    /// The simulated robot.
    fn robot(&self) -> &Robot;
    /// Overrides the episode's β.
    fn set_episode_beta(&mut self, beta: f32);
    /// How the episode stands.
    fn outcome(&self) -> Self::Outcome;
    /// The last step's reward terms.
    fn step_terms(&self) -> &[f32];
    /// Where the depth image starts in the student observation.
    const STUDENT_PROPRIO: usize;
    /// The operator's input for the policy, read off the student observation `student`.
    fn task_input(student: &[f32]) -> TaskInput;
    /// One control step under the HAL's setpoint `sp`.
    fn step_setpoint(&mut self, sp: &Setpoint, rng: &mut Rng) -> StepResult;
}

fn span<const N: usize>(v: &[f32], span: ramm_core::obs::Span) -> [f32; N] {
    let mut out = [0.0f32; N];
    if let Some(src) = v.get(span.range()) {
        out.iter_mut().zip(src).for_each(|(o, &s)| *o = s);
    }
    out
}

impl DeployTask for NavTask {
    type Config = NavConfig;
    type Outcome = NavOutcome;
    fn with_config(cfg: Arc<NavConfig>) -> Self {
        NavTask::new(cfg)
    }
    fn robot(&self) -> &Robot {
        NavTask::robot(self)
    }
    fn set_episode_beta(&mut self, beta: f32) {
        self.set_beta(beta);
    }
    fn outcome(&self) -> NavOutcome {
        NavTask::outcome(self)
    }
    fn step_terms(&self) -> &[f32] {
        &self.terms().0
    }
    const STUDENT_PROPRIO: usize = nav::STUDENT_PROPRIO;
    /// The end-effector target in the base frame, as the student observation carries it.
    fn task_input(student: &[f32]) -> TaskInput {
        TaskInput::Navigation { ee_target: span(student, nav::EE_TARGET) }
    }
    fn step_setpoint(&mut self, sp: &Setpoint, rng: &mut Rng) -> StepResult {
        let raw = raw_action_for(sp, NavTask::robot(self).arm.positions());
        self.step(&raw, rng)
    }
}

impl DeployTask for PickTask {
    type Config = PickConfig;
    type Outcome = PickOutcome;
    fn with_config(cfg: Arc<PickConfig>) -> Self {
        PickTask::new(cfg)
    }
    fn robot(&self) -> &Robot {
        PickTask::robot(self)
    }
    fn set_episode_beta(&mut self, beta: f32) {
        self.set_beta(beta);
    }
    fn outcome(&self) -> PickOutcome {
        PickTask::outcome(self)
    }
    fn step_terms(&self) -> &[f32] {
        &self.terms().0
    }
    const STUDENT_PROPRIO: usize = pick::STUDENT_PROPRIO;
    /// The object goal and the perceived (masked, noisy) object in the base frame, as the
    /// student observation carries them.
    fn task_input(student: &[f32]) -> TaskInput {
        let [visible]: [f32; 1] = span(student, pick::OBJ_VISIBLE);
        TaskInput::Pick {
            obj_target: span(student, pick::OBJ_TARGET),
            obj_position: span(student, pick::OBJ_MASKED),
            obj_visible: visible > 0.5,
        }
    }
    fn step_setpoint(&mut self, sp: &Setpoint, _rng: &mut Rng) -> StepResult {
        let prev = self.previous_action()[NAV_ACTIONS];
        let raw = raw_pick_action_for(sp, PickTask::robot(self).arm.positions(), prev);
        PickTask::step_setpoint(self, sp, raw)
    }
}

/// The navigation task behind the [`SimWorld`] interface.
pub type NavWorld = TaskWorld<NavTask>;
/// The pick task behind the [`SimWorld`] interface.
pub type PickWorld = TaskWorld<PickTask>;

/// One env of a task behind the [`SimWorld`] interface.
#[derive(Debug)]
pub struct TaskWorld<T> {
    task: T,
    rng: Rng,
    seed: u64,
    episode: u64,
    student: Vec<f32>,
    steps: u32,
    last: Option<StepResult>,
}

impl<T: DeployTask> TaskWorld<T> {
    /// An env with `cfg`, at curriculum `level`, reset into episode 0 of `seed`.
    pub fn new(cfg: impl Into<Arc<T::Config>>, level: u32, seed: u64) -> Self {
        let mut task = T::with_config(cfg.into());
        task.set_level(level);
        let dims = task.dims();
        let mut w = Self {
            task,
            rng: Rng::for_episode(seed, 0, 0),
            seed,
            episode: 0,
            student: vec![0.0; dims.student],
            steps: 0,
            last: None,
        };
        w.reset(0);
        w
    }

    /// Starts `episode` of this world's seed (the same rooms and tables as `ramm run` with that
    /// seed).
    pub fn reset(&mut self, episode: u64) {
        self.episode = episode;
        self.rng = Rng::for_episode(self.seed, 0, episode);
        self.task.reset(&mut self.rng);
        self.start();
    }

    /// Starts rollout `rollout` in the instance of `episode` ([`rollout_streams`]).
    pub fn reset_rollout(&mut self, episode: u64, rollout: u64) {
        self.episode = episode;
        let (mut instance, rng) = rollout_streams(self.seed, episode, rollout);
        self.rng = rng;
        self.task.reset_split(&mut instance, &mut self.rng);
        self.start();
    }

    fn start(&mut self) {
        self.steps = 0;
        self.last = None;
        self.observe();
    }

    /// The task, consumed (for pictures after an episode).
    pub fn into_task(self) -> T {
        self.task
    }

    /// Overrides the episode's β (evaluation at a fixed β).
    pub fn set_beta(&mut self, beta: f32) {
        self.task.set_episode_beta(beta);
    }

    /// The task.
    pub fn task(&self) -> &T {
        &self.task
    }

    /// The operator's input for the policy ([`DeployTask::task_input`]).
    pub fn task_input(&self) -> TaskInput {
        T::task_input(&self.student)
    }

    /// How the episode stands.
    pub fn outcome(&self) -> T::Outcome {
        self.task.outcome()
    }

    /// The last step's result.
    pub fn last_step(&self) -> Option<StepResult> {
        self.last
    }

    /// Whether the episode has ended (terminated or truncated).
    pub fn done(&self) -> bool {
        self.last.is_some_and(|r| r.terminated || r.truncated)
    }

    /// Control steps since the reset.
    pub fn steps(&self) -> u32 {
        self.steps
    }

    fn observe(&mut self) {
        let (mut actor, mut critic) = ([0.0f32; 0], [0.0f32; 0]);
        self.task.observe(
            Groups::STUDENT,
            &mut self.rng,
            &mut actor,
            &mut critic,
            &mut self.student,
        );
    }
}

impl<T: DeployTask> SimWorld for TaskWorld<T> {
    fn advance(&mut self, setpoint: &Setpoint) {
        self.last = Some(self.task.step_setpoint(setpoint, &mut self.rng));
        self.steps += 1;
        self.observe();
    }

    fn joint_state(&mut self) -> JointState {
        let hand = &self.task.robot().hand;
        JointState {
            position: ArmPose::from_array(span(&self.student, common::JOINT_POS)),
            velocity: ArmRates::from_array(span(&self.student, common::JOINT_VEL)),
            hand: Radians(hand.angle()),
            hand_velocity: RadiansPerSecond(hand.velocity()),
        }
    }

    fn odometry(&mut self) -> Odometry {
        let [x, y, _, qw, _, _, qz]: [f32; 7] = span(&self.student, common::BASE_POSE);
        let [vx, vy, _, _, _, wz]: [f32; 6] = span(&self.student, common::BASE_VEL);
        Odometry {
            x: Metres(x),
            y: Metres(y),
            yaw: Radians(2.0 * qz.atan2(qw)),
            twist: Twist::from_array([vx, vy, wz]),
        }
    }

    fn depth(&mut self) -> Option<(&[f32], bool)> {
        let fresh = self.steps.is_multiple_of(DEPTH_EVERY_TICKS);
        self.student.get(T::STUDENT_PROPRIO..).map(|d| (d, fresh))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ramm_core::action::Postprocessor;
    use ramm_hal::cycle::Cycle;
    use ramm_hal::device::{DepthCamera, Poll};
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::sim::SimBackend;
    use ramm_hal::units::{Instant, PERIOD};
    use ramm_sim::env::nav::scripted_action;
    use ramm_sim::robot::{ArmJoints, LinkPoses, pose_to_array};

    /// `ramm-hal` computes the end-effector pose on the robot from the joints; it must be the
    /// simulator's forward kinematics.
    #[test]
    fn hal_kinematics_match_the_simulator() {
        let mut rng = Rng::for_episode(3, 0, 0);
        for _ in 0..500 {
            let q: [f32; 5] =
                std::array::from_fn(|j| rng.range(HSR.joint_lower[j], HSR.joint_upper[j]));
            let sim = pose_to_array(LinkPoses::at(&ArmJoints::new(q, 0.5)).ee_tcp());
            let hal = ramm_hal::kinematics::ee_pose(&q);
            for (a, b) in sim.iter().zip(hal) {
                assert!((a - b).abs() < 2e-5, "{q:?}: sim {sim:?} hal {hal:?}");
            }
        }
    }

    /// The inverse post-processing reproduces a bounded setpoint.
    #[test]
    fn raw_action_for_inverts_the_post_processing() {
        let dt = 1.0 / 30.0;
        let q = [0.3, -1.57, 0.2, -0.1, 0.5];
        let mut rng = Rng::for_episode(5, 0, 0);
        for _ in 0..200 {
            let mut core = Postprocessor::new(HSR);
            let mut sim = Postprocessor::new(HSR);
            let raw: [f32; 8] = std::array::from_fn(|_| rng.range(-1.0, 1.0));
            let sp = core.apply(&raw, &q, dt);
            let back = sim.apply(&raw_action_for(&sp, &q), &q, dt);
            for (a, b) in sp
                .base_twist
                .iter()
                .chain(&sp.arm_targets)
                .zip(back.base_twist.iter().chain(&back.arm_targets))
            {
                assert!((a - b).abs() < 1e-5, "{sp:?} vs {back:?}");
            }
        }
    }

    /// The scripted controller drives the simulated HSR through the HAL (sim backend, `Cycle`,
    /// safety layer) and reaches easy goals, as it does stepping the task directly.
    #[test]
    fn scripted_episodes_through_the_hal() {
        let mut world = NavWorld::new(NavConfig::default(), 0, 11);
        let mut successes = 0;
        for episode in 0..3 {
            world.reset(episode);
            let mut robot = SimBackend::new(&mut world);
            let mut cycle = Cycle::new(SafetyConfig::HSR);
            let mut post = Postprocessor::new(HSR);
            let mut now = Instant::from_micros(1_000_000);
            robot.poll(now).unwrap();
            let mut depth = vec![0.0; ramm_core::obs::DEPTH_LEN];
            assert!(robot.depth_frame(&mut depth).unwrap().is_some());
            while !robot.world().done() {
                let sensed = cycle.sense(now, &mut robot);
                let q = sensed.joints.unwrap().value.position.to_array();
                let sp = post.apply(&scripted_action(robot.world().task()), &q, 1.0 / 30.0);
                let v = cycle.actuate(now, &mut robot, Some(&sp), sensed.joints.as_ref());
                assert_eq!(v.stop, None);
                now += PERIOD;
            }
            successes += u32::from(robot.world().outcome() == NavOutcome::Success);
            assert!(cycle.safety().stats().safe_ticks == 0);
        }
        assert!(successes >= 2, "{successes}/3 at level 0");
    }
}

/// A callback that sees each observation a policy stepped on.
pub type ObsHook<'a> = dyn FnMut(&[f32]) + 'a;

/// Buffers of a student's control loop ([`LoopBuffers`]) and its depth frame, for one
/// architecture, reused across episodes.
#[derive(Debug)]
pub struct StudentBuffers {
    looped: LoopBuffers,
    depth: Vec<f32>,
}

impl StudentBuffers {
    /// Buffers for `spec`, the student [`student_episode`] then runs.
    pub fn new(spec: &'static ramm_core::arch::PolicySpec) -> Self {
        Self { looped: LoopBuffers::new(spec), depth: vec![0.0; ramm_core::obs::DEPTH_LEN] }
    }
}

/// What a deployed episode came to.
#[derive(Debug)]
pub struct DeployedEpisode<T: DeployTask> {
    /// How it ended.
    pub outcome: T::Outcome,
    /// Undiscounted return.
    pub ret: f64,
    /// Control steps.
    pub steps: u32,
    /// Per-term sums of the episode's reward ([`ramm_sim::env::reward::NAV_TERM_NAMES`],
    /// [`ramm_sim::env::pick::reward::PICK_TERM_NAMES`]).
    pub terms: Vec<f64>,
    /// Sum over ticks of the commanded twist's change `|Δvx| + |Δvy| + |Δwz|` (bang-bang
    /// driving shows here).
    pub twist_change: f64,
    /// Ticks on which the control loop sent its safe command instead of the policy's (a stale
    /// or implausible sensor, an action fault).
    pub safe_ticks: u64,
    /// Ticks on which the HAL's safety layer stopped the robot.
    pub hal_stops: u64,
    /// The task at the end (for pictures and episode records).
    pub task: T,
}

/// Which episode: its curriculum level, seed and number (the same `(seed, episode)` is the
/// same room at every β), and its fixed β.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeId {
    /// Curriculum level.
    pub level: u32,
    /// Seed of the episodes.
    pub seed: u64,
    /// Episode number.
    pub episode: u64,
    /// β of the whole episode.
    pub beta: f32,
    /// `None`: the episode's own stream, as `ramm run` plays it; `Some(r)`: rollout `r` in the
    /// room of the episode ([`rollout_streams`]), as `ramm eval` plays it.
    pub rollout: Option<u64>,
    /// The β requested from the control loop at each tick (from `beta`).
    pub beta_plan: BetaPlan,
    /// The control loop's β rule.
    pub beta_rule: ramm_core::control::BetaRule,
}

/// The β a deployed episode requests at each tick, from its `beta`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BetaPlan {
    /// `beta` throughout.
    Constant,
    /// `beta` until this tick, then `−beta`.
    Switch(u32),
    /// `beta` and `−beta` on alternate ticks.
    Flap,
}

impl BetaPlan {
    /// The β requested at tick `k` of an episode of `beta`.
    pub fn at(self, k: u32, beta: f32) -> f32 {
        match self {
            BetaPlan::Constant => beta,
            BetaPlan::Switch(at) if k >= at => -beta,
            BetaPlan::Switch(_) => beta,
            BetaPlan::Flap if k % 2 == 1 => -beta,
            BetaPlan::Flap => beta,
        }
    }
}

impl EpisodeId {
    /// Episode `episode` of `seed` at `level`, played at `beta` from its own stream.
    pub fn new(level: u32, seed: u64, episode: u64, beta: f32) -> Self {
        Self {
            level,
            seed,
            episode,
            beta,
            rollout: None,
            beta_plan: BetaPlan::Constant,
            beta_rule: ramm_core::control::BetaRule::HSR,
        }
    }
}

/// A callback that sees the task before every tick and once at the end (pictures record the
/// path).
pub type TaskHook<'a, T> = dyn FnMut(&T) + 'a;

/// One episode of the student `blob` (the architecture of `b`, trained for `beta_range`) on the
/// deployment path, for either task: `ramm-core`'s 30 Hz
/// [`ControlLoop`](ramm_core::control::ControlLoop) (observation assembly, policy,
/// post-processing, safety rules), then the HAL's [`Cycle`](ramm_hal::cycle::Cycle) with its
/// safety layer and the sim backend over [`TaskWorld`], in simulated time; `on_tick` sees the
/// task before every tick and at the end, and `on_obs` every observation the policy stepped on
/// (calibration records them).
///
/// # Errors
/// A blob that does not load as `b`'s architecture, a student of another task, or a backend
/// error.
pub fn student_episode<T: DeployTask>(
    cfg: &Arc<T::Config>,
    id: EpisodeId,
    blob: &ramm_core::weights::Blob<'_>,
    beta_range: (f32, f32),
    b: &mut StudentBuffers,
    mut on_tick: Option<&mut TaskHook<'_, T>>,
    mut on_obs: Option<&mut ObsHook<'_>>,
) -> anyhow::Result<DeployedEpisode<T>> {
    let EpisodeId { level, seed, episode: ep, beta, rollout, beta_plan, beta_rule } = id;
    use anyhow::Context;
    use ramm_core::control::ControlConfig;
    use ramm_hal::cycle::{Cycle, TickInput};
    use ramm_hal::device::{DepthCamera, Poll};
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::sim::SimBackend;
    use ramm_hal::units::{Instant, PERIOD};
    let mut world = TaskWorld::<T>::new(cfg.clone(), level, seed);
    match rollout {
        None => world.reset(ep),
        Some(r) => world.reset_rollout(ep, r),
    }
    world.set_beta(beta);
    let spec = b.looped.spec();
    if world.task_input().task() != spec.task {
        anyhow::bail!("{} is not a student of this task", spec.name());
    }
    let config = ControlConfig { beta_rule, ..ControlConfig::hsr(beta_range, 0.0) };
    let mut ctl = b.looped.control_loop(blob, config).context("student")?;
    let mut robot = SimBackend::new(&mut world);
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut now = Instant::from_micros(1_000_000);
    let mut depth_stamp = now;
    let mut ret = 0.0f64;
    let mut terms = vec![0.0f64; robot.world().task().step_terms().len()];
    robot.poll(now).context("sim backend")?;
    let mut first = true;
    let (mut twist_change, mut last_twist) = (0.0f64, [0.0f32; 3]);
    while !robot.world().done() {
        if let Some(f) = on_tick.as_deref_mut() {
            f(robot.world().task());
        }
        if let Some(t) = robot.depth_frame(&mut b.depth).context("depth")? {
            depth_stamp = t;
        }
        let input = TickInput {
            task: robot.world().task_input(),
            depth: &b.depth,
            depth_stamp,
            episode_start: first,
        };
        first = false;
        let stepped = ctl.stats().ticks - ctl.stats().safe_ticks;
        // The loop counts its ticks: this one's index.
        let requested = beta_plan.at(ctl.stats().ticks as u32, beta);
        let r = cycle.tick(now, &mut robot, &input, |frame| ctl.tick(now, frame, requested));
        let twist = r.verdict.twist.to_array();
        twist_change +=
            twist.iter().zip(&last_twist).map(|(a, b)| f64::from((a - b).abs())).sum::<f64>();
        last_twist = twist;
        if let Some(f) = on_obs.as_deref_mut()
            && ctl.stats().ticks - ctl.stats().safe_ticks != stepped
        {
            f(ctl.observation());
        }
        if let Some(r) = robot.world().last_step() {
            ret += f64::from(r.reward);
            terms
                .iter_mut()
                .zip(robot.world().task().step_terms())
                .for_each(|(s, &t)| *s += f64::from(t));
        }
        now += PERIOD;
    }
    if let Some(f) = on_tick {
        f(robot.world().task());
    }
    let (steps, outcome) = (robot.world().steps(), robot.world().outcome());
    let (safe_ticks, hal_stops) = (ctl.stats().safe_ticks, cycle.safety().stats().safe_ticks);
    let task = world.into_task();
    Ok(DeployedEpisode { outcome, ret, steps, terms, twist_change, safe_ticks, hal_stops, task })
}

#[cfg(test)]
mod pick_tests {
    use super::*;
    use ramm_core::action::Postprocessor;
    use ramm_hal::cycle::Cycle;
    use ramm_hal::device::Poll;
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::sim::SimBackend;
    use ramm_hal::units::{Instant, PERIOD};
    use ramm_sim::env::pick::scripted::ScriptedPicker;

    /// The gripper's hold keeps the last raw value; open and close are ±1.
    #[test]
    fn raw_pick_action_for_keeps_the_gripper_on_hold() {
        let q = [0.3, -1.57, 0.2, -0.1, 0.5];
        let mut sp =
            Setpoint { base_twist: [0.1, 0.0, 0.0], arm_targets: q, gripper: Gripper::Hold };
        assert_eq!(raw_pick_action_for(&sp, &q, 0.7)[NAV_ACTIONS], 0.7);
        sp.gripper = Gripper::Open;
        assert_eq!(raw_pick_action_for(&sp, &q, -1.0)[NAV_ACTIONS], 1.0);
        sp.gripper = Gripper::Close;
        assert_eq!(raw_pick_action_for(&sp, &q, 1.0)[NAV_ACTIONS], -1.0);
        assert_eq!(raw_pick_action_for(&sp, &q, 1.0)[..NAV_ACTIONS], raw_action_for(&sp, &q));
    }

    /// The task input read off the student observation, written back by the core's assembly
    /// with the same robot state, previous action and β, gives the simulator's student proprio
    /// block bit for bit (the distances from the perceived object included), at several levels
    /// and starts.
    #[test]
    fn the_pick_task_input_round_trips_through_the_core_layout() {
        use ramm_core::obs::{RobotState, write_student_proprio};
        let mut any_visible = false;
        for (level, seed) in [(0, 4), (19, 5), (19, 6), (10, 7)] {
            let mut world = PickWorld::new(PickConfig::default(), level, seed);
            for episode in 0..8 {
                world.reset(episode);
                let s = world.student.clone();
                let input = world.task_input();
                let TaskInput::Pick { obj_visible, .. } = input else { panic!("not pick") };
                any_visible |= obj_visible;
                let robot = RobotState {
                    base_pose: span(&s, common::BASE_POSE),
                    base_vel: span(&s, common::BASE_VEL),
                    joint_pos: span(&s, common::JOINT_POS),
                    joint_vel: span(&s, common::JOINT_VEL),
                    ee_pose: span(&s, common::EE_POSE),
                };
                let prev = &s[pick::PREV_ACTION.range()];
                let [beta]: [f32; 1] = span(&s, pick::BETA);
                let mut out = vec![f32::NAN; pick::STUDENT_PROPRIO];
                write_student_proprio(&robot, prev, &input, beta, &mut out).unwrap();
                let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&out), bits(&s[..pick::STUDENT_PROPRIO]), "level {level}");
            }
        }
        assert!(any_visible, "a visible cube was drawn");
    }

    /// The scripted picker drives the simulated HSR through the HAL (sim backend, `Cycle`,
    /// safety layer) and holds the cube at the goal, as it does stepping the task directly,
    /// with the same outcome on every episode (the setpoint path is the task's own step after
    /// its post-processing).
    #[test]
    fn scripted_pick_through_the_hal_matches_stepping_the_task() {
        let cfg = Arc::new(PickConfig::default());
        for episode in 0..3 {
            let mut direct = PickTask::new(cfg.clone());
            direct.set_level(0);
            let mut rng = Rng::for_episode(21, 0, episode);
            direct.reset(&mut rng);
            let mut script = ScriptedPicker::new();
            loop {
                let a: [f32; PICK_ACTIONS] = script.action(&direct);
                let r = direct.step(&a, &mut rng);
                if r.terminated || r.truncated {
                    break;
                }
            }

            let mut world = PickWorld::new(cfg.clone(), 0, 21);
            world.reset(episode);
            let mut robot = SimBackend::new(&mut world);
            let mut cycle = Cycle::new(SafetyConfig::HSR);
            let mut post = Postprocessor::new(HSR);
            let mut script = ScriptedPicker::new();
            let mut now = Instant::from_micros(1_000_000);
            robot.poll(now).unwrap();
            while !robot.world().done() {
                let sensed = cycle.sense(now, &mut robot);
                let q = robot.world().task().robot().arm.positions();
                let a: [f32; PICK_ACTIONS] = script.action(robot.world().task());
                let sp = post.apply(&a, q, 1.0 / 30.0);
                let v = cycle.actuate(now, &mut robot, Some(&sp), sensed.joints.as_ref());
                assert_eq!(v.stop, None);
                now += PERIOD;
            }
            assert_eq!(cycle.safety().stats().safe_ticks, 0);
            let (d, h) = (direct.episode(), robot.world().task().episode());
            assert_eq!(robot.world().outcome(), direct.outcome(), "episode {episode}");
            assert!(
                h.first_success.is_some(),
                "episode {episode}: the cube never reached the goal"
            );
            assert_eq!(d.grasped_ever, h.grasped_ever, "episode {episode}");
        }
    }
}
