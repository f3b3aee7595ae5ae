//! Dual active-set method of Goldfarb and Idnani with Givens updates of the factors.
//!
//! # Factorization
//! With `H = L Lᵀ` (computed once) and the normals `N_A` of the `q` active constraints, the
//! method keeps `J = L⁻ᵀ Q` and an upper-triangular `R` (`q × q`) with
//! `Jᵀ N_A = [R; 0]`. Then `H⁻¹ = J Jᵀ`, the primal step for a new normal `n` is
//! `z = J₂ J₂ᵀ n`, and the dual step is `r = R⁻¹ J₁ᵀ n` (`J₁`: first `q` columns).
//! Adding a constraint rotates `Jᵀ n` into `R` with at most `N − q − 1` Givens rotations of
//! columns of `J` (one per further non-zero entry of `J₂ᵀ n`); dropping one restores the
//! triangle of `R` with Givens rotations. Each costs `O(N²)`; no `N × N` temporary is ever
//! formed.
//!
//! # Simple bounds
//! A bound `x_i ≥ l_i` has normal `e_i`, so `Jᵀ n` is row `i` of `J` (`O(N)`, no product),
//! and its violation is read off `x_i` (`O(1)`). Only general rows cost a dot product.
//!
//! # Warm start
//! A given working set is loaded by adding its (independent) constraints to the factors
//! without steps, then the equality-constrained optimum and its multipliers are computed;
//! constraints with negative multipliers are dropped until the pair is dual feasible, after
//! which the ordinary dual iterations continue. When the given set equals the set the
//! factors already represent (the previous solve's answer, as in MPC), the factors are
//! reused as they are: `H` and `A` never change, so `J` and `R` are still exact. When it
//! differs from the held set by fewer constraints than it holds, the held factors are
//! edited (drops and adds) instead of rebuilt.
//!
//! A wrong warm set costs more than none: each constraint with a negative multiplier is a
//! drop before the iterations proper, and the constraints of the optimum are added after
//! them. So when more than half of the loaded constraints have a multiplier below
//! `−dual_tolerance` at the first equality-constrained optimum, the solve restarts cold
//! from the empty set (once; the iterations spent loading stay counted against the cap).

mod factors;
mod selection;
mod verdict;
mod warm_start;

use nalgebra::{RealField, SMatrix, SVector};

use self::verdict::Guard;
use crate::QpError;
use crate::linalg::{col, forward_solve_lower};
use crate::problem::{Problem, downgrade_uncertified};
use crate::types::{Bounds, QpSolver, Solution, SolverKind, Status, WorkingSet};

/// Settings of the dual active-set method.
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
pub struct ActiveSetSettings<T> {
    /// Cap on the iterations (step computations: adds, drops and dual steps) of one solve.
    /// Bounds the solve time: each iteration costs `O(N² + N·M)`. Default: 300.
    pub max_iterations: usize,
    /// A constraint counts as violated when it is off by more than
    /// `primal_tolerance · (s + |bound|)` (rows measured after scaling by `1/‖A_j‖`; the
    /// test is evaluated as `violation > primal_tolerance · (s ‖A_j‖ + |bound|)` so that it
    /// cannot overflow). `s` is `1` unless every finite bound is below one in magnitude,
    /// then the largest of them (see the crate documentation's table of verdicts).
    /// Dimensionless. Default: `ε^0.7` (≈ 1.1e-11 in f64, ≈ 1.4e-5 in f32).
    pub primal_tolerance: T,
    /// A warm-start multiplier below `−dual_tolerance` is dropped before iterating.
    /// Units of the multipliers. Default: `ε^0.7`.
    pub dual_tolerance: T,
    /// A new constraint is treated as linearly dependent on the active ones when
    /// `‖J₂ᵀ n‖ ≤ dependence_tolerance · ‖Jᵀ n‖` (the sine of its angle to their span in the
    /// `H⁻¹` metric). Dimensionless. Default: `ε^0.6` (≈ 4e-10 in f64, ≈ 7e-5 in f32).
    /// Before such a constraint leads to an infeasibility verdict it is checked: see the
    /// crate documentation's table of verdicts.
    pub dependence_tolerance: T,
    /// Which violated constraint enters the working set next. Default:
    /// [`Selection::LargestDualGain`].
    pub selection: Selection,
}

