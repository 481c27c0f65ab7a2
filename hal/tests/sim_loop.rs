//! The shipped student on `ramm-core`'s `ControlLoop`, through `Cycle` and the safety layer, on
//! the sim backend (a small kinematic world) and over the virtual CAN bus; and the mock backend.

mod common;

use ramm_core::action::{Gripper, Setpoint};
use ramm_core::control::Mode;
use ramm_core::obs::{DEPTH_LEN, TaskInput};
use ramm_hal::cycle::{Cycle, TickInput};
use ramm_hal::device::{DepthCamera, Poll};
use ramm_hal::error::ErrorKind;
use ramm_hal::limits::HSR;
use ramm_hal::mock::{MockError, MockRobot};
use ramm_hal::safety::{SafetyConfig, StopReason};
use ramm_hal::sim::{SimBackend, SimWorld};
use ramm_hal::types::{ArmPose, ArmRates, JointState, Odometry, Stamped, Twist};
use ramm_hal::units::{Instant, Metres, PERIOD, Radians};
use ramm_testkit::ShippedStudent;
use ramm_weights::reference;

/// A kinematic HSR: the base follows the commanded twist under its acceleration limits, the arm
/// reaches its targets at the joint velocity limits, the camera sees a flat floor; depth at
/// 10 Hz, each frame with its own sensor noise (one pixel; an unchanged image would be a frozen
/// camera, which the control loop stops for).
struct Floor {
    odom: Odometry,
    q: [f32; 5],
    qd: [f32; 5],
    depth: Vec<f32>,
    steps: u64,
}

impl Floor {
    fn new() -> Self {
        Self {
            odom: Odometry::default(),
            q: common::Q0,
            qd: [0.0; 5],
            depth: vec![3.0; DEPTH_LEN],
            steps: 0,
        }
    }
}

impl SimWorld for Floor {
    fn advance(&mut self, sp: &Setpoint) {
        let dt = PERIOD.as_secs_f32();
        let mut tw = self.odom.twist.to_array();
        for ((v, want), a) in tw.iter_mut().zip(sp.base_twist).zip(HSR.base_accel) {
            *v = want.max(*v - a * dt).min(*v + a * dt);
        }
        self.odom.twist = Twist::from_array(tw);
        let (s, c) = self.odom.yaw.get().sin_cos();
        self.odom.x = Metres(self.odom.x.get() + (c * tw[0] - s * tw[1]) * dt);
        self.odom.y = Metres(self.odom.y.get() + (s * tw[0] + c * tw[1]) * dt);
        self.odom.yaw = Radians(self.odom.yaw.get() + tw[2] * dt);
        for (((q, qd), t), v) in self
            .q
            .iter_mut()
            .zip(&mut self.qd)
            .zip(sp.arm_targets)
            .zip(HSR.joint_velocity.to_array())
        {
            let step = (t - *q).clamp(-v * dt, v * dt);
            *q += step;
            *qd = step / dt;
        }
        self.steps += 1;
    }
    fn joint_state(&mut self) -> JointState {
        JointState {
            position: ArmPose::from_array(self.q),
            velocity: ArmRates::from_array(self.qd),
            ..Default::default()
        }
    }
    fn odometry(&mut self) -> Odometry {
        self.odom
    }
    fn depth(&mut self) -> Option<(&[f32], bool)> {
        let new = self.steps.is_multiple_of(u64::from(ramm_core::obs::DEPTH_EVERY_TICKS));
        if new {
            self.depth[0] = 3.0 + (self.steps / 3 % 100) as f32 * 1e-3;
        }
        Some((&self.depth, new))
    }
}

const TASK: TaskInput = TaskInput::Navigation { ee_target: [1.5, 0.5, 0.7] };

