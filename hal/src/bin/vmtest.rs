//! The SocketCAN test, run as the only program of a throw-away VM (`scripts/vm-can-test.sh`).
//!
//! It creates `vcan0`, then runs the real `socketcan` backend against the simulated HSR node
//! over it: a raw round trip through `embedded_can::blocking::Can`, commands out and states back
//! through `HsrCan` + `Cycle` at 30 Hz on the real-time runner, a command timeout that makes the
//! robot stop by itself, an e-stop round trip, and a malformed frame rejected by the robot.
//! Prints one `VMTEST <name> ok|FAILED: why` line per test and `VMTEST N passed, M failed`.

use embedded_can::blocking::Can;
use embedded_can::{Frame, StandardId};
use ramm_core::action::{Gripper, Setpoint};
use ramm_hal::can::{CanLink, HsrCan, LinkFault};
use ramm_hal::cycle::Cycle;
use ramm_hal::device::{Clock, EStop, OdometrySensor};
use ramm_hal::node::HsrNode;
use ramm_hal::protocol::{FaultCode, NodeMode};
use ramm_hal::runner::{Periodic, Runner, RunnerConfig, StdTime, TickInfo};
use ramm_hal::safety::{SafetyConfig, StopReason};
use ramm_hal::socketcan::{SocketCanLink, create_vcan};
use ramm_hal::units::Instant;
use std::ops::ControlFlow;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

const IFACE: &str = "vcan0";
const Q0: [f32; 5] = [0.3, -1.57, 0.0, 0.0, 0.0];
const FORWARD: Setpoint =
    Setpoint { base_twist: [0.2, 0.0, 0.0], arm_targets: Q0, gripper: Gripper::Hold };

type Outcome = Result<String, String>;

macro_rules! check {
    ($cond:expr, $($msg:tt)+) => {
        let ok: bool = $cond;
        if !ok {
            return Err(format!($($msg)+));
        }
    };
}

fn raw_round_trip() -> Outcome {
    let mut a =
        SocketCanLink::open(IFACE, Duration::from_millis(200)).map_err(|e| e.to_string())?;
    let mut b =
        SocketCanLink::open(IFACE, Duration::from_millis(200)).map_err(|e| e.to_string())?;
    let f = socketcan::CanFrame::new(
        StandardId::new(0x100).unwrap(),
        &[7, 0xFA, 0, 0x9C, 0xFF, 0xE8, 3],
    )
    .ok_or("frame")?;
    a.transmit(&f).map_err(|e| e.to_string())?;
    let g = b.receive().map_err(|e| e.to_string())?;
    check!(g.id() == f.id() && g.data() == f.data(), "received {g:?}");
    // Nothing else on the bus: the read timeout expires and is classified as a quiet bus.
    b.set_timeout(Duration::from_millis(50));
    let t = std::time::Instant::now();
    let e = b.receive().err().ok_or("a second frame appeared")?;
    let waited = t.elapsed();
    check!(
        SocketCanLink::classify(&e) == LinkFault::NoFrame,
        "timeout classified as {:?}",
        SocketCanLink::classify(&e)
    );
    check!(waited >= Duration::from_millis(40), "returned after {waited:?}");
    Ok(format!(
        "frame 100#07FA009CFFE803 echoed; empty read returned after {} ms",
        waited.as_millis()
    ))
}

