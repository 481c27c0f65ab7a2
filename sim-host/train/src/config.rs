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

/// The learning algorithm (a config's is [`TrainConfig::algorithm`]: DPPO where it has a
/// `dppo` table).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Algorithm {
    /// PPO with a scalar critic and the clipped value loss (rsl_rl).
    Ppo,
    /// Distributional PPO: a quantile critic, SR(λ) targets, a distorted value in GAE.
    Dppo,
}

/// Learning-rate schedule.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum LrSchedule {
    /// rsl_rl's adaptive-KL rule (bounds 1e-5 and 1e-2) towards a target KL per update.
    Adaptive {
        /// The target KL.
        #[serde(default = "default_desired_kl")]
        desired_kl: f64,
    },
    /// Constant.
    Fixed,
}

fn default_desired_kl() -> f64 {
    0.01
}

/// Everything a training run is made of, by concern: the run ([`RunnerConfig`]), the networks
/// ([`ModelConfig`]), the policy-gradient update ([`PpoConfig`]), the distributional critic
/// (`dppo`: present for DPPO, absent for PPO) and the two tasks' env configs.
///
/// In TOML:
///
/// ```toml
/// task = "pick"
/// seed = 2
/// [runner]
/// envs = 256
/// [ppo]
/// epochs = 5
/// schedule = { adaptive = { desired_kl = 0.01 } }   # or "fixed"
/// [dppo]
/// distortion = "wang"
/// [pick]
/// obj_goal_requires_grasp = true
/// ```
///
/// Configs written before the tables existed (every key at the top, `algorithm = "ppo"` or
/// `"dppo"`) still load: [`nest_flat_keys`] moves each key into its table.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Task.
    pub task: Task,
    /// Seed of the envs, the initial weights and the action noise.
    pub seed: u64,
    /// The run: envs, rollout, length, threads, checkpoints.
    pub runner: RunnerConfig,
    /// The networks and how they run.
    pub model: ModelConfig,
    /// The PPO update (DPPO's too).
    pub ppo: PpoConfig,
    /// DPPO's quantile critic and distortion; `None` trains PPO with a scalar critic.
    pub dppo: Option<DppoConfig>,
    /// Navigation env config.
    pub nav: NavConfig,
    /// Pick env config.
    pub pick: PickConfig,
}

/// How a run is driven; training and distillation share it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunnerConfig {
    /// Parallel envs.
    pub envs: usize,
    /// Rollout horizon per iteration (the paper's "steps per episode").
    pub steps_per_env: usize,
    /// Learning iterations.
    pub iterations: u32,
    /// Spread the first episodes over the episode phase (rsl_rl's `init_at_random_ep_len`; see
    /// [`VecEnv::stagger_episodes`](ramm_sim::env::vec_env::VecEnv::stagger_episodes)), at the
    /// start and on every resume.
    pub random_episode_start: bool,
    /// libtorch and simulator threads (0: all cores).
    pub threads: usize,
    /// Checkpoint every this many iterations (and at the end).
    pub checkpoint_every: u32,
}

/// The networks: sizes, action noise, inputs, and which code runs them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelConfig {
    /// Network sizes.
    pub profile: Profile,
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
    /// Observation normalisation stops updating after this many samples (rsl_rl's `until`).
    pub normaliser_until: u64,
    /// Run the actor's and the critic's height-scan convolutions in Rust
    /// (`train::convs::ConvStack`: the same maths as libtorch's, other rounding, faster on
    /// these small images) instead of libtorch.
    pub fused_encoder: bool,
    /// Run DPPO's critic update — the forward pass, the quantile loss and the backward pass —
    /// in Rust (`train::dense`: the same maths as libtorch's, other rounding; its products
    /// use the processor's widest vector kernels) instead of libtorch. PPO's critic always
    /// runs in libtorch.
    pub fused_critic: bool,
}

/// The clipped policy-gradient update.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PpoConfig {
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
}

