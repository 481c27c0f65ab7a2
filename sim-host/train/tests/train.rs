//! The libtorch trainer against its references: losses, Adam, the distortion, export parity
//! with the core, learning on a trivial task. Built with the `train` feature only.
#![cfg(feature = "torch")]

mod torch_support;

use ramm_core::arch::NAV_TEACHER_CPU;
use ramm_core::arch::Profile;
use ramm_core::policy::Policy;
use ramm_core::risk::{Distortion, RiskWeights};
use ramm_core::weights::Blob;
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::{Dims, Env, Groups, StepResult, VecEnv};
use ramm_testkit::{max_abs_diff, worse};
use ramm_train::algo::{dppo, kl};
use ramm_train::config::{Algorithm, TrainConfig};
use ramm_train::normaliser::Normaliser;
use ramm_train::{adam::Adam, export, loss, model::Actor, ppo};
use tch::{Kind, Tensor, nn};
use torch_support::{lcg, random, vec};

/// Held by every test that seeds or draws from libtorch's process-wide generator: tests run on
/// parallel threads of one process, and two of them drawing from it at once make each other's
/// draws (initial weights, action noise) depend on the scheduling.
fn torch_rng() -> std::sync::MutexGuard<'static, ()> {
    static LOCK: std::sync::Mutex<()> = std::sync::Mutex::new(());
    LOCK.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

#[test]
fn quantile_l1_fast_and_fused_equal_naive_and_the_reference_with_gradients() {
    tch::set_num_threads(1);
    let mut s = 11;
    for (b, n) in [(1, 1), (3, 7), (5, 200)] {
        let p = random(&mut s, b * n, 2.0);
        let mut t = random(&mut s, b * n, 2.0);
        t[0] = p[0]; // a tie
        let pred = Tensor::from_slice(&p).view([b as i64, n as i64]).set_requires_grad(true);
        let target = Tensor::from_slice(&t).view([b as i64, n as i64]);
        let fast = loss::quantile_l1(&pred, &target);
        fast.backward();
        let g_fast = vec(&pred.grad());
        let _ = pred.grad().zero_();
        let naive = loss::quantile_l1_naive(&pred, &target);
        naive.backward();
        let g_naive = vec(&pred.grad());
        let reference = dppo::quantile_l1_naive(&p, &t, n);
        let mut g_ref = vec![0.0; b * n];
        let _ = dppo::quantile_l1_fast(&p, &t, n, &mut g_ref);
        // The trainer's one-pass form, reading the target rows in reverse order.
        let sorted = loss::SortedTargets::new(&target);
        let rows: Vec<i64> = (0..b as i64).rev().collect();
        let pred_rev = pred.detach().flip([0]).set_requires_grad(true);
        let fused = sorted.loss(&pred_rev, &rows);
        fused.backward();
        let g_fused = vec(&pred_rev.grad().flip([0]));
        let fu = fused.double_value(&[]);
        assert!((fu - reference).abs() < 1e-5 * reference.max(1.0), "fused {fu} ref {reference}");
        let (f, nv) = (fast.double_value(&[]), naive.double_value(&[]));
        assert!(
            (f - reference).abs() < 1e-5 * reference.max(1.0),
            "B {b} N {n}: fast {f} ref {reference}"
        );
        assert!((nv - reference).abs() < 1e-5 * reference.max(1.0), "naive {nv} ref {reference}");
        // Away from the tie (a kink with only a subgradient) the gradients agree.
        for k in 1..b * n {
            assert!((g_fast[k] - g_ref[k]).abs() < 1e-7, "grad {k}: {} vs {}", g_fast[k], g_ref[k]);
            assert!((g_naive[k] - g_ref[k]).abs() < 1e-7, "naive grad {k}");
            assert!((g_fused[k] - g_ref[k]).abs() < 1e-7, "fused grad {k}");
        }
    }
}

#[test]
fn galloping_partition_equals_partition_point_from_every_hint() {
    let mut s = 4;
    for n in [0usize, 1, 2, 7, 64, 200] {
        // Ties: values on a coarse grid.
        let mut sorted: Vec<f32> = (0..n).map(|_| (lcg(&mut s) * 8.0).floor()).collect();
        sorted.sort_by(f32::total_cmp);
        for x in [-1.0, 0.0, 0.5, 3.0, 3.5, 7.0, 9.0, f32::NAN] {
            let want = sorted.partition_point(|&t| t < x);
            for hint in 0..=n + 2 {
                assert_eq!(loss::partition_from(&sorted, x, hint), want, "n {n} x {x} hint {hint}");
            }
        }
    }
}

