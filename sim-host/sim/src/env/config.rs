//! Typed, defaulted task configuration, read from TOML.
//!
//! Every field has a default (the paper's value where it gives one, else a documented choice), and
//! unknown fields are errors, so a typo in a config file fails loudly instead of silently taking
//! a default. `NavConfig::from_toml` validates ranges after parsing.

use serde::{Deserialize, Serialize};

/// How the per-episode β is drawn.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BetaSampling {
    /// Distortion the policy is trained for (decides the default range).
    pub distortion: ramm_core::risk::Distortion,
    /// Smallest β drawn.
    pub min: f32,
    /// Largest β drawn.
    pub max: f32,
}

impl BetaSampling {
    /// Checks the range: finite, ordered, and above 0 for CVaR.
    ///
    /// # Errors
    /// [`ConfigError`] naming the problem.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ordered("beta range", [self.min, self.max])?;
        if self.distortion == ramm_core::risk::Distortion::Cvar && self.min <= 0.0 {
            return Err(ConfigError(format!("CVaR β must be > 0, got min {}", self.min)));
        }
        Ok(())
    }
}

/// Longest episode a config may ask for, in control steps (an hour at 30 Hz).
pub const MAX_EPISODE_STEPS: u32 = 108_000;
/// Farthest the critic's height-scan grid may be centred from the base (m).
pub const MAX_SCAN_AHEAD: f32 = 2.0;
/// Most curriculum levels a config may ask for.
pub const MAX_LEVELS: u32 = 1000;

/// The paper's env count: its schedule's iteration numbers count iterations of this many envs.
pub const PAPER_ENVS: u64 = 4096;

/// The env-steps the paper's `iteration` of `steps_per_env`-step rollouts over [`PAPER_ENVS`]
/// envs stands for.
pub const fn paper_env_steps(iteration: u64, steps_per_env: u64) -> u64 {
    iteration * PAPER_ENVS * steps_per_env
}

/// The entries of a reward-weight `schedule` due once training has collected `env_steps`
/// samples, in the order they apply (by env-steps; entries of one point in file order). `at`
/// reads an entry's env-steps.
///
/// Schedules are keyed on env-steps, not iterations: the paper's iteration counts assume 4096
/// envs, so at 256 envs an iteration-keyed change would come after 16× fewer samples than the
/// paper's.
pub(crate) fn due<C>(schedule: &[C], env_steps: u64, at: impl Fn(&C) -> u64) -> Vec<&C> {
    let mut changes: Vec<&C> = schedule.iter().filter(|c| at(c) <= env_steps).collect();
    changes.sort_by_key(|c| at(c));
    changes
}

impl Default for BetaSampling {
    fn default() -> Self {
        let (min, max) = ramm_core::risk::Distortion::Wang.training_range();
        Self { distortion: ramm_core::risk::Distortion::Wang, min, max }
    }
}

/// Weights of the navigation reward terms (the paper's reward table, navigation column).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavRewardWeights {
    /// `15 · 1(‖x_ee − g‖ < 0.15)`.
    pub ee_goal: f32,
    /// `‖p_ee,t−1 − g‖ − ‖p_ee,t − g‖` (progress towards the goal; see the module docs of
    /// [`crate::env::reward`] for the sign).
    pub ee_shaped: f32,
    /// `1(failure termination)`.
    pub termination: f32,
    /// `1(not terminal)`.
    pub alive: f32,
    /// `1(failure termination) · (T − t)`.
    pub padded_alive: f32,
    /// `‖a_t − a_{t−1}‖`.
    pub action_rate: f32,
    /// `‖q̇_arm‖`.
    pub arm_vel: f32,
    /// `‖q̈_arm‖`.
    pub arm_acc: f32,
    /// `‖v_base‖` (planar twist).
    pub base_vel: f32,
    /// `‖v̇_base‖`.
    pub base_acc: f32,
    /// `‖v̇_ee‖`.
    pub ee_acc: f32,
}

impl Default for NavRewardWeights {
    fn default() -> Self {
        Self {
            ee_goal: 10.0,
            ee_shaped: 10.0,
            termination: -5.0,
            alive: -0.03,
            padded_alive: -0.03,
            action_rate: -5e-5,
            arm_vel: -2.5e-4,
            arm_acc: -2.5e-5,
            base_vel: -5e-4,
            base_acc: -1e-4,
            ee_acc: -5e-4,
        }
    }
}

/// A reward-weight change after a number of training env-steps (the paper's reward curriculum).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightChange {
    /// Training env-steps (samples collected over all envs) from which the new weight applies.
    pub env_steps: u64,
    /// Which term.
    pub term: NavTerm,
    /// The new weight.
    pub weight: f32,
}