/// Distributional PPO: the quantile critic, its SR(λ) targets and the distortion of the
/// advantage. A `[dppo]` table's missing fields take the paper's values (Wang, 200, 0.95).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DppoConfig {
    /// Distortion of the advantage; also decides the β range the envs draw from (neutral DPPO
    /// draws β = 0, the actor still sees the input).
    pub distortion: Distortion,
    /// Critic quantiles.
    pub quantiles: usize,
    /// SR(λ) of the distributional targets.
    pub sr_lambda: f32,
}

impl Default for DppoConfig {
    fn default() -> Self {
        Self { distortion: Distortion::Wang, quantiles: 200, sr_lambda: 0.95 }
    }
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

impl RunnerConfig {
    /// Checks sizes, threads and the checkpoint period.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first offending field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        if self.envs == 0 || self.steps_per_env == 0 {
            return Err(ConfigError("runner.envs and runner.steps_per_env must be > 0".into()));
        }
        if self.checkpoint_every == 0 {
            return Err(ConfigError("runner.checkpoint_every must be > 0".into()));
        }
        check_rollout(self.envs, self.steps_per_env)?;
        check_threads(self.threads)
    }
}

impl TrainConfig {
    /// The defaults for a task, algorithm, distortion and profile: the paper's table
    /// (docs/reference/rl-spec.md §1.8) for `Paper`; for `Cpu` the same hyperparameters with 256
    /// envs and 4 minibatches of 64 trajectories. PPO ignores `distortion` (it has none).
    pub fn preset(
        task: Task,
        algorithm: Algorithm,
        distortion: Distortion,
        profile: Profile,
    ) -> Self {
        let nav = task == Task::Navigation;
        let paper = profile == Profile::Paper;
        let mut c = Self {
            task,
            seed: 1,
            runner: RunnerConfig {
                envs: if paper { 4096 } else { 256 },
                steps_per_env: if nav { 96 } else { 48 },
                iterations: if paper { 1500 } else { 300 },
                random_episode_start: true,
                threads: 0,
                checkpoint_every: 10,
            },
            model: ModelConfig {
                profile,
                init_noise_std: 1.0,
                log_std_bounds: [-20.0, 4.0],
                critic_hidden: if paper { [512, 256, 256] } else { [256, 256, 256] },
                critic_beta: false,
                normaliser_until: 100_000_000,
                fused_encoder: true,
                fused_critic: true,
            },
            ppo: PpoConfig {
                epochs: 5,
                minibatches: match (paper, nav) {
                    (true, true) => 128,
                    (true, false) => 256,
                    (false, _) => 4,
                },
                shuffle_minibatches: true,
                learning_rate: 1e-3,
                schedule: LrSchedule::Adaptive { desired_kl: 0.01 },
                gamma: 0.99,
                gae_lambda: 0.95,
                clip: if nav { 0.2 } else { 0.15 },
                entropy_coef: if nav { -1e-3 } else { -5e-4 },
                value_loss_coef: if nav { 0.9 } else { 0.7 },
                max_grad_norm: 1.0,
            },
            dppo: (algorithm == Algorithm::Dppo)
                .then_some(DppoConfig { distortion, ..DppoConfig::default() }),
            nav: NavConfig::default(),
            pick: PickConfig::default(),
        };
        c.sync_beta();
        c
    }

    /// PPO or DPPO: whether the config has a `dppo` table.
    pub fn algorithm(&self) -> Algorithm {
        if self.dppo.is_some() { Algorithm::Dppo } else { Algorithm::Ppo }
    }

    /// The distortion of the advantage (PPO: neutral).
    pub fn distortion(&self) -> Distortion {
        self.dppo.as_ref().map_or(Distortion::Neutral, |d| d.distortion)
    }

    /// Sets both tasks' β sampling to the distortion's training range.
    pub fn sync_beta(&mut self) {
        let distortion = self.distortion();
        let (min, max) = distortion.training_range();
        let b = BetaSampling { distortion, min, max };
        self.nav.beta = b;
        self.pick.beta = b;
    }

