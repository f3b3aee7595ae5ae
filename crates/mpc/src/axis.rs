//! One axis of the condensed QP of eq. (10): the `N`-variable problem the MPC solves three
//! times per tick.
//!
//! With diagonal `Q_p, Q_v, R, R_Δ` the Hessian of the condensed problem is block diagonal
//! (one `N × N` block per axis, [`Condensing::axis_hessian`]), the rate rows are block
//! diagonal too (the same `N × N` increment matrix `D` per axis,
//! [`Condensing::axis_rate_matrix`]), and every bound belongs to one axis. The `3N`-variable
//! QP therefore separates exactly:
//!
//! ```text
//! min ½ uᵀ H u + fᵀ u  s.t. l ≤ u ≤ u_max, l_A ≤ A u ≤ u_A
//!   = Σ_axis  min ½ u_aᵀ H_a u_a + f_aᵀ u_a  s.t. l_a ≤ u_a ≤ u_max,a, l_A,a ≤ D u_a ≤ u_A,a
//! ```
//!
//! [`AxisQp`] is one such problem: a `kestrel-qp` [`FallbackSolver`] (dual active set, ADMM
//! when the active set hits its cap) factorized once from the axis blocks, behind an
//! **unconstrained check**. An axis started cold, or warm from an empty working set, is
//! first evaluated at its unconstrained optimum `u_a = −H_a⁻¹ f_a` (the inverse is
//! precomputed by [`Condensing`]); when that point satisfies every bound of the axis (box
//! and increments `D u_a`, checked exactly) it is the unique solution, and it is returned
//! with zero iterations and an empty working set without calling the solver. This is the
//! point where the dual active-set method starts and, with nothing violated, stops; the
//! check costs two `N × N` products (`H_a⁻¹ f_a`, and `H_a u_a + f_a` for the stationarity
//! residual of the certificate) instead of the solver's setup and certification. Hover and
//! most cruise ticks take this path.
//!
//! Cost: a dual active-set iteration costs `O(n²)` in the number of variables `n`, so an
//! axis iteration costs about a ninth of one on the dense `3N` problem, and the three axes
//! together need as many iterations as the dense problem (the dense method adds and drops
//! the same constraints, interleaved). The dense formulation stays as the reference
//! ([`crate::dense`]); the tests check that both give the same solution (1e-9 in f64).
//!
//! Real-time: no heap, no panics; the solver's iteration caps bound the time.

use kestrel_qp::{
    Bounds, Certificate, FallbackSettings, FallbackSolver, KktResiduals, QpError, Solution,
    SolverKind, Status, WorkingSet,
};
use nalgebra::{RealField, SMatrix, SVector};

use crate::condense::{Axis, Condensing};
use crate::kernels::tr_mul;

/// One axis of the MPC's QP: `N` accelerations, `N` rate rows; see the [module docs](self).
///
/// It holds the solver and the last answer, not the problem data: the Hessian block and
/// its inverse are read from the [`Condensing`] it was factorized from, which the caller
/// passes to every solve (the MPC owns both).
#[derive(Debug, Clone)]
pub struct AxisQp<T, const N: usize> {
    solver: FallbackSolver<T, N, N>,
    /// The answer of the last solve (from the solver or the unconstrained check).
    solution: Solution<T, N, N>,
    /// Whether the unconstrained check answered the last solve (the solver was not called).
    unconstrained: bool,
    /// `false` for [`AxisQp::unfactorized`] and during or after a failed
    /// [`AxisQp::reinit`]: every solve then returns [`QpError::NotFactorized`].
    factorized: bool,
}

impl<T: Copy, const N: usize> AxisQp<T, N> {
    /// [`AxisQp::unfactorized`] with the scalar's zero given: usable in a `const`
    /// initializer.
    pub const fn unfactorized_with(zero: T, settings: FallbackSettings<T>) -> Self {
        Self {
            solver: FallbackSolver::unfactorized_with(zero, settings),
            solution: Solution::zeroed_with(zero),
            unconstrained: false,
            factorized: false,
        }
    }
}

impl<T: RealField + Copy, const N: usize> AxisQp<T, N> {
    /// An axis that holds no problem: every solve fails with [`QpError::NotFactorized`]
    /// (the unconstrained check does not run either) until [`AxisQp::reinit`] succeeds.
    /// No factorization, all matrices zero.
    pub fn unfactorized(settings: FallbackSettings<T>) -> Self {
        Self::unfactorized_with(T::zero(), settings)
    }

