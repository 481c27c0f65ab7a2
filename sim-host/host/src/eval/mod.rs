//! `ramm eval`: the paper's evaluation protocol on `ramm-core` policies.
//!
//! - **Protocol.** `instances × rollouts` episodes per β at the top curriculum level: 32 × 25
//!   = 800 as in the paper. An *instance* is what the paper holds fixed across its 25 rollouts
//!   — a room with its goal and moving cylinder (navigation), a table (pick: "32 table
//!   heights") — and a *rollout* redraws the rest: the robot's start and servo constants, the
//!   cylinder's random walk, sensor noise, and in pick the cube and the goal
//!   ([`Env::reset_split`], [`rollout_streams`]). The **hard pick instance** pins one table,
//!   a cube at the deepest spot the side grasp reaches and one goal beyond it
//!   ([`hard_pick_config`]), and plays 1 × 800 rollouts of it.
//! - **Held out.** The default seed (1000) is not a training seed; instance `i` of seed `s` is
//!   the room of `ramm run --seed s`'s episode `i`.
//! - **Drivers.** A student runs the deployment path (`ramm-core`'s 30 Hz control loop, the
//!   HAL's cycle and safety layer, the sim backend: [`student_episode`]), for both tasks;
//!   teachers (privileged observations: no HAL) step the task directly on `ramm-core`'s f32
//!   policy ([`play`]). β is clamped to the manifest's trained range, as the control
//!   loop does; a single-point range is evaluated once and reported at every requested β.
//! - **Rewards** are the weights in force where the policy's training ended: its manifest's
//!   `provenance.reward_env_steps` on the task's schedule ([`Configs::at`]); a student carries
//!   its teacher's. `return_unscheduled` is the return without the terms the schedule changes
//!   (the part of the return every schedule point agrees on).
//! - **Statistics** ([`stats`]): per β and metric the mean and the IQM, each with a 95 %
//!   stratified-bootstrap interval (strata = instances), the 20 % CVaR of return, and the
//!   per-term reward sums; teacher − student term differences are paired by (instance,
//!   rollout).

pub mod report;
pub mod stats;

use crate::hal_sim::{
    DeployTask, DeployedEpisode, EpisodeId, StudentBuffers, rollout_streams, student_episode,
};
use crate::policy_file::PolicyFile;
use anyhow::{Context, Result, bail};
use ramm_core::arch::PolicySpec;
use ramm_core::obs::{Role, Task};
use ramm_core::weights::Blob;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::{NavOutcome, NavTask};
use ramm_sim::env::pick::config::PickConfig;
use ramm_sim::env::pick::task::{PickOutcome, PickTask};
use ramm_sim::env::reward::NAV_TERM_NAMES;
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups};
use rayon::prelude::*;
use std::sync::Arc;

/// The default evaluation seed (training runs use small seeds).
pub const EVAL_SEED: u64 = 1000;

/// What the evaluation measures of a task: its per-rollout metrics, the rates it draws, the
/// failure rate a risk-averse β should lower, and its reward terms.
pub trait TaskMetrics {
    /// Per-rollout metrics, in the order of [`Rollout::metrics`]. Rates are 0/1 per rollout;
    /// times are NaN where undefined (time to success of a failed rollout). Navigation's
    /// `collided` is `hit_environment` or `hit_obstacle` (the paper's collision rate, with an
    /// interval of its own).
    fn metric_names(self) -> &'static [&'static str];
    /// The rates of the rates figure.
    fn rate_names(self) -> &'static [&'static str];
    /// The failure rate a risk-averse β should lower: navigation's collisions (environment or
    /// cylinder), pick's failure terminations (base–table collision, cube dropped or displaced).
    fn failure_name(self) -> &'static str;
    /// Reward terms, in the order of [`Rollout::terms`].
    fn term_names(self) -> &'static [&'static str];
}

impl TaskMetrics for Task {
    fn metric_names(self) -> &'static [&'static str] {
        match self {
            Self::Navigation => &[
                "success",
                "hit_environment",
                "hit_obstacle",
                "collided",
                "time_out",
                "return",
                "return_unscheduled",
                "time_to_success_s",
                "time_to_failure_s",
            ],
            Self::Pick => &[
                "grasped",
                "lifted",
                "success",
                "terminated",
                "base_collision",
                "cube_dropped",
                "cube_displaced",
                "return",
                "return_unscheduled",
                "time_to_grasp_s",
                "time_to_success_s",
                "time_at_goal_s",
                "time_to_failure_s",
            ],
        }
    }

    fn rate_names(self) -> &'static [&'static str] {
        match self {
            Self::Navigation => {
                &["success", "hit_environment", "hit_obstacle", "collided", "time_out"]
            }
            Self::Pick => &["grasped", "lifted", "success", "terminated"],
        }
    }

    fn failure_name(self) -> &'static str {
        match self {
            Self::Navigation => "collided",
            Self::Pick => "terminated",
        }
    }

    fn term_names(self) -> &'static [&'static str] {
        match self {
            Self::Navigation => &NAV_TERM_NAMES,
            Self::Pick => &ramm_sim::env::pick::reward::PICK_TERM_NAMES,
        }
    }
}