#[test]
fn log_prob_entropy_and_kl_match_closed_forms() {
    let mut s = 3;
    let (mo, so, mn, sn) = (
        random(&mut s, 8, 1.0),
        random(&mut s, 8, 0.4),
        random(&mut s, 8, 1.0),
        random(&mut s, 8, 0.4),
    );
    let so: Vec<f32> = so.iter().map(|x| x.abs() + 0.2).collect();
    let sn: Vec<f32> = sn.iter().map(|x| x.abs() + 0.2).collect();
    let t = |v: &[f32]| Tensor::from_slice(v).view([1, 8]);
    let k = loss::gaussian_kl(&t(&mo), &t(&so), &t(&mn), &t(&sn)).double_value(&[0]);
    let want = f64::from(kl::gaussian_kl(&mo, &so, &mn, &sn));
    assert!((k - want).abs() < 1e-5, "{k} vs {want}");
    let a = random(&mut s, 8, 1.0);
    let log_std: Vec<f32> = sn.iter().map(|x| x.ln()).collect();
    let lp = loss::log_prob(&t(&a), &t(&mn), &Tensor::from_slice(&log_std)).double_value(&[0]);
    let want: f64 = (0..8)
        .map(|i| {
            let z = f64::from((a[i] - mn[i]) / sn[i]);
            -0.5 * z * z - f64::from(sn[i]).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln()
        })
        .sum();
    assert!((lp - want).abs() < 1e-4, "{lp} vs {want}");
    let h = loss::entropy(&Tensor::from_slice(&log_std)).double_value(&[]);
    let want: f64 =
        sn.iter().map(|&x| 0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + f64::from(x).ln()).sum();
    assert!((h - want).abs() < 1e-4);
}