/// Names of the navigation reward terms, in the order of
/// [`NAV_TERM_NAMES`](crate::env::reward::NAV_TERM_NAMES).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NavTerm {
    /// See [`NavRewardWeights::ee_goal`].
    EeGoal,
    /// See [`NavRewardWeights::ee_shaped`].
    EeShaped,
    /// See [`NavRewardWeights::termination`].
    Termination,
    /// See [`NavRewardWeights::alive`].
    Alive,
    /// See [`NavRewardWeights::padded_alive`].
    PaddedAlive,
    /// See [`NavRewardWeights::action_rate`].
    ActionRate,
    /// See [`NavRewardWeights::arm_vel`].
    ArmVel,
    /// See [`NavRewardWeights::arm_acc`].
    ArmAcc,
    /// See [`NavRewardWeights::base_vel`].
    BaseVel,
    /// See [`NavRewardWeights::base_acc`].
    BaseAcc,
    /// See [`NavRewardWeights::ee_acc`].
    EeAcc,
}

impl NavTerm {
    /// The term's index in [`NAV_TERM_NAMES`](crate::env::reward::NAV_TERM_NAMES) and the
    /// per-term reward sums.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The paper's rollout length for navigation (its "steps per episode").
pub const PAPER_NAV_STEPS_PER_ENV: u64 = 96;

/// The paper's navigation reward schedule: action rate → −1e-4, arm vel → −2.5e-3 and base vel →
/// −5e-3 at iteration 400; EE acceleration → −2.5e-3 at iteration 800 — iterations of 4096 envs ×
/// 96 steps, so 157.3 M and 314.6 M env-steps.
pub fn paper_nav_schedule() -> Vec<WeightChange> {
    let at = |iteration| paper_env_steps(iteration, PAPER_NAV_STEPS_PER_ENV);
    vec![
        WeightChange { env_steps: at(400), term: NavTerm::ActionRate, weight: -1e-4 },
        WeightChange { env_steps: at(400), term: NavTerm::ArmVel, weight: -2.5e-3 },
        WeightChange { env_steps: at(400), term: NavTerm::BaseVel, weight: -5e-3 },
        WeightChange { env_steps: at(800), term: NavTerm::EeAcc, weight: -2.5e-3 },
    ]
}

/// Navigation task configuration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct NavConfig {
    /// Episode length in 30 Hz control steps before a time-out (truncation).
    pub episode_steps: u32,
    /// Reward weights at iteration 0.
    pub reward: NavRewardWeights,
    /// Reward-weight changes by training env-steps.
    pub schedule: Vec<WeightChange>,
    /// Multiply rewards by the control period (1/30 s, IsaacLab's `step_dt`) if true, by the
    /// paper's stated 1/120 s if false.
    pub reward_dt_is_control_period: bool,
    /// Curriculum levels (the paper: 10).
    pub levels: u32,
    /// Goal xy half-range at level 0 (m).
    pub goal_range_min: f32,
    /// Goal xy half-range at the top level (m).
    pub goal_range_max: f32,
    /// Goal height range (m, base frame).
    pub goal_z: [f32; 2],
    /// Success radius of the end effector around the goal (m).
    pub success_radius: f32,
    /// Room side length range (m).
    pub room_size: [f32; 2],
    /// Number of static obstacles range (inclusive).
    pub obstacles: [u32; 2],
    /// Moving cylinder radius (m; the authors' 0.15).
    pub cylinder_radius: f32,
    /// Moving cylinder top speed (m/s; the paper's 0.5).
    pub cylinder_speed: f32,
    /// Moving cylinder height (m) and centre height (m) (the authors' 0.4 and 0.5).
    pub cylinder_height: f32,
    /// Centre height of the moving cylinder (m).
    pub cylinder_z: f32,
    /// Half-width of the uniform noise on the teacher's masked cylinder position (m; paper 0.05).
    pub cylinder_noise: f32,
    /// Half-width of the uniform noise on joint positions, velocities and the EE pose (paper 0.01).
    pub proprio_noise: f32,
    /// Half-width of the uniform depth noise (m; paper 0.1).
    pub depth_noise: f32,
    /// The head depth sensor the student sees through (its field of view, valid range and
    /// missing returns).
    pub camera: crate::sensors::CameraModel,
    /// β sampling.
    pub beta: BetaSampling,
    /// Where the **critic's** height-scan grid is centred, metres ahead of the base. The
    /// authors' grid (and the actor's, always) is centred 0.8 m ahead and spans 0–1.6 m: the
    /// base's sides behind its centre and its back are outside it, so a base strafing or
    /// reversing into an obstacle there collides where neither network can see. At 0 the
    /// critic's grid is centred on the base (±0.8 m around it): the return distribution can then
    /// carry those collisions while the actor still sees what the paper's teacher sees.
    pub critic_scan_ahead: f32,
}

