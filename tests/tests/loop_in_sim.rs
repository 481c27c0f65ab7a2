//! The shipped student on `ramm-core` — the code the firmware runs, the bytes `ramm-weights`
//! embeds — closing the loop through `ramm-hal`'s 30 Hz cycle, safety layer and sim backend
//! against the simulator, in simulated time on fixed seeds.
//!
//! It replays the recorded evaluation of the shipped student (`weights/eval/nav-wang.json`,
//! written by `ramm eval --record`; `docs/RESULTS.md`) at β = −1, 0 and +1: the same protocol
//! (seed, 32 rooms × 25 rollouts, top level), the same deployment path. The thresholds come from
//! that file: success and time-outs within [`SUCCESS_MARGIN`] of what was recorded at each β,
//! either way, and the risk ordering the evaluation resolved — fewer time-outs and more
//! successes at β = +1 than at β = −1 — kept with at least half the recorded gap.
//!
//! The int8 student (`ramm_weights::NAV_STUDENT_CPU_INT8`) replays its own recorded evaluation
//! (`weights/eval/nav-int8.json`) the same way, and its success at each β must also stay within
//! [`INT8_MARGIN`] of the f32 student's recorded rate: quantisation may not cost the closed loop
//! more than that.
//!
//! The shipped pick student replays its recorded hard-instance evaluation
//! (`weights/eval/pick-wang-hard.json`) at β = −1 and +1 and must keep the risk ordering it
//! recorded: fewer failure terminations and a higher CVaR-20 of return at β = +1.
//!
//! The int8 student's error against the f32 one, action by action, is checked on the episodes
//! its quantisation report measured it on (`weights/blobs/nav-student-cpu-int8-report.json`,
//! written by `ramm export int8`): the same seed and count of recorded episodes, the same
//! steps, and no action's largest error above the report's bound for that action.
//!
//! It runs in release builds only (`cargo test --release -p ramm-tests --test loop_in_sim`,
//! which `scripts/test.sh` does): unoptimised, 2 400 episodes with the depth camera take too
//! long.

use ramm_core::obs::Task;
use ramm_host::eval::{self, Configs, Protocol, TaskMetrics};
use ramm_host::policy_file::PolicyFile;
use ramm_host::quantize::{self, Recording};
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::pick::config::PickConfig;

/// How far from the recorded success and time-out rates a replay may land, either way (the
/// replay is deterministic; the margin leaves room for benign floating-point changes).
const SUCCESS_MARGIN: f64 = 0.03;

/// How far the int8 student's success may fall below the f32 student's recorded rate.
const INT8_MARGIN: f64 = 0.02;

const RECORDED: &str = include_str!("../../weights/eval/nav-wang.json");
const RECORDED_INT8: &str = include_str!("../../weights/eval/nav-int8.json");
const RECORDED_PICK_HARD: &str = include_str!("../../weights/eval/pick-wang-deployed-hard.json");
const INT8_REPORT: &str = include_str!("../../weights/blobs/nav-student-cpu-int8-report.json");

/// A recorded summary.
fn summary(text: &str) -> serde_json::Value {
    serde_json::from_str(text).expect("the recorded summary")
}

/// The recorded results of the policy of architecture `arch` at `beta`.
fn result<'a>(v: &'a serde_json::Value, arch: &str, beta: f64) -> &'a serde_json::Value {
    let policy = v["policies"]
        .as_array()
        .unwrap()
        .iter()
        .find(|p| p["arch"] == arch)
        .expect("the student in the recorded evaluation");
    policy["results"]
        .as_array()
        .unwrap()
        .iter()
        .find(|r| r["beta"].as_f64() == Some(beta))
        .expect("the β in the recorded evaluation")
}

/// The recorded navigation student's `metric` at `beta`.
fn recorded(v: &serde_json::Value, metric: &str, beta: f64) -> f64 {
    result(v, "nav-student-cpu", beta)["metrics"][metric]["mean"]["point"].as_f64().unwrap()
}

/// The recorded protocol.
fn protocol(v: &serde_json::Value, task: Task) -> Protocol {
    let p: Protocol = serde_json::from_value(v["protocol"].clone()).expect("the recorded protocol");
    assert_eq!(p.task, task, "the recorded summary is of another task");
    p
}

/// One of the shipped students: its blob and manifest.
type Student = (&'static [u8], &'static [u8]);
const F32: Student = (ramm_weights::NAV_STUDENT_CPU, ramm_weights::NAV_STUDENT_CPU_MANIFEST);
const INT8: Student =
    (ramm_weights::NAV_STUDENT_CPU_INT8, ramm_weights::NAV_STUDENT_CPU_INT8_MANIFEST);

