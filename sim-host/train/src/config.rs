//! Typed training configuration (TOML), with two profiles of defaults.
//!
//! [`TrainConfig::preset`] gives the paper's hyperparameter table (docs/reference/rl-spec.md §1.8)
//! for [`Profile::Paper`] and a version sized for a 2-core CPU for [`Profile::Cpu`]; a TOML
//! file overrides any field, and unknown fields are errors. The resolved config is saved with every
//! run (`config.toml` in the run directory) and is what a resumed run reads back.
//!
//! Sign convention of the entropy term, spelled out because the paper's table is ambiguous
//! (docs/reference/rl-spec.md §2): the loss is `L = L_surr + value_loss_coef · L_V − entropy_coef ·
//! mean(H)`, rsl_rl's form, so a negative `entropy_coef` (the paper's −1e-3 read literally)
//! *penalises* entropy.

use ramm_core::arch::Profile;
use ramm_core::obs::Task;
use ramm_core::risk::Distortion;
use ramm_sim::env::config::{BetaSampling, ConfigError, NavConfig};
use ramm_sim::env::pick::config::PickConfig;
use serde::{Deserialize, Serialize};

/// The learning algorithm.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Algorithm {
    /// PPO with a scalar critic and the clipped value loss (rsl_rl).
    Ppo,
    /// Distributional PPO: a quantile critic, SR(λ) targets, a distorted value in GAE.
    Dppo,
}

/// Learning-rate schedule.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// rsl_rl's adaptive-KL rule (bounds 1e-5 and 1e-2).
    Adaptive,
    /// Constant.
    Fixed,
}

/// Everything a training run is made of.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainConfig {
    /// Task.
    pub task: Task,
    /// Algorithm.
    pub algorithm: Algorithm,
    /// Distortion of the DPPO advantage; also decides the β range the envs draw from
    /// (PPO and neutral DPPO draw β = 0, the actor still sees the input).
    pub distortion: Distortion,
    /// Network sizes.
    pub profile: Profile,
    /// Seed of the envs, the initial weights and the action noise.
    pub seed: u64,
    /// Parallel envs.
    pub envs: usize,
    /// Rollout horizon per iteration (the paper's "steps per episode").
    pub steps_per_env: usize,
    /// Spread the first episodes over the episode phase (rsl_rl's `init_at_random_ep_len`; see
    /// [`VecEnv::stagger_episodes`](ramm_sim::env::vec_env::VecEnv::stagger_episodes)), at the
    /// start and on every resume.
    pub random_episode_start: bool,
    /// Learning iterations.
    pub iterations: u32,
    /// Passes over each rollout.
    pub epochs: usize,
    /// Minibatches per pass (recurrent: groups of whole env trajectories).
    pub minibatches: usize,
    /// Draw a new env order for the minibatches on every pass (rsl_rl keeps one fixed order).
    pub shuffle_minibatches: bool,
    /// Initial learning rate.
    pub learning_rate: f64,
    /// Learning-rate schedule.
    pub schedule: LrSchedule,
    /// Target KL of the adaptive schedule.
    pub desired_kl: f64,
    /// Discount.
    pub gamma: f32,
    /// GAE λ.
    pub gae_lambda: f32,
    /// PPO clip ε (also the value-clip range of PPO's critic).
    pub clip: f64,
    /// Entropy coefficient in `L = … − entropy_coef · H` (negative penalises entropy).
    pub entropy_coef: f64,
    /// Value-loss coefficient.
    pub value_loss_coef: f64,
    /// Global gradient-norm clip over actor and critic together.
    pub max_grad_norm: f64,
    /// Critic quantiles (DPPO).
    pub quantiles: usize,
    /// SR(λ) of the distributional targets (DPPO).
    pub sr_lambda: f32,
    /// Initial action noise standard deviation.
    pub init_noise_std: f64,
    /// Clamp of the log standard deviation.
    pub log_std_bounds: [f64; 2],
    /// Hidden widths of the critic's MLP.
    pub critic_hidden: [usize; 3],
    /// Give the critic the episode's β as an input (beyond the paper, whose critic is β-blind).
    /// A β-blind critic learns the return distribution of the mixture of the β-policies the
    /// envs run; with β as an input it learns each β-policy's own, so the distortion in the
    /// advantage acts on the distribution of the policy it shapes.
    pub critic_beta: bool,
    /// Run the actor's and the critic's height-scan convolutions in Rust
    /// (`train::convs::ConvStack`, built with the `train` feature: the same maths as
    /// libtorch's, other rounding, faster on these small images) instead of libtorch.
    pub fused_encoder: bool,
    /// Run DPPO's critic update — the forward pass, the quantile loss and the backward pass —
    /// in Rust (`train::dense`: the same maths as libtorch's, other rounding; its products
    /// use the processor's widest vector kernels) instead of libtorch. PPO's critic always
    /// runs in libtorch.
    pub fused_critic: bool,
    /// Observation normalisation stops updating after this many samples (rsl_rl's `until`).
    pub normaliser_until: u64,
    /// libtorch and simulator threads (0: all cores).
    pub threads: usize,
    /// Checkpoint every this many iterations (and at the end).
    pub checkpoint_every: u32,
    /// Navigation env config.
    pub nav: NavConfig,
    /// Pick env config.
    pub pick: PickConfig,
}

