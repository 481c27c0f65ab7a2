//! `ramm-weights`: the policy weights ramm ships, embedded as `static` data so firmware links them
//! into flash (no_std, zero-copy).
//!
//! | blob | architecture | trained | produced by |
//! |---|---|---|---|
//! | [`NAV_STUDENT_CPU`] | `nav-student-cpu` | **no** — deterministic untrained weights | [`untrained::write`] with [`untrained::SEED`] |
//!
//! The untrained blob exists so the whole deployment path (parse, load, step, firmware, golden
//! traces) is exercised before trained weights exist. It is named as untrained in its manifest
//! (`provenance.trained = false`), and a policy built from it does nothing useful.
//!
//! Regenerate the committed files (the test fails when they differ from the generator's output):
//! `RAMM_BLESS=1 cargo test -p ramm-weights`.
//!
//! [`reference`](mod@reference) is the deterministic input sequence the golden traces are recorded on.
#![no_std]
#![deny(missing_docs)]

pub mod reference;
pub mod untrained;

use ramm_core::weights::Aligned;

static NAV_STUDENT_CPU_ALIGNED: &Aligned<[u8]> =
    &Aligned(*include_bytes!("../blobs/nav-student-cpu.rmw"));

/// The navigation student, `cpu` profile (blob bytes, 16-aligned).
pub static NAV_STUDENT_CPU: &[u8] = &NAV_STUDENT_CPU_ALIGNED.0;

/// The manifest of [`NAV_STUDENT_CPU`] (JSON).
pub static NAV_STUDENT_CPU_MANIFEST: &[u8] = include_bytes!("../blobs/nav-student-cpu.json");
