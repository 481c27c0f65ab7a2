//! ramm's controller on an STM32H743 (NUCLEO-H743ZI2, Cortex-M7F at 400 MHz).
//!
//! The shipped navigation student (`ramm-core`'s `ControlLoop`) inside the HAL's `Session` →
//! `Cycle` → `Safety` → `HsrCan`, talking to the HSR over FDCAN1 (classic CAN, 500 kbit/s, PD0
//! RX / PD1 TX to a transceiver) through the interrupt-fed [`QueuedLink`] — the same code that
//! `hal-loop` runs under QEMU against the simulated robot.
//!
//! | task | priority | does |
//! |---|---|---|
//! | `can_rx` (FDCAN1 line 0) | 3 | RX FIFO 0 → the receive queue; a lost FIFO message → an overrun; bus-off → a link fault |
//! | `can_tx` (FDCAN1 line 1, TX FIFO empty; pended after each tick) | 2 | the transmit queue → the TX FIFO while it has room |
//! | `eth` (ETH) | 3 | smoltcp's poll; each UDP datagram on [`DEPTH_PORT`] → the depth link's receive buffer (`#[shared]`) |
//! | `control` (30 Hz, TIM2 monotonic) | 1 | a new depth frame copied out under a short lock; `Session::tick` with the student (no lock held); telemetry; DWT cycles; the watchdog |
//!
//! Depth frames arrive as `ramm_hal::depth_link` chunks in UDP datagrams to [`IP`]:[`DEPTH_PORT`]
//! over the board's Ethernet (RMII, LAN8742A PHY); the Ethernet DMA's descriptors and buffers
//! live in the last 32 KiB of AXI SRAM, which the MPU makes non-cacheable.
//!
//! Start-up: I- and D-cache on, 400 MHz from the ST-LINK's 8 MHz clock, the weights image's
//! manifest checked against the blob in flash before anything runs (a refused image: the
//! controller never starts, the MCU logs why and halts, and the robot, receiving no commands or
//! heartbeats, stops by itself), then the independent watchdog (100 ms), fed only after a tick
//! that met its deadline.
//! A panic or HardFault sends the robot an e-stop on FDCAN1 and resets the MCU ([`last_words`]);
//! the robot stays stopped until the operator resets its e-stop, and the next start-up logs the
//! cause (with the reset flags of `RCC_RSR`: watchdog, software, pin, power). Before the controller starts, a profile
//! of both students on the adversarial inputs logs DWT cycles per layer and per step
//! ([`profile_students`]); each tick's cycles and their maximum are logged as it runs.
//!
//! `scripts/board-check.sh` bounds the stack from the ELF (`scripts/callgraph.py stack`) and
//! checks the bound against DTCM. Nothing of it has run on silicon.
#![no_std]
#![no_main]

use defmt_rtt as _;

mod last_words;
mod region;

/// The weights image check, shared with the QEMU firmware.
#[path = "../../src/image.rs"]
mod image;

/// The per-layer profile and the constant-time inputs, shared with the QEMU firmware.
#[path = "../../src/profile.rs"]
mod profile;

/// The recorded deployment episode's observations for the start-up profile (f32, little-endian,
/// three steps; `RAMM_CT_FRAMES` at build time, empty without it). In flash, under a name of its
/// own so that `scripts/board-check.sh` can check it is built in.
#[unsafe(no_mangle)]
#[used]
static RAMM_RECORDED_EPISODE: [u8; RECORDED_LEN] =
    *include_bytes!(concat!(env!("OUT_DIR"), "/ct-frames.f32"));
/// Its length in bytes.
const RECORDED_LEN: usize = include_bytes!(concat!(env!("OUT_DIR"), "/ct-frames.f32")).len();

