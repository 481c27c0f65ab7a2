//! Minimal device crate for the Arm MPS2 **AN386** FPGA image (Cortex-M4F), as QEMU's
//! `mps2-an386` machine models it.
//!
//! There is no PAC for the MPS2 on crates.io, and RTIC 2 needs only three things from a device
//! crate, which is all this crate provides (no register blocks):
//! - [`Interrupt`], implementing [`cortex_m::interrupt::InterruptNumber`] (and re-exported as
//!   `interrupt`, the path RTIC's generated code checks);
//! - [`NVIC_PRIO_BITS`];
//! - `__INTERRUPTS`, the device part of the vector table, which cortex-m-rt's `device` feature
//!   expects, with `device.x` aliasing every handler to `DefaultHandler` unless defined.
//!
//! # Interrupt map
//! The 32 external interrupts follow Arm's CMSIS device header for the MPS2 CMSDK Cortex-M4
//! (`CMSDK_CM4.h`, `IRQn_Type`, the AN385/AN386 map). QEMU (`hw/arm/mps2.c`) gives the AN386
//! 32 NVIC lines and wires UART 0–4 RX/TX (0–5, 18–21), the UART overflow OR (12), timers 0/1 and
//! the dual timer (8, 9, 10), SPI (11), the ADC SPI (22), the shield SPIs (24, where the CMSIS
//! header says 23) and Ethernet (13). I2S (14) and the touch screen (15) are never raised by
//! QEMU, which makes them safe RTIC dispatchers.
//!
//! The same numbering is used on `mps2-an500` (Cortex-M7) by QEMU for the devices it shares with
//! the AN386, so the firmware built against this crate also runs there.
//!
//! # Priority bits
//! [`NVIC_PRIO_BITS`] is 3: the value in the CMSIS header for this image (`__NVIC_PRIO_BITS 3U`)
//! and in Zephyr's MPS2 AN385/AN386 device trees. QEMU's NVIC for this board implements all
//! 8 priority bits; priorities RTIC computes for 3 bits (`(8 - p) << 5`) keep their order there,
//! so the same value is right for the hardware and works in QEMU.
#![no_std]
#![deny(missing_docs)]

/// Number of priority bits implemented by the NVIC of the AN386 (see the crate docs).
pub const NVIC_PRIO_BITS: u8 = 3;

/// The SYSCLK of the MPS2 FPGA images, which clocks the core and SysTick's core clock source:
/// 25 MHz (QEMU `hw/arm/mps2.c`, `SYSCLK_FRQ`; the AN386 application note).
pub const SYSCLK_HZ: u32 = 25_000_000;

/// The external interrupts of the MPS2 AN386 image (NVIC line numbers).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(non_camel_case_types)]
#[repr(u16)]
pub enum Interrupt {
    /// 0: UART 0 receive.
    UARTRX0 = 0,
    /// 1: UART 0 transmit.
    UARTTX0 = 1,
    /// 2: UART 1 receive.
    UARTRX1 = 2,
    /// 3: UART 1 transmit.
    UARTTX1 = 3,
    /// 4: UART 2 receive.
    UARTRX2 = 4,
    /// 5: UART 2 transmit.
    UARTTX2 = 5,
    /// 6: GPIO port 0, combined.
    PORT0_ALL = 6,
    /// 7: GPIO port 1, combined.
    PORT1_ALL = 7,
    /// 8: CMSDK APB timer 0 (0x4000_0000).
    TIMER0 = 8,
    /// 9: CMSDK APB timer 1 (0x4000_1000).
    TIMER1 = 9,
    /// 10: CMSDK APB dual timer (0x4000_2000).
    DUALTIMER = 10,
    /// 11: SPI (APB and LCD PL022s, combined).
    SPI = 11,
    /// 12: UART 0, 1, 2 overflow, combined.
    UARTOVF = 12,
    /// 13: Ethernet (LAN9220; QEMU models a LAN9118).
    ETHERNET = 13,
    /// 14: Audio I2S (QEMU: unimplemented device, never raised).
    I2S = 14,
    /// 15: Touch screen (QEMU: no interrupt wired, never raised).
    TSC = 15,
    /// 16: GPIO port 2, combined.
    PORT2_ALL = 16,
    /// 17: GPIO port 3, combined.
    PORT3_ALL = 17,
    /// 18: UART 3 receive.
    UARTRX3 = 18,
    /// 19: UART 3 transmit.
    UARTTX3 = 19,
    /// 20: UART 4 receive.
    UARTRX4 = 20,
    /// 21: UART 4 transmit.
    UARTTX4 = 21,
    /// 22: Shield ADC SPI.
    ADCSPI = 22,
    /// 23: Shield SPI, combined (CMSIS header: 23; QEMU wires the shield PL022s to 24).
    SHIELDSPI = 23,
    /// 24: GPIO port 0 pin 0.
    PORT0_0 = 24,
    /// 25: GPIO port 0 pin 1.
    PORT0_1 = 25,
    /// 26: GPIO port 0 pin 2.
    PORT0_2 = 26,
    /// 27: GPIO port 0 pin 3.
    PORT0_3 = 27,
    /// 28: GPIO port 0 pin 4.
    PORT0_4 = 28,
    /// 29: GPIO port 0 pin 5.
    PORT0_5 = 29,
    /// 30: GPIO port 0 pin 6.
    PORT0_6 = 30,
    /// 31: GPIO port 0 pin 7.
    PORT0_7 = 31,
}

