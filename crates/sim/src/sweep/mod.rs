//! Monte Carlo robustness sweeps over the scenario of [`run::run`]: disturbance scale and
//! sign, pulse onset and duration, controller/plant mass and inertia mismatch, sensor noise
//! and latency, motor lag and rotor limits, and the inner-loop rate.
//!
//! A sweep has three parts, all seeded and reproducible (a run's parameters depend only on
//! the sweep seed and the run's index, never on scheduling):
//!
//! 1. **Monte Carlo**: `runs` parameter sets drawn by [`Perturbation::sample`], each flown
//!    by MPC–SMC and MPC–ASMC (paired: the same draw for both).
//! 2. **Scale grid**: the base scenario with every Table II amplitude multiplied by
//!    `0, step, …, max_scale`, nothing else changed; once with the ideal actuator and once
//!    with the rotor model on (where the rotors start to saturate).
//! 3. **Limits**: per controller, the largest scale (base scenario otherwise) that still
//!    stays in control, found by bisection up to `bisection_max`.
//!
//! Success is [`RunSummary::in_control`](crate::run::RunSummary::in_control): the position
//! error stayed under 1 m and the tilt under 60° for the whole run.

use std::fmt;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use crate::run::{self, ControllerKind, SimError};
use crate::scenario::Scenario;

mod report;
mod shard;
pub use report::{flight_count, grid_csv, runs_csv, summary_file, summary_markdown, sweep_command};
pub use shard::{PARTIAL_FORMAT, Shard, SweepPartial, merge, sweep_shard};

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

fn setting(option: &'static str, reason: String) -> SettingError {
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
    /// Also fly every draw once more per [`ABLATION_FACTORS`] entry, with that factor set
    /// back to the base scenario's value (× 9 the Monte Carlo flights). Default `false`.
    #[serde(default)]
    pub ablation: bool,
}

/// The ranges the Monte Carlo draws take their parameters from (the disturbance scale is
/// [`SweepSettings::max_scale`]). The defaults are the sweep's historical ranges; a draw
/// consumes its random stream the same way whatever the ranges, so a draw's index keeps
/// its other parameters when one range changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrawRanges {
    /// Largest measurement latency, whole ms (drawn uniformly in 0..=max). Default 30.
    pub max_latency_ms: u32,
    /// Motor time constant range, s, `[lo, hi)`. Default [0.005, 0.05).
    pub motor_time_constant: [f64; 2],
    /// Longest pulse duration, s (drawn in [0.5, max)). Default 3.
    pub max_pulse_duration: f64,
    /// Largest shift of a pulse's onset, s (drawn in [−max, max)). Default 5.
    pub max_onset_shift: f64,
    /// The rotor model is on in every draw (`false`: in three draws of four). Default
    /// `false`.
    pub rotor_model_always: bool,
    /// Fly every draw at this inner rate, Hz (`None`: one of [`INNER_RATES`]). Default
    /// `None`.
    pub inner_rate: Option<f64>,
}

impl Default for DrawRanges {
    fn default() -> Self {
        Self {
            max_latency_ms: 30,
            motor_time_constant: [0.005, 0.05],
            max_pulse_duration: 3.0,
            max_onset_shift: 5.0,
            rotor_model_always: false,
            inner_rate: None,
        }
    }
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

/// One pulse's changes: sign, onset shift and duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PulsePerturbation {
    /// +1 or −1, multiplies the amplitude.
    pub sign: f64,
    /// Added to the onset, s.
    pub onset_shift: f64,
    /// Pulse duration T_d, s (Table II: 1.5 s).
    pub duration: f64,
}

/// One Monte Carlo draw: how the base scenario is changed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    /// Run index in the sweep.
    pub index: usize,
    /// Every disturbance amplitude is multiplied by this (and by its pulse's sign).
    pub scale: f64,
    /// Per pulse of the base scenario, in order.
    pub pulses: Vec<PulsePerturbation>,
    /// Plant mass / controller mass.
    pub mass_scale: f64,
    /// Plant inertia / controller inertia, per axis.
    pub inertia_scale: [f64; 3],
    /// Sensor-noise standard deviations as a multiple of the scenario's (0: no noise).
    pub noise_level: f64,
    /// Measurement latency, s.
    pub latency: f64,
    /// Whether the rotor model (limits and motor lag) is on.
    pub actuator: bool,
    /// Motor time constant, s.
    pub motor_time_constant: f64,
    /// Upper rotor-thrust limit, N.
    pub rotor_thrust_max: f64,
    /// Inner-loop rate, Hz.
    pub inner_rate: f64,
}

