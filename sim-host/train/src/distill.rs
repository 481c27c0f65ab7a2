//! DAgger distillation of a teacher into the depth student (docs/reference/rl-spec.md §3).
//!
//! - **Student** = a new depth encoder + the teacher's LSTM and MLP, initialised from the
//!   teacher: the LSTM input weights of the shared inputs (encoder features and the student's
//!   proprio, which is the teacher's minus its privileged tail) are copied, the privileged
//!   columns dropped; the normaliser is the teacher's (frozen).
//! - **Phase A** (`phase_a_iterations`): the env is stepped with the teacher's actions and
//!   only the depth encoder learns (the LSTM and MLP get no gradient).
//! - **Phase B**: everything learns and the env is stepped with the student's actions (DAgger):
//!   its mean plus Gaussian noise of `student_noise_std` (rsl_rl's student samples too).
//! - **Loss**: L2 between the student's and the teacher's deterministic actions (same β, the
//!   env's), the teacher's clipped to `[−1, 1]` as post-processing clips it; each rollout is
//!   replayed in time order from the student's state at its start, with an optimiser step every
//!   `gradient_length` steps (truncated BPTT), the last, shorter chunk included.
//! - Curriculum from the top level (the curriculum's rule from there), episodes staggered over
//!   their phase, domain randomisation and depth noise as in training.

use super::adam::Adam;
use super::checkpoint;
use super::config::RunnerConfig;
use super::export::{self, Origin};
use super::log;
use super::model::{self, Actor, Hidden, reset_done};
use super::ppo::{rows, to_vec};
use anyhow::{Context, Result, bail, ensure};
use ramm_core::action::sanitise;
use ramm_core::arch::PolicySpec;
use ramm_core::arch::Profile;
use ramm_core::obs::{Role, Task};
use ramm_core::weights::{Blob, Manifest};
use ramm_host::policy_file::PolicyFile;
use ramm_sim::env::config::{BetaSampling, ConfigError, NavConfig};
use ramm_sim::env::nav::NavTask;
use ramm_sim::env::pick::config::PickConfig;
use ramm_sim::env::pick::task::PickTask;
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, Groups, VecEnv};
use serde::{Deserialize, Serialize};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::time::Instant;
use tch::nn::{self, LSTMState};
use tch::{Kind, Tensor};

/// Seed offset of the student's action noise.
const NOISE_STREAM: u64 = 0x4e4f_4953;

/// Distillation settings: the run ([`RunnerConfig`], as training's), the DAgger update
/// ([`DaggerConfig`]) and the env configs. Configs in the flat layout of before the tables
/// (every key at the top) still load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DistillConfig {
    /// Task.
    pub task: Task,
    /// Network sizes (the teacher's).
    pub profile: Profile,
    /// Seed.
    pub seed: u64,
    /// The run: envs (the paper: 256), rollout, length, threads, checkpoints.
    pub runner: RunnerConfig,
    /// The DAgger update.
    pub dagger: DaggerConfig,
    /// Navigation env config (β sampling comes from the teacher's manifest).
    pub nav: NavConfig,
    /// Pick env config.
    pub pick: PickConfig,
}

/// The DAgger update: its two phases, the student's action noise and the optimiser.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DaggerConfig {
    /// Iterations of phase A (teacher acts, only the encoder learns; the paper: 600).
    pub phase_a_iterations: u32,
    /// Standard deviation of the Gaussian noise on the student's actions when it acts (phase
    /// B; rsl_rl's student samples with its `init_noise_std`, 0.1 in its distillation configs;
    /// 0: the mean).
    pub student_noise_std: f32,
    /// Truncated-BPTT length (rsl_rl: 15).
    pub gradient_length: usize,
    /// Replays of each rollout.
    pub epochs: usize,
    /// Adam learning rate (rsl_rl: 1e-3).
    pub learning_rate: f64,
    /// Global gradient-norm clip (0: none, rsl_rl's default).
    pub max_grad_norm: f64,
}

