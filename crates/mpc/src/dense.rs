//! The dense `3N`-variable formulation of the condensed QP of eq. (10): the reference the
//! per-axis solve of [`Mpc`] is tested and benchmarked against, not a flight path.
//!
//! [`Mpc::condensed_qp`] forms the whole problem of one tick (`f`, the constant of eq. (10)
//! and the bounds, in the per-axis block ordering of [`variable_index`](crate::variable_index)),
//! [`Mpc::hessian`] and [`Mpc::rate_matrix`] its constant matrices, and [`dense_solver`]
//! factorizes a `kestrel-qp` [`FallbackSolver`] on it. [`full_vector`] and
//! [`full_working_set`] put the per-axis answers side by side in the same ordering.
//!
//! The sizes are const parameters checked at compile time (`NV == 3 · N`).

use kestrel_qp::{FallbackSettings, FallbackSolver, QpError, WorkingSet};
use nalgebra::{RealField, SMatrix, SVector, Vector3};

use crate::condense::{Axis, Condensing, QpBounds};
use crate::controller::{Mpc, check_inputs};
use crate::error::MpcError;
use crate::reference::{ReferencePreview, TranslationalState};

/// The dense solver: one `kestrel-qp` [`FallbackSolver`] (active set, ADMM on a cap) on
/// the full `NV`-variable problem.
pub type DenseQp<T, const NV: usize> = FallbackSolver<T, NV, NV>;

/// The condensed QP of one tick: `min ½ uᵀ H u + fᵀ u` subject to `bounds`, with eq. (10)
/// equal to the objective plus `constant`. `H` and `A` are [`Mpc::hessian`] and
/// [`Mpc::rate_matrix`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CondensedQp<T, const NV: usize> {
    /// Linear term `f`.
    pub linear: SVector<T, NV>,
    /// Constant `c` of eq. (10) not seen by the QP.
    pub constant: T,
    /// Acceleration box and rate-row bounds.
    pub bounds: QpBounds<T, NV>,
}

impl<T: RealField + Copy, const N: usize> Mpc<T, N> {
    /// The constant Hessian `H` of the dense QP (`NV × NV`, block diagonal).
    pub fn hessian<const NV: usize>(&self) -> SMatrix<T, NV, NV> {
        self.condensing().hessian::<NV>()
    }

    /// The constant rate-row matrix `A` of the dense QP (`NV × NV`, block diagonal).
    pub fn rate_matrix<const NV: usize>(&self) -> SMatrix<T, NV, NV> {
        self.condensing().rate_matrix::<NV>()
    }

    /// Forms the dense QP of one tick (`f`, constant, bounds) from the inputs of
    /// [`Mpc::step`], after the same checks (finite inputs, no overflow of the QP data).
    ///
    /// # Errors
    /// [`MpcError::NonFiniteState`], [`MpcError::NonFiniteLastAcceleration`],
    /// [`MpcError::NonFiniteReference`], [`MpcError::InputOverflow`].
    pub fn condensed_qp<const NV: usize>(
        &self,
        state: &TranslationalState<T>,
        last_acceleration: &Vector3<T>,
        preview: &ReferencePreview<T, N>,
    ) -> Result<CondensedQp<T, NV>, MpcError> {
        const { assert!(NV == 3 * N, "NV must equal 3 * N") };
        check_inputs(state, last_acceleration, preview)?;
        let condensing = self.condensing();
        let (linear, constant) = condensing.linear_term::<NV>(state, preview, last_acceleration);
        if !(linear.iter().all(|x| x.is_finite()) && constant.is_finite()) {
            return Err(MpcError::InputOverflow);
        }
        let settings = self.settings();
        let bounds = condensing.bounds::<NV>(
            &Vector3::from(settings.acceleration_min),
            &Vector3::from(settings.acceleration_max),
            &settings.increment_limit(),
            last_acceleration,
        );
        Ok(CondensedQp {
            linear,
            constant,
            bounds,
        })
    }
}

/// A dense solver factorized on the full problem of `condensing`.
///
/// # Errors
/// As [`FallbackSolver::reinit_from_fn`].
pub fn dense_solver<T: RealField + Copy, const N: usize, const NV: usize>(
    condensing: &Condensing<T, N>,
    settings: FallbackSettings<T>,
) -> Result<DenseQp<T, NV>, QpError> {
    const { assert!(NV == 3 * N, "NV must equal 3 * N") };
    let mut solver = FallbackSolver::unfactorized(settings);
    solver.reinit_from_fn(
        |i, j| condensing.hessian_entry::<NV>(i, j),
        |i, j| condensing.rate_matrix_entry::<NV>(i, j),
        settings,
    )?;
    Ok(solver)
}

