//! Error types of the MPC and of the flatness mapping.

use core::fmt;

use kestrel_qp::QpError;
use nalgebra::Vector3;

/// A weight of eq. (10), named by [`MpcSettingsError::InvalidWeight`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Weight {
    /// [`MpcSettings::position_weight`](crate::MpcSettings::position_weight), `Q_p`.
    Position,
    /// [`MpcSettings::velocity_weight`](crate::MpcSettings::velocity_weight), `Q_v`.
    Velocity,
    /// [`MpcSettings::acceleration_weight`](crate::MpcSettings::acceleration_weight), `R`.
    Acceleration,
    /// [`MpcSettings::acceleration_increment_weight`](
    /// crate::MpcSettings::acceleration_increment_weight), `R_Δ`.
    AccelerationIncrement,
}

impl Weight {
    /// The field's name in [`MpcSettings`](crate::MpcSettings).
    pub const fn field(self) -> &'static str {
        match self {
            Self::Position => "position_weight",
            Self::Velocity => "velocity_weight",
            Self::Acceleration => "acceleration_weight",
            Self::AccelerationIncrement => "acceleration_increment_weight",
        }
    }
}

/// Why MPC settings were rejected: by construction ([`Mpc::new`](crate::Mpc::new),
/// [`Mpc::reinit`](crate::Mpc::reinit)) or by a change in flight
/// ([`Mpc::set_acceleration_limits`](crate::Mpc::set_acceleration_limits),
/// [`Mpc::set_jerk_limits`](crate::Mpc::set_jerk_limits)). Each names the offending
/// setting ([`MpcSettingsError::field`]); the faults of a tick are [`MpcError`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MpcSettingsError {
    /// `sample_time` is not finite and positive.
    InvalidSampleTime,
    /// A weight of eq. (10) is negative or not finite.
    InvalidWeight(Weight),
    /// An acceleration box has `min > max` or a non-finite bound.
    InvalidAccelerationLimits,
    /// An acceleration-rate limit is not finite and positive.
    InvalidRateLimit,
    /// `iteration_budget` is zero.
    InvalidIterationBudget,
    /// The condensed Hessian of one axis is not positive definite (all weights of the axis
    /// are zero, or they are so small that the factorization fails).
    HessianNotPositiveDefinite,
    /// The QP solver could not be built (its settings or the condensed data were rejected).
    Solver(QpError),
}

impl MpcSettingsError {
    /// The [`MpcSettings`](crate::MpcSettings) field the error is about, as in a settings
    /// file (an acceleration box is named by its upper end); `None` for a Hessian or
    /// solver failure.
    pub const fn field(&self) -> Option<&'static str> {
        match self {
            Self::InvalidSampleTime => Some("sample_time"),
            Self::InvalidWeight(w) => Some(w.field()),
            Self::InvalidAccelerationLimits => Some("acceleration_max"),
            Self::InvalidRateLimit => Some("jerk_max"),
            Self::InvalidIterationBudget => Some("iteration_budget"),
            Self::HessianNotPositiveDefinite | Self::Solver(_) => None,
        }
    }
}

impl fmt::Display for MpcSettingsError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            Self::InvalidSampleTime => "MPC sample_time must be finite and positive",
            Self::InvalidWeight(w) => {
                return write!(f, "MPC {} must be finite and non-negative", w.field());
            }
            Self::InvalidAccelerationLimits => {
                "MPC acceleration_min and acceleration_max must be finite with min <= max on \
                 every axis"
            }
            Self::InvalidRateLimit => "MPC jerk_max must be finite and positive",
            Self::InvalidIterationBudget => "MPC iteration_budget must be at least 1",
            Self::HessianNotPositiveDefinite => {
                "condensed MPC Hessian is not positive definite (an axis has no positive weight)"
            }
            Self::Solver(e) => return write!(f, "QP solver could not be built: {e}"),
        };
        f.write_str(text)
    }
}

impl core::error::Error for MpcSettingsError {}

