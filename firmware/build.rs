//! Puts `memory.x` on the linker search path (cortex-m-rt's `link.x` includes it), and copies
//! two files that `scripts/firmware.sh` writes into `OUT_DIR`, each an empty file when its
//! variable is unset (the binary that needs it reports that and fails):
//! - `RAMM_PAPER_INT8_BLOB` → `nav-student-paper-int8.rmw`, for `paper-int8-step`;
//! - `RAMM_CT_FRAMES` (a recorded episode's observations, `ramm bench ir --save-frames`) →
//!   `ct-frames.f32`, for `constant-time`.
use std::{env, fs, path::PathBuf};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::write(out.join("memory.x"), include_bytes!("memory.x")).expect("write memory.x");
    for (var, file) in [
        ("RAMM_PAPER_INT8_BLOB", "nav-student-paper-int8.rmw"),
        ("RAMM_CT_FRAMES", "ct-frames.f32"),
    ] {
        let bytes = env::var_os(var)
            .map(|p| fs::read(&p).unwrap_or_else(|e| panic!("{var} {p:?}: {e}")))
            .unwrap_or_default();
        fs::write(out.join(file), bytes).unwrap_or_else(|e| panic!("write {file}: {e}"));
        println!("cargo:rerun-if-env-changed={var}");
        if let Some(p) = env::var_os(var) {
            println!("cargo:rerun-if-changed={}", PathBuf::from(p).display());
        }
    }
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=build.rs");
}
