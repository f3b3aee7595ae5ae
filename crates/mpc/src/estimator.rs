//! Offset-free translational estimation: a Kalman filter per axis on position, velocity and
//! a slowly varying acceleration disturbance, with the gain precomputed at construction.
//!
//! # Model
//!
//! Per axis, over one outer period `T_s`, the double integrator of eq. (8)–(9) driven by
//! the acceleration the vehicle was asked to fly `u` (the flatness mapping's achieved
//! acceleration, after its tilt and thrust limits) plus an unknown disturbance `d`:
//!
//! ```text
//! x = [p v d]ᵀ,   x⁺ = A x + B u + w,   y = [p v]ᵀ + n
//! A = [1 T_s T_s²/2; 0 1 T_s; 0 0 1],   B = [T_s²/2; T_s; 0]
//! ```
//!
//! `w` is white acceleration noise of spread `acceleration_std` on `p, v` and a random walk
//! of `disturbance_rate_std` on `d`; `n` is the measurement noise (`position_std`,
//! `velocity_std`). The steady-state gain `K` of this time-invariant model is found at
//! construction by iterating the Riccati recursion a bounded number of times; each tick is
//! then `x⁻ = A x + B u`, `x = x⁻ + K (y − C x⁻)`: 27 multiply-adds per axis.
//!
//! # What it buys
//!
//! `d` collects everything the controller's model misses on that axis: a constant force
//! (wind) divided by the mass, the hover-thrust bias of a mass error (`(m_c/m − 1) g` on z),
//! the slow part of a thrust pulse. The cascade plans with the MPC on the filtered `p, v`
//! and asks the flatness mapping for `a_c − d̂`, so a constant disturbance leaves no
//! steady error. Because `u` is the achieved (saturated) acceleration, a tilt or thrust
//! limit does not wind `d̂` up; `d̂` is also clamped to `±disturbance_limit`.
//!
//! # Thrust effectiveness (a mass error read from the z channel)
//!
//! A mass error is not an additive force: the thrust the flatness mapping sizes for the
//! controller's mass `m_c` accelerates a vehicle of mass `m` by `k = m_c/m` times what was
//! asked, on every axis. The additive `d̂_z` removes the hover bias, but the horizontal
//! loop gain stays `k` times the MPC's design (a 30 % lighter vehicle: 1.43×), which with
//! motor lag and latency is what makes a light vehicle oscillate. With
//! [`EstimatorSettings::thrust_scaling`] on, the cascade reads the hover part of `d̂_z` as
//! that mass error: in hover `k (g − d̂_z) = g`, so
//!
//! ```text
//! k̂ = g / (g − d̂_z),  clamped to [1/2, 2]   (thrust_effectiveness)
//! ```
//!
//! and the thrust vector of eq. (11) becomes `a_T = (a_c + g e₃ − d̂_xy) / k̂`: its
//! magnitude is unchanged to first order (`(g + a_z)/k̂ = g + a_z − d̂_z − a_z d̂_z/g`),
//! its horizontal part is what the lighter or heavier vehicle needs. The acceleration
//! the estimator is told was applied is then `k̂ a_T,sat,xy` horizontally (what the
//! vehicle does) and `a_T,sat,z − g` vertically, so `d̂_z` keeps carrying the hover bias
//! and `d̂_xy` only the external force.
//!
//! # Latency
//!
//! With a measurement latency `τ`, the filtered state is that of `τ` ago;
//! [`DisturbanceEstimator::predicted`] moves it forward by `τ` with the acceleration in
//! force, `p + v τ + (u + d̂) τ²/2`, `v + (u + d̂) τ`.

use nalgebra::{Matrix2, Matrix3, Matrix3x2, RealField, Vector3};

use core::fmt;

use crate::reference::TranslationalState;

/// Riccati iterations at construction (the recursion converges in a few hundred for any
/// sensible noise ratio; the bound keeps construction time fixed).
const RICCATI_ITERATIONS: usize = 1500;

