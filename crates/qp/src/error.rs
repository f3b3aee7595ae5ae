//! The error type of the crate: rejected data, never a solver outcome.

use core::fmt;

/// A solver setting, named by [`QpError::InvalidSettings`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum QpSetting {
    /// [`ActiveSetSettings::max_iterations`](crate::ActiveSetSettings::max_iterations): ≥ 1.
    ActiveSetMaxIterations,
    /// [`ActiveSetSettings::primal_tolerance`](crate::ActiveSetSettings::primal_tolerance):
    /// finite and > 0.
    PrimalTolerance,
    /// [`ActiveSetSettings::dual_tolerance`](crate::ActiveSetSettings::dual_tolerance):
    /// finite and > 0.
    DualTolerance,
    /// [`ActiveSetSettings::dependence_tolerance`](
    /// crate::ActiveSetSettings::dependence_tolerance): finite, in (0, 1).
    DependenceTolerance,
    /// [`AdmmSettings::rho`](crate::AdmmSettings::rho): finite and > 0 when given.
    Rho,
    /// [`AdmmSettings::sigma`](crate::AdmmSettings::sigma): finite and > 0.
    Sigma,
    /// [`AdmmSettings::alpha`](crate::AdmmSettings::alpha): in (0, 2).
    Alpha,
    /// [`AdmmSettings::max_iterations`](crate::AdmmSettings::max_iterations): ≥ 1.
    AdmmMaxIterations,
    /// [`AdmmSettings::check_interval`](crate::AdmmSettings::check_interval): ≥ 1.
    CheckInterval,
    /// [`AdmmSettings::eps_abs`](crate::AdmmSettings::eps_abs): finite and > 0.
    EpsAbs,
    /// [`AdmmSettings::eps_rel`](crate::AdmmSettings::eps_rel): finite and > 0.
    EpsRel,
    /// [`AdmmSettings::eps_primal_infeasible`](crate::AdmmSettings::eps_primal_infeasible):
    /// finite and > 0.
    EpsPrimalInfeasible,
}

impl QpSetting {
    /// The field's path within [`FallbackSettings`](crate::FallbackSettings), as in a
    /// settings file: `active_set.max_iterations`, `admm.alpha`, ...
    pub const fn field(self) -> &'static str {
        match self {
            Self::ActiveSetMaxIterations => "active_set.max_iterations",
            Self::PrimalTolerance => "active_set.primal_tolerance",
            Self::DualTolerance => "active_set.dual_tolerance",
            Self::DependenceTolerance => "active_set.dependence_tolerance",
            Self::Rho => "admm.rho",
            Self::Sigma => "admm.sigma",
            Self::Alpha => "admm.alpha",
            Self::AdmmMaxIterations => "admm.max_iterations",
            Self::CheckInterval => "admm.check_interval",
            Self::EpsAbs => "admm.eps_abs",
            Self::EpsRel => "admm.eps_rel",
            Self::EpsPrimalInfeasible => "admm.eps_primal_infeasible",
        }
    }

    /// What the field must satisfy.
    pub const fn requirement(self) -> &'static str {
        match self {
            Self::ActiveSetMaxIterations | Self::AdmmMaxIterations | Self::CheckInterval => {
                "must be at least 1"
            }
            Self::DependenceTolerance => "must be finite, in (0, 1)",
            Self::Alpha => "must be in (0, 2)",
            _ => "must be finite and > 0",
        }
    }
}

impl fmt::Display for QpSetting {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{} ({})", self.field(), self.requirement())
    }
}

/// Why a solver could not be built or a solve could not start.
///
/// A solve that runs but does not reach an optimum is not an error: it is reported as a
/// [`Status`](crate::Status) in the returned [`Certificate`](crate::Certificate).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum QpError {
    /// The Hessian `H` holds a NaN or an infinity.
    NonFiniteHessian,
    /// The constraint matrix `A` holds a NaN or an infinity.
    NonFiniteConstraintMatrix,
    /// The Hessian is not symmetric (beyond rounding: `|H - Hᵀ| > √ε · max|H|`).
    HessianNotSymmetric,
    /// The Hessian is not (numerically) positive definite: its Cholesky factorization failed.
    HessianNotPositiveDefinite,
    /// The ADMM system matrix `H + (σ + ρ) I + ρ AᵀA` could not be factorized.
    AdmmFactorizationFailed,
    /// A solver setting is out of range (see the settings' `validate`); it names the first
    /// offending field.
    InvalidSettings(QpSetting),
    /// The linear cost `f` holds a NaN or an infinity.
    NonFiniteLinearCost,
    /// A bound (`l`, `u`, `l_A` or `u_A`) is NaN or infinite.
    NonFiniteBound,
    /// The solver holds no factorized problem: it was built by
    /// [`FallbackSolver::unfactorized`](crate::FallbackSolver::unfactorized), or its last
    /// [`FallbackSolver::reinit`](crate::FallbackSolver::reinit) failed part way.
    NotFactorized,
}

impl fmt::Display for QpError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let text = match self {
            Self::InvalidSettings(s) => return write!(f, "invalid QP solver setting: {s}"),
            Self::NonFiniteHessian => "QP Hessian H is not finite",
            Self::NonFiniteConstraintMatrix => "QP constraint matrix A is not finite",
            Self::HessianNotSymmetric => "QP Hessian H is not symmetric",
            Self::HessianNotPositiveDefinite => "QP Hessian H is not positive definite",
            Self::AdmmFactorizationFailed => "ADMM system matrix could not be factorized",
            Self::NonFiniteLinearCost => "QP linear cost f is not finite",
            Self::NonFiniteBound => "QP bound is not finite",
            Self::NotFactorized => "QP solver holds no factorized problem",
        };
        f.write_str(text)
    }
}

impl core::error::Error for QpError {}

/// `Ok` when every check holds, else the setting of the first that fails.
pub(crate) fn first_failed(checks: &[(bool, QpSetting)]) -> Result<(), QpError> {
    match checks.iter().find(|(ok, _)| !ok) {
        Some(&(_, which)) => Err(QpError::InvalidSettings(which)),
        None => Ok(()),
    }
}
