//! Measured workloads: per-tick instructions and the peak stack of any tick.

use crate::clock::InstructionClock;
use crate::stats::TickStats;
use crate::{STACK_WINDOW, fail, probe, report, stack};

/// Measures ticks: instructions of each, deepest stack use of any.
///
/// Each [`tick`](Self::tick) repaints the stack window first, so code that runs between
/// ticks (for example the plant model closing the loop) does not count towards the peak.
#[derive(Debug)]
pub struct Meter {
    name: &'static str,
    stack_peak: usize,
}

impl Meter {
    /// A meter whose failures name `name`.
    pub const fn new(name: &'static str) -> Self {
        Meter {
            name,
            stack_peak: 0,
        }
    }

    /// Runs and measures one tick; returns its result and its instruction count. With
    /// `trace = Some(region)`, the tick is also bracketed by the probe markers (outside the
    /// measured instructions) as `region` for the host's library-call count.
    #[inline(always)]
    pub fn tick<R>(
        &mut self,
        clock: &mut InstructionClock,
        trace: Option<&str>,
        f: impl FnOnce() -> R,
    ) -> (R, u32) {
        let painted = stack::Painted::below_sp(STACK_WINDOW);
        let measured = match trace {
            Some(region) => probe::traced(region, || clock.measure(f)),
            None => clock.measure(f),
        };
        let Some(used) = painted.high_water() else {
            fail(format_args!(
                "{}: a tick overflowed the {}-byte stack window",
                self.name, STACK_WINDOW
            ))
        };
        self.stack_peak = self.stack_peak.max(used);
        match measured {
            Ok(result) => result,
            Err(_) => fail(format_args!("{}: SysTick overflow in a tick", self.name)),
        }
    }

    /// Deepest stack use of any tick so far (bytes below the caller's stack pointer).
    pub fn stack_peak(&self) -> usize {
        self.stack_peak
    }

    /// Prints `<name>_stack_bytes`.
    pub fn report(&self) {
        report::figure_parts(self.name, "stack_bytes", self.stack_peak as u64);
    }
}

/// A [`Meter`] with one [`TickStats`]: a workload whose ticks are all alike.
#[derive(Debug)]
pub struct Workload<const N: usize> {
    name: &'static str,
    meter: Meter,
    stats: TickStats<N>,
}

impl<const N: usize> Workload<N> {
    /// A workload whose figures are reported as `<name>_...`.
    pub const fn new(name: &'static str) -> Self {
        Workload {
            name,
            meter: Meter::new(name),
            stats: TickStats::new(),
        }
    }

    /// Runs and measures one tick.
    #[inline(always)]
    pub fn tick<R>(&mut self, clock: &mut InstructionClock, f: impl FnOnce() -> R) -> R {
        let (r, instructions) = self.meter.tick(clock, None, f);
        self.stats.record(instructions);
        r
    }

    /// Prints `<name>_ticks`, `<name>_instructions_median`, `<name>_instructions_worst` and
    /// `<name>_stack_bytes`.
    pub fn report(&mut self) {
        self.stats.report(self.name);
        self.meter.report();
    }
}