impl Default for TrainConfig {
    fn default() -> Self {
        Self::preset(Task::Navigation, Algorithm::Dppo, Distortion::Wang, Profile::Cpu)
    }
}

/// Most env-steps one iteration may collect (`envs × steps_per_env`): ten times the paper's
/// 4096 × 96.
pub const MAX_ROLLOUT: usize = 10 * 4096 * 96;

/// `envs × steps_per_env` against [`MAX_ROLLOUT`].
///
/// # Errors
/// A rollout larger than that: it alone would need gigabytes.
pub fn check_rollout(envs: usize, steps_per_env: usize) -> Result<(), ConfigError> {
    if envs.saturating_mul(steps_per_env) > MAX_ROLLOUT {
        return Err(ConfigError(format!(
            "envs × steps_per_env = {envs} × {steps_per_env} exceeds {MAX_ROLLOUT} env-steps per \
             iteration (ten times the paper's 4096 × 96; the rollout alone would need gigabytes)"
        )));
    }
    Ok(())
}

/// `threads` (0: all cores) against this machine's cores.
///
/// # Errors
/// More threads than the machine has cores: libtorch and the simulator would time-share them and
/// every iteration would run slower than with the cores alone.
pub fn check_threads(threads: usize) -> Result<(), ConfigError> {
    // Asked once per process: on Linux the answer reads the cgroup's CPU quota from /proc.
    static CORES: std::sync::OnceLock<usize> = std::sync::OnceLock::new();
    let cores = *CORES.get_or_init(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    if threads > cores {
        return Err(ConfigError(format!(
            "threads {threads} exceeds this machine's {cores} cores (0 uses all of them)"
        )));
    }
    Ok(())
}

impl TrainConfig {
    /// The defaults for a task, algorithm, distortion and profile: the paper's table
    /// (docs/reference/rl-spec.md §1.8) for `Paper`; for `Cpu` the same hyperparameters with 256
    /// envs and 4 minibatches of 64 trajectories.
    pub fn preset(
        task: Task,
        algorithm: Algorithm,
        distortion: Distortion,
        profile: Profile,
    ) -> Self {
        let nav = task == Task::Navigation;
        let distortion = if algorithm == Algorithm::Ppo { Distortion::Neutral } else { distortion };
        let paper = profile == Profile::Paper;
        let mut c = Self {
            task,
            algorithm,
            distortion,
            profile,
            seed: 1,
            envs: if paper { 4096 } else { 256 },
            steps_per_env: if nav { 96 } else { 48 },
            random_episode_start: true,
            iterations: if paper { 1500 } else { 300 },
            epochs: 5,
            minibatches: match (paper, nav) {
                (true, true) => 128,
                (true, false) => 256,
                (false, _) => 4,
            },
            shuffle_minibatches: true,
            learning_rate: 1e-3,
            schedule: LrSchedule::Adaptive,
            desired_kl: 0.01,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: if nav { 0.2 } else { 0.15 },
            entropy_coef: if nav { -1e-3 } else { -5e-4 },
            value_loss_coef: if nav { 0.9 } else { 0.7 },
            max_grad_norm: 1.0,
            quantiles: 200,
            sr_lambda: 0.95,
            init_noise_std: 1.0,
            log_std_bounds: [-20.0, 4.0],
            critic_hidden: if paper { [512, 256, 256] } else { [256, 256, 256] },
            critic_beta: false,
            fused_encoder: true,
            fused_critic: true,
            normaliser_until: 100_000_000,
            threads: 0,
            checkpoint_every: 10,
            nav: NavConfig::default(),
            pick: PickConfig::default(),
        };
        c.sync_beta();
        c
    }

    /// Sets both tasks' β sampling to the distortion's training range.
    pub fn sync_beta(&mut self) {
        let (min, max) = self.distortion.training_range();
        let b = BetaSampling { distortion: self.distortion, min, max };
        self.nav.beta = b;
        self.pick.beta = b;
    }

    /// Parses a complete TOML document (missing fields take [`TrainConfig::default`]) and
    /// validates.
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message or the first validation failure.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        Self::default().overlay(text)
    }

    /// This config with the fields a TOML document names replaced (tables merge field by field,
    /// so `[nav]\nepisode_steps = 300` keeps the rest of `nav`), validated. Unknown fields are
    /// errors.
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message or the first validation failure.
    pub fn overlay(&self, text: &str) -> Result<Self, ConfigError> {
        let c = overlay(self, text)?;
        c.validate()?;
        Ok(c)
    }

    /// The config as TOML (what a run saves).
    ///
    /// # Errors
    /// If serialisation fails (it does not for valid configs).
    pub fn to_toml(&self) -> Result<String, ConfigError> {
        toml::to_string(self).map_err(|e| ConfigError(e.to_string()))
    }

    /// Checks ranges and consistency.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        ramm_sim::env::config::all_finite(self)?;
        let fail = |m: String| Err(ConfigError(m));
        if self.envs == 0 || self.steps_per_env == 0 || self.epochs == 0 {
            return fail("envs, steps_per_env and epochs must be > 0".into());
        }
        if self.minibatches == 0 || self.minibatches > self.envs {
            return fail(format!(
                "minibatches {} must be in 1..=envs ({})",
                self.minibatches, self.envs
            ));
        }
        if !self.envs.is_multiple_of(self.minibatches) {
            return fail(format!(
                "envs {} must divide into {} minibatches of equal size ({} envs left over)",
                self.envs,
                self.minibatches,
                self.envs % self.minibatches
            ));
        }
        check_rollout(self.envs, self.steps_per_env)?;
        check_threads(self.threads)?;
        if self.algorithm == Algorithm::Ppo && self.distortion != Distortion::Neutral {
            return fail(
                "PPO has no return distribution to distort: use distortion = \"neutral\"".into(),
            );
        }
        if self.quantiles == 0 || self.quantiles > 1024 {
            return fail(format!("quantiles {} must be in 1..=1024", self.quantiles));
        }
        for (name, v) in
            [("gamma", self.gamma), ("gae_lambda", self.gae_lambda), ("sr_lambda", self.sr_lambda)]
        {
            if !(0.0..=1.0).contains(&v) {
                return fail(format!("{name} {v} must be in [0, 1]"));
            }
        }
        for (name, v) in [
            ("learning_rate", self.learning_rate),
            ("desired_kl", self.desired_kl),
            ("clip", self.clip),
            ("max_grad_norm", self.max_grad_norm),
            ("init_noise_std", self.init_noise_std),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return fail(format!("{name} {v} must be finite and > 0"));
            }
        }
        let [lo, hi] = self.log_std_bounds;
        if !lo.is_finite() || !hi.is_finite() || lo >= hi {
            return fail(format!("log_std_bounds {:?} must be ordered", self.log_std_bounds));
        }
        if self.checkpoint_every == 0 {
            return fail("checkpoint_every must be > 0".into());
        }
        if self.nav.beta.distortion != self.distortion
            || self.pick.beta.distortion != self.distortion
        {
            return fail(format!(
                "the envs' beta.distortion must be the algorithm's distortion ({:?})",
                self.distortion
            ));
        }
        self.nav.validate()?;
        self.pick.validate()
    }

    /// Outputs of the critic: one value for PPO, the quantiles for DPPO.
    pub fn critic_outputs(&self) -> usize {
        match self.algorithm {
            Algorithm::Ppo => 1,
            Algorithm::Dppo => self.quantiles,
        }
    }

    /// A short run name: `nav-dppo-wang`, `pick-ppo`, …
    pub fn run_name(&self) -> String {
        let task = self.task.name();
        match self.algorithm {
            Algorithm::Ppo => format!("{task}-ppo"),
            Algorithm::Dppo => format!("{task}-dppo-{}", distortion_name(self.distortion)),
        }
    }
}