impl Default for DistillConfig {
    fn default() -> Self {
        Self {
            task: Task::Navigation,
            profile: Profile::Cpu,
            seed: 1,
            runner: RunnerConfig {
                envs: 64,
                steps_per_env: 96,
                iterations: 300,
                random_episode_start: true,
                threads: 0,
                checkpoint_every: 10,
            },
            dagger: DaggerConfig {
                phase_a_iterations: 100,
                student_noise_std: 0.1,
                gradient_length: 15,
                epochs: 1,
                learning_rate: 1e-3,
                max_grad_norm: 0.0,
            },
            nav: NavConfig::default(),
            pick: PickConfig::default(),
        }
    }
}

/// The flat layout's keys besides the runner's and their table (see
/// [`super::config::nest_flat_keys`]).
const DISTILL_FLAT_KEYS: &[(&str, &str)] = &[
    ("phase_a_iterations", "dagger"),
    ("student_noise_std", "dagger"),
    ("gradient_length", "dagger"),
    ("epochs", "dagger"),
    ("learning_rate", "dagger"),
    ("max_grad_norm", "dagger"),
];

impl DistillConfig {
    /// This config with the fields of a TOML document replaced (the flat layout's keys moved
    /// into their tables first), validated.
    ///
    /// # Errors
    /// Parser or validation errors.
    pub fn overlay(&self, text: &str) -> Result<Self, ConfigError> {
        let c = super::config::overlay_with(self, text, |top, _| {
            super::config::move_into_tables(top, DISTILL_FLAT_KEYS)
        })?;
        c.validate()?;
        Ok(c)
    }

    /// Checks ranges.
    ///
    /// # Errors
    /// [`ConfigError`] naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        self.runner.validate()?;
        let d = &self.dagger;
        if d.epochs == 0 || d.gradient_length == 0 {
            return Err(ConfigError("dagger.epochs and dagger.gradient_length must be > 0".into()));
        }
        if !(d.learning_rate.is_finite() && d.learning_rate > 0.0 && d.max_grad_norm >= 0.0) {
            return Err(ConfigError(
                "dagger.learning_rate must be > 0 and dagger.max_grad_norm ≥ 0".into(),
            ));
        }
        if !(d.student_noise_std.is_finite() && d.student_noise_std >= 0.0) {
            return Err(ConfigError("dagger.student_noise_std must be finite and ≥ 0".into()));
        }
        self.nav.validate()?;
        self.pick.validate()
    }

    fn specs(&self) -> (PolicySpec, PolicySpec) {
        let p = self.profile;
        (PolicySpec::new(self.task, Role::Teacher, p), PolicySpec::new(self.task, Role::Student, p))
    }
}

/// The scalar state of a distillation run (in its checkpoint).
#[derive(Clone, Debug, Serialize, Deserialize)]
struct State {
    iteration: u32,
    adam_steps: i64,
    wall_s: f64,
    samples: u64,
    levels: Vec<u32>,
}

/// Teacher and student, their optimiser and env.
pub struct Distiller<T: Env> {
    /// Settings.
    pub cfg: DistillConfig,
    /// Teacher variables (`teacher.…`), never trained.
    pub teacher_vs: nn::VarStore,
    /// Student variables (`student.…`).
    pub vs: nn::VarStore,
    teacher: Actor,
    /// The student.
    pub student: Actor,
    head: Adam,
    encoder: Adam,
    /// The envs (teacher-actor and student groups).
    pub env: VecEnv<T>,
    t_hidden: Hidden,
    s_hidden: Hidden,
    /// Completed iterations.
    pub iteration: u32,
}

impl<T: Env> std::fmt::Debug for Distiller<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Distiller").field("iteration", &self.iteration).finish()
    }
}

/// One recorded rollout: student observations, teacher labels, dones, the student's state at
/// its start.
#[derive(Debug)]
pub struct Rollout {
    obs: Vec<f32>,
    labels: Vec<f32>,
    dones: Vec<bool>,
    start: Hidden,
    /// Episodes that ended during it.
    pub episodes: Vec<ramm_sim::env::vec_env::EpisodeInfo>,
    sim_s: f64,
}

impl Rollout {
    /// The student observations, `T × E × student` (time-major).
    pub fn obs(&self) -> &[f32] {
        &self.obs
    }
    /// The teacher's labels, `T × E × actions`.
    pub fn labels(&self) -> &[f32] {
        &self.labels
    }
}

