//! The tracking metrics of Section IV-D, eq. (34)–(36).
//!
//! Over the N_s samples inside the scenario's window:
//!
//! ```text
//! e_p(k)   = ‖p_k − p_{d,k}‖                                   (34)
//! RMSE_p   = sqrt( Σ e_p²(k) / N_s ),  MAE_p = Σ e_p(k) / N_s    (35)
//! max_p    = max_k e_p(k)
//! RMSE_φθ  = sqrt( RMSE_φ² + RMSE_θ² ),  RMSE_φ = sqrt( Σ (φ_k − φ_{d,k})² / N_s )   (36)
//! ```
//!
//! The attitude errors are wrapped to (−π, π] before squaring; RMSE_φθ is reported in deg.

use serde::{Deserialize, Serialize};

/// What the metrics need of one sample.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricSample {
    /// Time, s.
    pub time: f64,
    /// Measured (true) position p_k, m.
    pub position: [f64; 3],
    /// Desired position p_{d,k}, m.
    pub position_ref: [f64; 3],
    /// Roll and pitch [φ, θ], rad.
    pub roll_pitch: [f64; 2],
    /// Roll and pitch references [φ_d, θ_d], rad.
    pub roll_pitch_ref: [f64; 2],
}

/// The four metrics of Table III plus their per-axis parts.
///
/// Non-finite values are written to JSON as the strings `"NaN"`, `"inf"` and `"-inf"`
/// ([`crate::json_float`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Metrics {
    /// Window start, s.
    #[serde(with = "crate::json_float")]
    pub window_start: f64,
    /// Window end, s.
    #[serde(with = "crate::json_float")]
    pub window_end: f64,
    /// N_s, samples inside the window.
    pub samples: usize,
    /// RMSE_p, eq. (35), m.
    #[serde(with = "crate::json_float")]
    pub position_rmse: f64,
    /// MAE_p, eq. (35), m.
    #[serde(with = "crate::json_float")]
    pub position_mae: f64,
    /// Largest e_p(k) over the N_s logged samples, m (Table III).
    #[serde(with = "crate::json_float")]
    pub position_max: f64,
    /// Largest e_p over every plant step inside the window, m: what happens between logged
    /// samples included (NaN when not measured, e.g. by [`Metrics::compute`] alone).
    #[serde(with = "crate::json_float", default = "nan")]
    pub position_max_all_steps: f64,
    /// RMSE_φθ, eq. (36), deg.
    #[serde(with = "crate::json_float")]
    pub roll_pitch_rmse_deg: f64,
    /// RMSE_φ, deg.
    #[serde(with = "crate::json_float")]
    pub roll_rmse_deg: f64,
    /// RMSE_θ, deg.
    #[serde(with = "crate::json_float")]
    pub pitch_rmse_deg: f64,
}

fn nan() -> f64 {
    f64::NAN
}

/// [`Metrics`] taken one sample at a time, in constant memory: [`MetricsAccumulator::push`]
/// each logged sample, [`MetricsAccumulator::push_step_error`] the position error of every
/// plant step, then [`MetricsAccumulator::finish`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MetricsAccumulator {
    start: f64,
    end: f64,
    n: usize,
    sum_sq: f64,
    sum_abs: f64,
    max: f64,
    max_all_steps: Option<f64>,
    roll_sq: f64,
    pitch_sq: f64,
}

/// NaN-propagating maximum: a non-finite error makes the maximum NaN too.
pub(crate) fn nan_max(a: f64, b: f64) -> f64 {
    if a.is_nan() || b.is_nan() {
        f64::NAN
    } else {
        a.max(b)
    }
}

impl MetricsAccumulator {
    /// Over the window [start, end], s.
    pub fn new(start: f64, end: f64) -> Self {
        Self {
            start,
            end,
            n: 0,
            sum_sq: 0.0,
            sum_abs: 0.0,
            max: 0.0,
            max_all_steps: None,
            roll_sq: 0.0,
            pitch_sq: 0.0,
        }
    }

    fn inside(&self, time: f64) -> bool {
        time >= self.start && time <= self.end
    }