/// How many episodes, where.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Protocol {
    /// Task.
    pub task: Task,
    /// Instances (strata).
    pub instances: u32,
    /// Rollouts per instance.
    pub rollouts: u32,
    /// Seed of the instances and rollouts.
    pub seed: u64,
    /// Curriculum level (the top one in the paper's protocol).
    pub level: u32,
    /// The hard pick instance instead of drawn tables.
    pub hard: bool,
}

/// One evaluated episode.
#[derive(Clone, Debug, PartialEq)]
pub struct Rollout {
    /// Instance (stratum).
    pub instance: u32,
    /// Rollout within the instance.
    pub rollout: u32,
    /// How it ended.
    pub outcome: &'static str,
    /// [`TaskMetrics::metric_names`].
    pub metrics: Vec<f64>,
    /// Per-term reward sums, [`TaskMetrics::term_names`].
    pub terms: Vec<f64>,
}

/// The navigation config an evaluation plays: `base` with the reward weights its schedule has
/// reached at `env_steps`, and no schedule.
pub fn nav_config_at(base: &NavConfig, env_steps: u64) -> NavConfig {
    NavConfig { reward: base.weights_at(env_steps), schedule: Vec::new(), ..base.clone() }
}

/// The pick config with the weights its schedule has reached at `env_steps`, and no schedule.
pub fn pick_config_at(base: &PickConfig, env_steps: u64) -> PickConfig {
    PickConfig { reward: base.weights_at(env_steps), schedule: Vec::new(), ..base.clone() }
}

/// The hard pick instance: one table (top 0.6 m, 0.6 × 0.8 m), the cube square to the robot
/// at the deepest spot the side grasp reaches (`max_cube_depth`), the goal 0.35 m from it at
/// 60° elevation, further in (azimuth 0, clamped to the arm's reach).
pub fn hard_pick_config(base: &PickConfig) -> PickConfig {
    PickConfig {
        table_top: [0.6, 0.6],
        table_depth: [0.6, 0.6],
        table_width: [0.8, 0.8],
        cube_depth: base.max_cube_depth,
        obj_xy_perturbation: 0.0,
        cube_yaw: 0.0,
        goal_distance: [0.35, 0.35],
        goal_elevation_deg: [60.0, 60.0],
        goal_azimuth: [0.0, 0.0],
        ..base.clone()
    }
}

/// Task configs for an evaluation.
#[derive(Clone, Debug)]
pub struct Configs {
    /// Navigation.
    pub nav: Arc<NavConfig>,
    /// Pick (the hard instance's when the protocol asks for it).
    pub pick: Arc<PickConfig>,
    /// Indices into [`TaskMetrics::term_names`] of the terms the navigation schedule changes.
    nav_scheduled: Vec<usize>,
    /// The same for pick.
    pick_scheduled: Vec<usize>,
}

impl Configs {
    /// The configs for a policy whose training reward stood at `env_steps` of the schedules of
    /// `nav` and `pick`: those weights, schedules removed ([`nav_config_at`], [`pick_config_at`]).
    pub fn at(nav: &NavConfig, pick: &PickConfig, env_steps: u64) -> Self {
        let mut nav_scheduled: Vec<usize> = nav.schedule.iter().map(|c| c.term.index()).collect();
        let mut pick_scheduled: Vec<usize> = pick.schedule.iter().map(|c| c.term.index()).collect();
        for v in [&mut nav_scheduled, &mut pick_scheduled] {
            v.sort_unstable();
            v.dedup();
        }
        Self {
            nav: Arc::new(nav_config_at(nav, env_steps)),
            pick: Arc::new(pick_config_at(pick, env_steps)),
            nav_scheduled,
            pick_scheduled,
        }
    }

    fn scheduled(&self, task: Task) -> &[usize] {
        match task {
            Task::Navigation => &self.nav_scheduled,
            Task::Pick => &self.pick_scheduled,
        }
    }
}