/// Success and time-out rates of the shipped `student` at `beta` under `protocol`.
fn replay(student: Student, protocol: &Protocol, beta: f32) -> (f64, f64) {
    let student = PolicyFile::from_bytes("student", "ramm-weights", student.0, student.1)
        .expect("the shipped student loads");
    let at = student.reward_env_steps.expect("the shipped student records its reward point");
    let configs = Configs::at(&NavConfig::default(), &PickConfig::default(), at);
    let rs = eval::rollouts(&student, protocol, &configs, beta).expect("rollouts");
    let names = Task::Navigation.metric_names();
    let rate = |m: &str| {
        let k = names.iter().position(|n| *n == m).unwrap();
        rs.iter().map(|r| r.metrics[k]).sum::<f64>() / rs.len() as f64
    };
    (rate("success"), rate("time_out"))
}

/// Replays `recorded` with `student` at β = −1, 0, +1 and checks success and the risk
/// ordering against it; returns the success rates.
fn reproduce(student: Student, recorded_text: &str) -> Vec<f64> {
    let v = summary(recorded_text);
    let p = protocol(&v, Task::Navigation);
    let mut at = Vec::new();
    for beta in [-1.0f32, 0.0, 1.0] {
        let (success, time_out) = replay(student, &p, beta);
        let want = recorded(&v, "success", f64::from(beta));
        eprintln!(
            "β {beta}: success {:.1} % (recorded {:.1} %), time-outs {:.1} %",
            100.0 * success,
            100.0 * want,
            100.0 * time_out
        );
        // Both ways: a replay that got easier (more successes, fewer time-outs) has drifted
        // from the recorded protocol as much as one that got harder.
        assert!(
            (success - want).abs() <= SUCCESS_MARGIN,
            "β {beta}: success {success:.3}, recorded {want:.3} ± {SUCCESS_MARGIN}"
        );
        let want_t = recorded(&v, "time_out", f64::from(beta));
        assert!(
            (time_out - want_t).abs() <= SUCCESS_MARGIN,
            "β {beta}: time-outs {time_out:.3}, recorded {want_t:.3} ± {SUCCESS_MARGIN}"
        );
        at.push((success, time_out));
    }
    let gap = |m: &str| recorded(&v, m, 1.0) - recorded(&v, m, -1.0);
    let (lo, hi) = (at[0], at[2]);
    assert!(gap("success") > 0.0 && gap("time_out") < 0.0, "the recorded ordering changed");
    assert!(
        hi.0 - lo.0 >= 0.5 * gap("success"),
        "success at β = +1 ({:.3}) vs −1 ({:.3}): less than half the recorded gap {:.3}",
        hi.0,
        lo.0,
        gap("success")
    );
    assert!(
        lo.1 - hi.1 >= -0.5 * gap("time_out"),
        "time-outs at β = −1 ({:.3}) vs +1 ({:.3}): less than half the recorded gap {:.3}",
        lo.1,
        hi.1,
        -gap("time_out")
    );
    at.iter().map(|a| a.0).collect()
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: cargo test --release -p ramm-tests --test loop_in_sim"
)]
fn the_shipped_student_reproduces_its_evaluation_through_the_hal() {
    reproduce(F32, RECORDED);
}

#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: cargo test --release -p ramm-tests --test loop_in_sim"
)]
fn the_int8_student_reproduces_its_evaluation_and_stays_near_f32() {
    let success = reproduce(INT8, RECORDED_INT8);
    let f32_recorded = summary(RECORDED);
    for (beta, s) in [-1.0, 0.0, 1.0].into_iter().zip(success) {
        let want = recorded(&f32_recorded, "success", beta);
        assert!(
            s >= want - INT8_MARGIN,
            "β {beta}: int8 success {s:.3} more than {INT8_MARGIN} below f32's recorded {want:.3}"
        );
    }
}

