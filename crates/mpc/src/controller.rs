//! The receding-horizon controller: condensed QP of eq. (10) solved each tick by
//! `kestrel-qp`'s dual active set with the ADMM fallback, warm started from the previous
//! tick's working set ([`WarmStart`]).
//!
//! The QP solver is a type parameter ([`MpcSolver`]). The default, [`StructuredQp`],
//! solves the three independent per-axis 20-variable problems (see [`crate::structured`]);
//! [`DenseQp`] solves the full 60-variable problem in one piece and is the reference the
//! structured path is tested against (same point to 1e-9).

use kestrel_qp::{
    Activity, Bounds, FallbackSettings, FallbackSolver, KktResiduals, QpError, QpSolver,
    SolverKind, Status, WorkingSet,
};
use nalgebra::{RealField, SMatrix, SVector, Vector3};

use crate::condense::{Axis, Condensing, QpBounds};
use crate::error::{MpcError, MpcFault};
use crate::reference::{ReferencePreview, TranslationalState};
use crate::settings::{MpcSettings, validate_acceleration_limits, validate_jerk_limits};
use crate::structured::StructuredSolver;

/// Horizon of the paper, `N = 20` (Section III-A).
pub const PAPER_HORIZON: usize = 20;

/// The MPC of the paper: `N = 20`, `3N = 60` accelerations and 60 rate rows, solved by
/// the default per-axis path ([`StructuredQp`]).
pub type PaperMpc<T> = Mpc<T, PAPER_HORIZON, { 3 * PAPER_HORIZON }>;

/// The paper's MPC solved as one dense 60-variable QP ([`DenseQp`]): the reference path.
pub type DensePaperMpc<T> =
    Mpc<T, PAPER_HORIZON, { 3 * PAPER_HORIZON }, DenseQp<T, { 3 * PAPER_HORIZON }>>;

/// The dense path: one `kestrel-qp` [`FallbackSolver`] (active set, ADMM on a cap) on the
/// full `NV`-variable problem.
pub type DenseQp<T, const NV: usize> = FallbackSolver<T, NV, NV>;

/// The default path: one [`FallbackSolver`] per axis on its `HORIZON`-variable block
/// ([`StructuredSolver`]); exact because the weights are diagonal and every bound and
/// rate row belongs to one axis.
pub type StructuredQp<T, const HORIZON: usize, const NV: usize> =
    StructuredSolver<FallbackSolver<T, HORIZON, HORIZON>, T, HORIZON, NV>;

/// The QP solver settings the MPC uses unless told otherwise:
/// [`FallbackSettings::default`] with the active set choosing the constraint of largest
/// violation ([`kestrel_qp::Selection::LargestViolation`]) instead of kestrel-qp's default
/// (largest dual gain).
///
/// On the condensed QP of eq. (10) the bounds and the acceleration-rate rows share their
/// units (m/s²), which is what the raw violation needs, and the per-axis 20-variable
/// solves of the default path take as many iterations with it as with the dual-gain rule
/// (22 on the firmware's 2 m step) while skipping the curvature updates that rule keeps.
/// Measured with `cargo xtask firmware` on the Cortex-M4F: worst outer tick of the 2 m
/// step 331 279 instructions against 362 989 with the dual-gain rule, and of the paper
/// windows 120 456 against 124 861.
pub fn default_qp_settings<T: RealField + Copy>() -> FallbackSettings<T> {
    let mut settings = FallbackSettings::default();
    settings.active_set.selection = kestrel_qp::Selection::LargestViolation;
    settings
}