/// Settings of the [`DisturbanceEstimator`]. Default: off (the paper's design feeds the
/// measured state to the MPC directly).
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct EstimatorSettings<T> {
    /// Run the estimator and compensate the disturbance. Default `false`.
    pub enabled: bool,
    /// Position measurement noise σ, m, > 0. Default 0.005.
    pub position_std: T,
    /// Velocity measurement noise σ, m/s, > 0. Default 0.01.
    pub velocity_std: T,
    /// Unmodelled acceleration noise σ on the double integrator, m/s², > 0. Default 0.5.
    pub acceleration_std: T,
    /// Random-walk rate of the disturbance, m/s² per √s, > 0: larger tracks faster, noisier.
    /// Default 2.
    pub disturbance_rate_std: T,
    /// Largest disturbance estimate magnitude per axis, m/s², > 0. Default 5.
    pub disturbance_limit: T,
    /// Read the hover part of `d̂_z` as a mass error and scale the thrust vector by the
    /// estimated thrust effectiveness ([`thrust_effectiveness`], module docs), so the
    /// horizontal loop gain stays the MPC's whatever the vehicle's mass. Default `false`.
    pub thrust_scaling: bool,
}

impl<T: RealField + Copy> Default for EstimatorSettings<T> {
    fn default() -> Self {
        let c = |x: f64| -> T { nalgebra::convert(x) };
        Self {
            enabled: false,
            position_std: c(0.005),
            velocity_std: c(0.01),
            acceleration_std: c(0.5),
            disturbance_rate_std: c(2.0),
            disturbance_limit: c(5.0),
            thrust_scaling: false,
        }
    }
}

/// The thrust effectiveness `k̂ = g / (g − d̂_z)` of the module docs: how many times the
/// acceleration asked for the vehicle actually gets, if the vertical disturbance `d̂_z`
/// (m/s²) is a mass error. Clamped to `[1/2, 2]` (a vehicle twice or half the controller's
/// mass); 1 for a non-finite input.
pub fn thrust_effectiveness<T: RealField + Copy>(gravity: T, vertical_disturbance: T) -> T {
    let two = T::one() + T::one();
    let lift = gravity - vertical_disturbance;
    if lift > gravity / two {
        // lift = +∞ gives 0, clamped to 1/2.
        (gravity / lift).clamp(T::one() / two, two)
    } else if lift <= gravity / two {
        // Includes g − d̂_z ≤ 0 (the vehicle lifts with no thrust asked): as light as allowed.
        two
    } else {
        // NaN fails both comparisons.
        T::one()
    }
}

/// Which estimator setting is invalid.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EstimatorField {
    /// `position_std`.
    PositionStd,
    /// `velocity_std`.
    VelocityStd,
    /// `acceleration_std`.
    AccelerationStd,
    /// `disturbance_rate_std`.
    DisturbanceRateStd,
    /// `disturbance_limit`.
    DisturbanceLimit,
}

impl EstimatorField {
    /// The field's name in the settings (and in a scenario's `[estimator]` section).
    pub fn name(self) -> &'static str {
        match self {
            Self::PositionStd => "position_std",
            Self::VelocityStd => "velocity_std",
            Self::AccelerationStd => "acceleration_std",
            Self::DisturbanceRateStd => "disturbance_rate_std",
            Self::DisturbanceLimit => "disturbance_limit",
        }
    }
}

/// Why a [`DisturbanceEstimator`] could not be built.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EstimatorError {
    /// A setting is not finite and positive.
    InvalidSetting(EstimatorField),
    /// The outer period is not finite and positive.
    InvalidSampleTime,
    /// The Riccati recursion did not give a finite gain (noise spreads far apart).
    Gain,
}

impl fmt::Display for EstimatorError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidSetting(field) => {
                write!(f, "estimator {} must be finite and positive", field.name())
            }
            Self::InvalidSampleTime => {
                f.write_str("estimator sample time must be finite and positive")
            }
            Self::Gain => f.write_str("estimator gain is not finite (noise spreads too far apart)"),
        }
    }
}

impl core::error::Error for EstimatorError {}

impl<T: RealField + Copy> EstimatorSettings<T> {
    /// Checks every field.
    ///
    /// # Errors
    /// [`EstimatorError::InvalidSetting`] naming the first field that is not finite and
    /// positive.
    pub fn validate(&self) -> Result<(), EstimatorError> {
        let positive = |x: T| x.is_finite() && x > T::zero();
        let checks = [
            (self.position_std, EstimatorField::PositionStd),
            (self.velocity_std, EstimatorField::VelocityStd),
            (self.acceleration_std, EstimatorField::AccelerationStd),
            (
                self.disturbance_rate_std,
                EstimatorField::DisturbanceRateStd,
            ),
            (self.disturbance_limit, EstimatorField::DisturbanceLimit),
        ];
        for (value, field) in checks {
            if !positive(value) {
                return Err(EstimatorError::InvalidSetting(field));
            }
        }
        Ok(())
    }
}

