//! Every kernel family of this machine (`ramm_core::kernels::Level`: the SSE2 baseline, AVX2
//! and, where the processor has it, AVX-512 VNNI) reproduces the golden traces of the shipped
//! student, f32 and int8, bit for bit. It prints the levels it ran and the ones it skipped
//! (`--nocapture`), and fails when the level `RAMM_EXPECT_LEVEL` names (default: what this
//! processor offers) did not run.

use ramm_core::kernels::{self, Kernels, Level};
use ramm_testkit::{golden_file, golden_trace_with};

#[test]
fn every_kernel_level_reproduces_the_golden_traces() {
    let have = kernels::detected();
    let expect = ramm_testkit::expected_level();
    let mut ran = Vec::new();
    for level in Level::ALL {
        if level > have {
            // Capping at it would re-run a lower level under this one's name.
            eprintln!(
                "kernel_levels: {} SKIPPED: this processor offers {} (QEMU's TCG, the one \
                 emulator here, has no AVX-512)",
                level.name(),
                have.name()
            );
            continue;
        }
        let k = Kernels::at_most(level);
        assert_eq!(k.level(), level, "the cap is applied");
        for (bytes, file) in [
            (ramm_weights::NAV_STUDENT_CPU, "nav-student-cpu.actions"),
            (ramm_weights::NAV_STUDENT_CPU_INT8, "nav-student-cpu-int8.actions"),
        ] {
            let got = golden_trace_with(bytes, k);
            assert_eq!(got, golden_file(&got, file), "{file} at level {}", level.name());
        }
        ran.push(level.name());
    }
    eprintln!("kernel_levels: ran {}", ran.join(", "));
    assert!(ran.contains(&expect.name()), "expected level {} not exercised", expect.name());
}
