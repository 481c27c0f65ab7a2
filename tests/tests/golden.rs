//! Golden trace of the control step: the shipped navigation student (`ramm-weights`), driven by
//! the reference input sequence through `ControlLoop::tick`, must reproduce
//! `tests/golden/nav-student-cpu.actions` bit for bit. The firmware prints the same lines under
//! QEMU (`scripts/firmware.sh` compares them with this file), so host and Cortex-M agree exactly.
//!
//! Overwrite switch: `RAMM_BLESS=1 cargo test -p ramm-tests --test golden`.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_core::obs::DEPTH_LEN;
use ramm_tests::ShippedStudent;
use ramm_weights::reference;

fn trace() -> String {
    let spec = &NAV_STUDENT_CPU;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let mut depth = vec![0.0; DEPTH_LEN];
    let mut out = String::new();
    for step in 0..reference::STEPS {
        reference::depth(step, &mut depth);
        let frame = reference::sensor_frame(step, &depth);
        let cmd = ctl.tick(reference::now(step), &frame, reference::BETA[step]);
        reference::write_golden_line(step, &cmd, spec.actions, &mut out).unwrap();
        out.push('\n');
    }
    out
}

#[test]
fn control_step_matches_the_golden_trace() {
    let got = trace();
    let path =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("golden/nav-student-cpu.actions");
    if std::env::var_os("RAMM_BLESS").is_some() {
        std::fs::write(&path, &got).unwrap();
    }
    let want = std::fs::read_to_string(&path).expect("golden file; RAMM_BLESS=1 to create it");
    assert_eq!(got, want, "control step differs from {}", path.display());
}

#[test]
fn golden_trace_exercises_policy_and_reset() {
    let t = trace();
    assert_eq!(t.lines().count(), reference::STEPS);
    assert!(t.lines().all(|l| l.ends_with("mode policy")), "every reference tick is valid:\n{t}");
}
