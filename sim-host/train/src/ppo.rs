//! One learner: rollout collection and the PPO / DPPO update (docs/reference/rl-spec.md §1–2).
//!
//! Per iteration:
//! 1. **Collect** `T` steps of `E` envs. Before each step the actor's hidden state is stored;
//!    the action is sampled from the Gaussian; the critic's outputs `φ(s_t)` and the value
//!    `V(s_t)` are stored (DPPO: `V_β` with the episode's β through the core's distortion;
//!    PPO: the scalar). Envs that time out are valued on their true final observation. Hidden
//!    states of finished envs are zeroed.
//! 2. **Targets.** GAE on those values (time-outs bootstrapped from the final state's value);
//!    DPPO: SR(λ) quantile targets (risk neutral; time-outs atom-wise from the final state's
//!    quantiles); advantages normalised once over the rollout. The maths is `crate::algo`'s.
//! 3. **Update**: `epochs` passes of `minibatches` groups of whole env trajectories
//!    ([`super::recurrent::Plan`]), the LSTM re-run from the stored states; adaptive-KL learning
//!    rate set before each step; `L = L_surr + c_v L_V − c_e H`; one global gradient-norm clip
//!    over actor and critic; one Adam step.

use super::adam::Adam;
use super::config::{Algorithm, LrSchedule, TrainConfig};
use super::loss;
use super::model::{self, Actor, Critic, Hidden, reset_done};
use super::normaliser::Normaliser;
use super::recurrent::{Plan, env_groups};
use crate::algo::{dppo, gae, kl};
use ramm_core::arch::PolicySpec;
use ramm_core::risk::{self, Distortion};
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Env, EpisodeInfo, VecEnv};
use tch::nn::{self, LSTMState};
use tch::{Kind, Tensor};

/// Distortion weights `w_k = g(k/N) − g((k−1)/N)` of `n` quantiles at `beta`, with the core's
/// edge-case rules ([`risk::effective_beta`]).
pub fn risk_weights(d: Distortion, beta: f32, n: usize) -> Vec<f32> {
    let b = risk::effective_beta(d, f64::from(beta), n);
    (1..=n)
        .map(|k| {
            let hi = risk::distort(d, b, k as f64 / n as f64);
            let lo = risk::distort(d, b, (k - 1) as f64 / n as f64);
            (hi - lo) as f32
        })
        .collect()
}

/// Per-env cache of the distortion weights (β changes only between episodes).
#[derive(Debug)]
struct WeightCache {
    d: Distortion,
    n: usize,
    rows: Vec<(f32, Vec<f32>)>,
}

impl WeightCache {
    fn new(d: Distortion, n: usize, envs: usize) -> Self {
        Self { d, n, rows: (0..envs).map(|_| (f32::NAN, vec![0.0; n])).collect() }
    }
    /// `[E, N]` weights for the envs' β.
    fn weights(&mut self, betas: &[f32]) -> Tensor {
        let mut flat = Vec::with_capacity(betas.len() * self.n);
        for (row, &b) in self.rows.iter_mut().zip(betas) {
            if row.0.to_bits() != b.to_bits() {
                *row = (b, risk_weights(self.d, b, self.n));
            }
            flat.extend_from_slice(&row.1);
        }
        Tensor::from_slice(&flat).view([betas.len() as i64, self.n as i64])
    }
}

/// `V_β` of `[E, N]` quantiles: the weights times the ascending-sorted quantiles
/// (neutral: the plain mean).
fn distorted(q: &Tensor, w: &Tensor, d: Distortion) -> Tensor {
    if d == Distortion::Neutral {
        return q.mean_dim(-1, false, Kind::Float);
    }
    let (sorted, _) = q.sort(-1, false);
    (sorted * w).sum_dim_intlist(-1, false, Kind::Float)
}

/// A tensor's values as a flat `Vec<f32>`.
pub(crate) fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.detach().to_kind(Kind::Float).contiguous().view([-1]))
        .unwrap_or_default()
}

