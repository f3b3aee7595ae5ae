//! Measurement harness for the Kestrel flight-firmware images.
//!
//! The images in `src/bin/` run on the ARM MPS2 AN386 board (Cortex-M4F) as modelled by
//! `qemu-system-arm -machine mps2-an386 -icount shift=6`, and report to the host through
//! semihosting. This library holds what they share:
//!
//! - [`clock`]: instruction counts from SysTick. The DWT cycle counter reads 0 in QEMU;
//!   with `-icount shift=6` virtual time advances exactly 64 ns per executed instruction and
//!   SysTick (core clock, 25 MHz) counts 1.6 times per instruction. [`clock::calibrate`]
//!   checks that ratio on a loop of known length before anything is measured.
//! - [`stack`]: stack painting and the high-water mark of a measured region.
//! - [`report`]: `FIGURE name value` lines that `cargo xtask firmware` parses, and the exit
//!   status (semihosting `SYS_EXIT_EXTENDED`, so QEMU exits with exactly that status).
//! - [`stats`]: per-tick instruction samples, median and worst.
//! - [`workload`]: the two combined for one measured workload (plus peak stack per tick).
//! - [`probe`]: two marker functions bracketing the ticks whose library calls
//!   `cargo xtask firmware` counts from QEMU's execution trace.
//!
//! A panic or a HardFault prints what happened and exits with a non-zero status, so a
//! broken image can never look like a passing one.
#![no_std]
#![deny(missing_docs)]
#![deny(unsafe_op_in_unsafe_fn)]

pub mod clock;
pub mod probe;
pub mod report;
pub mod stack;
pub mod stats;
pub mod workload;

use core::panic::PanicInfo;

/// Exit status of an image whose checks all passed.
pub const EXIT_OK: u32 = 0;
/// Exit status when a check failed (golden mismatch, calibration, stack window).
pub const EXIT_CHECK_FAILED: u32 = 1;
/// Exit status after a panic.
pub const EXIT_PANIC: u32 = 101;
/// Exit status after a HardFault.
pub const EXIT_HARD_FAULT: u32 = 102;

/// Stack window painted below the stack pointer before the measured ticks (bytes): twice
/// the 16 KiB budget, so an over-budget tick is still measured rather than lost.
pub const STACK_WINDOW: usize = 32 * 1024;

/// Takes SysTick, checks the instruction-count calibration (exits on failure) and
/// reports it as the figure `calibration_instructions`.
pub fn start() -> clock::InstructionClock {
    let Some(peripherals) = cortex_m::Peripherals::take() else {
        fail(format_args!("core peripherals already taken"))
    };
    let mut clock = clock::InstructionClock::new(peripherals.SYST);
    match clock::calibrate(&mut clock) {
        Ok(cal) if cal.is_exact() => {
            cortex_m_semihosting::hprintln!(
                "calibration: {} instructions measured as {} SysTick counts = {} instructions",
                cal.instructions,
                cal.counts,
                cal.converted
            );
            report::figure("calibration_instructions", u64::from(cal.converted));
        }
        Ok(cal) => fail(format_args!(
            "SysTick calibration off: {} instructions measured as {} counts ({} expected)",
            cal.instructions,
            cal.counts,
            u64::from(cal.instructions) * clock::COUNTS_NUM / clock::COUNTS_DEN
        )),
        Err(clock::Overflow) => fail(format_args!("SysTick calibration overflowed")),
    }
    clock
}

/// Prints `message` and exits with [`EXIT_CHECK_FAILED`].
pub fn fail(message: core::fmt::Arguments<'_>) -> ! {
    cortex_m_semihosting::heprintln!("FAILED: {}", message);
    report::exit(EXIT_CHECK_FAILED)
}

#[panic_handler]
fn panic(info: &PanicInfo<'_>) -> ! {
    cortex_m::interrupt::disable();
    cortex_m_semihosting::heprintln!("firmware panicked: {}", info);
    report::exit(EXIT_PANIC)
}

#[cortex_m_rt::exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    cortex_m_semihosting::heprintln!("firmware HardFault at pc={:#010x}", frame.pc());
    report::exit(EXIT_HARD_FAULT)
}

#[cortex_m_rt::exception]
unsafe fn DefaultHandler(irqn: i16) {
    cortex_m_semihosting::heprintln!("firmware: unexpected exception {}", irqn);
    report::exit(EXIT_HARD_FAULT)
}