/// Plays `protocol` at `beta` with `policy` (episodes in parallel; the result does not depend
/// on the thread count).
///
/// # Errors
/// A policy of another task, or a policy error.
pub fn rollouts(
    policy: &PolicyFile,
    protocol: &Protocol,
    configs: &Configs,
    beta: f32,
) -> Result<Vec<Rollout>> {
    if policy.spec.task != protocol.task {
        bail!("{} is a policy of another task ({})", policy.label, policy.spec.name());
    }
    let beta = policy.applied_beta(beta);
    // Parsed once: parsing verifies the blob's CRC-32 over every byte.
    let blob = policy.blob();
    // `return_unscheduled` goes right after `return`: the return less the scheduled terms' sums.
    let at = protocol.task.metric_names().iter().position(|n| *n == "return");
    let at = at.expect("every task has a return");
    let scheduled = configs.scheduled(protocol.task);
    let jobs: Vec<(u32, u32)> =
        (0..protocol.instances).flat_map(|i| (0..protocol.rollouts).map(move |r| (i, r))).collect();
    jobs.par_iter()
        .map_init(
            || StudentBuffers::new(policy.spec),
            |buffers, &(i, r)| {
                let (mut metrics, terms, outcome) = match protocol.task {
                    Task::Navigation => {
                        nav_rollout(policy, &blob, protocol, &configs.nav, beta, (i, r), buffers)?
                    }
                    Task::Pick => {
                        pick_rollout(policy, &blob, protocol, &configs.pick, beta, (i, r), buffers)?
                    }
                };
                let unscheduled = metrics[at] - scheduled.iter().map(|&k| terms[k]).sum::<f64>();
                metrics.insert(at + 1, unscheduled);
                Ok(Rollout { instance: i, rollout: r, outcome, metrics, terms })
            },
        )
        .collect()
}