/// Three per-axis vectors side by side (x, y, z).
pub fn full_vector<T: RealField + Copy, const N: usize, const NV: usize>(
    axes: &[SVector<T, N>; 3],
) -> SVector<T, NV> {
    const { assert!(NV == 3 * N, "NV must equal 3 * N") };
    let mut full = SVector::<T, NV>::zeros();
    for (axis, v) in Axis::ALL.into_iter().zip(axes.iter()) {
        full.fixed_rows_mut::<N>(axis as usize * N).copy_from(v);
    }
    full
}

/// The entries of `axis` of a full vector.
pub fn axis_vector<T: RealField + Copy, const N: usize, const NV: usize>(
    full: &SVector<T, NV>,
    axis: Axis,
) -> SVector<T, N> {
    const { assert!(NV == 3 * N, "NV must equal 3 * N") };
    full.fixed_rows::<N>(axis as usize * N).into_owned()
}

/// Three per-axis working sets side by side (x, y, z).
pub fn full_working_set<const N: usize, const NV: usize>(
    axes: &[WorkingSet<N, N>; 3],
) -> WorkingSet<NV, NV> {
    const { assert!(NV == 3 * N, "NV must equal 3 * N") };
    let mut full = WorkingSet::empty();
    for (axis, w) in Axis::ALL.into_iter().zip(axes.iter()) {
        let offset = axis as usize * N;
        if let Some(dst) = full.bounds.get_mut(offset..offset + N) {
            dst.copy_from_slice(&w.bounds);
        }
        if let Some(dst) = full.rows.get_mut(offset..offset + N) {
            dst.copy_from_slice(&w.rows);
        }
    }
    full
}

/// The block of `axis` of a full working set.
pub fn axis_working_set<const N: usize, const NV: usize>(
    full: &WorkingSet<NV, NV>,
    axis: Axis,
) -> WorkingSet<N, N> {
    const { assert!(NV == 3 * N, "NV must equal 3 * N") };
    let offset = axis as usize * N;
    let mut block = WorkingSet::empty();
    for (dst, src) in block.bounds.iter_mut().zip(full.bounds.iter().skip(offset)) {
        *dst = *src;
    }
    for (dst, src) in block.rows.iter_mut().zip(full.rows.iter().skip(offset)) {
        *dst = *src;
    }
    block
}