/// A QP solver an [`Mpc`] can run each tick: a [`QpSolver`] on the condensed problem that
/// can be built in place from a [`Condensing`] (so firmware never holds a second copy on
/// the stack), and that reports the active set's own outcome.
///
/// Implemented by [`DenseQp`] and [`StructuredQp`].
pub trait MpcSolver<T: RealField + Copy, const HORIZON: usize, const NV: usize>:
    QpSolver<T, NV, NV>
{
    /// A solver that holds no problem: every solve returns an error until
    /// [`MpcSolver::reinit_for`] succeeds. No factorization, all matrices zero.
    fn unfactorized(settings: FallbackSettings<T>) -> Self;

    /// Validates `settings` and factorizes the condensed problem of `condensing` in place.
    ///
    /// # Errors
    /// As [`FallbackSolver::reinit`]; after a failed factorization solves return an error
    /// until a `reinit_for` succeeds.
    fn reinit_for(
        &mut self,
        condensing: &Condensing<T, HORIZON>,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError>;

    /// Status and iterations of the active set in the last solve, whether or not the
    /// fallback then answered.
    fn primary_outcome(&self) -> (Status, usize);
}

impl<T: RealField + Copy, const HORIZON: usize, const NV: usize> MpcSolver<T, HORIZON, NV>
    for FallbackSolver<T, NV, NV>
{
    fn unfactorized(settings: FallbackSettings<T>) -> Self {
        FallbackSolver::unfactorized(settings)
    }

    fn reinit_for(
        &mut self,
        condensing: &Condensing<T, HORIZON>,
        settings: FallbackSettings<T>,
    ) -> Result<(), QpError> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        self.reinit_from_fn(
            |i, j| condensing.hessian_entry::<NV>(i, j),
            |i, j| condensing.rate_matrix_entry::<NV>(i, j),
            settings,
        )
    }

    fn primary_outcome(&self) -> (Status, usize) {
        FallbackSolver::primary_outcome(self)
    }
}

/// How each tick's QP is warm started from the previous tick.
///
/// The dual active-set method is warm started by a working set alone (its primal point
/// follows from the set and the factors), so the choice is which set to pass:
///
/// - [`WarmStart::PreviousWorkingSet`] (default) passes the previous optimal set unchanged.
///   `kestrel-qp` then reuses its factors as they are (no reload) and only adds or drops the
///   constraints that changed.
/// - [`WarmStart::ShiftedWorkingSet`] passes the set moved one sample forward in time
///   ([`shifted_working_set`]), the classical receding-horizon guess. It is usually closer to
///   the new optimal set, but any set other than the factored one is reloaded from scratch
///   (one factor update per constraint), which with the current `kestrel-qp` costs about as
///   much as a cold start.
/// - [`WarmStart::Cold`] passes nothing.
///
/// All three give the same solution (tested); they differ only in iterations. The
/// comparison is printed by
/// `cargo test -p kestrel-mpc --test mpc warm_start_policies -- --nocapture`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum WarmStart {
    /// No warm start.
    Cold,
    /// The previous tick's optimal working set, unchanged (factor reuse).
    #[default]
    PreviousWorkingSet,
    /// The previous working set shifted one sample forward in time.
    ShiftedWorkingSet,
}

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

/// What one tick reports besides the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcDiagnostics<T> {
    /// Status of the answer that was applied (of the fallback when it answered).
    pub status: Status,
    /// Which method produced the applied answer.
    pub solver: SolverKind,
    /// Iterations of the answering method.
    pub iterations: usize,
    /// Status and iterations of the active set itself (differs from the above when the
    /// fallback answered).
    pub active_set_outcome: (Status, usize),
    /// Cost of eq. (10) of the returned input sequence (QP objective plus constant).
    pub cost: T,
    /// KKT residuals of the returned QP point.
    pub residuals: KktResiduals<T>,
    /// Number of active constraints (bounds and rate rows) in the returned working set.
    pub active_constraints: usize,
    /// Whether the solve was warm started from the previous tick.
    pub warm_started: bool,
}

/// The result of a successful tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcOutput<T> {
    /// Acceleration command `a_c = u_{m,k}`, m/s², inertial, z up.
    pub acceleration: Vector3<T>,
    /// Solver diagnostics.
    pub diagnostics: MpcDiagnostics<T>,
}