#[test]
fn the_student_drives_the_simulated_robot_through_the_hal() {
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let mut robot = SimBackend::new(Floor::new());
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut depth = vec![0.0; DEPTH_LEN];
    let mut depth_stamp = Instant::ZERO;
    let mut now = Instant::from_micros(10_000_000);
    robot.poll(now).unwrap(); // the first depth frame
    let mut policy_ticks = 0;
    for k in 0..150u64 {
        if let Some(t) = robot.depth_frame(&mut depth).unwrap() {
            depth_stamp = t;
        }
        let input = TickInput { task: TASK, depth: &depth, depth_stamp, episode_start: k == 0 };
        let r = cycle.tick(now, &mut robot, &input, |frame| ctl.tick(now, frame, 0.5));
        let cmd = r.command.expect("the sim always has a state");
        policy_ticks += usize::from(cmd.mode == Mode::Policy);
        assert_eq!(r.verdict.stop, None, "tick {k}: {:?}", r.verdict);
        // The HAL's independent limits agree with the core's post-processing: nothing clamped.
        assert!(!r.verdict.limited, "tick {k}: {:?} vs {:?}", cmd.setpoint, r.verdict);
        now += PERIOD;
    }
    // Depth arrives at 10 Hz and stays fresh enough: the student ran every tick.
    assert_eq!(policy_ticks, 150);
    assert_eq!(robot.steps(), 149);
    assert_eq!(ctl.stats().stale_depth, 0);
    // The world moved the way the HAL said (the student does something, not nothing).
    let o = robot.world().odom;
    assert!(o.x.get().abs() + o.y.get().abs() + o.yaw.get().abs() > 1e-3, "{o:?}");
}

/// Regression: when `ramm-core`'s loop falls back to its safe command before any policy
/// command (here: no depth frame yet), its post-processor used to hold the arm at the all-zero
/// pose, and the next policy commands ramped from there. The core now holds the arm where it is
/// measured; the HAL independently turns any safe command into holding where the arm is, and its
/// lead limit keeps the following targets within 0.2 of the measured joints.
#[test]
fn the_hal_holds_the_arm_where_it_is_when_the_core_falls_back_to_its_safe_command() {
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let mut robot = SimBackend::new(Floor::new());
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut depth = vec![0.0; DEPTH_LEN];
    let mut depth_stamp = Instant::ZERO;
    let mut now = Instant::from_micros(10_000_000);
    for k in 0..10u64 {
        if let Some(t) = robot.depth_frame(&mut depth).unwrap() {
            depth_stamp = t;
        }
        let input = TickInput { task: TASK, depth: &depth, depth_stamp, episode_start: k == 0 };
        let r = cycle.tick(now, &mut robot, &input, |frame| ctl.tick(now, frame, 0.5));
        let core = r.command.unwrap();
        let q = r.sensed.joints.unwrap().value.position.to_array();
        let sent = r.verdict.arm.unwrap().to_array();
        if k == 0 {
            assert!(matches!(core.mode, Mode::Safe(_)));
            assert_eq!(core.setpoint.arm_targets, q, "the core holds the measured arm");
            assert_eq!(r.verdict.stop, Some(StopReason::Controller));
            assert_eq!(sent, q, "the HAL holds where the arm is");
        }
        for j in 0..5 {
            assert!((sent[j] - q[j]).abs() <= 0.2 + 1e-5, "tick {k} joint {j}: {sent:?} vs {q:?}");
        }
        now += PERIOD;
    }
    let flex = robot.world().q[1];
    assert!(flex < -1.2, "the arm did not swing toward flex 0: {flex}");
}

#[test]
fn an_estop_in_the_simulator_stops_the_loop() {
    use ramm_hal::device::EStop;
    let mut robot = SimBackend::new(Floor::new());
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut now = Instant::ZERO;
    let forward = common::FORWARD;
    for _ in 0..30 {
        let s = cycle.sense(now, &mut robot);
        cycle.actuate(now, &mut robot, Some(&forward), s.joints.as_ref());
        now += PERIOD;
    }
    assert!(robot.world().odom.twist.vx.get() > 0.29);
    robot.engage(now).unwrap();
    let s = cycle.sense(now, &mut robot);
    let v = cycle.actuate(now, &mut robot, Some(&forward), s.joints.as_ref());
    assert_eq!(v.stop, Some(StopReason::EStop), "in the same tick");
    for _ in 0..10 {
        now += PERIOD;
        let s = cycle.sense(now, &mut robot);
        cycle.actuate(now, &mut robot, Some(&forward), s.joints.as_ref());
    }
    assert_eq!(robot.world().odom.twist.vx.get(), 0.0);
}

