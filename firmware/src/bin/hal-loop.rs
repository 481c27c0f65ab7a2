//! `hal-loop`: the controller as it runs on the MCU, under QEMU (mps2-an386, Cortex-M4F).
//!
//! The student (`ramm-core`'s `ControlLoop`) runs inside the HAL — [`Session`] (episodes, goal
//! and β from the operator's CAN frames) → `Cycle` → `Safety` → `HsrCan` — over a
//! [`QueuedLink`] that a CAN receive interrupt feeds. The robot is the HAL's simulated HSR node
//! on its virtual bus, with an operator's station on the same bus; QEMU's MPS2 has no CAN
//! controller, so a task plays the peripheral: it puts the controller's queued frames on the
//! bus, and for each frame the bus delivers it fills the receive FIFO and pends the receive
//! interrupt, as the FDCAN's "new message" line would on the board.
//!
//! Depth frames come as the board would get them: the camera node (in `world`) sends each 10 Hz
//! frame as UDP-sized chunks of [`ramm_hal::depth_link`] into an emulated network interface's
//! receive ring and pends its interrupt; `depth_rx` feeds them to the link's receive buffer, and
//! the control task copies a new whole frame out under a short lock.
//!
//! | task | priority | does |
//! |---|---|---|
//! | `can_rx` (hardware, the receive interrupt) | 3 | FIFO → [`RxSide`] (spsc); a lost FIFO frame → an overrun |
//! | `depth_rx` (hardware, the network interface's interrupt) | 3 | datagrams → the depth link's receive buffer (`#[shared]`) |
//! | `world` (periodic, 30 Hz) | 2 | the peripheral's transmit; the bus, the robot node and the operator's script; the robot's motion into `robot` (short lock) |
//! | `control` (periodic, 30 Hz) | 1 | `Session::tick` with the student, outside any lock; telemetry; the checks |
//!
//! The two periodic tasks wake at the same instants (`T0 + k·P`); the world runs first (higher
//! priority), so the controller reads what the bus delivered in the same tick, as in the host
//! tests. The script and the checks follow `hal/tests/sim_loop.rs` and
//! `hal/tests/vbus_faults.rs`: nothing moves before the operator's start; the policy runs with the
//! operator's β and follows a change; when depth frames stop arriving the core holds the robot
//! 150 ms after the last, and the policy runs again with fresh ones; lost joint states stop the robot within 4 ticks and it
//! resumes; when the goal lapses the robot is held and resumes with a new goal; a babbling node
//! overruns the receive queue and the controller latches a stop at once; the operator's reset
//! clears it, and the policy runs again only after the next start. Every check failing
//! prints `FAIL` and exits non-zero; `scripts/firmware.sh` runs it.
#![no_std]
#![no_main]

use panic_semihosting as _;
use rtic_monotonics::systick::prelude::*;

// 10 kHz, not rtic-control's 1 MHz: rtic-monotonics' SysTick monotonic takes one interrupt per
// tick, and at 1 MHz that is 33 333 interrupts per control period (it made this run 30× slower
// under QEMU, and would eat a real core). The tasks wake at most 100 µs after a period's start
// and use its exact µs time.
systick_monotonic!(Mono, 10_000);

/// The monotonic's rate (the macro above takes it as a literal).
const MONO_HZ: u64 = 10_000;

/// Ticks of the scripted run.
const TICKS: u32 = 125;
/// The first tick's time (µs of the 1 MHz monotonic).
const T0_US: u64 = 1_000_000;

/// The time of tick `k`, in µs.
const fn tick_at(k: u32) -> u64 {
    T0_US + k as u64 * ramm_core::time::PERIOD_30HZ_US
}