/// Each action's own bound, on the distribution it was measured on: the golden-trace test
/// (`golden.rs`) can hold the synthetic reference inputs only to the worst action's bound,
/// because those inputs are not drawn from episodes; here the report's check episodes are
/// recorded again on the deployment path and the int8 and f32 students stepped in lockstep
/// over them. A kernel, table or requantisation change that moves one action's error past
/// what the report says fails here, whatever the other actions do.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: cargo test --release -p ramm-tests --test loop_in_sim"
)]
fn the_int8_error_of_each_action_stays_within_its_report_on_the_check_episodes() {
    use ramm_core::arch::NAV_STUDENT_CPU;
    use ramm_core::weights::Blob;
    let report = summary(INT8_REPORT);
    let manifest: serde_json::Value =
        serde_json::from_slice(F32.1).expect("the shipped student's manifest");
    let range = |k: &str| manifest["risk"][k].as_f64().unwrap() as f32;
    let check = &report["check"];
    let rec = Recording::top_level(
        check["seed"].as_u64().unwrap(),
        check["episodes"].as_u64().unwrap(),
        (range("beta_min"), range("beta_max")),
    );
    let f = Blob::parse(F32.0).expect("the f32 student");
    let q = Blob::parse(INT8.0).expect("the int8 student");
    // The calibration and check episodes of the shipped student are driven by itself.
    let errors = quantize::compare(&NAV_STUDENT_CPU, &f, &q, &f, &rec).expect("the comparison");
    assert_eq!(
        errors.steps,
        check["steps"].as_u64().unwrap(),
        "the check episodes are not the ones the report measured (steps differ)"
    );
    let bounds: Vec<f64> = report["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a["max_abs_error"].as_f64().unwrap())
        .collect();
    assert_eq!(bounds.len(), NAV_STUDENT_CPU.actions);
    for (k, (&got, &bound)) in errors.action_max.iter().zip(&bounds).enumerate() {
        eprintln!("action {k}: largest |int8 − f32| {got:.4}, report {bound:.4}");
        // The report stores the same f64 the comparison computes; 1e-9 of relative slack
        // only for the JSON round trip.
        assert!(
            got <= bound * (1.0 + 1e-9),
            "action {k}: largest int8 error {got} on the check episodes, above the report's {bound}"
        );
    }
}

/// The shipped pick student's risk ordering on the hard instance, from its recorded
/// evaluation (`weights/eval/pick-wang-deployed-hard.json`: the teacher and the student, 800
/// rollouts per β, scored with the grasp-gated reward of `sim-host/configs/gated-pick.toml`, which they
/// trained on). Replayed at β = −1 and +1 with the same protocol: success and failure
/// terminations within [`SUCCESS_MARGIN`] of the recorded rates, and the ordering the
/// evaluation resolved — fewer terminations and a higher CVaR-20 of return at β = +1 than at
/// β = −1 — kept with at least half the recorded gap. The pick student runs the deployment
/// path, as the navigation student does: `ramm-core`'s control loop, the HAL's cycle and safety
/// layer, the sim backend over the pick task.
#[test]
#[cfg_attr(
    debug_assertions,
    ignore = "release only: cargo test --release -p ramm-tests --test loop_in_sim"
)]
fn the_shipped_pick_student_keeps_its_recorded_risk_ordering_on_the_hard_instance() {
    use ramm_host::eval::report;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("..");
    let v = summary(RECORDED_PICK_HARD);
    let protocol = protocol(&v, Task::Pick);
    assert!(protocol.hard, "the recorded summary is not of the hard instance");
    let student = PolicyFile::load("student", &ramm_testkit::shipped_blob("pick-student-cpu.rmw"))
        .expect("the shipped pick student loads");
    let at = student.reward_env_steps.expect("the shipped student records its reward point");
    let gated = std::fs::read_to_string(root.join("sim-host/configs/gated-pick.toml")).unwrap();
    let pick = eval::hard_pick_config(&PickConfig::from_toml(&gated).expect("the gated config"));
    let configs = Configs::at(&NavConfig::default(), &pick, at);
    let rec = |metric: &str, beta: f64| -> f64 {
        let r = result(&v, "pick-student-cpu", beta);
        let at = if metric == "cvar20_return" { &r[metric] } else { &r["metrics"][metric]["mean"] };
        at["point"].as_f64().unwrap()
    };
    let mut at_beta = Vec::new();
    for beta in [-1.0f32, 1.0] {
        let rs = eval::rollouts(&student, &protocol, &configs, beta).expect("rollouts");
        let r = report::summarise(Task::Pick, &rs, beta, beta, 200, protocol.seed);
        let (success, terminated, cvar) = (
            r.metrics["success"].mean.point,
            r.metrics["terminated"].mean.point,
            r.cvar20_return.point,
        );
        let b = f64::from(beta);
        eprintln!(
            "β {beta}: success {:.1} % (recorded {:.1} %), terminated {:.1} % (recorded {:.1} %), \
             CVaR-20 {cvar:.2} (recorded {:.2})",
            100.0 * success,
            100.0 * rec("success", b),
            100.0 * terminated,
            100.0 * rec("terminated", b),
            rec("cvar20_return", b),
        );
        for (name, got) in [("success", success), ("terminated", terminated)] {
            let want = rec(name, b);
            assert!(
                (got - want).abs() <= SUCCESS_MARGIN,
                "β {beta}: {name} {got:.3}, recorded {want:.3} ± {SUCCESS_MARGIN}"
            );
        }
        at_beta.push((terminated, cvar));
    }
    let gap_t = rec("terminated", -1.0) - rec("terminated", 1.0);
    let gap_c = rec("cvar20_return", 1.0) - rec("cvar20_return", -1.0);
    assert!(gap_t > 0.0 && gap_c > 0.0, "the recorded ordering changed");
    let ((t_lo, c_lo), (t_hi, c_hi)) = (at_beta[0], at_beta[1]);
    assert!(
        t_lo - t_hi >= 0.5 * gap_t,
        "terminations at β = −1 ({t_lo:.3}) vs +1 ({t_hi:.3}): less than half the recorded gap \
         {gap_t:.3}"
    );
    assert!(
        c_hi - c_lo >= 0.5 * gap_c,
        "CVaR-20 at β = +1 ({c_hi:.2}) vs −1 ({c_lo:.2}): less than half the recorded gap \
         {gap_c:.2}"
    );
}
