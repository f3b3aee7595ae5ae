//! The composed solver: the active set first, ADMM when it cannot finish.

use nalgebra::{RealField, SMatrix, SVector};

use crate::active_set::{ActiveSetCore, solve_active_set, validate_inputs};
use crate::admm::{AdmmCore, solve_admm};
use crate::problem::Problem;
use crate::types::{Bounds, QpSolver, Solution, Status, WorkingSet};
use crate::{ActiveSetSettings, AdmmSettings, QpError, Selection};

/// Settings of the [`FallbackSolver`]: one set per method.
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
pub struct FallbackSettings<T> {
    /// Settings of the primary dual active-set method (defaults: [`ActiveSetSettings`]).
    pub active_set: ActiveSetSettings<T>,
    /// Settings of the ADMM fallback (defaults: [`AdmmSettings`]).
    pub admm: AdmmSettings<T>,
}

impl<T: RealField + Copy> Default for FallbackSettings<T> {
    fn default() -> Self {
        Self {
            active_set: ActiveSetSettings::default(),
            admm: AdmmSettings::default(),
        }
    }
}

impl<T: Copy> FallbackSettings<T> {
    /// Every tolerance `zero`, every cap 0: not valid settings, but a `const` placeholder
    /// for the settings of a solver that holds no problem yet
    /// ([`FallbackSolver::unfactorized_with`]).
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            active_set: ActiveSetSettings {
                max_iterations: 0,
                primal_tolerance: zero,
                dual_tolerance: zero,
                dependence_tolerance: zero,
                selection: Selection::LargestViolation,
            },
            admm: AdmmSettings {
                rho: None,
                sigma: zero,
                alpha: zero,
                max_iterations: 0,
                check_interval: 0,
                eps_abs: zero,
                eps_rel: zero,
                eps_primal_infeasible: zero,
            },
        }
    }
}

impl<T: RealField + Copy> FallbackSettings<T> {
    /// Validates both parts.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] when either part is out of range.
    pub fn validate(&self) -> Result<(), QpError> {
        self.active_set.validate()?;
        self.admm.validate()
    }
}

/// Dual active set, answered by ADMM when the active set reports
/// [`Status::MaxIterations`] or [`Status::NumericalError`].
///
/// [`Certificate::solver`](crate::Certificate::solver) says which method answered;
/// [`FallbackSolver::primary_outcome`] gives the active set's own outcome. `H` and `A` are
/// stored once and shared by both methods. ADMM starts from the unfinished active-set
/// iterate (its point and duals), which is usually close.
#[derive(Debug, Clone)]
pub struct FallbackSolver<T, const N: usize, const M: usize> {
    problem: Problem<T, N, M>,
    active: ActiveSetCore<T, N, M>,
    admm: AdmmCore<T, N, M>,
    settings: FallbackSettings<T>,
    solution: Solution<T, N, M>,
    primary: (Status, usize),
    scratch_n: SVector<T, N>,
    scratch_m: SVector<T, M>,
    /// `false` from [`FallbackSolver::unfactorized`] and after a failed factorization in
    /// [`FallbackSolver::reinit`]: every solve then returns [`QpError::NotFactorized`].
    factorized: bool,
}

