//! The error type of the crate: rejected data, never a solver outcome.

use core::fmt;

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
    /// A solver setting is out of range (see the settings' `validate`).
    InvalidSettings,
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
            Self::NonFiniteHessian => "QP Hessian H is not finite",
            Self::NonFiniteConstraintMatrix => "QP constraint matrix A is not finite",
            Self::HessianNotSymmetric => "QP Hessian H is not symmetric",
            Self::HessianNotPositiveDefinite => "QP Hessian H is not positive definite",
            Self::AdmmFactorizationFailed => "ADMM system matrix could not be factorized",
            Self::InvalidSettings => "QP solver settings are out of range",
            Self::NonFiniteLinearCost => "QP linear cost f is not finite",
            Self::NonFiniteBound => "QP bound is not finite",
            Self::NotFactorized => "QP solver holds no factorized problem",
        };
        f.write_str(text)
    }
}

impl core::error::Error for QpError {}