/// The start-up profile: the f32 and the int8 student on the six constant-time inputs — the five
/// synthetic ones and the recorded episode (3 steps each from a reset policy) —, DWT cycles per
/// layer and per step, the maximum of each over the inputs, logged over defmt: the figures
/// `constant-time` gives in instructions under QEMU.
fn profile_students(memory: &mut [f32], scratch: &mut [f32], obs: &mut [f32]) {
    use cortex_m::peripheral::DWT;
    use ramm_core::policy::Policy;
    use ramm_core::weights::Blob;
    let (mut hi, mut prev) = (0u64, DWT::cycle_count());
    // CYCCNT wraps every 10.7 s at 400 MHz; readings here are milliseconds apart.
    let mut clock = move || {
        let c = DWT::cycle_count();
        if c < prev {
            hi += 1 << 32;
        }
        prev = c;
        hi | u64::from(c)
    };
    let mut action = [0.0f32; ramm_core::arch::NAV_STUDENT_CPU.actions];
    for (format, bytes) in
        [("f32", ramm_weights::NAV_STUDENT_CPU), ("int8", ramm_weights::NAV_STUDENT_CPU_INT8)]
    {
        let Ok(blob) = Blob::parse(bytes) else { continue };
        let spec = &ramm_core::arch::NAV_STUDENT_CPU;
        let Ok(mut policy) = Policy::new(spec, &blob, &mut *memory, &mut *scratch) else {
            continue;
        };
        let (mut worst, mut worst_step) = ([0u64; profile::SLOTS], 0u64);
        let mut inputs = 0;
        for input in 0..profile::INPUTS {
            policy.reset();
            let mut ran = false;
            for step in 0..3 {
                if !profile::fill(input, step, obs, &RAMM_RECORDED_EPISODE) {
                    break;
                }
                ran = true;
                let Ok(slots) = profile::step_timed(&mut policy, obs, &mut action, &mut clock)
                else {
                    continue;
                };
                worst_step = worst_step.max(slots.iter().sum());
                for (w, s) in worst.iter_mut().zip(slots) {
                    *w = (*w).max(s);
                }
            }
            inputs += u32::from(ran);
        }
        if inputs < profile::INPUTS {
            defmt::warn!("profile: no recorded episode built in (RAMM_CT_FRAMES)");
        }
        defmt::info!(
            "profile {=str}: step max {=u64} cycles over {=u32} inputs",
            format,
            worst_step,
            inputs
        );
        for (name, w) in profile::SLOT_NAMES.iter().zip(worst) {
            defmt::info!("profile {=str}: {=str} max {=u64} cycles", format, name, w);
        }
    }
}

rtic_monotonics::stm32_tim2_monotonic!(Mono, 1_000_000);

/// The controller's address on the camera node's network.
pub const IP: [u8; 4] = [192, 168, 1, 99];
/// The UDP port depth chunks are sent to.
pub const DEPTH_PORT: u16 = 5005;
/// A locally administered MAC address.
const MAC: [u8; 6] = [0x02, 0x52, 0x41, 0x4D, 0x4D, 0x01];

/// Makes the last 32 KiB of AXI SRAM (`.ethram`, the Ethernet DMA's descriptors and buffers)
/// normal, shareable, non-cacheable memory, so the D-cache never holds stale DMA data. Call
/// before the D-cache is enabled.
fn mpu_ethram(mpu: &mut cortex_m::peripheral::MPU) {
    const BASE: u32 = 0x2407_8000;
    const SIZE_32K: u32 = 14; // RASR.SIZE: 2^(14 + 1) bytes
    // RASR: XN, AP = full access (0b011), TEX = 0b001 C = 0 B = 0 (normal, non-cacheable),
    // S = 1, SIZE, ENABLE.
    const RASR: u32 = (1 << 28) | (0b011 << 24) | (0b001 << 19) | (1 << 18) | (SIZE_32K << 1) | 1;
    cortex_m::asm::dmb();
    // SAFETY: region 0 describes RAM that only the Ethernet DMA and this firmware's `.ethram`
    // section use; PRIVDEFENA keeps the default map everywhere else.
    unsafe {
        mpu.rnr.write(0);
        mpu.rbar.write(BASE);
        mpu.rasr.write(RASR);
        mpu.ctrl.write((1 << 2) | 1); // PRIVDEFENA | ENABLE
    }
    cortex_m::asm::dsb();
    cortex_m::asm::isb();
}

/// A panic commands the robot's e-stop and resets the MCU ([`last_words`]).
#[panic_handler]
fn panic(_: &core::panic::PanicInfo<'_>) -> ! {
    last_words::reset(last_words::Cause::Panic)
}

/// A HardFault commands the robot's e-stop and resets the MCU ([`last_words`]).
#[cortex_m_rt::exception]
unsafe fn HardFault(_: &cortex_m_rt::ExceptionFrame) -> ! {
    last_words::reset(last_words::Cause::HardFault)
}