impl<T: Copy, const N: usize, const M: usize> FallbackSolver<T, N, M> {
    /// [`FallbackSolver::unfactorized`] with the scalar's zero given: usable in a `const`
    /// initializer (every matrix and vector `zero`).
    pub const fn unfactorized_with(zero: T, settings: FallbackSettings<T>) -> Self {
        Self {
            problem: Problem::zeroed_with(zero),
            active: ActiveSetCore::zeroed_with(zero),
            admm: AdmmCore::zeroed_with(zero),
            settings,
            solution: Solution::zeroed_with(zero),
            primary: (Status::NumericalError, 0),
            scratch_n: crate::const_zeros(zero),
            scratch_m: crate::const_zeros(zero),
            factorized: false,
        }
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> FallbackSolver<T, N, M> {
    /// Validates the data and settings and factorizes for both methods.
    ///
    /// Builds the solver in place ([`FallbackSolver::reinit`] on
    /// [`FallbackSolver::unfactorized`]); the result is still returned by value, so the
    /// caller needs stack for it. To build into storage that already exists (a `static` on
    /// a microcontroller), call [`FallbackSolver::reinit`] on it.
    ///
    /// # Errors
    /// As [`ActiveSetSolver::new`](crate::ActiveSetSolver::new) and
    /// [`AdmmSolver::new`](crate::AdmmSolver::new).
    pub fn new(
        h: &SMatrix<T, N, N>,
        a: &SMatrix<T, M, N>,
        settings: FallbackSettings<T>,
    ) -> Result<Self, QpError> {
        let mut solver = Self::unfactorized(settings);
        solver.reinit(h, a, settings)?;
        Ok(solver)
    }

    /// A solver that holds no problem yet (all matrices zero): every
    /// [`solve`](QpSolver::solve) returns [`QpError::NotFactorized`] until a
    /// [`FallbackSolver::reinit`] succeeds. Costs no factorization and no `N × N`
    /// temporary; `settings` are stored unchecked (`reinit` validates its own).
    pub fn unfactorized(settings: FallbackSettings<T>) -> Self {
        Self::unfactorized_with(T::zero(), settings)
    }

    /// The Hessian `H` the solver was factorized with (zero before a successful
    /// [`FallbackSolver::reinit`]): stored once here, so that a caller need not keep its
    /// own copy.
    pub fn hessian(&self) -> &SMatrix<T, N, N> {
        &self.problem.h
    }

    /// Rebuilds the solver for new data and settings in place: the same validation,
    /// factors and state as [`FallbackSolver::new`], written into the existing matrices
    /// (the largest temporary is a vector of length `N`), so the stack it needs does not
    /// grow with the size of the solver.
    ///
    /// # Errors
    /// As [`FallbackSolver::new`]. Invalid settings or data ([`QpError::InvalidSettings`],
    /// [`QpError::NonFiniteHessian`], [`QpError::NonFiniteConstraintMatrix`],
    /// [`QpError::HessianNotSymmetric`]) are rejected before anything is written: the
    /// solver keeps its previous problem. A failed factorization
    /// ([`QpError::HessianNotPositiveDefinite`], [`QpError::AdmmFactorizationFailed`])
    /// leaves it without one: solves return [`QpError::NotFactorized`] until a `reinit`
    /// succeeds.
    pub fn reinit(
        &mut self,
        h: &SMatrix<T, N, N>,
        a: &SMatrix<T, M, N>,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError> {
        self.reinit_from_fn(|r, c| h[(r, c)], |r, c| a[(r, c)], settings)
    }

    /// [`FallbackSolver::reinit`] with `H` and `A` given entry by entry (`h(row, column)`,
    /// `a(row, column)`, each called several times per entry), so that not even the data
    /// needs an `N × N` copy: a caller that holds `H` in a structured form (blocks, bands)
    /// passes a function of it.
    ///
    /// # Errors
    /// As [`FallbackSolver::reinit`].
    // Out of line: keeps its temporaries (or its by-value result) out of the
    // caller's frame on the construction path (`construction_stack_bytes`).
    #[inline(never)]
    pub fn reinit_from_fn(
        &mut self,
        h: impl Fn(usize, usize) -> T,
        a: impl Fn(usize, usize) -> T,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError> {
        settings.validate()?;
        self.problem.reinit(h, a)?;
        self.factorized = false;
        self.active.reinit(&self.problem)?;
        self.admm.reinit(&self.problem, &settings.admm)?;
        self.settings = settings;
        self.solution = Solution::zeroed();
        self.primary = (Status::NumericalError, 0);
        self.scratch_n.fill(T::zero());
        self.scratch_m.fill(T::zero());
        self.factorized = true;
        Ok(())
    }

    /// The settings in use.
    pub fn settings(&self) -> &FallbackSettings<T> {
        &self.settings
    }

    /// The answer of the last solve (before the first solve: zeros with status
    /// [`Status::NumericalError`]).
    pub fn solution(&self) -> &Solution<T, N, M> {
        &self.solution
    }

    /// Status and iterations of the active set in the last solve (whether or not ADMM then
    /// answered).
    pub fn primary_outcome(&self) -> (Status, usize) {
        self.primary
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> FallbackSolver<T, N, M> {
    /// [`QpSolver::solve`] with at most `cap` iterations in all: the active set gets
    /// `min(cap, its own cap)`, ADMM (when the active set does not finish) what is left of
    /// `cap`, `min`-ed with its own cap; with nothing left ADMM does not run and the
    /// active set's unfinished answer ([`Status::MaxIterations`]) is returned. With
    /// `cap = 0` nothing runs: the answer is the zero point with status
    /// [`Status::MaxIterations`] and no iterations. A caller with a work budget per tick
    /// passes what is left of it.
    ///
    /// # Errors
    /// As [`QpSolver::solve`].
    pub fn solve_capped(
        &mut self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm_start: Option<&WorkingSet<N, M>>,
        cap: usize,
    ) -> Result<&Solution<T, N, M>, QpError> {
        if !self.factorized {
            return Err(QpError::NotFactorized);
        }
        validate_inputs(f, bounds)?;
        if cap == 0 {
            self.solution = Solution::zeroed();
            self.solution.certificate.status = Status::MaxIterations;
            self.primary = (Status::MaxIterations, 0);
            return Ok(&self.solution);
        }
        let mut active_set = self.settings.active_set;
        active_set.max_iterations = active_set.max_iterations.min(cap);
        solve_active_set(
            &self.problem,
            &mut self.active,
            &active_set,
            f,
            bounds,
            warm_start,
            &mut self.solution,
            &mut self.scratch_n,
            &mut self.scratch_m,
        );
        let status = self.solution.certificate.status;
        let used = self.solution.certificate.iterations;
        self.primary = (status, used);
        let left = cap.saturating_sub(used);
        if matches!(status, Status::MaxIterations | Status::NumericalError) && left > 0 {
            let mut admm = self.settings.admm;
            admm.max_iterations = admm.max_iterations.min(left);
            self.admm.seed(&self.problem, bounds, &self.solution);
            solve_admm(
                &self.problem,
                &mut self.admm,
                &admm,
                f,
                bounds,
                true,
                &mut self.solution,
                &mut self.scratch_n,
                &mut self.scratch_m,
            );
        }
        Ok(&self.solution)
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> QpSolver<T, N, M>
    for FallbackSolver<T, N, M>
{
    fn solve(
        &mut self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm_start: Option<&WorkingSet<N, M>>,
    ) -> Result<&Solution<T, N, M>, QpError> {
        self.solve_capped(f, bounds, warm_start, usize::MAX)
    }
}