    /// Parses a complete config, what a run saves (no `[dppo]` table: PPO), and validates. A
    /// config in the flat layout of before the tables loads as it did then: missing fields take
    /// [`TrainConfig::default`].
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message or the first validation failure.
    pub fn from_toml(text: &str) -> Result<Self, ConfigError> {
        let top: toml::Table = toml::from_str(text).map_err(|e| ConfigError(e.to_string()))?;
        let base = if is_flat(&top, TRAIN_FLAT_KEYS) {
            Self::default()
        } else {
            Self::preset(Task::Navigation, Algorithm::Ppo, Distortion::Neutral, Profile::Cpu)
        };
        let c = overlay_with(&base, text, nest_flat_keys)?;
        c.validate()?;
        Ok(c)
    }

    /// This config with the fields a TOML document names replaced (tables merge field by field,
    /// so `[pick]\nepisode_steps = 300` keeps the rest of `pick`), validated. Unknown fields
    /// are errors; the flat layout's keys are moved into their tables first
    /// ([`nest_flat_keys`]).
    ///
    /// # Errors
    /// [`ConfigError`] with the parser's message or the first validation failure; a `[dppo]`
    /// table over a PPO config (the algorithm is the preset's, `--algo`).
    pub fn overlay(&self, text: &str) -> Result<Self, ConfigError> {
        let ppo = self.dppo.is_none();
        let c = overlay_with(self, text, |top, base| {
            if ppo && top.contains_key("dppo") && !top.contains_key("algorithm") {
                return Err(ConfigError(
                    "a [dppo] table configures DPPO's critic, but this config is PPO (--algo \
                     ppo): choose a DPPO algorithm or drop the table"
                        .into(),
                ));
            }
            nest_flat_keys(top, base)
        })?;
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
        self.runner.validate()?;
        let (p, envs) = (&self.ppo, self.runner.envs);
        if p.epochs == 0 {
            return fail("ppo.epochs must be > 0".into());
        }
        if p.minibatches == 0 || p.minibatches > envs {
            return fail(format!(
                "ppo.minibatches {} must be in 1..=runner.envs ({envs})",
                p.minibatches
            ));
        }
        if !envs.is_multiple_of(p.minibatches) {
            return fail(format!(
                "runner.envs {envs} must divide into {} minibatches of equal size ({} envs left \
                 over)",
                p.minibatches,
                envs % p.minibatches
            ));
        }
        if let Some(d) = &self.dppo {
            if d.quantiles == 0 || d.quantiles > 1024 {
                return fail(format!("dppo.quantiles {} must be in 1..=1024", d.quantiles));
            }
            if !(0.0..=1.0).contains(&d.sr_lambda) {
                return fail(format!("dppo.sr_lambda {} must be in [0, 1]", d.sr_lambda));
            }
        }
        for (name, v) in [("ppo.gamma", p.gamma), ("ppo.gae_lambda", p.gae_lambda)] {
            if !(0.0..=1.0).contains(&v) {
                return fail(format!("{name} {v} must be in [0, 1]"));
            }
        }
        let desired_kl = match p.schedule {
            LrSchedule::Adaptive { desired_kl } => desired_kl,
            LrSchedule::Fixed => 1.0,
        };
        for (name, v) in [
            ("ppo.learning_rate", p.learning_rate),
            ("ppo.schedule.adaptive.desired_kl", desired_kl),
            ("ppo.clip", p.clip),
            ("ppo.max_grad_norm", p.max_grad_norm),
            ("model.init_noise_std", self.model.init_noise_std),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return fail(format!("{name} {v} must be finite and > 0"));
            }
        }
        let [lo, hi] = self.model.log_std_bounds;
        if !lo.is_finite() || !hi.is_finite() || lo >= hi {
            return fail(format!("model.log_std_bounds {:?} must be ordered", [lo, hi]));
        }
        let distortion = self.distortion();
        if self.nav.beta.distortion != distortion || self.pick.beta.distortion != distortion {
            return fail(format!(
                "the envs' beta.distortion must be the algorithm's distortion ({distortion:?})"
            ));
        }
        self.nav.validate()?;
        self.pick.validate()
    }

    /// Outputs of the critic: one value for PPO, the quantiles for DPPO.
    pub fn critic_outputs(&self) -> usize {
        self.dppo.as_ref().map_or(1, |d| d.quantiles)
    }

    /// A short run name: `nav-dppo-wang`, `pick-ppo`, …
    pub fn run_name(&self) -> String {
        let task = self.task.name();
        match &self.dppo {
            None => format!("{task}-ppo"),
            Some(d) => format!("{task}-dppo-{}", distortion_name(d.distortion)),
        }
    }
}