/// Translational MPC of eq. (8)–(10) with `HORIZON` samples and `NV = 3·HORIZON`
/// decision variables (and as many rate rows); see [`PaperMpc`].
///
/// `NV` is a separate parameter only because stable Rust cannot write `3 * HORIZON` in a
/// type; a mismatch fails to compile. `S` is the QP solver: the per-axis [`StructuredQp`]
/// by default, or the dense [`DenseQp`] reference; both give the same answer (tested to
/// 1e-9), and the structured one is faster and about half the size.
#[derive(Debug, Clone)]
pub struct Mpc<T, const HORIZON: usize, const NV: usize, S = StructuredQp<T, HORIZON, NV>> {
    settings: MpcSettings<T>,
    condensing: Condensing<T, HORIZON>,
    solver: S,
    acceleration_min: Vector3<T>,
    acceleration_max: Vector3<T>,
    increment_limit: Vector3<T>,
    warm_start_policy: WarmStart,
    /// Working set of the last successful solve (unshifted); `None` after a fault or reset.
    previous_working_set: Option<WorkingSet<NV, NV>>,
    planned: SVector<T, NV>,
}

impl<T, const HORIZON: usize, const NV: usize, S> Mpc<T, HORIZON, NV, S>
where
    T: RealField + Copy,
    S: MpcSolver<T, HORIZON, NV>,
{
    /// Builds the MPC with the MPC's default QP solver settings, [`default_qp_settings`].
    pub fn new(settings: MpcSettings<T>) -> Result<Self, MpcError> {
        Self::with_solver_settings(settings, default_qp_settings())
    }

    /// Builds the MPC: validates `settings`, condenses eq. (10), and factorizes the QP
    /// once (active set and ADMM).
    ///
    /// The QP is factorized in place ([`Mpc::reinit`] on [`Mpc::unconfigured`]); the
    /// result is still returned by value. To build into storage that already exists (a
    /// `static` on a microcontroller), call [`Mpc::reinit`] on it.
    pub fn with_solver_settings(
        settings: MpcSettings<T>,
        solver_settings: FallbackSettings<T>,
    ) -> Result<Self, MpcError> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let mut mpc = Self::unconfigured(settings);
        mpc.reinit(settings, solver_settings)?;
        Ok(mpc)
    }

    /// A placeholder that holds no condensed problem and no factorized QP: every
    /// [`Mpc::step`] returns a fault ([`MpcError::SolverFailure`]) with
    /// [`Mpc::safe_acceleration`] until an [`Mpc::reinit`] succeeds. It is cheap (no
    /// condensing, no factorization, all matrices zero) and `settings` are stored
    /// unchecked; it exists as the initial value of storage that [`Mpc::reinit`] then
    /// fills in place.
    // Inlined into its caller, which builds the controller in place: as a call of its own
    // its frame held a second copy of the solver (measured with the size-first firmware
    // profile: `construction_stack_bytes` 228 804 B out of line, 167 164 B inlined).
    #[inline(always)]
    pub fn unconfigured(settings: MpcSettings<T>) -> Self {
        let [min_x, min_y, min_z] = settings.acceleration_min;
        let [max_x, max_y, max_z] = settings.acceleration_max;
        Self {
            settings,
            increment_limit: settings.increment_limit(),
            acceleration_min: Vector3::new(min_x, min_y, min_z),
            acceleration_max: Vector3::new(max_x, max_y, max_z),
            condensing: Condensing::zeroed(),
            solver: S::unfactorized(default_qp_settings()),
            warm_start_policy: WarmStart::default(),
            previous_working_set: None,
            planned: SVector::zeros(),
        }
    }

    /// Rebuilds the MPC in place for new settings: the same validation, condensing, QP
    /// factors and state as [`Mpc::with_solver_settings`] (the warm-start policy back to
    /// its default), written into the existing matrices. The solver reads the QP data from
    /// the per-axis condensed blocks ([`MpcSolver::reinit_for`]: entry by entry for the
    /// dense path, one `HORIZON × HORIZON` block at a time for the structured one), so the
    /// stack this needs is a fraction of the size of the MPC.
    ///
    /// # Errors
    /// As [`Mpc::with_solver_settings`]. Invalid settings, and a condensed Hessian that is
    /// not positive definite, are rejected before anything is written: the MPC keeps its
    /// previous problem. A failed QP factorization leaves it without one: every
    /// [`Mpc::step`] then returns a fault with [`Mpc::safe_acceleration`] until a `reinit`
    /// succeeds.
    // Out of line: keeps its temporaries (or its by-value result) out of the
    // caller's frame on the construction path (`construction_stack_bytes`).
    #[inline(never)]
    pub fn reinit(
        &mut self,
        settings: MpcSettings<T>,
        solver_settings: FallbackSettings<T>,
    ) -> Result<(), MpcError> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let condensing = Condensing::<T, HORIZON>::new(&settings)?;
        self.solver
            .reinit_for(&condensing, solver_settings)
            .map_err(MpcError::Solver)?;
        let [min_x, min_y, min_z] = settings.acceleration_min;
        let [max_x, max_y, max_z] = settings.acceleration_max;
        self.settings = settings;
        self.increment_limit = settings.increment_limit();
        self.acceleration_min = Vector3::new(min_x, min_y, min_z);
        self.acceleration_max = Vector3::new(max_x, max_y, max_z);
        self.condensing = condensing;
        self.warm_start_policy = WarmStart::default();
        self.previous_working_set = None;
        self.planned = SVector::zeros();
        Ok(())
    }

    /// The settings in use (with the current limits).
    pub fn settings(&self) -> &MpcSettings<T> {
        &self.settings
    }

    /// The constant part of the condensed problem (per-axis blocks).
    pub fn condensing(&self) -> &Condensing<T, HORIZON> {
        &self.condensing
    }

    /// The constant Hessian `H` of the condensed QP (`NV × NV`, block diagonal).
    pub fn hessian(&self) -> SMatrix<T, NV, NV> {
        self.condensing.hessian::<NV>()
    }

    /// The constant rate-row matrix `A` (`NV × NV`, block diagonal).
    pub fn rate_matrix(&self) -> SMatrix<T, NV, NV> {
        self.condensing.rate_matrix::<NV>()
    }

    /// Changes the acceleration box (m/s²) without rebuilding; takes effect next tick.
    /// See [`Condensing::bounds`] for what happens when the last command lies outside it.
    pub fn set_acceleration_limits(&mut self, min: [T; 3], max: [T; 3]) -> Result<(), MpcError> {
        validate_acceleration_limits(&min, &max)?;
        self.settings.acceleration_min = min;
        self.settings.acceleration_max = max;
        self.acceleration_min = Vector3::new(min[0], min[1], min[2]);
        self.acceleration_max = Vector3::new(max[0], max[1], max[2]);
        Ok(())
    }

    /// Changes the acceleration-rate limit (m/s³) without rebuilding.
    pub fn set_jerk_limits(&mut self, jerk_max: [T; 3]) -> Result<(), MpcError> {
        validate_jerk_limits(&jerk_max)?;
        self.settings.jerk_max = jerk_max;
        self.increment_limit = self.settings.increment_limit();
        Ok(())
    }

    /// The warm-start policy in use.
    pub fn warm_start(&self) -> WarmStart {
        self.warm_start_policy
    }

    /// Chooses the warm-start policy (default [`WarmStart::PreviousWorkingSet`]).
    pub fn set_warm_start(&mut self, policy: WarmStart) {
        self.warm_start_policy = policy;
    }

    /// Drops the warm start; the next tick solves cold.
    pub fn reset(&mut self) {
        self.previous_working_set = None;
        self.planned = SVector::zeros();
    }

    /// The input sequence of the last successful tick (per-axis blocks, m/s²).
    pub fn planned_inputs(&self) -> &SVector<T, NV> {
        &self.planned
    }

    /// The safe command of a failed tick: hover (zero acceleration) projected into the box.
    pub fn safe_acceleration(&self) -> Vector3<T> {
        Vector3::zeros()
            .sup(&self.acceleration_min)
            .inf(&self.acceleration_max)
    }

    /// Forms the condensed QP of one tick (`f`, constant, bounds), after checking that the
    /// inputs are finite and that the QP data did not overflow.
    pub fn condensed_qp(
        &self,
        state: &TranslationalState<T>,
        last_acceleration: &Vector3<T>,
        preview: &ReferencePreview<T, HORIZON>,
    ) -> Result<CondensedQp<T, NV>, MpcError> {
        if !state.is_finite() {
            return Err(MpcError::NonFiniteState);
        }
        if !last_acceleration.iter().all(|a| a.is_finite()) {
            return Err(MpcError::NonFiniteLastAcceleration);
        }
        if !preview.is_finite() {
            return Err(MpcError::NonFiniteReference);
        }
        let (linear, constant) =
            self.condensing
                .linear_term::<NV>(state, preview, last_acceleration);
        if !(linear.iter().all(|x| x.is_finite()) && constant.is_finite()) {
            return Err(MpcError::InputOverflow);
        }
        let bounds = self.condensing.bounds::<NV>(
            &self.acceleration_min,
            &self.acceleration_max,
            &self.increment_limit,
            last_acceleration,
        );
        Ok(CondensedQp {
            linear,
            constant,
            bounds,
        })
    }

    /// One MPC tick: forms the QP from the measured state, the last applied acceleration
    /// and the reference preview, solves it (warm started per [`WarmStart`]), and returns
    /// the first acceleration of the optimal sequence.
    ///
    /// The command is projected onto the feasible set of `u_0` (box ∩ first rate row),
    /// which changes an optimal answer only within the solver tolerance and guarantees the
    /// bounds when the fallback stopped early.
    ///
    /// # Errors
    /// A non-finite input, or a solver answer that is not finite, returns an [`MpcFault`]
    /// with [`Mpc::safe_acceleration`]; the warm start is dropped.
    pub fn step(
        &mut self,
        state: &TranslationalState<T>,
        last_acceleration: &Vector3<T>,
        preview: &ReferencePreview<T, HORIZON>,
    ) -> Result<MpcOutput<T>, MpcFault<T>> {
        let qp = match self.condensed_qp(state, last_acceleration, preview) {
            Ok(qp) => qp,
            Err(error) => return Err(self.fault(error)),
        };
        let bounds = Bounds::new(
            qp.bounds.lower,
            qp.bounds.upper,
            qp.bounds.row_lower,
            qp.bounds.row_upper,
        );
        let warm_start = match self.warm_start_policy {
            WarmStart::Cold => None,
            WarmStart::PreviousWorkingSet => self.previous_working_set,
            WarmStart::ShiftedWorkingSet => self
                .previous_working_set
                .as_ref()
                .map(shifted_working_set::<HORIZON, NV>),
        };
        let warm_started = warm_start.is_some();
        let solution = match self.solver.solve(&qp.linear, &bounds, warm_start.as_ref()) {
            Ok(solution) => *solution,
            Err(error) => return Err(self.fault(qp_runtime_error(error))),
        };
        let certificate = solution.certificate;
        let usable = solution.x.iter().all(|x| x.is_finite())
            && certificate.objective.is_finite()
            && !matches!(
                certificate.status,
                Status::NumericalError | Status::PrimalInfeasible
            );
        if !usable {
            return Err(self.fault(MpcError::SolverFailure));
        }

        let mut acceleration = Vector3::zeros();
        for axis in Axis::ALL {
            let i = axis as usize * HORIZON;
            let (lo, hi) = (
                bounds.lower[i].max(bounds.row_lower[i]),
                bounds.upper[i].min(bounds.row_upper[i]),
            );
            acceleration[axis as usize] = solution.x[i].clamp(lo, hi);
        }
        self.planned = solution.x;
        self.previous_working_set = Some(certificate.working_set);
        Ok(MpcOutput {
            acceleration,
            diagnostics: MpcDiagnostics {
                status: certificate.status,
                solver: certificate.solver,
                iterations: certificate.iterations,
                active_set_outcome: self.solver.primary_outcome(),
                cost: certificate.objective + qp.constant,
                residuals: certificate.residuals,
                active_constraints: certificate.working_set.len(),
                warm_started,
            },
        })
    }

    fn fault(&mut self, error: MpcError) -> MpcFault<T> {
        self.reset();
        MpcFault {
            error,
            safe_acceleration: self.safe_acceleration(),
        }
    }
}