/// One tick of the controller on the MCU — the HAL's `Session::tick` with the core's
/// `ControlLoop::tick` as its policy — behind a symbol of its own (`ramm_session_tick`, never
/// inlined): the second root `scripts/panic-reach.sh` walks (the first, `tick-reach`'s, is the
/// core's tick alone).
#[inline(never)]
#[unsafe(no_mangle)]
pub fn ramm_session_tick(
    session: &mut ramm_hal::session::Session,
    now: ramm_hal::units::Instant,
    can: &mut ramm_hal::can::HsrCan<ramm_hal::can::QueuedLink<'_>>,
    depth: &[f32],
    depth_stamp: ramm_hal::units::Instant,
    ctl: &mut ramm_core::control::ControlLoop<'_, '_>,
) -> ramm_hal::session::SessionReport {
    session.tick(now, can, depth, depth_stamp, |f, b| ctl.tick(now, f, b))
}

/// The first monotonic instant at or after tick `k`.
fn wake_at(k: u32) -> fugit::MonotonicTimerInstant<u64, MONO_HZ> {
    let per = 1_000_000 / MONO_HZ;
    fugit::MonotonicTimerInstant::<u64, MONO_HZ>::from_ticks(tick_at(k).div_ceil(per))
}

/// Receive queue (ISR → control task): 63 events. Transmit queue: 15 frames (a tick sends at
/// most 6).
type CanQueues = ramm_hal::can::Queues<64, 16>;

/// One datagram in the emulated network interface's receive ring.
#[derive(Clone, Copy)]
pub struct Datagram {
    len: usize,
    bytes: [u8; ramm_hal::depth_link::MAX_CHUNK_LEN],
}

impl Datagram {
    const EMPTY: Self = Self { len: 0, bytes: [0; ramm_hal::depth_link::MAX_CHUNK_LEN] };
}

/// The simulated side: the virtual bus and what is attached to it.
mod rig {
    use embedded_can::blocking::Can;
    use embedded_can::{Frame, StandardId};
    use ramm_hal::can::{CanFrame, LinkFault};
    use ramm_hal::node::HsrNode;
    use ramm_hal::protocol::{self, EpisodeAction, Message, Packet};
    use ramm_hal::units::{Instant, Metres};
    use ramm_hal::vbus::{Bus, Port};

    /// The arm's start pose.
    pub const Q0: [f32; 5] = [0.3, -1.57, 0.0, 0.0, 0.0];

    /// What the script does at tick `k`, and what the checks expect.
    pub mod script {
        /// The operator sends Start.
        pub const START: u32 = 10;
        /// The camera node sends no frames from here to [`CAMERA_BACK`] (its last before is at
        /// tick 18).
        pub const CAMERA_LOST: u32 = 19;
        /// Frames again (tick 27 sends one).
        pub const CAMERA_BACK: u32 = 27;
        /// The operator's β from tick 0, and from [`BETA_CHANGE`].
        pub const BETA: [f32; 2] = [0.5, -0.5];
        /// The tick from which the operator sends the second β.
        pub const BETA_CHANGE: u32 = 30;
        /// Joint states are lost on the bus from here to [`STATES_BACK`].
        pub const STATES_LOST: u32 = 40;
        /// Joint states flow again.
        pub const STATES_BACK: u32 = 50;
        /// The operator stops sending (goal and β) from here to [`OPERATOR_BACK`].
        pub const OPERATOR_QUIET: u32 = 60;
        /// The operator sends again.
        pub const OPERATOR_BACK: u32 = 84;
        /// A node babbles this many frames of an unknown identifier in one tick.
        pub const BABBLE: (u32, usize) = (95, 100);
        /// The operator resets the latched stop (`EPISODE_CMD` Reset).
        pub const RESET: u32 = 105;
        /// The operator starts the next episode.
        pub const RESTART: u32 = 112;
    }

    /// The virtual bus, the simulated HSR node, the operator's station and the MCU's CAN
    /// peripheral as a port of the bus.
    pub struct World {
        bus: &'static Bus,
        pub node: HsrNode<Port<'static>>,
        station: Port<'static>,
        /// The MCU's CAN peripheral on the bus.
        pub can: Port<'static>,
        seq: [u8; 3],
        /// `CTRL_TELEMETRY` frames the station received, and the last.
        pub telemetry: (u32, Option<Message>),
        /// The last `CTRL_TELEMETRY` before the operator's reset (the latched stop's).
        pub latched_telemetry: Option<Message>,
        /// The camera node's frame and sequence number.
        depth: &'static mut [f32; ramm_core::obs::DEPTH_LEN],
        depth_seq: u16,
    }

