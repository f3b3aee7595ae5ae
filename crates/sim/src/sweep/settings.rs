//! What a sweep runs, [`SweepSettings`], with the limits its values are checked against
//! ([`SweepSettings::validate`]) and the error a bad value gives, [`SettingError`].

use std::fmt;

use serde::{Deserialize, Serialize};

use super::DrawRanges;

/// Inner-loop rates a Monte Carlo run may use, Hz (each divides the 50 Hz outer rate and
/// is a whole number of 1 ms plant steps).
pub const INNER_RATES: [f64; 4] = [1000.0, 500.0, 250.0, 100.0];

/// Most Monte Carlo draws of one sweep (over all its shards).
pub const MAX_RUNS: usize = 10_000_000;
/// Largest disturbance scale of the draws, the grid and the bisection (× Table II).
pub const MAX_SCALE: f64 = 100.0;
/// Most points of one half of the scale grid.
pub const MAX_GRID_POINTS: usize = 10_001;
/// Most bisection steps.
pub const MAX_BISECTION_STEPS: usize = 52;

/// A sweep setting that cannot be used: the setting (as the command line names it) and
/// why.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct SettingError {
    /// The command-line option, e.g. `--grid-step`.
    pub option: &'static str,
    /// What is wrong with its value.
    pub reason: String,
}

impl fmt::Display for SettingError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.option, self.reason)
    }
}

impl std::error::Error for SettingError {}

pub(super) fn setting(option: &'static str, reason: String) -> SettingError {
    SettingError { option, reason }
}

/// What a sweep runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SweepSettings {
    /// Monte Carlo parameter sets (each flown by both controllers). Default 200.
    pub runs: usize,
    /// Seed of the parameter draws. Default 1.
    pub seed: u64,
    /// Largest disturbance scale of the Monte Carlo draws and of the grid (× Table II).
    /// Default 3.
    pub max_scale: f64,
    /// Step of the scale grid. Default 0.25.
    pub grid_step: f64,
    /// Upper end of the bisection for the largest survivable scale. Default 12.
    pub bisection_max: f64,
    /// Bisection steps (the limit is known to `bisection_max / 2^(steps - 1)`). Default 10.
    pub bisection_steps: usize,
    /// The ranges of the draws other than the scale. Default: [`DrawRanges::default`].
    pub ranges: DrawRanges,
    /// Also fly every draw once more per [`ABLATION_FACTORS`](super::ABLATION_FACTORS)
    /// entry, with that factor set back to the base scenario's value (× 9 the Monte Carlo
    /// flights). Default `false`.
    #[serde(default)]
    pub ablation: bool,
}

impl SweepSettings {
    /// Width of the interval the bisection ends on, `bisection_max / 2^(steps − 1)`: the
    /// limit lies between the reported "in control" and "lost" scales, this far apart.
    pub fn bisection_resolution(&self) -> f64 {
        let halvings = i32::try_from(self.bisection_steps.saturating_sub(1)).unwrap_or(i32::MAX);
        self.bisection_max / 2f64.powi(halvings)
    }

    /// Points of one half of the scale grid, `0, step, …, max_scale`.
    pub fn grid_points(&self) -> usize {
        let n = (self.max_scale / self.grid_step).round();
        if n.is_finite() && n >= 0.0 && n < MAX_GRID_POINTS as f64 {
            n as usize + 1
        } else {
            MAX_GRID_POINTS
        }
    }

    /// Checks every setting; the error names the command-line option.
    ///
    /// # Errors
    /// The first setting out of its range, with the reason.
    pub fn validate(&self) -> Result<(), SettingError> {
        if self.runs > MAX_RUNS {
            return Err(setting(
                "--runs",
                format!(
                    "at most {MAX_RUNS} draws in one sweep (split it with --shard), got {}",
                    self.runs
                ),
            ));
        }
        let scale = |option, v: f64| {
            if v.is_finite() && v > 0.0 && v <= MAX_SCALE {
                Ok(())
            } else {
                Err(setting(
                    option,
                    format!("must be a number in (0, {MAX_SCALE}] (× Table II), got {v}"),
                ))
            }
        };
        scale("--max-scale", self.max_scale)?;
        scale("--bisection-max", self.bisection_max)?;
        if !(self.grid_step.is_finite() && self.grid_step > 0.0) {
            return Err(setting(
                "--grid-step",
                format!("must be a number > 0, got {}", self.grid_step),
            ));
        }
        let points = (self.max_scale / self.grid_step).round() + 1.0;
        if points > MAX_GRID_POINTS as f64 {
            return Err(setting(
                "--grid-step",
                format!(
                    "{} up to --max-scale {} is {points:.3e} grid points; at most \
                     {MAX_GRID_POINTS}",
                    self.grid_step, self.max_scale
                ),
            ));
        }
        if self.bisection_steps == 0 || self.bisection_steps > MAX_BISECTION_STEPS {
            return Err(setting(
                "--bisection-steps",
                format!(
                    "must be in 1..={MAX_BISECTION_STEPS}, got {}",
                    self.bisection_steps
                ),
            ));
        }
        let r = &self.ranges;
        let [lo, hi] = r.motor_time_constant;
        if !(lo.is_finite() && hi.is_finite() && lo > 0.0 && hi > lo && hi <= 1.0) {
            return Err(setting(
                "--motor-lag",
                format!("need 0 < LO < HI ≤ 1 s (a zero lag: use a small LO), got {lo},{hi}"),
            ));
        }
        if !(r.max_pulse_duration.is_finite()
            && r.max_pulse_duration > 0.5
            && r.max_pulse_duration <= 100.0)
        {
            return Err(setting(
                "--max-pulse-duration",
                format!("must be in (0.5, 100] s, got {}", r.max_pulse_duration),
            ));
        }
        if !(r.max_onset_shift.is_finite()
            && r.max_onset_shift >= 0.0
            && r.max_onset_shift <= 1000.0)
        {
            return Err(setting(
                "--max-onset-shift",
                format!("must be in [0, 1000] s, got {}", r.max_onset_shift),
            ));
        }
        if r.max_latency_ms > 1000 {
            return Err(setting(
                "--max-latency-ms",
                format!("at most 1000 ms, got {}", r.max_latency_ms),
            ));
        }
        if let Some(rate) = r.inner_rate
            && !INNER_RATES.contains(&rate)
        {
            return Err(setting(
                "--inner-rate",
                format!(
                    "must be one of {INNER_RATES:?} Hz (whole plant steps per tick), got {rate}"
                ),
            ));
        }
        Ok(())
    }
}

impl Default for SweepSettings {
    fn default() -> Self {
        Self {
            runs: 200,
            seed: 1,
            max_scale: 3.0,
            grid_step: 0.25,
            bisection_max: 12.0,
            bisection_steps: 10,
            ranges: DrawRanges::default(),
            ablation: false,
        }
    }
}