/// A per-solve QP error. The MPC checks its inputs first, so this only happens when finite
/// inputs overflow to a non-finite `f` or bound (absurd magnitudes).
fn qp_runtime_error(error: QpError) -> MpcError {
    match error {
        QpError::NonFiniteLinearCost | QpError::NonFiniteBound => MpcError::InputOverflow,
        _ => MpcError::SolverFailure,
    }
}

/// The working set of the previous solve moved one step forward in time, per axis: the
/// activity of `u_{j+1}` (and of the increment row `j+1`) becomes that of `u_j`. The last
/// bound keeps its activity (the shifted sequence repeats its last input) and the last
/// increment row starts inactive (the repeated input has zero increment).
pub fn shifted_working_set<const HORIZON: usize, const NV: usize>(
    previous: &WorkingSet<NV, NV>,
) -> WorkingSet<NV, NV> {
    const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
    let mut shifted = WorkingSet::empty();
    for (new_block, old_block) in shifted
        .bounds
        .chunks_exact_mut(HORIZON)
        .zip(previous.bounds.chunks_exact(HORIZON))
    {
        shift_block(new_block, old_block, true);
    }
    for (new_block, old_block) in shifted
        .rows
        .chunks_exact_mut(HORIZON)
        .zip(previous.rows.chunks_exact(HORIZON))
    {
        shift_block(new_block, old_block, false);
    }
    shifted
}