    // SAFETY: `Bus` is a `RefCell` and not `Sync`, so the ports and the node (which hold
    // `&'static Bus`) are not `Send`. `World` is moved once, from `init` into the `world` task,
    // and is the only holder of every reference to the bus (the bus itself lives in a
    // `singleton!` that nothing else names), so all bus accesses happen in that one task: no
    // two contexts ever share the `RefCell`.
    unsafe impl Send for World {}

    impl World {
        /// Takes the bus `&mut`, so no other holder of it can exist (the `Send` argument above).
        pub fn new(
            bus: &'static mut Bus,
            depth: &'static mut [f32; ramm_core::obs::DEPTH_LEN],
        ) -> Option<Self> {
            let bus: &'static Bus = bus;
            Some(Self {
                bus,
                node: HsrNode::new(bus.attach().ok()?, Q0),
                station: bus.attach().ok()?,
                can: bus.attach().ok()?,
                seq: [0; 3],
                telemetry: (0, None),
                latched_telemetry: None,
                depth,
                depth_seq: 0,
            })
        }

        fn send(&mut self, kind: usize, message: Message) {
            self.seq[kind] = self.seq[kind].wrapping_add(1);
            let seq = self.seq[kind];
            if let Ok(frame) = protocol::encode::<CanFrame>(&Packet { seq, message }) {
                let _ = self.station.transmit(&frame);
            }
        }

        /// The bus and the robot at tick `k` (time `now`), and the operator's script.
        pub fn step(&mut self, k: u32, now: Instant) {
            use script::*;
            self.bus.set_time(now);
            match k {
                STATES_LOST => self.bus.drop_id(Some(protocol::JOINT_POS_B.id)),
                STATES_BACK => self.bus.drop_id(None),
                _ => {}
            }
            self.node.step(now);
            while let Ok(f) = self.station.receive() {
                if let Ok(p) = protocol::decode(&f)
                    && matches!(p.message, Message::CtrlTelemetry { .. })
                {
                    self.telemetry = (self.telemetry.0 + 1, Some(p.message));
                }
            }
            let quiet = (OPERATOR_QUIET..OPERATOR_BACK).contains(&k);
            if k.is_multiple_of(3) && !quiet {
                let beta = if k < BETA_CHANGE { BETA[0] } else { BETA[1] };
                let (x, y, z) = (Metres(1.5), Metres(0.5), Metres(0.7));
                self.send(1, Message::GoalCmd { x, y, z });
                self.send(0, Message::RiskCmd { beta });
            }
            if k == START || k == RESTART {
                self.send(2, Message::EpisodeCmd { action: EpisodeAction::Start });
            }
            if k == RESET {
                self.latched_telemetry = self.telemetry.1;
                self.send(2, Message::EpisodeCmd { action: EpisodeAction::Reset });
            }
            if k == BABBLE.0 {
                let id = StandardId::new(0x7F0).unwrap_or(StandardId::ZERO);
                if let Some(junk) = CanFrame::new(id, &[0; 8]) {
                    for _ in 0..BABBLE.1 {
                        let _ = self.station.transmit(&junk);
                    }
                }
            }
        }

        /// The camera node at tick `k`: every third tick (10 Hz) one depth frame, in UDP-sized
        /// chunks, handed to `send` (the network interface).
        pub fn camera(&mut self, k: u32, mut send: impl FnMut(&[u8])) {
            use ramm_hal::depth_link::{MAX_CHUNK_LEN, encode};
            use script::*;
            if !k.is_multiple_of(3) || (CAMERA_LOST..CAMERA_BACK).contains(&k) {
                return;
            }
            // A wall 3 m away, a millimetre nearer each frame (a frozen image would stop it).
            let d = 3.0 - (k / 3 % 100) as f32 * 1e-3;
            self.depth.fill(d);
            self.depth_seq = self.depth_seq.wrapping_add(1);
            let age = ramm_hal::units::Duration::from_micros(2_000);
            let _ = encode(self.depth_seq, age, &self.depth[..], MAX_CHUNK_LEN, &mut send);
        }