#[test]
fn the_mock_records_every_command_and_a_failure_latches() {
    let mut robot = MockRobot::new();
    let q = common::Q0;
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let sp = Setpoint { base_twist: [0.05, 0.0, 0.0], arm_targets: q, gripper: Gripper::Open };
    for k in 0..5u64 {
        let now = Instant::ZERO + PERIOD.saturating_mul(k);
        robot.joints = Some(Stamped::new(
            now,
            JointState { position: ArmPose::from_array(q), ..Default::default() },
        ));
        robot.odom = Some(Stamped::new(now, Odometry::default()));
        if k == 3 {
            robot.fail = Some((1, ErrorKind::BusOff)); // the poll fails
        }
        let s = cycle.sense(now, &mut robot);
        let v = cycle.actuate(now, &mut robot, Some(&sp), s.joints.as_ref());
        assert_eq!(v.stop.is_some(), k >= 3, "tick {k}");
    }
    assert_eq!(robot.twists().len(), 5);
    assert_eq!(robot.twists()[2].vx.get(), 0.05);
    assert_eq!(robot.twists()[3], Twist::ZERO);
    assert_eq!(robot.arm_targets()[4].to_array(), q);
    assert_eq!(cycle.safety().latched(), Some(StopReason::Fault(ErrorKind::BusOff)));
    assert_eq!(cycle.stats().poll_errors, 1);
    let mut short = [0.0; 3];
    robot.depth = Some((vec![1.0; DEPTH_LEN], Instant::ZERO));
    assert_eq!(robot.depth_frame(&mut short), Err(MockError(ErrorKind::Unsupported)));
}

#[test]
fn the_student_drives_the_virtual_robot_over_can() {
    use ramm_hal::can::HsrCan;
    use ramm_hal::node::HsrNode;
    use ramm_hal::vbus::Bus;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let bus = Bus::new();
    let mut robot = HsrCan::new(bus.attach().unwrap());
    let mut node = HsrNode::new(bus.attach().unwrap(), common::Q0);
    let mut cycle = Cycle::new(SafetyConfig::HSR);
    let mut depth = vec![3.0; DEPTH_LEN];
    let mut now = Instant::from_micros(1_000_000);
    let mut moved = 0.0f32;
    for k in 0..90u64 {
        bus.set_time(now);
        node.step(now);
        // The camera is not on the CAN bus: a fresh frame (with its own noise) every 100 ms.
        let depth_stamp = now.saturating_since(Instant::ZERO).as_micros() / 100_000 * 100_000;
        depth[0] = 3.0 + (depth_stamp / 100_000 % 100) as f32 * 1e-3;
        let input = TickInput {
            task: TASK,
            depth: &depth,
            depth_stamp: Instant::from_micros(depth_stamp),
            episode_start: k == 0,
        };
        let r = cycle.tick(now, &mut robot, &input, |f| ctl.tick(now, f, -0.5));
        // The first tick's state arrived before the receive queue was first seen empty: no
        // bound on its age, so it is not used and the tick stops.
        let want = (k == 0).then_some(StopReason::NoState);
        assert_eq!(r.verdict.stop, want, "tick {k}: {:?}", r.verdict);
        moved = moved.max(node.twist().to_array().iter().map(|v| v.abs()).sum());
        now += PERIOD;
    }
    assert!(moved > 0.0, "the robot followed the student's twists");
    assert_eq!(robot.receiver_stats().lost + robot.stats().rx_rejected, 0);
    assert_eq!(node.stats().rejected, 0, "every command the HAL sent was valid on the wire");
}

