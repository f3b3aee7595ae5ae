//! Problem bounds, working sets, outcomes and certificates shared by all solvers.

use nalgebra::{RealField, SVector};

use crate::QpError;

/// Magnitude from which a bound means "no bound on this side": `1e30`, as in OSQP.
///
/// A lower bound `≤ −BOUND_INFINITY` or an upper bound `≥ BOUND_INFINITY` (up to the
/// largest finite value of the scalar) leaves that side of the constraint free; no
/// arithmetic of the solvers overflows on it. A lower bound `≥ BOUND_INFINITY` or an upper
/// bound `≤ −BOUND_INFINITY` asks for a value no point of the solvers' range can take, and
/// the solve reports [`Status::PrimalInfeasible`]. `1e30` is representable in `f32` too.
pub const BOUND_INFINITY: f64 = 1e30;

/// The bounds of one solve: `lower ≤ x ≤ upper` and `row_lower ≤ A x ≤ row_upper`.
///
/// All entries must be finite: NaN and `±∞` are rejected with [`QpError::NonFiniteBound`].
/// A side that is not constrained is written as `∓`[`BOUND_INFINITY`] (`∓1e30`) or any
/// larger finite magnitude. `lower[i] == upper[i]` is an equality. A bound with
/// `lower > upper`, or a lower side at `+BOUND_INFINITY` or beyond (an upper side at
/// `−BOUND_INFINITY` or beyond), is not an error: the solve reports
/// [`Status::PrimalInfeasible`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Bounds<T, const N: usize, const M: usize> {
    /// Lower bounds `l` of the variables.
    pub lower: SVector<T, N>,
    /// Upper bounds `u` of the variables.
    pub upper: SVector<T, N>,
    /// Lower bounds `l_A` of the general rows `A x`.
    pub row_lower: SVector<T, M>,
    /// Upper bounds `u_A` of the general rows `A x`.
    pub row_upper: SVector<T, M>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> Bounds<T, N, M> {
    /// Bounds from the four vectors.
    pub fn new(
        lower: SVector<T, N>,
        upper: SVector<T, N>,
        row_lower: SVector<T, M>,
        row_upper: SVector<T, M>,
    ) -> Self {
        Self {
            lower,
            upper,
            row_lower,
            row_upper,
        }
    }

    /// Checks that every bound is finite.
    ///
    /// # Errors
    /// [`QpError::NonFiniteBound`] when one is NaN or infinite.
    pub fn validate(&self) -> Result<(), QpError> {
        let finite = self
            .lower
            .iter()
            .chain(self.upper.iter())
            .chain(self.row_lower.iter())
            .chain(self.row_upper.iter())
            .all(|v| v.is_finite());
        if finite {
            Ok(())
        } else {
            Err(QpError::NonFiniteBound)
        }
    }

    /// `true` when `lower ≤ upper` and `row_lower ≤ row_upper` hold entry by entry and no
    /// lower side is at `+`[`BOUND_INFINITY`] or beyond, no upper side at `−BOUND_INFINITY`
    /// or beyond (see [`BOUND_INFINITY`]).
    pub fn is_consistent(&self) -> bool {
        let big: T = nalgebra::convert(BOUND_INFINITY);
        let side = |(l, u): (&T, &T)| l <= u && *l < big && *u > -big;
        self.lower.iter().zip(self.upper.iter()).all(side)
            && self.row_lower.iter().zip(self.row_upper.iter()).all(side)
    }
}

/// Which side of a two-sided constraint is held active.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Activity {
    /// Not in the working set.
    #[default]
    Inactive,
    /// The lower side (`x_i = l_i` or `A_j x = l_A,j`) is active.
    Lower,
    /// The upper side (`x_i = u_i` or `A_j x = u_A,j`) is active.
    Upper,
}

/// A working set: which variable bounds and which general rows are active, and on which side.
///
/// Returned in every [`Certificate`]; pass the previous one back to the next solve to warm
/// start (the MPC does this every tick). `N + M` bytes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct WorkingSet<const N: usize, const M: usize> {
    /// Activity of the simple bounds `l ≤ x ≤ u`, one per variable.
    pub bounds: [Activity; N],
    /// Activity of the general rows `l_A ≤ A x ≤ u_A`, one per row.
    pub rows: [Activity; M],
}

impl<const N: usize, const M: usize> Default for WorkingSet<N, M> {
    fn default() -> Self {
        Self::empty()
    }
}

impl<const N: usize, const M: usize> WorkingSet<N, M> {
    /// The empty working set (a cold start).
    pub const fn empty() -> Self {
        Self {
            bounds: [Activity::Inactive; N],
            rows: [Activity::Inactive; M],
        }
    }

    /// Number of active constraints (bounds and rows).
    pub fn len(&self) -> usize {
        self.bounds
            .iter()
            .chain(self.rows.iter())
            .filter(|a| **a != Activity::Inactive)
            .count()
    }

