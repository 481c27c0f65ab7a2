//! `ramm eval --record`: the evaluation written into a policy's manifest, and the refusals.

use ramm_host::policy_file::PolicyFile;
use ramm_testkit::shipped_blob as shipped;

/// `ramm eval --record` copies the summary and writes each policy's headline results into its
/// manifest, which still checks against the blob.
#[test]
fn record_writes_the_evaluation_into_the_manifest() {
    let dir = std::env::temp_dir().join(format!("ramm-eval-record-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    for ext in ["rmw", "json"] {
        let name = format!("nav-teacher-cpu.{ext}");
        std::fs::copy(shipped(&format!("nav-teacher-cpu-wang.{ext}")), dir.join(&name)).unwrap();
    }
    // Run from the directory: --record takes a relative path (the manifest records it).
    let eval = |rollouts: &str, out: &str, record: &str, extra: &[&str]| {
        std::process::Command::new(env!("CARGO_BIN_EXE_ramm"))
            .current_dir(&dir)
            .args(["eval", "--instances", "1", "--rollouts", rollouts, "--reps", "10"])
            .args(["--policy", "t=nav-teacher-cpu.rmw", "--out", out, "--record", record])
            .args(extra)
            .output()
            .unwrap()
    };
    // The copied manifest holds the shipped 800-episode evaluation: replacing it takes --force.
    let e = String::from_utf8_lossy(&eval("2", "eval", "recorded/summary.json", &[]).stderr)
        .into_owned();
    assert!(e.contains("holds an evaluation of 800 episodes per β; this one has 2"), "{e}");
    let out = eval("2", "eval", "recorded/summary.json", &["--force"]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(dir.join("recorded/summary.json").exists());
    let text = std::fs::read(dir.join("nav-teacher-cpu.json")).unwrap();
    let m = ramm_core::weights::Manifest::parse(&text).unwrap();
    let e = m.evaluation.expect("an evaluation");
    assert_eq!(e.episodes, 2);
    assert_eq!(e.betas, [-1.0, -0.5, 0.0, 0.5, 1.0]);
    assert!(e.success.iter().chain(&e.collision).all(|v| (0.0..=1.0).contains(v)));
    let policy = PolicyFile::load("t", &dir.join("nav-teacher-cpu.rmw")).unwrap();
    assert_eq!(policy.risk.distortion, ramm_core::risk::Distortion::Wang);
    // Refused before any rollout: a smaller evaluation over the recorded one, an absolute
    // record path, an --out directory that already holds files.
    let stderr = |o: std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let e = stderr(eval("1", "eval-2", "recorded/summary.json", &[]));
    assert!(e.contains("holds an evaluation of 2 episodes per β; this one has 1"), "{e}");
    let abs = dir.join("abs.json");
    let e = stderr(eval("2", "eval-2", abs.to_str().unwrap(), &[]));
    assert!(e.contains("must be relative"), "{e}");
    let e = stderr(eval("2", "eval", "recorded/summary.json", &[]));
    assert!(e.contains("already holds files"), "{e}");
    assert!(!dir.join("eval-2").exists(), "nothing was written");
    let out = eval("1", "eval", "recorded/summary.json", &["--force"]);
    assert!(out.status.success(), "--force replaces: {}", stderr(out));
    let _ = std::fs::remove_dir_all(&dir);
}