#[rtic::app(device = stm32h7xx_hal::pac, peripherals = true, dispatchers = [SPI1, SPI2])]
mod app {
    use super::region::{Region, Slot};
    use super::{DEPTH_PORT, IP, MAC, Mono};
    use core::num::{NonZeroU8, NonZeroU16};
    use cortex_m::peripheral::DWT;
    use fdcan::config::NominalBitTiming;
    use fdcan::filter::{StandardFilter, StandardFilterSlot};
    use fdcan::frame::{FrameFormat, TxFrameHeader};
    use fdcan::interrupt::{Interrupt, InterruptLine, Interrupts};
    use fdcan::{FdCanControl, NormalOperationMode, ReceiveOverrun, Rx, Tx};
    use ramm_core::arch::NAV_STUDENT_CPU;
    use ramm_core::control::ControlLoop;
    use ramm_core::obs::{DEPTH_LEN, Task};
    use ramm_hal::can::{
        CanFrame, HsrCan, LinkFault, QueuedLink, Queues, RxSide, Telemetry, TxSide,
    };
    use ramm_hal::cycle::Cycle;
    use ramm_hal::depth_link::{DepthAssembler, MAX_CHUNK_LEN};
    use ramm_hal::operator::OperatorConfig;
    use ramm_hal::safety::SafetyConfig;
    use ramm_hal::session::Session;
    use ramm_hal::units::Instant;
    use rtic_monotonics::stm32::prelude::*;
    use smoltcp::iface::{Config, Interface, SocketHandle, SocketSet, SocketStorage};
    use smoltcp::socket::udp;
    use smoltcp::wire::{EthernetAddress, IpAddress, IpCidr};
    use stm32h7xx_hal::ethernet::{self, PHY};
    use stm32h7xx_hal::gpio::Speed;
    use stm32h7xx_hal::independent_watchdog::IndependentWatchdog;
    use stm32h7xx_hal::pac;
    use stm32h7xx_hal::prelude::*;
    use stm32h7xx_hal::rcc::rec;

    type Can = stm32h7xx_hal::can::Can<pac::FDCAN1>;

    /// The core clock.
    const SYSCLK_HZ: u32 = 400_000_000;
    /// One control period in µs (30 Hz).
    const PERIOD_US: u64 = ramm_core::time::PERIOD_30HZ_US;

    // The policy's buffers and the depth frame in AXI SRAM (memory.x: `.axisram`).
    #[unsafe(link_section = ".axisram.memory")]
    static MEMORY: Region<{ NAV_STUDENT_CPU.memory_len() }> = Region::new();
    #[unsafe(link_section = ".axisram.scratch")]
    static SCRATCH: Region<{ NAV_STUDENT_CPU.scratch_len() }> = Region::new();
    #[unsafe(link_section = ".axisram.obs")]
    static OBS: Region<{ NAV_STUDENT_CPU.obs_len() }> = Region::new();
    #[unsafe(link_section = ".axisram.depth")]
    static DEPTH: Region<DEPTH_LEN> = Region::new();
    #[unsafe(link_section = ".axisram.camera")]
    static CAMERA: Slot<DepthAssembler> = Slot::new();

    /// Datagrams the UDP socket holds (a frame is 7).
    const UDP_PACKETS: usize = 16;
    #[unsafe(link_section = ".ethram.ring")]
    static RING: Slot<ethernet::DesRing<4, 4>> = Slot::new();
    #[unsafe(link_section = ".axisram.udp")]
    static UDP_META: Slot<[udp::PacketMetadata; UDP_PACKETS]> = Slot::new();
    #[unsafe(link_section = ".axisram.udp")]
    static UDP_DATA: Slot<[u8; UDP_PACKETS * MAX_CHUNK_LEN]> = Slot::new();
    #[unsafe(link_section = ".axisram.udp")]
    static SOCKETS: Slot<[SocketStorage<'static>; 1]> = Slot::new();

    /// Every buffer of the `NOLOAD` statics above, handed out once per reset.
    struct Buffers {
        memory: &'static mut [f32; NAV_STUDENT_CPU.memory_len()],
        scratch: &'static mut [f32; NAV_STUDENT_CPU.scratch_len()],
        obs: &'static mut [f32; NAV_STUDENT_CPU.obs_len()],
        depth: &'static mut [f32; DEPTH_LEN],
        camera: &'static mut DepthAssembler,
        ring: &'static mut ethernet::DesRing<4, 4>,
        udp_meta: &'static mut [udp::PacketMetadata; UDP_PACKETS],
        udp_data: &'static mut [u8; UDP_PACKETS * MAX_CHUNK_LEN],
        sockets: &'static mut [SocketStorage<'static>; 1],
    }