/// Metrics of one distillation iteration.
#[derive(Clone, Copy, Debug, Default)]
pub struct DistillStats {
    /// Mean L2 action loss over the replay.
    pub loss: f64,
    /// Phase (A or B) as 0 / 1.
    pub phase_b: bool,
    /// Seconds stepping the simulator.
    pub sim_s: f64,
    /// Seconds of the whole iteration.
    pub iter_s: f64,
    /// Optimiser steps (truncated-BPTT chunks) taken.
    pub chunks: usize,
}

impl<T: Env> Distiller<T> {
    /// A distiller of the teacher `blob` into a fresh student over `env`.
    ///
    /// # Errors
    /// A teacher blob of another architecture.
    pub fn new(cfg: DistillConfig, blob: &Blob<'_>, env: VecEnv<T>) -> Result<Self> {
        let (tspec, sspec) = cfg.specs();
        let (teacher_vs, mut teacher, vs, student) = model::seeded(cfg.seed, || {
            let teacher_vs = nn::VarStore::new(tch::Device::Cpu);
            let teacher = Actor::new(&(teacher_vs.root() / "teacher"), tspec, 1.0, [-20.0, 4.0]);
            let vs = nn::VarStore::new(tch::Device::Cpu);
            let student = Actor::new(&(vs.root() / "student"), sspec, 1.0, [-20.0, 4.0]);
            (teacher_vs, teacher, vs, student)
        });
        export::load_blob(&teacher_vs.variables(), "teacher", &tspec, blob)?;
        // The teacher only labels (no gradients): its scan convolutions in Rust, the core's
        // operations, so the labels' features are the exported teacher's bits.
        teacher.fuse_encoder();
        init_student_from_teacher(&teacher_vs, &vs, &tspec, &sspec)?;
        let mut head = Vec::new();
        let mut encoder = Vec::new();
        let enc = Actor::encoder_prefix("student");
        let mut vars: Vec<(String, Tensor)> = vs
            .variables()
            .into_iter()
            .filter(|(n, t)| t.requires_grad() && !n.ends_with("log_std"))
            .collect();
        vars.sort_by(|a, b| a.0.cmp(&b.0));
        for (n, t) in vars {
            if n.starts_with(&enc) { encoder.push((n, t)) } else { head.push((n, t)) }
        }
        let e = env.len() as i64;
        Ok(Self {
            t_hidden: teacher.zero_state(e),
            s_hidden: student.zero_state(e),
            head: Adam::new(head, cfg.dagger.learning_rate),
            encoder: Adam::new(encoder, cfg.dagger.learning_rate),
            cfg,
            teacher_vs,
            vs,
            teacher,
            student,
            env,
            iteration: 0,
        })
    }

    /// Phase B from this iteration on?
    pub fn phase_b(&self) -> bool {
        self.iteration >= self.cfg.dagger.phase_a_iterations
    }

    /// One iteration: collect a rollout (teacher labels every step), then replay it with
    /// truncated BPTT.
    pub fn iterate(&mut self) -> (DistillStats, Vec<ramm_sim::env::vec_env::EpisodeInfo>) {
        let t0 = Instant::now();
        let phase_b = self.phase_b();
        let ro = self.collect(phase_b);
        let (loss, chunks) = self.replay(&ro, phase_b, true);
        self.iteration += 1;
        let stats = DistillStats {
            loss,
            phase_b,
            sim_s: ro.sim_s,
            iter_s: t0.elapsed().as_secs_f64(),
            chunks,
        };
        (stats, ro.episodes)
    }