/// The rule that picks the violated constraint the dual method adds next.
///
/// Any violated constraint keeps the method finite and exact (the dual objective rises
/// strictly at every full step); the rule only changes how many additions and drops it
/// takes, and what each iteration costs. Measured on the condensed MPC QP of eq. (10)
/// (60 variables, box plus acceleration-rate rows `u_i − u_{i−1}`), dense cold solves over
/// the 1 200 hard and random instances of the benchmark corpus (`cargo xtask
/// bench-report`), total iterations and the worst instance's, q_p = 10 / q_p = 100:
///
/// | rule | total | worst |
/// |---|---:|---:|
/// | [`Selection::LargestDistance`] | 85 397 / 96 468 | 104 / 115 |
/// | [`Selection::LargestViolation`] | 76 031 / 88 234 | 95 / 104 |
/// | [`Selection::LargestDualGain`] | 71 475 / 81 526 | 84 / 90 |
///
/// The dual-gain rule keeps a curvature per constraint, updated at each addition and
/// drop; on the small per-axis QPs of the MPC that update costs more than the iterations
/// it saves, which is why `kestrel-mpc` selects by largest violation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(feature = "serde", serde(rename_all = "snake_case"))]
pub enum Selection {
    /// The largest violation `l − aᵀx` or `aᵀx − u`, in the units of the bounds: bounds
    /// and rows compete as written. Suits rows whose bounds share the units of the simple
    /// bounds (such as rate rows). Not invariant to scaling a row.
    LargestViolation,
    /// The largest Euclidean distance to the violated half-space: a row's violation is
    /// divided by `‖A_j‖`. Invariant to scaling a row; the choice when rows are scaled
    /// arbitrarily against one another.
    LargestDistance,
    /// The largest gain of the dual objective for a full step on the constraint,
    /// `violation² / ‖J₂ᵀ n‖²` (the squared violation over the curvature of the dual
    /// along it, with `J₂` the null-space basis of the active normals in the `H⁻¹`
    /// metric). Invariant to scaling a row; costs an update of the curvatures per
    /// addition and drop, `O(span)` for banded rows. With a full working set (`N` active
    /// constraints) every curvature is zero up to rounding, and the choice is then made as
    /// under [`Selection::LargestViolation`]; likewise for the rest of a solve in which a
    /// constraint violated only by rounding was met.
    #[default]
    LargestDualGain,
}

impl<T: RealField + Copy> Default for ActiveSetSettings<T> {
    fn default() -> Self {
        let eps = T::default_epsilon();
        Self {
            max_iterations: 300,
            primal_tolerance: eps.powf(nalgebra::convert(0.7)),
            dual_tolerance: eps.powf(nalgebra::convert(0.7)),
            dependence_tolerance: eps.powf(nalgebra::convert(0.6)),
            selection: Selection::LargestDualGain,
        }
    }
}

impl<T: RealField + Copy> ActiveSetSettings<T> {
    /// Checks the settings: `max_iterations ≥ 1`, tolerances finite and positive,
    /// `dependence_tolerance < 1`.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] naming the first offending field otherwise.
    pub fn validate(&self) -> Result<(), QpError> {
        use crate::{QpSetting, error::first_failed};
        let positive = |v: T| v.is_finite() && v > T::zero();
        let checks = [
            (self.max_iterations >= 1, QpSetting::ActiveSetMaxIterations),
            (positive(self.primal_tolerance), QpSetting::PrimalTolerance),
            (positive(self.dual_tolerance), QpSetting::DualTolerance),
            (
                positive(self.dependence_tolerance) && self.dependence_tolerance < T::one(),
                QpSetting::DependenceTolerance,
            ),
        ];
        first_failed(&checks)
    }
}