/// The operator's station drives the run over the same bus: nothing moves before its episode
/// start; then the student runs with the operator's goal (sent in the episode frame, seen in the
/// base frame) and β (`hal/tests/operator_link.rs` has the refusals); when the station goes quiet
/// the β falls back to the configured one and, the goal lapsing, the controller stops.
#[test]
fn the_operator_starts_the_episode_and_sets_beta_over_can() {
    use ramm_hal::protocol::{EpisodeAction, Message};
    use ramm_hal::vbus::Bus;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let bus = Bus::new();
    let Operated { mut robot, mut node, mut station, mut session, .. } = Operated::new(&bus);
    let mut depth = vec![3.0; DEPTH_LEN];
    let mut now = Instant::from_micros(1_000_000);
    let goal = Message::GoalCmd { x: Metres(1.5), y: Metres(0.5), z: Metres(0.7) };
    let (mut betas, mut stops, mut moving_before_start) = (Vec::new(), 0, false);
    for k in 0..120u64 {
        bus.set_time(now);
        node.step(now);
        station.telemetry(); // drained: its receive queue is bounded
        if k < 60 && k % 3 == 0 {
            station.send(goal);
            station.send(Message::RiskCmd { beta: 0.5 });
        }
        if k == 10 {
            station.send(Message::EpisodeCmd { action: EpisodeAction::Start });
        }
        let depth_stamp = now.saturating_since(Instant::ZERO).as_micros() / 100_000 * 100_000;
        depth[0] = 3.0 + (depth_stamp / 100_000 % 100) as f32 * 1e-3;
        let r =
            session.tick(now, &mut robot, &depth, Instant::from_micros(depth_stamp), |f, beta| {
                ctl.tick(now, f, beta)
            });
        match r.command {
            Some(c) if c.mode == Mode::Policy => {
                assert!(!r.waiting);
                betas.push((k, c.beta));
            }
            Some(_) => {}
            None => {
                assert!(r.verdict.base_stopped(), "no policy, no motion: {:?}", r.verdict);
                assert_eq!(r.stop_code(), ramm_hal::protocol::stop_reason::OPERATOR);
                stops += 1;
                moving_before_start |= k < 10 && node.twist().to_array().iter().any(|v| *v != 0.0);
            }
        }
        assert_eq!(r.started, k == 11, "the start is taken at the tick after its frame");
        now += PERIOD;
    }
    assert!(!moving_before_start, "nothing moves before the episode starts");
    let first = betas.first().map(|b| b.0);
    assert_eq!(first, Some(11), "the student runs from the tick after the start: {betas:?}");
    assert!(betas.iter().all(|&(_, b)| b == 0.5), "the operator's β throughout: {betas:?}");
    // The last goal and β frames went out at tick 57; both lapse 500 ms (15 ticks) later and
    // the controller stops (no goal, no task input): policy ticks end by tick 72.
    let last = betas.last().unwrap().0;
    assert!((70..=73).contains(&last), "policy ticks end when the goal lapses: {last}");
    assert!(stops >= 11 + 120 - 74, "stopped before the start and after the lapse: {stops}");
    let s = *robot.operator().unwrap().stats();
    assert_eq!((s.risk_accepted, s.starts, s.goal_timeouts, s.risk_timeouts), (20, 1, 1, 1));
    assert_eq!(robot.operator_mut().unwrap().beta(now), 0.0, "the configured β after the lapse");
    assert_eq!(node.stats().rejected, 0);
}

/// An episode start sent before any goal is kept until the policy first runs: the policy's first
/// tick of the episode is an episode start (its memory is reset), and no later one is.
#[test]
fn a_start_before_the_goal_reaches_the_policys_first_tick() {
    use ramm_hal::protocol::{EpisodeAction, Message};
    use ramm_hal::vbus::Bus;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let bus = Bus::new();
    let mut rig = Operated::new(&bus);
    let mut starts = Vec::new();
    for k in 0..40u64 {
        let mut send = Vec::new();
        if k == 5 {
            send.push(Message::EpisodeCmd { action: EpisodeAction::Start });
        }
        if k >= 12 && k.is_multiple_of(3) {
            send.push(Message::GoalCmd { x: Metres(1.5), y: Metres(0.5), z: Metres(0.7) });
        }
        rig.tick(&send, |now, f, beta| {
            starts.push((k, f.episode_start));
            ctl.tick(now, f, beta)
        });
    }
    assert_eq!(starts.first(), Some(&(13, true)), "the policy's first tick: {starts:?}");
    assert!(starts[1..].iter().all(|&(_, s)| !s), "one start per episode: {starts:?}");
}