/// What went wrong on one MPC tick (the fault of [`MpcFault`], or a warning in the
/// cascade's `Faults`): each names the input or the solve; settings errors are
/// [`MpcSettingsError`].
///
/// The discriminants start at 1, leaving 0 free: `None` of an `Option` of it is then zero
/// bytes, so the `const` placeholder of a controller holding one stays in `.bss`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum MpcError {
    /// The measured position or velocity is not finite.
    NonFiniteState = 1,
    /// The reference preview holds a non-finite position or velocity.
    NonFiniteReference,
    /// The last applied acceleration is not finite.
    NonFiniteLastAcceleration,
    /// The inputs are finite but so large that the QP data overflowed.
    InputOverflow,
    /// The QP solver failed and its fallback gave no usable (finite) answer, or the MPC
    /// holds no factorized QP (before a successful [`Mpc::reinit`](crate::Mpc::reinit)).
    SolverFailure,
    /// The tick's work budget ([`MpcSettings::iteration_budget`](
    /// crate::MpcSettings::iteration_budget)) ran out before the QP was solved: the first
    /// input of the unfinished plan was applied, within the box and the first rate row.
    /// A warning: the command is the MPC's, not the safe acceleration.
    BudgetExhausted,
    /// The controller holds no settings yet (a `const` placeholder before its first
    /// successful `reinit`): nothing was computed, the command is zero.
    NotConfigured,
}

impl fmt::Display for MpcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::NonFiniteState => "measured position or velocity is not finite",
            Self::NonFiniteReference => "reference preview is not finite",
            Self::NonFiniteLastAcceleration => "last applied acceleration is not finite",
            Self::InputOverflow => "MPC inputs are so large that the QP data overflowed",
            Self::SolverFailure => "QP solver and its fallback gave no usable answer",
            Self::BudgetExhausted => {
                "MPC work budget ran out: the unfinished plan's first input was applied"
            }
            Self::NotConfigured => "controller not configured yet: zero command",
        })
    }
}

impl core::error::Error for MpcError {}

/// A failed MPC tick: the reason and the defined safe command to apply instead.
///
/// The safe command is hover (zero acceleration, i.e. thrust `m g` and level attitude after
/// the flatness mapping), projected into the acceleration box. It deliberately ignores the
/// rate limit: after a fault a bounded jump to hover is preferred over holding a tilt
/// computed from data that is no longer trusted.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcFault<T> {
    /// What went wrong.
    pub error: MpcError,
    /// The acceleration command to apply this tick, m/s².
    pub safe_acceleration: Vector3<T>,
}

impl<T> fmt::Display for MpcFault<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "MPC tick failed ({}); hover command applied", self.error)
    }
}

impl<T: fmt::Debug> core::error::Error for MpcFault<T> {}

/// Why a flatness mapping could not be built or evaluated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum FlatnessError {
    /// `mass` is not finite and positive.
    InvalidMass = 1,
    /// `gravity` is not finite and positive.
    InvalidGravity,
    /// `max_tilt` is not in (0, π/2).
    InvalidTiltLimit,
    /// The thrust range is not `0 <= min_thrust < max_thrust` with finite values, or
    /// `max_thrust` cannot lift the vehicle at the vertical floor.
    InvalidThrustLimits,
    /// `min_vertical_acceleration` is not finite and positive.
    InvalidVerticalFloor,
    /// `sample_time` is not finite and positive.
    InvalidSampleTime,
    /// `rate_filter_time_constant` is negative or not finite.
    InvalidFilterTimeConstant,
    /// The acceleration command or the yaw command is not finite.
    NonFiniteInput,
}

impl FlatnessError {
    /// The [`FlatnessSettings`](crate::FlatnessSettings) field a construction error is
    /// about, as in a settings file (the thrust range is named by its upper end); `None`
    /// for [`FlatnessError::NonFiniteInput`].
    pub const fn field(&self) -> Option<&'static str> {
        match self {
            Self::InvalidMass => Some("mass"),
            Self::InvalidGravity => Some("gravity"),
            Self::InvalidTiltLimit => Some("max_tilt"),
            Self::InvalidThrustLimits => Some("max_thrust"),
            Self::InvalidVerticalFloor => Some("min_vertical_acceleration"),
            Self::InvalidSampleTime => Some("sample_time"),
            Self::InvalidFilterTimeConstant => Some("rate_filter_time_constant"),
            Self::NonFiniteInput => None,
        }
    }
}

impl fmt::Display for FlatnessError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            Self::InvalidMass => "vehicle mass must be finite and positive",
            Self::InvalidGravity => "gravity must be finite and positive",
            Self::InvalidTiltLimit => "max_tilt must lie in (0, pi/2) rad",
            Self::InvalidThrustLimits => {
                "thrust limits must satisfy 0 <= min_thrust < max_thrust, with max_thrust above \
                 mass times min_vertical_acceleration"
            }
            Self::InvalidVerticalFloor => "min_vertical_acceleration must be finite and positive",
            Self::InvalidSampleTime => "flatness sample_time must be finite and positive",
            Self::InvalidFilterTimeConstant => {
                "rate_filter_time_constant must be finite and non-negative"
            }
            Self::NonFiniteInput => "acceleration or yaw command is not finite",
        };
        f.write_str(text)
    }
}

impl core::error::Error for FlatnessError {}