/// Factors, working set and iterate of the dual active-set method.
#[derive(Debug, Clone)]
pub(crate) struct ActiveSetCore<T, const N: usize, const M: usize> {
    /// `L⁻ᵀ` (upper triangular): `J` of the empty working set.
    linv_t: SMatrix<T, N, N>,
    /// `J = L⁻ᵀ Q`.
    j: SMatrix<T, N, N>,
    /// Row range `[start, end)` outside which column `c` of `J` is exactly zero. With a
    /// block-diagonal `H` and rows that do not couple the blocks (the MPC's per-axis
    /// structure) the columns stay block-sparse: rotations between columns of different
    /// blocks are exact swaps, so products with `J` cost a fraction of `N²`.
    jspan: [(usize, usize); N],
    /// The spans of `L⁻ᵀ` (the `jspan` of the empty working set).
    linv_span: [(usize, usize); N],
    /// Upper-triangular `R` in its leading `q × q` block.
    r: SMatrix<T, N, N>,
    /// Constraint id of each active slot: `< N` a bound, `N + j` row `j`.
    active: [usize; N],
    /// Side of each active slot (`true`: upper).
    upper: [bool; N],
    /// Multipliers (`≥ 0`) of the active slots.
    mult: SVector<T, N>,
    /// Number of active constraints.
    q: usize,
    /// The set the factors represent.
    set: WorkingSet<N, M>,
    /// `false` after a numerical failure: the next solve refactorizes from `L⁻ᵀ`.
    valid: bool,
    x: SVector<T, N>,
    /// `Jᵀ n` of the constraint being added.
    d: SVector<T, N>,
    /// Primal step `z = J₂ J₂ᵀ n`.
    z: SVector<T, N>,
    /// Dual step `r = R⁻¹ J₁ᵀ n`.
    step: SVector<T, N>,
    /// `A x`, up to date outside the entries of `x` in `stale`.
    ax: SVector<T, M>,
    /// Range `[lo, hi)` of the entries of `x` changed since `ax` was last formed (empty
    /// when `lo ≥ hi`): only the rows whose span meets it are formed again.
    stale: (usize, usize),
    /// Range `[lo, hi)` outside which the primal step `z` is exactly zero.
    z_span: (usize, usize),
    /// `‖J₂ᵀ e_i‖²` per bound and `‖J₂ᵀ A_jᵀ‖²` per row: the curvature of the dual along
    /// each constraint, for [`Selection::LargestDualGain`]. Kept up to date by `add` and
    /// `drop_slot` (rotations inside `J₂` leave it unchanged).
    gain_bounds: SVector<T, N>,
    gain_rows: SVector<T, M>,
    /// The same with the empty working set (`J₂ = L⁻ᵀ`: the diagonal of `H⁻¹` and
    /// `A_j H⁻¹ A_jᵀ`), loaded by `reset`.
    gain_bounds0: SVector<T, N>,
    gain_rows0: SVector<T, M>,
    /// The curvatures are kept (the settings ask for [`Selection::LargestDualGain`]);
    /// otherwise `add` and `drop_slot` skip their update.
    track_gains: bool,
    /// Number of constraints set aside by the infeasibility guard (implied by the active
    /// ones, violated only by rounding), kept in `active[N − skipped..N]`; cleared by every
    /// addition and drop.
    skipped: u8,
}

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    pub(crate) fn new(problem: &Problem<T, N, M>) -> Result<Self, QpError> {
        let mut core = Self::zeroed();
        core.reinit(problem)?;
        Ok(core)
    }

    /// Zero factors and iterate: the storage [`ActiveSetCore::reinit`] fills.
    pub(crate) fn zeroed() -> Self {
        Self::zeroed_with(T::zero())
    }
}