    /// Steps the envs for one rollout (with the student's actions if `student_acts`, else the
    /// teacher's), labelling every step with the teacher's deterministic action clipped to what
    /// post-processing keeps of it ([`sanitise`]). The student acts with its mean plus Gaussian
    /// noise of `student_noise_std`, drawn from a stream of its own per iteration and step.
    pub fn collect(&mut self, student_acts: bool) -> Rollout {
        let (t_len, e) = (self.cfg.runner.steps_per_env, self.env.len());
        let dims = self.env.dims();
        let LSTMState((h, c)) = &self.s_hidden;
        let mut ro = Rollout {
            obs: Vec::with_capacity(t_len * e * dims.student),
            labels: Vec::with_capacity(t_len * e * self.student.spec.actions),
            dones: Vec::with_capacity(t_len * e),
            start: LSTMState((h.detach().copy(), c.detach().copy())),
            episodes: Vec::new(),
            sim_s: 0.0,
        };
        let sigma = self.cfg.dagger.student_noise_std;
        tch::no_grad(|| {
            for k in 0..t_len {
                let (ta, tnext) =
                    self.teacher.step(&rows(self.env.actor_obs(), dims.actor), &self.t_hidden);
                let so = rows(self.env.student_obs(), dims.student);
                let (sa, snext) = self.student.step(&so, &self.s_hidden);
                ro.obs.extend_from_slice(self.env.student_obs());
                let teacher_actions: Vec<f32> = to_vec(&ta).into_iter().map(sanitise).collect();
                ro.labels.extend_from_slice(&teacher_actions);
                let act = if student_acts {
                    let mut a = to_vec(&sa);
                    if sigma > 0.0 {
                        let mut rng = Rng::for_episode(
                            self.cfg.seed ^ NOISE_STREAM,
                            u64::from(self.iteration),
                            k as u64,
                        );
                        a.iter_mut().for_each(|x| *x += sigma * rng.gaussian());
                    }
                    a
                } else {
                    teacher_actions
                };
                let s0 = Instant::now();
                self.env.step(&act);
                ro.sim_s += s0.elapsed().as_secs_f64();
                let d = self.env.dones();
                self.t_hidden = reset_done(tnext, &d);
                self.s_hidden = reset_done(snext, &d);
                ro.dones.extend_from_slice(&d);
                ro.episodes.extend(self.env.finished().copied());
            }
        });
        ro
    }

    /// Replays `ro` with learning (phase B: the whole student, else the encoder only); returns
    /// the mean loss and the optimiser steps taken.
    pub fn train_on(&mut self, ro: &Rollout, phase_b: bool) -> (f64, usize) {
        self.replay(ro, phase_b, true)
    }

    /// The student's mean imitation loss on a recorded rollout, without learning.
    pub fn loss(&mut self, ro: &Rollout) -> f64 {
        self.replay(ro, false, false).0
    }

    fn replay(&mut self, ro: &Rollout, phase_b: bool, learn: bool) -> (f64, usize) {
        let (obs, labels, dones, start) = (&ro.obs, &ro.labels, &ro.dones, &ro.start);
        let (t_len, e) = (self.cfg.runner.steps_per_env, self.env.len());
        let d = self.env.dims().student;
        let a = self.student.spec.actions;
        let obs = rows(obs, d).view([t_len as i64, e as i64, d as i64]);
        let labels = rows(labels, a).view([t_len as i64, e as i64, a as i64]);
        let (mut total, mut chunks) = (0.0, 0usize);
        let _guard = (!learn).then(tch::no_grad_guard);
        let epochs = if learn { self.cfg.dagger.epochs } else { 1 };
        for _ in 0..epochs {
            let LSTMState((h, c)) = &start;
            let mut state = LSTMState((h.shallow_clone(), c.shallow_clone()));
            let mut t = 0;
            while t < t_len {
                let len = self.cfg.dagger.gradient_length.min(t_len - t);
                let x = self.student.lstm_input(
                    &obs.narrow(0, t as i64, len as i64).reshape([(len * e) as i64, d as i64]),
                );
                let x = x.view([len as i64, e as i64, -1]);
                let mut losses = Vec::with_capacity(len);
                for l in 0..len {
                    let (mu, next) = self.student.step_inputs(&x.get(l as i64), &state);
                    losses.push((mu - labels.get((t + l) as i64)).square().mean(Kind::Float));
                    let k = t + l;
                    state = reset_done(next, &dones[k * e..(k + 1) * e]);
                }
                let loss = Tensor::stack(&losses, 0).mean(Kind::Float);
                if learn {
                    self.learn(&loss, phase_b);
                }
                total += loss.double_value(&[]);
                chunks += 1;
                let LSTMState((h, c)) = state;
                state = LSTMState((h.detach(), c.detach()));
                t += len;
            }
        }
        (total / chunks.max(1) as f64, chunks)
    }