type Played = (Vec<f64>, Vec<f64>, &'static str);

fn seconds(steps: u32) -> f64 {
    f64::from(steps) * f64::from(ramm_sim::env::nav::CONTROL_DT)
}

fn flag(b: bool) -> f64 {
    f64::from(u8::from(b))
}

fn nav_metrics(outcome: NavOutcome, ret: f64, steps: u32) -> (Vec<f64>, &'static str) {
    let failed = matches!(outcome, NavOutcome::HitCylinder | NavOutcome::HitEnvironment);
    let success = outcome == NavOutcome::Success;
    let name = match outcome {
        NavOutcome::Success => "success",
        NavOutcome::HitCylinder => "hit_obstacle",
        NavOutcome::HitEnvironment => "hit_environment",
        NavOutcome::TimeOut | NavOutcome::Running => "time_out",
    };
    let m = vec![
        flag(success),
        flag(outcome == NavOutcome::HitEnvironment),
        flag(outcome == NavOutcome::HitCylinder),
        flag(failed),
        flag(!success && !failed),
        ret,
        if success { seconds(steps) } else { f64::NAN },
        if failed { seconds(steps) } else { f64::NAN },
    ];
    (m, name)
}

fn nav_rollout(
    policy: &PolicyFile,
    blob: &Blob<'_>,
    protocol: &Protocol,
    cfg: &Arc<NavConfig>,
    beta: f32,
    (instance, rollout): (u32, u32),
    buffers: &mut StudentBuffers,
) -> Result<Played> {
    if policy.role() == Role::Student {
        // The student sees through the camera it was trained with.
        let own;
        let cfg = if policy.camera == cfg.camera {
            cfg
        } else {
            own = Arc::new(NavConfig { camera: policy.camera, ..(**cfg).clone() });
            &own
        };
        let e: DeployedEpisode<NavTask> =
            deployed(policy, blob, protocol, cfg, beta, (instance, rollout), buffers)?;
        let (m, name) = nav_metrics(e.outcome, e.ret, e.steps);
        return Ok((m, e.terms, name));
    }
    let (mut task, mut rng) = start(NavTask::new(cfg.clone()), protocol, instance, rollout);
    task.set_beta(beta);
    let (ret, steps, terms) =
        play(&mut task, policy.spec, blob, &mut rng, |t| &t.terms().0, |_| {})
            .with_context(|| policy.label.clone())?;
    let (m, name) = nav_metrics(task.outcome(), ret, steps);
    Ok((m, terms, name))
}

fn pick_rollout(
    policy: &PolicyFile,
    blob: &Blob<'_>,
    protocol: &Protocol,
    cfg: &Arc<PickConfig>,
    beta: f32,
    (instance, rollout): (u32, u32),
    buffers: &mut StudentBuffers,
) -> Result<Played> {
    let (task, ret, terms) = if policy.role() == Role::Student {
        let e: DeployedEpisode<PickTask> =
            deployed(policy, blob, protocol, cfg, beta, (instance, rollout), buffers)?;
        (e.task, e.ret, e.terms)
    } else {
        let (mut task, mut rng) = start(PickTask::new(cfg.clone()), protocol, instance, rollout);
        task.set_beta(beta);
        let (ret, _, terms) =
            play(&mut task, policy.spec, blob, &mut rng, |t| &t.terms().0, |_| {})
                .with_context(|| policy.label.clone())?;
        (task, ret, terms)
    };
    let e = *task.episode();
    let outcome = task.outcome();
    let failed = !matches!(outcome, PickOutcome::TimeOut | PickOutcome::Running);
    let name = match outcome {
        PickOutcome::BaseCollision => "base_collision",
        PickOutcome::CubeDropped => "cube_dropped",
        PickOutcome::CubeDisplaced => "cube_displaced",
        PickOutcome::TimeOut | PickOutcome::Running => "time_out",
    };
    let m = vec![
        flag(e.grasped_ever),
        flag(e.lifted_ever),
        flag(e.first_success.is_some()),
        flag(failed),
        flag(outcome == PickOutcome::BaseCollision),
        flag(outcome == PickOutcome::CubeDropped),
        flag(outcome == PickOutcome::CubeDisplaced),
        ret,
        e.first_grasp.map_or(f64::NAN, seconds),
        e.first_success.map_or(f64::NAN, seconds),
        seconds(e.success_steps),
        if failed { seconds(e.steps) } else { f64::NAN },
    ];
    Ok((m, terms, name))
}

/// Rollout `rollout` of instance `instance` of the student `policy` on the deployment path
/// ([`student_episode`]).
fn deployed<T: DeployTask>(
    policy: &PolicyFile,
    blob: &Blob<'_>,
    protocol: &Protocol,
    cfg: &Arc<T::Config>,
    beta: f32,
    (instance, rollout): (u32, u32),
    buffers: &mut StudentBuffers,
) -> Result<DeployedEpisode<T>> {
    let id = EpisodeId {
        rollout: Some(u64::from(rollout)),
        ..EpisodeId::new(protocol.level, protocol.seed, u64::from(instance), beta)
    };
    let range = policy.risk.beta_range();
    student_episode(cfg, id, blob, range, buffers, None, None)
}

/// `task` at the protocol's level, reset into rollout `rollout` of instance `instance`, and the
/// rollout's stream to step it with.
fn start<T: Env>(mut task: T, protocol: &Protocol, instance: u32, rollout: u32) -> (T, Rng) {
    task.set_level(protocol.level);
    let (mut inst, mut rng) = rollout_streams(protocol.seed, instance.into(), rollout.into());
    task.reset_split(&mut inst, &mut rng);
    (task, rng)
}

/// Plays the episode `task` was reset into, stepping it directly (with `rng`, the episode's
/// stream) with the policy `spec` of `blob` on its actor (teacher) or student observations;
/// `on_step` sees the task before every step. Returns the return, the steps and the per-term
/// sums of `terms_of`.
///
/// # Errors
/// A blob that does not load as `spec`, or a policy error.
pub fn play<T: Env>(
    task: &mut T,
    spec: &'static PolicySpec,
    blob: &Blob<'_>,
    rng: &mut Rng,
    terms_of: impl Fn(&T) -> &[f32],
    mut on_step: impl FnMut(&T),
) -> Result<(f64, u32, Vec<f64>)> {
    let mut buffers = crate::policy_file::PolicyBuffers::new(spec);
    let mut net = buffers.policy(blob).context(spec.name())?;
    let mut obs = vec![0.0f32; spec.obs_len()];
    let mut action = vec![0.0f32; spec.actions];
    let (mut ret, mut steps) = (0.0f64, 0u32);
    let mut terms = vec![0.0f64; terms_of(task).len()];
    loop {
        on_step(task);
        match spec.role {
            Role::Teacher => {
                let g = Groups { actor: true, critic: false, student: false };
                task.observe(g, rng, &mut obs, &mut [], &mut []);
            }
            Role::Student => task.observe(Groups::STUDENT, rng, &mut [], &mut [], &mut obs),
        }
        net.step(&obs, &mut action).context(spec.name())?;
        let r = task.step(&action, rng);
        ret += f64::from(r.reward);
        terms.iter_mut().zip(terms_of(task)).for_each(|(s, &t)| *s += f64::from(t));
        steps += 1;
        if r.terminated || r.truncated {
            return Ok((ret, steps, terms));
        }
    }
}