    /// `true` once the buffers are out: in `.bss`, which cortex-m-rt zeroes at every start, so
    /// it is false after any reset (a flag beside the buffers, in their `NOLOAD` sections,
    /// would not be).
    static BUFFERS_TAKEN: core::sync::atomic::AtomicBool =
        core::sync::atomic::AtomicBool::new(false);

    /// The buffers, the first time since reset; `None` after. The temporaries of the
    /// non-array values (the depth link's buffer, the DMA ring) may pass through the stack, which
    /// the stack bound of `scripts/board-check.sh` counts.
    fn take_buffers() -> Option<Buffers> {
        if BUFFERS_TAKEN.swap(true, core::sync::atomic::Ordering::AcqRel) {
            return None;
        }
        // SAFETY: the flag above makes this the only call since reset, so each region and slot
        // is handed out once (their contract).
        unsafe {
            Some(Buffers {
                memory: MEMORY.take(),
                scratch: SCRATCH.take(),
                obs: OBS.take(),
                depth: DEPTH.take(),
                camera: CAMERA.init(DepthAssembler::new()),
                ring: RING.init(ethernet::DesRing::new()),
                udp_meta: UDP_META.init([udp::PacketMetadata::EMPTY; UDP_PACKETS]),
                udp_data: UDP_DATA.init([0; UDP_PACKETS * MAX_CHUNK_LEN]),
                sockets: SOCKETS.init([SocketStorage::EMPTY; 1]),
            })
        }
    }

    /// The network: smoltcp's interface over the Ethernet DMA, and the depth socket.
    pub struct Net {
        iface: Interface,
        dma: ethernet::EthernetDMA<4, 4>,
        sockets: SocketSet<'static>,
        depth: SocketHandle,
    }

    #[shared]
    struct Shared {
        /// Interrupt flags of FDCAN1 (both CAN tasks clear theirs).
        can_ctrl: FdCanControl<Can, NormalOperationMode>,
        /// The depth link's receive buffer: filled by `eth`, copied out by `control`.
        camera: &'static mut DepthAssembler,
    }

    #[local]
    struct Local {
        rx_fifo: Rx<Can, NormalOperationMode, fdcan::Fifo0>,
        rx: RxSide<'static>,
        tx_fifo: Tx<Can, NormalOperationMode>,
        tx: TxSide<'static>,
        ctl: ControlLoop<'static, 'static>,
        robot: HsrCan<QueuedLink<'static>>,
        depth: &'static mut [f32; DEPTH_LEN],
        watchdog: IndependentWatchdog,
        net: Net,
    }

    /// Stops here: no controller runs (the watchdog is not started yet, so the MCU stays halted).
    fn halt(why: &str) -> ! {
        defmt::error!("halt: {=str}", why);
        loop {
            cortex_m::asm::wfi();
        }
    }