/// The flat layout's keys (every field at the top, as configs were written before the tables)
/// and the table each belongs to now; `algorithm`, `schedule` and `desired_kl` are
/// [`nest_flat_keys`]' own.
const TRAIN_FLAT_KEYS: &[(&str, &str)] = &[
    ("profile", "model"),
    ("init_noise_std", "model"),
    ("log_std_bounds", "model"),
    ("critic_hidden", "model"),
    ("critic_beta", "model"),
    ("normaliser_until", "model"),
    ("fused_encoder", "model"),
    ("fused_critic", "model"),
    ("epochs", "ppo"),
    ("minibatches", "ppo"),
    ("shuffle_minibatches", "ppo"),
    ("learning_rate", "ppo"),
    ("gamma", "ppo"),
    ("gae_lambda", "ppo"),
    ("clip", "ppo"),
    ("entropy_coef", "ppo"),
    ("value_loss_coef", "ppo"),
    ("max_grad_norm", "ppo"),
    ("distortion", "dppo"),
    ("quantiles", "dppo"),
    ("sr_lambda", "dppo"),
    ("algorithm", ""),
    ("schedule", ""),
    ("desired_kl", ""),
];

/// The [`RunnerConfig`] fields, at the top of the flat layout of training and distillation
/// alike.
const RUNNER_KEYS: [&str; 6] =
    ["envs", "steps_per_env", "iterations", "random_episode_start", "threads", "checkpoint_every"];

/// Whether a document uses the flat layout (names one of `keys` or a runner field at its top).
fn is_flat(top: &toml::Table, keys: &[(&str, &str)]) -> bool {
    keys.iter().map(|(k, _)| *k).chain(RUNNER_KEYS).any(|k| top.contains_key(k))
}