        /// Depth frames the camera node sent.
        pub fn frames_sent(&self) -> u16 {
            self.depth_seq
        }

        /// What the peripheral received, one frame at a time; `None` when nothing is left.
        pub fn receive(&mut self) -> Option<Result<CanFrame, LinkFault>> {
            use ramm_hal::can::CanLink;
            match self.can.receive() {
                Ok(f) => Some(Ok(f)),
                Err(e) => match Port::classify(&e) {
                    LinkFault::NoFrame => None,
                    fault => Some(Err(fault)),
                },
            }
        }
    }
}

#[rtic::app(device = mps2_pac, peripherals = false, dispatchers = [I2S, TSC])]
mod app {
    use super::Datagram;
    use super::rig::{self, World};
    use super::{CanQueues, Mono, TICKS, tick_at, wake_at};
    use cortex_m_semihosting::{debug, hprintln};
    use heapless::spsc::{Consumer, Producer, Queue};
    use ramm_core::arch::NAV_STUDENT_CPU;
    use ramm_core::control::{ControlLoop, Mode, SafeReason};
    use ramm_core::obs::{DEPTH_LEN, Task};
    use ramm_hal::can::{CanFrame, HsrCan, LinkFault, QueuedLink, RxSide, Telemetry, TxSide};
    use ramm_hal::cycle::Cycle;
    use ramm_hal::depth_link::DepthAssembler;
    use ramm_hal::operator::OperatorConfig;
    use ramm_hal::protocol::{Message, stop_reason};
    use ramm_hal::safety::{SafetyConfig, StopReason};
    use ramm_hal::session::Session;
    use ramm_hal::units::Instant as HalInstant;
    use ramm_hal::vbus::Bus;
    use rtic_monotonics::systick::prelude::*;

    /// The receive FIFO of the emulated peripheral (the FDCAN's holds up to 64 elements).
    const FIFO: usize = 4;

    /// What the world task tells the controller about the robot (copied under a short lock).
    #[derive(Clone, Copy, Default)]
    pub struct RobotView {
        /// The tick the world last ran.
        tick: u32,
        /// The base is moving.
        moving: bool,
    }

    #[shared]
    struct Shared {
        robot: RobotView,
        /// The depth link's receive buffer: filled by `depth_rx`, copied out by `control`.
        camera: &'static mut DepthAssembler,
    }

    #[local]
    struct Local {
        world: World,
        tx: TxSide<'static>,
        fifo_in: Producer<'static, CanFrame>,
        fifo_out: Consumer<'static, CanFrame>,
        rx: RxSide<'static>,
        nic_in: Producer<'static, Datagram>,
        nic_out: Consumer<'static, Datagram>,
        ctl: ControlLoop<'static, 'static>,
        robot_can: HsrCan<QueuedLink<'static>>,
        depth: &'static mut [f32; DEPTH_LEN],
    }

    fn exit_with(code: debug::ExitStatus) -> ! {
        debug::exit(code);
        loop {
            cortex_m::asm::wfi();
        }
    }

    fn fail(what: &str) -> ! {
        hprintln!("hal-loop: FAIL: {}", what);
        exit_with(debug::EXIT_FAILURE)
    }

