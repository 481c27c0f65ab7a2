//! Golden traces of the control step: the shipped navigation student (`ramm-weights`), f32 and
//! int8, driven by the reference input sequence through `ControlLoop::tick`, must reproduce
//! `tests/golden/nav-student-cpu.actions` and `nav-student-cpu-int8.actions` bit for bit. The
//! firmware prints the same lines under QEMU (`scripts/firmware.sh` compares them with these
//! files), so host and Cortex-M agree exactly.
//!
//! Overwrite switch: `RAMM_BLESS=1 cargo test -p ramm-tests --test golden`.

use ramm_core::arch::NAV_STUDENT_CPU;
use ramm_testkit::{golden_commands as commands, golden_file, golden_trace as trace_of};
use ramm_weights::reference;

fn trace() -> String {
    trace_of(ramm_weights::NAV_STUDENT_CPU)
}

fn check(got: &str, file: &str) {
    assert_eq!(got, golden_file(got, file), "control step differs from tests/golden/{file}");
}

#[test]
fn control_step_matches_the_golden_trace() {
    check(&trace(), "nav-student-cpu.actions");
}

#[test]
fn int8_control_step_matches_its_golden_trace() {
    check(&trace_of(ramm_weights::NAV_STUDENT_CPU_INT8), "nav-student-cpu-int8.actions");
}

/// The int8 trace is its own (not the f32 one), and close to it: every raw action within the
/// largest error the quantisation report measured on recorded episodes.
///
/// One bound for all actions, not each action's own: the reference inputs are synthetic, not
/// drawn from episodes, and on them three actions exceed their own recorded maxima (action 1:
/// 0.498 against 0.471, action 5: 0.392 against 0.222, action 6: 0.373 against 0.313; the
/// largest error of the trace, 0.498, stays under the report's worst, 0.686). Per-action
/// bounds hold on the distribution they were measured on: `loop_in_sim`'s
/// `the_int8_error_of_each_action_stays_within_its_report_on_the_check_episodes` records the
/// report's check episodes again and holds every action to its own bound there.
#[test]
fn int8_trace_is_close_to_the_f32_trace() {
    let spec = &NAV_STUDENT_CPU;
    let run = |bytes| commands(bytes).into_iter().map(|c| c.raw_action).collect::<Vec<_>>();
    let (f, q) = (run(ramm_weights::NAV_STUDENT_CPU), run(ramm_weights::NAV_STUDENT_CPU_INT8));
    let report: serde_json::Value =
        serde_json::from_str(include_str!("../../weights/blobs/nav-student-cpu-int8-report.json"))
            .unwrap();
    let worst = report["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["max_abs_error"].as_f64().unwrap())
        .fold(0.0f64, f64::max);
    let mut differs = false;
    for (a, b) in f.iter().zip(&q) {
        for (x, y) in a.iter().zip(b).take(spec.actions) {
            differs |= x != y;
            assert!(f64::from((x - y).abs()) <= worst, "{x} vs {y}, report's worst {worst}");
        }
    }
    assert!(differs, "the int8 trace equals the f32 one: is the int8 blob loaded?");
}

#[test]
fn golden_trace_exercises_policy_and_reset() {
    let t = trace();
    assert_eq!(t.lines().count(), reference::STEPS);
    assert!(t.lines().all(|l| l.ends_with("mode policy")), "every reference tick is valid:\n{t}");
}