/// `v` as a `[len / cols, cols]` tensor.
pub(crate) fn rows(v: &[f32], cols: usize) -> Tensor {
    Tensor::from_slice(v).view([(v.len() / cols.max(1)) as i64, cols as i64])
}

/// What one rollout stored, time-major `[T·E, …]`.
#[derive(Debug, Default)]
struct Rollout {
    actor_obs: Vec<f32>,
    critic_obs: Vec<f32>,
    /// β of each sample's episode (the critic's input when it takes β).
    betas: Vec<f32>,
    actions: Vec<f32>,
    log_probs: Vec<f32>,
    mus: Vec<f32>,
    h: Vec<f32>,
    c: Vec<f32>,
    rewards: Vec<f32>,
    dones: Vec<bool>,
    timeouts: Vec<bool>,
    values: Vec<f32>,
    outputs: Vec<f32>,
    final_outputs: Vec<f32>,
    final_values: Vec<f32>,
}

/// Metrics of one iteration.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct IterStats {
    /// Mean surrogate loss.
    pub surrogate: f64,
    /// Mean value loss (quantile L1 or clipped MSE).
    pub value_loss: f64,
    /// Mean policy entropy.
    pub entropy: f64,
    /// Mean KL of the last pass.
    pub kl: f64,
    /// Learning rate after the update.
    pub lr: f64,
    /// Mean global gradient norm before clipping.
    pub grad_norm: f64,
    /// Mean action standard deviation.
    pub action_std: f64,
    /// Seconds spent stepping the simulator.
    pub sim_s: f64,
    /// Seconds spent in rollout inference and bookkeeping.
    pub infer_s: f64,
    /// Seconds spent computing targets and updating.
    pub update_s: f64,
    /// The update's seconds by phase.
    pub phases: UpdatePhases,
}

/// Where an update's time goes, in seconds (wall clock; libtorch's CPU ops are synchronous, so
/// each phase's ops have finished when its clock stops).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct UpdatePhases {
    /// GAE, SR(λ) targets, the bootstrap critic pass.
    pub targets: f64,
    /// The rollout's copies into tensors and the targets' sort.
    pub tensors: f64,
    /// Minibatch plans and gathers.
    pub gather: f64,
    /// Actor forward (encoder, LSTM, head) and the policy losses.
    pub actor_forward: f64,
    /// Critic forward and the value loss.
    pub critic_forward: f64,
    /// Backward through the actor's graph.
    pub actor_backward: f64,
    /// Backward through the critic's graph.
    pub critic_backward: f64,
    /// Gradient clip, Adam step, scalar read-outs.
    pub optimiser: f64,
}

impl UpdatePhases {
    /// `(name, seconds)` of every phase, in update order.
    pub fn named(&self) -> [(&'static str, f64); 8] {
        [
            ("targets", self.targets),
            ("tensors", self.tensors),
            ("gather", self.gather),
            ("actor forward", self.actor_forward),
            ("critic forward", self.critic_forward),
            ("actor backward", self.actor_backward),
            ("critic backward", self.critic_backward),
            ("optimiser", self.optimiser),
        ]
    }
}

/// One minibatch's value loss: a libtorch graph, or the fused critic's loss with its weights
/// and tape ([`super::dense`]).
enum CriticPass {
    Torch(Tensor),
    Fused(f64, Box<(super::dense::FusedCritic, super::dense::CriticTape)>),
}

/// A stopwatch that adds each lap to a phase.
struct Laps(std::time::Instant);

impl Laps {
    fn lap(&mut self, phase: &mut f64) {
        let now = std::time::Instant::now();
        *phase += (now - self.0).as_secs_f64();
        self.0 = now;
    }
}

/// The networks, optimiser and normalisers of a run, and its env.
pub struct Learner<T: Env> {
    /// The resolved config.
    pub cfg: TrainConfig,
    /// Every variable (actor under `actor`, critic under `critic`).
    pub vs: nn::VarStore,
    /// The actor.
    pub actor: Actor,
    /// The critic.
    pub critic: Critic,
    /// The optimiser.
    pub adam: Adam,
    /// Actor proprio normaliser.
    pub actor_norm: Normaliser,
    /// Critic state normaliser.
    pub critic_norm: Normaliser,
    /// The envs.
    pub env: VecEnv<T>,
    /// Carried actor state between iterations.
    hidden: Hidden,
    weights: WeightCache,
    /// Completed learning iterations.
    pub iteration: u32,
    /// Episodes finished during the last rollout.
    pub episodes: Vec<EpisodeInfo>,
}

impl<T: Env> std::fmt::Debug for Learner<T> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Learner")
            .field("run", &self.cfg.run_name())
            .field("iteration", &self.iteration)
            .finish()
    }
}

