//! `ramm-weights`: the policy weights ramm ships, embedded as `static` data so firmware links them
//! into flash (no_std, zero-copy).
//!
//! | blob | architecture | trained | produced by |
//! |---|---|---|---|
//! | [`NAV_STUDENT_CPU`] | `nav-student-cpu` | **yes** — distilled by DAgger from the DPPO-Wang teacher | `ramm distill` (run, commit and config in its manifest; `docs/RESULTS.md`) |
//! | [`NAV_STUDENT_CPU_INT8`] | `nav-student-cpu` | **yes** — the int8 quantisation of [`NAV_STUDENT_CPU`] | `ramm export int8` (calibration in its manifest's `quantisation`; `docs/RESULTS.md`) |
//! | [`UNTRAINED_NAV_STUDENT_CPU`] | `nav-student-cpu` | **no** — deterministic untrained weights | [`untrained::write`] with [`untrained::SEED`] |
//!
//! The trained teachers are committed beside it but not embedded (the robot runs the student):
//! `blobs/nav-teacher-cpu-wang.rmw` (the student's teacher), `-cvar`, `-neutral` and `-ppo`,
//! `blobs/pick-teacher-cpu-{wang,neutral}.rmw`, the pick student `blobs/pick-student-cpu.rmw`
//! (distilled from the Wang pick teacher) and the CVaR teacher's navigation student
//! `blobs/nav-student-cpu-cvar.rmw`, each with its `.json` manifest. `eval/` holds the evaluation summaries the manifests'
//! `evaluation` entries point to (`docs/RESULTS.md`).
//!
//! The untrained blob is named as untrained in its manifest (`provenance.trained = false`); tests
//! that need weights independent of any training run use it. Regenerate it (the test fails when
//! it differs from the generator's output): `RAMM_BLESS=1 cargo test -p ramm-weights`.
//!
//! [`reference`](mod@reference) is the deterministic input sequence the golden traces are recorded on.
#![no_std]
#![deny(missing_docs)]

pub mod reference;
pub mod untrained;

use ramm_core::weights::Aligned;

static NAV_STUDENT_CPU_ALIGNED: &Aligned<[u8]> =
    &Aligned(*include_bytes!("../blobs/nav-student-cpu.rmw"));

/// The trained navigation student, `cpu` profile (blob bytes, 16-aligned): what the robot runs.
pub static NAV_STUDENT_CPU: &[u8] = &NAV_STUDENT_CPU_ALIGNED.0;

/// The manifest of [`NAV_STUDENT_CPU`] (JSON).
pub static NAV_STUDENT_CPU_MANIFEST: &[u8] = include_bytes!("../blobs/nav-student-cpu.json");

static NAV_STUDENT_CPU_INT8_ALIGNED: &Aligned<[u8]> =
    &Aligned(*include_bytes!("../blobs/nav-student-cpu-int8.rmw"));

/// [`NAV_STUDENT_CPU`] quantised to int8 (blob bytes, 16-aligned): a quarter of the flash, the
/// same control loop (`ramm_core::policy::Policy` selects the int8 network from the blob).
pub static NAV_STUDENT_CPU_INT8: &[u8] = &NAV_STUDENT_CPU_INT8_ALIGNED.0;

/// The manifest of [`NAV_STUDENT_CPU_INT8`] (JSON).
pub static NAV_STUDENT_CPU_INT8_MANIFEST: &[u8] =
    include_bytes!("../blobs/nav-student-cpu-int8.json");

static UNTRAINED_NAV_STUDENT_CPU_ALIGNED: &Aligned<[u8]> =
    &Aligned(*include_bytes!("../blobs/untrained/nav-student-cpu.rmw"));

/// Deterministic untrained weights of the navigation student (blob bytes, 16-aligned).
pub static UNTRAINED_NAV_STUDENT_CPU: &[u8] = &UNTRAINED_NAV_STUDENT_CPU_ALIGNED.0;

/// The manifest of [`UNTRAINED_NAV_STUDENT_CPU`] (JSON).
pub static UNTRAINED_NAV_STUDENT_CPU_MANIFEST: &[u8] =
    include_bytes!("../blobs/untrained/nav-student-cpu.json");
