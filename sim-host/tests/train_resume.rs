//! `ramm train` killed with SIGKILL resumes from its checkpoint losing at most one iteration;
//! a corrupt or truncated checkpoint is a clear error. Built with the `train` feature only.
#![cfg(feature = "train")]

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const TINY: &str = "envs = 4\nsteps_per_env = 8\nepochs = 1\nminibatches = 1\nquantiles = 16\n\
critic_hidden = [16, 16, 16]\ncheckpoint_every = 1\nthreads = 1\n[nav]\nepisode_steps = 30\n";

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