/// A full working set moved one sample forward in time, axis by axis
/// ([`crate::shifted_working_set`] on each block).
pub fn shifted_working_set<const N: usize, const NV: usize>(
    full: &WorkingSet<NV, NV>,
) -> WorkingSet<NV, NV> {
    let axes =
        Axis::ALL.map(|axis| crate::shifted_working_set(&axis_working_set::<N, NV>(full, axis)));
    full_working_set::<N, NV>(&axes)
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use crate::controller::{PAPER_HORIZON, PaperMpc, WarmStart, default_qp_settings};
    use crate::settings::MpcSettings;
    use kestrel_qp::{Bounds, QpSolver, SolverKind};
    use proptest::prelude::*;

    const N: usize = PAPER_HORIZON;
    const NV: usize = 3 * PAPER_HORIZON;

    /// Runs `f` on a thread with a large stack: unoptimized test builds keep several
    /// copies of the 60-variable solvers on the stack.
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

    /// The dense reference answer of one tick, solved cold: the point and eq. (10)'s cost.
    fn dense_answer(
        mpc: &PaperMpc<f64>,
        state: &TranslationalState<f64>,
        last: &Vector3<f64>,
        preview: &ReferencePreview<f64, N>,
    ) -> (SVector<f64, NV>, f64) {
        let qp = mpc.condensed_qp::<NV>(state, last, preview).unwrap();
        let b = qp.bounds;
        let bounds = Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
        let mut solver =
            dense_solver::<f64, N, NV>(mpc.condensing(), default_qp_settings()).unwrap();
        let answer = *solver.solve(&qp.linear, &bounds, None).unwrap();
        assert!(answer.is_optimal());
        (answer.x, answer.certificate.objective + qp.constant)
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

    fn assert_same_cost(a: f64, b: f64) {
        assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{a} vs {b}");
    }

    fn preview_ramp(start: [f64; 3], velocity: [f64; 3], ts: f64) -> ReferencePreview<f64, N> {
        let (p0, v) = (Vector3::from(start), Vector3::from(velocity));
        ReferencePreview::from_fn(|i| (p0 + v * (ts * (i + 1) as f64), v))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]

        /// On random states, references and last inputs (many constraints active), the
        /// per-axis MPC and the dense 60-variable reference give the same point and cost.
        #[test]
        fn per_axis_equals_dense_on_random_problems(
            position in prop::array::uniform3(-5.0..5.0_f64),
            velocity in prop::array::uniform3(-3.0..3.0_f64),
            last in prop::array::uniform3(-5.0..5.0_f64),
            ref_start in prop::array::uniform3(-2.0..2.0_f64),
            ref_velocity in prop::array::uniform3(-2.0..2.0_f64),
            stiff in any::<bool>(),
        ) {
            with_large_stack(move || {
                let mut mpc = PaperMpc::<f64>::new(settings(if stiff { 100.0 } else { 10.0 }))
                    .unwrap();
                let state =
                    TranslationalState::new(Vector3::from(position), Vector3::from(velocity));
                let preview = preview_ramp(ref_start, ref_velocity, 0.02);
                let last = Vector3::from(last);
                let (x, cost) = dense_answer(&mpc, &state, &last, &preview);
                let out = mpc.step(&state, &last, &preview).unwrap();
                assert_eq!(out.diagnostics.solver, SolverKind::ActiveSet);
                assert_same_point(&full_vector(mpc.planned_inputs()), &x);
                assert_same_cost(out.diagnostics.cost, cost);
                assert!(out.diagnostics.residuals.primal <= 1e-9);
                assert!(out.diagnostics.residuals.stationarity <= 1e-8);
            });
        }
    }

    /// The combined diagnostics are those of the three axes: iterations summed, active
    /// constraints counted over the axes.
    #[test]
    fn diagnostics_are_the_union_of_the_axes() {
        with_large_stack(|| {
            let mut mpc = PaperMpc::<f64>::new(settings(100.0)).unwrap();
            let state =
                TranslationalState::new(Vector3::new(-4.0, 3.0, 0.5), Vector3::new(1.0, 0.0, -1.0));
            let preview = ReferencePreview::hold(Vector3::zeros());
            let last = Vector3::new(0.5, -0.5, 0.0);
            let (x, cost) = dense_answer(&mpc, &state, &last, &preview);
            let out = mpc.step(&state, &last, &preview).unwrap();
            let (mut iterations, mut active) = (0, 0);
            for axis in Axis::ALL {
                let cert = &mpc.axis(axis).solution().certificate;
                iterations += cert.iterations;
                active += cert.working_set.len();
                assert_eq!(
                    mpc.planned_axis(axis),
                    &axis_vector::<f64, N, NV>(&full_vector(mpc.planned_inputs()), axis)
                );
            }
            assert_eq!(out.diagnostics.iterations, iterations);
            assert_eq!(out.diagnostics.active_constraints, active);
            // A 4 m step on the stiff weighting: many bounds and rate rows are active.
            assert!(active >= 20, "{active}");
            assert_same_point(&full_vector(mpc.planned_inputs()), &x);
            assert_same_cost(out.diagnostics.cost, cost);
        });
    }

    /// A receding-horizon sequence on the prediction model: every warm-start policy gives
    /// the dense cold answers, and warm starts cost fewer iterations in total than cold.
    #[test]
    fn warm_started_sequence_matches_the_dense_path() {
        with_large_stack(|| {
            let mut totals = Vec::new();
            for policy in [
                WarmStart::Cold,
                WarmStart::PreviousWorkingSet,
                WarmStart::ShiftedWorkingSet,
            ] {
                let mut mpc = PaperMpc::<f64>::new(settings(100.0)).unwrap();
                mpc.set_warm_start(policy);
                let ts = mpc.settings().sample_time;
                let mut state =
                    TranslationalState::new(Vector3::new(-3.0, 2.0, -1.0), Vector3::zeros());
                let preview = ReferencePreview::hold(Vector3::zeros());
                let mut last = Vector3::zeros();
                let mut iterations = 0;
                for _ in 0..40 {
                    let (x, _) = dense_answer(&mpc, &state, &last, &preview);
                    let out = mpc.step(&state, &last, &preview).unwrap();
                    assert_same_point(&full_vector(mpc.planned_inputs()), &x);
                    iterations += out.diagnostics.iterations;
                    // Apply the first input to the model, eq. (9).
                    for a in 0..3 {
                        let u = out.acceleration[a];
                        state.position[a] += ts * state.velocity[a] + 0.5 * ts * ts * u;
                        state.velocity[a] += ts * u;
                        last[a] = u;
                    }
                }
                totals.push(iterations);
            }
            assert!(totals[1] < totals[0], "{totals:?}");
            assert!(totals[2] < totals[0], "{totals:?}");
        });
    }

    #[test]
    fn f32_per_axis_matches_f64_dense() {
        with_large_stack(|| {
            let mpc64 = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let mut mpc32 = PaperMpc::<f32>::new(MpcSettings {
                position_weight: [10.0; 3],
                ..MpcSettings::default()
            })
            .unwrap();
            let state =
                TranslationalState::new(Vector3::new(2.5, -1.0, 0.5), Vector3::new(0.0, 0.5, 0.0));
            let preview = ReferencePreview::hold(Vector3::zeros());
            let last = Vector3::new(0.0, 0.2, -0.1);
            let (x, cost) = dense_answer(&mpc64, &state, &last, &preview);
            let out = mpc32
                .step(
                    &TranslationalState::new(state.position.cast(), state.velocity.cast()),
                    &last.cast(),
                    &ReferencePreview::hold(Vector3::zeros()),
                )
                .unwrap();
            let x32 = full_vector::<f32, N, NV>(mpc32.planned_inputs()).cast::<f64>();
            assert!((x32 - x).amax() <= 1e-3 * (1.0 + x.amax()));
            let cost32 = f64::from(out.diagnostics.cost);
            assert!(
                (cost32 - cost).abs() <= 1e-4 * (1.0 + cost.abs()),
                "{cost32} vs {cost}"
            );
        });
    }

    #[test]
    fn hover_has_nothing_active_and_the_unconstrained_answer() {
        with_large_stack(|| {
            let mut mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let state = TranslationalState::new(
                Vector3::new(0.01, 0.0, -0.02),
                Vector3::new(0.0, 0.01, 0.0),
            );
            let preview = ReferencePreview::hold(Vector3::zeros());
            let qp = mpc
                .condensed_qp::<NV>(&state, &Vector3::zeros(), &preview)
                .unwrap();
            let out = mpc.step(&state, &Vector3::zeros(), &preview).unwrap();
            assert_eq!(out.diagnostics.active_constraints, 0);
            assert_eq!(out.diagnostics.iterations, 0);
            assert!(
                Axis::ALL
                    .iter()
                    .all(|&a| mpc.axis(a).answered_unconstrained())
            );
            assert_same_point(
                &full_vector(mpc.planned_inputs()),
                &mpc.condensing().unconstrained_solution(&qp.linear),
            );
        });
    }

    /// Overflowing data is rejected before any axis is solved; an unfactorized MPC faults.
    #[test]
    fn bad_data_is_rejected_before_any_axis_is_solved() {
        with_large_stack(|| {
            let mut mpc = PaperMpc::<f64>::new(settings(10.0)).unwrap();
            let preview = ReferencePreview::hold(Vector3::zeros());
            let huge = TranslationalState::new(Vector3::new(1e300, 1.0, 1.0), Vector3::zeros());
            let fault = mpc.step(&huge, &Vector3::zeros(), &preview).unwrap_err();
            assert_eq!(fault.error, MpcError::InputOverflow);
            // No axis was solved: the answers are still the initial (empty) ones.
            for axis in Axis::ALL {
                assert_eq!(
                    mpc.axis(axis).solution().certificate.status,
                    kestrel_qp::Status::NumericalError
                );
            }
            let mut placeholder = PaperMpc::<f64>::unconfigured(settings(10.0));
            let state = TranslationalState::new(Vector3::new(1.0, 1.0, 1.0), Vector3::zeros());
            assert!(!placeholder.is_factorized());
            let fault = placeholder
                .step(&state, &Vector3::zeros(), &preview)
                .unwrap_err();
            assert_eq!(fault.error, MpcError::SolverFailure);
            assert_eq!(fault.safe_acceleration, Vector3::zeros());
        });
    }

    #[test]
    fn full_and_axis_working_sets_round_trip() {
        use kestrel_qp::Activity;
        let mut full = WorkingSet::<NV, NV>::empty();
        full.bounds[N + 2] = Activity::Upper;
        full.rows[2 * N] = Activity::Lower;
        let axes = Axis::ALL.map(|axis| axis_working_set::<N, NV>(&full, axis));
        assert!(axes[0].is_empty());
        assert_eq!(axes[1].bounds[2], Activity::Upper);
        assert_eq!(axes[1].len(), 1);
        assert_eq!(axes[2].rows[0], Activity::Lower);
        assert_eq!(full_working_set::<N, NV>(&axes), full);
        // Shifted: the y bound moves to step 1; z's first row was applied and drops out.
        let shifted = shifted_working_set::<N, NV>(&full);
        assert_eq!(shifted.bounds[N + 1], Activity::Upper);
        assert_eq!(shifted.len(), 1);
    }
}