impl<T: Env> Learner<T> {
    /// A fresh learner for `spec` (the actor's architecture) over `env`.
    pub fn new(cfg: TrainConfig, spec: PolicySpec, env: VecEnv<T>) -> Self {
        let outputs = cfg.critic_outputs();
        let dims = env.dims();
        let (vs, mut actor, mut critic) = model::seeded(cfg.seed, || {
            let vs = nn::VarStore::new(tch::Device::Cpu);
            let actor = Actor::new(
                &(vs.root() / "actor"),
                spec,
                cfg.model.init_noise_std,
                cfg.model.log_std_bounds,
            );
            let critic = Critic::new(
                &(vs.root() / "critic"),
                dims.critic,
                &teacher_encoder(&spec),
                cfg.model.critic_hidden,
                outputs,
                cfg.model.critic_beta,
            );
            (vs, actor, critic)
        });
        if cfg.model.fused_encoder {
            actor.fuse_encoder();
            critic.fuse_encoder();
        }
        let mut params: Vec<(String, Tensor)> =
            vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        params.sort_by(|a, b| a.0.cmp(&b.0));
        let adam = Adam::new(params, cfg.ppo.learning_rate);
        let actor_norm = Normaliser::new(spec.proprio, cfg.model.normaliser_until);
        let critic_norm = Normaliser::new(critic.state_len(), cfg.model.normaliser_until);
        let hidden = actor.zero_state(env.len() as i64);
        let weights = WeightCache::new(cfg.distortion(), outputs, env.len());
        Self {
            cfg,
            vs,
            actor,
            critic,
            adam,
            actor_norm,
            critic_norm,
            env,
            hidden,
            weights,
            iteration: 0,
            episodes: Vec::new(),
        }
    }

    /// The critic's outputs for rows `cobs` of episodes with `betas` (read only by a critic
    /// that takes β).
    fn critic_out(&self, cobs: &Tensor, betas: &[f32]) -> Tensor {
        let b = self.critic.takes_beta().then(|| Tensor::from_slice(betas));
        self.critic.forward(cobs, b.as_ref())
    }

    fn values_of(&mut self, out: &Tensor, betas: &[f32]) -> Tensor {
        match self.cfg.algorithm() {
            Algorithm::Ppo => out.squeeze_dim(-1),
            Algorithm::Dppo => {
                let w = self.weights.weights(betas);
                distorted(out, &w, self.cfg.distortion())
            }
        }
    }

    /// Env-steps collected by the completed iterations (what the reward schedule is keyed on).
    pub fn env_steps(&self) -> u64 {
        u64::from(self.iteration) * (self.cfg.runner.envs * self.cfg.runner.steps_per_env) as u64
    }