/// Uniform in [lo, hi).
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

impl Perturbation {
    /// The unperturbed base scenario at disturbance `scale` (for the grid and the limits).
    pub fn nominal(base: &Scenario, scale: f64, actuator: bool) -> Self {
        Self {
            index: 0,
            scale,
            pulses: base
                .disturbances
                .iter()
                .map(|d| PulsePerturbation {
                    sign: 1.0,
                    onset_shift: 0.0,
                    duration: d.duration,
                })
                .collect(),
            mass_scale: base.plant.mass_scale,
            inertia_scale: base.plant.inertia_scale,
            noise_level: if base.sensor_noise.enabled { 1.0 } else { 0.0 },
            latency: base.sensor_noise.latency,
            actuator: actuator || base.actuator.enabled,
            motor_time_constant: base.actuator.motor_time_constant,
            rotor_thrust_max: base.actuator.rotor_thrust_max,
            inner_rate: base.rates.inner_rate,
        }
    }

    /// Draw `index` of a sweep seeded with `seed`, with the default [`DrawRanges`]: scale
    /// U[0, max_scale); each pulse's sign ±1, onset shift U[−5, 5) s, duration U[0.5, 3) s;
    /// mass and each inertia ×U[0.7, 1.3); noise ×U[0, 2); latency 0–30 ms in whole ms;
    /// rotor model on in three draws of four, with motor lag U[5, 50) ms and rotor limit
    /// U[6, 9) N; inner rate one of [`INNER_RATES`].
    pub fn sample(base: &Scenario, seed: u64, index: usize, max_scale: f64) -> Self {
        Self::sample_in(base, seed, index, max_scale, &DrawRanges::default())
    }

    /// As [`Perturbation::sample`] with the ranges `ranges`.
    pub fn sample_in(
        base: &Scenario,
        seed: u64,
        index: usize,
        max_scale: f64,
        ranges: &DrawRanges,
    ) -> Self {
        // One stream per run: the draw does not depend on the order runs are executed in.
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let scale = uniform(&mut rng, 0.0, max_scale);
        let pulses = base
            .disturbances
            .iter()
            .map(|_| PulsePerturbation {
                sign: if rng.next_u32() & 1 == 0 { 1.0 } else { -1.0 },
                onset_shift: uniform(&mut rng, -ranges.max_onset_shift, ranges.max_onset_shift),
                duration: uniform(&mut rng, 0.5, ranges.max_pulse_duration),
            })
            .collect();
        let mass_scale = uniform(&mut rng, 0.7, 1.3);
        let inertia_scale = [
            uniform(&mut rng, 0.7, 1.3),
            uniform(&mut rng, 0.7, 1.3),
            uniform(&mut rng, 0.7, 1.3),
        ];
        let noise_level = uniform(&mut rng, 0.0, 2.0);
        let latency = f64::from(rng.next_u32() % (ranges.max_latency_ms + 1)) * 1e-3;
        let actuator = rng.next_u32() % 4 != 0 || ranges.rotor_model_always;
        let [lag_lo, lag_hi] = ranges.motor_time_constant;
        let motor_time_constant = uniform(&mut rng, lag_lo, lag_hi);
        let rotor_thrust_max = uniform(&mut rng, 6.0, 9.0);
        let drawn_rate = INNER_RATES[(rng.next_u32() % INNER_RATES.len() as u32) as usize];
        let inner_rate = ranges.inner_rate.unwrap_or(drawn_rate);
        Self {
            index,
            scale,
            pulses,
            mass_scale,
            inertia_scale,
            noise_level,
            latency,
            actuator,
            motor_time_constant,
            rotor_thrust_max,
            inner_rate,
        }
    }

