//! Markers for the library-call count.
//!
//! `cargo xtask firmware` runs the `golden` image a second time, with the host argument
//! `trace` (the image then stops after a few ticks) and QEMU's execution trace
//! (`-d exec,nochain`), which logs every translation block executed. Calls made between
//! [`begin`] and [`end`] are attributed to the bracketed tick: the host counts the blocks
//! that start at the entry of a `libm` or soft-float function.

use core::ptr::{addr_of_mut, write_volatile};

/// Non-zero inside a traced region. The markers write it with volatile stores: that gives
/// them a side effect (so their calls are kept) and different bodies (so the linker does
/// not fold them into one address).
static mut INSIDE: u32 = 0;

/// Marks the start of a traced region.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn kestrel_probe_begin() {
    // SAFETY: a plain word store to a static only the markers touch (single core).
    unsafe { write_volatile(addr_of_mut!(INSIDE), 1) };
}

/// Marks the end of a traced region.
#[unsafe(no_mangle)]
#[inline(never)]
pub extern "C" fn kestrel_probe_end() {
    // SAFETY: as in `kestrel_probe_begin`.
    unsafe { write_volatile(addr_of_mut!(INSIDE), 0) };
}

/// Announces the traced region `name` (a `PROBE <name>` line; the host pairs the n-th line
/// with the n-th bracketed region of the trace) and runs `f` between the two markers.
///
/// Wrap the call of [`InstructionClock::measure`](crate::clock::InstructionClock::measure),
/// not the code inside it, so the markers stay out of the measured instructions.
#[inline(always)]
pub fn traced<R>(name: &str, f: impl FnOnce() -> R) -> R {
    cortex_m_semihosting::hprintln!("PROBE {}", name);
    kestrel_probe_begin();
    let r = f();
    kestrel_probe_end();
    r
}

pub use kestrel_probe_begin as begin;
pub use kestrel_probe_end as end;
