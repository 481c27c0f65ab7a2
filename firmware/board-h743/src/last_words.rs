//! What a panic or a HardFault does before the MCU resets: it commands the robot's e-stop on
//! FDCAN1 itself, and it leaves its cause in RAM that survives the reset, for the next start-up
//! to log.
//!
//! The e-stop frame is the HAL's own ([`ramm_hal::can::HsrCan::estop_frame`], `ESTOP_CMD`
//! Engage with the counter the robot accepts next), prepared by the control task after every
//! tick ([`prepare`]). The handler cannot use the driver or the FDCAN driver objects (it may
//! have faulted inside them, and they belong to the tasks it preempted): [`send_estop`] copies
//! the frame into a free transmit buffer of FDCAN1's message RAM, requests it, and waits a
//! bounded time for it to leave before the reset aborts it. The robot then latches its e-stop
//! at once (docs/can-protocol.md, "E-stop") instead of braking at its 100 ms command timeout,
//! and stays stopped until the operator resets it.
//!
//! Nothing here formats or logs: a handler that logged would panic again inside itself when the
//! fault was inside the logger (defmt's logger refuses a nested acquire by panicking), which
//! the stack bound of `scripts/board-check.sh` reads as unbounded recursion.
//!
//! A fault inside the handler itself (FDCAN1's registers faulting, say) locks the core up; the
//! independent watchdog resets it within 100 ms, and the robot stops at its command timeout.
//! After the reset the controller's e-stop counter starts again from zero, so the robot may
//! refuse up to two of the restarted controller's `ESTOP_CMD` frames as stale (one when the
//! counter was 0, none when it was 129 or more: docs/can-protocol.md, "Sequence
//! counters"). The operator's reset sends `ESTOP_CMD` Reset again while the robot, reporting
//! after each, still says only a controller's request holds its e-stop (`ramm_hal::session`),
//! so one reset is enough
//! (`hal/tests/sim_loop.rs::a_restarted_controllers_reset_clears_the_stop_its_predecessor_engaged`).
//!
//! Not yet run on silicon: the message RAM writes follow RM0433 §56.4 (FDCAN) and the layout
//! stm32h7xx-hal configures (18-word transmit elements from `TXBC.TBSA`).

use core::sync::atomic::{AtomicU32, Ordering};
use embedded_can::{Frame, Id};
use stm32h7xx_hal::pac;

/// FDCAN message RAM (RM0433 Table 8, "SRAMCAN").
const MESSAGE_RAM: usize = 0x4000_AC00;
/// Words per transmit element: 2 header words and 64 data bytes (`TXESC.TBDS` = 0b111, as
/// stm32h7xx-hal sets it).
const TX_ELEMENT_WORDS: usize = 18;
/// Polls of a status register before giving up (~1 ms at 400 MHz, several frame times at
/// 500 kbit/s, where a frame takes at most ~0.26 ms).
const SPINS: u32 = 100_000;
const VALID: u32 = 1 << 31;

/// The prepared frame: word 0 is `VALID | dlc << 16 | id`, words 1 and 2 the data bytes 0..4
/// and 4..8 (little-endian). Word 0 is zero while the frame is rewritten.
static FRAME: [AtomicU32; 3] = [const { AtomicU32::new(0) }; 3];

/// Why the MCU last reset, when a handler of this module reset it: in `.uninit` (neither zeroed
/// nor loaded by the start-up code, so it keeps its value through a system reset).
#[unsafe(link_section = ".uninit.ramm_reset_cause")]
static mut CAUSE: core::mem::MaybeUninit<u32> = core::mem::MaybeUninit::uninit();

/// What reset the MCU.
#[derive(Clone, Copy, PartialEq, Eq, defmt::Format)]
pub enum Cause {
    /// A panic.
    Panic = 0x5041_4E43,
    /// A HardFault.
    HardFault = 0x4841_5244,
}

