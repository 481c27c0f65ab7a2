//! The ROS backend against a real ROS 1 master (Debian's `roscore`) and a fake HSR-B written
//! with rospy (`tests/ros/fake_hsr.py`), both started by `scripts/ros-test.sh`, which runs these
//! tests with `--ignored` and `RAMM_ROS_MASTER` / `RAMM_ROS_RECORD` set (without them they fail,
//! they never pass vacuously).
//!
//! Each fault test drives the fake robot with the shipped navigation student through
//! `ControlLoop → Cycle → Safety → RosHsr` at 30 Hz in real time, checks that the base is
//! commanded to move, injects one fault, and measures when the twist turns zero — both in what
//! the controller sent and in what the fake robot received (its command record). The bound of
//! each case is the rule that catches it plus one 30 Hz tick and a 50 ms transport margin.

use ramm_core::control::{ControlLoop, Mode};
use ramm_core::obs::{DEPTH_LEN, TaskInput};
use ramm_hal::cycle::{Cycle, TickInput};
use ramm_hal::device::{DepthCamera, EStop, JointSensor, OdometrySensor, Poll};
use ramm_hal::error::ErrorKind;
use ramm_hal::ros::hsr::{HsrRosConfig, RosHsr};
use ramm_hal::ros::msg::Text;
use ramm_hal::ros::node::{NodeConfig, Publisher};
use ramm_hal::safety::{SafetyConfig, StopReason};
use ramm_hal::units::Instant;
use ramm_testkit::ShippedStudent;
use ramm_weights::reference;
use std::sync::Mutex;
use std::time::{Duration, Instant as StdInstant, SystemTime, UNIX_EPOCH};

static SERIAL: Mutex<()> = Mutex::new(());
const TASK: TaskInput = TaskInput::Navigation { ee_target: [1.5, 0.5, 0.7] };

fn env(k: &str) -> String {
    std::env::var(k)
        .unwrap_or_else(|_| panic!("{k} is not set: run these tests with scripts/ros-test.sh"))
}

fn wall() -> f64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_secs_f64()
}

struct Rig {
    hsr: RosHsr,
    fault: Publisher<Text>,
    cycle: Cycle,
    t0: StdInstant,
    depth: Vec<f32>,
    depth_stamp: Instant,
    ticks: u64,
}

/// One tick's outcome, timed on the wall clock.
#[derive(Clone, Copy, Debug)]
struct Tick {
    wall: f64,
    stop: Option<StopReason>,
    moving: bool,
    mode: Option<Mode>,
}

impl Rig {
    fn new(name: &str) -> Rig {
        let node = NodeConfig {
            master_uri: env("RAMM_ROS_MASTER"),
            host: "127.0.0.1".into(),
            ..NodeConfig::from_env(name)
        };
        let hsr = RosHsr::connect(node, HsrRosConfig::default()).expect("the backend connects");
        let fault = hsr.node().advertise::<Text>("/fake_hsr/fault", false).unwrap();
        let t0 = StdInstant::now();
        while fault.subscribers() == 0 || hsr.command_subscribers().contains(&0) {
            assert!(t0.elapsed() < Duration::from_secs(10), "the fake HSR did not subscribe");
            std::thread::sleep(Duration::from_millis(20));
        }
        let rig = Rig {
            hsr,
            fault,
            cycle: Cycle::new(SafetyConfig::HSR),
            t0,
            depth: vec![0.0; DEPTH_LEN],
            depth_stamp: Instant::ZERO,
            ticks: 0,
        };
        rig.inject("reset");
        rig
    }

    fn now(&self) -> Instant {
        Instant::from_micros(self.t0.elapsed().as_micros() as u64 + 1_000_000)
    }

    /// Sends `fault` to the fake robot and returns when it logged taking it (topics are not
    /// ordered among each other: a command sent right after must not overtake it).
    fn inject(&self, fault: &str) -> f64 {
        let t = wall();
        assert_eq!(
            self.fault.publish(&Text(fault.into())),
            1,
            "the fake HSR did not get {fault:?}"
        );
        let entry = format!("\"fault\": \"{fault}\"");
        let start = StdInstant::now();
        while !records_since(t).iter().any(|l| l.contains(&entry)) {
            assert!(start.elapsed() < Duration::from_secs(2), "the fake HSR did not log {fault:?}");
            std::thread::sleep(Duration::from_millis(5));
        }
        t
    }