impl Default for NavConfig {
    fn default() -> Self {
        Self {
            episode_steps: 450,
            reward: NavRewardWeights::default(),
            schedule: paper_nav_schedule(),
            reward_dt_is_control_period: true,
            levels: 10,
            goal_range_min: 0.25,
            goal_range_max: 2.0,
            goal_z: [0.3, 1.1],
            success_radius: 0.15,
            room_size: [5.0, 8.0],
            obstacles: [2, 6],
            cylinder_radius: 0.15,
            cylinder_speed: 0.5,
            cylinder_height: 0.4,
            cylinder_z: 0.5,
            cylinder_noise: 0.05,
            proprio_noise: 0.01,
            depth_noise: 0.1,
            camera: crate::sensors::CameraModel::HsrHead,
            beta: BetaSampling::default(),
            critic_scan_ahead: ramm_core::obs::SCAN_AHEAD,
        }
    }
}

/// A configuration (a task's, a training or distillation run's) that cannot be used, with the
/// reason, which names the field; its `Display` is the reason alone, so that a caller adds the
/// file or the command it came from as context.
#[derive(Debug, Clone, PartialEq)]
pub struct ConfigError(pub String);

impl std::fmt::Display for ConfigError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for ConfigError {}

/// `Ok` when `r` is a finite `[min, max]` with `min <= max`.
pub(crate) fn ordered(name: &str, r: [f32; 2]) -> Result<(), ConfigError> {
    if r[0].is_finite() && r[1].is_finite() && r[0] <= r[1] {
        Ok(())
    } else {
        Err(ConfigError(format!("{name} = {r:?} must be finite with min <= max")))
    }
}

/// `Ok` when every floating-point field of `cfg` (serialised, tables and arrays walked) is
/// finite; the error names the first field that is not (`reward.alive`, `goal_z[1]`).
///
/// # Errors
/// A NaN or infinite field.
pub fn all_finite<T: Serialize>(cfg: &T) -> Result<(), ConfigError> {
    fn walk(v: &toml::Value, path: &str) -> Result<(), ConfigError> {
        match v {
            toml::Value::Float(f) if !f.is_finite() => {
                Err(ConfigError(format!("{path} = {f} must be finite")))
            }
            toml::Value::Table(t) => t.iter().try_for_each(|(k, v)| {
                walk(v, &if path.is_empty() { k.clone() } else { format!("{path}.{k}") })
            }),
            toml::Value::Array(a) => {
                a.iter().enumerate().try_for_each(|(i, v)| walk(v, &format!("{path}[{i}]")))
            }
            _ => Ok(()),
        }
    }
    let v = toml::Value::try_from(cfg).map_err(|e| ConfigError(e.to_string()))?;
    walk(&v, "")
}

/// `Ok` when `1 <= v <= max` (counts that size loops: a larger one would never finish).
pub(crate) fn count(name: &str, v: u32, max: u32) -> Result<(), ConfigError> {
    if (1..=max).contains(&v) {
        Ok(())
    } else {
        Err(ConfigError(format!("{name} = {v} must be in 1..={max}")))
    }
}

/// `Ok` when `v` is finite and `> 0`.
pub(crate) fn positive(name: &str, v: f32) -> Result<(), ConfigError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ConfigError(format!("{name} = {v} must be > 0")))
    }
}

/// `Ok` when `v` is finite and `>= 0`.
pub(crate) fn non_negative(name: &str, v: f32) -> Result<(), ConfigError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ConfigError(format!("{name} = {v} must be >= 0")))
    }
}

