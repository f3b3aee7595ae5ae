//! The crate's error type.

use core::fmt;

/// A vehicle, actuator, disturbance or integrator parameter that failed validation.
///
/// Carried by [`PlantError::InvalidParameter`] so the caller knows which value to fix.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum Parameter {
    /// Vehicle mass `m` (must be finite and > 0).
    Mass,
    /// Diagonal inertia `J` (each entry finite and > 0).
    Inertia,
    /// Roll arm `L_φ` (finite and > 0).
    RollArm,
    /// Pitch arm `L_θ` (finite and > 0).
    PitchArm,
    /// Yaw torque ratio `K_τ` (finite and > 0).
    YawTorqueRatio,
    /// Gravity acceleration `g` (finite and >= 0).
    Gravity,
    /// Integration step `dt` (finite and > 0).
    TimeStep,
    /// Per-rotor thrust limits (finite, `0 <= min < max`).
    RotorThrustLimits,
    /// Motor time constant (finite and > 0).
    MotorTimeConstant,
    /// Disturbance pulse onset (finite).
    PulseOnset,
    /// Disturbance pulse duration (finite and > 0).
    PulseDuration,
    /// Disturbance pulse amplitude (finite).
    PulseAmplitude,
}

impl Parameter {
    /// The field's name in its settings type ([`Vehicle`](crate::Vehicle), or
    /// `ActuatorSettings` and `HalfSinePulse` of `kestrel-plant`), as in a settings file. A
    /// rotor thrust range is named by its upper end, `dt` by `dt`.
    pub const fn field(self) -> &'static str {
        match self {
            Parameter::Mass => "mass",
            Parameter::Inertia => "inertia",
            Parameter::RollArm => "roll_arm",
            Parameter::PitchArm => "pitch_arm",
            Parameter::YawTorqueRatio => "yaw_torque_ratio",
            Parameter::Gravity => "gravity",
            Parameter::TimeStep => "dt",
            Parameter::RotorThrustLimits => "rotor_thrust_max",
            Parameter::MotorTimeConstant => "motor_time_constant",
            Parameter::PulseOnset => "onset",
            Parameter::PulseDuration => "duration",
            Parameter::PulseAmplitude => "amplitude",
        }
    }

    /// Human-readable name of the parameter, with the constraint it must satisfy.
    pub const fn describe(self) -> &'static str {
        match self {
            Parameter::Mass => "mass m (finite, > 0 kg)",
            Parameter::Inertia => "inertia J (finite, each entry > 0 kg m^2)",
            Parameter::RollArm => "roll arm L_phi (finite, > 0 m)",
            Parameter::PitchArm => "pitch arm L_theta (finite, > 0 m)",
            Parameter::YawTorqueRatio => "yaw torque ratio K_tau (finite, > 0)",
            Parameter::Gravity => "gravity g (finite, >= 0 m/s^2)",
            Parameter::TimeStep => "time step dt (finite, > 0 s)",
            Parameter::RotorThrustLimits => "rotor thrust limits (finite, 0 <= min < max N)",
            Parameter::MotorTimeConstant => "motor time constant (finite, > 0 s)",
            Parameter::PulseOnset => "pulse onset (finite s)",
            Parameter::PulseDuration => "pulse duration (finite, > 0 s)",
            Parameter::PulseAmplitude => "pulse amplitude (finite)",
        }
    }
}

/// Everything the plant model can reject.
///
/// Small and `Copy` so it can be returned from the control path without allocation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum PlantError {
    /// A generalized input, force/torque disturbance or rotor command holds NaN or ±∞.
    NonFiniteInput,
    /// A state (or a state produced by integration) holds NaN or ±∞.
    NonFiniteState,
    /// The pitch angle is at, beyond or too close to ±90°, where the Euler-rate map of
    /// eq. (3) is singular (see [`crate::EULER_SINGULARITY_COS`]).
    EulerSingularity,
    /// A parameter failed validation.
    InvalidParameter {
        /// Which parameter.
        which: Parameter,
    },
    /// A fixed-capacity container (the disturbance schedule) is full.
    CapacityExceeded {
        /// The container's capacity.
        capacity: usize,
    },
}

impl fmt::Display for PlantError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PlantError::NonFiniteInput => f.write_str("non-finite input (NaN or infinity)"),
            PlantError::NonFiniteState => f.write_str("non-finite state (NaN or infinity)"),
            PlantError::EulerSingularity => {
                f.write_str("attitude at the Euler-angle singularity (|pitch| near 90 degrees)")
            }
            PlantError::InvalidParameter { which } => {
                write!(f, "invalid parameter: {}", which.describe())
            }
            PlantError::CapacityExceeded { capacity } => {
                write!(f, "capacity of {capacity} exceeded")
            }
        }
    }
}

impl core::error::Error for PlantError {}
