//! Puts this board's `memory.x` where cortex-m-rt's `link.x` finds it, and copies the recorded
//! deployment episode that `RAMM_CT_FRAMES` names (`ramm bench ir --save-frames`, as
//! `scripts/board-check.sh` makes it) into `OUT_DIR` for the start-up profile — an empty file
//! when the variable is unset (the profile then runs the five synthetic inputs and says so).
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("memory.x is readable");
    let frames = env::var_os("RAMM_CT_FRAMES")
        .map(|p| fs::read(&p).unwrap_or_else(|e| panic!("RAMM_CT_FRAMES {p:?}: {e}")))
        .unwrap_or_default();
    fs::write(out.join("ct-frames.f32"), frames).expect("write ct-frames.f32");
    println!("cargo:rerun-if-env-changed=RAMM_CT_FRAMES");
    if let Some(p) = env::var_os("RAMM_CT_FRAMES") {
        println!("cargo:rerun-if-changed={}", PathBuf::from(p).display());
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