/// `base` with the fields a TOML document names replaced (tables merge field by field);
/// unknown fields are errors. Not validated.
///
/// # Errors
/// Parser errors.
pub fn overlay<C: Serialize + serde::de::DeserializeOwned>(
    base: &C,
    text: &str,
) -> Result<C, ConfigError> {
    let err = |e: &dyn std::fmt::Display| ConfigError(e.to_string());
    let mut value = toml::Value::try_from(base).map_err(|e| err(&e))?;
    let top: toml::Table = toml::from_str(text).map_err(|e| err(&e))?;
    merge(&mut value, toml::Value::Table(top));
    value.try_into().map_err(|e| err(&e))
}

/// Merges `over` into `base`: tables field by field, everything else replaced.
fn merge(base: &mut toml::Value, over: toml::Value) {
    match (base, over) {
        (toml::Value::Table(b), toml::Value::Table(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) => merge(slot, v),
                    None => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (slot, v) => *slot = v,
    }
}

/// `neutral`, `wang` or `cvar`.
pub fn distortion_name(d: Distortion) -> &'static str {
    match d {
        Distortion::Neutral => "neutral",
        Distortion::Wang => "wang",
        Distortion::Cvar => "cvar",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_round_trip_through_toml() {
        for task in [Task::Navigation, Task::Pick] {
            for (a, d) in [
                (Algorithm::Ppo, Distortion::Neutral),
                (Algorithm::Dppo, Distortion::Neutral),
                (Algorithm::Dppo, Distortion::Wang),
                (Algorithm::Dppo, Distortion::Cvar),
            ] {
                for p in [Profile::Cpu, Profile::Paper] {
                    let c = TrainConfig::preset(task, a, d, p);
                    c.validate().unwrap();
                    let back = TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap();
                    assert_eq!(back, c, "{}", c.run_name());
                }
            }
        }
    }

    #[test]
    fn sizes_and_threads_the_run_cannot_use_are_refused_up_front() {
        let base = TrainConfig::default();
        let err = |toml: &str| base.overlay(toml).err().map(|e| e.to_string()).unwrap_or_default();
        assert!(err("envs = 10\nminibatches = 4").contains("2 envs left over"));
        assert!(base.overlay("envs = 12\nminibatches = 4").is_ok());
        assert!(err("envs = 65536\nsteps_per_env = 100").contains("exceeds 3932160"));
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
        assert!(err(&format!("threads = {}", cores + 1)).contains("exceeds this machine's"));
        assert!(base.overlay(&format!("threads = {cores}")).is_ok());
    }

    #[test]
    fn the_paper_profile_is_the_papers_table() {
        let n = TrainConfig::preset(
            Task::Navigation,
            Algorithm::Dppo,
            Distortion::Wang,
            Profile::Paper,
        );
        assert_eq!((n.envs, n.steps_per_env, n.minibatches, n.epochs), (4096, 96, 128, 5));
        assert_eq!((n.clip, n.entropy_coef, n.value_loss_coef), (0.2, -1e-3, 0.9));
        assert_eq!((n.quantiles, n.sr_lambda, n.gamma, n.gae_lambda), (200, 0.95, 0.99, 0.95));
        let p = TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Wang, Profile::Paper);
        assert_eq!(
            (p.steps_per_env, p.minibatches, p.clip, p.entropy_coef),
            (48, 256, 0.15, -5e-4)
        );
        assert_eq!(p.value_loss_coef, 0.7);
        assert_eq!((n.nav.beta.min, n.nav.beta.max), (-1.0, 1.0));
        let c = TrainConfig::preset(
            Task::Navigation,
            Algorithm::Dppo,
            Distortion::Cvar,
            Profile::Paper,
        );
        assert_eq!((c.nav.beta.min, c.nav.beta.max), (0.01, 1.0));
    }

    #[test]
    fn bad_configs_are_named_errors() {
        assert!(TrainConfig::from_toml("envs = 0").is_err());
        assert!(
            TrainConfig::from_toml("lerning_rate = 1.0").unwrap_err().0.contains("lerning_rate")
        );
        assert!(TrainConfig::from_toml("algorithm = \"ppo\"\ndistortion = \"wang\"").is_err());
        let e = TrainConfig::from_toml("distortion = \"cvar\"").unwrap_err();
        assert!(e.0.contains("distortion"), "{e:?}");
    }

    #[test]
    fn an_overlay_replaces_only_the_fields_it_names() {
        let base = TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Cvar, Profile::Cpu);
        let c = base.overlay("envs = 8\n[pick]\nepisode_steps = 77\n").unwrap();
        assert_eq!((c.envs, c.pick.episode_steps), (8, 77));
        assert_eq!(c.pick.levels, base.pick.levels);
        assert_eq!(c.distortion, Distortion::Cvar);
        assert!(base.overlay("[pick]\nnonsense = 1").is_err());
    }
}
