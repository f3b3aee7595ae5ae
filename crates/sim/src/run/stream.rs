//! [`run_streaming`]: a run whose logged samples go to a sink as they are produced, with
//! an evenly thinned subset kept for the figures.

use super::{ControllerKind, RunResult, SimError, run_on_thread};
use crate::record::Sample;
use crate::scenario::Scenario;

/// Where [`run_streaming`] hands each logged sample.
pub type SampleSink<'a> = dyn FnMut(&Sample) -> std::io::Result<()> + Send + 'a;

/// As [`run`](super::run), in memory independent of the run's length: each logged sample
/// goes to `sink` (e.g. a CSV writer) as it is produced, the metrics are accumulated on the
/// way, and [`RunResult::samples`] keeps an evenly thinned subset of at most `keep` samples
/// (every 2^k-th, for the figures; all of them when the run has no more than `keep`).
///
/// # Errors
/// As [`run`](super::run), and [`SimError::Output`] when `sink` fails (the run stops
/// there).
pub fn run_streaming(
    scenario: &Scenario,
    controller: ControllerKind,
    sink: &mut SampleSink<'_>,
    keep: usize,
) -> Result<RunResult, SimError> {
    let mut thinned = Thinned::new(keep);
    let mut result = run_on_thread(scenario, controller, &mut |s: &Sample| {
        sink(s)?;
        thinned.push(s);
        Ok(())
    })?;
    result.samples = thinned.samples;
    Ok(result)
}

/// At most `cap` samples, evenly spaced: every `stride`-th of those offered, the stride
/// doubling whenever the buffer fills.
struct Thinned {
    cap: usize,
    stride: usize,
    offered: usize,
    samples: Vec<Sample>,
}

impl Thinned {
    fn new(cap: usize) -> Self {
        Self {
            cap,
            stride: 1,
            offered: 0,
            samples: Vec::new(),
        }
    }

    fn push(&mut self, s: &Sample) {
        let index = self.offered;
        self.offered += 1;
        if self.cap == 0 || !index.is_multiple_of(self.stride) {
            return;
        }
        if self.samples.len() == self.cap {
            // Keep every other one (the multiples of twice the stride).
            let mut i = 0;
            self.samples.retain(|_| {
                i += 1;
                (i - 1) % 2 == 0
            });
            self.stride *= 2;
            if !index.is_multiple_of(self.stride) {
                return;
            }
        }
        self.samples.push(s.clone());
    }
}