/// The operator resets a latched stop over CAN: the robot's e-stop button latches a stop on both
/// sides; releasing the button clears neither; the operator's `EPISODE_CMD` Reset resets the
/// robot and clears the controller's latch within a few ticks, but nothing moves until the next
/// Start. A reset while the button is still pressed clears nothing and gives up after the
/// reset window.
#[test]
fn the_operators_reset_clears_a_latched_stop_and_motion_waits_for_the_next_start() {
    use ramm_hal::protocol::{EpisodeAction, Message, NodeMode};
    use ramm_hal::safety::StopReason;
    use ramm_hal::vbus::Bus;
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let bus = Bus::new();
    let mut rig = Operated::new(&bus);
    let mut tick = |k: u64, send: &[Message], button: Option<bool>| {
        if let Some(b) = button {
            rig.node.set_button(b);
        }
        let goal = Message::GoalCmd { x: Metres(1.5), y: Metres(0.5), z: Metres(0.7) };
        let mut frames = send.to_vec();
        if k.is_multiple_of(3) {
            frames.insert(0, goal);
        }
        let r = rig.tick(&frames, |now, f, beta| ctl.tick(now, f, beta));
        (r, rig.session.cycle().safety().latched(), rig.node.mode())
    };
    let start = [Message::EpisodeCmd { action: EpisodeAction::Start }];
    let reset = [Message::EpisodeCmd { action: EpisodeAction::Reset }];
    for k in 0..20 {
        tick(k, if k == 1 { &start } else { &[] }, None);
    }
    // The button: both sides latch.
    let (_, latched, mode) = tick(20, &[], Some(true));
    assert_eq!(mode, NodeMode::EStop);
    for k in 21..25 {
        tick(k, &[], None);
    }
    let (_, latched_after, _) = tick(25, &[], Some(false));
    assert!(latched.is_some() || latched_after.is_some());
    assert_eq!(latched_after, Some(StopReason::EStop));
    for k in 26..35 {
        let (r, l, m) = tick(k, &[], None);
        assert_eq!((l, m), (Some(StopReason::EStop), NodeMode::EStop), "no reset, no clearing");
        assert!(r.command.is_none_or(|c| c.mode != Mode::Policy));
    }
    // The operator's reset.
    tick(35, &reset, None);
    let mut cleared_at = None;
    for k in 36..50 {
        let (r, l, m) = tick(k, &[], None);
        if r.cleared {
            cleared_at = Some(k);
        }
        if cleared_at.is_some() {
            assert_eq!(l, None, "cleared and stays clear");
            assert_ne!(m, NodeMode::EStop);
        }
        assert!(r.command.is_none(), "the reset ended the episode: nothing runs at {k}");
        assert!(r.verdict.base_stopped());
    }
    let cleared_at = cleared_at.expect("the reset clears the controller's latch");
    assert!(cleared_at <= 39, "within a few ticks of the reset: {cleared_at}");
    // The next Start runs the policy again.
    tick(50, &start, None);
    let ran = (51..60).filter(|&k| tick(k, &[], None).0.command.is_some()).count();
    assert!(ran >= 8, "the policy runs after the next start: {ran} ticks");
    // A reset while the button is pressed clears nothing, and the controller gives up after
    // the reset window (500 ms = 15 ticks): releasing the button later clears nothing either.
    tick(60, &[], Some(true));
    tick(61, &reset, None);
    for k in 62..90 {
        let (r, l, _) = tick(k, &[], if k == 82 { Some(false) } else { None });
        assert!(!r.cleared && l.is_some(), "still latched at {k}");
    }
    let s = *rig.robot.operator().unwrap().stats();
    assert_eq!((s.starts, s.resets), (2, 2));
}

/// A controller that restarted after a fault (its fault handler engaged the robot's e-stop,
/// then the MCU reset) counts its `ESTOP_CMD` frames from 0 again, behind the counter the robot
/// accepted last: the robot refuses them as stale until it follows the new sequence. The
/// operator's one reset must still clear both sides.
#[test]
fn a_restarted_controllers_reset_clears_the_stop_its_predecessor_engaged() {
    use ramm_hal::device::EStop;
    use ramm_hal::protocol::{EpisodeAction, Message, NodeMode};
    use ramm_hal::vbus::Bus;
    let bus = Bus::new();
    let mut rig = Operated::new(&bus);
    let reset = [Message::EpisodeCmd { action: EpisodeAction::Reset }];
    {
        // The controller before the restart: its counter had reached 6 when its fault
        // handler engaged the e-stop.
        let mut before = ramm_hal::can::HsrCan::new(bus.attach().unwrap());
        for _ in 0..7 {
            before.engage(rig.now).unwrap();
        }
    }
    let hold = |_: Instant, _: &ramm_core::control::SensorFrame<'_>, _: f32| {
        unreachable!("no episode runs")
    };
    for _ in 0..5 {
        rig.tick(&[], hold);
    }
    assert_eq!(rig.node.mode(), NodeMode::EStop);
    assert_eq!(rig.session.cycle().safety().latched(), Some(StopReason::EStop));
    let stale_before = rig.node.receiver_stats().stale;
    rig.tick(&reset, hold);
    let mut cleared_at = None;
    for k in 0..15 {
        let r = rig.tick(&[], hold);
        if r.cleared {
            cleared_at = Some(k);
        }
    }
    let refused = rig.node.receiver_stats().stale - stale_before;
    assert!(refused >= 2, "the robot refused the restarted counter: {refused} stale frames");
    assert!(cleared_at.is_some(), "one operator reset clears the stop ({refused} refused)");
    assert_ne!(rig.node.mode(), NodeMode::EStop);
    assert_eq!(rig.session.cycle().safety().latched(), None);
}