    /// Exchanges the episodes in progress with `other`'s: the envs (their physics, episode
    /// counters and generators) and the actor's recurrent state carried between iterations —
    /// what a checkpoint does not hold. A learner loaded from a checkpoint that takes the
    /// saving learner's episodes continues as it would have, bit for bit
    /// (`sim-host/cli/tests/train_resume.rs`).
    pub fn swap_episodes(&mut self, other: &mut Self) {
        std::mem::swap(&mut self.env, &mut other.env);
        std::mem::swap(&mut self.hidden, &mut other.hidden);
    }

    /// Runs one iteration: collect, targets, update. Returns its metrics.
    pub fn iterate(&mut self) -> IterStats {
        let mut stats = IterStats::default();
        self.env.set_env_steps(self.env_steps());
        let ro = self.collect(&mut stats);
        let t0 = std::time::Instant::now();
        self.update(&ro, &mut stats);
        stats.update_s = t0.elapsed().as_secs_f64();
        self.iteration += 1;
        stats
    }

    fn collect(&mut self, stats: &mut IterStats) -> Rollout {
        let _guard = tch::no_grad_guard();
        let t_len = self.cfg.runner.steps_per_env;
        let dims = self.env.dims();
        let mut ro = Rollout::default();
        let std = self.actor.log_std().exp();
        let mut sim = 0.0;
        let start = std::time::Instant::now();
        self.episodes.clear();
        // The action noise comes from the run's seed and the iteration, not from libtorch's
        // process-wide generator: a resumed run draws the noise the uninterrupted one would
        // have, and nothing else in the process (another learner, a test) shifts it.
        let mut rng = Rng::for_episode(self.cfg.seed ^ 0x4e4f_4953, u64::from(self.iteration), 0);
        let mut noise = vec![0.0f32; self.env.len() * dims.action];
        for _ in 0..t_len {
            self.actor_norm.update(self.env.actor_obs(), dims.actor, 0);
            self.critic_norm.update(self.env.critic_obs(), dims.critic, 0);
            self.actor.norm.set(&self.actor_norm);
            self.critic.norm.set(&self.critic_norm);
            let obs = rows(self.env.actor_obs(), dims.actor);
            let cobs = rows(self.env.critic_obs(), dims.critic);
            let LSTMState((h, c)) = &self.hidden;
            ro.h.extend(to_vec(h));
            ro.c.extend(to_vec(c));
            let (mu, next) = self.actor.step(&obs, &self.hidden);
            noise.iter_mut().for_each(|z| *z = rng.gaussian());
            let action = &mu + Tensor::from_slice(&noise).view(mu.size().as_slice()) * &std;
            let logp = loss::log_prob(&action, &mu, &self.actor.log_std());
            let betas = self.env.betas();
            let out = self.critic_out(&cobs, &betas);
            let values = self.values_of(&out, &betas);
            ro.actor_obs.extend_from_slice(self.env.actor_obs());
            ro.critic_obs.extend_from_slice(self.env.critic_obs());
            ro.betas.extend_from_slice(&betas);
            let actions = to_vec(&action);
            ro.actions.extend_from_slice(&actions);
            ro.log_probs.extend(to_vec(&logp));
            ro.mus.extend(to_vec(&mu));
            ro.values.extend(to_vec(&values));
            ro.outputs.extend(to_vec(&out));
            let s0 = std::time::Instant::now();
            self.env.step(&actions);
            sim += s0.elapsed().as_secs_f64();
            ro.rewards.extend_from_slice(self.env.rewards());
            let dones = self.env.dones();
            ro.timeouts.extend_from_slice(self.env.truncated());
            // Value the true final observations when an env timed out (the rows of the other
            // envs are stale and never read).
            if self.env.truncated().iter().any(|&t| t) {
                // The final states belong to the episodes that just ended: their β is the one
                // drawn before the step (a reset has drawn the next episode's since).
                let fout = self.critic_out(&rows(self.env.final_critic_obs(), dims.critic), &betas);
                let fval = self.values_of(&fout, &betas);
                ro.final_outputs.extend(to_vec(&fout));
                ro.final_values.extend(to_vec(&fval));
            } else {
                // Read only at time-outs; none this step.
                ro.final_outputs
                    .extend(std::iter::repeat_n(0.0, self.env.len() * self.cfg.critic_outputs()));
                ro.final_values.extend(std::iter::repeat_n(0.0, self.env.len()));
            }
            self.hidden = reset_done(next, &dones);
            ro.dones.extend_from_slice(&dones);
            self.episodes.extend(self.env.finished().copied());
        }
        stats.sim_s = sim;
        stats.infer_s = start.elapsed().as_secs_f64() - sim;
        ro
    }