impl<T: Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    /// [`ActiveSetCore::zeroed`] with the scalar's zero given, for `const` initializers:
    /// every field zero (the spans included; [`ActiveSetCore::reinit`] sets them).
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            linv_t: crate::const_zeros(zero),
            j: crate::const_zeros(zero),
            jspan: [(0, 0); N],
            linv_span: [(0, 0); N],
            r: crate::const_zeros(zero),
            active: [0; N],
            upper: [false; N],
            mult: crate::const_zeros(zero),
            q: 0,
            set: WorkingSet::empty(),
            valid: false,
            x: crate::const_zeros(zero),
            d: crate::const_zeros(zero),
            z: crate::const_zeros(zero),
            step: crate::const_zeros(zero),
            ax: crate::const_zeros(zero),
            stale: (0, 0),
            z_span: (0, 0),
            gain_bounds: crate::const_zeros(zero),
            gain_rows: crate::const_zeros(zero),
            gain_bounds0: crate::const_zeros(zero),
            gain_rows0: crate::const_zeros(zero),
            track_gains: false,
            skipped: 0,
        }
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    /// Factorizes `problem.h` in place (`L`, then `L⁻ᵀ`) and empties the working set and
    /// the iterate, leaving `self` as [`ActiveSetCore::new`] builds it. On an error the
    /// factors are partly overwritten.
    pub(crate) fn reinit(&mut self, problem: &Problem<T, N, M>) -> Result<(), QpError> {
        self.linv_t.fill(T::zero());
        self.j.copy_from(&problem.h);
        self.jspan = [(0, N); N];
        self.linv_span = [(0, N); N];
        self.r.fill(T::zero());
        self.active = [0; N];
        self.upper = [false; N];
        self.mult.fill(T::zero());
        self.q = 0;
        self.set = WorkingSet::empty();
        self.valid = true;
        self.x.fill(T::zero());
        self.d.fill(T::zero());
        self.z.fill(T::zero());
        self.step.fill(T::zero());
        self.ax.fill(T::zero());
        self.stale = (0, N);
        self.z_span = (0, N);
        // L into `j`, then the columns of L⁻¹ (= rows of L⁻ᵀ) one at a time through `d`.
        if !crate::linalg::cholesky_in_place(&mut self.j) {
            return Err(QpError::HessianNotPositiveDefinite);
        }
        for c in 0..N {
            self.d.fill(T::zero());
            self.d[c] = T::one();
            forward_solve_lower(&self.j, self.d.as_mut_slice());
            for i in 0..N {
                self.linv_t[(c, i)] = self.d[i];
            }
        }
        if !self.linv_t.iter().all(|v| v.is_finite()) {
            return Err(QpError::HessianNotPositiveDefinite);
        }
        for (c, span) in self.linv_span.iter_mut().enumerate() {
            let column = col(&self.linv_t, c);
            let first = column.iter().position(|v| *v != T::zero());
            let last = column.iter().rposition(|v| *v != T::zero());
            *span = match (first, last) {
                (Some(first), Some(last)) => (first, last + 1),
                _ => (c, c + 1),
            };
        }
        self.gain_bounds0.fill(T::zero());
        self.gain_rows0.fill(T::zero());
        for c in 0..N {
            let column = col(&self.linv_t, c);
            for (g, &v) in self.gain_bounds0.iter_mut().zip(column) {
                *g += v * v;
            }
            for (j, g) in self.gain_rows0.iter_mut().enumerate() {
                let v = problem.row_dot(j, column);
                *g += v * v;
            }
        }
        self.reset();
        Ok(())
    }

    /// Empty working set, `J = L⁻ᵀ`.
    fn reset(&mut self) {
        self.j.copy_from(&self.linv_t);
        self.jspan = self.linv_span;
        self.gain_bounds = self.gain_bounds0;
        self.gain_rows = self.gain_rows0;
        self.q = 0;
        self.set = WorkingSet::empty();
        self.mult.fill(T::zero());
        self.valid = true;
        self.skipped = 0;
    }

    /// Runs the method; returns the outcome and the iteration count.
    pub(crate) fn run(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm: Option<&WorkingSet<N, M>>,
    ) -> (Status, usize) {
        let max_iter = settings.max_iterations;
        let mut iterations = 0usize;
        self.skipped = 0;
        let track = settings.selection == Selection::LargestDualGain;
        if track != self.track_gains {
            // The held curvatures are not those of the held factors: start from `L⁻ᵀ`.
            self.track_gains = track;
            self.valid = false;
        }
        match warm {
            // Same set as the held factors: nothing to do.
            Some(w) if self.valid && *w == self.set => {}
            // A nearby set (e.g. the previous one shifted by a tick): edit the held factors
            // when that takes fewer updates than loading the whole set afresh.
            Some(w) if self.valid && self.edit_cost(w) < w.len() => {
                iterations = self.drop_outside(problem, settings, w);
                iterations += self.load(problem, settings, w, iterations);
            }
            Some(w) => {
                self.reset();
                iterations = self.load(problem, settings, w, 0);
            }
            None => self.reset(),
        }
        if !bounds.is_consistent() {
            self.primal_from_factor(f, bounds);
            return (Status::PrimalInfeasible, iterations);
        }
        self.primal_from_factor(f, bounds);
        // A warm set whose equality-constrained optimum has more wrong-signed multipliers
        // than right ones costs more (a drop for each wrong one, then the adds) than a cold
        // start: restart cold. Checked once, on the solve just made; the iterations spent
        // on loading stay counted against the cap.
        if warm.is_some() && self.warm_set_is_wrong(settings) {
            self.reset();
            self.primal_from_factor(f, bounds);
        }
        // Make the starting pair dual feasible (only a warm start can violate this).
        if !self.drop_negative_multipliers(problem, settings, f, bounds, &mut iterations) {
            return self.finish(Status::MaxIterations, iterations);
        }
        let eps = T::default_epsilon();
        let floor = Self::primal_floor(problem, bounds);
        // Set once the guard finds a constraint violated only by rounding: the choice then
        // follows the violations for the rest of the solve (under the dual-gain rule such
        // constraints, of zero curvature, would otherwise win every selection).
        let mut by_violation = false;
        // `refined`: `x` and the multipliers were last computed from the factors, with no
        // step or drop since. Both verdicts (optimal, infeasible) are only given on such
        // an iterate, so that the drift of the step updates (large when the data is large
        // against the bounds) can neither hide a violation nor fake one.
        let mut refined = true;
        'outer: loop {
            let Some((k, upper)) =
                self.most_violated(problem, settings, bounds, floor, by_violation)
            else {
                if refined {
                    return self.finish(Status::Optimal, iterations);
                }
                // Recompute x and the multipliers from the factors (removes the drift of
                // the step updates) and check once more; a multiplier that comes out
                // negative beyond rounding is dropped as in a warm start.
                if !self.dual_feasible_from_factor(problem, settings, f, bounds, &mut iterations) {
                    return self.finish(Status::MaxIterations, iterations);
                }
                refined = true;
                continue;
            };
            let b = Self::rhs(bounds, k, upper);
            let mut added_mult = T::zero();
            // `d = Jᵀ n` is computed once per added constraint; drops rotate it along.
            self.compute_d(problem, k, upper);
            loop {
                if iterations >= max_iter {
                    return self.finish(Status::MaxIterations, iterations);
                }
                iterations += 1;
                let q = self.active_count();
                let norms = self.d_norms();
                let mut dependent = self.is_dependent_with(settings, norms);
                // Dual step r = R⁻¹ d₁.
                for a in 0..q {
                    self.step[a] = self.d[a];
                }
                Self::back_solve_r(&self.r, &mut self.step, q);
                let mut step_max = T::zero();
                for a in 0..q {
                    step_max = step_max.max(self.step[a].abs());
                }
                let threshold = eps * step_max;
                let mut blocking: Option<(usize, T)> = None;
                for a in 0..q {
                    let ra = self.step[a];
                    if ra > threshold {
                        let ratio = self.mult[a] / ra;
                        match blocking {
                            Some((_, t)) if t <= ratio => {}
                            _ => blocking = Some((a, ratio)),
                        }
                    }
                }
                if dependent && blocking.is_none() {
                    if !refined {
                        // Confirm the violation on the iterate recomputed from the factors
                        // before calling the problem infeasible.
                        if !self.dual_feasible_from_factor(
                            problem,
                            settings,
                            f,
                            bounds,
                            &mut iterations,
                        ) {
                            return self.finish(Status::MaxIterations, iterations);
                        }
                        refined = true;
                        continue 'outer;
                    }
                    match self
                        .guard_infeasibility(problem, settings, bounds, k, upper, norms, floor)
                    {
                        Guard::Infeasible => {
                            return self.finish(Status::PrimalInfeasible, iterations);
                        }
                        Guard::Implied => {
                            if !self.skip(k, upper) {
                                return self.fail(iterations);
                            }
                            by_violation = true;
                            continue 'outer;
                        }
                        Guard::NearlyIndependent => dependent = false,
                    }
                }
                if dependent {
                    // n lies in the span of the active normals: step in the dual only.
                    let Some((pos, t1)) = blocking else {
                        return self.fail(iterations);
                    };
                    self.dual_step(t1);
                    added_mult += t1;
                    self.drop_slot(problem, pos);
                    refined = false;
                    continue;
                }
                // Primal step z = J₂ d₂.
                self.primal_step();
                let (_, tail) = norms;
                let slack = Self::normal_dot(problem, k, upper, &self.x) - b;
                let t2 = (-slack).max(T::zero()) / tail;
                if !t2.is_finite() {
                    return self.fail(iterations);
                }
                refined = false;
                match blocking {
                    Some((pos, t1)) if t1 < t2 => {
                        self.primal_move(t1);
                        self.dual_step(t1);
                        added_mult += t1;
                        self.drop_slot(problem, pos);
                    }
                    _ => {
                        self.primal_move(t2);
                        self.dual_step(t2);
                        added_mult += t2;
                        if !self.add(problem, k, upper, added_mult) {
                            return self.fail(iterations);
                        }
                        break;
                    }
                }
            }
        }
    }

    /// Sets `(x, u)` to the equality-constrained optimum of the active set, dropping the
    /// most negative multiplier (below `−dual_tolerance`) until none is left; the remaining
    /// multipliers are clamped at zero. Each drop is an iteration; `false` at the cap.
    fn dual_feasible_from_factor(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        iterations: &mut usize,
    ) -> bool {
        self.primal_from_factor(f, bounds);
        self.drop_negative_multipliers(problem, settings, f, bounds, iterations)
    }

    /// `true` when more than half of the active constraints have a multiplier below
    /// `−dual_tolerance` at the equality-constrained optimum (`x` and the multipliers as
    /// [`Self::primal_from_factor`] left them). Each such constraint costs a drop before
    /// the iterations proper, and the constraints kept are fewer than the ones dropped, so
    /// a cold start (no drops, the kept ones added again) is cheaper. `O(q)`.
    fn warm_set_is_wrong(&self, settings: &ActiveSetSettings<T>) -> bool {
        let q = self.q;
        let wrong = self
            .mult
            .iter()
            .take(q)
            .filter(|&&u| u < -settings.dual_tolerance)
            .count();
        2 * wrong > q
    }

    /// [`Self::dual_feasible_from_factor`] after its first solve: `x` and the multipliers
    /// are those of [`Self::primal_from_factor`] on the held factors.
    fn drop_negative_multipliers(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        iterations: &mut usize,
    ) -> bool {
        loop {
            let mut worst = None;
            let mut worst_val = -settings.dual_tolerance;
            for a in 0..self.active_count() {
                if self.mult[a] < worst_val {
                    worst_val = self.mult[a];
                    worst = Some(a);
                }
            }
            let Some(pos) = worst else { break };
            if *iterations >= settings.max_iterations {
                return false;
            }
            *iterations += 1;
            self.drop_slot(problem, pos);
            self.primal_from_factor(f, bounds);
        }
        for a in 0..self.active_count() {
            self.mult[a] = self.mult[a].max(T::zero());
        }
        true
    }

    /// `u ← max(0, u − t r)` on the active slots.
    fn dual_step(&mut self, t: T) {
        for a in 0..self.active_count() {
            self.mult[a] = (self.mult[a] - t * self.step[a]).max(T::zero());
        }
    }

    fn finish(&mut self, status: Status, iterations: usize) -> (Status, usize) {
        let finite =
            self.x.iter().all(|v| v.is_finite()) && self.mult.iter().all(|v| v.is_finite());
        if finite {
            (status, iterations)
        } else {
            self.fail(iterations)
        }
    }

    /// The number of active constraints, `q`, which never exceeds `N`: the `min` states
    /// that to the compiler, so that indexing the `N`-sized buffers below `q` needs no
    /// bounds check (and links no panic).
    #[inline]
    pub(super) fn active_count(&self) -> usize {
        self.q.min(N)
    }

    fn fail(&mut self, iterations: usize) -> (Status, usize) {
        self.valid = false;
        (Status::NumericalError, iterations)
    }

    /// Writes `x`, the duals and the working set into `sol`.
    pub(crate) fn fill(&self, sol: &mut Solution<T, N, M>) {
        sol.x = self.x;
        sol.bound_duals.fill(T::zero());
        sol.row_duals.fill(T::zero());
        for a in 0..self.active_count() {
            let k = self.active[a];
            let value = if self.upper[a] {
                self.mult[a]
            } else {
                -self.mult[a]
            };
            if k < N {
                sol.bound_duals[k] = value;
            } else if let Some(slot) = sol.row_duals.get_mut(k - N) {
                *slot = value;
            }
        }
        sol.certificate.working_set = if self.valid {
            self.set
        } else {
            WorkingSet::empty()
        };
    }
}

