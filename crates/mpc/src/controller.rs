//! The receding-horizon controller: the condensed QP of eq. (10) solved each tick as three
//! per-axis problems ([`AxisQp`]), each by `kestrel-qp`'s dual active set with the ADMM
//! fallback behind the unconstrained check, warm started from the previous tick's working
//! set ([`WarmStart`]).
//!
//! The split is exact (see [`crate::axis`]); the dense `3N`-variable formulation is the
//! reference it is tested against ([`crate::dense`]), not a flight path.

use kestrel_qp::{
    Activity, Bounds, FallbackSettings, KktResiduals, QpError, SolverKind, Status, WorkingSet,
};
use nalgebra::{RealField, SVector, Vector3};

use crate::axis::{AxisQp, larger, worse};
use crate::condense::{Axis, Condensing};
use crate::error::{MpcError, MpcFault, MpcSettingsError};
use crate::reference::{ReferencePreview, TranslationalState};
use crate::settings::{MpcSettings, validate_acceleration_limits, validate_jerk_limits};

/// Horizon of the paper, `N = 20` (Section III-A).
pub const PAPER_HORIZON: usize = 20;

/// The MPC of the paper: `N = 20`, three axes of 20 accelerations and 20 rate rows
/// (`3N = 60` decision variables in all).
pub type PaperMpc<T> = Mpc<T, PAPER_HORIZON>;

/// The QP solver settings the MPC uses unless told otherwise:
/// [`FallbackSettings::default`] with the active set choosing the constraint of largest
/// violation ([`kestrel_qp::Selection::LargestViolation`]) instead of kestrel-qp's default
/// (largest dual gain).
///
/// On the condensed QP of eq. (10) the bounds and the acceleration-rate rows share their
/// units (m/s²), which is what the raw violation needs, and the per-axis 20-variable
/// solves take as many iterations with it as with the dual-gain rule while skipping the
/// curvature updates that rule keeps; the instruction counts of both on the Cortex-M4F,
/// measured when this rule was chosen, are in `CHANGELOG.md`.
pub fn default_qp_settings<T: RealField + Copy>() -> FallbackSettings<T> {
    let mut settings = FallbackSettings::default();
    settings.active_set.selection = kestrel_qp::Selection::LargestViolation;
    settings
}

/// How each tick's QP is warm started from the previous tick.
///
/// The dual active-set method is warm started by a working set alone (its primal point
/// follows from the set and the factors), so the choice is which set to pass, per axis:
///
/// - [`WarmStart::PreviousWorkingSet`] (default) passes the previous optimal set unchanged.
///   `kestrel-qp` then reuses its factors as they are (no reload) and only adds or drops the
///   constraints that changed.
/// - [`WarmStart::ShiftedWorkingSet`] passes the set moved one sample forward in time
///   ([`shifted_working_set`]), the classical receding-horizon guess. It is usually closer
///   to the new optimal set, but any set other than the factored one is reloaded from
///   scratch (one factor update per constraint).
/// - [`WarmStart::Cold`] passes nothing.
///
/// All three give the same solution (tested); they differ only in iterations. The
/// comparison is printed by
/// `cargo test -p kestrel-mpc --test mpc warm_start_policies -- --nocapture`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
#[repr(u8)]
pub enum WarmStart {
    /// No warm start.
    Cold = 1,
    /// The previous tick's optimal working set, unchanged (factor reuse). Discriminant 0:
    /// the policy of [`Mpc::zeroed_with`], so that a `const` placeholder is all zero bytes.
    #[default]
    PreviousWorkingSet = 0,
    /// The previous working set shifted one sample forward in time.
    ShiftedWorkingSet = 2,
}