// SAFETY: `number` returns the discriminant, which is a valid NVIC line (0..32) of this device.
unsafe impl cortex_m::interrupt::InterruptNumber for Interrupt {
    #[inline(always)]
    fn number(self) -> u16 {
        self as u16
    }
}

/// The path RTIC's generated code names (`<device>::interrupt::NAME`), as svd2rust PACs export it.
pub use self::Interrupt as interrupt;

/// One entry of the vector table: a handler address.
#[doc(hidden)]
#[repr(C)]
pub union Vector {
    _handler: unsafe extern "C" fn(),
    _reserved: u32,
}

// Handlers are resolved at link time: a `#[no_mangle]` function of the application (RTIC's
// bound tasks and dispatchers), or `DefaultHandler` through `device.x`.
unsafe extern "C" {
    fn UARTRX0();
    fn UARTTX0();
    fn UARTRX1();
    fn UARTTX1();
    fn UARTRX2();
    fn UARTTX2();
    fn PORT0_ALL();
    fn PORT1_ALL();
    fn TIMER0();
    fn TIMER1();
    fn DUALTIMER();
    fn SPI();
    fn UARTOVF();
    fn ETHERNET();
    fn I2S();
    fn TSC();
    fn PORT2_ALL();
    fn PORT3_ALL();
    fn UARTRX3();
    fn UARTTX3();
    fn UARTRX4();
    fn UARTTX4();
    fn ADCSPI();
    fn SHIELDSPI();
    fn PORT0_0();
    fn PORT0_1();
    fn PORT0_2();
    fn PORT0_3();
    fn PORT0_4();
    fn PORT0_5();
    fn PORT0_6();
    fn PORT0_7();
}

/// The device-specific part of the vector table (entries 16..48), placed by cortex-m-rt.
#[doc(hidden)]
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
pub static __INTERRUPTS: [Vector; 32] = [
    Vector { _handler: UARTRX0 },
    Vector { _handler: UARTTX0 },
    Vector { _handler: UARTRX1 },
    Vector { _handler: UARTTX1 },
    Vector { _handler: UARTRX2 },
    Vector { _handler: UARTTX2 },
    Vector { _handler: PORT0_ALL },
    Vector { _handler: PORT1_ALL },
    Vector { _handler: TIMER0 },
    Vector { _handler: TIMER1 },
    Vector { _handler: DUALTIMER },
    Vector { _handler: SPI },
    Vector { _handler: UARTOVF },
    Vector { _handler: ETHERNET },
    Vector { _handler: I2S },
    Vector { _handler: TSC },
    Vector { _handler: PORT2_ALL },
    Vector { _handler: PORT3_ALL },
    Vector { _handler: UARTRX3 },
    Vector { _handler: UARTTX3 },
    Vector { _handler: UARTRX4 },
    Vector { _handler: UARTTX4 },
    Vector { _handler: ADCSPI },
    Vector { _handler: SHIELDSPI },
    Vector { _handler: PORT0_0 },
    Vector { _handler: PORT0_1 },
    Vector { _handler: PORT0_2 },
    Vector { _handler: PORT0_3 },
    Vector { _handler: PORT0_4 },
    Vector { _handler: PORT0_5 },
    Vector { _handler: PORT0_6 },
    Vector { _handler: PORT0_7 },
];
