//! The composed solver: the active set first, ADMM when it cannot finish.

use nalgebra::{RealField, SMatrix, SVector};

use crate::active_set::{ActiveSetCore, solve_active_set, validate_inputs};
use crate::admm::{AdmmCore, solve_admm};
use crate::problem::Problem;
use crate::types::{Bounds, QpSolver, Solution, Status, WorkingSet};
use crate::{ActiveSetSettings, AdmmSettings, QpError};

/// Settings of the [`FallbackSolver`]: one set per method.
#[derive(Debug, Clone, Copy, PartialEq)]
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
}

impl<T: RealField + Copy, const N: usize, const M: usize> FallbackSolver<T, N, M> {
    /// Validates the data and settings and factorizes for both methods.
    ///
    /// # Errors
    /// As [`ActiveSetSolver::new`](crate::ActiveSetSolver::new) and
    /// [`AdmmSolver::new`](crate::AdmmSolver::new).
    pub fn new(
        h: &SMatrix<T, N, N>,
        a: &SMatrix<T, M, N>,
        settings: FallbackSettings<T>,
    ) -> Result<Self, QpError> {
        settings.validate()?;
        let problem = Problem::new(h, a)?;
        let active = ActiveSetCore::new(&problem)?;
        let admm = AdmmCore::new(&problem, &settings.admm)?;
        Ok(Self {
            problem,
            active,
            admm,
            settings,
            solution: Solution::zeroed(),
            primary: (Status::NumericalError, 0),
            scratch_n: SVector::zeros(),
            scratch_m: SVector::zeros(),
        })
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

impl<T: RealField + Copy, const N: usize, const M: usize> QpSolver<T, N, M>
    for FallbackSolver<T, N, M>
{
    fn solve(
        &mut self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm_start: Option<&WorkingSet<N, M>>,
    ) -> Result<&Solution<T, N, M>, QpError> {
        validate_inputs(f, bounds)?;
        solve_active_set(
            &self.problem,
            &mut self.active,
            &self.settings.active_set,
            f,
            bounds,
            warm_start,
            &mut self.solution,
            &mut self.scratch_n,
            &mut self.scratch_m,
        );
        let status = self.solution.certificate.status;
        self.primary = (status, self.solution.certificate.iterations);
        if matches!(status, Status::MaxIterations | Status::NumericalError) {
            self.admm.seed(&self.problem, bounds, &self.solution);
            solve_admm(
                &self.problem,
                &mut self.admm,
                &self.settings.admm,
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
