//! Command-line parsing of β lists: negative values in the documented form (`--betas -1,0,1`),
//! and non-finite or malformed values refused before any work, naming the value.

use std::process::Command;

fn ramm(args: &[&str]) -> (bool, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_ramm")).args(args).output().unwrap();
    (out.status.success(), String::from_utf8_lossy(&out.stderr).into_owned())
}

#[test]
fn negative_betas_parse_and_non_finite_ones_are_refused() {
    // Parsing passes; the missing policy file is the first error.
    let (ok, err) = ramm(&["eval", "--policy", "no-such-manifest.json", "--betas", "-1,-0.5,0,1"]);
    assert!(!ok && !err.contains("unexpected argument") && !err.contains("--betas"), "{err}");
    for (bad, says) in
        [("nan", "not a finite number"), ("-inf", "not a finite number"), ("-1,x", "\"x\"")]
    {
        for cmd in ["run", "eval"] {
            let mut args = vec![cmd, "--betas", bad];
            if cmd == "eval" {
                args.extend(["--policy", "no-such-manifest.json"]);
            }
            let (ok, err) = ramm(&args);
            assert!(!ok && err.contains("--betas") && err.contains(says), "{cmd} {bad}: {err}");
        }
    }
}

/// Counts that would allocate gigabytes or never finish, and non-finite config fields, are
/// refused before any work, naming the flag or the field.
#[test]
fn sizes_and_non_finite_config_fields_are_refused_up_front() {
    let policy = ["--policy", "no-such-manifest.json"];
    for (args, says) in [
        (vec!["--reps", "4294967295"], "--reps 4294967295 must be in 1..=100000"),
        (vec!["--reps", "0"], "--reps 0"),
        (vec!["--instances", "100000", "--rollouts", "100000"], "rollouts per β"),
        (vec!["--rollouts", "0"], "rollouts per β"),
    ] {
        let mut all = vec!["eval"];
        all.extend(&args);
        all.extend(policy);
        let t0 = std::time::Instant::now();
        let (ok, err) = ramm(&all);
        assert!(!ok && err.contains(says), "{args:?}: {err}");
        assert!(t0.elapsed().as_secs() < 30, "{args:?} refused only after {:?}", t0.elapsed());
    }
    let dir = std::env::temp_dir().join(format!("ramm-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (task, text, says) in [
        ("nav", "cylinder_z = inf\n", "cylinder_z = inf must be finite"),
        ("nav", "[reward]\nalive = nan\n", "reward.alive = NaN must be finite"),
        ("nav", "goal_z = [0.3, -inf]\n", "goal_z[1] = -inf must be finite"),
        ("nav", "episode_steps = 4294967295\n", "episode_steps = 4294967295 must be in 1..="),
        ("pick", "episode_steps = 4294967295\n", "episode_steps = 4294967295 must be in 1..="),
        ("pick", "[physics]\nsolver_iterations = 4294967295\n", "physics.solver_iterations"),
    ] {
        let p = dir.join("cfg.toml");
        std::fs::write(&p, text).unwrap();
        let (ok, err) =
            ramm(&["eval", "--task", task, "--config", p.to_str().unwrap(), "--policy", "x.json"]);
        assert!(!ok && err.contains(says), "{task} {text:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// `ramm export` never replaces a file that exists unless `--force`: the untrained export into
/// a directory of trained weights is refused before any work, and the old files stay.
#[test]
fn export_refuses_to_replace_files_without_force() {
    let dir = std::env::temp_dir().join(format!("ramm-cli-export-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let d = dir.to_str().unwrap();
    let args = ["export", "untrained", "--arch", "nav-student-cpu", "--out", d];
    let (ok, err) = ramm(&args);
    assert!(ok, "{err}");
    let blob = dir.join("nav-student-cpu.rmw");
    std::fs::write(&blob, b"trained weights").unwrap();
    let (ok, err) = ramm(&args);
    assert!(!ok && err.contains("exists; pass --force"), "{err}");
    assert_eq!(std::fs::read(&blob).unwrap(), b"trained weights", "the old file stays");
    let mut forced = args.to_vec();
    forced.push("--force");
    let (ok, err) = ramm(&forced);
    assert!(ok, "{err}");
    assert_ne!(std::fs::read(&blob).unwrap(), b"trained weights");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Device files, FIFOs and directories given as input files are refused at once, naming the
/// path and what it was read as (reading `/dev/zero` would fill memory, a FIFO would wait).
#[test]
fn special_files_given_as_inputs_are_refused_without_reading_them() {
    for (args, says) in [
        (vec!["run", "--config", "/dev/zero"], "config /dev/zero: not a regular file"),
        (vec!["eval", "--policy", "/dev/zero"], "weights blob /dev/zero: not a regular file"),
        (vec!["eval", "--policy", "/tmp", "--config", "/dev/urandom"], "config /dev/urandom"),
    ] {
        let (ok, err) = ramm(&args);
        assert!(!ok && err.contains(says), "{args:?}: {err}");
    }
}

/// Without the `train` feature the trainer's commands are refused with how to build them, and a
/// mistyped command still gets clap's suggestion.
#[cfg(not(feature = "train"))]
#[test]
fn trainer_commands_without_the_feature_say_how_to_build_them() {
    for c in ["train", "distill", "critic", "plot"] {
        let (ok, err) = ramm(&[c, "--task", "pick", "--minutes", "1"]);
        assert!(
            !ok && err.contains("needs the `train` feature") && err.contains("--features train"),
            "{c}: {err}"
        );
    }
    let (ok, err) = ramm(&["distil"]);
    assert!(!ok && err.contains("similar subcommand exists: 'distill'"), "{err}");
    let (ok, err) = ramm(&["render"]);
    assert!(!ok && err.contains("unrecognized subcommand 'render'"), "{err}");
}