/// A reset sent while the robot's button is still pressed does nothing, and is not repeated:
/// releasing the button right after it (inside the reset window) clears nothing on either side.
#[test]
fn a_reset_while_the_button_is_pressed_is_not_repeated_when_it_is_released() {
    use ramm_hal::protocol::{EpisodeAction, Message, NodeMode};
    use ramm_hal::vbus::Bus;
    let bus = Bus::new();
    let mut rig = Operated::new(&bus);
    let reset = [Message::EpisodeCmd { action: EpisodeAction::Reset }];
    let hold = |_: Instant, _: &ramm_core::control::SensorFrame<'_>, _: f32| {
        unreachable!("no episode runs")
    };
    for _ in 0..5 {
        rig.tick(&[], hold);
    }
    rig.node.set_button(true);
    for _ in 0..5 {
        rig.tick(&[], hold);
    }
    assert_eq!(rig.node.mode(), NodeMode::EStop);
    // The operator's frame is taken at the next tick, and the robot reads the controller's
    // reset at the tick after that: the button is still pressed then, released one tick later,
    // well inside the reset window.
    for send in [&reset[..], &[], &[]] {
        rig.tick(send, hold);
        assert_eq!(rig.node.mode(), NodeMode::EStop);
    }
    rig.node.set_button(false);
    for k in 0..30 {
        let r = rig.tick(&[], hold);
        assert!(!r.cleared, "cleared {k} ticks after the release");
        assert_eq!(rig.node.mode(), NodeMode::EStop, "the robot's stop held {k} ticks after");
        assert_eq!(rig.session.cycle().safety().latched(), Some(StopReason::EStop));
    }
}

/// A controller with an operator (β range [−1, 1], default 0), the simulated node and the
/// operator's station on one bus, and a navigation session.
struct Operated<'b> {
    bus: &'b ramm_hal::vbus::Bus,
    robot: ramm_hal::can::HsrCan<ramm_hal::vbus::Port<'b>>,
    node: ramm_hal::node::HsrNode<ramm_hal::vbus::Port<'b>>,
    station: common::Station<'b>,
    session: ramm_hal::session::Session,
    now: Instant,
}

impl<'b> Operated<'b> {
    fn new(bus: &'b ramm_hal::vbus::Bus) -> Self {
        let cfg = ramm_hal::operator::OperatorConfig::new((-1.0, 1.0), 0.0).unwrap();
        Self {
            bus,
            robot: ramm_hal::can::HsrCan::new(bus.attach().unwrap()).with_operator(cfg),
            node: ramm_hal::node::HsrNode::new(bus.attach().unwrap(), common::Q0),
            station: common::Station::new(bus),
            session: ramm_hal::session::Session::new(
                Cycle::new(SafetyConfig::HSR),
                ramm_core::obs::Task::Navigation,
            ),
            now: Instant::from_micros(1_000_000),
        }
    }

    /// One tick: the node steps, the station's telemetry is drained and `send` goes out, then
    /// the session ticks with `policy` (a constant depth image, stamped at 10 Hz).
    fn tick(
        &mut self,
        send: &[ramm_hal::protocol::Message],
        policy: impl FnOnce(
            Instant,
            &ramm_core::control::SensorFrame<'_>,
            f32,
        ) -> ramm_core::control::Command,
    ) -> ramm_hal::session::SessionReport {
        let now = self.now;
        self.bus.set_time(now);
        self.node.step(now);
        self.station.telemetry(); // drained: its receive queue is bounded
        for m in send {
            self.station.send(*m);
        }
        let depth = [3.0; DEPTH_LEN];
        let stamp = Instant::from_micros(now.as_micros() / 100_000 * 100_000);
        let r = self.session.tick(now, &mut self.robot, &depth, stamp, |f, b| policy(now, f, b));
        self.now += PERIOD;
        r
    }
}