    /// This draw with factor `factor` of [`ABLATION_FACTORS`] set back to the base
    /// scenario's value (disturbances at Table II scale 1 with their signs).
    pub fn without(&self, base: &Scenario, factor: usize) -> Self {
        let nominal = Self::nominal(base, 1.0, false);
        let mut p = self.clone();
        match factor {
            0 => {
                p.scale = 1.0;
                for q in &mut p.pulses {
                    q.sign = 1.0;
                }
            }
            1 => {
                for (q, n) in p.pulses.iter_mut().zip(&nominal.pulses) {
                    q.onset_shift = n.onset_shift;
                    q.duration = n.duration;
                }
            }
            2 => p.mass_scale = nominal.mass_scale,
            3 => p.inertia_scale = nominal.inertia_scale,
            4 => p.noise_level = nominal.noise_level,
            5 => p.latency = nominal.latency,
            6 => {
                p.actuator = nominal.actuator;
                p.motor_time_constant = nominal.motor_time_constant;
                p.rotor_thrust_max = nominal.rotor_thrust_max;
            }
            _ => p.inner_rate = nominal.inner_rate,
        }
        p
    }

    /// The base scenario with this perturbation applied. The run's noise seed is the
    /// base seed plus the run index.
    pub fn apply(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.seed = base.seed.wrapping_add(self.index as u64);
        for (d, p) in s.disturbances.iter_mut().zip(&self.pulses) {
            d.amplitude *= self.scale * p.sign;
            d.onset = (d.onset + p.onset_shift).max(0.0);
            d.duration = p.duration;
        }
        s.plant.mass_scale = self.mass_scale;
        s.plant.inertia_scale = self.inertia_scale;
        let n = &mut s.sensor_noise;
        n.enabled = self.noise_level > 0.0;
        if n.enabled {
            n.position_std *= self.noise_level;
            n.velocity_std *= self.noise_level;
            n.attitude_std_deg *= self.noise_level;
            n.rate_std_deg *= self.noise_level;
        }
        n.latency = self.latency;
        s.actuator.enabled = self.actuator;
        s.actuator.motor_time_constant = self.motor_time_constant;
        s.actuator.rotor_thrust_max = self.rotor_thrust_max;
        s.rates.inner_rate = self.inner_rate;
        s
    }
}

/// The outcome of one run, flat for the CSV.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Outcome {
    /// Inner-loop law.
    pub controller: ControllerKind,
    /// The run reached its duration.
    pub completed: bool,
    /// Position error < 1 m and tilt < 60° at every plant step (and completed).
    pub in_control: bool,
    /// RMSE_p, eq. (35), m (over the logged samples).
    #[serde(with = "crate::json_float")]
    pub position_rmse: f64,
    /// MAE_p, eq. (35), m (over the logged samples).
    #[serde(with = "crate::json_float")]
    pub position_mae: f64,
    /// Largest e_p over every plant step of the metric window, m.
    #[serde(with = "crate::json_float")]
    pub position_max: f64,
    /// RMSE_φθ, eq. (36), deg.
    #[serde(with = "crate::json_float")]
    pub roll_pitch_rmse_deg: f64,
    /// Largest tilt over every plant step, deg.
    #[serde(with = "crate::json_float")]
    pub max_tilt_deg: f64,
    /// Plant steps with a rotor at a thrust limit.
    pub saturated_steps: u64,
    /// Inner ticks with a reported fault.
    pub fault_ticks: u64,
    /// Largest QP iteration count.
    pub max_qp_iterations: u32,
}

/// Flies `scenario` with `controller`; a run that cannot start is an error, a run that
/// diverges is an outcome with `in_control == false`.
pub fn fly(scenario: &Scenario, controller: ControllerKind) -> Result<Outcome, SimError> {
    // Nothing logged is kept: the outcome is the metrics and the summary.
    let result = run::run_streaming(scenario, controller, &mut |_| Ok(()), 0)?;
    let (m, s) = (&result.metrics, &result.summary);
    Ok(Outcome {
        controller,
        completed: s.completed,
        in_control: s.in_control,
        position_rmse: m.position_rmse,
        position_mae: m.position_mae,
        position_max: m.position_max_all_steps,
        roll_pitch_rmse_deg: m.roll_pitch_rmse_deg,
        max_tilt_deg: s.max_tilt_deg,
        saturated_steps: s.saturated_steps,
        fault_ticks: s.fault_ticks,
        max_qp_iterations: s.max_qp_iterations,
    })
}

/// One Monte Carlo draw flown by both controllers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedRun {
    /// The draw.
    pub perturbation: Perturbation,
    /// MPC–SMC, then MPC–ASMC.
    pub outcomes: [Outcome; 2],
}