/// What one tick reports besides the command.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcDiagnostics<T> {
    /// Status of the answer that was applied: the worst over the axes (`PrimalInfeasible`,
    /// then `NumericalError`, then `MaxIterations`, else `Optimal`).
    pub status: Status,
    /// Which method produced the applied answer: [`SolverKind::ActiveSet`] only when no
    /// axis was answered by ADMM.
    pub solver: SolverKind,
    /// Iterations of the answering methods, summed over the axes.
    pub iterations: usize,
    /// Status and iterations of the active set itself (differs from the above when the
    /// fallback answered), worst status and summed iterations over the axes.
    pub active_set_outcome: (Status, usize),
    /// Cost of eq. (10) of the returned input sequence (QP objective plus constant).
    pub cost: T,
    /// KKT residuals of the returned QP point: the largest over the axes (the residuals
    /// of the whole problem, since the blocks are disjoint).
    pub residuals: KktResiduals<T>,
    /// Number of active constraints (bounds and rate rows) in the returned working sets.
    pub active_constraints: usize,
    /// Whether the solve was warm started from the previous tick.
    pub warm_started: bool,
    /// The tick's work budget ([`MpcSettings::iteration_budget`]) ran out before every
    /// axis was solved: the applied input is the unfinished plan's (see there).
    pub budget_exhausted: bool,
}

/// The result of a successful tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MpcOutput<T> {
    /// Acceleration command `a_c = u_{m,k}`, m/s², inertial, z up.
    pub acceleration: Vector3<T>,
    /// Solver diagnostics.
    pub diagnostics: MpcDiagnostics<T>,
}

/// Translational MPC of eq. (8)–(10) with horizon `N` (`3N` accelerations and as many rate
/// rows), solved as three exact `N`-variable axis problems; see [`PaperMpc`].
#[derive(Debug, Clone)]
pub struct Mpc<T, const N: usize> {
    settings: MpcSettings<T>,
    condensing: Condensing<T, N>,
    /// The QP of each axis, x, y, z.
    axes: [AxisQp<T, N>; 3],
    /// The QP solver settings every axis was factorized with.
    qp_settings: FallbackSettings<T>,
    /// `false` for [`Mpc::unconfigured`] and during or after a failed QP factorization in
    /// [`Mpc::reinit`]: every tick then faults.
    factorized: bool,
    acceleration_min: Vector3<T>,
    acceleration_max: Vector3<T>,
    increment_limit: Vector3<T>,
    warm_start_policy: WarmStart,
    /// Working sets of the last successful solve (unshifted), per axis; `None` after a
    /// fault or reset.
    previous_working_sets: Option<[WorkingSet<N, N>; 3]>,
    /// The input sequence of the last successful solve, per axis.
    planned: [SVector<T, N>; 3],
}

impl<T: Copy, const N: usize> Mpc<T, N> {
    /// An MPC that holds nothing, every number `zero` (settings included): the value of a
    /// `static` before its [`Mpc::reinit`], built in a `const` initializer (all zero
    /// bytes, so such a `static` lives in `.bss`). Its acceleration box is `[0, 0]`, so
    /// the safe acceleration of every faulted [`Mpc::step`] is zero until a `reinit`.
    pub const fn zeroed_with(zero: T) -> Self {
        let z3 = [zero; 3];
        let qp_settings = FallbackSettings::zeroed_with(zero);
        Self {
            settings: MpcSettings {
                sample_time: zero,
                position_weight: z3,
                velocity_weight: z3,
                acceleration_weight: z3,
                acceleration_increment_weight: z3,
                acceleration_min: z3,
                acceleration_max: z3,
                jerk_max: z3,
                iteration_budget: None,
            },
            condensing: Condensing::zeroed_with(zero),
            axes: [
                AxisQp::unfactorized_with(zero, qp_settings),
                AxisQp::unfactorized_with(zero, qp_settings),
                AxisQp::unfactorized_with(zero, qp_settings),
            ],
            qp_settings,
            factorized: false,
            acceleration_min: kestrel_qp::const_zeros(zero),
            acceleration_max: kestrel_qp::const_zeros(zero),
            increment_limit: kestrel_qp::const_zeros(zero),
            warm_start_policy: WarmStart::PreviousWorkingSet,
            // Not `None`: an `Option` of working sets keeps `None` in a niche of
            // `Activity` (a non-zero byte), and the placeholder must be zero bytes. Empty
            // sets are zero bytes; the first `reinit` sets `None`.
            previous_working_sets: Some([WorkingSet::empty(); 3]),
            planned: [kestrel_qp::const_zeros(zero); 3],
        }
    }
}

