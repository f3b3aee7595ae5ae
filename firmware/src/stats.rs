//! Per-tick instruction samples: median and worst.

use crate::report;

/// Fixed-capacity sample buffer (no allocation). Samples beyond the capacity still count
/// towards the worst case and the number of samples, but not the median.
#[derive(Debug)]
pub struct TickStats<const N: usize> {
    samples: [u32; N],
    stored: usize,
    count: u32,
    worst: u32,
}

impl<const N: usize> TickStats<N> {
    /// No samples yet.
    pub const fn new() -> Self {
        TickStats {
            samples: [0; N],
            stored: 0,
            count: 0,
            worst: 0,
        }
    }

    /// Adds one tick's instruction count.
    pub fn record(&mut self, instructions: u32) {
        if let Some(slot) = self.samples.get_mut(self.stored) {
            *slot = instructions;
            self.stored += 1;
        }
        self.count = self.count.saturating_add(1);
        self.worst = self.worst.max(instructions);
    }

    /// Number of recorded ticks.
    pub fn count(&self) -> u32 {
        self.count
    }

    /// Largest recorded count.
    pub fn worst(&self) -> u32 {
        self.worst
    }

    /// Median of the stored samples (the upper one for an even count); 0 when empty.
    pub fn median(&mut self) -> u32 {
        let stored = &mut self.samples[..self.stored];
        stored.sort_unstable();
        stored.get(stored.len() / 2).copied().unwrap_or(0)
    }

    /// Prints `<name>_ticks`, `<name>_instructions_median` and `<name>_instructions_worst`.
    pub fn report(&mut self, name: &str) {
        let median = self.median();
        report::figure_parts(name, "ticks", u64::from(self.count));
        report::figure_parts(name, "instructions_median", u64::from(median));
        report::figure_parts(name, "instructions_worst", u64::from(self.worst));
    }
}

impl<const N: usize> Default for TickStats<N> {
    fn default() -> Self {
        Self::new()
    }
}