    #[init(local = [queues: Queues<64, 16> = Queues::new()])]
    fn init(cx: init::Context) -> (Shared, Local) {
        let mut core = cx.core;
        let dp = cx.device;
        super::mpu_ethram(&mut core.MPU);
        core.SCB.enable_icache();
        core.SCB.enable_dcache(&mut core.CPUID);
        core.DCB.enable_trace();
        core.DWT.enable_cycle_counter();

        let rsr = dp.RCC.rsr.read();
        defmt::info!(
            "reset: cause {=?}; RCC_RSR watchdog {=bool}, software {=bool}, pin {=bool}, power {=bool}",
            super::last_words::take_cause(),
            rsr.iwdg1rstf().bit_is_set(),
            rsr.sftrstf().bit_is_set(),
            rsr.pinrstf().bit_is_set(),
            rsr.porrstf().bit_is_set()
        );
        dp.RCC.rsr.modify(|_, w| w.rmvf().set_bit());

        let pwrcfg = dp.PWR.constrain().freeze();
        let ccdr = dp
            .RCC
            .constrain()
            .use_hse(8.MHz())
            .bypass_hse()
            .sys_ck(SYSCLK_HZ.Hz())
            .pll1_q_ck(32.MHz())
            .freeze(pwrcfg, &dp.SYSCFG);
        // TIM2's interrupt above every task, so a wake-up is never held back by one.
        const TIM2_PRIO: rtic_monotonics::Priority<{ pac::NVIC_PRIO_BITS }> =
            rtic_monotonics::Priority::new(4);
        Mono::start(ccdr.clocks.timx_ker_ck().raw(), TIM2_PRIO);

        // The weights image, checked before the controller exists.
        let Some(b) = take_buffers() else { halt("buffers taken twice") };
        let Buffers { memory, scratch, obs, depth, camera, ring, udp_meta, udp_data, sockets } = b;
        super::profile_students(&mut memory[..], &mut scratch[..], &mut obs[..]);
        let ctl = match super::image::nav_student(memory, scratch, obs) {
            Ok(ctl) => ctl,
            Err(_) => halt("the weights image was refused"),
        };
        let cfg = match OperatorConfig::new(ctl.config().beta_range, ctl.config().beta_default) {
            Ok(cfg) => cfg,
            Err(e) => halt(e),
        };

        // FDCAN1 at 500 kbit/s: 32 MHz kernel clock / 4 = 8 MHz, 16 time quanta a bit
        // (1 + 13 + 2), sample point 87.5 %.
        let prec = ccdr.peripheral.FDCAN.kernel_clk_mux(rec::FdcanClkSel::Pll1Q);
        let gpiod = dp.GPIOD.split(ccdr.peripheral.GPIOD);
        let pin_rx = gpiod.pd0.into_alternate().speed(Speed::VeryHigh);
        let pin_tx = gpiod.pd1.into_alternate().speed(Speed::VeryHigh);
        let mut can = dp.FDCAN1.fdcan(pin_tx, pin_rx, prec);
        can.set_protocol_exception_handling(false);
        let (Some(prescaler), Some(seg1), Some(seg2), Some(sjw)) =
            (NonZeroU16::new(4), NonZeroU8::new(13), NonZeroU8::new(2), NonZeroU8::new(1))
        else {
            halt("bit timing")
        };
        can.set_nominal_bit_timing(NominalBitTiming {
            prescaler,
            seg1,
            seg2,
            sync_jump_width: sjw,
        });
        can.set_standard_filter(StandardFilterSlot::_0, StandardFilter::accept_all_into_fifo0());
        can.select_interrupt_line_1(Interrupts::TX_EMPTY);
        can.enable_interrupt_line(InterruptLine::_0, true);
        can.enable_interrupt_line(InterruptLine::_1, true);
        can.enable_interrupts(
            Interrupts::RX_FIFO0_NEW_MSG
                | Interrupts::RX_FIFO0_MSG_LOST
                | Interrupts::BUS_OFF
                | Interrupts::TX_EMPTY,
        );
        let (can_ctrl, tx_fifo, rx_fifo, _) = can.into_normal().split();

        let (link, rx, tx) = cx.local.queues.split();
        let robot = HsrCan::new(link).with_operator(cfg);

        // Ethernet (RMII to the LAN8742A) and a UDP socket for the depth link.
        let gpioa = dp.GPIOA.split(ccdr.peripheral.GPIOA);
        let gpiob = dp.GPIOB.split(ccdr.peripheral.GPIOB);
        let gpioc = dp.GPIOC.split(ccdr.peripheral.GPIOC);
        let gpiog = dp.GPIOG.split(ccdr.peripheral.GPIOG);
        let pins = (
            gpioa.pa1.into_alternate(),  // REF_CLK
            gpioa.pa2.into_alternate(),  // MDIO
            gpioc.pc1.into_alternate(),  // MDC
            gpioa.pa7.into_alternate(),  // CRS_DV
            gpioc.pc4.into_alternate(),  // RXD0
            gpioc.pc5.into_alternate(),  // RXD1
            gpiog.pg11.into_alternate(), // TX_EN
            gpiog.pg13.into_alternate(), // TXD0
            gpiob.pb13.into_alternate(), // TXD1
        );
        let mac = EthernetAddress::from_bytes(&MAC);
        let (mut dma, eth_mac) = ethernet::new(
            dp.ETHERNET_MAC,
            dp.ETHERNET_MTL,
            dp.ETHERNET_DMA,
            pins,
            ring,
            mac,
            ccdr.peripheral.ETH1MAC,
            &ccdr.clocks,
        );
        let mut phy = ethernet::phy::LAN8742A::new(eth_mac.set_phy_addr(0));
        phy.phy_reset();
        phy.phy_init();
        let mut iface =
            Interface::new(Config::new(mac.into()), &mut dma, smoltcp::time::Instant::ZERO);
        iface.update_ip_addrs(|a| {
            let [a0, a1, a2, a3] = IP;
            let _ = a.push(IpCidr::new(IpAddress::v4(a0, a1, a2, a3), 24));
        });
        let mut socket = udp::Socket::new(
            udp::PacketBuffer::new(&mut udp_meta[..], &mut udp_data[..]),
            udp::PacketBuffer::new(&mut [][..], &mut [][..]),
        );
        if socket.bind(DEPTH_PORT).is_err() {
            halt("bind");
        }
        let mut sockets = SocketSet::new(&mut sockets[..]);
        let depth_socket = sockets.add(socket);
        let net = Net { iface, dma, sockets, depth: depth_socket };
        // SAFETY: the ETH interrupt's handler (`eth`) is bound; enabling it is the last step.
        unsafe { ethernet::enable_interrupt() };

        let mut watchdog = IndependentWatchdog::new(dp.IWDG);
        watchdog.start(100_u32.millis());
        defmt::info!("ramm on STM32H743 at {=u32} Hz: {=str}", SYSCLK_HZ, NAV_STUDENT_CPU.name());
        if control::spawn().is_err() {
            halt("spawn");
        }
        (
            Shared { can_ctrl, camera },
            Local { rx_fifo, rx, tx_fifo, tx, ctl, robot, depth, watchdog, net },
        )
    }

