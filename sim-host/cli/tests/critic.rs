//! `ramm critic` on a tiny pick DPPO-Wang run: the β-blind critic gives every β the same
//! distribution at the (shared) first step, and the Wang-distorted value falls as β rises; the
//! β-conditioned critic (`critic_beta = true`) learns a return distribution per β, which the
//! β-blind one cannot. Built with the `train` feature only.
#![cfg(feature = "train")]

use std::process::Command;

const TINY: &str = "[runner]\nenvs = 4\nsteps_per_env = 8\nthreads = 1\n[ppo]\nepochs = 1\n\
minibatches = 1\n[dppo]\nquantiles = 32\n[pick]\nepisode_steps = 40\n[model]\ncritic_hidden = [16, 16, 16]\n";

/// Trains a tiny pick run with `extra` config lines and writes its critic figure for β −1, 0
/// and 1; returns the run's temporary directory and the traces.
fn critic_figure(name: &str, extra: &str) -> (std::path::PathBuf, serde_json::Value) {
    let dir = std::env::temp_dir().join(format!("ramm-critic-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tiny.toml"), format!("{TINY}{extra}")).unwrap();
    let ramm = || Command::new(env!("CARGO_BIN_EXE_ramm"));
    let out = ramm()
        .args(["train", "--quiet", "--task", "pick", "--algo", "dppo-wang", "--iterations", "2"])
        .arg("--config")
        .arg(dir.join("tiny.toml"))
        .arg("--out")
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let out = ramm()
        .args(["critic", "--betas=-1,0,1", "--run"])
        .arg(dir.join("run"))
        .arg("--out")
        .arg(dir.join("critic"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(std::fs::metadata(dir.join("critic.png")).unwrap().len() > 1000);
    let text = std::fs::read_to_string(dir.join("critic.json")).unwrap();
    (dir, serde_json::from_str(&text).unwrap())
}

#[test]
fn the_critic_figure_of_a_tiny_pick_run() {
    let (dir, traces) = critic_figure("blind", "");
    let start = |k: usize| traces[k]["snapshots"][0].clone();
    for k in 0..3 {
        assert_eq!(start(k)["event"], "start");
        assert_eq!(start(k)["quantiles"].as_array().unwrap().len(), 32);
        assert_eq!(start(k)["quantiles"], start(0)["quantiles"], "β-blind critic, same state");
    }
    let v = |k: usize| start(k)["v_beta"].as_f64().unwrap();
    let mean = start(1)["mean"].as_f64().unwrap();
    assert!((v(1) - mean).abs() < 1e-4, "β = 0 is the mean: {} vs {mean}", v(1));
    assert!(v(0) > v(1) && v(1) > v(2), "Wang V_β falls with β: {} {} {}", v(0), v(1), v(2));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_beta_conditioned_run_trains_resumes_and_gives_each_beta_its_own_distribution() {
    let (dir, traces) = critic_figure("beta", "critic_beta = true\n");
    let start = |k: usize| traces[k]["snapshots"][0]["quantiles"].clone();
    assert_eq!(start(0).as_array().unwrap().len(), 32);
    assert_ne!(start(0), start(2), "β is an input: same state, other β, other distribution");
    // The saved config keeps the option, so the run resumes with the same critic.
    let out = Command::new(env!("CARGO_BIN_EXE_ramm"))
        .args(["train", "--quiet", "--resume", "--iterations", "3", "--out"])
        .arg(dir.join("run"))
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Learning moves the right way: fitted by the quantile loss to returns whose distribution
/// depends on β (centred at 2β), the β-conditioned critic separates the ends of the β range
/// and the β-blind one, seeing one state for all of them, can only learn the mixture.
#[test]
fn only_the_beta_conditioned_critic_learns_a_beta_dependent_return() {
    use ramm_core::arch::{PolicySpec, Profile};
    use ramm_core::obs::{Role, Task};
    use ramm_train::{adam::Adam, loss, model::Critic};
    use tch::{Kind, Tensor, nn};
    tch::manual_seed(7);
    tch::set_num_threads(1);
    let spec = PolicySpec::new(Task::Navigation, Role::Teacher, Profile::Cpu);
    let enc = ramm_train::ppo::teacher_encoder(&spec);
    let obs_len = ramm_core::obs::nav::CRITIC_LEN;
    let (rows, quantiles) = (64i64, 16i64);
    let fit = |beta_input: bool| {
        let vs = nn::VarStore::new(tch::Device::Cpu);
        let critic = Critic::new(&vs.root(), obs_len, &enc, [32, 32, 32], 16, beta_input);
        let params: Vec<_> =
            vs.variables().into_iter().filter(|(_, t)| t.requires_grad()).collect();
        let mut adam = Adam::new(params, 3e-3);
        // One state for every row: what separates the rows is β alone.
        let obs = (Tensor::randn([1, obs_len as i64], (Kind::Float, tch::Device::Cpu)) * 0.1)
            .repeat([rows, 1]);
        let betas = Tensor::linspace(-1.0, 1.0, rows, (Kind::Float, tch::Device::Cpu));
        for _ in 0..300 {
            let samples = Tensor::randn([rows, quantiles], (Kind::Float, tch::Device::Cpu)) * 0.3;
            let targets = samples + betas.view([-1, 1]) * 2.0;
            let out = critic.forward(&obs, beta_input.then_some(&betas));
            adam.zero_grad();
            loss::quantile_l1(&out, &targets).backward();
            adam.step();
        }
        let out = tch::no_grad(|| critic.forward(&obs, beta_input.then_some(&betas)));
        let mean = out.mean_dim(-1, false, Kind::Float);
        mean.double_value(&[rows - 1]) - mean.double_value(&[0])
    };
    let (with, without) = (fit(true), fit(false));
    assert!(with > 3.0, "β-conditioned: mean at β = +1 minus at −1 is {with} (4 expected)");
    assert!(without.abs() < 1e-4, "β-blind: {without} (it sees no β, one state)");
}
