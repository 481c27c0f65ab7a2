//! The navigation task as a [`SimWorld`] for `ramm-hal`'s sim backend, so the HAL's
//! [`SimBackend`](ramm_hal::sim::SimBackend), [`Cycle`](ramm_hal::cycle::Cycle) and safety
//! layer drive the simulated HSR exactly as they drive the robot over CAN.
//!
//! - **Commands.** The HAL hands over a bounded [`Setpoint`]; [`NavTask`] steps on raw policy
//!   actions, which it post-processes with `ramm-core`'s [`Postprocessor`](ramm_core::action::Postprocessor)
//!   (the same code the control loop ran). [`raw_action_for`] inverts that post-processing:
//!   `raw = twist / base_scale`, `raw_j = (target_j − q_j) / arm_scale` against the simulator's
//!   true joint positions, clamped to `[−1, 1]`. For a setpoint that already respects the
//!   limits — anything that came out of the core and the HAL's safety layer — the simulator's
//!   post-processing then reproduces it (up to f32 rounding); an arm target more than
//!   `arm_scale` (0.1) from the joint is reached over several steps.
//! - **Measurements.** Joint positions and velocities, odometry and the depth image come from the
//!   task's *student* observation (the noisy proprioception and the 10 Hz depth image with its
//!   noise, as the student was trained on); the hand angle from the robot model.
//! - **Time.** One [`SimWorld::advance`] is one 30 Hz control step (4 substeps at 120 Hz). A
//!   depth frame is new after every third step, as [`NavTask`] renders it.

use ramm_core::action::{HSR, Setpoint};
use ramm_core::obs::{ARM_JOINTS, BASE_ACTIONS, NAV_ACTIONS, TaskInput, common, nav};
use ramm_hal::sim::SimWorld;
use ramm_hal::types::{ArmPose, ArmRates, JointState, Odometry, Twist};
use ramm_hal::units::{Metres, Radians, RadiansPerSecond};
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavOutcome, NavTask};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups, StepResult};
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

/// One navigation env behind the [`SimWorld`] interface.
#[derive(Debug)]
pub struct NavWorld {
    task: NavTask,
    rng: Rng,
    seed: u64,
    episode: u64,
    student: Vec<f32>,
    steps: u32,
    last: Option<StepResult>,
}