    /// Factorizes the problem of `axis` from `condensing` with `settings`.
    ///
    /// # Errors
    /// As [`FallbackSolver::new`].
    pub fn new(
        condensing: &Condensing<T, N>,
        axis: Axis,
        settings: FallbackSettings<T>,
    ) -> Result<Self, QpError> {
        let mut qp = Self::unfactorized(settings);
        qp.reinit(condensing, axis, settings)?;
        Ok(qp)
    }

    /// Validates `settings` and factorizes the problem of `axis` in place.
    ///
    /// # Errors
    /// As [`FallbackSolver::reinit`]; afterwards every solve returns
    /// [`QpError::NotFactorized`] until a `reinit` succeeds.
    // Out of line: keeps its temporaries out of the construction path's frames.
    #[inline(never)]
    pub fn reinit(
        &mut self,
        condensing: &Condensing<T, N>,
        axis: Axis,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError> {
        self.factorized = false;
        let hessian = condensing.axis_hessian(axis);
        self.solver.reinit_from_fn(
            |r, c| hessian[(r, c)],
            crate::condense::increment_entry,
            settings,
        )?;
        self.factorized = true;
        self.solution = Solution::zeroed();
        self.unconstrained = false;
        Ok(())
    }

    /// Whether the axis holds a factorized problem.
    pub fn is_factorized(&self) -> bool {
        self.factorized
    }

    /// Solves the problem of `axis` for this tick's `f` and bounds, warm started from
    /// `warm_start`; with no (or an empty) warm start the unconstrained check runs first.
    /// `condensing` must be the one this axis was factorized from.
    ///
    /// # Errors
    /// [`QpError::NotFactorized`] before a successful [`AxisQp::reinit`]; otherwise those
    /// of [`FallbackSolver::solve_capped`] (non-finite `f` or bounds).
    pub fn solve(
        &mut self,
        condensing: &Condensing<T, N>,
        axis: Axis,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, N>,
        warm_start: Option<&WorkingSet<N, N>>,
    ) -> Result<&Solution<T, N, N>, QpError> {
        self.solve_capped(condensing, axis, f, bounds, warm_start, usize::MAX)
    }

    /// [`AxisQp::solve`] with at most `cap` solver iterations
    /// ([`FallbackSolver::solve_capped`]); the unconstrained check costs none.
    ///
    /// # Errors
    /// As [`AxisQp::solve`].
    pub fn solve_capped(
        &mut self,
        condensing: &Condensing<T, N>,
        axis: Axis,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, N>,
        warm_start: Option<&WorkingSet<N, N>>,
        cap: usize,
    ) -> Result<&Solution<T, N, N>, QpError> {
        if !self.factorized {
            return Err(QpError::NotFactorized);
        }
        let nothing_active = warm_start.is_none_or(|w| w.is_empty());
        self.unconstrained = nothing_active
            && unconstrained_answer(
                self.solver.hessian(),
                condensing.axis_hessian_inverse(axis),
                f,
                bounds,
                &mut self.solution,
            );
        if !self.unconstrained {
            self.solution = *self.solver.solve_capped(f, bounds, warm_start, cap)?;
        }
        Ok(&self.solution)
    }

    /// The answer of the last solve.
    pub fn solution(&self) -> &Solution<T, N, N> {
        &self.solution
    }

    /// Whether the unconstrained check answered the last solve (the solver was then not
    /// called).
    pub fn answered_unconstrained(&self) -> bool {
        self.unconstrained
    }

    /// Status and iterations of the active set in the last solve, whether or not ADMM
    /// then answered; an answer of the unconstrained check counts as optimal in 0
    /// iterations.
    pub fn primary_outcome(&self) -> (Status, usize) {
        if self.unconstrained {
            (Status::Optimal, 0)
        } else {
            self.solver.primary_outcome()
        }
    }

    /// The composed solver (for its settings and last outcome).
    pub fn solver(&self) -> &FallbackSolver<T, N, N> {
        &self.solver
    }
}

/// The unconstrained check of one axis: if `u = −H⁻¹ f` satisfies the box and the
/// increment rows `(D u)_0 = u_0`, `(D u)_j = u_j − u_{j−1}` of `bounds` exactly, writes
/// it with its certificate into `out` and returns `true`. A NaN fails every comparison, so
/// it is left to the solver.
pub(crate) fn unconstrained_answer<T: RealField + Copy, const N: usize>(
    hessian: &SMatrix<T, N, N>,
    hessian_inverse: &SMatrix<T, N, N>,
    f: &SVector<T, N>,
    bounds: &Bounds<T, N, N>,
    out: &mut Solution<T, N, N>,
) -> bool {
    // Both matrices are symmetric: `M x = Mᵀ x`, one contiguous column per entry.
    let u = -tr_mul(hessian_inverse, f);
    let mut previous: Option<T> = None;
    let limits = bounds
        .lower
        .iter()
        .zip(bounds.upper.iter())
        .zip(bounds.row_lower.iter().zip(bounds.row_upper.iter()));
    for (&ui, ((&lo, &hi), (&row_lo, &row_hi))) in u.iter().zip(limits) {
        let increment = previous.map_or(ui, |p| ui - p);
        let inside = ui >= lo && ui <= hi && increment >= row_lo && increment <= row_hi;
        if !inside {
            return false;
        }
        previous = Some(ui);
    }
    let hu = tr_mul(hessian, &u);
    let gradient = hu + f;
    let half: T = nalgebra::convert(0.5);
    out.x = u;
    out.bound_duals.fill(T::zero());
    out.row_duals.fill(T::zero());
    out.certificate = Certificate {
        status: Status::Optimal,
        solver: SolverKind::ActiveSet,
        iterations: 0,
        objective: f.dot(&u) + half * u.dot(&hu),
        residuals: KktResiduals {
            stationarity: gradient.amax(),
            primal: T::zero(),
            complementarity: T::zero(),
        },
        working_set: WorkingSet::empty(),
    };
    true
}

/// The larger of two residuals, NaN if either is NaN (a comparison, not `max`, which on a
/// Cortex-M4F is a library call and would also hide a NaN): how the MPC combines the
/// residuals of its axes.
#[inline]
pub fn larger<T: RealField + Copy>(a: T, b: T) -> T {
    #[allow(clippy::eq_op)]
    let a_is_nan = a != a;
    if a_is_nan || a > b { a } else { b }
}

/// The worse of two statuses: infeasible, then numerical error, then iteration cap: how the
/// MPC combines the statuses of its axes.
pub fn worse(a: Status, b: Status) -> Status {
    let rank = |s: Status| match s {
        Status::PrimalInfeasible => 3,
        Status::NumericalError => 2,
        Status::MaxIterations => 1,
        _ => 0,
    };
    if rank(b) > rank(a) { b } else { a }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use crate::condense::Axis;
    use crate::controller::{PAPER_HORIZON, PaperMpc};
    use crate::reference::{ReferencePreview, TranslationalState};
    use crate::settings::MpcSettings;
    use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, Activity, QpSolver};
    use nalgebra::Vector3;