impl<T: RealField + Copy, const N: usize> Mpc<T, N> {
    /// Builds the MPC with the MPC's default QP solver settings, [`default_qp_settings`].
    ///
    /// # Errors
    /// As [`Mpc::with_solver_settings`].
    pub fn new(settings: MpcSettings<T>) -> Result<Self, MpcSettingsError> {
        Self::with_solver_settings(settings, default_qp_settings())
    }

    /// Builds the MPC: validates `settings`, condenses eq. (10), and factorizes the three
    /// axis QPs once (active set and ADMM).
    ///
    /// The QPs are factorized in place ([`Mpc::reinit`] on [`Mpc::unconfigured`]); the
    /// result is still returned by value. To build into storage that already exists (a
    /// `static` on a microcontroller), call [`Mpc::reinit`] on it.
    ///
    /// # Errors
    /// As [`Mpc::reinit`].
    pub fn with_solver_settings(
        settings: MpcSettings<T>,
        solver_settings: FallbackSettings<T>,
    ) -> Result<Self, MpcSettingsError> {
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
    pub fn unconfigured(settings: MpcSettings<T>) -> Self {
        let mut mpc = Self::zeroed_with(T::zero());
        let [min_x, min_y, min_z] = settings.acceleration_min;
        let [max_x, max_y, max_z] = settings.acceleration_max;
        mpc.settings = settings;
        mpc.increment_limit = settings.increment_limit();
        mpc.acceleration_min = Vector3::new(min_x, min_y, min_z);
        mpc.acceleration_max = Vector3::new(max_x, max_y, max_z);
        mpc.qp_settings = default_qp_settings();
        mpc
    }

    /// Rebuilds the MPC in place for new settings: the same validation, condensing, QP
    /// factors and state as [`Mpc::with_solver_settings`], written into the existing
    /// matrices. The warm-start policy is kept. Each axis reads its `N × N` blocks from the
    /// condensed data, so the stack this needs is a fraction of the size of the MPC.
    ///
    /// # Errors
    /// A setting out of range ([`MpcSettings::validate`]), a QP solver setting out of range
    /// ([`MpcSettingsError::Solver`]), an axis whose weights are all zero
    /// ([`MpcSettingsError::HessianNotPositiveDefinite`]): all rejected before anything is
    /// written, the MPC keeps its previous problem. A failed factorization (a Hessian
    /// block that is not numerically positive definite, [`MpcSettingsError::HessianNotPositiveDefinite`],
    /// or a failed QP factorization, [`MpcSettingsError::Solver`]) leaves it without one: every
    /// [`Mpc::step`] then returns a fault with [`Mpc::safe_acceleration`] until a `reinit`
    /// succeeds.
    // Out of line: keeps its temporaries (or its by-value result) out of the
    // caller's frame on the construction path (`construction_stack_bytes`).
    #[inline(never)]
    pub fn reinit(
        &mut self,
        settings: MpcSettings<T>,
        solver_settings: FallbackSettings<T>,
    ) -> Result<(), MpcSettingsError> {
        Condensing::<T, N>::checked_weights(&settings)?;
        solver_settings
            .validate()
            .map_err(MpcSettingsError::Solver)?;
        // Unfactorized until every axis is rebuilt: a failure on a later axis must not
        // leave an MPC that answers with a mix of old and new blocks.
        self.factorized = false;
        self.previous_working_sets = None;
        self.condensing.reinit(&settings)?;
        for (axis, qp) in Axis::ALL.into_iter().zip(self.axes.iter_mut()) {
            qp.reinit(&self.condensing, axis, solver_settings)
                .map_err(MpcSettingsError::Solver)?;
        }
        let [min_x, min_y, min_z] = settings.acceleration_min;
        let [max_x, max_y, max_z] = settings.acceleration_max;
        self.settings = settings;
        self.increment_limit = settings.increment_limit();
        self.acceleration_min = Vector3::new(min_x, min_y, min_z);
        self.acceleration_max = Vector3::new(max_x, max_y, max_z);
        self.qp_settings = solver_settings;
        self.factorized = true;
        self.planned = [SVector::zeros(); 3];
        Ok(())
    }

    /// The settings in use (with the current limits).
    pub fn settings(&self) -> &MpcSettings<T> {
        &self.settings
    }

    /// The QP solver settings the axes were factorized with.
    pub fn qp_settings(&self) -> &FallbackSettings<T> {
        &self.qp_settings
    }

    /// Whether the MPC holds a factorized problem (`false` for [`Mpc::unconfigured`] and
    /// after a failed factorization).
    pub fn is_factorized(&self) -> bool {
        self.factorized
    }

    /// The constant part of the condensed problem (per-axis blocks).
    pub fn condensing(&self) -> &Condensing<T, N> {
        &self.condensing
    }

    /// The QP of one axis (for its last answer and outcome).
    pub fn axis(&self, axis: Axis) -> &AxisQp<T, N> {
        &self.axes[axis as usize]
    }

    /// Changes the acceleration box (m/s²) without rebuilding; takes effect next tick.
    /// See [`Condensing::axis_bounds`] for what happens when the last command lies outside
    /// it.
    ///
    /// # Errors
    /// [`MpcSettingsError::InvalidAccelerationLimits`]: nothing changes.
    pub fn set_acceleration_limits(
        &mut self,
        min: [T; 3],
        max: [T; 3],
    ) -> Result<(), MpcSettingsError> {
        validate_acceleration_limits(&min, &max)?;
        self.settings.acceleration_min = min;
        self.settings.acceleration_max = max;
        self.acceleration_min = Vector3::new(min[0], min[1], min[2]);
        self.acceleration_max = Vector3::new(max[0], max[1], max[2]);
        Ok(())
    }

    /// Changes the acceleration-rate limit (m/s³) without rebuilding.
    ///
    /// # Errors
    /// [`MpcSettingsError::InvalidRateLimit`]: nothing changes.
    pub fn set_jerk_limits(&mut self, jerk_max: [T; 3]) -> Result<(), MpcSettingsError> {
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
        self.previous_working_sets = None;
        self.planned = [SVector::zeros(); 3];
    }

    /// The input sequence of the last successful tick, per axis (x, y, z), m/s².
    pub fn planned_inputs(&self) -> &[SVector<T, N>; 3] {
        &self.planned
    }

    /// The planned input sequence of one axis, m/s².
    pub fn planned_axis(&self, axis: Axis) -> &SVector<T, N> {
        &self.planned[axis as usize]
    }

    /// The safe command of a failed tick: hover (zero acceleration) projected into the box.
    pub fn safe_acceleration(&self) -> Vector3<T> {
        Vector3::zeros()
            .sup(&self.acceleration_min)
            .inf(&self.acceleration_max)
    }

    /// The QP data of one axis for one tick: `f_a`, the part of eq. (10)'s constant
    /// belonging to the axis, and the axis bounds (the same as the blocks of the dense
    /// problem of [`Mpc::condensed_qp`]).
    pub fn axis_problem(
        &self,
        axis: Axis,
        state: &TranslationalState<T>,
        last_acceleration: &Vector3<T>,
        preview: &ReferencePreview<T, N>,
    ) -> (SVector<T, N>, T, Bounds<T, N, N>) {
        let a = axis as usize;
        let (linear, constant) =
            self.condensing
                .axis_linear_term(axis, state, preview, last_acceleration);
        let b = self.condensing.axis_bounds(
            self.acceleration_min[a],
            self.acceleration_max[a],
            self.increment_limit[a],
            last_acceleration[a],
        );
        (
            linear,
            constant,
            Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper),
        )
    }