/// A point of the scale grid.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GridPoint {
    /// Disturbance scale (× Table II).
    pub scale: f64,
    /// Rotor model on.
    pub actuator: bool,
    /// MPC–SMC, then MPC–ASMC.
    pub outcomes: [Outcome; 2],
}

/// The largest scale a controller survives with the base scenario otherwise unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Limit {
    /// Inner-loop law.
    pub controller: ControllerKind,
    /// Rotor model on.
    pub actuator: bool,
    /// Largest scale found in control (bisection lower end).
    pub survives: f64,
    /// Smallest scale found out of control (bisection upper end); `None` when even
    /// `bisection_max` stays in control.
    pub fails: Option<f64>,
}

/// Everything a sweep produced.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SweepResult {
    /// Monte Carlo runs, by index.
    pub runs: Vec<PairedRun>,
    /// Scale grid, ideal actuator then rotor model.
    pub grid: Vec<GridPoint>,
    /// Bisection limits.
    pub limits: Vec<Limit>,
    /// One factor at a time at Table II scale 1: label and both outcomes.
    pub single_factors: Vec<(String, [Outcome; 2])>,
    /// With [`SweepSettings::ablation`]: every draw with one factor removed, by draw, then
    /// factor.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ablation: Vec<AblationRun>,
}

/// The factors of a draw that an ablation removes one at a time (sets back to the base
/// scenario's value).
pub const ABLATION_FACTORS: [&str; 8] = [
    "disturbance scale and signs",
    "pulse onsets and durations",
    "plant mass mismatch",
    "plant inertia mismatch",
    "sensor noise",
    "latency",
    "rotor model",
    "inner rate",
];

/// A draw flown with one factor removed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AblationRun {
    /// Index of the draw.
    pub index: usize,
    /// Index in [`ABLATION_FACTORS`] of the factor removed.
    pub factor: usize,
    /// MPC–SMC, then MPC–ASMC.
    pub outcomes: [Outcome; 2],
}

/// The base scenario at Table II scale 1 with one factor set to an extreme of the
/// Monte Carlo ranges (everything else nominal), labelled.
pub fn single_factor_scenarios(base: &Scenario) -> Vec<(String, Scenario)> {
    let mut out = vec![("none (base scenario)".to_string(), base.clone())];
    let mut push = |label: String, edit: &dyn Fn(&mut Scenario)| {
        let mut s = base.clone();
        edit(&mut s);
        out.push((label, s));
    };
    for m in [0.7, 1.3] {
        push(format!("plant mass × {m}"), &|s| s.plant.mass_scale = m);
    }
    for j in [0.7, 1.3] {
        push(format!("plant inertia × {j}"), &|s| {
            s.plant.inertia_scale = [j; 3]
        });
    }
    for n in [1.0, 2.0] {
        push(format!("sensor noise × {n}"), &|s| {
            let c = &mut s.sensor_noise;
            c.enabled = true;
            c.position_std *= n;
            c.velocity_std *= n;
            c.attitude_std_deg *= n;
            c.rate_std_deg *= n;
        });
    }
    for l in [0.01, 0.02, 0.03] {
        push(format!("latency {:.0} ms", l * 1e3), &|s| {
            s.sensor_noise.latency = l
        });
    }
    for tau in [0.005, 0.03, 0.05] {
        push(
            format!("rotor model, motor lag {:.0} ms", tau * 1e3),
            &|s| {
                s.actuator.enabled = true;
                s.actuator.motor_time_constant = tau;
            },
        );
    }
    push("rotor model, rotor limit 6 N".to_string(), &|s| {
        s.actuator.enabled = true;
        s.actuator.rotor_thrust_max = 6.0;
    });
    push(
        "rotor model (30 ms) and sensor noise × 1".to_string(),
        &|s| {
            s.actuator.enabled = true;
            s.sensor_noise.enabled = true;
        },
    );
    push(
        "rotor model (5 ms) and sensor noise × 1".to_string(),
        &|s| {
            s.actuator.enabled = true;
            s.actuator.motor_time_constant = 0.005;
            s.sensor_noise.enabled = true;
        },
    );
    for hz in [250.0, 100.0] {
        push(format!("inner rate {hz:.0} Hz"), &|s| {
            s.rates.inner_rate = hz
        });
    }
    out
}