/// The per-axis Kalman filter of the module docs, all three axes with one gain.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DisturbanceEstimator<T: RealField + Copy> {
    settings: EstimatorSettings<T>,
    sample_time: T,
    gain: Matrix3x2<T>,
    position: Vector3<T>,
    velocity: Vector3<T>,
    disturbance: Vector3<T>,
    initialized: bool,
}

impl<T: RealField + Copy> DisturbanceEstimator<T> {
    /// An estimator that holds no settings, every number `zero` (`enabled` false): a
    /// `const` placeholder for storage that [`DisturbanceEstimator::new`]'s result then
    /// replaces. Not for use: its gain is zero.
    pub const fn zeroed_with(zero: T) -> Self {
        let z3 = kestrel_qp::const_zeros(zero);
        Self {
            settings: EstimatorSettings {
                enabled: false,
                position_std: zero,
                velocity_std: zero,
                acceleration_std: zero,
                disturbance_rate_std: zero,
                disturbance_limit: zero,
                thrust_scaling: false,
            },
            sample_time: zero,
            gain: kestrel_qp::const_zeros(zero),
            position: z3,
            velocity: z3,
            disturbance: z3,
            initialized: false,
        }
    }

    /// The estimator for the outer period `sample_time` (s).
    ///
    /// # Errors
    /// [`EstimatorError::InvalidSetting`] for invalid settings (see
    /// [`EstimatorSettings::validate`]), [`EstimatorError::InvalidSampleTime`] for a bad
    /// period, [`EstimatorError::Gain`] if the Riccati recursion gives no finite gain.
    pub fn new(settings: &EstimatorSettings<T>, sample_time: T) -> Result<Self, EstimatorError> {
        if !(sample_time.is_finite() && sample_time > T::zero()) {
            return Err(EstimatorError::InvalidSampleTime);
        }
        settings.validate()?;
        let gain = steady_state_gain(settings, sample_time).ok_or(EstimatorError::Gain)?;
        Ok(Self {
            settings: *settings,
            sample_time,
            gain,
            position: Vector3::zeros(),
            velocity: Vector3::zeros(),
            disturbance: Vector3::zeros(),
            initialized: false,
        })
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &EstimatorSettings<T> {
        &self.settings
    }

    /// The steady-state Kalman gain, rows `p, v, d`, columns the measured `p, v`.
    pub fn gain(&self) -> &Matrix3x2<T> {
        &self.gain
    }

    /// The disturbance estimate `d̂` per axis, m/s².
    pub fn disturbance(&self) -> Vector3<T> {
        self.disturbance
    }

    /// The filtered state at the measurement's time.
    pub fn filtered(&self) -> TranslationalState<T> {
        TranslationalState::new(self.position, self.velocity)
    }

    /// Forgets everything: the next update starts from its measurement with `d̂ = 0`.
    pub fn reset(&mut self) {
        self.position = Vector3::zeros();
        self.velocity = Vector3::zeros();
        self.disturbance = Vector3::zeros();
        self.initialized = false;
    }

    /// One outer tick: predicts over `T_s` with `applied` (the acceleration asked for over
    /// the last period, m/s²), then corrects with the measured `position` and `velocity`.
    /// A measurement that is not finite is skipped (prediction only) and `false` returned;
    /// the estimate stays finite.
    pub fn update(
        &mut self,
        position: &Vector3<T>,
        velocity: &Vector3<T>,
        applied: &Vector3<T>,
    ) -> bool {
        let finite = |v: &Vector3<T>| v.iter().all(|x| x.is_finite());
        let measured = finite(position) && finite(velocity);
        if !self.initialized {
            if measured {
                self.position = *position;
                self.velocity = *velocity;
                self.disturbance = Vector3::zeros();
                self.initialized = true;
            }
            return measured;
        }
        let u = if finite(applied) {
            *applied
        } else {
            Vector3::zeros()
        };
        let dt = self.sample_time;
        let half = nalgebra::convert::<f64, T>(0.5);
        let limit = self.settings.disturbance_limit;
        for axis in 0..3 {
            let (p, v, d) = (
                self.position[axis],
                self.velocity[axis],
                self.disturbance[axis],
            );
            let a = u[axis] + d;
            let p_pred = p + v * dt + half * a * dt * dt;
            let v_pred = v + a * dt;
            let (mut p_new, mut v_new, mut d_new) = (p_pred, v_pred, d);
            if measured {
                let (ep, ev) = (position[axis] - p_pred, velocity[axis] - v_pred);
                let k = &self.gain;
                p_new += k[(0, 0)] * ep + k[(0, 1)] * ev;
                v_new += k[(1, 0)] * ep + k[(1, 1)] * ev;
                d_new += k[(2, 0)] * ep + k[(2, 1)] * ev;
            }
            self.position[axis] = p_new;
            self.velocity[axis] = v_new;
            self.disturbance[axis] = d_new.clamp(-limit, limit);
        }
        measured
    }

    /// The filtered state moved forward over the measurement latency `tau` (s) with the
    /// acceleration `applied + d̂` (the module docs): the state the MPC plans from.
    pub fn predicted(&self, applied: &Vector3<T>, tau: T) -> TranslationalState<T> {
        let half = nalgebra::convert::<f64, T>(0.5);
        let a = applied + self.disturbance;
        TranslationalState::new(
            self.position + self.velocity * tau + a * (half * tau * tau),
            self.velocity + a * tau,
        )
    }
}

/// The steady-state gain of the per-axis model by the Riccati recursion (`None` if it
/// leaves the finite numbers).
fn steady_state_gain<T: RealField + Copy>(s: &EstimatorSettings<T>, dt: T) -> Option<Matrix3x2<T>> {
    let half = nalgebra::convert::<f64, T>(0.5);
    let zero = T::zero();
    let one = T::one();
    let a = Matrix3::new(one, dt, half * dt * dt, zero, one, dt, zero, zero, one);
    // Acceleration noise enters p and v through G = [T²/2, T]; the disturbance walks.
    let g = Vector3::new(half * dt * dt, dt, zero);
    let sa2 = s.acceleration_std * s.acceleration_std;
    let mut q = g * g.transpose() * sa2;
    q[(2, 2)] = s.disturbance_rate_std * s.disturbance_rate_std * dt;
    let r = Matrix2::new(
        s.position_std * s.position_std,
        zero,
        zero,
        s.velocity_std * s.velocity_std,
    );
    // C picks p and v.
    let c = nalgebra::Matrix2x3::new(one, zero, zero, zero, one, zero);
    let mut p = Matrix3::identity();
    let mut gain = Matrix3x2::zeros();
    for _ in 0..RICCATI_ITERATIONS {
        let predicted = a * p * a.transpose() + q;
        let innovation = c * predicted * c.transpose() + r;
        let inverse = innovation.try_inverse()?;
        gain = predicted * c.transpose() * inverse;
        p = (Matrix3::identity() - gain * c) * predicted;
        // Keep P symmetric against rounding.
        p = (p + p.transpose()) * half;
    }
    gain.iter().all(|x| x.is_finite()).then_some(gain)
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    fn on() -> EstimatorSettings<f64> {
        EstimatorSettings {
            enabled: true,
            ..EstimatorSettings::default()
        }
    }

    #[test]
    fn thrust_effectiveness_reads_the_hover_bias_as_a_mass_ratio_within_its_clamp() {
        let g = 9.81_f64;
        assert_eq!(thrust_effectiveness(g, 0.0), 1.0);
        // A vehicle 0.7 times the controller's mass: the hover bias is g (1 − 0.7).
        let light = thrust_effectiveness(g, g * 0.3);
        assert!((light - 1.0 / 0.7).abs() < 1e-12, "{light}");
        let heavy = thrust_effectiveness(g, g * (1.0 - 1.0 / 0.7));
        assert!((heavy - 0.7).abs() < 1e-12, "{heavy}");
        assert_eq!(thrust_effectiveness(g, 0.9 * g), 2.0);
        assert_eq!(thrust_effectiveness(g, g), 2.0);
        assert_eq!(thrust_effectiveness(g, 3.0 * g), 2.0);
        assert_eq!(thrust_effectiveness(g, -5.0 * g), 0.5);
        assert_eq!(thrust_effectiveness(g, f64::NAN), 1.0);
        assert_eq!(thrust_effectiveness(g, f64::NEG_INFINITY), 0.5);
        assert_eq!(thrust_effectiveness(9.81_f32, 0.0), 1.0);
    }

    #[test]
    fn a_constant_disturbance_is_found_and_the_state_follows_the_truth() {
        let dt = 0.02;
        let mut est = DisturbanceEstimator::new(&on(), dt).unwrap();
        // Truth: a double integrator with u = 0 and d = (0.5, −1, 2) m/s².
        let d = Vector3::new(0.5, -1.0, 2.0);
        let (mut p, mut v) = (Vector3::zeros(), Vector3::zeros());
        let u = Vector3::zeros();
        for _ in 0..500 {
            est.update(&p, &v, &u);
            p += v * dt + d * (0.5 * dt * dt);
            v += d * dt;
        }
        assert!(
            (est.disturbance() - d).norm() < 1e-6,
            "{}",
            est.disturbance()
        );
    }

    #[test]
    fn the_gain_is_stable_in_f32_and_f64() {
        let e32 = DisturbanceEstimator::<f32>::new(
            &EstimatorSettings {
                enabled: true,
                ..EstimatorSettings::default()
            },
            0.02,
        )
        .unwrap();
        let e64 = DisturbanceEstimator::new(&on(), 0.02).unwrap();
        for (a, b) in e32.gain().iter().zip(e64.gain().iter()) {
            assert!(
                (f64::from(*a) - b).abs() <= 1e-3 * (1.0 + b.abs()),
                "{a} vs {b}"
            );
        }
        // The closed-loop error dynamics (I − K C) A have all eigenvalues inside the unit
        // circle: check the spectral radius by powering.
        let dt = 0.02;
        let a = Matrix3::new(1.0, dt, 0.5 * dt * dt, 0.0, 1.0, dt, 0.0, 0.0, 1.0);
        let c = nalgebra::Matrix2x3::new(1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let m = (Matrix3::identity() - e64.gain() * c) * a;
        let mut power = Matrix3::<f64>::identity();
        for _ in 0..2000 {
            power *= m;
        }
        assert!(power.norm() < 1e-6, "{}", power.norm());
    }

    #[test]
    fn non_finite_measurements_are_skipped_and_the_estimate_stays_bounded() {
        let mut est = DisturbanceEstimator::new(&on(), 0.02).unwrap();
        assert!(!est.update(
            &Vector3::new(f64::NAN, 0.0, 0.0),
            &Vector3::zeros(),
            &Vector3::zeros()
        ));
        assert!(est.update(&Vector3::zeros(), &Vector3::zeros(), &Vector3::zeros()));
        assert!(!est.update(
            &Vector3::new(f64::INFINITY, 0.0, 0.0),
            &Vector3::zeros(),
            &Vector3::new(f64::NAN, 0.0, 0.0)
        ));
        assert!(est.filtered().position.iter().all(|x| x.is_finite()));
        // A huge jump saturates d̂ at its limit, not beyond.
        for _ in 0..50 {
            est.update(
                &Vector3::new(1e6, 0.0, 0.0),
                &Vector3::zeros(),
                &Vector3::zeros(),
            );
        }
        assert!(est.disturbance().x <= on().disturbance_limit);
    }

    #[test]
    fn invalid_settings_name_their_field() {
        let bad = EstimatorSettings {
            velocity_std: 0.0,
            ..on()
        };
        assert_eq!(
            DisturbanceEstimator::new(&bad, 0.02).unwrap_err(),
            EstimatorError::InvalidSetting(EstimatorField::VelocityStd)
        );
        let limit = EstimatorSettings {
            disturbance_limit: f64::INFINITY,
            ..on()
        };
        assert_eq!(
            DisturbanceEstimator::new(&limit, 0.02).unwrap_err(),
            EstimatorError::InvalidSetting(EstimatorField::DisturbanceLimit)
        );
    }

    #[test]
    fn prediction_moves_the_state_over_the_latency() {
        let mut est = DisturbanceEstimator::new(&on(), 0.02).unwrap();
        est.update(
            &Vector3::zeros(),
            &Vector3::new(1.0, 0.0, 0.0),
            &Vector3::zeros(),
        );
        let ahead = est.predicted(&Vector3::new(0.0, 2.0, 0.0), 0.01);
        assert!((ahead.position.x - 0.01).abs() < 1e-12);
        assert!((ahead.velocity.y - 0.02).abs() < 1e-12);
        assert!((ahead.position.y - 0.0001).abs() < 1e-12);
    }
}
