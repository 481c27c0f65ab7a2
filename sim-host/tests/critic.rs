//! `ramm critic` on a tiny pick DPPO-Wang run: the β-blind critic gives every β the same
//! distribution at the (shared) first step, and the Wang-distorted value falls as β rises.
//! Built with the `train` feature only.
#![cfg(feature = "train")]

use std::process::Command;

const TINY: &str = "envs = 4\nsteps_per_env = 8\nepochs = 1\nminibatches = 1\nquantiles = 32\n\
critic_hidden = [16, 16, 16]\nthreads = 1\n[pick]\nepisode_steps = 40\n";

#[test]
fn the_critic_figure_of_a_tiny_pick_run() {
    let dir = std::env::temp_dir().join(format!("ramm-critic-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("tiny.toml"), TINY).unwrap();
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
    let traces: serde_json::Value = serde_json::from_str(&text).unwrap();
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
