//! A minimal device crate for the ARM MPS2 board with the AN386 FPGA image (Cortex-M4F) as
//! QEMU models it (`qemu-system-arm -machine mps2-an386`), just enough for RTIC:
//!
//! - [`Interrupt`], the external interrupt lines QEMU wires on this machine (the CMSDK
//!   UARTs, the two APB timers, the dual timer, the combined UART overflow line and the
//!   Ethernet controller), numbered as the NVIC sees them;
//! - [`NVIC_PRIO_BITS`], the NVIC priority bits RTIC uses;
//! - the interrupt part of the vector table (`__INTERRUPTS`, with cortex-m-rt's `device`
//!   feature), every line defaulting to `DefaultHandler` (`device.x`).
//!
//! It has no peripheral registers: the flight template drives no peripheral of this
//! board. It only pends lines as RTIC dispatchers (software-task executors); a line used
//! as a dispatcher must not be enabled by the peripheral it belongs to. A firmware for a
//! real part uses that part's PAC instead (for an STM32F405, `stm32f4` with its
//! `stm32f405` feature) and picks unused lines of it as dispatchers.
#![no_std]
#![deny(missing_docs)]

/// Priority bits of the NVIC that RTIC uses.
///
/// QEMU 7.2's Armv7-M NVIC implements all eight bits of every priority register on every
/// M-profile machine (the mps2 boards configure no smaller number). RTIC 2 computes
/// priorities in `u8` as `1 << NVIC_PRIO_BITS` and does not compile with 8, so this is 7,
/// the most it takes: each priority RTIC writes (its top seven bits) is stored exactly by
/// the eight-bit NVIC, and the 127 logical levels are far more than a flight firmware
/// uses. The flight template checks at start-up that the NVIC holds at least this many
/// bits (it writes `0xFF` to the priority register of an unused line and reads back how
/// many bits held) and refuses to run otherwise.
pub const NVIC_PRIO_BITS: u8 = 7;

/// Number of external interrupt lines of the machine (QEMU: `num-irq` = 32).
pub const INTERRUPT_LINES: usize = 32;

/// The external interrupt lines QEMU connects on mps2-an386.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[allow(non_camel_case_types, clippy::upper_case_acronyms)]
#[repr(u16)]
pub enum Interrupt {
    /// CMSDK UART 0 receive.
    UART0RX = 0,
    /// CMSDK UART 0 transmit.
    UART0TX = 1,
    /// CMSDK UART 1 receive.
    UART1RX = 2,
    /// CMSDK UART 1 transmit.
    UART1TX = 3,
    /// CMSDK UART 2 receive.
    UART2RX = 4,
    /// CMSDK UART 2 transmit.
    UART2TX = 5,
    /// CMSDK APB timer 0 (`0x4000_0000`).
    TIMER0 = 8,
    /// CMSDK APB timer 1 (`0x4000_1000`).
    TIMER1 = 9,
    /// CMSDK APB dual timer (`0x4000_2000`).
    DUALTIMER = 10,
    /// Overflow of UARTs 0 to 2, combined.
    UARTOVF = 12,
    /// Ethernet controller (LAN9118 model).
    ETHERNET = 13,
    /// CMSDK UART 3 receive.
    UART3RX = 18,
    /// CMSDK UART 3 transmit.
    UART3TX = 19,
    /// CMSDK UART 4 receive.
    UART4RX = 20,
    /// CMSDK UART 4 transmit.
    UART4TX = 21,
}

/// The lines under the name RTIC (and svd2rust PACs) use for them.
pub use self::Interrupt as interrupt;

// SAFETY: every discriminant is the number of an existing external interrupt line of the
// machine (below `INTERRUPT_LINES`), which is what `InterruptNumber` requires.
unsafe impl cortex_m::interrupt::InterruptNumber for Interrupt {
    #[inline(always)]
    fn number(self) -> u16 {
        self as u16
    }
}

/// One entry of the interrupt vector table.
#[doc(hidden)]
#[derive(Clone, Copy)]
pub union Vector {
    #[allow(dead_code)] // read by the hardware, through the vector table
    handler: unsafe extern "C" fn(),
}

unsafe extern "C" {
    fn UART0RX();
    fn UART0TX();
    fn UART1RX();
    fn UART1TX();
    fn UART2RX();
    fn UART2TX();
    fn TIMER0();
    fn TIMER1();
    fn DUALTIMER();
    fn UARTOVF();
    fn ETHERNET();
    fn UART3RX();
    fn UART3TX();
    fn UART4RX();
    fn UART4TX();
    /// cortex-m-rt's handler of every exception and line without one of its own.
    fn DefaultHandler();
}

const fn handler(f: unsafe extern "C" fn()) -> Vector {
    Vector { handler: f }
}

/// The interrupt part of the vector table (after the 16 system exceptions), placed by
/// cortex-m-rt's `link.x`. Lines QEMU does not connect go to `DefaultHandler`.
#[doc(hidden)]
#[unsafe(link_section = ".vector_table.interrupts")]
#[unsafe(no_mangle)]
pub static __INTERRUPTS: [Vector; INTERRUPT_LINES] = {
    let mut table = [handler(DefaultHandler); INTERRUPT_LINES];
    table[Interrupt::UART0RX as usize] = handler(UART0RX);
    table[Interrupt::UART0TX as usize] = handler(UART0TX);
    table[Interrupt::UART1RX as usize] = handler(UART1RX);
    table[Interrupt::UART1TX as usize] = handler(UART1TX);
    table[Interrupt::UART2RX as usize] = handler(UART2RX);
    table[Interrupt::UART2TX as usize] = handler(UART2TX);
    table[Interrupt::TIMER0 as usize] = handler(TIMER0);
    table[Interrupt::TIMER1 as usize] = handler(TIMER1);
    table[Interrupt::DUALTIMER as usize] = handler(DUALTIMER);
    table[Interrupt::UARTOVF as usize] = handler(UARTOVF);
    table[Interrupt::ETHERNET as usize] = handler(ETHERNET);
    table[Interrupt::UART3RX as usize] = handler(UART3RX);
    table[Interrupt::UART3TX as usize] = handler(UART3TX);
    table[Interrupt::UART4RX as usize] = handler(UART4RX);
    table[Interrupt::UART4TX as usize] = handler(UART4TX);
    table
};