#[test]
fn the_trainers_distortion_weights_are_the_cores() {
    for d in [Distortion::Wang, Distortion::Cvar] {
        let mut w = RiskWeights::<200>::new(d);
        for beta in [-1.0, -0.3, 0.0, 0.01, 0.05, 0.5, 1.0, 2.0] {
            w.set_beta(beta);
            let mine = ppo::risk_weights(d, beta, 200);
            for (a, b) in mine.iter().zip(w.weights()) {
                assert!((a - b).abs() < 1e-6, "{d:?} β {beta}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn adam_equals_torchs_adam_and_the_clip_is_global() {
    let _rng = torch_rng();
    tch::manual_seed(0);
    let vs_a = nn::VarStore::new(tch::Device::Cpu);
    let wa = vs_a.root().var("w", &[4, 3], nn::Init::Randn { mean: 0.0, stdev: 1.0 });
    let mut vs_b = nn::VarStore::new(tch::Device::Cpu);
    let wb = vs_b.root().var("w", &[4, 3], nn::Init::Const(0.0));
    vs_b.copy(&vs_a).unwrap();
    let x = Tensor::from_slice(&[0.5f32, -1.0, 2.0]).view([3, 1]);
    let mut mine = Adam::new(vec![("w".into(), wa.shallow_clone())], 1e-2);
    let mut theirs = nn::OptimizerConfig::build(nn::Adam::default(), &vs_b, 1e-2).unwrap();
    for _ in 0..6 {
        mine.zero_grad();
        let la = wa.matmul(&x).square().sum(Kind::Float);
        la.backward();
        mine.step();
        let lb = wb.matmul(&x).square().sum(Kind::Float);
        theirs.backward_step(&lb);
    }
    let d = (&wa - &wb).abs().max().double_value(&[]);
    assert!(d < 1e-6, "max |Δ| {d}");
    // Global clip: the norm over all parameters is scaled to the bound.
    mine.zero_grad();
    (wa.sum(Kind::Float) * 10.0).backward();
    let before = mine.clip_grad_norm(1.0);
    assert!((before - 10.0 * 12f64.sqrt()).abs() < 1e-3, "{before}");
    let after = wa.grad().square().sum(Kind::Float).sqrt().double_value(&[]);
    assert!((after - 1.0).abs() < 1e-4, "{after}");
}

/// The exported teacher run by the core equals the libtorch actor over 60 steps with resets.
#[test]
fn export_parity_with_the_core_over_60_steps_with_resets() {
    let _rng = torch_rng();
    tch::set_num_threads(1);
    tch::manual_seed(5);
    let spec = NAV_TEACHER_CPU;
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let mut actor = Actor::new(&(vs.root() / "actor"), spec, 1.0, [-20.0, 4.0]);
    // Make the output layer large enough to matter and the normaliser non-trivial.
    tch::no_grad(|| {
        for (name, mut t) in vs.variables() {
            if name.starts_with("actor.mlp.2") {
                t.copy_(&(Tensor::randn_like(&t) * 0.3));
            }
        }
    });
    let mut norm = Normaliser::new(spec.proprio, u64::MAX);
    let mut s = 9;
    let warm = random(&mut s, 64 * spec.obs_len(), 2.0);
    norm.update(&warm, spec.obs_len(), 0);
    actor.norm.set(&norm);
    let bytes = export::blob_bytes(&vs.variables(), "actor", &spec).unwrap();
    let aligned = export::AlignedBlob::new(&bytes);
    let blob = Blob::parse(aligned.bytes()).unwrap();
    let mut memory = vec![0.0f32; spec.memory_len()];
    let mut scratch = vec![0.0f32; spec.scratch_len()];
    let mut policy = Policy::new(&NAV_TEACHER_CPU, &blob, &mut memory, &mut scratch).unwrap();
    let mut state = actor.zero_state(1);
    let mut worst = 0.0f32;
    let mut out = vec![0.0f32; spec.actions];
    for step in 0..60 {
        if step == 20 || step == 41 {
            policy.reset();
            state = actor.zero_state(1);
        }
        let mut obs = random(&mut s, spec.obs_len(), 1.5);
        // Scan heights in a plausible range.
        obs[spec.proprio..].iter_mut().for_each(|v| *v = v.abs() * 0.5);
        policy.step(&obs, &mut out).unwrap();
        let (mu, next) =
            tch::no_grad(|| actor.step(&Tensor::from_slice(&obs).view([1, -1]), &state));
        state = next;
        worst = worse(worst, max_abs_diff(vec(&mu).iter().zip(&out)));
        assert!(out.iter().any(|a| a.abs() > 1e-3), "actions must not be trivially small");
    }
    eprintln!("export parity: max abs action difference {worst:e}");
    assert!(worst <= 1e-5, "max |libtorch − core| = {worst}");
}

/// A trivial task with the navigation teacher's shapes: each step pays `−(a₀ − g)²` for a goal
/// `g` shown in the first proprio slot (and the critic's); episodes last 8 steps.
struct Bandit {
    goal: f32,
    t: u32,
}

impl Env for Bandit {
    fn dims(&self) -> Dims {
        Dims { actor: NAV_TEACHER_CPU.obs_len(), critic: 167, student: 0, action: 8 }
    }
    fn reset(&mut self, rng: &mut Rng) {
        self.goal = rng.symmetric(1.0);
        self.t = 0;
    }
    fn step(&mut self, a: &[f32], _: &mut Rng) -> StepResult {
        self.t += 1;
        let r = -(a[0] - self.goal).powi(2);
        StepResult { reward: r, terminated: false, truncated: self.t >= 8, success: r > -0.01 }
    }
    fn observe(&mut self, g: Groups, _: &mut Rng, a: &mut [f32], c: &mut [f32], _: &mut [f32]) {
        if g.actor {
            a.fill(0.0);
            a[0] = self.goal;
        }
        if g.critic {
            c.fill(0.0);
            c[0] = self.goal;
            c[1] = self.t as f32 / 8.0;
        }
    }
    fn end_episode(&mut self, _: bool, _: &mut Rng) {}
    fn beta(&self) -> f32 {
        0.0
    }
    fn level(&self) -> u32 {
        0
    }
}

/// Mean episode return of the first and the 25th iteration. Without learning the return stays
/// near `−8 (σ² + E g²) ≈ −4.7`; the optimum is 0. (libtorch's generator is global, so tests
/// that run beside this one change its draws; the bounds leave room for that.)
fn bandit_return(algorithm: Algorithm, distortion: Distortion) -> (f64, f64) {
    let _rng = torch_rng();
    tch::set_num_threads(1);
    let mut cfg =
        TrainConfig::preset(ramm_core::obs::Task::Navigation, algorithm, distortion, Profile::Cpu);
    cfg.runner.envs = 16;
    cfg.runner.steps_per_env = 16;
    cfg.ppo.minibatches = 2;
    cfg.ppo.epochs = 3;
    if let Some(d) = &mut cfg.dppo {
        d.quantiles = 32;
    }
    cfg.model.critic_hidden = [32, 32, 32];
    cfg.ppo.entropy_coef = 0.0;
    cfg.model.init_noise_std = 0.5;
    let tasks = (0..cfg.runner.envs).map(|_| Bandit { goal: 0.0, t: 0 }).collect();
    let env = VecEnv::new(tasks, 7, Groups::TEACHER);
    let mut l = ppo::Learner::new(cfg, NAV_TEACHER_CPU, env);
    let mean = |l: &ppo::Learner<Bandit>| {
        l.episodes.iter().map(|e| f64::from(e.ret)).sum::<f64>() / l.episodes.len().max(1) as f64
    };
    l.iterate();
    let first = mean(&l);
    for _ in 0..24 {
        l.iterate();
    }
    eprintln!("{algorithm:?} {distortion:?}: mean return {first:.3} → {:.3}", mean(&l));
    (first, mean(&l))
}

#[test]
fn ppo_learns_a_trivial_task() {
    let (first, last) = bandit_return(Algorithm::Ppo, Distortion::Neutral);
    assert!(last > first + 2.0 && last > -2.0, "return {first:.3} → {last:.3}");
}

#[test]
fn dppo_wang_learns_a_trivial_task() {
    let (first, last) = bandit_return(Algorithm::Dppo, Distortion::Wang);
    assert!(last > first + 2.0 && last > -2.0, "return {first:.3} → {last:.3}");
}

/// An untrained navigation teacher whose output layer is redrawn as N(0, `scale`²): its variables
/// and its exported blob.
fn teacher(scale: f64) -> (nn::VarStore, export::AlignedBlob) {
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let _t = Actor::new(&(vs.root() / "actor"), NAV_TEACHER_CPU, 1.0, [-20.0, 4.0]);
    tch::no_grad(|| {
        for (name, mut t) in vs.variables() {
            if name.starts_with("actor.mlp.2") {
                t.copy_(&(Tensor::randn_like(&t) * scale));
            }
        }
    });
    let bytes = export::blob_bytes(&vs.variables(), "actor", &NAV_TEACHER_CPU).unwrap();
    (vs, export::AlignedBlob::new(&bytes))
}

/// Distillation: the student's head starts as the teacher's (shared LSTM columns, MLP,
/// normaliser); phase A steps with the teacher and trains only the encoder; phase B trains all;
/// every rollout step gets a gradient (no dropped remainder); the imitation loss falls.
#[test]
fn distillation_copies_the_head_keeps_every_step_and_lowers_the_loss() {
    let _rng = torch_rng();
    use ramm_core::arch::NAV_STUDENT_CPU;
    use ramm_sim::env::nav::NavTask;
    use ramm_train::distill::{DistillConfig, Distiller};
    tch::set_num_threads(1);
    tch::manual_seed(3);
    // A teacher blob: an untrained actor with a large output layer.
    let (vs, aligned) = teacher(0.3);
    let blob = Blob::parse(aligned.bytes()).unwrap();
    let mut cfg = DistillConfig::default();
    (cfg.runner.envs, cfg.runner.steps_per_env, cfg.runner.iterations) = (4, 20, 8);
    (cfg.dagger.gradient_length, cfg.dagger.phase_a_iterations) = (15, 4);
    let env = VecEnv::new(NavTask::many(&cfg.nav, cfg.runner.envs), 5, Groups::DISTILL);
    let mut d = Distiller::new(cfg, &blob, env).unwrap();
    // The head was copied: the MLP and the LSTM's recurrent weights are the teacher's, the input
    // weights the teacher's first columns (encoder features, then the shared proprio).
    let sv = d.vs.variables();
    let tv = vs.variables();
    let same = |a: &str, b: &str| (&sv[a] - &tv[b]).abs().max().double_value(&[]);
    assert_eq!(same("student.mlp.2.weight", "actor.mlp.2.weight"), 0.0);
    assert_eq!(same("student.lstm.weight_hh_l0", "actor.lstm.weight_hh_l0"), 0.0);
    let cols = NAV_STUDENT_CPU.lstm_input() as i64;
    let d_ih = (&sv["student.lstm.weight_ih_l0"]
        - tv["actor.lstm.weight_ih_l0"].narrow(1, 0, cols))
    .abs()
    .max()
    .double_value(&[]);
    assert_eq!(d_ih, 0.0);
    let head_before = sv["student.mlp.0.weight"].copy();
    let enc_before = sv["student.encoder.conv0.weight"].copy();
    let mut losses = Vec::new();
    for i in 0..8 {
        let (s, _) = d.iterate();
        assert_eq!(s.phase_b, i >= 4);
        assert_eq!(s.chunks, 2, "20 steps in chunks of 15: 15 + 5, none dropped");
        losses.push(s.loss);
        let sv = d.vs.variables();
        let head_moved = (&sv["student.mlp.0.weight"] - &head_before).abs().max().double_value(&[]);
        if i < 4 {
            assert_eq!(head_moved, 0.0, "phase A must not change the head");
        } else {
            assert!(head_moved > 0.0, "phase B trains the head");
        }
    }
    let enc_moved = (&d.vs.variables()["student.encoder.conv0.weight"] - &enc_before)
        .abs()
        .max()
        .double_value(&[]);
    assert!(enc_moved > 0.0);
    eprintln!("distillation: losses per iteration {losses:.5?}");
    // Learning moves the right way: replaying one recorded rollout lowers the loss on it, in
    // phase A (encoder only) and in phase B (everything).
    for phase_b in [false, true] {
        let ro = d.collect(phase_b);
        let before = d.loss(&ro);
        for _ in 0..20 {
            d.train_on(&ro, phase_b);
        }
        let after = d.loss(&ro);
        eprintln!(
            "phase {}: loss on one rollout {before:.5} → {after:.5}",
            if phase_b { 'B' } else { 'A' }
        );
        assert!(after < 0.6 * before, "phase B {phase_b}: {before} → {after}");
    }
}

/// DAgger's rollout (a regression test of the first version, whose student acted with its mean
/// and whose labels were the teacher's raw outputs): labels are clipped to `[−1, 1]`, which is
/// all post-processing keeps of an action; a student with action noise steps the envs
/// differently from the same student acting with its mean, and the noise is reproducible.
#[test]
fn dagger_labels_are_clipped_and_the_acting_student_samples() {
    let _rng = torch_rng();
    use ramm_sim::env::nav::NavTask;
    use ramm_train::distill::{DistillConfig, Distiller};
    tch::set_num_threads(1);
    tch::manual_seed(4);
    // A teacher whose outputs reach well beyond ±1.
    let (_, aligned) = teacher(5.0);
    let blob = Blob::parse(aligned.bytes()).unwrap();
    let rollout = |noise: f32| {
        let mut cfg = DistillConfig::default();
        (cfg.runner.envs, cfg.runner.steps_per_env) = (3, 6);
        cfg.dagger.student_noise_std = noise;
        let env = VecEnv::new(NavTask::many(&cfg.nav, cfg.runner.envs), 5, Groups::DISTILL);
        let mut d = Distiller::new(cfg, &blob, env).unwrap();
        d.collect(true)
    };
    let mean = rollout(0.0);
    let labels = mean.labels();
    assert!(labels.iter().all(|a| (-1.0..=1.0).contains(a)), "labels are clipped");
    let saturated = labels.iter().filter(|a| a.abs() == 1.0).count();
    assert!(saturated > labels.len() / 4, "the teacher saturates: {saturated} of {}", labels.len());
    let noisy = rollout(0.1);
    let row = mean.obs().len() / 6;
    assert_eq!(mean.obs()[..row], noisy.obs()[..row], "the same first observation");
    assert_ne!(mean.obs()[row..], noisy.obs()[row..], "noise moves the robot elsewhere");
    assert_eq!(noisy.obs(), rollout(0.1).obs(), "the noise is reproducible");
}

/// A recurrent minibatch with dones at the first, a middle and the last step: the action means
/// of `Actor::trajectories` (encoder and head on the real steps only, zeros at the padding)
/// equal stepping each trajectory alone from its stored state, and so do the gradients of a
/// loss over them with respect to every actor variable.
#[test]
fn trajectories_equal_stepping_each_trajectory_values_and_gradients() {
    use ramm_train::recurrent::Plan;
    let _rng = torch_rng();
    tch::set_num_threads(1);
    tch::manual_seed(11);
    let spec = NAV_TEACHER_CPU;
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let actor = Actor::new(&(vs.root() / "actor"), spec, 1.0, [-20.0, 4.0]);
    let (t, e, h) = (7usize, 3usize, spec.hidden);
    let mut dones = vec![false; t * e];
    dones[0] = true; // env 0 at t = 0
    dones[3 * e + 1] = true; // env 1 in the middle
    dones[(t - 1) * e + 2] = true; // env 2 at the last step
    dones[e] = true; // env 0 again at t = 1
    let plan = Plan::new(&dones, t, e, &[2, 0, 1]);
    assert!(plan.max_len * plan.len() > plan.valid.len(), "the plan must have padding");
    let mut s = 3;
    let obs = Tensor::from_slice(&random(&mut s, t * e * spec.obs_len(), 1.0))
        .view([(t * e) as i64, spec.obs_len() as i64]);
    let h_all = Tensor::from_slice(&random(&mut s, t * e * h, 0.5)).view([(t * e) as i64, -1]);
    let c_all = Tensor::from_slice(&random(&mut s, t * e * h, 0.5)).view([(t * e) as i64, -1]);
    let weights = Tensor::from_slice(&random(&mut s, plan.valid.len() * spec.actions, 1.0))
        .view([plan.valid.len() as i64, spec.actions as i64]);
    let idx = |v: &[i64]| Tensor::from_slice(v);
    let grads = |loss: Tensor| -> Vec<Vec<f32>> {
        let mut vars: Vec<_> = vs.trainable_variables();
        vars.iter_mut().for_each(|v| v.zero_grad());
        loss.backward();
        // log_std does not reach the means: its gradient stays undefined in both.
        vars.iter().map(|v| if v.grad().defined() { vec(&v.grad()) } else { Vec::new() }).collect()
    };
    let start = idx(&plan.start_src);
    let state = nn::LSTMState((
        h_all.index_select(0, &start).unsqueeze(0),
        c_all.index_select(0, &start).unsqueeze(0),
    ));
    let fast = actor.trajectories(
        &obs.index_select(0, &idx(&plan.valid_src)),
        &idx(&plan.valid),
        (plan.max_len as i64, plan.len() as i64),
        &state,
    );
    let g_fast = grads((&fast * &weights).sum(Kind::Float));
    // Reference: each trajectory stepped alone, in the plan's valid order.
    let mut rows = Vec::new();
    for tr in &plan.trajectories {
        let first = (tr.start * e + tr.env) as i64;
        let mut st = nn::LSTMState((
            h_all.narrow(0, first, 1).unsqueeze(0),
            c_all.narrow(0, first, 1).unsqueeze(0),
        ));
        for l in 0..tr.len {
            let row = ((tr.start + l) * e + tr.env) as i64;
            let (mu, next) = actor.step(&obs.narrow(0, row, 1), &st);
            rows.push(mu);
            st = next;
        }
    }
    let slow = Tensor::cat(&rows, 0);
    let g_slow = grads((&slow * &weights).sum(Kind::Float));
    let d = max_abs_diff(vec(&fast).iter().zip(&vec(&slow)));
    assert!(d < 1e-5, "action means differ by {d}");
    for (k, (a, b)) in g_fast.iter().zip(&g_slow).enumerate() {
        let d = max_abs_diff(a.iter().zip(b));
        let scale = b.iter().fold(0.0f32, |m, x| m.max(x.abs())).max(1e-3);
        assert!(d <= 1e-4 * scale, "gradient of variable {k} differs by {d} (scale {scale})");
    }
}
