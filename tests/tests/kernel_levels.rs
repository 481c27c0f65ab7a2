//! Every kernel family of this machine (`ramm_core::cpu::Level`: the SSE2 baseline, AVX2 and,
//! where the processor has it, AVX-512 VNNI) reproduces the golden traces of the shipped
//! student, f32 and int8, bit for bit. One test in its own binary: the cap it sets is global.

use ramm_core::cpu::{self, Level};
use ramm_tests::{golden_file, golden_trace};

#[test]
fn every_kernel_level_reproduces_the_golden_traces() {
    let have = cpu::level();
    for level in [Level::Baseline, Level::Avx2, Level::Avx512Vnni] {
        cpu::limit(level);
        assert_eq!(cpu::level(), level.min(have), "the cap is applied");
        for (bytes, file) in [
            (ramm_weights::NAV_STUDENT_CPU, "nav-student-cpu.actions"),
            (ramm_weights::NAV_STUDENT_CPU_INT8, "nav-student-cpu-int8.actions"),
        ] {
            let got = golden_trace(bytes);
            assert_eq!(got, golden_file(&got, file), "{file} at level {}", level.name());
        }
    }
    cpu::limit(Level::Avx512Vnni);
}
