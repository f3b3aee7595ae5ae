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

impl fmt::Display for Setting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let name = match self {
            Setting::Lambda => "lambda (must be finite and > 0)",
            Setting::K1 => "k1 (must be finite and > 0)",
            Setting::K2 => "k2 (must be finite and >= 0)",
            Setting::BoundaryLayer => {
                "boundary_layer (must be finite and > 0, with a finite reciprocal)"
            }
            Setting::Rho0 => "adaptation.rho0 (must be finite and >= 0)",
            Setting::Rho1 => "adaptation.rho1 (must be finite and >= 0)",
            Setting::Rho2 => "adaptation.rho2 (must be finite and >= 0)",
            Setting::InitialEstimates => {
                "adaptation.initial (must be finite, >= 0 and within adaptation.upper_bound)"
            }
            Setting::UpperBound => "adaptation.upper_bound (must be finite and > 0)",
            Setting::Leakage => "adaptation.safeguard leakage sigma (must be finite and > 0)",
            Setting::DeadZone => {
                "adaptation.safeguard dead-zone width (must be finite, > 0 and <= boundary_layer)"
            }
            Setting::TorqueLimit => "torque_limit (must be finite and > 0)",
            Setting::SingularityMargin => "singularity_margin (must be finite, in [0, pi/2))",
        };
        f.write_str(name)
    }
}

/// Errors of the attitude controller: rejected settings at construction, and the faults a
/// [`step`](crate::AttitudeController::step) reports in
/// [`AttitudeOutput::fault`](crate::AttitudeOutput::fault).
#[non_exhaustive]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum AsmcError {
    /// A settings field is out of range (construction only).
    InvalidSetting(Setting),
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
        }
    }
}

impl core::error::Error for AsmcError {}