impl NavWorld {
    /// An env with `cfg`, at curriculum `level`, reset into episode 0 of `seed`.
    pub fn new(cfg: NavConfig, level: u32, seed: u64) -> Self {
        let mut task = NavTask::new(Arc::new(cfg));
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

    /// Starts `episode` of this world's seed (the same rooms as `ramm run` with that seed).
    pub fn reset(&mut self, episode: u64) {
        self.episode = episode;
        self.rng = Rng::for_episode(self.seed, 0, episode);
        self.task.reset(&mut self.rng);
        self.start();
    }

    /// Starts rollout `rollout` in the room of `episode` ([`rollout_streams`]).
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
    pub fn into_task(self) -> NavTask {
        self.task
    }

    /// Overrides the episode's β (evaluation at a fixed β).
    pub fn set_beta(&mut self, beta: f32) {
        self.task.set_beta(beta);
    }

    /// The task.
    pub fn task(&self) -> &NavTask {
        &self.task
    }

    /// The operator's input for the policy: the end-effector target in the base frame, as the
    /// student observation carries it.
    pub fn task_input(&self) -> TaskInput {
        let mut g = [0.0f32; 3];
        if let Some(src) = self.student.get(nav::EE_TARGET.range()) {
            g.copy_from_slice(src);
        }
        TaskInput::Navigation { ee_target: g }
    }

    /// How the episode stands.
    pub fn outcome(&self) -> NavOutcome {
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

    fn span<const N: usize>(&self, span: ramm_core::obs::Span) -> [f32; N] {
        let mut out = [0.0f32; N];
        if let Some(src) = self.student.get(span.range()) {
            out.iter_mut().zip(src).for_each(|(o, &s)| *o = s);
        }
        out
    }
}

impl SimWorld for NavWorld {
    fn advance(&mut self, setpoint: &Setpoint) {
        let raw = raw_action_for(setpoint, self.task.robot().arm.positions());
        self.last = Some(self.task.step(&raw, &mut self.rng));
        self.steps += 1;
        self.observe();
    }

    fn joint_state(&mut self) -> JointState {
        let hand = &self.task.robot().hand;
        JointState {
            position: ArmPose::from_array(self.span(common::JOINT_POS)),
            velocity: ArmRates::from_array(self.span(common::JOINT_VEL)),
            hand: Radians(hand.angle()),
            hand_velocity: RadiansPerSecond(hand.velocity()),
        }
    }

    fn odometry(&mut self) -> Odometry {
        let [x, y, _, qw, _, _, qz]: [f32; 7] = self.span(common::BASE_POSE);
        let [vx, vy, _, _, _, wz]: [f32; 6] = self.span(common::BASE_VEL);
        Odometry {
            x: Metres(x),
            y: Metres(y),
            yaw: Radians(2.0 * qz.atan2(qw)),
            twist: Twist::from_array([vx, vy, wz]),
        }
    }

    fn depth(&mut self) -> Option<(&[f32], bool)> {
        let fresh = self.steps.is_multiple_of(ramm_core::obs::DEPTH_EVERY_TICKS);
        self.student.get(nav::STUDENT_PROPRIO..).map(|d| (d, fresh))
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

/// Buffers of a student's control loop (policy memory and scratch, the observation, the depth
/// frame), reused across episodes.
#[derive(Debug)]
pub struct StudentBuffers {
    memory: Vec<f32>,
    scratch: Vec<f32>,
    obs: Vec<f32>,
    depth: Vec<f32>,
}

impl StudentBuffers {
    /// Buffers for `spec`.
    pub fn new(spec: &ramm_core::arch::PolicySpec) -> Self {
        Self {
            memory: vec![0.0; spec.memory_len()],
            scratch: vec![0.0; spec.scratch_len()],
            obs: vec![0.0; spec.obs_len()],
            depth: vec![0.0; ramm_core::obs::DEPTH_LEN],
        }
    }
}

/// What a deployed episode came to.
#[derive(Debug)]
pub struct DeployedEpisode {
    /// How it ended.
    pub outcome: NavOutcome,
    /// Undiscounted return.
    pub ret: f64,
    /// Control steps.
    pub steps: u32,
    /// Per-term sums of the episode's reward ([`ramm_sim::env::reward::NAV_TERM_NAMES`]).
    pub terms: [f64; ramm_sim::env::reward::NAV_TERMS],
    /// Sum over ticks of the commanded twist's change `|Δvx| + |Δvy| + |Δwz|` (bang-bang
    /// driving shows here).
    pub twist_change: f64,
    /// The task at the end (for pictures).
    pub task: NavTask,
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

/// One navigation episode of the student `blob` (trained for `beta_range`) on the deployment
/// path: `ramm-core`'s 30 Hz [`ControlLoop`](ramm_core::control::ControlLoop) (observation
/// assembly, policy, post-processing, safety rules), then the HAL's
/// [`Cycle`](ramm_hal::cycle::Cycle) with its safety layer and the sim backend, in simulated
/// time; `trace` records the path, and `on_obs` sees every observation the policy stepped on
/// (calibration records them).
///
/// # Errors
/// A blob that does not load, or a backend error.
pub fn student_episode(
    cfg: &Arc<NavConfig>,
    id: EpisodeId,
    blob: &ramm_core::weights::Blob<'_>,
    beta_range: (f32, f32),
    b: &mut StudentBuffers,
    mut trace: Option<&mut ramm_sim::render::EpisodeTrace>,
    mut on_obs: Option<&mut ObsHook<'_>>,
) -> anyhow::Result<DeployedEpisode> {
    let EpisodeId { level, seed, episode: ep, beta, rollout, beta_plan, beta_rule } = id;
    use ramm_core::control::{ControlConfig, ControlLoop};
    use ramm_core::policy::Policy;
    use ramm_hal::cycle::{Cycle, TickInput};
    use ramm_hal::device::{DepthCamera, Poll};
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::sim::SimBackend;
    use ramm_hal::units::{Instant, PERIOD};
    let spec = &ramm_core::arch::NAV_STUDENT_CPU;
    let mut world = NavWorld::new((**cfg).clone(), level, seed);
    match rollout {
        None => world.reset(ep),
        Some(r) => world.reset_rollout(ep, r),
    }
    world.set_beta(beta);
    let policy = Policy::new(spec, blob, &mut b.memory, &mut b.scratch)
        .map_err(|e| anyhow::anyhow!("student: {e}"))?;
    let config = ControlConfig { beta_rule, ..ControlConfig::hsr(beta_range, 0.0) };
    let mut ctl = ControlLoop::new(policy, config, &mut b.obs)
        .map_err(|e| anyhow::anyhow!("control loop: {e:?}"))?;
    let mut robot = SimBackend::new(&mut world);
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut now = Instant::from_micros(1_000_000);
    let mut depth_stamp = now;
    let mut ret = 0.0f64;
    let mut terms = [0.0f64; ramm_sim::env::reward::NAV_TERMS];
    robot.poll(now).map_err(|e| anyhow::anyhow!("sim backend: {e:?}"))?;
    let mut first = true;
    let (mut twist_change, mut last_twist) = (0.0f64, [0.0f32; 3]);
    while !robot.world().done() {
        if let Some(t) = trace.as_deref_mut() {
            t.record(robot.world().task());
        }
        if let Some(t) =
            robot.depth_frame(&mut b.depth).map_err(|e| anyhow::anyhow!("depth: {e:?}"))?
        {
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
        let r = cycle
            .tick(now, &mut robot, &input, |frame| ctl.tick(now.as_micros(), frame, requested));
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
                .zip(robot.world().task().terms().0)
                .for_each(|(s, t)| *s += f64::from(t));
        }
        now += PERIOD;
    }
    if let Some(t) = trace {
        t.record(robot.world().task());
    }
    let (steps, outcome) = (robot.world().steps(), robot.world().outcome());
    Ok(DeployedEpisode { outcome, ret, steps, terms, twist_change, task: world.into_task() })
}
