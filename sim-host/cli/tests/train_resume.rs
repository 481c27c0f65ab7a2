//! `ramm train` killed with SIGKILL resumes from its checkpoint losing at most one iteration; a
//! restored learner equals the one that saved it bit for bit; a corrupt or truncated checkpoint
//! is a clear error. Built with the `train` feature only.
#![cfg(feature = "train")]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TINY: &str = "[runner]\nenvs = 4\nsteps_per_env = 8\ncheckpoint_every = 1\nthreads = 1\n\
[ppo]\nepochs = 1\nminibatches = 1\n[dppo]\nquantiles = 16\n[model]\ncritic_hidden = [16, 16, 16]\n\
[nav]\nepisode_steps = 30\n";

fn ramm(dir: &Path, extra: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_ramm"));
    c.args(["train", "--quiet", "--config"])
        .arg(dir.join("tiny.toml"))
        .arg("--out")
        .arg(dir.join("run"));
    c.args(extra);
    c
}

fn iterations_logged(dir: &Path) -> Vec<u32> {
    std::fs::read_to_string(dir.join("run/log.csv"))
        .unwrap_or_default()
        .lines()
        .skip(1)
        .filter_map(|l| l.split(',').next()?.parse().ok())
        .collect()
}

fn temp_dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("ramm-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    std::fs::write(d.join("tiny.toml"), TINY).unwrap();
    d
}