    /// Adds a logged sample (ignored outside the window).
    pub fn push(&mut self, s: &MetricSample) {
        if !self.inside(s.time) {
            return;
        }
        let e2: f64 = (0..3)
            .map(|i| (s.position[i] - s.position_ref[i]).powi(2))
            .sum();
        let e = e2.sqrt();
        self.n += 1;
        self.sum_sq += e2;
        self.sum_abs += e;
        self.max = nan_max(self.max, e);
        self.roll_sq += wrap_angle(s.roll_pitch[0] - s.roll_pitch_ref[0]).powi(2);
        self.pitch_sq += wrap_angle(s.roll_pitch[1] - s.roll_pitch_ref[1]).powi(2);
    }

    /// Adds the position error `error` (m) of a plant step at `time` (ignored outside the
    /// window) to [`Metrics::position_max_all_steps`].
    pub fn push_step_error(&mut self, time: f64, error: f64) {
        if self.inside(time) {
            self.max_all_steps = Some(nan_max(self.max_all_steps.unwrap_or(0.0), error));
        }
    }

    /// The metrics of what was pushed.
    pub fn finish(&self) -> Metrics {
        let n = self.n;
        let count = n as f64;
        let (rmse, mae, max) = if n == 0 {
            (f64::NAN, f64::NAN, f64::NAN)
        } else {
            ((self.sum_sq / count).sqrt(), self.sum_abs / count, self.max)
        };
        let roll = (self.roll_sq / count).sqrt().to_degrees();
        let pitch = (self.pitch_sq / count).sqrt().to_degrees();
        Metrics {
            window_start: self.start,
            window_end: self.end,
            samples: n,
            position_rmse: rmse,
            position_mae: mae,
            position_max: max,
            position_max_all_steps: self.max_all_steps.unwrap_or(f64::NAN),
            roll_pitch_rmse_deg: (roll * roll + pitch * pitch).sqrt(),
            roll_rmse_deg: roll,
            pitch_rmse_deg: pitch,
        }
    }
}

/// Wraps an angle to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = 2.0 * std::f64::consts::PI;
    let w = a - two_pi * (a / two_pi).round();
    if w <= -std::f64::consts::PI {
        w + two_pi
    } else {
        w
    }
}

impl Metrics {
    /// Metrics of the samples with `start ≤ time ≤ end`. With no sample inside the window
    /// every metric is NaN and `samples` is 0.
    pub fn compute<I>(samples: I, start: f64, end: f64) -> Self
    where
        I: IntoIterator<Item = MetricSample>,
    {
        let mut acc = MetricsAccumulator::new(start, end);
        for s in samples {
            acc.push(&s);
        }
        acc.finish()
    }
}

/// The values of Table III of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PaperMetrics {
    /// Position RMSE, m.
    pub position_rmse: f64,
    /// Position MAE, m.
    pub position_mae: f64,
    /// Maximum position error, m.
    pub position_max: f64,
    /// Roll–pitch attitude RMSE, deg.
    pub roll_pitch_rmse_deg: f64,
}

/// Table III, MPC–SMC column.
pub const PAPER_SMC: PaperMetrics = PaperMetrics {
    position_rmse: 0.336,
    position_mae: 0.204,
    position_max: 1.239,
    roll_pitch_rmse_deg: 9.33,
};

