//! Time: the RTIC monotonic and the timestamps the tasks take with it.
//!
//! [`Mono`] is rtic-monotonics' SysTick monotonic at 1 kHz: SysTick reloads every
//! millisecond and its interrupt (priority 0, above every task) counts milliseconds and
//! wakes the tasks whose `delay_until` expired. A [`Timestamp`] adds the position of the
//! SysTick down counter inside the current millisecond, so it resolves one counter clock
//! (40 ns at the mps2-an386's 25 MHz): the tasks measure their release latency, period and
//! execution with it.
//!
//! Under QEMU's `-icount shift=3` (the runner of `.cargo/config.toml`) virtual time
//! advances exactly 8 ns per executed instruction, so a counter clock is
//! [`INSTRUCTIONS_PER_COUNT`] instructions; [`calibrate`] checks that on a loop of known
//! length before the monotonic starts.
//!
//! On a real board: [`SYSCLK_HZ`] is the clock SysTick runs from (the core clock after the
//! clock tree is set up), and a 32-bit hardware timer makes a cheaper monotonic than
//! SysTick (rtic-monotonics has them for the common parts, e.g. `stm32_tim2`).

use cortex_m::peripheral::SYST;
use cortex_m::peripheral::syst::SystClkSource;
use rtic_monotonics::Timebase;

/// SysTick's clock on the mps2-an386 (the core clock, 25 MHz in QEMU's model).
pub const SYSCLK_HZ: u32 = 25_000_000;
/// The monotonic's tick rate: 1 kHz, the attitude loop's rate.
pub const TICK_HZ: u64 = 1_000;
/// SysTick counts per monotonic tick (the reload value plus one).
pub const COUNTS_PER_TICK: u32 = SYSCLK_HZ / TICK_HZ as u32;
/// Instructions per SysTick count under `-icount shift=3`: 40 ns / 8 ns.
pub const INSTRUCTIONS_PER_COUNT: u64 = 5;

// The tick rate is written out: the macro uses it both as a `u32` and as a `u64`
// (`TICK_HZ`).
rtic_monotonics::systick_monotonic!(Mono, 1_000);
const _: () = assert!(TICK_HZ == 1_000);

/// An instant of the monotonic (milliseconds since it started).
pub type MonoInstant = rtic_monotonics::fugit::MonotonicTimerInstantU32<TICK_HZ>;

/// The monotonic tick at which the task waiting on it is woken.
pub async fn until_tick(tick: u32) {
    Mono::delay_until(MonoInstant::from_ticks(tick)).await;
}

/// The current monotonic tick.
pub fn tick() -> u32 {
    Mono::now().as_ticks()
}

/// A time on the monotonic's clock: SysTick counts since [`Mono`] started.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord)]
pub struct Timestamp(pub u64);

impl Timestamp {
    /// The start of monotonic tick `tick` (when its `delay_until` expires).
    pub fn at_tick(tick: u32) -> Self {
        Timestamp(u64::from(tick) * u64::from(COUNTS_PER_TICK))
    }

    /// Now, to one SysTick count.
    pub fn now() -> Self {
        loop {
            let before = Mono::now().as_ticks();
            let current = SYST::get_current();
            let after = Mono::now().as_ticks();
            // A millisecond boundary between the reads: the counter value may belong to
            // either millisecond, so read again.
            if before == after {
                let into_tick = (COUNTS_PER_TICK - 1).saturating_sub(current);
                return Timestamp(Self::at_tick(after).0 + u64::from(into_tick));
            }
        }
    }

    /// Counts from `earlier` to `self` (0 if `earlier` is later).
    pub fn counts_since(self, earlier: Timestamp) -> u64 {
        self.0.saturating_sub(earlier.0)
    }

    /// Seconds from `earlier` to `self`, negative if `earlier` is later (an age the
    /// cascade then rejects).
    pub fn seconds_since(self, earlier: Timestamp) -> f32 {
        let counts = if self >= earlier {
            (self.0 - earlier.0) as f32
        } else {
            -((earlier.0 - self.0) as f32)
        };
        counts / SYSCLK_HZ as f32
    }

    /// Microseconds since the monotonic started.
    pub fn micros(self) -> u64 {
        self.0 / u64::from(SYSCLK_HZ / 1_000_000)
    }
}

/// SysTick counts converted to instructions.
pub fn instructions(counts: u64) -> u64 {
    counts * INSTRUCTIONS_PER_COUNT
}

/// The result of [`calibrate`].
#[derive(Clone, Copy, Debug)]
pub struct Calibration {
    /// Instructions that separate the two calibration loops.
    pub instructions: u64,
    /// Those instructions as measured: SysTick counts times [`INSTRUCTIONS_PER_COUNT`].
    pub measured: u64,
}

/// Times `cortex_m::asm::delay` loops of two lengths on a free-running SysTick (before
/// the monotonic takes it) and converts the difference of their counts: 100 000
/// iterations of two instructions must read as 200 000 instructions (to 0.1 %), or the
/// runner's `-icount` setting does not match [`INSTRUCTIONS_PER_COUNT`].
pub fn calibrate(syst: &mut SYST) -> Calibration {
    const SHORT: u32 = 1_000;
    const LONG: u32 = 101_000;
    syst.disable_interrupt();
    syst.set_clock_source(SystClkSource::Core);
    syst.set_reload(0x00FF_FFFF);
    let mut counts = |iterations: u32| {
        syst.clear_current();
        syst.enable_counter();
        let start = SYST::get_current();
        cortex_m::asm::delay(core::hint::black_box(iterations));
        let end = SYST::get_current();
        syst.disable_counter();
        u64::from(start.wrapping_sub(end) & 0x00FF_FFFF)
    };
    let short = counts(SHORT);
    let long = counts(LONG);
    Calibration {
        instructions: 2 * u64::from(LONG - SHORT),
        measured: instructions(long.saturating_sub(short)),
    }
}

impl Calibration {
    /// True when the measurement matches to 0.1 %.
    pub fn is_exact(&self) -> bool {
        self.measured.abs_diff(self.instructions) <= self.instructions / 1000
    }
}
