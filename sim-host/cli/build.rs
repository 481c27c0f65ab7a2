//! Records the source commit the `ramm` program is built from, so that the weights it writes
//! name their code (`RAMM_BUILD_COMMIT`, read by `git_commit` in `main.rs`). With the `train`
//! feature, links the binary and tests with an rpath to libtorch so that they run without
//! LD_LIBRARY_PATH.

use std::path::Path;
use std::process::Command;

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    if std::env::var_os("CARGO_FEATURE_TRAIN").is_some()
        && let Some(lib) = std::env::var_os("LIBTORCH")
    {
        let lib = Path::new(&lib).join("lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
    println!("cargo:rustc-env=RAMM_BUILD_COMMIT={}", build_commit());
}

/// `git rev-parse --short=12 HEAD` of the workspace, with `-dirty` when tracked files differ
/// from it; `unknown` outside a git checkout. The script reruns when the checkout moves or a
/// source folder of the workspace changes, so the mark follows the code that is compiled.
fn build_commit() -> String {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let git = root.join(".git");
    if !git.exists() {
        return "unknown".into();
    }
    for watched in [".git/HEAD", ".git/index", ".git/refs", ".git/packed-refs"] {
        println!("cargo:rerun-if-changed={}", root.join(watched).display());
    }
    for member in [
        "core/src",
        "hal/src",
        "sim-host/sim/src",
        "sim-host/host/src",
        "sim-host/train/src",
        "sim-host/cli/src",
        "weights",
    ] {
        println!("cargo:rerun-if-changed={}", root.join(member).display());
    }
    let run = |args: &[&str]| {
        Command::new("git")
            .arg("-C")
            .arg(&root)
            .args(args)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .and_then(|o| String::from_utf8(o.stdout).ok())
    };
    let Some(commit) = run(&["rev-parse", "--short=12", "HEAD"]) else {
        return "unknown".into();
    };
    let dirty = run(&["status", "--porcelain", "--untracked-files=no"])
        .is_some_and(|s| !s.trim().is_empty());
    format!("{}{}", commit.trim(), if dirty { "-dirty" } else { "" })
}