/// A unit of work: what the pool executes. Job `j` of a sweep is the `j`-th Monte Carlo
/// draw for `j < runs`, then the grid points (ideal actuator, then the rotor model), then
/// the single-factor scenarios.
#[derive(Debug, Clone)]
pub(crate) enum Job {
    MonteCarlo(Perturbation),
    Grid(f64, bool),
    Single(String, Box<Scenario>),
    /// Draw `.1`, factor `.2` removed: `.0` is the changed draw.
    Ablation(Perturbation, usize, usize),
}

/// Jobs of a sweep, in order (with [`SweepSettings::ablation`], the ablation runs last).
pub(crate) fn job_count(base: &Scenario, settings: &SweepSettings) -> usize {
    let ablation = if settings.ablation {
        settings.runs * ABLATION_FACTORS.len()
    } else {
        0
    };
    settings.runs + 2 * settings.grid_points() + single_factor_scenarios(base).len() + ablation
}

/// Job `index` of the sweep (see [`Job`]).
pub(crate) fn job(
    base: &Scenario,
    settings: &SweepSettings,
    singles: &[(String, Scenario)],
    index: usize,
) -> Job {
    let grid = settings.grid_points();
    if index < settings.runs {
        Job::MonteCarlo(Perturbation::sample_in(
            base,
            settings.seed,
            index,
            settings.max_scale,
            &settings.ranges,
        ))
    } else if index < settings.runs + 2 * grid {
        let k = index - settings.runs;
        Job::Grid((k % grid) as f64 * settings.grid_step, k >= grid)
    } else if index < settings.runs + 2 * grid + singles.len() {
        let (label, scenario) = &singles[index - settings.runs - 2 * grid];
        Job::Single(label.clone(), Box::new(scenario.clone()))
    } else {
        let k = index - settings.runs - 2 * grid - singles.len();
        let (draw, factor) = (k / ABLATION_FACTORS.len(), k % ABLATION_FACTORS.len());
        let p = Perturbation::sample_in(
            base,
            settings.seed,
            draw,
            settings.max_scale,
            &settings.ranges,
        );
        Job::Ablation(p.without(base, factor), draw, factor)
    }
}

/// Both controllers on `job`.
pub(crate) fn fly_job(
    base: &Scenario,
    job: &Job,
    tick: &(dyn Fn() + Sync),
) -> Result<[Outcome; 2], SimError> {
    let scenario = match job {
        Job::MonteCarlo(p) | Job::Ablation(p, _, _) => p.apply(base),
        Job::Grid(scale, actuator) => Perturbation::nominal(base, *scale, *actuator).apply(base),
        Job::Single(_, scenario) => (**scenario).clone(),
    };
    let smc = fly(&scenario, ControllerKind::Smc)?;
    tick();
    let asmc = fly(&scenario, ControllerKind::Asmc)?;
    tick();
    Ok([smc, asmc])
}

/// The bisection searches of a sweep, in order: (controller, rotor model).
pub(crate) fn searches() -> Vec<(ControllerKind, bool)> {
    [false, true]
        .into_iter()
        .flat_map(|a| ControllerKind::BOTH.map(|c| (c, a)))
        .collect()
}

/// One bisection for the largest survivable scale.
pub(crate) fn bisect(
    base: &Scenario,
    settings: &SweepSettings,
    controller: ControllerKind,
    actuator: bool,
    tick: &(dyn Fn() + Sync),
) -> Result<Limit, SimError> {
    let mut lo = 0.0;
    let mut hi = settings.bisection_max;
    let at = |scale: f64| -> Result<bool, SimError> {
        let s = Perturbation::nominal(base, scale, actuator).apply(base);
        let out = fly(&s, controller)?;
        tick();
        Ok(out.in_control)
    };
    if at(hi)? {
        // Survives the top of the range: no failure found.
        for _ in 1..settings.bisection_steps {
            tick();
        }
        return Ok(Limit {
            controller,
            actuator,
            survives: hi,
            fails: None,
        });
    }
    let mut fails = Some(hi);
    for _ in 1..settings.bisection_steps {
        let mid = 0.5 * (lo + hi);
        if at(mid)? {
            lo = mid;
        } else {
            hi = mid;
            fails = Some(mid);
        }
    }
    Ok(Limit {
        controller,
        actuator,
        survives: lo,
        fails,
    })
}

/// Why a sweep could not run.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum SweepError {
    /// A sweep setting is out of range.
    Setting(SettingError),
    /// The base scenario or a run failed.
    Sim(SimError),
}

