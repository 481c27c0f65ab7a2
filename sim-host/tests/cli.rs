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
