//! The fused critic (`train::dense`: DPPO's value loss and its gradient in Rust) against
//! libtorch's autograd through the same critic, with and without β as an input, and against
//! itself on other thread counts. Built with the `train` feature only.
#![cfg(feature = "torch")]

mod torch_support;

use ramm_core::arch::{ALL, NAV_TEACHER_CPU, PolicySpec};
use ramm_train::dense::matmul;
use ramm_train::loss::SortedTargets;
use ramm_train::model::Critic;
use ramm_train::normaliser::Normaliser;
use ramm_train::ppo::teacher_encoder;
use tch::{Tensor, nn};
use torch_support::{random, vec};

/// A critic of `spec`'s teacher with random weights, a non-trivial normaliser, `rows`
/// observations, `t` target rows of `n` quantiles and a row index per observation.
struct Case {
    vs: nn::VarStore,
    critic: Critic,
    obs: Vec<f32>,
    betas: Option<Vec<f32>>,
    targets: Tensor,
    rows: Vec<i64>,
}

fn case(spec: &PolicySpec, beta: bool, rows: usize, n: usize, seed: u64) -> Case {
    tch::manual_seed(seed as i64);
    let enc = teacher_encoder(spec);
    let state = 30;
    let obs_len = state + enc.image.len();
    let vs = nn::VarStore::new(tch::Device::Cpu);
    let mut critic = Critic::new(&(vs.root() / "critic"), obs_len, &enc, [48, 40, 24], n, beta);
    critic.fuse_encoder();
    let mut s = seed;
    let mut norm = Normaliser::new(state, u64::MAX);
    norm.update(&random(&mut s, 50 * state, 3.0), state, 0);
    critic.norm.set(&norm);
    let obs = random(&mut s, rows * obs_len, 1.0);
    let betas = beta.then(|| random(&mut s, rows, 1.0));
    let t = rows + 7;
    let targets = Tensor::from_slice(&random(&mut s, t * n, 2.0)).view([t as i64, n as i64]);
    let rows_idx = (0..rows).map(|i| ((i * 5 + 3) % t) as i64).collect();
    Case { vs, critic, obs, betas, targets, rows: rows_idx }
}

/// The gradient of every critic variable after `f` ran its backward pass.
fn grads(vs: &nn::VarStore, f: impl FnOnce()) -> Vec<(String, Vec<f32>)> {
    let mut vars = vs.variables();
    vars.values_mut().for_each(|v| {
        if v.requires_grad() {
            v.zero_grad()
        }
    });
    f();
    let mut out: Vec<(String, Vec<f32>)> = vars
        .into_iter()
        .filter(|(_, v)| v.requires_grad())
        .map(|(k, v)| (k, vec(&v.grad())))
        .collect();
    out.sort_by(|a, b| a.0.cmp(&b.0));
    out
}

fn check(spec: &PolicySpec, beta: bool) {
    let (rows, n, coef) = (70, 20, 0.75);
    let c = case(spec, beta, rows, n, 41);
    let q = SortedTargets::new(&c.targets);
    let obs_len = c.obs.len() / rows;
    // libtorch: the critic's graph, the loss, its backward and the fused encoder's.
    let mut torch_loss = 0.0;
    let g_torch = grads(&c.vs, || {
        let obs = Tensor::from_slice(&c.obs).view([rows as i64, obs_len as i64]);
        let b = c.betas.as_ref().map(|b| Tensor::from_slice(b));
        let out = c.critic.forward(&obs, b.as_ref());
        let loss = q.loss(&out, &c.rows);
        torch_loss = loss.double_value(&[]);
        (loss * coef).backward();
        c.critic.encoder_backward();
    });
    let fused = c.critic.fused();
    let (loss, tape) = fused.loss(&c.obs, c.betas.as_deref(), &q, &c.rows);
    let g_fused = grads(&c.vs, || c.critic.add_grads(&fused.backward(&tape, coef as f32)));
    assert!(
        (loss - torch_loss).abs() <= 1e-5 * torch_loss.abs().max(1.0),
        "loss {loss} against libtorch's {torch_loss}"
    );
    assert_eq!(g_fused.len(), g_torch.len());
    // Every trainable variable of the critic gets a gradient (none is left out).
    assert!(g_torch.len() >= 2 * (2 + 1 + 3 + 1), "{} variables", g_torch.len());
    for ((name, a), (_, b)) in g_fused.iter().zip(&g_torch) {
        let scale = b.iter().fold(0.0f32, |m, x| m.max(x.abs()));
        assert!(scale > 0.0, "{name}: libtorch's gradient is zero");
        let d = a.iter().zip(b).fold(0.0f32, |m, (x, y)| m.max((x - y).abs()));
        assert!(d <= 2e-4 * scale, "{name}: gradients differ by {d} (scale {scale})");
    }
}

#[test]
fn the_fused_critic_equals_libtorch_loss_and_gradients() {
    // Every teacher of both tasks and profiles (their critics' encoders).
    for spec in ALL.iter().filter(|s| s.role == ramm_core::obs::Role::Teacher) {
        check(spec, false);
    }
}

#[test]
fn the_fused_critic_equals_libtorch_with_beta_as_an_input() {
    check(&NAV_TEACHER_CPU, true);
}

#[test]
fn the_fused_critic_gives_the_same_bits_on_one_and_three_threads() {
    let c = case(&NAV_TEACHER_CPU, true, 150, 20, 7);
    let q = SortedTargets::new(&c.targets);
    let fused = c.critic.fused();
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let (loss, tape) = fused.loss(&c.obs, c.betas.as_deref(), &q, &c.rows);
            let g = fused.backward(&tape, 1.0);
            let mut all = vec![loss as f32];
            all.extend(g.out.w.iter().chain(&g.out.b).chain(&g.fc.w));
            for h in &g.hidden {
                all.extend(h.w.iter().chain(&h.b));
            }
            for w in &g.convs.weights {
                all.extend(w);
            }
            all.iter().map(|v| v.to_bits()).collect::<Vec<u32>>()
        })
    };
    assert_eq!(run(1), run(3));
}

/// `matmul` in all four transpose combinations, odd sizes, with and without accumulation,
/// against the plain triple loop.
#[test]
fn matmul_equals_the_triple_loop() {
    let mut s = 5;
    for &(m, k, n) in &[(1, 1, 1), (7, 3, 5), (130, 17, 9), (3, 200, 66)] {
        for (a_t, b_t) in [(false, false), (true, false), (false, true), (true, true)] {
            let a = random(&mut s, m * k, 1.0);
            let b = random(&mut s, k * n, 1.0);
            let c0 = random(&mut s, m * n, 1.0);
            for accumulate in [false, true] {
                let mut c = c0.clone();
                matmul((m, k, n), &a, a_t, &b, b_t, &mut c, accumulate);
                for i in 0..m {
                    for j in 0..n {
                        let mut want = if accumulate { f64::from(c0[i * n + j]) } else { 0.0 };
                        for p in 0..k {
                            let x = if a_t { a[p * m + i] } else { a[i * k + p] };
                            let y = if b_t { b[j * k + p] } else { b[p * n + j] };
                            want += f64::from(x) * f64::from(y);
                        }
                        let got = f64::from(c[i * n + j]);
                        assert!(
                            (got - want).abs() <= 1e-4 * (1.0 + want.abs()),
                            "({m},{k},{n}) a_t {a_t} b_t {b_t} acc {accumulate}: [{i},{j}] {got} vs {want}"
                        );
                    }
                }
            }
        }
    }
}