/// Keeps `frame` for [`send_estop`]; a frame with an extended identifier is not the HAL's and
/// is ignored.
pub fn prepare(frame: &impl Frame) {
    let Id::Standard(id) = frame.id() else { return };
    let mut data = [0u8; 8];
    let n = frame.data().len().min(8);
    data[..n].copy_from_slice(&frame.data()[..n]);
    let [a0, a1, a2, a3, b0, b1, b2, b3] = data;
    FRAME[0].store(0, Ordering::Release);
    FRAME[1].store(u32::from_le_bytes([a0, a1, a2, a3]), Ordering::Relaxed);
    FRAME[2].store(u32::from_le_bytes([b0, b1, b2, b3]), Ordering::Relaxed);
    FRAME[0].store(VALID | (n as u32) << 16 | u32::from(id.as_raw()), Ordering::Release);
}

/// Records `cause`, sends the prepared e-stop frame and resets the MCU. For the panic and
/// HardFault handlers only: the rest of the firmware never runs again.
pub fn reset(cause: Cause) -> ! {
    cortex_m::interrupt::disable();
    // SAFETY: a volatile write of a plain word; nothing else writes CAUSE while the firmware
    // runs (start-up reads and clears it before any task exists).
    unsafe { (&raw mut CAUSE).cast::<u32>().write_volatile(cause as u32) };
    send_estop();
    cortex_m::peripheral::SCB::sys_reset()
}

/// The cause a handler of this module left before the last reset, cleared so that it is read
/// once. Call once at start-up, before any task runs.
pub fn take_cause() -> Option<Cause> {
    // SAFETY: start-up, before any task or handler of this module can run; RAM that no one
    // wrote since power-on reads as an arbitrary word, which matches a cause with chance 2^-31.
    let word = unsafe { (&raw mut CAUSE).cast::<u32>().read_volatile() };
    unsafe { (&raw mut CAUSE).cast::<u32>().write_volatile(0) };
    [Cause::Panic, Cause::HardFault].into_iter().find(|c| *c as u32 == word)
}

/// Puts the prepared frame into a free transmit buffer of FDCAN1 and waits (boundedly) until it
/// has been sent. Does nothing when no frame was prepared or FDCAN1 is not running.
fn send_estop() {
    let head = FRAME[0].load(Ordering::Acquire);
    if head & VALID == 0 {
        return;
    }
    let (lo, hi) = (FRAME[1].load(Ordering::Relaxed), FRAME[2].load(Ordering::Relaxed));
    // SAFETY: FDCAN1's register block; the tasks that own its driver objects never run again.
    let can = unsafe { &*pac::FDCAN1::ptr() };
    if can.cccr.read().init().bit_is_set() {
        return; // not configured yet (or stopped): nothing can be sent
    }
    // Queue full: cancel what is pending (the e-stop outranks every command), then take the
    // buffer the put index frees.
    if can.txfqs.read().tfqf().bit_is_set() {
        // SAFETY: any bit pattern of the cancellation request is valid.
        can.txbcr.write(|w| unsafe { w.cr().bits(0b111) });
        let mut spins = 0;
        while can.txfqs.read().tfqf().bit_is_set() && spins < SPINS {
            spins += 1;
        }
        if spins == SPINS {
            return;
        }
    }
    let index = usize::from(can.txfqs.read().tfqpi().bits());
    let start = usize::from(can.txbc.read().tbsa().bits());
    let element = (MESSAGE_RAM + 4 * (start + index * TX_ELEMENT_WORDS)) as *mut u32;
    let (id, dlc) = (head & 0x7FF, (head >> 16) & 0xF);
    // SAFETY: `element` is the free transmit buffer the put index names, inside the message
    // RAM; T0: standard identifier in bits 28..18 (XTD, RTR, ESI 0); T1: DLC in bits 19..16
    // (classic CAN, no bit-rate switch, no event).
    unsafe {
        element.write_volatile(id << 18);
        element.add(1).write_volatile(dlc << 16);
        element.add(2).write_volatile(lo);
        element.add(3).write_volatile(hi);
    }
    cortex_m::asm::dsb();
    // SAFETY: requests transmission of the buffer just written.
    can.txbar.write(|w| unsafe { w.ar().bits(1 << index) });
    // Sent when the request is no longer pending and the buffer's transmission-occurred bit,
    // which the request cleared, is set again.
    let bit = 1u32 << index;
    let mut spins = 0;
    while (can.txbrp.read().trp().bits() & bit != 0 || can.txbto.read().to().bits() & bit == 0)
        && spins < SPINS
    {
        spins += 1;
    }
}