    #[idle]
    fn idle(_: idle::Context) -> ! {
        loop {
            cortex_m::asm::wfi();
        }
    }

    /// FDCAN1 line 0: received frames into the controller's queue; lost messages and bus-off
    /// become link faults in order with them.
    #[task(binds = FDCAN1_IT0, priority = 3, local = [rx_fifo, rx], shared = [can_ctrl])]
    fn can_rx(mut cx: can_rx::Context) {
        // Flags first, then the FIFO: a frame that arrives after the clear raises the
        // interrupt again, so none waits in the FIFO for the next one.
        let (lost, bus_off) = cx.shared.can_ctrl.lock(|c| {
            let lost = c.has_interrupt(Interrupt::RxFifo0MsgLost);
            let bus_off = c.has_interrupt(Interrupt::BusOff);
            c.clear_interrupts(
                Interrupts::RX_FIFO0_NEW_MSG | Interrupts::RX_FIFO0_MSG_LOST | Interrupts::BUS_OFF,
            );
            (lost, bus_off)
        });
        let mut buf = [0u8; 8];
        let mut overrun = lost;
        while let Ok(r) = cx.local.rx_fifo.receive(&mut buf) {
            let info = match r {
                ReceiveOverrun::NoOverrun(i) => i,
                ReceiveOverrun::Overrun(i) => {
                    overrun = true;
                    i
                }
            };
            // The protocol has neither extended identifiers nor remote frames: dropped.
            let id = match info.id {
                fdcan::id::Id::Standard(s) if !info.rtr => {
                    embedded_can::StandardId::new(s.as_raw())
                }
                _ => None,
            };
            let len = usize::from(info.len).min(buf.len());
            if let Some(frame) = id.and_then(|id| {
                <CanFrame as embedded_can::Frame>::new(id, buf.get(..len).unwrap_or(&[]))
            }) {
                cx.local.rx.frame(frame);
            }
        }
        // One overrun per interrupt, however many frames the FIFO's lost flag covered.
        if overrun {
            cx.local.rx.fault(LinkFault::RxOverrun);
        }
        // The flag marks a change of the bus-off state; the status register says which.
        // SAFETY: a read of FDCAN1's protocol status register, which has no side effects.
        if bus_off && unsafe { (*pac::FDCAN1::ptr()).psr.read().bo().bit_is_set() } {
            cx.local.rx.fault(LinkFault::BusOff);
        }
    }