    #[init(local = [
        memory: [f32; NAV_STUDENT_CPU.memory_len()] = [0.0; NAV_STUDENT_CPU.memory_len()],
        scratch: [f32; NAV_STUDENT_CPU.scratch_len()] = [0.0; NAV_STUDENT_CPU.scratch_len()],
        obs: [f32; NAV_STUDENT_CPU.obs_len()] = [0.0; NAV_STUDENT_CPU.obs_len()],
        depth_buf: [f32; DEPTH_LEN] = [3.0; DEPTH_LEN],
        queues: CanQueues = CanQueues::new(),
        fifo: Queue<CanFrame, FIFO> = Queue::new(),
        nic: Queue<Datagram, 16> = Queue::new(),
        camera: DepthAssembler = DepthAssembler::new(),
        camera_frame: [f32; DEPTH_LEN] = [0.0; DEPTH_LEN],
    ])]
    fn init(cx: init::Context) -> (Shared, Local) {
        Mono::start(cx.core.SYST, mps2_pac::SYSCLK_HZ);
        let ctl = match ramm_firmware::image::nav_student(
            cx.local.memory,
            cx.local.scratch,
            cx.local.obs,
        ) {
            Ok(ctl) => ctl,
            Err(_) => fail("the weights image does not load"),
        };
        let cfg = match OperatorConfig::new(ctl.config().beta_range, ctl.config().beta_default) {
            Ok(cfg) => cfg,
            Err(e) => fail(e),
        };
        let Some(bus) = cortex_m::singleton!(: Bus = Bus::new()) else { fail("bus") };
        let Some(world) = World::new(bus, cx.local.camera_frame) else {
            fail("the bus has no free port")
        };
        let (nic_in, nic_out) = cx.local.nic.split();
        let (link, rx, tx) = cx.local.queues.split();
        let (fifo_in, fifo_out) = cx.local.fifo.split();
        hprintln!(
            "hal-loop: {} in Session/Cycle/Safety/HsrCan over QueuedLink, beta range {:?}, {} ticks",
            NAV_STUDENT_CPU.name(),
            cfg.beta_range,
            TICKS
        );
        if world::spawn().is_err() || control::spawn().is_err() {
            fail("spawn");
        }
        let robot_can = HsrCan::new(link).with_operator(cfg);
        let depth = cx.local.depth_buf;
        let local =
            Local { world, tx, fifo_in, fifo_out, rx, nic_in, nic_out, ctl, robot_can, depth };
        (Shared { robot: RobotView::default(), camera: cx.local.camera }, local)
    }

    /// Sleeps between interrupts: under QEMU (`-icount shift=0,sleep=off`) the virtual clock
    /// then jumps to the next timer deadline instead of emulating ~30 M idle instructions a tick.
    #[idle]
    fn idle(_: idle::Context) -> ! {
        loop {
            cortex_m::asm::wfi();
        }
    }

    /// The receive interrupt: the FIFO into the controller's receive queue. Never raised by
    /// QEMU's UART 2 (not enabled): only `rtic::pend` from the emulated peripheral.
    #[task(binds = UARTRX2, priority = 3, local = [fifo_out, rx, lost_seen: u32 = 0])]
    fn can_rx(cx: can_rx::Context) {
        while let Some(frame) = cx.local.fifo_out.dequeue() {
            cx.local.rx.frame(frame);
        }
        let lost = LOST.load(core::sync::atomic::Ordering::Relaxed);
        if lost != *cx.local.lost_seen {
            *cx.local.lost_seen = lost;
            cx.local.rx.fault(LinkFault::RxOverrun);
        }
    }

    /// The network interface's receive interrupt: each datagram into the depth link's buffer
    /// (the board's Ethernet MAC would raise it; here the camera node in `world` pends it).
    #[task(binds = UARTRX3, priority = 3, local = [nic_out], shared = [camera])]
    fn depth_rx(mut cx: depth_rx::Context) {
        let now = HalInstant::from_micros(Mono::now().duration_since_epoch().as_micros());
        while let Some(d) = cx.local.nic_out.dequeue() {
            cx.shared.camera.lock(|c| {
                let _ = c.push(now, d.bytes.get(..d.len).unwrap_or(&[]));
            });
        }
    }

    /// Frames the emulated FIFO could not hold (the FDCAN's "message lost").
    static LOST: core::sync::atomic::AtomicU32 = core::sync::atomic::AtomicU32::new(0);

    #[task(priority = 2, local = [world, tx, fifo_in, nic_in], shared = [robot, camera])]
    async fn world(mut cx: world::Context) {
        let w = cx.local.world;
        for k in 0..TICKS {
            Mono::delay_until(wake_at(k)).await;
            let now = HalInstant::from_micros(tick_at(k));
            // The peripheral's transmit: what the controller queued last tick goes on the bus.
            while let Some(f) = cx.local.tx.take() {
                use embedded_can::blocking::Can;
                let _ = w.can.transmit(&f);
            }
            w.step(k, now);
            // The peripheral's receive: each frame into the FIFO, and its interrupt.
            while let Some(r) = w.receive() {
                match r {
                    Ok(frame) => {
                        if cx.local.fifo_in.enqueue(frame).is_err() {
                            LOST.fetch_add(1, core::sync::atomic::Ordering::Relaxed);
                        }
                    }
                    Err(_) => {
                        LOST.fetch_add(1, core::sync::atomic::Ordering::Relaxed);
                    }
                }
                rtic::pend(mps2_pac::Interrupt::UARTRX2);
            }
            // The camera node's frame, datagram by datagram into the interface's ring.
            let nic = &mut *cx.local.nic_in;
            w.camera(k, |chunk| {
                let mut d = super::Datagram::EMPTY;
                if let Some(dst) = d.bytes.get_mut(..chunk.len()) {
                    dst.copy_from_slice(chunk);
                    d.len = chunk.len();
                    let _ = nic.enqueue(d);
                }
                rtic::pend(mps2_pac::Interrupt::UARTRX3);
            });
            let moving = w.node.twist().to_array().iter().any(|v| *v != 0.0);
            cx.shared.robot.lock(|r| *r = RobotView { tick: k, moving });
        }
        // The control task runs its last tick and its checks; then the operator's view.
        Mono::delay_until(wake_at(TICKS)).await;
        let (n, last) = w.telemetry;
        hprintln!("hal-loop: telemetry frames {} last {:?}", n, last);
        hprintln!("hal-loop: telemetry before the reset {:?}", w.latched_telemetry);
        use ramm_hal::protocol::CtrlState;
        match w.latched_telemetry {
            Some(Message::CtrlTelemetry { state, stop_reason: code, .. }) => {
                if state != CtrlState::SafeStop {
                    fail("the telemetry before the reset does not report a safe stop");
                }
                if code != stop_reason::code(StopReason::Fault(ramm_hal::error::ErrorKind::Other)) {
                    fail("the telemetry before the reset does not report the latched fault");
                }
            }
            _ => fail("no telemetry reached the operator before the reset"),
        }
        match last {
            Some(Message::CtrlTelemetry { state, stop_reason: code, beta, .. }) => {
                if state != CtrlState::Running || code != 0 {
                    fail("the last telemetry does not report the controller running again");
                }
                if beta != rig::script::BETA[1] {
                    fail("the last telemetry does not report the operator's beta");
                }
            }
            _ => fail("no telemetry reached the operator"),
        }
        if n < TICKS / 3 - 1 {
            fail("telemetry is not sent at 10 Hz");
        }
        let d = cx.shared.camera.lock(|c| *c.stats());
        hprintln!(
            "hal-loop: depth link: {} frames sent, {} published from {} chunks; malformed {} incomplete {} crc {}",
            w.frames_sent(),
            d.frames,
            d.chunks,
            d.malformed,
            d.incomplete,
            d.crc_mismatch
        );
        if d.frames != u64::from(w.frames_sent())
            || d.malformed + d.incomplete + d.crc_mismatch != 0
        {
            fail("the depth link lost or spoilt a frame");
        }
        let s = w.node.stats();
        hprintln!(
            "hal-loop: node samples {} rejected {} timeouts {}",
            s.samples,
            s.rejected,
            s.timeouts
        );
        if s.rejected != 0 {
            fail("the node rejected a command frame");
        }
        hprintln!("hal-loop: PASS, stack high-water {} bytes", ramm_firmware::stack::high_water());
        exit_with(debug::EXIT_SUCCESS)
    }

    /// What the checks saw, tick by tick.
    #[derive(Default)]
    struct Seen {
        first_policy: Option<u32>,
        moved_before_start: bool,
        policy_ticks: u32,
        beta_wrong: Option<u32>,
        stale_at: Option<u32>,
        resumed_at: Option<u32>,
        depth_stale_at: Option<u32>,
        depth_back_at: Option<u32>,
        lapse_at: Option<u32>,
        back_at: Option<u32>,
        latched_at: Option<u32>,
        moved_after_latch: u32,
        cleared_at: Option<u32>,
        policy_before_restart: u32,
        restarted_at: Option<u32>,
    }

    #[task(priority = 1, local = [ctl, robot_can, depth], shared = [robot, camera])]
    async fn control(mut cx: control::Context) {
        use rig::script::*;
        let (ctl, can, depth) = (cx.local.ctl, cx.local.robot_can, cx.local.depth);
        let mut session = Session::new(Cycle::new(SafetyConfig::HSR), Task::Navigation);
        let mut seen = Seen::default();
        let mut depth_stamp = HalInstant::ZERO;
        for k in 0..TICKS {
            Mono::delay_until(wake_at(k)).await;
            let robot = cx.shared.robot.lock(|r| *r);
            if robot.tick != k {
                fail("the world task did not run before the control task");
            }
            let now = HalInstant::from_micros(tick_at(k));
            // The depth link's latest frame, copied out under a short lock when it is new.
            cx.shared.camera.lock(|c| c.copy_if_new(depth, &mut depth_stamp));
            let r = crate::ramm_session_tick(&mut session, now, can, &depth[..], depth_stamp, ctl);
            can.set_telemetry(Telemetry { stop_reason: r.stop_code(), overruns: 0, beta: r.beta });

            let policy = r.command.is_some_and(|c| c.mode == Mode::Policy);
            if policy {
                seen.policy_ticks += 1;
                seen.first_policy.get_or_insert(k);
                let want = if k <= BETA_CHANGE { BETA[0] } else { BETA[1] };
                if r.command.is_some_and(|c| c.beta != want) {
                    seen.beta_wrong.get_or_insert(k);
                }
            }
            seen.moved_before_start |= k <= START && robot.moving;
            // Stale joint states stop the robot by the core's rule (its safe command, which the
            // HAL turns into a hold) or, if the core let one pass, by the HAL's.
            let stale_core =
                r.command.map(|c| c.mode) == Some(Mode::Safe(SafeReason::StaleProprio));
            let stale_stop = match r.verdict.stop {
                Some(StopReason::StaleState) => true,
                Some(StopReason::Controller) => stale_core,
                _ => false,
            };
            if k >= STATES_LOST && stale_stop {
                seen.stale_at.get_or_insert(k);
            } else if k >= STATES_BACK && seen.stale_at.is_some() && r.verdict.stop.is_none() {
                seen.resumed_at.get_or_insert(k);
            }
            let stale_depth = r.command.map(|c| c.mode) == Some(Mode::Safe(SafeReason::StaleDepth));
            if (CAMERA_LOST..CAMERA_BACK).contains(&k) && stale_depth {
                seen.depth_stale_at.get_or_insert(k);
            } else if k >= CAMERA_BACK && seen.depth_stale_at.is_some() && policy {
                seen.depth_back_at.get_or_insert(k);
            }
            if k >= OPERATOR_QUIET && r.waiting {
                seen.lapse_at.get_or_insert(k);
            }
            if k >= OPERATOR_BACK && policy {
                seen.back_at.get_or_insert(k);
            }
            if r.verdict.stop == Some(StopReason::Fault(ramm_hal::error::ErrorKind::Other)) {
                seen.latched_at.get_or_insert(k);
            }
            if seen.latched_at.is_some_and(|t| k > t + 8) && k <= RESTART && robot.moving {
                seen.moved_after_latch += 1;
            }
            if r.cleared {
                seen.cleared_at.get_or_insert(k);
            }
            // The policy's command passed to the robot (the policy also runs under a latched
            // stop, whose verdict overrides it).
            let driving = policy && r.verdict.stop.is_none();
            if (RESET..=RESTART).contains(&k) && (driving || robot.moving) {
                seen.policy_before_restart += 1;
            }
            if k > RESTART && driving {
                seen.restarted_at.get_or_insert(k);
            }
        }
        let q = can.link().stats().counts();
        let op = can.operator().map(|o| *o.stats()).unwrap_or_default();
        hprintln!(
            "hal-loop: policy ticks {} (first {:?}); depth stale {:?}, back {:?}; stale stop {:?}, resumed {:?}; goal lapse {:?}, back {:?}; latched {:?}, cleared {:?}, restarted {:?}",
            seen.policy_ticks,
            seen.first_policy,
            seen.depth_stale_at,
            seen.depth_back_at,
            seen.stale_at,
            seen.resumed_at,
            seen.lapse_at,
            seen.back_at,
            seen.latched_at,
            seen.cleared_at,
            seen.restarted_at
        );
        hprintln!(
            "hal-loop: rx queue: frames {} overruns {}; tx full {}; operator: beta accepted {} starts {} goal timeouts {}; controller rx rejected {} rx errors {}",
            q.rx_frames,
            q.rx_overruns,
            q.tx_full,
            op.risk_accepted,
            op.starts,
            op.goal_timeouts,
            can.stats().rx_rejected,
            can.stats().rx_errors
        );
        let within =
            |at: Option<u32>, from: u32, n: u32| at.is_some_and(|t| t >= from && t <= from + n);
        let checks: [(bool, &str); 14] = [
            (!seen.moved_before_start, "nothing moves before the operator's start"),
            (seen.first_policy == Some(START + 1), "the policy runs from the tick after the start"),
            (
                seen.beta_wrong.is_none(),
                "the policy runs with the operator's beta, and follows its change",
            ),
            // The last frame before the loss (tick 18) is over 150 ms old from tick 23.
            (
                within(seen.depth_stale_at, CAMERA_LOST, 5),
                "depth frames that stop arriving stop the robot 150 ms after the last",
            ),
            (within(seen.depth_back_at, CAMERA_BACK, 1), "the policy runs again with fresh frames"),
            (
                within(seen.stale_at, STATES_LOST, 4),
                "lost joint states stop the robot within 4 ticks",
            ),
            (within(seen.resumed_at, STATES_BACK, 2), "the loop resumes when joint states return"),
            // The last goal went out at tick 57; it lapses 500 ms (15 ticks) later.
            (within(seen.lapse_at, OPERATOR_QUIET, 15), "the robot is held when the goal lapses"),
            (within(seen.back_at, OPERATOR_BACK, 1), "the policy runs again with a fresh goal"),
            (
                seen.latched_at == Some(BABBLE.0) && q.rx_overruns > 0,
                "a receive overrun latches a stop at once",
            ),
            (seen.moved_after_latch == 0, "the robot is at rest after the latched stop"),
            // The reset frame is read in the tick after it (as every operator frame).
            (
                within(seen.cleared_at, RESET + 1, 2),
                "the operator's reset clears the latched stop on the MCU",
            ),
            (seen.policy_before_restart == 0, "nothing moves between the reset and the next start"),
            (
                within(seen.restarted_at, RESTART + 1, 1),
                "the policy drives again after the next start",
            ),
        ];
        for (ok, what) in checks {
            hprintln!("hal-loop: {} {}", if ok { "ok  " } else { "FAIL" }, what);
        }
        if checks.iter().any(|c| !c.0) {
            fail("a check failed");
        }
        // The world task reports the operator's view and exits one period later.
    }
}