/// Table III, MPC–ASMC column.
pub const PAPER_ASMC: PaperMetrics = PaperMetrics {
    position_rmse: 0.114,
    position_mae: 0.080,
    position_max: 0.432,
    roll_pitch_rmse_deg: 4.47,
};

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(time: f64, err: [f64; 3], roll_err: f64, pitch_err: f64) -> MetricSample {
        MetricSample {
            time,
            position: [1.0 + err[0], 2.0 + err[1], 3.0 + err[2]],
            position_ref: [1.0, 2.0, 3.0],
            roll_pitch: [0.1 + roll_err, -0.2 + pitch_err],
            roll_pitch_ref: [0.1, -0.2],
        }
    }

    #[test]
    fn hand_computed_values() {
        // e_p = 5 (3-4-0 triangle), 0, 1 and 12 (outside the window).
        let data = [
            sample(0.0, [3.0, 4.0, 0.0], 0.0, 0.0),
            sample(1.0, [0.0, 0.0, 0.0], 0.0, 0.0),
            sample(2.0, [0.0, 0.0, -1.0], 0.0, 0.0),
            sample(3.0, [12.0, 0.0, 0.0], 0.0, 0.0),
        ];
        let m = Metrics::compute(data, 0.0, 2.0);
        assert_eq!(m.samples, 3);
        // RMSE = sqrt((25 + 0 + 1) / 3), MAE = 6 / 3, max = 5.
        assert!((m.position_rmse - (26.0_f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((m.position_mae - 2.0).abs() < 1e-12);
        assert_eq!(m.position_max, 5.0);
        assert_eq!(m.roll_pitch_rmse_deg, 0.0);
    }

    #[test]
    fn roll_pitch_rmse_combines_axes() {
        // Roll errors 3°, 3° → RMSE_φ = 3°; pitch errors 4°, −4° → RMSE_θ = 4°; total 5°.
        let d = 1.0_f64.to_radians();
        let data = [
            sample(0.0, [0.0; 3], 3.0 * d, 4.0 * d),
            sample(0.5, [0.0; 3], 3.0 * d, -4.0 * d),
        ];
        let m = Metrics::compute(data, 0.0, 1.0);
        assert!((m.roll_rmse_deg - 3.0).abs() < 1e-9);
        assert!((m.pitch_rmse_deg - 4.0).abs() < 1e-9);
        assert!((m.roll_pitch_rmse_deg - 5.0).abs() < 1e-9);
        assert_eq!(m.position_rmse, 0.0);
    }

    #[test]
    fn window_is_closed_interval() {
        let data = [
            sample(0.99, [1.0, 0.0, 0.0], 0.0, 0.0),
            sample(1.0, [2.0, 0.0, 0.0], 0.0, 0.0),
            sample(2.0, [2.0, 0.0, 0.0], 0.0, 0.0),
            sample(2.01, [1.0, 0.0, 0.0], 0.0, 0.0),
        ];
        let m = Metrics::compute(data, 1.0, 2.0);
        assert_eq!(m.samples, 2);
        assert_eq!(m.position_mae, 2.0);
    }

    #[test]
    fn empty_window_is_nan() {
        let m = Metrics::compute([sample(5.0, [1.0; 3], 0.0, 0.0)], 0.0, 1.0);
        assert_eq!(m.samples, 0);
        assert!(m.position_rmse.is_nan() && m.position_max.is_nan());
        assert!(m.roll_pitch_rmse_deg.is_nan());
    }

    #[test]
    fn non_finite_sample_poisons_metrics() {
        let data = [
            sample(0.0, [1.0, 0.0, 0.0], 0.0, 0.0),
            sample(0.1, [f64::NAN, 0.0, 0.0], 0.0, 0.0),
            sample(0.2, [1.0, 0.0, 0.0], 0.0, 0.0),
        ];
        let m = Metrics::compute(data, 0.0, 1.0);
        assert!(m.position_rmse.is_nan() && m.position_max.is_nan());
    }

    #[test]
    fn angle_wrap() {
        use std::f64::consts::PI;
        assert!((wrap_angle(2.0 * PI + 0.1) - 0.1).abs() < 1e-12);
        assert!((wrap_angle(-0.1 - 2.0 * PI) + 0.1).abs() < 1e-12);
        assert_eq!(wrap_angle(-PI), PI);
        // A reference at +179° and an attitude at −179° differ by 2°, not 358°.
        let e = wrap_angle((-179.0_f64).to_radians() - 179.0_f64.to_radians());
        assert!((e.to_degrees() - 2.0).abs() < 1e-9);
    }

    #[test]
    fn paper_improvements_as_stated() {
        // Section IV-D: 66.1 % RMSE, 65.1 % max error, 52.1 % roll-pitch RMSE.
        let pct = |s: f64, a: f64| 100.0 * (s - a) / s;
        assert!((pct(PAPER_SMC.position_rmse, PAPER_ASMC.position_rmse) - 66.1).abs() < 0.05);
        assert!((pct(PAPER_SMC.position_max, PAPER_ASMC.position_max) - 65.1).abs() < 0.05);
        assert!(
            (pct(
                PAPER_SMC.roll_pitch_rmse_deg,
                PAPER_ASMC.roll_pitch_rmse_deg
            ) - 52.1)
                .abs()
                < 0.05
        );
    }
}
