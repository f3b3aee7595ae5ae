//! Error and fault types.

use core::fmt;

/// A settings field, named by [`AsmcError::InvalidSetting`].
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Setting {
    /// [`AsmcSettings::lambda`](crate::AsmcSettings::lambda): must be finite and > 0.
    Lambda,
    /// [`AsmcSettings::k1`](crate::AsmcSettings::k1): must be finite and > 0.
    K1,
    /// [`AsmcSettings::k2`](crate::AsmcSettings::k2): must be finite and ≥ 0.
    K2,
    /// [`AsmcSettings::boundary_layer`](crate::AsmcSettings::boundary_layer): finite, > 0,
    /// with a finite reciprocal.
    BoundaryLayer,
    /// [`Adaptation::rho0`](crate::Adaptation::rho0): must be finite and ≥ 0.
    Rho0,
    /// [`Adaptation::rho1`](crate::Adaptation::rho1): must be finite and ≥ 0.
    Rho1,
    /// [`Adaptation::rho2`](crate::Adaptation::rho2): must be finite and ≥ 0.
    Rho2,
    /// [`Adaptation::initial`](crate::Adaptation::initial): finite, ≥ 0, and within the
    /// projection bound when there is one.
    InitialEstimates,
    /// [`Adaptation::upper_bound`](crate::Adaptation::upper_bound): finite and > 0.
    UpperBound,
    /// [`Safeguard::Leakage`](crate::Safeguard::Leakage) rate σ: must be finite and > 0.
    Leakage,
    /// [`Safeguard::DeadZone`](crate::Safeguard::DeadZone) width: finite, > 0 and no wider
    /// than the boundary layer.
    DeadZone,
    /// [`AsmcSettings::torque_limit`](crate::AsmcSettings::torque_limit): finite and > 0.
    TorqueLimit,
    /// [`AsmcSettings::singularity_margin`](crate::AsmcSettings::singularity_margin): finite,
    /// in [0, π/2).
    SingularityMargin,
}

impl Setting {
    /// The field's path within [`AsmcSettings`](crate::AsmcSettings), as in a settings
    /// file: `lambda`, `adaptation.rho0`, `adaptation.safeguard.leakage.sigma`, ...
    pub const fn field(self) -> &'static str {
        match self {
            Setting::Lambda => "lambda",
            Setting::K1 => "k1",
            Setting::K2 => "k2",
            Setting::BoundaryLayer => "boundary_layer",
            Setting::Rho0 => "adaptation.rho0",
            Setting::Rho1 => "adaptation.rho1",
            Setting::Rho2 => "adaptation.rho2",
            Setting::InitialEstimates => "adaptation.initial",
            Setting::UpperBound => "adaptation.upper_bound",
            Setting::Leakage => "adaptation.safeguard.leakage.sigma",
            Setting::DeadZone => "adaptation.safeguard.dead_zone.width",
            Setting::TorqueLimit => "torque_limit",
            Setting::SingularityMargin => "singularity_margin",
        }
    }

    /// What the field must satisfy, on every axis.
    pub const fn requirement(self) -> &'static str {
        match self {
            Setting::Lambda
            | Setting::K1
            | Setting::UpperBound
            | Setting::Leakage
            | Setting::TorqueLimit => "must be finite and > 0",
            Setting::K2 | Setting::Rho0 | Setting::Rho1 | Setting::Rho2 => {
                "must be finite and >= 0"
            }
            Setting::BoundaryLayer => "must be finite and > 0, with a finite reciprocal",
            Setting::InitialEstimates => "must be finite, >= 0 and within adaptation.upper_bound",
            Setting::DeadZone => "must be finite, > 0 and <= boundary_layer",
            Setting::SingularityMargin => "must be finite, in [0, pi/2)",
        }
    }
}

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.field(), self.requirement())
    }
}

/// Errors of the attitude controller: rejected settings at construction, and the faults a
/// [`step`](crate::AttitudeController::step) reports in
/// [`AttitudeOutput::fault`](crate::AttitudeOutput::fault).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum AsmcError {
    /// A settings field is out of range (construction only).
    InvalidSetting(Setting) = 1,
    /// The diagonal inertia is not finite and strictly positive (construction only).
    InvalidInertia,
    /// The measured attitude η has a non-finite component. Output: τ = C(ω) when ω is
    /// finite, otherwise zero; adaptation frozen.
    NonFiniteAttitude,
    /// The measured body rate ω has a non-finite component. Output: zero torque;
    /// adaptation frozen.
    NonFiniteBodyRate,
    /// The reference u_c of eq. (6) has a non-finite component. Output: τ = C(ω);
    /// adaptation frozen.
    NonFiniteReference,
    /// All inputs are finite but so large that the torque of eq. (18) overflowed. Output:
    /// τ = C(ω) when that is finite, otherwise zero; adaptation frozen.
    NonFiniteTorque,
    /// The step's `dt` is not finite and strictly positive. Output: the normal torque of
    /// eq. (18) (it does not depend on dt); adaptation frozen.
    InvalidTimeStep,
    /// The measured or the desired pitch is within the singularity margin of ±π/2, where
    /// the Euler-rate map of eq. (3) is singular (Assumption 1 no longer holds). Output: the
    /// normal torque of eq. (18) and normal adaptation; this is a warning.
    NearSingularity,
    /// The caller rejected this tick's input before the control law ran (see
    /// [`AttitudeController::reject`](crate::AttitudeController::reject)). Output: zero
    /// torque; adaptation frozen.
    RejectedInput,
    /// The controller holds no settings yet ([`AttitudeController::zeroed_with`](
    /// crate::AttitudeController::zeroed_with), before it is replaced by a configured
    /// one). Output: zero torque; no adaptation.
    NotConfigured,
}

impl fmt::Display for AsmcError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AsmcError::InvalidSetting(s) => write!(f, "invalid attitude-controller setting: {s}"),
            AsmcError::InvalidInertia => {
                f.write_str("inertia must be finite and strictly positive on every axis")
            }
            AsmcError::NonFiniteAttitude => f.write_str("measured attitude is not finite"),
            AsmcError::NonFiniteBodyRate => f.write_str("measured body rate is not finite"),
            AsmcError::NonFiniteReference => f.write_str("attitude reference is not finite"),
            AsmcError::NonFiniteTorque => {
                f.write_str("torque overflowed: inputs are finite but out of any sane range")
            }
            AsmcError::InvalidTimeStep => {
                f.write_str("time step must be finite and strictly positive")
            }
            AsmcError::NearSingularity => {
                f.write_str("pitch is near +-pi/2, the Euler-angle singularity")
            }
            AsmcError::RejectedInput => {
                f.write_str("input rejected before the control law ran: zero torque")
            }
            AsmcError::NotConfigured => {
                f.write_str("attitude controller not configured yet: zero torque")
            }
        }
    }
}

impl core::error::Error for AsmcError {}
