//! Settings of the translational MPC.

use nalgebra::{RealField, Vector3};

use crate::error::{MpcSettingsError, Weight};

/// Weights and limits of the MPC of eq. (8)–(10). Every per-axis quantity is `[x, y, z]`.
///
/// The weights multiply squared errors in eq. (10) summed over the horizon, so they are
/// relative: only their ratios matter for the command (the cost value scales with them).
/// Defaults are the tuning discussed in `docs/tuning.md` ("MPC and flatness").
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
pub struct MpcSettings<T> {
    /// Sample time `T_s` of the prediction model eq. (9), s. Default 0.02 (the paper).
    pub sample_time: T,
    /// Position weight `Q_p` (diagonal), 1/m². Default `[10, 10, 10]`.
    pub position_weight: [T; 3],
    /// Velocity weight `Q_v` (diagonal), s²/m². Default `[1, 1, 1]`.
    pub velocity_weight: [T; 3],
    /// Acceleration weight `R` (diagonal), s⁴/m². Default `[0.01, 0.01, 0.01]`.
    pub acceleration_weight: [T; 3],
    /// Acceleration-increment weight `R_Δ` (diagonal) on `Δu_k = u_k − u_{k−1}` per
    /// sample, s⁴/m². Default `[0.01, 0.01, 0.01]`.
    pub acceleration_increment_weight: [T; 3],
    /// Lower acceleration bound per axis, m/s². Default `[-4, -4, -4]`.
    pub acceleration_min: [T; 3],
    /// Upper acceleration bound per axis, m/s². Default `[4, 4, 4]`.
    pub acceleration_max: [T; 3],
    /// Acceleration-rate (jerk) limit `Δ_max` per axis, m/s³, > 0. The increment of one
    /// sample is bounded by `|u_k − u_{k−1}| ≤ Δ_max T_s` (m/s²). Default `[40, 40, 40]`
    /// (0.8 m/s² per sample).
    pub jerk_max: [T; 3],
    /// Work budget of one tick: the most QP iterations (active set and ADMM, summed over
    /// the three axes, solved x, y, z) a tick may spend; each costs `O(N²)`, about 10 000
    /// instructions on a Cortex-M4F at `N = 20` (`docs/firmware.md`). When it runs out
    /// the tick applies the first input of the unfinished plan, clamped into the box and
    /// the first rate row (an axis with nothing left flies its previous plan shifted by
    /// one sample), and reports it ([`MpcDiagnostics::budget_exhausted`](
    /// crate::MpcDiagnostics::budget_exhausted)); the next tick warm starts from where it
    /// stopped. `None` (the default, the paper's design): each axis runs up to its
    /// solver's own caps. At least 1.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub iteration_budget: Option<usize>,
}

impl<T: RealField + Copy> Default for MpcSettings<T> {
    fn default() -> Self {
        let c = |x: f64| -> T { nalgebra::convert(x) };
        Self {
            sample_time: c(0.02),
            position_weight: [c(10.0); 3],
            velocity_weight: [c(1.0); 3],
            acceleration_weight: [c(0.01); 3],
            acceleration_increment_weight: [c(0.01); 3],
            acceleration_min: [c(-4.0); 3],
            acceleration_max: [c(4.0); 3],
            jerk_max: [c(40.0); 3],
            iteration_budget: None,
        }
    }
}

impl<T: RealField + Copy> MpcSettings<T> {
    /// Checks every field; see [`MpcSettingsError`] for the rules. Positive definiteness of the
    /// condensed Hessian (some weight of each axis positive) is checked at construction.
    pub fn validate(&self) -> Result<(), MpcSettingsError> {
        if !(self.sample_time.is_finite() && self.sample_time > T::zero()) {
            return Err(MpcSettingsError::InvalidSampleTime);
        }
        let weights = [
            (&self.position_weight, Weight::Position),
            (&self.velocity_weight, Weight::Velocity),
            (&self.acceleration_weight, Weight::Acceleration),
            (
                &self.acceleration_increment_weight,
                Weight::AccelerationIncrement,
            ),
        ];
        for (values, which) in weights {
            if !values.iter().all(|w| w.is_finite() && *w >= T::zero()) {
                return Err(MpcSettingsError::InvalidWeight(which));
            }
        }
        validate_acceleration_limits(&self.acceleration_min, &self.acceleration_max)?;
        validate_jerk_limits(&self.jerk_max)?;
        if self.iteration_budget == Some(0) {
            return Err(MpcSettingsError::InvalidIterationBudget);
        }
        Ok(())
    }

    /// Per-step increment bound `Δ_max T_s` of each axis, m/s².
    pub fn increment_limit(&self) -> Vector3<T> {
        let [x, y, z] = self.jerk_max;
        Vector3::new(x, y, z) * self.sample_time
    }
}

pub(crate) fn validate_acceleration_limits<T: RealField + Copy>(
    min: &[T; 3],
    max: &[T; 3],
) -> Result<(), MpcSettingsError> {
    for (lo, hi) in min.iter().zip(max) {
        if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
            return Err(MpcSettingsError::InvalidAccelerationLimits);
        }
    }
    Ok(())
}

pub(crate) fn validate_jerk_limits<T: RealField + Copy>(
    jerk: &[T; 3],
) -> Result<(), MpcSettingsError> {
    for j in jerk {
        if !(j.is_finite() && *j > T::zero()) {
            return Err(MpcSettingsError::InvalidRateLimit);
        }
    }
    Ok(())
}