#[test]
fn a_run_killed_with_sigkill_resumes_losing_at_most_one_iteration() {
    let dir = temp_dir("resume");
    let mut child = ramm(&dir, &["--iterations", "400"]).stdout(Stdio::null()).spawn().unwrap();
    let t0 = Instant::now();
    while iterations_logged(&dir).len() < 3 {
        assert!(t0.elapsed() < Duration::from_secs(120), "the run made no progress");
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    let before = iterations_logged(&dir);
    let killed_at = *before.last().unwrap();
    let out = ramm(&dir, &["--resume"]).output().unwrap();
    assert!(out.status.success(), "resume failed: {}", String::from_utf8_lossy(&out.stderr));
    // The saved config (400 iterations) is the resumed run's; it ran to the end.
    let after = iterations_logged(&dir);
    assert_eq!(after, (1..=400).collect::<Vec<u32>>(), "every iteration once, in order");
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert!(stdout.contains("iterations 400"), "{stdout}");
    // At most one iteration was lost: the checkpoint held the last logged iteration or the
    // one before it (a kill during the write keeps the previous file).
    let from: u32 = stdout
        .lines()
        .find_map(|l| l.strip_prefix("resumed from the checkpoint of iteration "))
        .and_then(|k| k.trim().parse().ok())
        .unwrap_or_else(|| panic!("no resume line in {stdout}"));
    assert!(
        from + 1 >= killed_at && from <= killed_at,
        "killed after {killed_at}, resumed from {from}"
    );
    assert!(dir.join("run/nav-teacher-cpu.rmw").exists() && dir.join("run/curves.png").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

/// A finished run continues with `--resume --iterations N` to N iterations, the new length is
/// saved in its config, and a plain `--resume` afterwards has nothing left to do.
#[test]
fn a_finished_run_is_lengthened_by_resume_with_iterations() {
    let dir = temp_dir("lengthen");
    let out = ramm(&dir, &["--iterations", "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(iterations_logged(&dir), [1, 2]);
    let out = ramm(&dir, &["--resume", "--iterations", "4"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(iterations_logged(&dir), [1, 2, 3, 4]);
    let saved = std::fs::read_to_string(dir.join("run/config.toml")).unwrap();
    assert!(saved.contains("iterations = 4\n"), "{saved}");
    let out = ramm(&dir, &["--resume"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(iterations_logged(&dir), [1, 2, 3, 4], "the saved length holds");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_corrupt_checkpoint_is_a_clear_error() {
    let dir = temp_dir("corrupt");
    let out = ramm(&dir, &["--iterations", "2"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let path = dir.join("run/checkpoint.ckpt");
    let good = std::fs::read(&path).unwrap();
    let mut flipped = good.clone();
    let k = flipped.len() / 2;
    flipped[k] ^= 0x40;
    for (bytes, want) in [
        (flipped, "CRC-32"),
        (good[..good.len() - 100].to_vec(), "truncated"),
        (b"not a checkpoint at all, really".to_vec(), "bad magic"),
    ] {
        std::fs::write(&path, &bytes).unwrap();
        let out = ramm(&dir, &["--resume"]).output().unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "a corrupt checkpoint must not resume");
        assert!(err.contains("corrupt") && err.contains(want), "{err}");
    }
    // Starting a new run over an existing one is refused instead of overwriting it.
    std::fs::write(&path, &good).unwrap();
    let out = ramm(&dir, &["--iterations", "2"]).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("--resume"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// Every tensor of `vs` by name, as raw values.
fn variables(vs: &tch::nn::VarStore) -> Vec<(String, Vec<f32>)> {
    let mut v: Vec<(String, Vec<f32>)> = vs
        .variables()
        .into_iter()
        .map(|(k, t)| (k, Vec::<f32>::try_from(t.detach().contiguous().view([-1])).unwrap()))
        .collect();
    v.sort_by(|a, b| a.0.cmp(&b.0));
    v
}

/// The names of the variables whose bits differ between `a` and `b` (all of them if the names
/// differ).
fn differing(a: &tch::nn::VarStore, b: &tch::nn::VarStore) -> Vec<String> {
    let (va, vb) = (variables(a), variables(b));
    let same_bits = |x: &[f32], y: &[f32]| {
        x.len() == y.len() && x.iter().zip(y).all(|(p, q)| p.to_bits() == q.to_bits())
    };
    if va.iter().map(|v| &v.0).ne(vb.iter().map(|v| &v.0)) {
        return va.into_iter().map(|v| v.0).collect();
    }
    va.iter().zip(&vb).filter(|(x, y)| !same_bits(&x.1, &y.1)).map(|(x, _)| x.0.clone()).collect()
}

/// A fresh learner of the tiny navigation run, on one libtorch thread.
fn learner() -> ramm_train::ppo::Learner<ramm_sim::env::nav::NavTask> {
    use ramm_sim::env::nav::NavTask;
    use ramm_sim::env::vec_env::{Groups, VecEnv};
    use ramm_train::config::TrainConfig;
    use ramm_train::ppo::Learner;
    tch::set_num_threads(1);
    let cfg = TrainConfig::default().overlay(TINY).unwrap();
    let spec = ramm_train::runner::teacher_spec(&cfg);
    let env = VecEnv::new(NavTask::many(&cfg.nav, cfg.runner.envs), 1, Groups::TEACHER);
    Learner::new(cfg, spec, env)
}

/// What a resume must restore, compared bit for bit with the learner that wrote the checkpoint:
/// the variables, the Adam moments (through the update they drive), the step count, the
/// learning rate, the normalisers, the curriculum and the iteration. Then both learners run the
/// same update on the same synthetic rollout and must end with the same bits: a moment, a
/// step count (Adam's bias correction) or a normaliser (the networks' inputs) left out of the
/// checkpoint makes the two diverge here.
///
/// A resumed *run* is not the same bits as an uninterrupted one, by design: the envs start
/// fresh episodes (their mid-episode physics state is not in the checkpoint). That this is the
/// only difference is the next test's.
#[test]
fn a_restored_learner_equals_the_one_that_saved_it_bit_for_bit() {
    use ramm_train::runner;
    let mut a = learner();
    for _ in 0..3 {
        a.iterate();
    }
    // Levels a fresh learner does not have (the tiny run stays at level 0 on its own).
    a.env.restore_levels(&[3, 1, 4, 1]);
    assert_ne!(a.env.levels(), learner().env.levels());
    let dir = temp_dir("restore");
    let path = dir.join("checkpoint.ckpt");
    runner::save(&a, &path, 1.0, 96).unwrap();
    let mut b = learner();
    assert!(!differing(&a.vs, &b.vs).is_empty(), "a fresh learner differs");
    runner::load(&mut b, &path).unwrap();
    assert_eq!(differing(&a.vs, &b.vs), Vec::<String>::new(), "variables restored");
    assert_eq!((b.iteration, b.adam.steps), (a.iteration, a.adam.steps));
    assert_eq!(b.adam.lr.to_bits(), a.adam.lr.to_bits(), "learning rate");
    assert_eq!((&b.actor_norm, &b.critic_norm), (&a.actor_norm, &a.critic_norm), "normalisers");
    assert_eq!(b.env.levels(), a.env.levels(), "curriculum levels");
    let sa = a.synthetic_update(7);
    let sb = b.synthetic_update(7);
    assert_eq!(differing(&a.vs, &b.vs), Vec::<String>::new(), "after one more update");
    assert_eq!(sa.value_loss.to_bits(), sb.value_loss.to_bits());
    assert_eq!(b.adam.lr.to_bits(), a.adam.lr.to_bits(), "adapted learning rate");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Interrupted and resumed equals uninterrupted, bit for bit, once the resumed learner is given
/// the episodes that were in progress: two identical runs go three iterations (and must agree —
/// the trainer is deterministic on one thread); one is saved, a fresh learner loads the
/// checkpoint and takes the saved learner's envs and recurrent state
/// ([`Learner::swap_episodes`]); then it and the uninterrupted run go two more iterations each,
/// collecting real rollouts with action noise, and every variable, the normalisers, Adam's
/// steps, the learning rate, the levels and the logged metrics must agree. So the checkpoint
/// holds everything else the run depends on: the action noise (drawn from the seed and the
/// iteration), the shuffles, the SR(λ) draws, Adam and the schedule.
#[test]
fn resumed_with_its_episodes_in_progress_a_run_equals_the_uninterrupted_one() {
    use ramm_train::ppo::IterStats;
    use ramm_train::runner;
    let metrics = |s: &IterStats| {
        [s.surrogate, s.value_loss, s.entropy, s.kl, s.grad_norm, s.lr].map(f64::to_bits)
    };
    let (mut straight, mut interrupted) = (learner(), learner());
    for _ in 0..3 {
        let (a, b) = (straight.iterate(), interrupted.iterate());
        assert_eq!(metrics(&a), metrics(&b), "two identical runs differ: not deterministic");
    }
    let dir = temp_dir("equal");
    let path = dir.join("checkpoint.ckpt");
    runner::save(&interrupted, &path, 1.0, 96).unwrap();
    let mut resumed = learner();
    runner::load(&mut resumed, &path).unwrap();
    resumed.swap_episodes(&mut interrupted);
    drop(interrupted);
    for k in 0..2 {
        let (a, b) = (straight.iterate(), resumed.iterate());
        assert_eq!(metrics(&a), metrics(&b), "iteration {} after the resume", k + 1);
        assert_eq!(straight.episodes, resumed.episodes, "episodes ended, iteration {}", k + 1);
    }
    assert_eq!(differing(&straight.vs, &resumed.vs), Vec::<String>::new(), "variables");
    assert_eq!((resumed.iteration, resumed.adam.steps), (straight.iteration, straight.adam.steps));
    assert_eq!(resumed.adam.lr.to_bits(), straight.adam.lr.to_bits(), "learning rate");
    assert_eq!(
        (&resumed.actor_norm, &resumed.critic_norm),
        (&straight.actor_norm, &straight.critic_norm),
        "normalisers"
    );
    assert_eq!(resumed.env.levels(), straight.env.levels(), "curriculum levels");
    let _ = std::fs::remove_dir_all(&dir);
}