    /// One optimiser step on `loss`: the encoder always, the head in phase B.
    fn learn(&mut self, loss: &Tensor, phase_b: bool) {
        self.head.zero_grad();
        self.encoder.zero_grad();
        loss.backward();
        if self.cfg.dagger.max_grad_norm > 0.0 {
            self.encoder.clip_grad_norm(self.cfg.dagger.max_grad_norm);
            if phase_b {
                self.head.clip_grad_norm(self.cfg.dagger.max_grad_norm);
            }
        }
        self.encoder.step();
        if phase_b {
            self.head.step();
        }
    }
}

/// Copies the teacher's LSTM (shared input columns), MLP and normaliser (shared entries) into
/// the student; the student's encoder keeps its fresh initialisation.
///
/// # Errors
/// A variable missing.
pub fn init_student_from_teacher(
    teacher: &nn::VarStore,
    student: &nn::VarStore,
    tspec: &PolicySpec,
    sspec: &PolicySpec,
) -> Result<()> {
    let tv = teacher.variables();
    let sv = student.variables();
    let get = |m: &std::collections::HashMap<String, Tensor>, k: &str| {
        m.get(k).map(Tensor::shallow_clone).with_context(|| format!("no variable {k}"))
    };
    ensure!(
        tspec.encoder.out == sspec.encoder.out && tspec.hidden == sspec.hidden,
        "teacher and student disagree on widths"
    );
    let (table, n) = sspec.tensors();
    tch::no_grad(|| -> Result<()> {
        for desc in table.iter().take(n) {
            if desc.name.starts_with("encoder.") {
                continue;
            }
            let src = get(&tv, &super::model::var_name("teacher", desc.name))?;
            let mut dst = get(&sv, &super::model::var_name("student", desc.name))?;
            let src = match desc.name {
                "lstm.weight_ih" => src.narrow(1, 0, sspec.lstm_input() as i64),
                "obs_norm.mean" | "obs_norm.std" => src.narrow(0, 0, sspec.proprio as i64),
                _ => src,
            };
            ensure!(
                src.size() == dst.size(),
                "{}: {:?} vs {:?}",
                desc.name,
                src.size(),
                dst.size()
            );
            dst.copy_(&src);
        }
        Ok(())
    })
}

/// How to run a distillation: the teacher, and the run control the trainer's runs share.
#[derive(Clone, Debug)]
pub struct Options {
    /// The teacher's blob (its manifest beside it, `.json`).
    pub teacher: PathBuf,
    /// Run directory, resume, time limit, length, provenance.
    pub run: super::runner::Options,
}

const LOG_HEADER: &str = "iteration,wall_s,samples,phase,loss,episodes,mean_return,success_rate,iter_s,sim_s,samples_per_s";

/// Runs `ramm distill`; returns the exported student's path.
///
/// # Errors
/// Configuration, teacher, I/O and checkpoint errors.
pub fn distill(cfg: DistillConfig, opts: &Options) -> Result<PathBuf> {
    let cfg = if opts.run.resume {
        let p = opts.run.dir.join("config.toml");
        let text = ramm_host::input::read_to_string(&p, ramm_host::input::Kind::Config)
            .context("resume")?;
        let mut cfg =
            DistillConfig::default().overlay(&text).with_context(|| p.display().to_string())?;
        if let Some(n) = opts.run.iterations.filter(|&n| n != cfg.runner.iterations) {
            cfg.runner.iterations = n;
            ramm_host::atomic::write(&p, toml::to_string(&cfg)?.as_bytes())?;
        }
        cfg
    } else {
        cfg.validate().context("config")?;
        cfg
    };
    let teacher = PolicyFile::load("teacher", &opts.teacher)?;
    let (tspec, _) = cfg.specs();
    if teacher.spec.fingerprint() != tspec.fingerprint() {
        bail!(
            "{}: the config distils a {} teacher, this blob is {}",
            opts.teacher.display(),
            tspec.name(),
            teacher.spec.name()
        );
    }
    let (blob, manifest) = (teacher.blob(), teacher.manifest());
    let risk = manifest.risk;
    super::runner::set_threads(&cfg.runner);
    let beta = BetaSampling { distortion: risk.distortion, min: risk.beta_min, max: risk.beta_max };
    match cfg.task {
        Task::Navigation => {
            let mut nav = cfg.nav.clone();
            nav.beta = beta;
            let tasks = NavTask::many(&nav, cfg.runner.envs);
            run(cfg, tasks, &blob, &manifest, opts)
        }
        Task::Pick => {
            let mut pick = cfg.pick.clone();
            pick.beta = beta;
            let tasks = PickTask::many(&pick, cfg.runner.envs);
            run(cfg, tasks, &blob, &manifest, opts)
        }
    }
}