impl fmt::Display for SweepError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Setting(e) => write!(f, "{e}"),
            Self::Sim(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SweepError {}

impl From<SimError> for SweepError {
    fn from(e: SimError) -> Self {
        Self::Sim(e)
    }
}

impl From<SettingError> for SweepError {
    fn from(e: SettingError) -> Self {
        Self::Setting(e)
    }
}

/// Runs the Monte Carlo draws, the grid and the single factors in parallel (rayon), then
/// the bisections (two controllers × two actuator models, in parallel). `progress` is
/// called once per finished flight with (done, total). The same as [`sweep_shard`] over
/// [`Shard::WHOLE`], merged.
///
/// # Errors
/// A setting out of range, an invalid base scenario, or a run that cannot start.
pub fn sweep(
    base: &Scenario,
    settings: &SweepSettings,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<SweepResult, SweepError> {
    let partial = sweep_shard(base, settings, Shard::WHOLE, None, progress)?;
    merge(&[partial])
        .map(|(_, _, result)| result)
        .map_err(|e| SweepError::Sim(SimError::Internal(e.to_string())))
}

/// Summary statistics of a sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Distribution {
    /// Smallest value.
    pub min: f64,
    /// 5th percentile.
    pub p5: f64,
    /// Median.
    pub median: f64,
    /// 95th percentile.
    pub p95: f64,
    /// Largest value.
    pub max: f64,
    /// Mean.
    pub mean: f64,
}

impl Distribution {
    /// Of the finite values of `values` (`None` when there are none). Percentiles by the
    /// nearest-rank method.
    pub fn of(values: impl Iterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            return None;
        }
        v.sort_by(f64::total_cmp);
        let rank = |p: f64| -> f64 {
            let i = ((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
            v[i]
        };
        Some(Self {
            min: v[0],
            p5: rank(0.05),
            median: rank(0.5),
            p95: rank(0.95),
            max: v[v.len() - 1],
            mean: v.iter().sum::<f64>() / v.len() as f64,
        })
    }
}

/// Index of a controller in [`PairedRun::outcomes`] and [`GridPoint::outcomes`].
pub fn slot(controller: ControllerKind) -> usize {
    match controller {
        ControllerKind::Smc => 0,
        ControllerKind::Asmc => 1,
    }
}

/// Largest scale below which every Monte Carlo run of `controller` stayed in control: the
/// smallest scale of a failed run (`None`: no run failed).
pub fn first_failure_scale(result: &SweepResult, controller: ControllerKind) -> Option<f64> {
    result
        .runs
        .iter()
        .filter(|r| !r.outcomes[slot(controller)].in_control)
        .map(|r| r.perturbation.scale)
        .min_by(f64::total_cmp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_reproducible_and_in_range() {
        let base = Scenario::paper().unwrap();
        for i in 0..50 {
            let a = Perturbation::sample(&base, 7, i, 3.0);
            assert_eq!(a, Perturbation::sample(&base, 7, i, 3.0));
            assert!((0.0..3.0).contains(&a.scale));
            assert!((0.7..1.3).contains(&a.mass_scale));
            assert!(a.inertia_scale.iter().all(|s| (0.7..1.3).contains(s)));
            assert!((0.0..=0.030_000_1).contains(&a.latency));
            assert!(INNER_RATES.contains(&a.inner_rate));
            assert_eq!(a.pulses.len(), base.disturbances.len());
            for p in &a.pulses {
                assert!(p.sign == 1.0 || p.sign == -1.0);
                assert!((-5.0..5.0).contains(&p.onset_shift));
                assert!((0.5..3.0).contains(&p.duration));
            }
            a.apply(&base).validate().unwrap();
        }
        assert_ne!(
            Perturbation::sample(&base, 7, 0, 3.0),
            Perturbation::sample(&base, 8, 0, 3.0)
        );
    }

    #[test]
    fn draw_ranges_bound_the_draws_and_keep_the_other_parameters() {
        let base = Scenario::paper().unwrap();
        let ranges = DrawRanges {
            max_latency_ms: 20,
            motor_time_constant: [0.001, 0.04],
            max_pulse_duration: 5.0,
            max_onset_shift: 2.0,
            rotor_model_always: true,
            inner_rate: Some(1000.0),
        };
        for i in 0..50 {
            let wide = Perturbation::sample(&base, 7, i, 1.5);
            let d = Perturbation::sample_in(&base, 7, i, 1.5, &ranges);
            assert!((0.0..=0.020_000_1).contains(&d.latency));
            assert!((0.001..0.04).contains(&d.motor_time_constant));
            assert!(d.actuator);
            assert_eq!(d.inner_rate, 1000.0);
            for p in &d.pulses {
                assert!((-2.0..2.0).contains(&p.onset_shift));
                assert!((0.5..5.0).contains(&p.duration));
            }
            // The same stream: the parameters whose range did not change are the same.
            assert_eq!(d.scale, wide.scale);
            assert_eq!(d.mass_scale, wide.mass_scale);
            assert_eq!(d.inertia_scale, wide.inertia_scale);
            assert_eq!(d.noise_level, wide.noise_level);
            assert_eq!(d.rotor_thrust_max, wide.rotor_thrust_max);
            d.apply(&base).validate().unwrap();
        }
        assert_eq!(
            Perturbation::sample_in(&base, 7, 3, 3.0, &DrawRanges::default()),
            Perturbation::sample(&base, 7, 3, 3.0)
        );
    }

    #[test]
    fn an_ablation_removes_exactly_one_factor() {
        let base = Scenario::paper().unwrap();
        let nominal = Perturbation::nominal(&base, 1.0, false);
        let p = Perturbation::sample(&base, 7, 3, 3.0);
        let mut all = p.clone();
        for f in 0..ABLATION_FACTORS.len() {
            let q = p.without(&base, f);
            assert_ne!(q, p, "factor {f} was already nominal");
            all = all.without(&base, f);
            // Removing one factor twice is removing it once.
            assert_eq!(q.without(&base, f), q);
        }
        // Every factor removed: the base scenario itself (Table II scale 1).
        assert_eq!(
            all.apply(&base).disturbances,
            nominal.apply(&base).disturbances
        );
        let mut b = all.apply(&base);
        b.seed = base.seed;
        assert_eq!(b, base);
    }

    #[test]
    fn nominal_perturbation_scales_only_the_amplitudes() {
        let base = Scenario::paper().unwrap();
        let same = Perturbation::nominal(&base, 1.0, false).apply(&base);
        assert_eq!(same, base);
        let doubled = Perturbation::nominal(&base, 2.0, false).apply(&base);
        for (d, b) in doubled.disturbances.iter().zip(&base.disturbances) {
            assert_eq!(d.amplitude, 2.0 * b.amplitude);
            assert_eq!((d.onset, d.duration), (b.onset, b.duration));
        }
        let with_rotors = Perturbation::nominal(&base, 0.0, true).apply(&base);
        assert!(with_rotors.actuator.enabled);
        assert!(with_rotors.disturbances.iter().all(|d| d.amplitude == 0.0));
    }

    #[test]
    fn latency_reaches_the_controller() {
        use crate::scenario::{Channel, DisturbancePulse};
        // 3 s of hover with one roll pulse. 10 ms of latency changes the flight a little;
        // 80 ms (four times the MPC period) makes the attitude loop lose the vehicle.
        let mut s = Scenario::paper().unwrap();
        s.duration = 3.0;
        s.disturbances = vec![DisturbancePulse {
            channel: Channel::Roll,
            onset: 0.5,
            duration: 1.0,
            amplitude: 1.3,
        }];
        let prompt = fly(&s, ControllerKind::Asmc).unwrap();
        s.sensor_noise.latency = 0.01;
        let late = fly(&s, ControllerKind::Asmc).unwrap();
        s.sensor_noise.latency = 0.08;
        let very_late = fly(&s, ControllerKind::Asmc).unwrap();
        assert!(prompt.in_control && late.in_control);
        assert_ne!(prompt.roll_pitch_rmse_deg, late.roll_pitch_rmse_deg);
        assert!(!very_late.in_control, "{very_late:?}");
    }

    #[test]
    fn percentiles_by_nearest_rank() {
        let d = Distribution::of((1..=100).map(f64::from)).unwrap();
        assert_eq!(
            (d.min, d.p5, d.median, d.p95, d.max),
            (1.0, 5.0, 50.0, 95.0, 100.0)
        );
        assert_eq!(d.mean, 50.5);
        assert!(Distribution::of([f64::NAN].into_iter()).is_none());
    }
}
