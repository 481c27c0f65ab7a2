//! `ramm train`: the training loop of one run, its log, checkpoints and resume.
//!
//! A run lives in one directory:
//! - `config.toml` — the resolved config (a resumed run reads it back);
//! - `log.csv` — one row per iteration (see [`super::log::Row`]), `curves.png` — the curves;
//! - `checkpoint.ckpt` — written every `checkpoint_every` iterations and at the end, atomically
//!   (temp file + rename), so a run killed at any moment resumes from its last checkpoint;
//! - `<arch>.rmw` + `<arch>.json` — the exported teacher at the end.
//!
//! The checkpoint ([`super::checkpoint`]) holds every variable, the Adam moments and the run
//! state (iteration, learning rate, normalisers, curriculum levels, wall time).
//!
//! On resume the envs start fresh episodes (their mid-episode state is not saved) at the
//! restored curriculum levels; their seed is derived from the resumed iteration.

use super::checkpoint;
use super::config::{RunnerConfig, TrainConfig, distortion_name};
use super::export::{self, Origin};
use super::log::{self, Row};
use super::normaliser::Normaliser;
use super::ppo::Learner;
use anyhow::{Context, Result, ensure};
use ramm_core::arch::PolicySpec;
use ramm_core::obs::{Role, Task};
use ramm_core::weights::RiskInfo;
use ramm_sim::env::nav::NavTask;
use ramm_sim::env::pick::task::PickTask;
use ramm_sim::env::vec_env::{Env, Groups, VecEnv};
use serde::{Deserialize, Serialize};
use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};
use tch::Tensor;

/// File names inside a run directory.
pub const CONFIG: &str = "config.toml";
/// The checkpoint's file name.
pub const CHECKPOINT: &str = "checkpoint.ckpt";
/// The log's file name.
pub const LOG: &str = "log.csv";

/// How to run: the run control of training and distillation alike.
#[derive(Clone, Debug)]
pub struct Options {
    /// The run directory.
    pub dir: PathBuf,
    /// Continue the run in `dir` from its checkpoint.
    pub resume: bool,
    /// Stop after this much wall time (checkpoint and export happen at the stop).
    pub time_limit: Option<Duration>,
    /// Print nothing but errors.
    pub quiet: bool,
    /// On resume: the run's new length, replacing the saved config's `iterations` (and saved
    /// into its `config.toml`); a fresh run takes its length from the config.
    pub iterations: Option<u32>,
    /// The source commit of the program running it, written into the weights' provenance.
    pub commit: String,
}

/// The scalar state of a run, saved in every checkpoint.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct RunState {
    iteration: u32,
    lr: f64,
    adam_steps: i64,
    wall_s: f64,
    samples: u64,
    actor_norm: Normaliser,
    critic_norm: Normaliser,
    levels: Vec<u32>,
}

/// libtorch's and rayon's global pool to `runner.threads` (0 leaves both at all cores):
/// training and distillation alike.
pub fn set_threads(runner: &RunnerConfig) {
    if runner.threads > 0 {
        tch::set_num_threads(runner.threads as i32);
        let _ = rayon::ThreadPoolBuilder::new().num_threads(runner.threads).build_global();
    }
}

/// The teacher spec of a config.
pub fn teacher_spec(cfg: &TrainConfig) -> PolicySpec {
    PolicySpec::new(cfg.task, Role::Teacher, cfg.model.profile)
}

/// What a finished (or stopped) run reports.
#[derive(Clone, Debug)]
pub struct Summary {
    /// Iterations completed.
    pub iterations: u32,
    /// The last row of the log.
    pub last: Option<Row>,
    /// The exported blob.
    pub blob: PathBuf,
    /// The checkpoint's iteration a resumed run continued from.
    pub resumed_from: Option<u32>,
}

/// Trains `cfg` (ignored on resume, where the run's saved config is used) per `opts`.
///
/// # Errors
/// Configuration, I/O and checkpoint errors.
pub fn train(cfg: TrainConfig, opts: &Options) -> Result<Summary> {
    let cfg = if opts.resume {
        let p = opts.dir.join(CONFIG);
        let text = ramm_host::input::read_to_string(&p, ramm_host::input::Kind::Config)
            .context("resume")?;
        let mut cfg = TrainConfig::from_toml(&text).with_context(|| p.display().to_string())?;
        if let Some(n) = opts.iterations.filter(|&n| n != cfg.runner.iterations) {
            cfg.runner.iterations = n;
            let text = cfg.to_toml()?;
            ramm_host::atomic::write(&p, text.as_bytes())?;
        }
        cfg
    } else {
        cfg.validate().context("config")?;
        cfg
    };
    if !opts.quiet {
        // The config that runs: on resume the saved one, whatever the command line said.
        eprintln!("ramm train: {} → {}", describe(&cfg), opts.dir.display());
    }
    set_threads(&cfg.runner);
    match cfg.task {
        Task::Navigation => {
            let tasks = NavTask::many(&cfg.nav, cfg.runner.envs);
            run(cfg, tasks, opts)
        }
        Task::Pick => {
            let tasks = PickTask::many(&cfg.pick, cfg.runner.envs);
            run(cfg, tasks, opts)
        }
    }
}