    /// `true` when nothing is active.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Outcome of a solve.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
#[repr(u8)]
pub enum Status {
    /// The returned point satisfies the KKT conditions within the solver's tolerances, and
    /// its [`Certificate`] backs that up: with `s_p = max(1, ‖x‖∞, ‖A x‖∞)` and
    /// `s_d = max(1, ‖H x‖∞, ‖f‖∞)`, the residuals meet `stationarity ≤ τ s_d`,
    /// `primal ≤ τ s_p` and `complementarity ≤ τ s_d s_p`, and the objective is finite.
    /// For the active set `τ = ε^0.4` (≈ 5.5e-7 in f64, ≈ 1.7e-3 in f32; its answers are
    /// normally at rounding level, far inside this); for ADMM
    /// `τ = 100 (eps_abs + eps_rel)`. An answer that fails the check is reported as
    /// [`Status::NumericalError`].
    Optimal = 1,
    /// The iteration cap was reached; the returned point is the last iterate.
    MaxIterations = 2,
    /// The constraints have no common point (`l > u`, `l_A > u_A`, or inconsistent rows).
    PrimalInfeasible = 3,
    /// The iteration broke down numerically (non-finite iterate or a lost factorization),
    /// or it stopped at a point whose certificate does not meet the tolerances of
    /// [`Status::Optimal`] (typically data so large against its own rounding that `T`
    /// cannot resolve the answer). The composed solver then answers with ADMM.
    ///
    /// Discriminant 0: the status of [`Solution::zeroed`], so that a placeholder built in a
    /// `const` initializer is all zero bytes (a `static` of it goes to `.bss`, not flash).
    NumericalError = 0,
}

/// Which algorithm produced a [`Solution`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum SolverKind {
    /// The dual active-set method ([`ActiveSetSolver`](crate::ActiveSetSolver)).
    ActiveSet,
    /// The ADMM method ([`AdmmSolver`](crate::AdmmSolver)).
    Admm,
}

/// KKT residuals of a returned point, all in the infinity norm.
///
/// With bound duals `z` and row duals `y` (negative on an active lower side, positive on an
/// active upper side):
/// - `stationarity = ‖H x + f + z + Aᵀ y‖∞`,
/// - `primal = max violation of l ≤ x ≤ u and l_A ≤ A x ≤ u_A`,
/// - `complementarity = max over constraints of |dual| · distance to the bound of its sign`
///   (a negative dual pushes on the lower side, a positive one on the upper side, so a dual
///   of the wrong sign shows up here as `|dual| · (u - l)`); on a free side (beyond
///   `±`[`BOUND_INFINITY`]) the distance is replaced by `1 + |value|`, so a dual there
///   still shows, without rounding noise in it being multiplied by `1e30`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KktResiduals<T> {
    /// `‖H x + f + z + Aᵀ y‖∞`.
    pub stationarity: T,
    /// Largest bound or row violation.
    pub primal: T,
    /// Largest `|dual| · slack` product.
    pub complementarity: T,
}

/// What a solve certifies about its answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Certificate<T, const N: usize, const M: usize> {
    /// The outcome.
    pub status: Status,
    /// Which algorithm produced the answer.
    pub solver: SolverKind,
    /// Iterations of the answering algorithm. For the active set: one per `O(N²)` unit of
    /// work, that is per computed step (add, drop or dual step), per multiplier-sign drop
    /// of a warm start, and per factor update a warm start makes to reach its working set
    /// (a constraint loaded into or dropped from the factors; a warm start whose working
    /// set matches the factors already held costs nothing). For
    /// ADMM: one per ADMM update.
    pub iterations: usize,
    /// Objective `½ xᵀ H x + fᵀ x` at the returned point.
    pub objective: T,
    /// KKT residuals of the returned point.
    pub residuals: KktResiduals<T>,
    /// The active constraints at the returned point (for ADMM: those whose dual is
    /// non-zero). Pass it to the next solve to warm start.
    pub working_set: WorkingSet<N, M>,
}

/// A primal-dual answer and its certificate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Solution<T, const N: usize, const M: usize> {
    /// The primal point `x`.
    pub x: SVector<T, N>,
    /// Duals `z` of the simple bounds (`≤ 0` on an active lower bound, `≥ 0` on an upper one).
    pub bound_duals: SVector<T, N>,
    /// Duals `y` of the general rows (`≤ 0` on an active lower side, `≥ 0` on an upper one).
    pub row_duals: SVector<T, M>,
    /// Status, solver, iterations, residuals and working set.
    pub certificate: Certificate<T, N, M>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> Solution<T, N, M> {
    /// A placeholder before any solve: every vector zero, status
    /// [`Status::NumericalError`], an empty working set.
    pub fn zeroed() -> Self {
        Self::zeroed_with(T::zero())
    }
}

impl<T: Copy, const N: usize, const M: usize> Solution<T, N, M> {
    /// [`Solution::zeroed`] with the scalar's zero given: usable in a `const` initializer.
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            x: crate::const_zeros(zero),
            bound_duals: crate::const_zeros(zero),
            row_duals: crate::const_zeros(zero),
            certificate: Certificate {
                status: Status::NumericalError,
                solver: SolverKind::ActiveSet,
                iterations: 0,
                objective: zero,
                residuals: KktResiduals {
                    stationarity: zero,
                    primal: zero,
                    complementarity: zero,
                },
                working_set: WorkingSet::empty(),
            },
        }
    }

    /// `true` when the status is [`Status::Optimal`].
    pub fn is_optimal(&self) -> bool {
        self.certificate.status == Status::Optimal
    }
}

/// The common interface of the solvers, so a controller can swap them.
///
/// `H` and `A` are fixed when the solver is built; every solve takes the linear cost and
/// the bounds, which may change every call.
pub trait QpSolver<T: RealField + Copy, const N: usize, const M: usize> {
    /// Solves `min ½ xᵀ H x + fᵀ x` s.t. `bounds`, optionally warm started from a working
    /// set (typically the previous solve's [`Certificate::working_set`]).
    ///
    /// The returned solution lives in the solver and stays valid until the next solve.
    ///
    /// # Errors
    /// [`QpError::NonFiniteLinearCost`] or [`QpError::NonFiniteBound`] for non-finite data.
    /// Non-convergence and infeasibility are reported in the certificate, not as errors.
    fn solve(
        &mut self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm_start: Option<&WorkingSet<N, M>>,
    ) -> Result<&Solution<T, N, M>, QpError>;
}