    /// One MPC tick: forms the three axis QPs from the measured state, the last applied
    /// acceleration and the reference preview, solves them (warm started per
    /// [`WarmStart`]), and returns the first acceleration of the optimal sequence.
    ///
    /// The command is projected onto the feasible set of `u_0` (box ∩ first rate row),
    /// which changes an optimal answer only within the solver tolerance and guarantees the
    /// bounds when the fallback stopped early.
    ///
    /// # Errors
    /// A non-finite input, finite inputs so large that the QP data overflow, an MPC
    /// without a factorized problem, or a solver answer that is not usable (not finite,
    /// infeasible, numerical error) return an [`MpcFault`] with
    /// [`Mpc::safe_acceleration`]; the warm start is dropped. Every check on the data is
    /// made before any axis is solved.
    pub fn step(
        &mut self,
        state: &TranslationalState<T>,
        last_acceleration: &Vector3<T>,
        preview: &ReferencePreview<T, N>,
    ) -> Result<MpcOutput<T>, MpcFault<T>> {
        if let Err(error) = check_inputs(state, last_acceleration, preview) {
            return Err(self.fault(error));
        }
        let zero_bounds = || {
            let z = SVector::zeros();
            Bounds::new(z, z, z, z)
        };
        let mut problems = [(); 3].map(|_| (SVector::zeros(), zero_bounds()));
        let mut constant = T::zero();
        let mut finite = true;
        for (axis, (linear, bounds)) in Axis::ALL.into_iter().zip(problems.iter_mut()) {
            let (f, c, b) = self.axis_problem(axis, state, last_acceleration, preview);
            finite &= f.iter().all(|x| x.is_finite()) && c.is_finite();
            constant += c;
            *linear = f;
            *bounds = b;
        }
        if !(finite && constant.is_finite()) {
            return Err(self.fault(MpcError::InputOverflow));
        }
        if !self.factorized {
            return Err(self.fault(MpcError::SolverFailure));
        }
        if let Some(error) = problems.iter().find_map(|(_, b)| b.validate().err()) {
            return Err(self.fault(qp_runtime_error(error)));
        }
        let warm_start = match self.warm_start_policy {
            WarmStart::Cold => None,
            WarmStart::PreviousWorkingSet => self.previous_working_sets,
            WarmStart::ShiftedWorkingSet => self
                .previous_working_sets
                .map(|sets| sets.map(|w| shifted_working_set(&w))),
        };
        let warm_started = warm_start.is_some();

        let zero = T::zero();
        let mut status = Status::Optimal;
        let mut all_active_set = true;
        let mut iterations = 0usize;
        let mut objective = zero;
        let mut residuals = KktResiduals {
            stationarity: zero,
            primal: zero,
            complementarity: zero,
        };
        let mut active_constraints = 0usize;
        let mut usable = true;
        let mut left = self.settings.iteration_budget.unwrap_or(usize::MAX);
        let mut budget_exhausted = false;
        // Axes the budget did not reach at all: they fly their previous plan.
        let mut starved = [false; 3];
        for (axis, (linear, bounds)) in Axis::ALL.into_iter().zip(problems.iter()) {
            let a = axis as usize;
            let warm = warm_start.as_ref().map(|sets| &sets[a]);
            let result =
                self.axes[a].solve_capped(&self.condensing, axis, linear, bounds, warm, left);
            let solution = match result {
                Ok(solution) => solution,
                Err(error) => return Err(self.fault(qp_runtime_error(error))),
            };
            let cert = &solution.certificate;
            if self.settings.iteration_budget.is_some() {
                if cert.status == Status::MaxIterations && cert.iterations >= left {
                    budget_exhausted = true;
                    starved[a] = left == 0;
                }
                left = left.saturating_sub(cert.iterations);
            }
            usable &= solution.x.iter().all(|x| x.is_finite());
            status = worse(status, cert.status);
            all_active_set &= cert.solver != SolverKind::Admm;
            iterations += cert.iterations;
            objective += cert.objective;
            residuals.stationarity = larger(residuals.stationarity, cert.residuals.stationarity);
            residuals.primal = larger(residuals.primal, cert.residuals.primal);
            residuals.complementarity =
                larger(residuals.complementarity, cert.residuals.complementarity);
            active_constraints += cert.working_set.len();
        }
        usable &= objective.is_finite()
            && !matches!(status, Status::NumericalError | Status::PrimalInfeasible);
        if !usable {
            return Err(self.fault(MpcError::SolverFailure));
        }

        let mut acceleration = Vector3::zeros();
        let mut working_sets = [WorkingSet::empty(); 3];
        let mut active_set_outcome = (Status::Optimal, 0usize);
        for (axis, (_, bounds)) in Axis::ALL.into_iter().zip(problems.iter()) {
            let a = axis as usize;
            let qp = &self.axes[a];
            let solution = qp.solution();
            let (lo, hi) = (
                bounds.lower[0].max(bounds.row_lower[0]),
                bounds.upper[0].min(bounds.row_upper[0]),
            );
            if starved[a] {
                // The previous plan moved one sample on (its last input held).
                let previous = self.planned[a];
                self.planned[a] = SVector::from_fn(|i, _| previous[(i + 1).min(N - 1)]);
                working_sets[a] = self.previous_working_sets.map(|w| w[a]).unwrap_or_default();
            } else {
                self.planned[a] = solution.x;
                working_sets[a] = solution.certificate.working_set;
            }
            acceleration[a] = self.planned[a][0].clamp(lo, hi);
            if !qp.answered_unconstrained() {
                let (s, i) = qp.primary_outcome();
                active_set_outcome = (worse(active_set_outcome.0, s), active_set_outcome.1 + i);
            }
        }
        self.previous_working_sets = Some(working_sets);
        Ok(MpcOutput {
            acceleration,
            diagnostics: MpcDiagnostics {
                status,
                solver: if all_active_set {
                    SolverKind::ActiveSet
                } else {
                    SolverKind::Admm
                },
                iterations,
                active_set_outcome,
                cost: objective + constant,
                residuals,
                active_constraints,
                warm_started,
                budget_exhausted,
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

/// The input checks of a tick, in order: state, last acceleration, reference preview.
pub(crate) fn check_inputs<T: RealField + Copy, const N: usize>(
    state: &TranslationalState<T>,
    last_acceleration: &Vector3<T>,
    preview: &ReferencePreview<T, N>,
) -> Result<(), MpcError> {
    if !state.is_finite() {
        Err(MpcError::NonFiniteState)
    } else if !last_acceleration.iter().all(|a| a.is_finite()) {
        Err(MpcError::NonFiniteLastAcceleration)
    } else if !preview.is_finite() {
        Err(MpcError::NonFiniteReference)
    } else {
        Ok(())
    }
}

/// A per-solve QP error. The MPC checks its inputs first, so this only happens when finite
/// inputs overflow to a non-finite `f` or bound (absurd magnitudes).
pub(crate) fn qp_runtime_error(error: QpError) -> MpcError {
    match error {
        QpError::NonFiniteLinearCost | QpError::NonFiniteBound => MpcError::InputOverflow,
        _ => MpcError::SolverFailure,
    }
}

/// The working set of one axis from the previous solve moved one step forward in time:
/// the activity of `u_{j+1}` (and of the increment row `j+1`) becomes that of `u_j`. The
/// last bound keeps its activity (the shifted sequence repeats its last input) and the
/// last increment row starts inactive (the repeated input has zero increment).
pub fn shifted_working_set<const N: usize>(previous: &WorkingSet<N, N>) -> WorkingSet<N, N> {
    let mut shifted = WorkingSet::empty();
    shift_block(&mut shifted.bounds, &previous.bounds, true);
    shift_block(&mut shifted.rows, &previous.rows, false);
    shifted
}

pub(crate) fn shift_block(new_block: &mut [Activity], old_block: &[Activity], keep_last: bool) {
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
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    #[test]
    fn working_set_shifts_one_step() {
        let mut previous = WorkingSet::<4, 4>::empty();
        // u_1 at its upper bound, u_3 (last) at its lower bound; row 2 upper; u_0 lower
        // (already applied: drops out); last row lower (moves to row 2, and the new last
        // row starts inactive).
        previous.bounds[0] = Activity::Lower;
        previous.bounds[1] = Activity::Upper;
        previous.bounds[3] = Activity::Lower;
        previous.rows[2] = Activity::Upper;
        previous.rows[3] = Activity::Lower;
        let shifted = shifted_working_set(&previous);
        let mut expected = WorkingSet::<4, 4>::empty();
        expected.bounds[0] = Activity::Upper;
        expected.bounds[2] = Activity::Lower;
        expected.bounds[3] = Activity::Lower;
        expected.rows[1] = Activity::Upper;
        expected.rows[2] = Activity::Lower;
        assert_eq!(shifted, expected);
    }
}