fn env_seed(cfg: &TrainConfig, iteration: u32) -> u64 {
    cfg.seed.wrapping_add(u64::from(iteration).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

fn run<T: Env>(cfg: TrainConfig, tasks: Vec<T>, opts: &Options) -> Result<Summary> {
    std::fs::create_dir_all(&opts.dir).with_context(|| opts.dir.display().to_string())?;
    let spec = teacher_spec(&cfg);
    let start_iter = if opts.resume { peek_iteration(&opts.dir.join(CHECKPOINT))? } else { 0 };
    let env = VecEnv::new(tasks, env_seed(&cfg, start_iter), Groups::TEACHER);
    let mut learner = Learner::new(cfg.clone(), spec, env);
    let (mut wall0, mut samples) = (0.0, 0u64);
    if opts.resume {
        let st = load(&mut learner, &opts.dir.join(CHECKPOINT))?;
        wall0 = st.wall_s;
        samples = st.samples;
        log::truncate(&opts.dir.join(LOG), st.iteration)?;
    } else {
        ensure!(
            !opts.dir.join(CHECKPOINT).exists(),
            "{} already holds a run; pass --resume to continue it or choose another --out",
            opts.dir.display()
        );
        ramm_host::atomic::write(opts.dir.join(CONFIG), cfg.to_toml()?)?;
        log::create(&opts.dir.join(LOG))?;
    }
    if cfg.runner.random_episode_start {
        learner.env.stagger_episodes();
    }
    let commit = opts.commit.clone();
    let t0 = Instant::now();
    let tty = std::io::stderr().is_terminal();
    let per_iter = (cfg.runner.envs * cfg.runner.steps_per_env) as u64;
    let mut last = None;
    while learner.iteration < cfg.runner.iterations {
        if opts.time_limit.is_some_and(|l| t0.elapsed() >= l) {
            break;
        }
        let it0 = Instant::now();
        let s = learner.iterate();
        samples += per_iter;
        let dt = it0.elapsed().as_secs_f64();
        let row = Row::new(
            learner.iteration,
            wall0 + t0.elapsed().as_secs_f64(),
            samples,
            dt,
            per_iter,
            &s,
            &learner.episodes,
            &learner.env.levels(),
            level_top(&cfg),
        );
        log::append(&opts.dir.join(LOG), &row)?;
        if !opts.quiet {
            progress(
                &row,
                cfg.runner.iterations,
                t0.elapsed().as_secs_f64() / f64::from(learner.iteration - start_iter),
                tty,
            );
        }
        last = Some(row);
        if learner.iteration.is_multiple_of(cfg.runner.checkpoint_every) {
            save(
                &learner,
                &opts.dir.join(CHECKPOINT),
                wall0 + t0.elapsed().as_secs_f64(),
                samples,
            )?;
        }
    }
    save(&learner, &opts.dir.join(CHECKPOINT), wall0 + t0.elapsed().as_secs_f64(), samples)?;
    if tty && !opts.quiet {
        eprintln!();
    }
    log::plot(&opts.dir.join(LOG), &opts.dir.join("curves.png"))?;
    let (lo, hi) = cfg.distortion().training_range();
    let origin = Origin {
        source: "ramm train",
        run: format!("{}-seed{}", cfg.run_name(), cfg.seed),
        commit,
        config: CONFIG.into(),
        samples: learner.actor_norm.count,
        // The schedule point the last iteration collected its rollout at.
        reward_env_steps: u64::from(learner.iteration.saturating_sub(1)) * per_iter,
        risk: RiskInfo { distortion: cfg.distortion(), beta_min: lo, beta_max: hi },
        camera: None,
    };
    let blob = export::write(&learner.vs.variables(), "actor", &spec, &origin, &opts.dir)?;
    Ok(Summary {
        iterations: learner.iteration,
        last,
        blob,
        resumed_from: opts.resume.then_some(start_iter),
    })
}

fn level_top(cfg: &TrainConfig) -> u32 {
    ramm_sim::env::levels(cfg.task, &cfg.nav, &cfg.pick) - 1
}

fn progress(r: &Row, total: u32, secs_per_iter: f64, tty: bool) {
    let left = f64::from(total.saturating_sub(r.iteration)) * secs_per_iter;
    let width = 24usize;
    let done = (width as f64 * f64::from(r.iteration) / f64::from(total.max(1))).round() as usize;
    let bar: String = (0..width).map(|i| if i < done { '#' } else { '-' }).collect();
    let line = format!(
        "[{bar}] {}/{total} ETA {:>4.0}s  ret {:>7.3}  succ {:>5.1}%  top-lvl succ {:>5.1}%  lvl {:>4.2}  kl {:.4}  lr {:.1e}  {:.0} samples/s",
        r.iteration,
        left,
        r.mean_return,
        100.0 * r.success_rate,
        100.0 * r.top_success_rate,
        r.mean_level,
        r.kl,
        r.lr,
        r.samples_per_s
    );
    let mut e = std::io::stderr();
    let _ = if tty { write!(e, "\r{line}") } else { writeln!(e, "{line}") };
    let _ = e.flush();
}

/// Writes `l`'s checkpoint to `path`: every variable, the Adam moments and step count, the
/// learning rate, the normalisers, the curriculum levels and the iteration (`wall_s` and
/// `samples` are the run's totals so far).
///
/// # Errors
/// Serialisation or I/O.
pub fn save<T: Env>(l: &Learner<T>, path: &Path, wall_s: f64, samples: u64) -> Result<()> {
    let st = RunState {
        iteration: l.iteration,
        lr: l.adam.lr,
        adam_steps: l.adam.steps,
        wall_s,
        samples,
        actor_norm: l.actor_norm.clone(),
        critic_norm: l.critic_norm.clone(),
        levels: l.env.levels(),
    };
    let mut named: Vec<(String, Tensor)> = l.vs.variables().into_iter().collect();
    named.extend(l.adam.state());
    checkpoint::write(path, named, &st)
}

fn peek_iteration(path: &Path) -> Result<u32> {
    Ok(checkpoint::read::<RunState>(path)?.1.iteration)
}

/// Restores into `l` everything [`save`] wrote to `path`.
///
/// # Errors
/// A missing, corrupt or mismatched checkpoint (other variables, shapes or env count).
pub fn load<T: Env>(l: &mut Learner<T>, path: &Path) -> Result<RunState> {
    let (map, st) = checkpoint::read::<RunState>(path)?;
    checkpoint::restore(&l.vs, &map, path)?;
    l.adam.load_state(&map, st.adam_steps)?;
    l.adam.lr = st.lr;
    l.iteration = st.iteration;
    l.actor_norm = st.actor_norm.clone();
    l.critic_norm = st.critic_norm.clone();
    l.actor.norm.set(&l.actor_norm);
    l.critic.norm.set(&l.critic_norm);
    ensure!(
        st.levels.len() == l.env.len(),
        "checkpoint has {} envs, the config {}",
        st.levels.len(),
        l.env.len()
    );
    l.env.restore_levels(&st.levels);
    Ok(st)
}

/// The critic of the run in `dir`, from its saved config and checkpoint, with its state
/// normaliser (for inspecting what it predicts).
///
/// # Errors
/// A missing or corrupt config or checkpoint.
pub fn load_critic(dir: &Path) -> Result<(TrainConfig, tch::nn::VarStore, super::model::Critic)> {
    let p = dir.join(CONFIG);
    let text = ramm_host::input::read_to_string(&p, ramm_host::input::Kind::Config)?;
    let cfg = TrainConfig::from_toml(&text).with_context(|| p.display().to_string())?;
    let spec = teacher_spec(&cfg);
    let critic_len = match cfg.task {
        Task::Navigation => ramm_core::obs::nav::CRITIC_LEN,
        Task::Pick => ramm_core::obs::pick::CRITIC_LEN,
    };
    let vs = tch::nn::VarStore::new(tch::Device::Cpu);
    let mut critic = super::model::Critic::new(
        &(vs.root() / "critic"),
        critic_len,
        &super::ppo::teacher_encoder(&spec),
        cfg.model.critic_hidden,
        cfg.critic_outputs(),
        cfg.model.critic_beta,
    );
    let path = dir.join(CHECKPOINT);
    let (map, st) = checkpoint::read::<RunState>(&path)?;
    checkpoint::restore(&vs, &map, &path)?;
    critic.norm.set(&st.critic_norm);
    Ok((cfg, vs, critic))
}

/// The distortion's name (for messages).
pub fn describe(cfg: &TrainConfig) -> String {
    format!(
        "{} ({}, {} envs × {} steps, {:?} profile)",
        cfg.run_name(),
        distortion_name(cfg.distortion()),
        cfg.runner.envs,
        cfg.runner.steps_per_env,
        cfg.model.profile
    )
}
