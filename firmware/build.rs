//! Puts `memory.x` on the linker search path (cortex-m-rt's `link.x` includes it), and copies
//! the paper-profile int8 blob named by `RAMM_PAPER_INT8_BLOB` (written by `scripts/firmware.sh`)
//! to `OUT_DIR/nav-student-paper-int8.rmw` for `paper-int8-step` — an empty file when unset, which
//! that binary reports and fails on.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out.join("memory.x"), include_bytes!("memory.x")).expect("write memory.x");
    let blob = env::var_os("RAMM_PAPER_INT8_BLOB")
        .map(|p| fs::read(&p).unwrap_or_else(|e| panic!("RAMM_PAPER_INT8_BLOB {p:?}: {e}")))
        .unwrap_or_default();
    fs::write(out.join("nav-student-paper-int8.rmw"), blob).expect("write the paper blob");
    println!("cargo:rerun-if-env-changed=RAMM_PAPER_INT8_BLOB");
    if let Some(p) = env::var_os("RAMM_PAPER_INT8_BLOB") {
        println!("cargo:rerun-if-changed={}", PathBuf::from(p).display());
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