fn shift_block(new_block: &mut [Activity], old_block: &[Activity], keep_last: bool) {
    for (new, old) in new_block.iter_mut().zip(old_block.iter().skip(1)) {
        *new = *old;
    }
    if let (Some(new_last), Some(old_last)) = (new_block.last_mut(), old_block.last()) {
        *new_last = if keep_last {
            *old_last
        } else {
            Activity::Inactive
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn working_set_shifts_one_step_per_axis() {
        const N: usize = 4;
        let mut previous = WorkingSet::<12, 12>::empty();
        // Axis x: u_1 at its upper bound, u_3 (last) at its lower bound; row 2 upper.
        previous.bounds[1] = Activity::Upper;
        previous.bounds[3] = Activity::Lower;
        previous.rows[2] = Activity::Upper;
        // Axis z: u_0 lower (already applied: drops out); last row lower (moves to row 2,
        // and the new last row starts inactive).
        previous.bounds[8] = Activity::Lower;
        previous.rows[11] = Activity::Lower;
        let shifted = shifted_working_set::<N, 12>(&previous);
        let mut expected = WorkingSet::<12, 12>::empty();
        expected.bounds[0] = Activity::Upper;
        expected.bounds[2] = Activity::Lower;
        expected.bounds[3] = Activity::Lower;
        expected.rows[1] = Activity::Upper;
        expected.rows[10] = Activity::Lower;
        assert_eq!(shifted, expected);
    }
}
