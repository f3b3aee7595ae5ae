//! Stack painting: the deepest stack use of a region of code.
//!
//! [`Painted::below_sp`] fills the free stack below the current stack pointer with
//! [`PAINT`] (in assembly, so the painting itself uses no stack), the measured code runs,
//! and [`Painted::high_water`] scans upward from the bottom of the painted window for the
//! first word that no longer holds the pattern. The result is the peak depth below the
//! stack pointer at the time of painting, i.e. what the measured calls needed.

use core::arch::asm;

/// The pattern written into unused stack (the value cortex-m-rt's `paint-stack` uses).
pub const PAINT: u32 = 0xCCCC_CCCC;

unsafe extern "C" {
    /// End of `.bss`/`.uninit`: the lowest address the stack may grow to (cortex-m-rt).
    static _stack_end: u32;
}

/// A painted stack window.
#[derive(Debug, Clone, Copy)]
pub struct Painted {
    /// Lowest painted address (inclusive).
    bottom: usize,
    /// Stack pointer when painting (exclusive top of the window).
    top: usize,
}

impl Painted {
    /// Paints `window` bytes (rounded down to words) below the current stack pointer, or
    /// down to the end of static RAM if that comes first.
    #[inline(always)]
    pub fn below_sp(window: usize) -> Painted {
        let sp: usize;
        // SAFETY: reads the stack pointer only.
        unsafe { asm!("mov {}, sp", out(reg) sp, options(nomem, nostack, preserves_flags)) };
        let limit = core::ptr::addr_of!(_stack_end) as usize;
        let top = sp & !3;
        let bottom = top.saturating_sub(window & !3).max((limit + 3) & !3);
        // SAFETY: [bottom, top) lies between the end of static data and the stack pointer:
        // memory no live frame uses. The loop runs in registers only (no stack), and the
        // compiler keeps nothing below sp on Arm (no red zone).
        unsafe {
            asm!(
                "2:",
                "cmp {p}, {top}",
                "bhs 3f",
                "str {v}, [{p}], #4",
                "b 2b",
                "3:",
                p = inout(reg) bottom => _,
                top = in(reg) top,
                v = in(reg) PAINT,
                options(nostack),
            );
        }
        Painted { bottom, top }
    }

    /// Size of the painted window in bytes.
    pub fn window(&self) -> usize {
        self.top - self.bottom
    }

    /// Peak stack use (bytes below the painting stack pointer) since painting, or `None`
    /// if even the lowest painted word was overwritten (the window was too small).
    pub fn high_water(&self) -> Option<usize> {
        let mut addr = self.bottom;
        while addr < self.top {
            // SAFETY: `addr` is word-aligned inside the painted window, which is RAM.
            let word = unsafe { core::ptr::read_volatile(addr as *const u32) };
            if word != PAINT {
                break;
            }
            addr += 4;
        }
        if addr == self.bottom && self.window() > 0 {
            None
        } else {
            Some(self.top - addr)
        }
    }
}
