//! The structure-exploiting solve of the condensed QP of eq. (10): three per-axis sub-QPs.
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
//! [`StructuredSolver`] holds one fixed-size `kestrel-qp` solver per axis (`N = 20`
//! variables and 20 rate rows for the paper, instead of 60 and 60) and implements the same
//! [`QpSolver`] interface as the dense solver on the full `3N` problem, so it is a drop-in
//! replacement: same `f`, same bounds, same warm-start working set (split per axis, so each
//! axis keeps its own factors and reuses them when its working set did not change). The
//! dense 60-variable path stays the reference; the tests of this module check that both
//! give the same solution (1e-9 in f64).
//!
//! Cost: a dual active-set iteration costs `O(n²)` in the number of variables `n`, so an
//! axis iteration costs about a ninth of a dense one, and the three axes together need the
//! same number of iterations as the dense problem (the dense method adds and drops the
//! same constraints, interleaved).
//!
//! Unconstrained check: an axis started cold or warm from an empty working set is first
//! evaluated at its unconstrained optimum `u_a = −H_a⁻¹ f_a` (the inverse is precomputed
//! by [`Condensing`]); when that point satisfies every bound of the axis (box and
//! increments `D u_a`, checked exactly) it is the unique solution, and it is returned with
//! zero iterations and an empty working set without calling the axis solver. This is the
//! point where the dual active-set method starts and, with nothing violated, stops; the
//! check costs two `N × N` products per axis (`H_a⁻¹ f_a`, and `H_a u_a + f_a` for the
//! stationarity residual of the certificate) instead of the solver's full setup and
//! certification. Hover and most cruise ticks take this path.
//!
//! Real-time: no heap, no panics; the per-axis iteration caps bound the time as in
//! `kestrel-qp` (three solves of at most `max_iterations` iterations each). Memory: the
//! three solvers plus two `N × N` matrices per axis (`H_a`, `H_a⁻¹`) and the answers.
//!
//! # Example
//! ```
//! use kestrel_mpc::structured::StructuredSolver;
//! use kestrel_mpc::{MpcSettings, PaperMpc, ReferencePreview, TranslationalState};
//! use kestrel_qp::{ActiveSetSettings, Bounds, QpSolver};
//! use nalgebra::Vector3;
//!
//! let mpc = PaperMpc::<f64>::new(MpcSettings::default())?;
//! let mut solver =
//!     StructuredSolver::<_, f64, 20, 60>::active_set(mpc.condensing(), ActiveSetSettings::default())?;
//! // A 3 m step: acceleration and rate limits are active.
//! let state = TranslationalState::new(Vector3::new(-3.0, 0.0, 0.0), Vector3::zeros());
//! let preview = ReferencePreview::hold(Vector3::zeros());
//! let qp = mpc.condensed_qp(&state, &Vector3::zeros(), &preview)?;
//! let b = qp.bounds;
//! let bounds = Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
//! let solution = solver.solve(&qp.linear, &bounds, None)?;
//! assert!(solution.is_optimal());
//! assert!(solution.x[0] > 0.0 && solution.x[0] <= 0.8 + 1e-12); // first rate row
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```

use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, Bounds, Certificate,
    FallbackSettings, FallbackSolver, KktResiduals, QpError, QpSolver, Solution, SolverKind,
    Status, WorkingSet,
};
use nalgebra::{RealField, SMatrix, SVector};

use crate::condense::{Axis, Condensing};
use crate::controller::MpcSolver;
use crate::kernels::tr_mul;

/// The condensed QP of eq. (10) solved as three independent per-axis QPs, each by its own
/// solver `S` (`HORIZON` variables and `HORIZON` rate rows); see the [module docs](self).
///
/// `NV = 3 · HORIZON` is the size of the full problem it stands in for (a mismatch fails
/// to compile). Build it with [`StructuredSolver::active_set`],
/// [`StructuredSolver::fallback`], [`StructuredSolver::admm`] or, for solvers set up by
/// hand, [`StructuredSolver::from_axis_solvers`].
#[derive(Debug, Clone)]
pub struct StructuredSolver<S, T, const HORIZON: usize, const NV: usize> {
    axes: [S; 3],
    /// `H_a` of each axis.
    hessian: [SMatrix<T, HORIZON, HORIZON>; 3],
    /// `H_a⁻¹` of each axis (for the unconstrained check).
    hessian_inverse: [SMatrix<T, HORIZON, HORIZON>; 3],
    /// The answer of each axis in the last solve.
    axis_solutions: [Solution<T, HORIZON, HORIZON>; 3],
    /// Which axes the unconstrained check answered in the last solve (their solver was not
    /// called).
    checked: [bool; 3],
    /// `false` for [`MpcSolver::unfactorized`] and during or after a failed
    /// [`MpcSolver::reinit_for`]: every solve then returns [`QpError::NotFactorized`].
    factorized: bool,
    solution: Solution<T, NV, NV>,
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize>
    StructuredSolver<ActiveSetSolver<T, HORIZON, HORIZON>, T, HORIZON, NV>
{
    /// One dual active-set solver per axis, factorized once from the per-axis blocks.
    ///
    /// # Errors
    /// As [`ActiveSetSolver::new`].
    pub fn active_set(
        condensing: &Condensing<T, HORIZON>,
        settings: ActiveSetSettings<T>,
    ) -> Result<Self, QpError> {
        let rate = condensing.axis_rate_matrix();
        let [x, y, z] = Axis::ALL
            .map(|axis| ActiveSetSolver::new(condensing.axis_hessian(axis), &rate, settings));
        Ok(Self::from_axis_solvers(condensing, [x?, y?, z?]))
    }
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize>
    StructuredSolver<FallbackSolver<T, HORIZON, HORIZON>, T, HORIZON, NV>
{
    /// One composed solver (active set, ADMM when it cannot finish) per axis, as the dense
    /// [`Mpc`](crate::Mpc) uses on the full problem.
    ///
    /// # Errors
    /// As [`FallbackSolver::new`].
    pub fn fallback(
        condensing: &Condensing<T, HORIZON>,
        settings: FallbackSettings<T>,
    ) -> Result<Self, QpError> {
        let rate = condensing.axis_rate_matrix();
        let [x, y, z] = Axis::ALL
            .map(|axis| FallbackSolver::new(condensing.axis_hessian(axis), &rate, settings));
        Ok(Self::from_axis_solvers(condensing, [x?, y?, z?]))
    }
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize> MpcSolver<T, HORIZON, NV>
    for StructuredSolver<FallbackSolver<T, HORIZON, HORIZON>, T, HORIZON, NV>
{
    /// Three unfactorized axis solvers and zero blocks: every solve fails with
    /// [`QpError::NotFactorized`] (the unconstrained check does not run either) until
    /// [`MpcSolver::reinit_for`] succeeds.
    fn unfactorized(settings: FallbackSettings<T>) -> Self {
        Self {
            axes: [
                FallbackSolver::unfactorized(settings),
                FallbackSolver::unfactorized(settings),
                FallbackSolver::unfactorized(settings),
            ],
            hessian: [SMatrix::zeros(); 3],
            hessian_inverse: [SMatrix::zeros(); 3],
            axis_solutions: [Solution::zeroed(); 3],
            checked: [false; 3],
            factorized: false,
            solution: Solution::zeroed(),
        }
    }

    // Out of line, as `unfactorized`.
    #[inline(never)]
    fn reinit_for(
        &mut self,
        condensing: &Condensing<T, HORIZON>,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        settings.validate()?;
        // Marked unfactorized until every axis is rebuilt: a failure on a later axis must
        // not leave a solver that answers with a mix of old and new blocks.
        self.factorized = false;
        let rate = condensing.axis_rate_matrix();
        for axis in Axis::ALL {
            let i = axis as usize;
            let block = condensing.axis_hessian(axis);
            self.axes[i].reinit(block, &rate, settings)?;
            self.hessian[i] = *block;
            self.hessian_inverse[i] = *condensing.axis_hessian_inverse(axis);
        }
        self.factorized = true;
        self.axis_solutions = [Solution::zeroed(); 3];
        self.checked = [false; 3];
        self.solution = Solution::zeroed();
        Ok(())
    }

    /// The worst active-set status over the axes whose solver ran (an axis answered by the
    /// unconstrained check counts as optimal in 0 iterations) and the summed iterations.
    fn primary_outcome(&self) -> (Status, usize) {
        let mut outcome = (Status::Optimal, 0usize);
        for (solver, &checked) in self.axes.iter().zip(self.checked.iter()) {
            if !checked {
                let (status, iterations) = solver.primary_outcome();
                outcome = (worse(outcome.0, status), outcome.1 + iterations);
            }
        }
        outcome
    }
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize>
    StructuredSolver<AdmmSolver<T, HORIZON, HORIZON>, T, HORIZON, NV>
{
    /// One ADMM solver per axis.
    ///
    /// # Errors
    /// As [`AdmmSolver::new`].
    pub fn admm(
        condensing: &Condensing<T, HORIZON>,
        settings: AdmmSettings<T>,
    ) -> Result<Self, QpError> {
        let rate = condensing.axis_rate_matrix();
        let [x, y, z] =
            Axis::ALL.map(|axis| AdmmSolver::new(condensing.axis_hessian(axis), &rate, settings));
        Ok(Self::from_axis_solvers(condensing, [x?, y?, z?]))
    }
}

impl<S, T: RealField + Copy, const HORIZON: usize, const NV: usize>
    StructuredSolver<S, T, HORIZON, NV>
{
    /// Wraps three per-axis solvers, in the order x, y, z. Each must have been built with
    /// its axis' Hessian block ([`Condensing::axis_hessian`]) and the rate block
    /// ([`Condensing::axis_rate_matrix`]) of `condensing`, from which the blocks and their
    /// inverses for the unconstrained check are copied.
    pub fn from_axis_solvers(condensing: &Condensing<T, HORIZON>, axes: [S; 3]) -> Self {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        Self {
            axes,
            hessian: Axis::ALL.map(|axis| *condensing.axis_hessian(axis)),
            hessian_inverse: Axis::ALL.map(|axis| *condensing.axis_hessian_inverse(axis)),
            axis_solutions: [Solution::zeroed(); 3],
            checked: [false; 3],
            factorized: true,
            solution: Solution::zeroed(),
        }
    }

    /// Whether the unconstrained check answered `axis` in the last solve (its solver was
    /// then not called).
    pub fn answered_unconstrained(&self, axis: Axis) -> bool {
        self.checked[axis as usize]
    }

    /// The per-axis solvers (x, y, z), e.g. for their outcomes. An axis answered by the
    /// unconstrained check did not call its solver.
    pub fn axis_solvers(&self) -> &[S; 3] {
        &self.axes
    }

    /// The solver of one axis.
    pub fn axis_solver(&self, axis: Axis) -> &S {
        &self.axes[axis as usize]
    }

    /// The answer of one axis in the last solve (from its solver or the unconstrained
    /// check).
    pub fn axis_solution(&self, axis: Axis) -> &Solution<T, HORIZON, HORIZON> {
        &self.axis_solutions[axis as usize]
    }

    /// The combined answer of the last solve (see [`QpSolver::solve`] for its certificate).
    pub fn solution(&self) -> &Solution<T, NV, NV> {
        &self.solution
    }
}

/// The block of `axis` of a full working set.
pub fn axis_working_set<const HORIZON: usize, const NV: usize>(
    full: &WorkingSet<NV, NV>,
    axis: Axis,
) -> WorkingSet<HORIZON, HORIZON> {
    const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
    let offset = axis as usize * HORIZON;
    let mut block = WorkingSet::empty();
    for (dst, src) in block.bounds.iter_mut().zip(full.bounds.iter().skip(offset)) {
        *dst = *src;
    }
    for (dst, src) in block.rows.iter_mut().zip(full.rows.iter().skip(offset)) {
        *dst = *src;
    }
    block
}

/// The unconstrained check of one axis: if `u = −H⁻¹ f` satisfies the box and the
/// increment rows `(D u)_0 = u_0`, `(D u)_j = u_j − u_{j−1}` of `bounds` exactly, writes
/// it with its certificate into `out` and returns `true`. A NaN fails every comparison, so
/// it is left to the solver.
fn unconstrained_answer<T: RealField + Copy, const N: usize>(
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

/// Entries `offset..offset + N` of `v` (zeros if out of range, which the const checks rule
/// out).
#[inline]
fn block<T: RealField + Copy, const N: usize, const NV: usize>(
    v: &SVector<T, NV>,
    offset: usize,
) -> SVector<T, N> {
    let mut out = SVector::<T, N>::zeros();
    if let Some(src) = v.as_slice().get(offset..offset + N) {
        out.as_mut_slice().copy_from_slice(src);
    }
    out
}

/// Writes `src` into entries `offset..offset + N` of `dst`.
#[inline]
fn put_block<T: RealField + Copy, const N: usize, const NV: usize>(
    dst: &mut SVector<T, NV>,
    offset: usize,
    src: &SVector<T, N>,
) {
    if let Some(d) = dst.as_mut_slice().get_mut(offset..offset + N) {
        d.copy_from_slice(src.as_slice());
    }
}

/// The larger of two residuals, NaN if either is NaN (a comparison, not `max`, which on a
/// Cortex-M4F is a library call and would also hide a NaN).
#[inline]
fn larger<T: RealField + Copy>(a: T, b: T) -> T {
    #[allow(clippy::eq_op)]
    let a_is_nan = a != a;
    if a_is_nan || a > b { a } else { b }
}

/// The worse of two statuses: infeasible, then numerical error, then iteration cap.
fn worse(a: Status, b: Status) -> Status {
    let rank = |s: Status| match s {
        Status::PrimalInfeasible => 3,
        Status::NumericalError => 2,
        Status::MaxIterations => 1,
        _ => 0,
    };
    if rank(b) > rank(a) { b } else { a }
}

impl<S, T, const HORIZON: usize, const NV: usize> QpSolver<T, NV, NV>
    for StructuredSolver<S, T, HORIZON, NV>
where
    S: QpSolver<T, HORIZON, HORIZON>,
    T: RealField + Copy,
{
    /// Solves the full problem axis by axis. `f`, `bounds` and `warm_start` are those of
    /// the full `NV`-variable QP, in the per-axis block ordering of
    /// [`variable_index`](crate::variable_index); the warm start is split per axis, and an
    /// axis with an empty (or no) warm start goes through the unconstrained check of the
    /// [module docs](self) first.
    ///
    /// The combined [`Certificate`]: `status` is the worst axis status
    /// (`PrimalInfeasible`, then `NumericalError`, then `MaxIterations`, else `Optimal`);
    /// `solver` is [`SolverKind::ActiveSet`] only when no axis was answered by ADMM;
    /// `iterations` and `objective` are the sums over the axes; the residuals are the
    /// largest axis residuals (the residuals of the full problem, since the blocks are
    /// disjoint); the working set is the three axis working sets side by side.
    ///
    /// # Errors
    /// [`QpError::NotFactorized`] for a solver built by [`MpcSolver::unfactorized`] (or
    /// left by a failed [`MpcSolver::reinit_for`]); [`QpError::NonFiniteLinearCost`] or
    /// [`QpError::NonFiniteBound`], checked on the full data before any axis is solved.
    fn solve(
        &mut self,
        f: &SVector<T, NV>,
        bounds: &Bounds<T, NV, NV>,
        warm_start: Option<&WorkingSet<NV, NV>>,
    ) -> Result<&Solution<T, NV, NV>, QpError> {
        if !self.factorized {
            return Err(QpError::NotFactorized);
        }
        if !f.iter().all(|v| v.is_finite()) {
            return Err(QpError::NonFiniteLinearCost);
        }
        bounds.validate()?;
        let zero = T::zero();
        let out = &mut self.solution;
        let mut status = Status::Optimal;
        let mut all_active_set = true;
        let mut iterations = 0usize;
        let mut objective = zero;
        let mut residuals = KktResiduals {
            stationarity: zero,
            primal: zero,
            complementarity: zero,
        };
        let matrices = self.hessian.iter().zip(self.hessian_inverse.iter());
        let axes = Axis::ALL
            .into_iter()
            .zip(self.axes.iter_mut())
            .zip(self.axis_solutions.iter_mut())
            .zip(matrices);
        for (((axis, solver), sol), (hessian, hessian_inverse)) in axes {
            let offset = axis as usize * HORIZON;
            let axis_f = block::<T, HORIZON, NV>(f, offset);
            let axis_bounds = Bounds::new(
                block::<T, HORIZON, NV>(&bounds.lower, offset),
                block::<T, HORIZON, NV>(&bounds.upper, offset),
                block::<T, HORIZON, NV>(&bounds.row_lower, offset),
                block::<T, HORIZON, NV>(&bounds.row_upper, offset),
            );
            let axis_warm = warm_start.map(|w| axis_working_set::<HORIZON, NV>(w, axis));
            let nothing_active = axis_warm.as_ref().is_none_or(|w| w.is_empty());
            let checked = nothing_active
                && unconstrained_answer(hessian, hessian_inverse, &axis_f, &axis_bounds, sol);
            self.checked[axis as usize] = checked;
            if !checked {
                *sol = *solver.solve(&axis_f, &axis_bounds, axis_warm.as_ref())?;
            }
            put_block(&mut out.x, offset, &sol.x);
            put_block(&mut out.bound_duals, offset, &sol.bound_duals);
            put_block(&mut out.row_duals, offset, &sol.row_duals);
            let cert = &sol.certificate;
            let ws = &cert.working_set;
            let full = &mut out.certificate.working_set;
            if let Some(dst) = full.bounds.get_mut(offset..offset + HORIZON) {
                dst.copy_from_slice(&ws.bounds);
            }
            if let Some(dst) = full.rows.get_mut(offset..offset + HORIZON) {
                dst.copy_from_slice(&ws.rows);
            }
            status = worse(status, cert.status);
            all_active_set &= cert.solver != SolverKind::Admm;
            iterations += cert.iterations;
            objective += cert.objective;
            residuals.stationarity = larger(residuals.stationarity, cert.residuals.stationarity);
            residuals.primal = larger(residuals.primal, cert.residuals.primal);
            residuals.complementarity =
                larger(residuals.complementarity, cert.residuals.complementarity);
        }
        let cert = &mut out.certificate;
        cert.status = status;
        cert.solver = if all_active_set {
            SolverKind::ActiveSet
        } else {
            SolverKind::Admm
        };
        cert.iterations = iterations;
        cert.objective = objective;
        cert.residuals = residuals;
        Ok(&self.solution)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::controller::{PAPER_HORIZON, PaperMpc, shifted_working_set};
    use crate::reference::{ReferencePreview, TranslationalState};
    use crate::settings::MpcSettings;
    use kestrel_qp::Activity;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    const N: usize = PAPER_HORIZON;
    const NV: usize = 3 * PAPER_HORIZON;

    /// Runs `f` on a thread with a large stack: the 60-variable solvers are big values and
    /// unoptimized test builds keep several copies of them on the stack.
    fn with_large_stack<F: FnOnce() + Send + 'static>(f: F) {
        let handle = std::thread::Builder::new()
            .stack_size(64 << 20)
            .spawn(f)
            .unwrap();
        if let Err(panic) = handle.join() {
            std::panic::resume_unwind(panic);
        }
    }

    fn settings(position_weight: f64) -> MpcSettings<f64> {
        MpcSettings {
            position_weight: [position_weight; 3],
            ..MpcSettings::default()
        }
    }

    /// The dense 60-variable QP of one tick and its bounds.
    fn dense_qp(
        mpc: &PaperMpc<f64>,
        state: &TranslationalState<f64>,
        last: &Vector3<f64>,
        preview: &ReferencePreview<f64, N>,
    ) -> (SVector<f64, NV>, Bounds<f64, NV, NV>) {
        let qp = mpc.condensed_qp(state, last, preview).unwrap();
        let b = qp.bounds;
        (
            qp.linear,
            Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper),
        )
    }

    fn active_set_split(
        mpc: &PaperMpc<f64>,
    ) -> StructuredSolver<ActiveSetSolver<f64, N, N>, f64, N, NV> {
        StructuredSolver::active_set(mpc.condensing(), ActiveSetSettings::default()).unwrap()
    }

    fn dense_solver(mpc: &PaperMpc<f64>) -> ActiveSetSolver<f64, NV, NV> {
        ActiveSetSolver::new(
            &mpc.hessian(),
            &mpc.rate_matrix(),
            ActiveSetSettings::default(),
        )
        .unwrap()
    }

    fn assert_same_point(a: &SVector<f64, NV>, b: &SVector<f64, NV>) {
        for i in 0..NV {
            assert!(
                (a[i] - b[i]).abs() <= 1e-9 * (1.0 + b[i].abs()),
                "u[{i}]: {} vs {}",
                a[i],
                b[i]
            );
        }
    }

    fn assert_same_objective(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }

    fn preview_ramp(start: [f64; 3], velocity: [f64; 3], ts: f64) -> ReferencePreview<f64, N> {
        let (p0, v) = (Vector3::from(start), Vector3::from(velocity));
        ReferencePreview::from_fn(|i| (p0 + v * (ts * (i + 1) as f64), v))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// On random states, references and last inputs (many constraints active), the
        /// structured path and the dense 60-variable path give the same point and objective.
        #[test]
        fn structured_equals_dense_on_random_problems(
            position in prop::array::uniform3(-5.0..5.0_f64),
            velocity in prop::array::uniform3(-3.0..3.0_f64),
            last in prop::array::uniform3(-5.0..5.0_f64),
            ref_start in prop::array::uniform3(-2.0..2.0_f64),
            ref_velocity in prop::array::uniform3(-2.0..2.0_f64),
            stiff in any::<bool>(),
        ) {
            with_large_stack(move || {
                check_random_problem(position, velocity, last, ref_start, ref_velocity, stiff);
            });
        }
    }

    /// On a random state, reference and last input (many constraints active), the
    /// structured path and the dense 60-variable path give the same point and objective.
    fn check_random_problem(
        position: [f64; 3],
        velocity: [f64; 3],
        last: [f64; 3],
        ref_start: [f64; 3],
        ref_velocity: [f64; 3],
        stiff: bool,
    ) {
        let mpc = PaperMpc::<f64>::new(settings(if stiff { 100.0 } else { 10.0 })).unwrap();
        let state = TranslationalState::new(Vector3::from(position), Vector3::from(velocity));
        let preview = preview_ramp(ref_start, ref_velocity, 0.02);
        let (f, bounds) = dense_qp(&mpc, &state, &Vector3::from(last), &preview);

        let mut dense = dense_solver(&mpc);
        let reference = *dense.solve(&f, &bounds, None).unwrap();
        assert!(reference.is_optimal());

        let mut structured = active_set_split(&mpc);
        let split = *structured.solve(&f, &bounds, None).unwrap();
        assert!(split.is_optimal());
        assert_same_point(&split.x, &reference.x);
        assert_same_objective(split.certificate.objective, reference.certificate.objective);
        assert!(split.certificate.residuals.primal <= 1e-9);
        assert!(split.certificate.residuals.stationarity <= 1e-8);

        // The composed per-axis solver answers with the active set and agrees too.
        let mut composed = StructuredSolver::<_, f64, N, NV>::fallback(
            mpc.condensing(),
            FallbackSettings::default(),
        )
        .unwrap();
        let c = *composed.solve(&f, &bounds, None).unwrap();
        assert_eq!(c.certificate.solver, SolverKind::ActiveSet);
        assert_same_point(&c.x, &reference.x);
    }

    #[test]
    fn combined_certificate_is_the_union_of_the_axes() {
        with_large_stack(|| {
            let mpc = PaperMpc::<f64>::new(settings(100.0)).unwrap();
            let state =
                TranslationalState::new(Vector3::new(-4.0, 3.0, 0.5), Vector3::new(1.0, 0.0, -1.0));
            let preview = ReferencePreview::hold(Vector3::zeros());
            let (f, bounds) = dense_qp(&mpc, &state, &Vector3::new(0.5, -0.5, 0.0), &preview);
            let mut structured = StructuredSolver::<_, f64, N, NV>::active_set(
                mpc.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let split = *structured.solve(&f, &bounds, None).unwrap();
            let mut iterations = 0;
            let mut objective = 0.0;
            for axis in Axis::ALL {
                let axis_sol = structured.axis_solution(axis);
                iterations += axis_sol.certificate.iterations;
                objective += axis_sol.certificate.objective;
                let offset = axis as usize * N;
                for i in 0..N {
                    assert_eq!(split.x[offset + i], axis_sol.x[i]);
                    assert_eq!(
                        split.certificate.working_set.bounds[offset + i],
                        axis_sol.certificate.working_set.bounds[i]
                    );
                    assert_eq!(
                        split.certificate.working_set.rows[offset + i],
                        axis_sol.certificate.working_set.rows[i]
                    );
                }
            }
            assert_eq!(split.certificate.iterations, iterations);
            assert_eq!(split.certificate.objective, objective);
            // A 4 m step on the stiff weighting: many bounds and rate rows are active.
            assert!(
                split.certificate.working_set.len() >= 20,
                "{}",
                split.certificate.working_set.len()
            );
            // Objective of the combined point on the full H.
            let h = mpc.hessian();
            let full = 0.5 * split.x.dot(&(h * split.x)) + f.dot(&split.x);
            assert_same_objective(split.certificate.objective, full);
        });
    }

    /// A receding-horizon sequence on the prediction model: the structured path warm started
    /// per axis from the shifted working set gives the dense cold answers, and its warm
    /// starts cost fewer iterations in total than cold starts.
    #[test]
    fn warm_started_sequence_matches_the_dense_path() {
        with_large_stack(|| {
            let mpc = PaperMpc::<f64>::new(settings(100.0)).unwrap();
            let ts = mpc.settings().sample_time;
            let mut dense = dense_solver(&mpc);
            let mut warm = StructuredSolver::<_, f64, N, NV>::active_set(
                mpc.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let mut cold = warm.clone();
            let mut state =
                TranslationalState::new(Vector3::new(-3.0, 2.0, -1.0), Vector3::zeros());
            let preview = ReferencePreview::hold(Vector3::zeros());
            let mut last = Vector3::zeros();
            let mut warm_start: Option<WorkingSet<NV, NV>> = None;
            let (mut warm_iterations, mut cold_iterations) = (0, 0);
            for _ in 0..40 {
                let (f, bounds) = dense_qp(&mpc, &state, &last, &preview);
                let reference = *dense.solve(&f, &bounds, None).unwrap();
                let w = *warm.solve(&f, &bounds, warm_start.as_ref()).unwrap();
                let c = *cold.solve(&f, &bounds, None).unwrap();
                assert!(w.is_optimal() && c.is_optimal());
                assert_same_point(&w.x, &reference.x);
                assert_same_point(&c.x, &reference.x);
                warm_iterations += w.certificate.iterations;
                cold_iterations += c.certificate.iterations;
                warm_start = Some(shifted_working_set::<N, NV>(&w.certificate.working_set));
                // Apply the first input to the model, eq. (9).
                for axis in Axis::ALL {
                    let a = axis as usize;
                    let u = w.x[a * N];
                    state.position[a] += ts * state.velocity[a] + 0.5 * ts * ts * u;
                    state.velocity[a] += ts * u;
                    last[a] = u;
                }
            }
            assert!(
                warm_iterations < cold_iterations,
                "warm {warm_iterations} vs cold {cold_iterations}"
            );
        });
    }

    #[test]
    fn f32_structured_matches_f64_dense() {
        with_large_stack(|| {
            let mpc64 = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let mpc32 = PaperMpc::<f32>::new(MpcSettings {
                position_weight: [10.0; 3],
                ..MpcSettings::default()
            })
            .unwrap();
            let state =
                TranslationalState::new(Vector3::new(2.5, -1.0, 0.5), Vector3::new(0.0, 0.5, 0.0));
            let preview = ReferencePreview::hold(Vector3::zeros());
            let last = Vector3::new(0.0, 0.2, -0.1);
            let (f, bounds) = dense_qp(&mpc64, &state, &last, &preview);
            let reference = *dense_solver(&mpc64).solve(&f, &bounds, None).unwrap();

            let qp = mpc32
                .condensed_qp(
                    &TranslationalState::new(state.position.cast(), state.velocity.cast()),
                    &last.cast(),
                    &ReferencePreview::hold(Vector3::zeros()),
                )
                .unwrap();
            let b = qp.bounds;
            let bounds32 = Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
            let mut structured = StructuredSolver::<_, f32, N, NV>::active_set(
                mpc32.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let split = *structured.solve(&qp.linear, &bounds32, None).unwrap();
            assert!(split.is_optimal());
            let x = split.x.cast::<f64>();
            assert!((x - reference.x).amax() <= 1e-3 * (1.0 + reference.x.amax()));
            let obj = f64::from(split.certificate.objective);
            let ref_obj = reference.certificate.objective;
            assert!(
                (obj - ref_obj).abs() <= 1e-4 * (1.0 + ref_obj.abs()),
                "{obj} vs {ref_obj}"
            );
        });
    }

    #[test]
    fn hover_has_nothing_active_and_the_unconstrained_answer() {
        with_large_stack(|| {
            let mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let state = TranslationalState::new(
                Vector3::new(0.01, 0.0, -0.02),
                Vector3::new(0.0, 0.01, 0.0),
            );
            let preview = ReferencePreview::hold(Vector3::zeros());
            let (f, bounds) = dense_qp(&mpc, &state, &Vector3::zeros(), &preview);
            let mut structured = StructuredSolver::<_, f64, N, NV>::active_set(
                mpc.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let split = *structured.solve(&f, &bounds, None).unwrap();
            assert!(split.certificate.working_set.is_empty());
            assert_same_point(&split.x, &mpc.condensing().unconstrained_solution(&f));
        });
    }

    #[test]
    fn non_finite_data_is_rejected_before_any_axis_is_solved() {
        with_large_stack(|| {
            let mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let preview = ReferencePreview::hold(Vector3::zeros());
            let state = TranslationalState::new(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros());
            let (f, bounds) = dense_qp(&mpc, &state, &Vector3::zeros(), &preview);
            let mut structured = StructuredSolver::<_, f64, N, NV>::active_set(
                mpc.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let mut bad_f = f;
            bad_f[NV - 1] = f64::NAN;
            assert_eq!(
                structured.solve(&bad_f, &bounds, None).err(),
                Some(QpError::NonFiniteLinearCost)
            );
            // No axis was solved: the answers are still the initial (empty) ones.
            for axis in Axis::ALL {
                assert_eq!(
                    structured.axis_solution(axis).certificate.status,
                    Status::NumericalError
                );
            }
            let mut bad_bounds = bounds;
            bad_bounds.row_upper[0] = f64::INFINITY;
            assert_eq!(
                structured.solve(&f, &bad_bounds, None).err(),
                Some(QpError::NonFiniteBound)
            );
        });
    }

    #[test]
    fn an_infeasible_axis_makes_the_whole_problem_infeasible() {
        with_large_stack(|| {
            let mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let preview = ReferencePreview::hold(Vector3::zeros());
            let state = TranslationalState::new(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros());
            let (f, mut bounds) = dense_qp(&mpc, &state, &Vector3::zeros(), &preview);
            // Axis y, step 3: lower above upper.
            bounds.lower[N + 3] = 1.0;
            bounds.upper[N + 3] = -1.0;
            let mut structured = StructuredSolver::<_, f64, N, NV>::active_set(
                mpc.condensing(),
                ActiveSetSettings::default(),
            )
            .unwrap();
            let split = *structured.solve(&f, &bounds, None).unwrap();
            assert_eq!(split.certificate.status, Status::PrimalInfeasible);
            let mut dense = dense_solver(&mpc);
            assert_eq!(
                dense.solve(&f, &bounds, None).unwrap().certificate.status,
                Status::PrimalInfeasible
            );
        });
    }

    /// The unconstrained check answers exactly what the axis solver answers, and only
    /// when the unconstrained optimum is feasible; a non-empty warm start goes to the
    /// solver.
    #[test]
    fn unconstrained_check_agrees_with_the_axis_solver() {
        with_large_stack(|| {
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
                let (f, bounds) = dense_qp(
                    &mpc,
                    &state,
                    &Vector3::new(0.01, 0.0, -0.01),
                    &ReferencePreview::hold(Vector3::zeros()),
                );
                for axis in Axis::ALL {
                    let offset = axis as usize * N;
                    let axis_f = f.fixed_rows::<N>(offset).into_owned();
                    let axis_bounds = Bounds::new(
                        bounds.lower.fixed_rows::<N>(offset).into_owned(),
                        bounds.upper.fixed_rows::<N>(offset).into_owned(),
                        bounds.row_lower.fixed_rows::<N>(offset).into_owned(),
                        bounds.row_upper.fixed_rows::<N>(offset).into_owned(),
                    );
                    let mut solver = ActiveSetSolver::new(
                        c.axis_hessian(axis),
                        &rate,
                        ActiveSetSettings::default(),
                    )
                    .unwrap();
                    let reference = *solver.solve(&axis_f, &axis_bounds, None).unwrap();
                    let mut out = Solution::<f64, N, N>::zeroed();
                    let answered = unconstrained_answer(
                        c.axis_hessian(axis),
                        c.axis_hessian_inverse(axis),
                        &axis_f,
                        &axis_bounds,
                        &mut out,
                    );
                    if answered {
                        checked += 1;
                        assert!(reference.certificate.working_set.is_empty());
                        assert!((out.x - reference.x).amax() <= 1e-12 * (1.0 + reference.x.amax()));
                        assert_same_objective(
                            out.certificate.objective,
                            reference.certificate.objective,
                        );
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

            // A non-empty warm start of an axis is given to its solver even when the
            // unconstrained optimum is feasible: the answer is still the same.
            let state = TranslationalState::new(Vector3::new(0.01, 0.0, 0.0), Vector3::zeros());
            let (f, bounds) = dense_qp(
                &mpc,
                &state,
                &Vector3::zeros(),
                &ReferencePreview::hold(Vector3::zeros()),
            );
            let mut warm = WorkingSet::<NV, NV>::empty();
            warm.bounds[3] = Activity::Upper;
            let mut structured = active_set_split(&mpc);
            let split = *structured.solve(&f, &bounds, Some(&warm)).unwrap();
            assert!(split.certificate.working_set.is_empty());
            assert!(
                structured
                    .axis_solver(Axis::X)
                    .solution()
                    .certificate
                    .iterations
                    > 0
            );
            assert_same_point(&split.x, &c.unconstrained_solution(&f));
        });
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
    }

    #[test]
    fn axis_working_set_takes_the_block() {
        let mut full = WorkingSet::<NV, NV>::empty();
        full.bounds[N + 2] = Activity::Upper;
        full.rows[2 * N] = Activity::Lower;
        let y = axis_working_set::<N, NV>(&full, Axis::Y);
        let z = axis_working_set::<N, NV>(&full, Axis::Z);
        assert_eq!(y.bounds[2], Activity::Upper);
        assert_eq!(y.len(), 1);
        assert_eq!(z.rows[0], Activity::Lower);
        assert_eq!(z.len(), 1);
        assert!(axis_working_set::<N, NV>(&full, Axis::X).is_empty());
    }
}