    /// The last-state bootstrap: critic outputs and values of the observation after the last step.
    fn bootstrap(&mut self) -> (Vec<f32>, Vec<f32>) {
        let _guard = tch::no_grad_guard();
        let betas = self.env.betas();
        let out = self.critic_out(&rows(self.env.critic_obs(), self.env.dims().critic), &betas);
        let v = self.values_of(&out, &betas);
        (to_vec(&out), to_vec(&v))
    }

    fn update(&mut self, ro: &Rollout, stats: &mut IterStats) {
        let cfg = self.cfg.clone();
        let (t_len, e) = (cfg.runner.steps_per_env, self.env.len());
        let n = self.cfg.critic_outputs();
        let dims = self.env.dims();
        let mut ph = UpdatePhases::default();
        let mut laps = Laps(std::time::Instant::now());
        let (last_out, last_v) = self.bootstrap();
        let (mut adv, returns) = gae::gae(
            &ro.rewards,
            &ro.values,
            &ro.dones,
            &ro.timeouts,
            &ro.final_values,
            &last_v,
            e,
            cfg.ppo.gamma,
            cfg.ppo.gae_lambda,
        );
        gae::normalise(&mut adv);
        let targets = match &cfg.dppo {
            Some(d) => {
                let mut rng =
                    Rng::for_episode(cfg.seed ^ 0x5352_4c41, u64::from(self.iteration), 0);
                dppo::sr_lambda_targets(
                    &ro.rewards,
                    &ro.dones,
                    &ro.timeouts,
                    &ro.outputs,
                    &ro.final_outputs,
                    &last_out,
                    e,
                    n,
                    cfg.ppo.gamma,
                    d.sr_lambda,
                    || rng.uniform(),
                )
            }
            None => returns,
        };
        laps.lap(&mut ph.targets);
        let a_len = self.actor.spec.actions;
        let hid = self.actor.spec.hidden as i64;
        let obs = rows(&ro.actor_obs, dims.actor);
        // DPPO's value loss and its gradient run in Rust (`fused_critic`), reading the rollout's
        // rows; otherwise in libtorch from a tensor of them.
        let fused_critic = cfg.model.fused_critic && cfg.algorithm() == Algorithm::Dppo;
        let cobs = (!fused_critic).then(|| rows(&ro.critic_obs, dims.critic));
        // (The fused critic reads β from the rollout itself.)
        let betas =
            (!fused_critic && self.critic.takes_beta()).then(|| Tensor::from_slice(&ro.betas));
        let actions = rows(&ro.actions, a_len);
        let old_mu = rows(&ro.mus, a_len);
        let old_logp = Tensor::from_slice(&ro.log_probs);
        let old_v = Tensor::from_slice(&ro.values);
        let adv_t = Tensor::from_slice(&adv);
        let tgt = rows(&targets, n);
        let quantile_targets = match cfg.algorithm() {
            Algorithm::Dppo => Some(loss::SortedTargets::new(&tgt)),
            Algorithm::Ppo => None,
        };
        let h_all = rows(&ro.h, hid as usize);
        let c_all = rows(&ro.c, hid as usize);
        let old_sigma = self.actor.log_std().exp().detach();
        laps.lap(&mut ph.tensors);
        let mut rng = Rng::for_episode(cfg.seed ^ 0x4d42_4154, u64::from(self.iteration), 0);
        let (mut sum_s, mut sum_v, mut sum_e, mut sum_g, mut count) = (0.0, 0.0, 0.0, 0.0, 0usize);
        let mut kl_last = 0.0;
        for _ in 0..cfg.ppo.epochs {
            let mut order: Vec<usize> = (0..e).collect();
            if cfg.ppo.shuffle_minibatches {
                for i in (1..e).rev() {
                    order.swap(i, rng.below(i as u32 + 1) as usize);
                }
            }
            let (mut kl_sum, mut kl_n) = (0.0, 0usize);
            for group in env_groups(e, cfg.ppo.minibatches, order) {
                let plan = Plan::new(&ro.dones, t_len, e, &group);
                let idx = |v: &[i64]| Tensor::from_slice(v);
                let (valid, src, start) =
                    (idx(&plan.valid), idx(&plan.valid_src), idx(&plan.start_src));
                let l = plan.max_len as i64;
                let m = plan.len() as i64;
                let x = obs.index_select(0, &src);
                let h0 = h_all.index_select(0, &start).unsqueeze(0);
                let c0 = c_all.index_select(0, &start).unsqueeze(0);
                let (mb_actions, mb_old_mu, mb_old_logp, mb_adv, mb_cobs) = (
                    actions.index_select(0, &src),
                    old_mu.index_select(0, &src),
                    old_logp.index_select(0, &src),
                    adv_t.index_select(0, &src),
                    cobs.as_ref().map(|c| c.index_select(0, &src)),
                );
                let mb_betas = betas.as_ref().map(|b| b.index_select(0, &src));
                laps.lap(&mut ph.gather);
                let mu = self.actor.trajectories(&x, &valid, (l, m), &LSTMState((h0, c0)));
                let log_std = self.actor.log_std();
                let sigma = log_std.exp();
                let kl_mb = tch::no_grad(|| {
                    loss::gaussian_kl(&mb_old_mu, &old_sigma, &mu, &sigma)
                        .mean(Kind::Float)
                        .double_value(&[])
                });
                kl_sum += kl_mb;
                kl_n += 1;
                if let LrSchedule::Adaptive { desired_kl } = cfg.ppo.schedule {
                    self.adam.lr = f64::from(kl::adapt_lr(
                        self.adam.lr as f32,
                        kl_mb as f32,
                        desired_kl as f32,
                    ));
                }
                let logp = loss::log_prob(&mb_actions, &mu, &log_std);
                let surr = loss::surrogate(&logp, &mb_old_logp, &mb_adv, cfg.ppo.clip);
                let ent = loss::entropy(&log_std);
                laps.lap(&mut ph.actor_forward);
                // `L = L_surr − c_e H + c_v L_V`: the actor's and the critic's graphs share no
                // node, so two backward passes write the same gradients as one through the sum;
                // the actor's runs first, so that libtorch's work and the fused critic's (on
                // rayon's threads) each run in one stretch.
                self.adam.zero_grad();
                (&surr - &ent * cfg.ppo.entropy_coef).backward();
                self.actor.encoder_backward();
                laps.lap(&mut ph.actor_backward);
                let critic_pass = match (&mb_cobs, &quantile_targets) {
                    (None, Some(q)) => {
                        let (w, src) = (dims.critic, &plan.valid_src);
                        let obs: Vec<f32> = src
                            .iter()
                            .flat_map(|&r| &ro.critic_obs[r as usize * w..(r as usize + 1) * w])
                            .copied()
                            .collect();
                        let b: Option<Vec<f32>> = self
                            .critic
                            .takes_beta()
                            .then(|| src.iter().map(|&r| ro.betas[r as usize]).collect());
                        let fused = self.critic.fused();
                        let (vloss, tape) = fused.loss(&obs, b.as_deref(), q, src);
                        CriticPass::Fused(vloss, Box::new((fused, tape)))
                    }
                    (Some(mb_cobs), q) => {
                        let out = self.critic.forward(mb_cobs, mb_betas.as_ref());
                        CriticPass::Torch(match q {
                            Some(q) => q.loss(&out, &plan.valid_src),
                            None => loss::clipped_value_loss(
                                &out.squeeze_dim(-1),
                                &old_v.index_select(0, &src),
                                &tgt.index_select(0, &src).squeeze_dim(-1),
                                cfg.ppo.clip,
                            ),
                        })
                    }
                    (None, None) => unreachable!("the fused critic is DPPO's"),
                };
                laps.lap(&mut ph.critic_forward);
                let vloss = match &critic_pass {
                    CriticPass::Torch(vloss) => {
                        (vloss * cfg.ppo.value_loss_coef).backward();
                        self.critic.encoder_backward();
                        vloss.double_value(&[])
                    }
                    CriticPass::Fused(vloss, pass) => {
                        let (fused, tape) = &**pass;
                        self.critic
                            .add_grads(&fused.backward(tape, cfg.ppo.value_loss_coef as f32));
                        *vloss
                    }
                };
                laps.lap(&mut ph.critic_backward);
                sum_g += self.adam.clip_grad_norm(cfg.ppo.max_grad_norm);
                self.adam.step();
                sum_s += surr.double_value(&[]);
                sum_v += vloss;
                sum_e += ent.double_value(&[]);
                count += 1;
                laps.lap(&mut ph.optimiser);
            }
            kl_last = kl_sum / kl_n.max(1) as f64;
        }
        let c = count.max(1) as f64;
        stats.surrogate = sum_s / c;
        stats.value_loss = sum_v / c;
        stats.entropy = sum_e / c;
        stats.grad_norm = sum_g / c;
        stats.kl = kl_last;
        stats.lr = self.adam.lr;
        stats.action_std =
            tch::no_grad(|| self.actor.log_std().exp().mean(Kind::Float).double_value(&[]));
        stats.phases = ph;
    }

