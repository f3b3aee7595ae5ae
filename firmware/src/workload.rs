//! A measured workload: per-tick instructions and the peak stack of any tick.

use crate::clock::InstructionClock;
use crate::stats::TickStats;
use crate::{STACK_WINDOW, fail, probe, report, stack};

/// Collects the instruction count of every tick and the deepest stack use of any tick.
///
/// Each [`tick`](Self::tick) repaints the stack window first, so code that runs between
/// ticks (for example the plant model closing the loop) does not count towards the peak.
#[derive(Debug)]
pub struct Workload<const N: usize> {
    name: &'static str,
    stats: TickStats<N>,
    stack_peak: usize,
}

impl<const N: usize> Workload<N> {
    /// A workload whose figures are reported as `<name>_...`.
    pub const fn new(name: &'static str) -> Self {
        Workload {
            name,
            stats: TickStats::new(),
            stack_peak: 0,
        }
    }

    /// Runs and measures one tick. With `traced`, the tick is also bracketed by the probe
    /// markers (outside the measured instructions) for the host's library-call count.
    #[inline(always)]
    pub fn tick<R>(
        &mut self,
        clock: &mut InstructionClock,
        traced: bool,
        f: impl FnOnce() -> R,
    ) -> R {
        let painted = stack::Painted::below_sp(STACK_WINDOW);
        let measured = if traced {
            probe::traced(self.name, || clock.measure(f))
        } else {
            clock.measure(f)
        };
        let Some(used) = painted.high_water() else {
            fail(format_args!(
                "{}: a tick overflowed the {}-byte stack window",
                self.name, STACK_WINDOW
            ))
        };
        self.stack_peak = self.stack_peak.max(used);
        match measured {
            Ok((r, instructions)) => {
                self.stats.record(instructions);
                r
            }
            Err(_) => fail(format_args!("{}: SysTick overflow in a tick", self.name)),
        }
    }

    /// Prints `<name>_ticks`, `<name>_instructions_median`, `<name>_instructions_worst` and
    /// `<name>_stack_bytes`.
    pub fn report(&mut self) {
        self.stats.report(self.name);
        report::figure_parts(self.name, "stack_bytes", self.stack_peak as u64);
    }
}