/// The robot node on its own thread, stepped every millisecond on the machine's clock.
struct NodeThread {
    node: Arc<Mutex<HsrNode<SocketCanLink>>>,
    stop: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl NodeThread {
    fn start(time: StdTime) -> Result<Self, String> {
        let link = SocketCanLink::open(IFACE, Duration::ZERO).map_err(|e| e.to_string())?;
        let node = Arc::new(Mutex::new(HsrNode::new(link, Q0)));
        let stop = Arc::new(AtomicBool::new(false));
        let (n, s) = (node.clone(), stop.clone());
        let handle = std::thread::spawn(move || {
            let mut time = time;
            while !s.load(Ordering::Acquire) {
                let now = time.now();
                n.lock().unwrap().step(now);
                std::thread::sleep(Duration::from_millis(1));
            }
        });
        Ok(Self { node, stop, handle: Some(handle) })
    }
    fn with<T>(&self, f: impl FnOnce(&mut HsrNode<SocketCanLink>) -> T) -> T {
        f(&mut self.node.lock().unwrap())
    }
}

impl Drop for NodeThread {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}

/// The controller as the runner's periodic task.
struct Controller {
    robot: HsrCan<SocketCanLink>,
    cycle: Cycle,
    command: Option<Setpoint>,
    ticks: u64,
    stops: u64,
}

impl Periodic for Controller {
    fn tick(&mut self, info: &TickInfo) -> ControlFlow<()> {
        let sensed = self.cycle.sense(info.now, &mut self.robot);
        let v = self.cycle.actuate(
            info.now,
            &mut self.robot,
            self.command.as_ref(),
            sensed.joints.as_ref(),
        );
        self.ticks += 1;
        self.stops += u64::from(v.stop.is_some());
        ControlFlow::Continue(())
    }
    fn shutdown(&mut self, _now: Instant) {}
}

fn run(ctrl: &mut Controller, time: StdTime, ticks: u64) -> ramm_hal::runner::RunReport {
    let cfg = RunnerConfig { max_ticks: Some(ticks), ..RunnerConfig::default() };
    Runner::new(time, cfg).run(ctrl)
}

fn closed_loop() -> Vec<(&'static str, Outcome)> {
    let time = StdTime::new();
    let node = match NodeThread::start(time) {
        Ok(n) => n,
        Err(e) => return vec![("closed_loop", Err(e))],
    };
    let link = match SocketCanLink::open(IFACE, Duration::ZERO) {
        Ok(l) => l,
        Err(e) => return vec![("closed_loop", Err(e.to_string()))],
    };
    let mut ctrl = Controller {
        robot: HsrCan::new(link),
        cycle: Cycle::new(SafetyConfig::HSR),
        command: Some(FORWARD),
        ticks: 0,
        stops: 0,
    };
    let mut out = Vec::new();

    // 1. Commands out, states back: 1.5 s at 30 Hz.
    let report = run(&mut ctrl, time, 45);
    let t = (|| -> Outcome {
        let s = *ctrl.robot.stats();
        let mode = node.with(|n| n.mode());
        let vx = node.with(|n| n.twist().vx.get());
        let odom = ctrl.robot.odometry().map_err(|e| format!("{e:?}"))?.ok_or("no odometry")?;
        check!(mode == NodeMode::Active, "robot mode {mode:?}");
        check!((vx - 0.2).abs() < 0.01, "robot twist {vx}");
        check!(s.joint_samples >= 35, "only {} joint samples in 45 ticks", s.joint_samples);
        check!(odom.value.x.get() > 0.1, "odometry x {}", odom.value.x.get());
        check!(s.rx_rejected == 0, "{} frames rejected", s.rx_rejected);
        check!(ctrl.stops <= 2, "{} safe-stop ticks", ctrl.stops);
        Ok(format!(
            "45 ticks, {} joint samples, odometry x {:.3} m, robot at {vx:.3} m/s; lateness p50 {} µs, max {} µs; {}",
            s.joint_samples,
            odom.value.x.get(),
            report.lateness.quantile(0.5),
            report.lateness.max(),
            report.rt
        ))
    })();
    out.push(("commands_out_states_back", t));

    // 2. The controller stops producing commands: the HAL sends safe stops after 100 ms. Then
    //    the link goes silent altogether: the robot times out by itself.
    let t = (|| -> Outcome {
        ctrl.command = None;
        run(&mut ctrl, time, 15);
        check!(
            ctrl.cycle.safety().stats().command_timeouts > 0,
            "no command timeout in the safety layer"
        );
        let vx = node.with(|n| n.twist().vx.get());
        check!(vx.abs() < 1e-3, "robot still at {vx} m/s after 0.5 s of safe stops");
        // Now nothing is sent at all (the controller died).
        let before = node.with(|n| n.stats().timeouts);
        let t0 = std::time::Instant::now();
        let mut timed_out = None;
        while t0.elapsed() < Duration::from_millis(600) {
            if node.with(|n| n.mode()) == NodeMode::TimedOut {
                timed_out = Some(t0.elapsed());
                break;
            }
            std::thread::sleep(Duration::from_millis(2));
        }
        let waited = timed_out.ok_or("the robot never timed out")?;
        check!(node.with(|n| n.stats().timeouts) == before + 1, "timeouts not counted");
        check!(waited <= Duration::from_millis(250), "timed out only after {waited:?}");
        // The controller hears about it over CAN.
        run(&mut ctrl, time, 3);
        let f = ctrl.robot.last_fault().map(|f| f.value);
        check!(f == Some(FaultCode::CommandTimeout), "controller saw fault {f:?}");
        Ok(format!(
            "robot stopped by the HAL; silent link → TimedOut after {} ms, FAULT CommandTimeout received",
            waited.as_millis()
        ))
    })();
    out.push(("command_timeout_safe_stop", t));

    // 3. E-stop from the controller, reported back and latched.
    let t = (|| -> Outcome {
        ctrl.command = Some(FORWARD);
        run(&mut ctrl, time, 10);
        ctrl.robot.engage(Instant::ZERO).map_err(|e| format!("{e:?}"))?;
        run(&mut ctrl, time, 5);
        let mode = node.with(|n| n.mode());
        check!(mode == NodeMode::EStop, "robot mode {mode:?}");
        let latched = ctrl.cycle.safety().latched();
        check!(latched == Some(StopReason::EStop), "controller latched {latched:?}");
        Ok("ESTOP_CMD → robot EStop → ESTOP_STATE → controller latched".into())
    })();
    out.push(("estop_round_trip", t));

    // 4. A malformed command on the real bus is rejected by the robot and reported.
    let t = (|| -> Outcome {
        let mut rogue = SocketCanLink::open(IFACE, Duration::ZERO).map_err(|e| e.to_string())?;
        let before = node.with(|n| n.stats().rejected);
        let bad =
            socketcan::CanFrame::new(StandardId::new(0x100).unwrap(), &[9, 1, 2]).ok_or("frame")?;
        rogue.transmit(&bad).map_err(|e| e.to_string())?;
        run(&mut ctrl, time, 3);
        let after = node.with(|n| n.stats().rejected);
        check!(after == before + 1, "rejected {before} → {after}");
        let f = ctrl.robot.last_fault().map(|f| f.value);
        check!(f == Some(FaultCode::MalformedCommand), "controller saw fault {f:?}");
        Ok("100#090102 (DLC 3) rejected, FAULT MalformedCommand received".into())
    })();
    out.push(("malformed_frame_rejected", t));
    out
}

fn main() {
    let mut results: Vec<(&str, Outcome)> = Vec::new();
    match create_vcan(IFACE) {
        Ok(_) => {
            results.push(("raw_round_trip", raw_round_trip()));
            results.extend(closed_loop());
        }
        Err(e) => results.push(("create_vcan0", Err(e.to_string()))),
    }
    let mut passed = 0;
    for (name, r) in &results {
        match r {
            Ok(info) => {
                passed += 1;
                println!("VMTEST {name} ok: {info}");
            }
            Err(why) => println!("VMTEST {name} FAILED: {why}"),
        }
    }
    let failed = results.len() - passed;
    println!("VMTEST {passed} passed, {failed} failed");
    std::process::exit(if failed == 0 { 0 } else { 1 });
}