    /// Polls until every input is fresh and the run-stop released, then clears the latches.
    fn ready(&mut self) {
        let t = StdInstant::now();
        loop {
            let now = self.now();
            self.hsr.poll(now).unwrap();
            let fresh = |s: Option<Instant>| {
                s.is_some_and(|s| now.saturating_since(s).as_micros() < 150_000)
            };
            let j = self.hsr.joint_state().unwrap().map(|s| s.stamp);
            let o = self.hsr.odometry().unwrap().map(|s| s.stamp);
            let d = self.hsr.depth_frame(&mut self.depth).unwrap();
            if fresh(j) && fresh(o) && fresh(d) && !self.hsr.engaged().unwrap() {
                break;
            }
            assert!(t.elapsed() < Duration::from_secs(10), "inputs not ready: {j:?} {o:?} {d:?}");
            std::thread::sleep(Duration::from_millis(33));
        }
        assert!(!self.cycle.safety_mut().reset(false));
        self.cycle.start_episode();
    }

    /// Runs the student for `secs` at 30 Hz.
    fn run(&mut self, ctl: &mut ControlLoop<'_, '_>, secs: f64) -> Vec<Tick> {
        let period = Duration::from_micros(33_333);
        let start = StdInstant::now();
        let mut next = start;
        let mut out = Vec::new();
        while start.elapsed().as_secs_f64() < secs {
            let now = self.now();
            if let Some(t) = self.hsr.depth_frame(&mut self.depth).unwrap() {
                self.depth_stamp = t;
            }
            let input = TickInput {
                task: TASK,
                depth: &self.depth,
                depth_stamp: self.depth_stamp,
                episode_start: self.ticks == 0,
            };
            self.ticks += 1;
            let r = self.cycle.tick(now, &mut self.hsr, &input, |f| ctl.tick(now, f, 0.0));
            out.push(Tick {
                wall: wall(),
                stop: r.verdict.stop,
                moving: !r.verdict.base_stopped(),
                mode: r.command.map(|c| c.mode),
            });
            next += period;
            std::thread::sleep(next.saturating_duration_since(StdInstant::now()));
        }
        out
    }
}

/// The fake robot's record entries logged at or after `since` (wall time).
fn records_since(since: f64) -> Vec<String> {
    let text = std::fs::read_to_string(env("RAMM_ROS_RECORD")).unwrap();
    text.lines()
        .filter(|l| {
            field(l, "\"t\": ").and_then(|v| v.parse::<f64>().ok()).is_some_and(|t| t >= since)
        })
        .map(String::from)
        .collect()
}

/// Twists the fake robot received after `since` (wall time): `(t, moving)`.
fn received(since: f64) -> Vec<(f64, bool)> {
    records_since(since)
        .iter()
        .filter_map(|l| {
            let t: f64 = field(l, "\"t\": ")?.parse().ok()?;
            if !l.contains("\"topic\": \"twist\"") {
                return None;
            }
            let v = l.split("\"v\": [").nth(1)?.split(']').next()?;
            Some((t, v.split(',').any(|x| x.trim().parse::<f64>().ok().is_none_or(|x| x != 0.0))))
        })
        .collect()
}

fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let rest = line.split(key).nth(1)?;
    Some(rest.split([',', '}']).next()?.trim())
}

/// The seconds from `t` to the tick that stopped the base — with `stays`, the first tick of the
/// run of stopped ticks that lasts to the end (an earlier stop the base recovered from is a
/// scheduling hiccup of this shared machine, caught by the controller's own staleness rules, not
/// the fault's); without, the first stopped tick. `None` when the base was moving at the end
/// although it should have stayed stopped, or never stopped.
fn stop_latency(
    ticks: &[Tick],
    t: f64,
    stays: bool,
) -> Option<(f64, Option<StopReason>, Option<Mode>)> {
    let k = if stays {
        let last_moving = ticks.iter().rposition(|k| k.moving);
        last_moving.map_or(0, |i| i + 1)
    } else {
        ticks.iter().position(|k| !k.moving)?
    };
    let k = ticks.get(k)?;
    Some((k.wall - t, k.stop, k.mode))
}