fn run<T: Env>(
    cfg: DistillConfig,
    tasks: Vec<T>,
    blob: &Blob<'_>,
    teacher: &Manifest<'_>,
    opts: &Options,
) -> Result<PathBuf> {
    std::fs::create_dir_all(&opts.run.dir)?;
    let ckpt = opts.run.dir.join("checkpoint.ckpt");
    let logp = opts.run.dir.join("log.csv");
    let levels = tasks.len();
    let top = ramm_sim::env::levels(cfg.task, &cfg.nav, &cfg.pick) - 1;
    let resumed = if opts.run.resume { Some(checkpoint::read::<State>(&ckpt)?) } else { None };
    let start = resumed.as_ref().map_or(0, |(_, s)| s.iteration);
    let mut env =
        VecEnv::new(tasks, cfg.seed.wrapping_add(u64::from(start) << 20), Groups::DISTILL);
    env.restore_levels(&vec![top; levels]);
    let mut d = Distiller::new(cfg.clone(), blob, env)?;
    let (mut wall0, mut samples) = (0.0, 0u64);
    if let Some((map, st)) = resumed {
        checkpoint::restore(&d.vs, &map, &ckpt)?;
        d.head.load_state(&map, st.adam_steps)?;
        d.encoder.load_state(&map, st.adam_steps)?;
        d.iteration = st.iteration;
        wall0 = st.wall_s;
        samples = st.samples;
        d.env.restore_levels(&st.levels);
        log::truncate(&logp, st.iteration)?;
    } else {
        ensure!(
            !ckpt.exists(),
            "{} already holds a run; pass --resume or choose another --out",
            opts.run.dir.display()
        );
        ramm_host::atomic::write(opts.run.dir.join("config.toml"), toml::to_string(&cfg)?)?;
        ramm_host::atomic::write(&logp, format!("{LOG_HEADER}\n"))?;
    }
    if cfg.runner.random_episode_start {
        d.env.stagger_episodes();
    }
    let commit = opts.run.commit.clone();
    let t0 = Instant::now();
    let per = (cfg.runner.envs * cfg.runner.steps_per_env) as u64;
    let tty = std::io::stderr().is_terminal();
    let save = |d: &Distiller<T>, wall: f64, samples: u64| -> Result<()> {
        let mut named: Vec<(String, Tensor)> = d.vs.variables().into_iter().collect();
        named.extend(d.head.state());
        named.extend(d.encoder.state());
        let st = State {
            iteration: d.iteration,
            adam_steps: d.head.steps.max(d.encoder.steps),
            wall_s: wall,
            samples,
            levels: d.env.levels(),
        };
        checkpoint::write(&ckpt, named, &st)
    };
    while d.iteration < cfg.runner.iterations {
        if opts.run.time_limit.is_some_and(|l| t0.elapsed() >= l) {
            break;
        }
        let (s, eps) = d.iterate();
        samples += per;
        let n = eps.len().max(1) as f64;
        let ret = eps.iter().map(|e| f64::from(e.ret)).sum::<f64>() / n;
        let succ = eps.iter().filter(|e| e.success).count() as f64 / n;
        let line = format!(
            "{},{:.3},{},{},{:.6},{},{:.5},{:.5},{:.4},{:.4},{:.1}",
            d.iteration,
            wall0 + t0.elapsed().as_secs_f64(),
            samples,
            if s.phase_b { "B" } else { "A" },
            s.loss,
            eps.len(),
            ret,
            succ,
            s.iter_s,
            s.sim_s,
            per as f64 / s.iter_s.max(1e-9)
        );
        append_line(&logp, &line)?;
        if !opts.run.quiet {
            let msg = format!(
                "distill {}/{} phase {}  loss {:.5}  ret {ret:.3}  succ {:.1}%  {:.0} samples/s",
                d.iteration,
                cfg.runner.iterations,
                if s.phase_b { 'B' } else { 'A' },
                s.loss,
                100.0 * succ,
                per as f64 / s.iter_s.max(1e-9)
            );
            if tty { eprint!("\r{msg}") } else { eprintln!("{msg}") }
        }
        if d.iteration.is_multiple_of(cfg.runner.checkpoint_every) {
            save(&d, wall0 + t0.elapsed().as_secs_f64(), samples)?;
        }
    }
    save(&d, wall0 + t0.elapsed().as_secs_f64(), samples)?;
    if tty && !opts.run.quiet {
        eprintln!();
    }
    log::plot_columns(
        &logp,
        &opts.run.dir.join("curves.png"),
        &["loss", "mean_return", "success_rate"],
    )?;
    let (_, sspec) = cfg.specs();
    let origin = Origin {
        source: "ramm distill",
        run: format!("distill-{}-seed{}", teacher.provenance.run, cfg.seed),
        commit,
        config: "config.toml".into(),
        samples: teacher.normaliser.samples,
        reward_env_steps: teacher.provenance.reward_env_steps.unwrap_or(0),
        risk: teacher.risk,
        camera: (cfg.task == Task::Navigation
            && cfg.nav.camera != ramm_sim::sensors::CameraModel::HsrHead)
            .then_some(cfg.nav.camera),
    };
    export::write(&d.vs.variables(), "student", &sspec, &origin, &opts.run.dir)
}