    const N: usize = PAPER_HORIZON;

    fn settings(position_weight: f64) -> MpcSettings<f64> {
        MpcSettings {
            position_weight: [position_weight; 3],
            ..MpcSettings::default()
        }
    }

    /// The per-axis `f` and bounds of one tick.
    fn axis_problem(
        mpc: &PaperMpc<f64>,
        axis: Axis,
        state: &TranslationalState<f64>,
        last: &Vector3<f64>,
    ) -> (SVector<f64, N>, Bounds<f64, N, N>) {
        let c = mpc.condensing();
        let preview = ReferencePreview::hold(Vector3::zeros());
        let (f, _) = c.axis_linear_term(axis, state, &preview, last);
        let s = mpc.settings();
        let a = axis as usize;
        let b = c.axis_bounds(
            s.acceleration_min[a],
            s.acceleration_max[a],
            s.increment_limit()[a],
            last[a],
        );
        (f, Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper))
    }

    /// The unconstrained check answers exactly what the axis solver answers, and only
    /// when the unconstrained optimum is feasible; a non-empty warm start goes to the
    /// solver.
    #[test]
    fn unconstrained_check_agrees_with_the_axis_solver() {
        let mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
        let c = mpc.condensing();
        let rate = c.axis_rate_matrix();
        let mut checked = 0;
        let mut refused = 0;
        for k in 0..40 {
            // From hover-like to large errors: some axes feasible, some not.
            let scale = 0.01 * (1.25_f64).powi(k);
            let state = TranslationalState::new(
                Vector3::new(scale, -0.5 * scale, 0.3 * scale),
                Vector3::new(-0.2 * scale, 0.1 * scale, scale),
            );
            for axis in Axis::ALL {
                let (f, bounds) = axis_problem(&mpc, axis, &state, &Vector3::new(0.01, 0.0, -0.01));
                let mut solver = ActiveSetSolver::new(
                    &c.axis_hessian(axis),
                    &rate,
                    ActiveSetSettings::default(),
                )
                .unwrap();
                let reference = *solver.solve(&f, &bounds, None).unwrap();
                let mut out = Solution::<f64, N, N>::zeroed();
                let answered = unconstrained_answer(
                    &c.axis_hessian(axis),
                    c.axis_hessian_inverse(axis),
                    &f,
                    &bounds,
                    &mut out,
                );
                if answered {
                    checked += 1;
                    assert!(reference.certificate.working_set.is_empty());
                    assert!((out.x - reference.x).amax() <= 1e-12 * (1.0 + reference.x.amax()));
                    let (a, b) = (out.certificate.objective, reference.certificate.objective);
                    assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
                    assert!(out.certificate.residuals.stationarity <= 1e-9);
                    assert_eq!(out.certificate.status, Status::Optimal);
                } else {
                    refused += 1;
                    assert!(!reference.certificate.working_set.is_empty());
                }
            }
        }
        assert!(
            checked > 10 && refused > 10,
            "{checked} checked, {refused} refused"
        );

        // A non-empty warm start is given to the solver even when the unconstrained
        // optimum is feasible: the answer is still the same.
        let state = TranslationalState::new(Vector3::new(0.01, 0.0, 0.0), Vector3::zeros());
        let (f, bounds) = axis_problem(&mpc, Axis::X, &state, &Vector3::zeros());
        let mut warm = WorkingSet::<N, N>::empty();
        warm.bounds[3] = Activity::Upper;
        let mut qp = AxisQp::new(c, Axis::X, FallbackSettings::default()).unwrap();
        let with_warm = *qp.solve(c, Axis::X, &f, &bounds, Some(&warm)).unwrap();
        assert!(!qp.answered_unconstrained());
        assert!(with_warm.certificate.working_set.is_empty());
        assert!(with_warm.certificate.iterations > 0);
        let cold = *qp.solve(c, Axis::X, &f, &bounds, None).unwrap();
        assert!(qp.answered_unconstrained());
        assert_eq!(qp.primary_outcome(), (Status::Optimal, 0));
        assert!((cold.x - with_warm.x).amax() <= 1e-12);
    }

    #[test]
    fn an_unfactorized_axis_refuses_to_solve() {
        let mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
        let c = mpc.condensing();
        let state = TranslationalState::new(Vector3::new(0.01, 0.0, 0.0), Vector3::zeros());
        let (f, bounds) = axis_problem(&mpc, Axis::Y, &state, &Vector3::zeros());
        let mut qp = AxisQp::<f64, N>::unfactorized(FallbackSettings::default());
        assert!(!qp.is_factorized());
        assert_eq!(
            qp.solve(c, Axis::Y, &f, &bounds, None).err(),
            Some(QpError::NotFactorized)
        );
        qp.reinit(c, Axis::Y, FallbackSettings::default()).unwrap();
        assert!(qp.solve(c, Axis::Y, &f, &bounds, None).is_ok());
        // A rejected setting leaves it unfactorized.
        let mut bad = FallbackSettings::default();
        bad.active_set.max_iterations = 0;
        assert!(qp.reinit(c, Axis::Y, bad).is_err());
        assert_eq!(
            qp.solve(c, Axis::Y, &f, &bounds, None).err(),
            Some(QpError::NotFactorized)
        );
    }

    #[test]
    fn worst_status_wins() {
        assert_eq!(
            worse(Status::Optimal, Status::MaxIterations),
            Status::MaxIterations
        );
        assert_eq!(
            worse(Status::NumericalError, Status::MaxIterations),
            Status::NumericalError
        );
        assert_eq!(
            worse(Status::NumericalError, Status::PrimalInfeasible),
            Status::PrimalInfeasible
        );
        assert_eq!(
            worse(Status::PrimalInfeasible, Status::Optimal),
            Status::PrimalInfeasible
        );
        assert_eq!(worse(Status::Optimal, Status::Optimal), Status::Optimal);
        assert!(larger(f64::NAN, 1.0).is_nan());
        assert!(larger(1.0, f64::NAN).is_nan());
        assert_eq!(larger(1.0, 2.0), 2.0);
    }
}
