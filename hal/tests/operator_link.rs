//! The operator's station on the virtual bus beside the controller and the simulated HSR: β,
//! the goal and episode start/stop reach the controller's `Operator` with their sequence
//! counters checked, the β range of the policy enforced and lapses counted; the controller's
//! telemetry comes back; the robot ignores both.

mod common;

use common::{Rig, Station};
use ramm_core::obs::{Task, TaskInput};
use ramm_hal::can::Telemetry;
use ramm_hal::operator::OperatorConfig;
use ramm_hal::protocol::{EpisodeAction, Message, NodeMode, stop_reason};
use ramm_hal::units::Metres;
use ramm_hal::vbus::Bus;

/// A CVaR policy's β range, its risk-neutral end as the default.
fn cvar() -> OperatorConfig {
    OperatorConfig::new((0.01, 1.0), 1.0).unwrap()
}

#[test]
fn beta_reaches_the_controller_within_the_policys_range_and_lapses_to_the_default() {
    let bus = Bus::new();
    let mut rig = Rig::with_operator(&bus, cvar());
    let mut op = Station::new(&bus);
    rig.run(3);
    op.send(Message::RiskCmd { beta: 0.2 });
    rig.run(1);
    let beta = |rig: &mut Rig| rig.ctrl.operator_mut().unwrap().beta(rig.now);
    assert!((beta(&mut rig) - 0.2).abs() < 1e-4, "the operator's β");
    // A Wang value outside the CVaR range: refused, 0.2 stays.
    op.send(Message::RiskCmd { beta: -0.5 });
    // A repeated counter: stale, refused by the receiver before the operator sees it.
    op.send_with(op.seq[0], Message::RiskCmd { beta: 0.9 });
    rig.run(1);
    assert!((beta(&mut rig) - 0.2).abs() < 1e-4);
    let s = *rig.ctrl.operator().unwrap().stats();
    assert_eq!((s.risk_accepted, s.risk_refused), (1, 1));
    assert_eq!(rig.ctrl.stats().rx_rejected, 1, "the stale frame");
    // Silence: after 500 ms (15 ticks) the default β is in force, the lapse counted once.
    rig.run(16);
    assert_eq!(beta(&mut rig), 1.0);
    assert_eq!(beta(&mut rig), 1.0);
    assert_eq!(rig.ctrl.operator().unwrap().stats().risk_timeouts, 1);
    // The robot ignored every operator frame and kept driving.
    assert_eq!(rig.node.mode(), NodeMode::Active);
    assert_eq!(rig.node.stats().rejected, 0);
}

#[test]
fn the_goal_and_the_episode_give_a_task_input_in_the_base_frame_and_telemetry_comes_back() {
    let bus = Bus::new();
    let mut rig = Rig::with_operator(&bus, cvar());
    let mut op = Station::new(&bus);
    rig.ctrl.set_telemetry(Telemetry { stop_reason: 0, overruns: 3, beta: 1.0 });
    op.send(Message::GoalCmd { x: Metres(3.0), y: Metres(0.5), z: Metres(0.8) });
    let mut step = rig.run(2).unwrap();
    let task = |rig: &mut Rig, odom| {
        let now = rig.now;
        rig.ctrl.operator_mut().unwrap().task_input(now, Task::Navigation, odom)
    };
    let odom = step.sensed.odom.unwrap().value;
    assert_eq!(task(&mut rig, &odom), None, "no episode started");
    op.send(Message::EpisodeCmd { action: EpisodeAction::Start });
    step = rig.run(1).unwrap();
    assert!(rig.ctrl.operator_mut().unwrap().take_start());
    rig.cycle.start_episode();
    // Driving forward (0.3 m/s) for a second: the goal comes closer in the base frame.
    for _ in 0..30 {
        op.send(Message::GoalCmd { x: Metres(3.0), y: Metres(0.5), z: Metres(0.8) });
        step = rig.run(3).unwrap();
    }
    let odom = step.sensed.odom.unwrap().value;
    let Some(TaskInput::Navigation { ee_target }) = task(&mut rig, &odom) else {
        panic!("a task input");
    };
    assert!(odom.x.get() > 0.5, "{odom:?}");
    assert!((ee_target[0] - (3.0 - odom.x.get())).abs() < 0.02, "{ee_target:?} at {odom:?}");
    assert!((ee_target[1] - 0.5).abs() < 0.02 && (ee_target[2] - 0.8).abs() < 1e-3);
    op.send(Message::EpisodeCmd { action: EpisodeAction::Stop });
    rig.run(1);
    assert_eq!(task(&mut rig, &odom), None, "stopped");
    let s = *rig.ctrl.operator().unwrap().stats();
    assert_eq!((s.goals, s.starts, s.stops, s.goal_timeouts), (31, 1, 1, 0));
    // Telemetry at 10 Hz with the controller's state and the values set.
    rig.ctrl.set_telemetry(Telemetry {
        stop_reason: stop_reason::OPERATOR,
        overruns: 3,
        beta: 1.0,
    });
    let before = rig.ctrl.stats().telemetry;
    op.telemetry();
    let mut t = Vec::new();
    for _ in 0..30 {
        rig.run(1);
        t.extend(op.telemetry()); // drained every tick: a port's receive queue is bounded
    }
    assert_eq!(t.len(), 10, "10 Hz over one second");
    assert_eq!(rig.ctrl.stats().telemetry - before, 10);
    let Message::CtrlTelemetry { stop_reason, overruns, beta, .. } = t[9] else { unreachable!() };
    assert_eq!((stop_reason, overruns), (stop_reason::OPERATOR, 3));
    assert!((beta - 1.0).abs() < 1e-4);
    assert_eq!(rig.node.stats().rejected, 0);
}