/// Checks the per-solve data.
pub(crate) fn validate_inputs<T: RealField + Copy, const N: usize, const M: usize>(
    f: &SVector<T, N>,
    bounds: &Bounds<T, N, M>,
) -> Result<(), QpError> {
    if !f.iter().all(|v| v.is_finite()) {
        return Err(QpError::NonFiniteLinearCost);
    }
    bounds.validate()
}

/// Dual active-set QP solver (Goldfarb–Idnani) for fixed `H` and `A`.
///
/// See the [crate documentation](crate) for the method and its cost. Holds `H`, `Aᵀ`,
/// `L⁻ᵀ`, `J`, `R` (five `N × N`-sized matrices for `M = N`) and a few vectors.
#[derive(Debug, Clone)]
pub struct ActiveSetSolver<T, const N: usize, const M: usize> {
    problem: Problem<T, N, M>,
    core: ActiveSetCore<T, N, M>,
    settings: ActiveSetSettings<T>,
    solution: Solution<T, N, M>,
    scratch_n: SVector<T, N>,
    scratch_m: SVector<T, M>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetSolver<T, N, M> {
    /// Validates `H` (finite, symmetric, positive definite) and `A` (finite), factorizes
    /// `H = L Lᵀ` and stores `L⁻ᵀ`.
    ///
    /// # Errors
    /// [`QpError::NonFiniteHessian`], [`QpError::NonFiniteConstraintMatrix`],
    /// [`QpError::HessianNotSymmetric`], [`QpError::HessianNotPositiveDefinite`],
    /// [`QpError::InvalidSettings`].
    pub fn new(
        h: &SMatrix<T, N, N>,
        a: &SMatrix<T, M, N>,
        settings: ActiveSetSettings<T>,
    ) -> Result<Self, QpError> {
        settings.validate()?;
        let problem = Problem::new(h, a)?;
        let core = ActiveSetCore::new(&problem)?;
        Ok(Self {
            problem,
            core,
            settings,
            solution: Solution::zeroed(),
            scratch_n: SVector::zeros(),
            scratch_m: SVector::zeros(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &ActiveSetSettings<T> {
        &self.settings
    }

    /// Replaces the settings.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] (the old settings are kept).
    pub fn set_settings(&mut self, settings: ActiveSetSettings<T>) -> Result<(), QpError> {
        settings.validate()?;
        self.settings = settings;
        Ok(())
    }

    /// The answer of the last solve (before the first solve: zeros with status
    /// [`Status::NumericalError`]).
    pub fn solution(&self) -> &Solution<T, N, M> {
        &self.solution
    }
}

/// Runs the active set into `solution` (shared with the composed solver).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_active_set<T: RealField + Copy, const N: usize, const M: usize>(
    problem: &Problem<T, N, M>,
    core: &mut ActiveSetCore<T, N, M>,
    settings: &ActiveSetSettings<T>,
    f: &SVector<T, N>,
    bounds: &Bounds<T, N, M>,
    warm_start: Option<&WorkingSet<N, M>>,
    solution: &mut Solution<T, N, M>,
    scratch_n: &mut SVector<T, N>,
    scratch_m: &mut SVector<T, M>,
) {
    let (status, iterations) = core.run(problem, settings, f, bounds, warm_start);
    core.fill(solution);
    solution.certificate.status = status;
    solution.certificate.solver = SolverKind::ActiveSet;
    solution.certificate.iterations = iterations;
    let scales = problem.certify(f, bounds, solution, scratch_n, scratch_m);
    downgrade_uncertified(solution, scales, problem.acceptance);
}

impl<T: RealField + Copy, const N: usize, const M: usize> QpSolver<T, N, M>
    for ActiveSetSolver<T, N, M>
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
            &mut self.core,
            &self.settings,
            f,
            bounds,
            warm_start,
            &mut self.solution,
            &mut self.scratch_n,
            &mut self.scratch_m,
        );
        Ok(&self.solution)
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests;