/// Moves the flat layout's keys of `top` into their tables (`top` then reads as the layout by
/// concern; a document in that layout is left as it is). `base` is the config being overlaid:
/// `algorithm = "ppo"` removes its `dppo` table (and the document's DPPO keys with it),
/// `algorithm = "dppo"` gives it one; `schedule` and `desired_kl` become
/// `ppo.schedule = "fixed"` or `{ adaptive = { desired_kl } }`.
///
/// # Errors
/// An `algorithm` or `schedule` other than the flat layout knew.
pub fn nest_flat_keys(top: &mut toml::Table, base: &mut toml::Value) -> Result<(), ConfigError> {
    if !is_flat(top, TRAIN_FLAT_KEYS) {
        return Ok(());
    }
    let bad = |k: &str, v: &toml::Value| ConfigError(format!("{k} = {v} is not a known value"));
    let algorithm = match top.remove("algorithm") {
        None => None,
        Some(toml::Value::String(a)) if a == "ppo" => Some(Algorithm::Ppo),
        Some(toml::Value::String(a)) if a == "dppo" => Some(Algorithm::Dppo),
        Some(v) => return Err(bad("algorithm", &v)),
    };
    let b =
        base.as_table_mut().ok_or_else(|| ConfigError("the base config is not a table".into()))?;
    // The flat layout's algorithm was its `algorithm` key, else the base's; PPO ignored the DPPO
    // keys but refused a distortion.
    let ppo = algorithm.map_or_else(
        || !b.contains_key("dppo") && !top.contains_key("dppo"),
        |a| a == Algorithm::Ppo,
    );
    if ppo {
        b.remove("dppo");
        if let Some(d) = top.get("distortion").filter(|d| d.as_str() != Some("neutral")) {
            return Err(ConfigError(format!(
                "distortion = {d}: PPO has no return distribution to distort: use distortion = \
                 \"neutral\""
            )));
        }
        for k in ["distortion", "quantiles", "sr_lambda"] {
            top.remove(k);
        }
    } else if !b.contains_key("dppo") {
        // PPO's distortion was neutral: the DPPO the flat `algorithm = "dppo"` asks for keeps it.
        let neutral = toml::Table::from_iter([("distortion".to_string(), "neutral".into())]);
        b.insert("dppo".into(), neutral.into());
    }
    let base_fixed =
        b.get("ppo").and_then(|p| p.get("schedule")).is_some_and(|s| s.as_str() == Some("fixed"));
    let kl = top.remove("desired_kl");
    if let Some(v) = &kl
        && !v.as_float().is_some_and(|f| f.is_finite() && f > 0.0)
    {
        return Err(ConfigError(format!("desired_kl = {v} must be finite and > 0")));
    }
    let adaptive = |kl: Option<toml::Value>| {
        let a = toml::Table::from_iter(kl.map(|kl| ("desired_kl".to_string(), kl)));
        toml::Value::Table(toml::Table::from_iter([("adaptive".to_string(), a.into())]))
    };
    let schedule = match (top.remove("schedule"), kl) {
        (Some(toml::Value::String(s)), _) if s == "fixed" => Some(toml::Value::from("fixed")),
        (Some(toml::Value::String(s)), kl) if s == "adaptive" => Some(adaptive(kl)),
        // A target KL alone set the adaptive rule's target; a fixed schedule ignored it.
        (None, Some(kl)) => (!base_fixed).then(|| adaptive(Some(kl))),
        (None, None) => None,
        (Some(v), _) => return Err(bad("schedule", &v)),
    };
    move_into_tables(top, TRAIN_FLAT_KEYS)?;
    if let Some(s) = schedule {
        table(top, "ppo")?.insert("schedule".into(), s);
    }
    if algorithm == Some(Algorithm::Ppo) {
        top.remove("dppo");
    }
    Ok(())
}

/// Moves the runner's fields and each `(key, table)` of `keys` with a table name from the top of
/// `top` into their tables.
///
/// # Errors
/// A table's name given a value that is not a table.
pub(crate) fn move_into_tables(
    top: &mut toml::Table,
    keys: &[(&str, &str)],
) -> Result<(), ConfigError> {
    let runner = RUNNER_KEYS.map(|k| (k, "runner"));
    for (key, to) in runner.iter().chain(keys).filter(|(_, to)| !to.is_empty()) {
        if let Some(v) = top.remove(*key) {
            table(top, to)?.insert((*key).into(), v);
        }
    }
    Ok(())
}

/// `top[name]` as a table, made empty if absent.
///
/// # Errors
/// `top[name]` holds something else.
fn table<'a>(top: &'a mut toml::Table, name: &str) -> Result<&'a mut toml::Table, ConfigError> {
    top.entry(name)
        .or_insert_with(|| toml::Table::new().into())
        .as_table_mut()
        .ok_or_else(|| ConfigError(format!("{name} must be a table")))
}