/// Drives, injects `fault`, and checks that the base stops within `bound_s` at the controller
/// and at the robot, and (with `stays`) stays stopped.
fn fault_case(name: &str, fault: &str, bound_s: f64, stays: bool) -> (Rig, Vec<Tick>) {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let mut rig = Rig::new(&format!("ramm_test_{name}"));
    rig.ready();
    let before = rig.run(&mut ctl, 1.0);
    let moving = before.iter().rev().take(15).filter(|k| k.moving).count();
    assert!(
        moving >= 12,
        "{name}: the student did not drive before the fault: {:?}",
        &before[before.len() - 15..]
    );
    let t = rig.inject(fault);
    let after = rig.run(&mut ctl, 1.5);
    let (latency, stop, mode) = stop_latency(&after, t, stays)
        .unwrap_or_else(|| panic!("{name}: the base did not stop (and stay stopped: {stays})"));
    println!("{name}: stopped {:.0} ms after the fault ({stop:?}, {mode:?})", latency * 1e3);
    assert!(latency <= bound_s, "{name}: stopped after {latency:.3} s, bound {bound_s} s");
    std::thread::sleep(Duration::from_millis(200));
    let got = received(t);
    let first = if stays {
        got.iter().rposition(|&(_, m)| m).map_or(0, |i| i + 1)
    } else {
        got.iter().position(|&(_, m)| !m).expect("the robot never received a zero twist")
    };
    assert!(first < got.len(), "{name}: the robot's last twist moves");
    let at_robot = got[first].0 - t;
    println!("{name}: the robot received zero twist {:.0} ms after the fault", at_robot * 1e3);
    assert!(at_robot <= bound_s + 0.05, "{name}: zero twist at the robot after {at_robot:.3} s");
    rig.inject("reset");
    (rig, after)
}