fn append_line(path: &Path, line: &str) -> Result<()> {
    use std::io::Write;
    let mut f = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| path.display().to_string())?;
    writeln!(f, "{line}")?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The recorded distillation runs' configs (`weights/runs/distill-*/config.toml`, the flat
    /// layout) and the shipped `ramm distill --config` files load; flat keys land in the tables.
    #[test]
    fn recorded_and_shipped_distill_configs_load() {
        let base = DistillConfig::default();
        let flat = base.overlay("envs = 8\nepochs = 2\nstudent_noise_std = 0.0").unwrap();
        let nested = base
            .overlay("[runner]\nenvs = 8\n[dagger]\nepochs = 2\nstudent_noise_std = 0.0")
            .unwrap();
        assert_eq!(flat, nested);
        assert_eq!((nested.runner.envs, nested.dagger.epochs), (8, 2));
        assert!(base.overlay("[dagger]\ngradient_length = 0").is_err());
        assert!(base.overlay("[dagger]\nlerning_rate = 1").unwrap_err().0.contains("lerning_rate"));
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let mut runs = 0;
        for e in std::fs::read_dir(root.join("weights/runs")).unwrap() {
            let dir = e.unwrap().path();
            if !dir.file_name().unwrap().to_string_lossy().starts_with("distill-") {
                continue;
            }
            // Threads as saved may exceed this machine's cores.
            let text = std::fs::read_to_string(dir.join("config.toml")).unwrap();
            let text = text.replace("threads = 2", "threads = 0");
            let c = base.overlay(&text).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
            let saved = toml::to_string(&c).unwrap();
            assert_eq!(base.overlay(&saved).unwrap(), c, "{saved}");
            runs += 1;
        }
        assert!(runs >= 4, "{runs} recorded distillation runs");
        for e in std::fs::read_dir(root.join("sim-host/configs")).unwrap() {
            let p = e.unwrap().path();
            let text = std::fs::read_to_string(&p).unwrap();
            if text.starts_with("# ramm distill --config") {
                base.overlay(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            }
        }
    }
}
