//! Instruction counts from SysTick under QEMU's `-icount`.
//!
//! With `-icount shift=N` QEMU advances its virtual clock by exactly 2^N ns per executed
//! guest instruction. The mps2-an386 model clocks SysTick from the 25 MHz core clock
//! (`CLKSOURCE = 1`), i.e. one count every 40 ns. With the runner's `shift=6` one
//! instruction therefore lasts 64 ns = 1.6 SysTick counts:
//!
//! ```text
//! instructions = counts * 5 / 8        (counts = SysTick decrements, shift = 6, 25 MHz)
//! ```
//!
//! [`calibrate`] verifies this on a loop of known length (two instructions per iteration)
//! and fails the image if the ratio is off, so a different QEMU model or `-icount` setting
//! cannot silently produce wrong numbers.
//!
//! SysTick is a 24-bit down counter. [`InstructionClock::measure`] restarts it before each
//! region and treats a wrap as an error: one region may last at most 2^24 counts
//! (10 485 760 instructions), far above any tick budget.

use core::arch::asm;

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;

/// SysTick counts per instruction, as a fraction `COUNTS_NUM / COUNTS_DEN` (1.6).
pub const COUNTS_NUM: u64 = 8;
/// See [`COUNTS_NUM`].
pub const COUNTS_DEN: u64 = 5;

/// Largest SysTick reload value (24 bits).
const RELOAD: u32 = 0x00FF_FFFF;

/// A region took too long to measure: the 24-bit counter wrapped.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Overflow;

/// SysTick configured as a free-running instruction counter.
pub struct InstructionClock {
    syst: SYST,
    /// Counts spent by an empty [`measure`](Self::measure) region, subtracted from each result.
    overhead_counts: u32,
}

impl core::fmt::Debug for InstructionClock {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.debug_struct("InstructionClock")
            .field("overhead_counts", &self.overhead_counts)
            .finish_non_exhaustive()
    }
}

impl InstructionClock {
    /// Takes SysTick: core clock, full 24-bit reload, no interrupt.
    pub fn new(mut syst: SYST) -> Self {
        syst.disable_interrupt();
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_counter();
        let mut clock = InstructionClock {
            syst,
            overhead_counts: 0,
        };
        // The cost of the measurement itself: the smallest of a few empty regions.
        let mut overhead = u32::MAX;
        for _ in 0..4 {
            if let Ok(c) = clock.measure_counts(|| ()) {
                overhead = overhead.min(c.1);
            }
        }
        clock.overhead_counts = if overhead == u32::MAX { 0 } else { overhead };
        clock
    }

    /// Counts spent by an empty region (already subtracted by the `measure` functions).
    pub fn overhead_counts(&self) -> u32 {
        self.overhead_counts
    }

    /// Runs `f` and returns its result with the SysTick counts it took, overhead removed.
    ///
    /// Never inlined, so the caller's code cannot be scheduled into the measured region.
    #[inline(never)]
    pub fn measure_counts<R>(&mut self, f: impl FnOnce() -> R) -> Result<(R, u32), Overflow> {
        // Writing CVR clears the counter and COUNTFLAG; it reloads on the next count.
        self.syst.clear_current();
        let _ = self.syst.has_wrapped();
        let start = SYST::get_current();
        let r = f();
        let end = SYST::get_current();
        if self.syst.has_wrapped() {
            return Err(Overflow);
        }
        let counts = start.wrapping_sub(end) & RELOAD;
        Ok((r, counts.saturating_sub(self.overhead_counts)))
    }

    /// Runs `f` and returns its result with the instructions it executed (rounded).
    #[inline(always)]
    pub fn measure<R>(&mut self, f: impl FnOnce() -> R) -> Result<(R, u32), Overflow> {
        let (r, counts) = self.measure_counts(f)?;
        Ok((r, counts_to_instructions(counts)))
    }
}

/// Converts SysTick counts to instructions (`counts * 5 / 8`, rounded to nearest).
pub fn counts_to_instructions(counts: u32) -> u32 {
    let n = u64::from(counts) * COUNTS_DEN;
    ((n + COUNTS_NUM / 2) / COUNTS_NUM) as u32
}

/// Executes exactly `2 * iterations` instructions in a `subs`/`bne` loop (plus the few
/// that load the count register, a fixed cost that [`calibrate`] cancels).
#[inline(always)]
pub fn known_loop(iterations: u32) {
    if iterations == 0 {
        return;
    }
    // SAFETY: touches only the scratch register it declares and the flags.
    unsafe {
        asm!(
            "2:",
            "subs {n}, {n}, #1",
            "bne 2b",
            n = inout(reg) iterations => _,
            options(nomem, nostack),
        );
    }
}

/// Result of [`calibrate`].
#[derive(Debug, Clone, Copy)]
pub struct Calibration {
    /// Instructions executed by the difference of the two calibration loops.
    pub instructions: u32,
    /// SysTick counts measured for them.
    pub counts: u32,
    /// `counts` converted back with [`counts_to_instructions`].
    pub converted: u32,
}

impl Calibration {
    /// True when the conversion reproduces the known instruction count to within 0.1 %.
    pub fn is_exact(&self) -> bool {
        self.converted.abs_diff(self.instructions) <= self.instructions / 1000
    }
}

/// Measures two loops of known length and converts the difference of their counts, which
/// cancels any fixed cost of the measurement.
pub fn calibrate(clock: &mut InstructionClock) -> Result<Calibration, Overflow> {
    const SHORT: u32 = 1_000;
    const LONG: u32 = 101_000;
    let (_, short) = clock.measure_counts(|| known_loop(core::hint::black_box(SHORT)))?;
    let (_, long) = clock.measure_counts(|| known_loop(core::hint::black_box(LONG)))?;
    let counts = long.saturating_sub(short);
    Ok(Calibration {
        instructions: 2 * (LONG - SHORT),
        counts,
        converted: counts_to_instructions(counts),
    })
}