/// `base` with the fields a TOML document names replaced (tables merge field by field), after
/// `nest` has rewritten the document (and, where it must, the base); unknown fields are errors.
/// Not validated.
///
/// # Errors
/// Parser errors and `nest`'s.
pub fn overlay_with<C: Serialize + serde::de::DeserializeOwned>(
    base: &C,
    text: &str,
    nest: impl FnOnce(&mut toml::Table, &mut toml::Value) -> Result<(), ConfigError>,
) -> Result<C, ConfigError> {
    let err = |e: &dyn std::fmt::Display| ConfigError(e.to_string());
    let mut value = toml::Value::try_from(base).map_err(|e| err(&e))?;
    let mut top: toml::Table = toml::from_str(text).map_err(|e| err(&e))?;
    nest(&mut top, &mut value)?;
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
                    assert_eq!((c.algorithm(), c.distortion()), (a, d));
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
        assert!(err("[runner]\nenvs = 10\n[ppo]\nminibatches = 4").contains("2 envs left over"));
        assert!(base.overlay("[runner]\nenvs = 12\n[ppo]\nminibatches = 4").is_ok());
        assert!(err("[runner]\nenvs = 65536\nsteps_per_env = 100").contains("exceeds 3932160"));
        let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
        assert!(
            err(&format!("[runner]\nthreads = {}", cores + 1)).contains("exceeds this machine's")
        );
        assert!(base.overlay(&format!("[runner]\nthreads = {cores}")).is_ok());
    }

    #[test]
    fn the_paper_profile_is_the_papers_table() {
        let n = TrainConfig::preset(
            Task::Navigation,
            Algorithm::Dppo,
            Distortion::Wang,
            Profile::Paper,
        );
        let (r, p, d) = (&n.runner, &n.ppo, n.dppo.as_ref().unwrap());
        assert_eq!((r.envs, r.steps_per_env, p.minibatches, p.epochs), (4096, 96, 128, 5));
        assert_eq!((p.clip, p.entropy_coef, p.value_loss_coef), (0.2, -1e-3, 0.9));
        assert_eq!((d.quantiles, d.sr_lambda, p.gamma, p.gae_lambda), (200, 0.95, 0.99, 0.95));
        assert_eq!(p.schedule, LrSchedule::Adaptive { desired_kl: 0.01 });
        let k = TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Wang, Profile::Paper);
        assert_eq!(
            (k.runner.steps_per_env, k.ppo.minibatches, k.ppo.clip, k.ppo.entropy_coef),
            (48, 256, 0.15, -5e-4)
        );
        assert_eq!(k.ppo.value_loss_coef, 0.7);
        assert_eq!((n.nav.beta.min, n.nav.beta.max), (-1.0, 1.0));
        let c = TrainConfig::preset(
            Task::Navigation,
            Algorithm::Dppo,
            Distortion::Cvar,
            Profile::Paper,
        );
        assert_eq!((c.nav.beta.min, c.nav.beta.max), (0.01, 1.0));
        let ppo = TrainConfig::preset(Task::Pick, Algorithm::Ppo, Distortion::Wang, Profile::Cpu);
        assert_eq!(
            (&ppo.dppo, ppo.distortion(), ppo.critic_outputs()),
            (&None, Distortion::Neutral, 1)
        );
    }

    #[test]
    fn bad_configs_are_named_errors() {
        assert!(TrainConfig::from_toml("[runner]\nenvs = 0").is_err());
        let e = TrainConfig::default().overlay("[ppo]\nlerning_rate = 1.0").unwrap_err();
        assert!(e.0.contains("lerning_rate"), "{e}");
        assert!(
            TrainConfig::from_toml("lerning_rate = 1.0").unwrap_err().0.contains("lerning_rate")
        );
        let e = TrainConfig::default().overlay("[dppo]\ndistortion = \"cvar\"").unwrap_err();
        assert!(e.0.contains("distortion"), "{e:?}");
        let e = TrainConfig::default().overlay("[ppo]\nschedule = \"cosine\"").unwrap_err();
        assert!(e.0.contains("cosine"), "{e:?}");
        let e =
            TrainConfig::default().overlay("[ppo.schedule.adaptive]\ndesired_kl = 0").unwrap_err();
        assert!(e.0.contains("desired_kl"), "{e:?}");
        let e = TrainConfig::default().overlay("[dppo]\nquantiles = 0").unwrap_err();
        assert!(e.0.contains("dppo.quantiles"), "{e:?}");
    }

    #[test]
    fn an_overlay_replaces_only_the_fields_it_names() {
        let base = TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Cvar, Profile::Cpu);
        let c = base.overlay("[runner]\nenvs = 8\n[pick]\nepisode_steps = 77\n").unwrap();
        assert_eq!((c.runner.envs, c.pick.episode_steps), (8, 77));
        assert_eq!(c.pick.levels, base.pick.levels);
        assert_eq!(c.runner.steps_per_env, base.runner.steps_per_env);
        assert_eq!(c.distortion(), Distortion::Cvar);
        assert!(base.overlay("[pick]\nnonsense = 1").is_err());
        let fixed = base.overlay("[ppo]\nschedule = \"fixed\"").unwrap();
        assert_eq!(fixed.ppo.schedule, LrSchedule::Fixed);
        let kl = fixed.overlay("[ppo.schedule.adaptive]\ndesired_kl = 0.02").unwrap();
        assert_eq!(kl.ppo.schedule, LrSchedule::Adaptive { desired_kl: 0.02 });
        // A `[dppo]` table does not turn PPO into DPPO (the algorithm is the preset's); a saved
        // DPPO config loads with its table, the missing fields the paper's.
        let ppo =
            TrainConfig::preset(Task::Pick, Algorithm::Ppo, Distortion::Neutral, Profile::Cpu);
        assert!(
            ppo.overlay("[dppo]\nquantiles = 64").unwrap_err().0.contains("this config is PPO")
        );
        let mut saved = ppo.clone();
        saved.dppo =
            Some(DppoConfig { distortion: Distortion::Neutral, quantiles: 64, sr_lambda: 0.95 });
        let text = saved.to_toml().unwrap().replace("sr_lambda = 0.95\n", "");
        assert_eq!(TrainConfig::from_toml(&text).unwrap(), saved);
    }

    /// Every field in the flat layout, as a run saved it before the tables.
    const FLAT_DPPO: &str = r#"
