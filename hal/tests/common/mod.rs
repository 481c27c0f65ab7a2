//! A controller and a simulated HSR node on one virtual bus, ticked at 30 Hz in bus time.
//! Without `std`, so that the firmware can run the fault cases on the Cortex-M too
//! (`vbus_faults/cases.rs`).
#![allow(dead_code)]

use embedded_can::blocking::Can;
use ramm_core::action::{Gripper, Setpoint};
use ramm_hal::can::CanFrame;
use ramm_hal::can::HsrCan;
use ramm_hal::cycle::{Cycle, Sensed};
use ramm_hal::node::HsrNode;
use ramm_hal::protocol::{self, Message, Packet};
use ramm_hal::safety::{SafetyConfig, Verdict};
use ramm_hal::units::{Instant, PERIOD};
use ramm_hal::vbus::{Bus, Port};

/// The arm's start pose (the authors' init pose).
pub const Q0: [f32; 5] = [0.3, -1.57, 0.0, 0.0, 0.0];

/// Driving forward at 0.3 m/s with the arm held at [`Q0`].
pub const FORWARD: Setpoint =
    Setpoint { base_twist: [0.3, 0.0, 0.0], arm_targets: Q0, gripper: Gripper::Hold };

pub struct Rig<'b> {
    pub bus: &'b Bus,
    pub ctrl: HsrCan<Port<'b>>,
    pub node: HsrNode<Port<'b>>,
    pub cycle: Cycle,
    pub now: Instant,
    /// What the controller asks for each tick (`None`: it produces no command).
    pub command: Option<Setpoint>,
    pub ticks: u64,
}

/// One tick's outcome.
#[derive(Debug, Clone, Copy)]
pub struct Step {
    pub sensed: Sensed,
    pub verdict: Verdict,
}

impl<'b> Rig<'b> {
    pub fn new(bus: &'b Bus) -> Self {
        Self::with_ctrl(bus, HsrCan::new(bus.attach().unwrap()))
    }

    /// A rig whose controller takes the operator's frames into an `Operator` of `cfg`.
    pub fn with_operator(bus: &'b Bus, cfg: ramm_hal::operator::OperatorConfig) -> Self {
        Self::with_ctrl(bus, HsrCan::new(bus.attach().unwrap()).with_operator(cfg))
    }

    fn with_ctrl(bus: &'b Bus, ctrl: HsrCan<Port<'b>>) -> Self {
        Self {
            bus,
            ctrl,
            node: HsrNode::new(bus.attach().unwrap(), Q0),
            cycle: Cycle::new(SafetyConfig::HSR),
            now: Instant::ZERO,
            command: Some(FORWARD),
            ticks: 0,
        }
    }

    /// One 30 Hz tick: the node runs, the controller senses, gates and sends.
    pub fn tick(&mut self) -> Step {
        self.bus.set_time(self.now);
        self.node.step(self.now);
        let sensed = self.cycle.sense(self.now, &mut self.ctrl);
        let verdict = self.cycle.actuate(
            self.now,
            &mut self.ctrl,
            self.command.as_ref(),
            sensed.joints.as_ref(),
        );
        self.now += PERIOD;
        self.ticks += 1;
        Step { sensed, verdict }
    }

    /// `n` ticks; the last one's outcome (`None` for 0 ticks).
    pub fn run(&mut self, n: usize) -> Option<Step> {
        (0..n).map(|_| self.tick()).last()
    }

    /// `N` ticks and each one's outcome.
    pub fn record<const N: usize>(&mut self) -> [Step; N] {
        core::array::from_fn(|_| self.tick())
    }

    /// Runs until `f` holds (at most `max` ticks); returns the number of ticks taken.
    pub fn until(&mut self, max: usize, mut f: impl FnMut(&Self, &Step) -> bool) -> Option<usize> {
        for i in 1..=max {
            let s = self.tick();
            if f(self, &s) {
                return Some(i);
            }
        }
        None
    }

    /// Brings the robot to full speed: 30 ticks of [`FORWARD`].
    pub fn cruise(&mut self) {
        self.command = Some(FORWARD);
        self.run(30);
        assert!(
            (self.node.twist().vx.get() - 0.3).abs() < 1e-3,
            "at cruise speed: {:?}",
            self.node.twist()
        );
    }
}

/// Ticks a base at `v` needs to stop under the HSR's 1.6 m/s² (plus one for the last partial).
pub fn braking_ticks(v: f32) -> usize {
    let t = v / 1.6 / PERIOD.as_secs_f32();
    let whole = t as usize;
    whole + usize::from((whole as f32) < t) + 1
}

/// The operator's station on the bus: sends β, goal and episode frames, each kind with its own
/// sequence counter, and reads the controller's telemetry.
pub struct Station<'b> {
    pub port: Port<'b>,
    /// The last counter sent per kind: β, goal, episode.
    pub seq: [u8; 3],
}

impl<'b> Station<'b> {
    pub fn new(bus: &'b Bus) -> Self {
        Self { port: bus.attach().unwrap(), seq: [0; 3] }
    }

    /// Sends `message` with the next counter of its kind.
    pub fn send(&mut self, message: Message) {
        let k = match message {
            Message::RiskCmd { .. } => 0,
            Message::GoalCmd { .. } => 1,
            _ => 2,
        };
        self.seq[k] = self.seq[k].wrapping_add(1);
        self.send_with(self.seq[k], message);
    }

    /// Sends `message` with counter `seq`.
    pub fn send_with(&mut self, seq: u8, message: Message) {
        let frame: CanFrame = protocol::encode(&Packet { seq, message }).unwrap();
        self.port.transmit(&frame).unwrap();
    }

    /// The telemetry frames received since the last call (every other frame is dropped).
    ///
    /// # Panics
    /// More than 32 of them (drain it every tick).
    pub fn telemetry(&mut self) -> heapless::Vec<Message, 32> {
        let mut out = heapless::Vec::new();
        while let Ok(f) = self.port.receive() {
            if let Ok(p) = protocol::decode(&f)
                && matches!(p.message, Message::CtrlTelemetry { .. })
            {
                out.push(p.message).expect("more than 32 telemetry frames since the last call");
            }
        }
        out
    }
}