    /// FDCAN1 line 1 (TX FIFO empty), and pended by `control` after each tick: the transmit
    /// queue into the TX FIFO while it has room.
    #[task(binds = FDCAN1_IT1, priority = 2, local = [tx_fifo, tx], shared = [can_ctrl])]
    fn can_tx(mut cx: can_tx::Context) {
        cx.shared.can_ctrl.lock(|c| c.clear_interrupt(Interrupt::TxEmpty));
        while let Some(frame) = cx.local.tx.peek().copied() {
            if cx.local.tx_fifo.tx_queue_is_full() {
                break; // the TX FIFO empty interrupt brings us back
            }
            use embedded_can::Frame as _;
            let Some(id) = (match frame.id() {
                embedded_can::Id::Standard(s) => fdcan::id::StandardId::new(s.as_raw()),
                embedded_can::Id::Extended(_) => None,
            }) else {
                cx.local.tx.take();
                continue;
            };
            let header = TxFrameHeader {
                len: frame.dlc() as u8,
                id: id.into(),
                frame_format: FrameFormat::Standard,
                bit_rate_switching: false,
                marker: None,
            };
            match cx.local.tx_fifo.transmit(header, frame.data()) {
                Ok(_) => {
                    cx.local.tx.take();
                }
                Err(_) => break,
            }
        }
    }

    /// The Ethernet interrupt: smoltcp's poll, then every datagram of the depth socket into the
    /// depth link's receive buffer.
    #[task(binds = ETH, priority = 3, local = [net], shared = [camera])]
    fn eth(mut cx: eth::Context) {
        // SAFETY: the HAL's handler, called from the ETH interrupt as it requires.
        unsafe { ethernet::interrupt_handler() };
        let now_us = Mono::now().duration_since_epoch().as_micros();
        let net = cx.local.net;
        let now = smoltcp::time::Instant::from_micros(now_us as i64);
        net.iface.poll(now, &mut net.dma, &mut net.sockets);
        let socket = net.sockets.get_mut::<udp::Socket>(net.depth);
        while let Ok((datagram, _from)) = socket.recv() {
            cx.shared.camera.lock(|c| {
                let _ = c.push(Instant::from_micros(now_us), datagram);
            });
        }
    }

    /// The 30 Hz control task.
    #[task(priority = 1, local = [ctl, robot, depth, watchdog], shared = [camera])]
    async fn control(mut cx: control::Context) {
        let (ctl, robot, depth, watchdog) =
            (cx.local.ctl, cx.local.robot, cx.local.depth, cx.local.watchdog);
        let mut session = Session::new(Cycle::new(SafetyConfig::HSR), Task::Navigation);
        let mut next = Mono::now();
        let (mut ticks, mut overruns, mut max_cycles) = (0u32, 0u16, 0u32);
        let mut depth_stamp = Instant::ZERO;
        loop {
            Mono::delay_until(next).await;
            let start = DWT::cycle_count();
            let now = Instant::from_micros(Mono::now().duration_since_epoch().as_micros());
            // The depth link's latest frame, copied out under a short lock when it is new; until
            // one arrives (and whenever they stop) the core's stale-depth rule holds the robot.
            cx.shared.camera.lock(|c| c.copy_if_new(depth, &mut depth_stamp));
            let r = session.tick(now, robot, &depth[..], depth_stamp, |f, b| ctl.tick(now, f, b));
            robot.set_telemetry(Telemetry { stop_reason: r.stop_code(), overruns, beta: r.beta });
            if let Ok(frame) = robot.estop_frame() {
                super::last_words::prepare(&frame);
            }
            rtic::pend(pac::Interrupt::FDCAN1_IT1);
            let cycles = DWT::cycle_count().wrapping_sub(start);
            max_cycles = max_cycles.max(cycles);
            next += PERIOD_US.micros();
            // The watchdog is fed only after a tick that finished before the next one is due.
            if Mono::now() <= next {
                watchdog.feed();
            } else {
                overruns = overruns.saturating_add(1);
            }
            ticks = ticks.wrapping_add(1);
            if ticks % 30 == 0 {
                defmt::info!(
                    "tick {=u32}: {=u32} cycles (max {=u32}), stop {=u8}, beta {=f32}, overruns {=u16}",
                    ticks,
                    cycles,
                    max_cycles,
                    r.stop_code(),
                    r.beta,
                    overruns
                );
            }
        }
    }
}