impl NavConfig {
    /// Parses and validates a TOML document (missing fields take their defaults).
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message (line, column, unknown field) or the first
    /// validation failure.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let c: NavConfig = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        c.validate()?;
        Ok(c)
    }

    /// Checks ranges and consistency.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        all_finite(self)?;
        count("episode_steps", self.episode_steps, MAX_EPISODE_STEPS)?;
        count("levels", self.levels, MAX_LEVELS)?;
        ordered("goal range", [self.goal_range_min, self.goal_range_max])?;
        ordered("goal_z", self.goal_z)?;
        ordered("room_size", self.room_size)?;
        if self.room_size[0] < 3.0 {
            return Err(ConfigError(format!(
                "room_size {:?}: rooms under 3 m cannot hold the robot and an obstacle",
                self.room_size
            )));
        }
        if self.obstacles[0] > self.obstacles[1] || self.obstacles[1] > 32 {
            return Err(ConfigError(format!(
                "obstacles {:?} must be ordered and at most 32",
                self.obstacles
            )));
        }
        positive("success_radius", self.success_radius)?;
        positive("cylinder_radius", self.cylinder_radius)?;
        positive("cylinder_height", self.cylinder_height)?;
        non_negative("cylinder_speed", self.cylinder_speed)?;
        non_negative("cylinder_noise", self.cylinder_noise)?;
        non_negative("proprio_noise", self.proprio_noise)?;
        non_negative("depth_noise", self.depth_noise)?;
        if self.critic_scan_ahead.abs() > MAX_SCAN_AHEAD {
            return Err(ConfigError(format!(
                "critic_scan_ahead {}: the grid's centre must lie within {MAX_SCAN_AHEAD} m of the base",
                self.critic_scan_ahead
            )));
        }
        self.beta.validate()
    }

    /// The reward weights in force once training has collected `env_steps` samples.
    pub fn weights_at(&self, env_steps: u64) -> NavRewardWeights {
        let mut w = self.reward;
        for c in due(&self.schedule, env_steps, |c| c.env_steps) {
            let slot = match c.term {
                NavTerm::EeGoal => &mut w.ee_goal,
                NavTerm::EeShaped => &mut w.ee_shaped,
                NavTerm::Termination => &mut w.termination,
                NavTerm::Alive => &mut w.alive,
                NavTerm::PaddedAlive => &mut w.padded_alive,
                NavTerm::ActionRate => &mut w.action_rate,
                NavTerm::ArmVel => &mut w.arm_vel,
                NavTerm::ArmAcc => &mut w.arm_acc,
                NavTerm::BaseVel => &mut w.base_vel,
                NavTerm::BaseAcc => &mut w.base_acc,
                NavTerm::EeAcc => &mut w.ee_acc,
            };
            *slot = c.weight;
        }
        w
    }

    /// Goal xy half-range at curriculum `level` (linear from min at 0 to max at the top level).
    pub fn goal_range(&self, level: u32) -> f32 {
        let top = self.levels.saturating_sub(1).max(1) as f32;
        let f = (level.min(self.levels - 1) as f32 / top).clamp(0.0, 1.0);
        self.goal_range_min + f * (self.goal_range_max - self.goal_range_min)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_values_and_valid() {
        let c = NavConfig::default();
        c.validate().unwrap();
        assert_eq!(c.levels, 10);
        assert_eq!(c.goal_range(0), 0.25);
        assert_eq!(c.goal_range(9), 2.0);
        assert_eq!(c.reward.ee_shaped, 10.0);
    }

    #[test]
    fn term_indices_follow_the_term_names() {
        use crate::env::reward::NAV_TERM_NAMES;
        for (k, name) in NAV_TERM_NAMES.iter().enumerate() {
            let term: NavTerm = serde_json::from_value(serde_json::json!(name)).unwrap();
            assert_eq!(term.index(), k, "{name}");
        }
    }

    #[test]
    fn schedule_applies_by_env_steps() {
        let c = NavConfig::default();
        // The paper's iteration 400 of 4096 envs × 96 steps.
        let at400 = 400 * 4096 * 96;
        assert_eq!(c.weights_at(at400 - 1).action_rate, -5e-5);
        let w = c.weights_at(at400);
        assert_eq!(
            (w.action_rate, w.arm_vel, w.base_vel, w.ee_acc),
            (-1e-4, -2.5e-3, -5e-3, -5e-4)
        );
        assert_eq!(c.weights_at(2 * at400).ee_acc, -2.5e-3);
        // Iteration 400 of a 256-env run has collected 16× fewer samples: nothing changed yet.
        assert_eq!(c.weights_at(400 * 256 * 96), c.reward);
    }

    #[test]
    fn malformed_configs_give_clear_errors() {
        let e = NavConfig::from_toml("episode_stepz = 3").unwrap_err();
        assert!(e.0.contains("episode_stepz"), "{e}");
        let e = NavConfig::from_toml("levels = 0").unwrap_err();
        assert!(e.0.contains("levels"), "{e}");
        let e = NavConfig::from_toml("room_size = [8.0, 5.0]").unwrap_err();
        assert!(e.0.contains("room_size"), "{e}");
        let e = NavConfig::from_toml("[beta]\ndistortion = \"cvar\"\nmin = 0.0\nmax = 1.0")
            .unwrap_err();
        assert!(e.0.contains("CVaR"), "{e}");
        let e = NavConfig::from_toml("cylinder_speed = \"fast\"").unwrap_err();
        assert!(e.0.contains("cylinder_speed"), "{e}");
        let c = NavConfig::from_toml("episode_steps = 300\n[reward]\nalive = -0.1").unwrap();
        assert_eq!((c.episode_steps, c.reward.alive, c.reward.ee_goal), (300, -0.1, 10.0));
    }
}