    /// One update on a synthetic rollout of the configured size (random observations, no
    /// dones, so every env is one trajectory of `T` steps): the update's cost alone, for the
    /// side-by-side comparison with the same update in PyTorch (`ramm bench update`).
    pub fn synthetic_update(&mut self, seed: u64) -> IterStats {
        let (t_len, e) = (self.cfg.runner.steps_per_env, self.env.len());
        let (dims, a, n) = (self.env.dims(), self.actor.spec.actions, self.cfg.critic_outputs());
        let h = self.actor.spec.hidden;
        let mut rng = Rng::for_episode(seed, 0, 0);
        let mut r = |len: usize, s: f32| (0..len).map(|_| rng.symmetric(s)).collect::<Vec<f32>>();
        let te = t_len * e;
        let ro = Rollout {
            actor_obs: r(te * dims.actor, 1.0),
            critic_obs: r(te * dims.critic, 1.0),
            betas: r(te, 1.0),
            actions: r(te * a, 1.0),
            log_probs: r(te, 1.0).iter().map(|x| x - 8.0).collect(),
            mus: r(te * a, 0.1),
            h: vec![0.0; te * h],
            c: vec![0.0; te * h],
            rewards: r(te, 1.0),
            dones: vec![false; te],
            timeouts: vec![false; te],
            values: r(te, 1.0),
            outputs: r(te * n, 1.0),
            final_outputs: vec![0.0; te * n],
            final_values: vec![0.0; te],
        };
        let mut stats = IterStats::default();
        let t0 = std::time::Instant::now();
        self.update(&ro, &mut stats);
        stats.update_s = t0.elapsed().as_secs_f64();
        stats
    }
}

/// The height-scan encoder spec of the teacher of `spec`'s task and profile (the critic's).
pub fn teacher_encoder(spec: &PolicySpec) -> ramm_core::arch::EncoderSpec {
    PolicySpec::new(spec.task, ramm_core::obs::Role::Teacher, spec.profile).encoder
}