task = "pick"
algorithm = "dppo"
distortion = "neutral"
profile = "cpu"
seed = 2
envs = 256
steps_per_env = 48
random_episode_start = true
iterations = 617
epochs = 5
minibatches = 4
shuffle_minibatches = true
learning_rate = 0.001
schedule = "adaptive"
desired_kl = 0.02
gamma = 0.99
gae_lambda = 0.95
clip = 0.15
entropy_coef = -0.0005
value_loss_coef = 0.7
max_grad_norm = 1.0
quantiles = 200
sr_lambda = 0.9
init_noise_std = 1.0
log_std_bounds = [-20.0, 4.0]
critic_hidden = [256, 256, 256]
critic_beta = true
fused_encoder = true
fused_critic = false
normaliser_until = 100000000
threads = 1
checkpoint_every = 10

[nav.beta]
distortion = "neutral"
min = 0.0
max = 0.0
[pick]
obj_goal_requires_grasp = true
[pick.beta]
distortion = "neutral"
min = 0.0
max = 0.0
"#;

    #[test]
    fn the_flat_layout_loads_into_the_tables() {
        let c = TrainConfig::from_toml(FLAT_DPPO).unwrap();
        let mut want =
            TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Neutral, Profile::Cpu);
        want.seed = 2;
        want.runner.iterations = 617;
        want.runner.threads = 1;
        want.ppo.schedule = LrSchedule::Adaptive { desired_kl: 0.02 };
        want.dppo.as_mut().unwrap().sr_lambda = 0.9;
        want.model.critic_beta = true;
        want.model.fused_critic = false;
        want.pick.obj_goal_requires_grasp = true;
        assert_eq!(c, want);
        // Saved again, it is in the tables and loads to itself.
        let saved = c.to_toml().unwrap();
        let top = saved.split("\n[").next().unwrap();
        assert!(saved.contains("[runner]") && !top.contains("envs"), "{saved}");
        assert_eq!(TrainConfig::from_toml(&saved).unwrap(), c);
        // PPO in the flat layout: no `dppo` table, whatever DPPO keys it carries.
        let ppo = FLAT_DPPO
            .replace("algorithm = \"dppo\"", "algorithm = \"ppo\"")
            .replace("schedule = \"adaptive\"", "schedule = \"fixed\"");
        let p = TrainConfig::from_toml(&ppo).unwrap();
        assert_eq!((p.algorithm(), &p.ppo.schedule), (Algorithm::Ppo, &LrSchedule::Fixed));
        // Flat overlays (a run config file of before) land where the tables would put them.
        let base = TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Wang, Profile::Cpu);
        assert_eq!(
            base.overlay("threads = 1\nepochs = 3\ncritic_beta = true").unwrap(),
            base.overlay("[runner]\nthreads = 1\n[ppo]\nepochs = 3\n[model]\ncritic_beta = true")
                .unwrap()
        );
        assert!(base.overlay("algorithm = \"sac\"").unwrap_err().0.contains("sac"));
        // As the flat layout read them: PPO refuses a distortion and ignores the other DPPO
        // keys; `algorithm = "dppo"` on PPO keeps PPO's neutral distortion; a target KL alone
        // leaves a fixed schedule fixed; a table's name with another value is an error.
        let ppo =
            TrainConfig::preset(Task::Pick, Algorithm::Ppo, Distortion::Neutral, Profile::Cpu);
        assert!(ppo.overlay("distortion = \"wang\"").unwrap_err().0.contains("PPO has no"));
        assert!(ppo.overlay("algorithm = \"ppo\"\ndistortion = \"cvar\"").is_err());
        assert_eq!(ppo.overlay("quantiles = 64\nsr_lambda = 0.5").unwrap(), ppo);
        let d = ppo.overlay("algorithm = \"dppo\"").unwrap();
        assert_eq!((d.algorithm(), d.distortion()), (Algorithm::Dppo, Distortion::Neutral));
        let mixed = d.overlay("threads = 1\n[dppo]\nquantiles = 8").unwrap();
        assert_eq!((mixed.runner.threads, mixed.critic_outputs()), (1, 8));
        let fixed = base.overlay("[ppo]\nschedule = \"fixed\"").unwrap();
        assert_eq!(fixed.overlay("desired_kl = 0.05").unwrap().ppo.schedule, LrSchedule::Fixed);
        assert!(base.overlay("desired_kl = -1").unwrap_err().0.contains("desired_kl"));
        assert!(base.overlay("envs = 8\nrunner = 5").unwrap_err().0.contains("runner must be"));
    }

    /// The configs of the recorded runs (`weights/runs/*/config.toml`, most in the flat layout)
    /// load, and the shipped `ramm train --config` files parse as overlays.
    #[test]
    fn the_recorded_runs_and_shipped_configs_load() {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut runs = 0;
        for e in std::fs::read_dir(root.join("weights/runs")).unwrap() {
            let p = e.unwrap().path().join("config.toml");
            let Ok(text) = std::fs::read_to_string(&p) else { continue };
            if text.contains("phase_a_iterations") || text.contains("[dagger]") {
                continue; // a distillation run's
            }
            // Threads as saved may exceed this machine's cores.
            let text = text.replace("threads = 2", "threads = 0");
            let c =
                TrainConfig::from_toml(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            assert_eq!(TrainConfig::from_toml(&c.to_toml().unwrap()).unwrap(), c);
            runs += 1;
        }
        assert!(runs >= 8, "{runs} recorded training runs");
        for e in std::fs::read_dir(root.join("sim-host/configs")).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap();
            if !text.starts_with("# ramm train --config") {
                continue; // an evaluation's or a distillation's
            }
            TrainConfig::preset(Task::Pick, Algorithm::Dppo, Distortion::Wang, Profile::Cpu)
                .overlay(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        }
    }
}
