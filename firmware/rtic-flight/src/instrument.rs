//! Measurement and reporting of the demonstration image: figures for the host, the exit
//! status, the stack high-water mark, the NVIC check, the panic and fault handlers.
//!
//! A flight firmware keeps its own logging and fault handling instead; nothing of the
//! control path depends on this module. It holds the template's only `unsafe` code
//! (reading painted stack memory, probing a priority register, the fault handler's
//! signature), each with its reason.
#![allow(unsafe_code)]

use core::sync::atomic::{AtomicBool, AtomicU32, Ordering};

use cortex_m::peripheral::NVIC;
use cortex_m_semihosting::{debug, heprintln, hprintln};

/// Set by the attitude task while it runs: SysTick counts it spent, summed (wrapping).
/// The MPC task subtracts what it was preempted for from its own execution time.
pub static INNER_BUSY_COUNTS: AtomicU32 = AtomicU32::new(0);
/// True while the MPC task is inside its outer tick: an attitude release that finds it set
/// preempted the MPC.
pub static OUTER_RUNNING: AtomicBool = AtomicBool::new(false);
/// Set by each task when it has stored its summary.
pub static INNER_DONE: AtomicBool = AtomicBool::new(false);
/// See [`INNER_DONE`].
pub static OUTER_DONE: AtomicBool = AtomicBool::new(false);

/// Worst and mean of a task's per-release figure.
#[derive(Clone, Copy, Debug, Default)]
pub struct Stats {
    /// Releases recorded.
    pub count: u32,
    /// Largest value.
    pub worst: u64,
    sum: u64,
}

impl Stats {
    /// Records one value.
    pub fn record(&mut self, value: u64) {
        self.count = self.count.saturating_add(1);
        self.worst = self.worst.max(value);
        self.sum = self.sum.saturating_add(value);
    }

    /// Mean, rounded down (0 without values).
    pub fn mean(&self) -> u64 {
        self.sum.checked_div(u64::from(self.count)).unwrap_or(0)
    }
}

/// Prints one figure for the host (`cargo xtask firmware` collects `FIGURE` lines).
pub fn figure(name: &str, value: u64) {
    hprintln!("FIGURE rtic_{} {}", name, value);
}

/// Prints a failed check; the caller exits with failure after all checks.
pub fn failed(message: core::fmt::Arguments<'_>) {
    heprintln!("FAILED: {}", message);
}

/// Ends the QEMU run: exit status 0 when `passed`, 1 otherwise (semihosting).
pub fn exit(passed: bool) -> ! {
    debug::exit(if passed {
        debug::EXIT_SUCCESS
    } else {
        debug::EXIT_FAILURE
    });
    // Not reached under QEMU; a debugger may resume.
    loop {
        cortex_m::asm::bkpt();
    }
}

unsafe extern "C" {
    /// Lowest address of the stack (end of the statics), cortex-m-rt's `link.x`.
    static _stack_end: u32;
    /// Initial stack pointer (top of the stack).
    static _stack_start: u32;
}

/// Deepest stack use since reset, bytes: cortex-m-rt's `paint-stack` filled the stack
/// with `0xCCCC_CCCC` before `main`, and the lowest word that no longer holds it marks
/// the deepest frame of any task, interrupt or `init`. `None` when even the lowest word
/// was overwritten (the stack may have overflowed).
pub fn stack_high_water() -> Option<usize> {
    let bottom = core::ptr::addr_of!(_stack_end) as usize;
    let top = core::ptr::addr_of!(_stack_start) as usize & !7;
    let mut addr = (bottom + 3) & !3;
    while addr < top {
        // SAFETY: `addr` is word-aligned and between the end of the statics and the top
        // of the stack: RAM that the linker script reserves for the stack.
        let word = unsafe { core::ptr::read_volatile(addr as *const u32) };
        if word != cortex_m_rt::STACK_PAINT_VALUE {
            break;
        }
        addr += 4;
    }
    (addr > bottom).then(|| top - addr)
}

/// Priority bits the NVIC implements: writes `0xFF` to the priority of `line` and counts
/// the high bits that held, then restores the priority to 0.
///
/// Call it only in `init` (interrupts disabled) on a line that no task and no peripheral
/// uses.
pub fn nvic_priority_bits(nvic: &mut NVIC, line: mps2_an386_pac::Interrupt) -> u8 {
    // SAFETY: `line` is never enabled (no handler, no peripheral drives it) and interrupts
    // are disabled during `init`, so its priority cannot affect any critical section.
    unsafe { nvic.set_priority(line, 0xFF) };
    let held = NVIC::get_priority(line);
    // SAFETY: as above.
    unsafe { nvic.set_priority(line, 0) };
    held.leading_ones() as u8
}

#[panic_handler]
fn panic(info: &core::panic::PanicInfo<'_>) -> ! {
    cortex_m::interrupt::disable();
    heprintln!("rtic-flight panicked: {}", info);
    exit(false)
}

// `unsafe fn` is the signature cortex-m-rt requires of these two handlers.
#[cortex_m_rt::exception]
unsafe fn HardFault(frame: &cortex_m_rt::ExceptionFrame) -> ! {
    heprintln!("rtic-flight HardFault at pc={:#010x}", frame.pc());
    exit(false)
}

#[cortex_m_rt::exception]
unsafe fn DefaultHandler(irqn: i16) {
    heprintln!("rtic-flight: unexpected exception {}", irqn);
    exit(false)
}

/// Keeps the counter of [`INNER_BUSY_COUNTS`] (wrapping SysTick counts).
pub fn add_inner_busy(counts: u64) {
    INNER_BUSY_COUNTS.fetch_add(counts as u32, Ordering::Relaxed);
}

/// [`INNER_BUSY_COUNTS`] now.
pub fn inner_busy() -> u32 {
    INNER_BUSY_COUNTS.load(Ordering::Relaxed)
}
