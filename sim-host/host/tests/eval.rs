//! `ramm eval`'s protocol: instances and rollouts, determinism, pairing, the hard pick instance.

use ramm_core::obs::Task;
use ramm_host::eval::report::{self, Report};
use ramm_host::eval::{self, Configs, Protocol, TaskMetrics};
use ramm_host::hal_sim::rollout_streams;
use ramm_host::policy_file::PolicyFile;
use ramm_sim::env::config::NavConfig;
use ramm_sim::env::nav::NavTask;
use ramm_sim::env::pick::config::PickConfig;
use ramm_sim::env::pick::task::PickTask;
use ramm_sim::env::rng::Rng;
use ramm_sim::env::vec_env::Env as _;
use ramm_testkit::shipped_blob as shipped;
use std::sync::Arc;

fn configs() -> Configs {
    Configs::at(&NavConfig::default(), &PickConfig::default(), 0)
}

fn protocol(instances: u32, rollouts: u32) -> Protocol {
    Protocol { task: Task::Navigation, instances, rollouts, seed: 77, level: 9, hard: false }
}

/// An instance is the room of the plain episode with the same number (its draws come first in
/// the episode's stream); its rollouts share the room and differ in the robot's start.
#[test]
fn rollouts_share_their_instance_and_redraw_the_robot() {
    let cfg = Arc::new(NavConfig::default());
    let mut plain = NavTask::new(cfg.clone());
    plain.set_level(9);
    plain.reset(&mut Rng::for_episode(77, 0, 3));
    let mut starts = Vec::new();
    for r in 0..2 {
        let mut t = NavTask::new(cfg.clone());
        t.set_level(9);
        let (mut i, mut rng) = rollout_streams(77, 3, r);
        t.reset_split(&mut i, &mut rng);
        assert_eq!(t.goal(), plain.goal());
        assert_eq!(format!("{:?}", t.scene()), format!("{:?}", plain.scene()));
        starts.push(t.robot().arm.positions().to_vec());
    }
    assert_ne!(starts[0], starts[1], "rollouts must redraw the arm's start");
}

/// The rollouts do not depend on the thread count, and a term difference of a policy with
/// itself is exactly zero (the pairing is by instance and rollout).
#[test]
fn evaluation_is_deterministic_and_pairs_rollouts() {
    let teacher = PolicyFile::load("teacher", &shipped("nav-teacher-cpu-wang.rmw")).unwrap();
    let (p, c) = (protocol(2, 2), configs());
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| eval::rollouts(&teacher, &p, &c, 0.5).unwrap())
    };
    let (one, two) = (run(1), run(2));
    // Debug text compares NaNs (undefined times) as equal, bit for bit otherwise.
    assert_eq!(format!("{one:?}"), format!("{two:?}"));
    assert_eq!(one.len(), 4);
    let k = |m: &str| Task::Navigation.metric_names().iter().position(|n| *n == m).unwrap();
    for r in &one {
        let outcomes = ["success", "hit_environment", "hit_obstacle", "time_out"];
        let rates = outcomes.map(|m| r.metrics[k(m)]);
        assert_eq!(rates.iter().sum::<f64>(), 1.0, "exactly one outcome: {r:?}");
        let ret = r.metrics[k("return")];
        assert!((r.terms.iter().sum::<f64>() - ret).abs() < 1e-3, "terms sum to the return");
        assert_eq!(r.metrics[k("time_to_success_s")].is_nan(), r.metrics[k("success")] == 0.0);
    }
    let d = report::term_differences(Task::Navigation, &one, &two, 200, 1).unwrap();
    assert!(d.values().all(|i| i.point == 0.0 && i.lo == 0.0 && i.hi == 0.0), "{d:?}");
    let shifted: Vec<_> = two.iter().rev().cloned().collect();
    assert!(report::term_differences(Task::Navigation, &one, &shifted, 10, 1).is_err());
}

