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
//!
//! Here: the outcomes and results, [`fly`], [`sweep`] and the statistics. The settings are in
//! `settings.rs`, the draws in `draws.rs`, the ablation and single-factor scenarios in
//! `ablation.rs`, the jobs and bisections in `jobs.rs`, sharding and merging in `shard.rs`,
//! the CSV and Markdown reports in `report.rs`, the survival curve against the rotors'
//! torque authority in `survival.rs`.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::run::{self, ControllerKind, SimError};
use crate::scenario::Scenario;

mod ablation;
mod draws;
mod jobs;
mod report;
mod settings;
mod shard;
mod survival;
pub use ablation::{ABLATION_FACTORS, AblationRun, single_factor_scenarios};
pub use draws::{DrawRanges, Perturbation, PulsePerturbation};
pub(crate) use jobs::{Job, bisect, fly_job, job, job_count, searches};
pub use report::{flight_count, grid_csv, runs_csv, summary_file, summary_markdown, sweep_command};
use settings::setting;
pub use settings::{
    INNER_RATES, MAX_BISECTION_STEPS, MAX_GRID_POINTS, MAX_RUNS, MAX_SCALE, SettingError,
    SweepSettings,
};
pub use shard::{PARTIAL_FORMAT, Shard, SweepPartial, merge, sweep_shard};
pub use survival::{
    AuthorityCrossing, SURVIVAL_BIN, SurvivalBin, authority_crossings, channel_name, survival_bins,
    survival_markdown, torque_authority,
};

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