const TICK: f64 = 1.0 / 30.0;

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn the_runstop_button_stops_the_base() {
    // The fake publishes the button at 10 Hz.
    let (_, after) = fault_case("runstop", "runstop", 0.1 + TICK + 0.05, true);
    assert!(after.iter().any(|k| k.stop == Some(StopReason::EStop)));
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_bumper_in_contact_stops_the_base() {
    let (_, after) = fault_case("bumper", "bumper", 0.1 + TICK + 0.05, true);
    assert!(after.iter().any(|k| k.stop == Some(StopReason::EStop)));
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn silent_joint_states_stop_the_base() {
    // The controller's proprioception age limit: two periods.
    fault_case("silent_joints", "silence joint_states", 2.0 * TICK + TICK + 0.05, true);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn silent_odometry_stops_the_base() {
    fault_case("silent_odom", "silence odom", 2.0 * TICK + TICK + 0.05, true);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_silent_camera_stops_the_base() {
    // Depth may be 150 ms old.
    fault_case("silent_depth", "silence depth", 0.15 + TICK + 0.05, true);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_silent_runstop_topic_reads_as_engaged() {
    let (_, after) = fault_case("silent_runstop", "silence runstop", 0.5 + TICK + 0.05, true);
    assert!(after.iter().any(|k| k.stop == Some(StopReason::EStop)));
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn stale_stamps_stop_the_base() {
    fault_case("stale", "stale", TICK + 0.05, true);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_half_second_stall_stops_the_base_and_latches_as_a_silent_runstop() {
    // Everything stops for 0.5 s, the run-stop topic too: stale proprioception stops the base
    // first, then the run-stop's silence (0.5 s) latches the e-stop until an operator reset.
    let (_, after) = fault_case("stall", "stall 0.5", 2.0 * TICK + TICK + 0.05, true);
    assert_eq!(after.last().unwrap().stop, Some(StopReason::EStop));
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_shorter_stall_stops_the_base_and_it_drives_again_after() {
    let (_, after) = fault_case("short_stall", "stall 0.3", 2.0 * TICK + TICK + 0.05, false);
    assert!(after.iter().rev().take(5).all(|k| k.moving), "the student did not drive again");
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn joint_states_missing_a_joint_are_dropped_counted_and_stop_the_base() {
    let (rig, _) = fault_case("missing_joint", "missing_joint", 2.0 * TICK + TICK + 0.05, true);
    assert!(rig.hsr.stats().incomplete_joint_states > 0);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_nan_joint_stops_the_base() {
    fault_case("nan_joint", "nan_joint", TICK + 0.05, true);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn images_of_an_unknown_encoding_are_counted_and_stop_the_base() {
    let (rig, _) = fault_case("encoding", "encoding", 0.15 + TICK + 0.05, true);
    assert!(rig.hsr.stats().bad_images > 0);
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn a_wall_nearer_than_the_xtion_sees_is_a_blind_camera() {
    let (_, after) = fault_case("near_wall", "wall 0.3", 0.1 + TICK + 0.05, true);
    assert!(after.iter().any(|k| matches!(k.mode, Some(Mode::Safe(_)))));
}

#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh"]
fn the_head_reaches_its_commanded_pose_and_commands_arrive_as_sent() {
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut rig = Rig::new("ramm_test_head");
    rig.ready();
    let t = wall();
    rig.hsr.command_head([0.0, -0.52], Duration::from_millis(500));
    let start = StdInstant::now();
    loop {
        rig.hsr.poll(rig.now()).unwrap();
        let [pan, tilt] = rig.hsr.head_pose();
        if pan.abs() < 0.01 && (tilt + 0.52).abs() < 0.01 {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(3), "head at {pan}, {tilt}");
        std::thread::sleep(Duration::from_millis(20));
    }
    // The Xtion's camera_info arrived and matches the camera model.
    assert_eq!(rig.hsr.camera(), Some(ramm_core::camera::Camera::XTION));
    // The gripper command and the arm targets arrive with their names and times.
    use ramm_hal::device::{ArmDrive, GripperDrive};
    let now = rig.now();
    rig.hsr.set_gripper(now, ramm_core::action::Gripper::Close).unwrap();
    let pose = ramm_hal::types::ArmPose::from_array([0.31, -1.5, 0.0, -0.1, 0.2]);
    rig.hsr.set_arm_targets(now, &pose).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let after = records_since(t);
    assert!(
        after.iter().any(|l| l.contains("\"topic\": \"head\"") && l.contains("-0.52")),
        "{after:?}"
    );
    assert!(
        after.iter().any(|l| l.contains("\"topic\": \"gripper\"")
            && l.contains("hand_motor_joint")
            && l.contains("-0.798")),
        "{after:?}"
    );
    assert!(
        after.iter().any(|l| l.contains("\"topic\": \"arm\"")
            && l.contains("\"wrist_roll_joint\"")
            && l.contains("0.2")
            && l.contains("\"time_from_start\": 0.1")),
        "{after:?}"
    );
    rig.inject("reset");
}

/// Run last, alone: kills the master (`RAMM_ROSCORE_PID`).
#[test]
#[ignore = "needs a ROS master and the fake HSR: scripts/ros-test.sh (kills the master)"]
fn a_dead_master_stops_the_base_and_latches() {
    let pid = env("RAMM_ROSCORE_PID");
    let _g = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let mut student = ShippedStudent::default();
    let mut ctl = student.control_loop(reference::CONFIG);
    let mut rig = Rig::new("ramm_test_master");
    rig.ready();
    let before = rig.run(&mut ctl, 1.0);
    assert!(before.iter().rev().take(15).filter(|k| k.moving).count() >= 8, "not driving");
    let t = wall();
    let killed = std::process::Command::new("kill").arg(&pid).status().unwrap();
    assert!(killed.success(), "kill {pid}");
    let after = rig.run(&mut ctl, 2.0);
    let (latency, stop, _) =
        stop_latency(&after, t, true).expect("the base stopped and stayed stopped");
    println!("dead master: stopped {:.0} ms after the kill ({stop:?})", latency * 1e3);
    // The master timeout, one ping period and one tick.
    assert!(latency <= 0.5 + 0.2 + TICK + 0.05, "{latency}");
    let last = after.last().unwrap().stop;
    assert!(matches!(last, Some(StopReason::Fault(ErrorKind::Other))), "latched: {last:?}");
    std::thread::sleep(Duration::from_millis(200));
    let got = received(t);
    let first = got.iter().rposition(|&(_, m)| m).map_or(0, |i| i + 1);
    assert!(first < got.len(), "the robot's last twist moves");
    assert!(got[first].0 - t <= 0.5 + 0.2 + TICK + 0.1);
}