/// The summary, CSV, JSON and figures of a tiny evaluation of the shipped student on its
/// deployment path.
#[test]
fn a_report_of_the_shipped_student() {
    let student = PolicyFile::load("student", &shipped("nav-student-cpu.rmw")).unwrap();
    let p = protocol(1, 2);
    let rs = eval::rollouts(&student, &p, &configs(), 0.0).unwrap();
    // A collision is either of the two kinds.
    let k = |m: &str| Task::Navigation.metric_names().iter().position(|n| *n == m).unwrap();
    for x in &rs {
        let m = &x.metrics;
        assert_eq!(m[k("collided")], m[k("hit_environment")] + m[k("hit_obstacle")]);
    }
    let r = report::summarise(Task::Navigation, &rs, 0.0, 0.0, 100, 1);
    assert_eq!(r.n, 2);
    assert_eq!(r.outcomes.values().sum::<usize>(), 2);
    let m = r.metrics["success"].mean;
    assert!(m.lo <= m.point && m.point <= m.hi);
    let mut csv = String::new();
    report::csv_rows(&mut csv, Task::Navigation, "student", 0.0, &rs);
    assert_eq!(csv.lines().count(), 3);
    let report = Report {
        protocol: p,
        bootstrap_reps: 100,
        confidence: report::CONFIDENCE,
        policies: vec![report::PolicyReport::new(&student, 0, vec![r])],
        differences: Vec::new(),
    };
    let dir = std::env::temp_dir().join(format!("ramm-eval-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    report::write_json(&dir.join("summary.json"), &report).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(json["policies"][0]["results"][0]["n"], 2);
    assert_eq!(json["policies"][0]["arch"], "nav-student-cpu");
    let figs = report::figures(&dir, &report).unwrap();
    assert_eq!(figs.len(), 2);
    assert!(figs.iter().all(|f| std::fs::metadata(f).unwrap().len() > 1000));
    // The summary reads back as what was written (compared as JSON: undefined times are NaN).
    let back = report::read_json(&dir.join("summary.json")).unwrap();
    assert_eq!(serde_json::to_string(&back).unwrap(), serde_json::to_string(&report).unwrap());
    // The risk figure draws summaries of one task; one of another task is refused by label.
    let png = dir.join("risk.png");
    let two = [("seed 77".to_string(), back.clone()), ("again".to_string(), back.clone())];
    report::risk_figure(&png, &two).unwrap();
    assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    let mut other = back.clone();
    other.protocol.task = Task::Pick;
    let err = report::risk_figure(&png, &[two[0].clone(), ("pick".into(), other)]).unwrap_err();
    assert!(err.to_string().contains("pick"), "{err}");
    let mut old = back;
    old.policies[0].results[0].metrics.remove("collided");
    assert!(report::risk_figure(&png, &[("old".into(), old)]).is_err());
    assert!(report::read_json(&dir.join("rates.png")).is_err());
    std::fs::remove_dir_all(&dir).unwrap();
    // A policy of the other task is refused.
    let pick = Protocol { task: Task::Pick, ..protocol(1, 1) };
    assert!(eval::rollouts(&student, &pick, &configs(), 0.0).is_err());
}

/// The hard pick instance pins the table, the cube and the goal: rollouts differ only in the
/// robot's start.
#[test]
fn the_hard_pick_instance_is_one_instance() {
    let cfg = eval::hard_pick_config(&PickConfig::default());
    cfg.validate().unwrap();
    let cfg = Arc::new(cfg);
    let mut seen = Vec::new();
    for (inst, r) in [(0, 0), (0, 1), (5, 2)] {
        let mut t = PickTask::new(cfg.clone());
        t.set_level(cfg.levels - 1);
        let (mut i, mut rng) = rollout_streams(1, inst, r);
        t.reset_split(&mut i, &mut rng);
        seen.push((t.goal(), t.world().cube_pose().translation, t.ee_world()));
    }
    assert!(seen.iter().all(|s| s.0 == seen[0].0 && s.1 == seen[0].1), "{seen:?}");
    assert!(seen[0].1.x > 0.35, "the cube lies deep: {:?}", seen[0].1);
    assert_ne!(seen[0].2, seen[1].2, "the robot's start is redrawn");
}

/// The reward an evaluation scores is the one in force at a schedule point (the manifest's,
/// where training stopped), not the end of the paper's schedule. The shipped pick Wang teacher
/// stopped before the paper's arm-velocity change (−0.03 → −0.1, at 59.0 M env-steps): scored
/// there and at the change, the same rollouts differ in return only through the scheduled
/// terms.
#[test]
fn the_reward_is_the_one_at_the_manifests_schedule_point() {
    let teacher = PolicyFile::load("teacher", &shipped("pick-teacher-cpu-wang.rmw")).unwrap();
    let (nav, pick) = (NavConfig::default(), PickConfig::default());
    let own = teacher.reward_env_steps.expect("the shipped teacher records its schedule point");
    assert_eq!(pick.weights_at(own).arm_vel, -0.03, "trained before the arm-velocity change");
    let at = pick
        .schedule
        .iter()
        .find(|c| c.term == ramm_sim::env::pick::config::PickTerm::ArmVel)
        .map(|c| c.env_steps)
        .expect("the paper's arm-velocity change");
    assert_eq!((pick.weights_at(at - 1).arm_vel, pick.weights_at(at).arm_vel), (-0.03, -0.1));
    let p =
        Protocol { task: Task::Pick, instances: 2, rollouts: 1, seed: 77, level: 19, hard: false };
    let late = eval::rollouts(&teacher, &p, &Configs::at(&nav, &pick, at), 0.0).unwrap();
    let early = eval::rollouts(&teacher, &p, &Configs::at(&nav, &pick, own), 0.0).unwrap();
    let metric = |name: &str| Task::Pick.metric_names().iter().position(|n| *n == name);
    let (ret, fixed) = (metric("return").unwrap(), metric("return_unscheduled").unwrap());
    let arm = Task::Pick.term_names().iter().position(|n| *n == "arm_vel").unwrap();
    for (l, e) in late.iter().zip(&early) {
        assert_eq!(l.outcome, e.outcome, "the reward does not change what happens");
        assert!(e.terms[arm] < 0.0, "the arm moved");
        assert!((l.terms[arm] / e.terms[arm] - 0.1 / 0.03).abs() < 1e-4);
        assert!(l.metrics[ret] < e.metrics[ret], "the heavier arm-velocity weight costs return");
        let d = l.metrics[fixed] - e.metrics[fixed];
        assert!(d.abs() < 1e-4 * e.metrics[fixed].abs().max(1.0), "unscheduled return: {d}");
    }
}
