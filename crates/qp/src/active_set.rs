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

use nalgebra::{RealField, SMatrix, SVector};

use crate::QpError;
use crate::linalg::{
    axpy, col, col_mut, dot, forward_solve_lower, givens, rotate, swap_scaled, two_cols_mut,
};
use crate::problem::{Problem, downgrade_uncertified, span_dot};
use crate::types::{Activity, Bounds, QpSolver, Solution, SolverKind, Status, WorkingSet};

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
    /// `primal_tolerance · (1 + |bound|)` (rows measured after scaling by `1/‖A_j‖`; the
    /// test is evaluated as `violation > primal_tolerance · (‖A_j‖ + |bound|)` so that it
    /// cannot overflow).
    /// Dimensionless. Default: `ε^0.7` (≈ 1.1e-11 in f64, ≈ 1.4e-5 in f32).
    pub primal_tolerance: T,
    /// A warm-start multiplier below `−dual_tolerance` is dropped before iterating.
    /// Units of the multipliers. Default: `ε^0.7`.
    pub dual_tolerance: T,
    /// A new constraint is treated as linearly dependent on the active ones when
    /// `‖J₂ᵀ n‖ ≤ dependence_tolerance · ‖Jᵀ n‖` (the sine of its angle to their span in the
    /// `H⁻¹` metric). Dimensionless. Default: `ε^0.6` (≈ 4e-10 in f64, ≈ 7e-5 in f32).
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
    /// addition and drop, `O(span)` for banded rows.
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
}

/// The running choice of [`ActiveSetCore::best_dual_gain`]: the constraint with the
/// largest `violation² / curvature` so far (`gain`); once it has no positive curvature
/// (`dependent`: it depends on the active constraints, or rounding made it so), nothing
/// replaces it.
struct GainChoice<T> {
    best: Option<(usize, bool)>,
    gain: T,
    dependent: bool,
}

impl<T: RealField + Copy> GainChoice<T> {
    /// Offers a violated constraint (`v > 0`). The comparison with the best so far goes
    /// first: it rejects most violated constraints with one multiplication (a curvature
    /// that is not positive always passes it); `eligible` (the tolerance and activity
    /// tests) is evaluated only for a constraint that would win.
    #[inline(always)]
    fn offer(
        &mut self,
        id: usize,
        upper: bool,
        v: T,
        curvature: T,
        eligible: impl FnOnce() -> bool,
    ) {
        if (self.best.is_none() || v * v > self.gain * curvature) && !self.dependent && eligible() {
            let positive = curvature > T::zero();
            self.dependent = !positive;
            if positive {
                self.gain = v * v / curvature;
            }
            self.best = Some((id, upper));
        }
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    pub(crate) fn new(problem: &Problem<T, N, M>) -> Result<Self, QpError> {
        let mut core = Self::zeroed();
        core.reinit(problem)?;
        Ok(core)
    }

    /// Zero factors and iterate: the storage [`ActiveSetCore::reinit`] fills.
    ///
    /// Out of line (as the other placeholders of the in-place construction path): a
    /// non-inlined constructor writes straight into its caller's storage, while an inlined
    /// one was built through stack temporaries (the firmware's construction peak grew from
    /// 127 KB to 203 KB without this attribute).
    #[inline(never)]
    pub(crate) fn zeroed() -> Self {
        Self {
            linv_t: SMatrix::zeros(),
            j: SMatrix::zeros(),
            jspan: [(0, N); N],
            linv_span: [(0, N); N],
            r: SMatrix::zeros(),
            active: [0; N],
            upper: [false; N],
            mult: SVector::zeros(),
            q: 0,
            set: WorkingSet::empty(),
            valid: true,
            x: SVector::zeros(),
            d: SVector::zeros(),
            z: SVector::zeros(),
            step: SVector::zeros(),
            ax: SVector::zeros(),
            stale: (0, N),
            z_span: (0, N),
            gain_bounds: SVector::zeros(),
            gain_rows: SVector::zeros(),
            gain_bounds0: SVector::zeros(),
            gain_rows0: SVector::zeros(),
            track_gains: false,
        }
    }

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

    /// `gain += sign · (Jᵀ n)_c²` for every constraint `n` that meets column `c` of `J`
    /// (the column joins `J₂` with `sign = 1`, leaves it with `sign = −1`).
    #[inline]
    fn update_gains(&mut self, problem: &Problem<T, N, M>, c: usize, sign: T) {
        if self.track_gains {
            self.update_tracked_gains(problem, c, sign);
        }
    }

    /// [`Self::update_gains`] when the curvatures are kept. Out of line, as
    /// [`Self::best_dual_gain`]: the other rules' code around it stays compact.
    #[inline(never)]
    fn update_tracked_gains(&mut self, problem: &Problem<T, N, M>, c: usize, sign: T) {
        let (lo, hi) = self.jspan.get(c).copied().unwrap_or((0, N));
        let column = col(&self.j, c);
        let gains = self
            .gain_bounds
            .as_mut_slice()
            .get_mut(lo..hi)
            .unwrap_or(&mut []);
        for (g, &v) in gains.iter_mut().zip(column.get(lo..hi).unwrap_or(&[])) {
            *g += sign * (v * v);
        }
        let gains = self.gain_rows.as_mut_slice();
        for j in problem.rows_meeting(lo, hi) {
            if let Some(g) = gains.get_mut(j) {
                let v = problem.row_dot(j, column);
                *g += sign * (v * v);
            }
        }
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
    }

    /// `nᵀ v` for constraint `k` on side `upper` (normal `±e_k` or `±A_j`).
    #[inline]
    fn normal_dot(problem: &Problem<T, N, M>, k: usize, upper: bool, v: &SVector<T, N>) -> T {
        let s = if k < N {
            v[k]
        } else {
            problem.row_dot(k - N, v.as_slice())
        };
        if upper { -s } else { s }
    }

    /// Right-hand side `b` of `nᵀ x ≥ b`.
    #[inline]
    fn rhs(bounds: &Bounds<T, N, M>, k: usize, upper: bool) -> T {
        match (k < N, upper) {
            (true, false) => bounds.lower[k],
            (true, true) => -bounds.upper[k],
            (false, false) => bounds.row_lower[k - N],
            (false, true) => -bounds.row_upper[k - N],
        }
    }

    fn set_activity(&mut self, k: usize, activity: Activity) {
        if k < N {
            self.set.bounds[k] = activity;
        } else if let Some(slot) = self.set.rows.get_mut(k - N) {
            *slot = activity;
        }
    }

    /// The non-zero part of column `c` of `J` and its first row.
    #[inline]
    fn jcol(&self, c: usize) -> (&[T], usize) {
        let (start, end) = self.jspan.get(c).copied().unwrap_or((0, N));
        (col(&self.j, c).get(start..end).unwrap_or(&[]), start)
    }

    /// `jcol(c)ᵀ v`.
    #[inline]
    fn jcol_dot(&self, c: usize, v: &[T]) -> T {
        let (column, start) = self.jcol(c);
        dot(column, v.get(start..).unwrap_or(&[]))
    }

    /// `v += alpha · J[:, c]` over the span of the column.
    #[inline]
    fn jcol_axpy(&self, c: usize, alpha: T, v: &mut SVector<T, N>) {
        let (column, start) = self.jcol(c);
        axpy(
            v.as_mut_slice().get_mut(start..).unwrap_or(&mut []),
            alpha,
            column,
        );
    }

    /// Applies the Givens rotation `(cs, sn)` to columns `a < b` of `J`, keeping the spans.
    fn rotate_j(&mut self, a: usize, b: usize, cs: T, sn: T) {
        if sn == T::zero() {
            return;
        }
        let (Some(&(la, ha)), Some(&(lb, hb))) = (self.jspan.get(a), self.jspan.get(b)) else {
            return;
        };
        let (lo, hi) = (la.min(lb), ha.max(hb));
        let (ca, cb) = two_cols_mut(&mut self.j, a, b);
        if cs == T::zero() {
            // An exact swap (with a sign): moves over the two spans, no arithmetic beyond
            // the sign, and the supports swap too. Disjoint spans (columns of different
            // blocks) are moved one at a time, not over the gap between them.
            if ha <= lb || hb <= la {
                for (l, h) in [(la, ha), (lb, hb)] {
                    if let (Some(ra), Some(rb)) = (ca.get_mut(l..h), cb.get_mut(l..h)) {
                        swap_scaled(ra, rb, sn);
                    }
                }
            } else if let (Some(ra), Some(rb)) = (ca.get_mut(lo..hi), cb.get_mut(lo..hi)) {
                swap_scaled(ra, rb, sn);
            }
            self.jspan.swap(a, b);
            return;
        }
        if let (Some(ra), Some(rb)) = (ca.get_mut(lo..hi), cb.get_mut(lo..hi)) {
            rotate(ra, rb, cs, sn);
        }
        self.jspan[a] = (lo, hi);
        self.jspan[b] = (lo, hi);
    }

    /// `d = Jᵀ n`: a row of `J` for a bound, `N` dot products for a row.
    ///
    /// `J` is exactly zero outside the spans, so the products run over the non-zeros of
    /// `n` without looking at the spans (no branch per column): the terms outside a span
    /// are exact zeros (in particular `d_c = 0` exactly when the spans do not meet).
    fn compute_d(&mut self, problem: &Problem<T, N, M>, k: usize, upper: bool) {
        let columns = self.j.as_slice().chunks_exact(N.max(1));
        let out = self.d.as_mut_slice().iter_mut().zip(columns);
        let sign = if upper { -T::one() } else { T::one() };
        if k < N {
            for (dc, column) in out {
                *dc = sign * column.get(k).copied().unwrap_or_else(T::zero);
            }
        } else {
            let (a, start) = problem.row(k - N);
            let end = start + a.len();
            for (dc, column) in out {
                *dc = sign * span_dot(a, column.get(start..end).unwrap_or(&[]));
            }
        }
    }

    /// The primal step `z = J₂ d₂` (only the columns with `d_c ≠ 0`, over their spans).
    fn primal_step(&mut self) {
        // The columns with `d_c ≠ 0` are listed first.
        let mut nonzero = [0usize; N];
        let count = self.list_nonzero_tail(&mut nonzero);
        let z = self.z.as_mut_slice();
        z.fill(T::zero());
        let (mut z_lo, mut z_hi) = (N, 0);
        for &c in nonzero.get(..count).unwrap_or(&[]) {
            let (lo, hi) = self.jspan.get(c).copied().unwrap_or((0, N));
            let column = col(&self.j, c).get(lo..hi).unwrap_or(&[]);
            axpy(z.get_mut(lo..).unwrap_or(&mut []), self.d[c], column);
            (z_lo, z_hi) = (z_lo.min(lo), z_hi.max(hi));
        }
        self.z_span = (z_lo, z_hi);
    }

    /// Lists the columns `c ≥ q` with `d_c ≠ 0` in increasing order; returns how many.
    /// Without a branch per column: in the MPC they are scattered among the others in no
    /// pattern a predictor learns.
    #[inline]
    fn list_nonzero_tail(&self, list: &mut [usize; N]) -> usize {
        let mut count = 0usize;
        for c in self.q..N {
            if let Some(slot) = list.get_mut(count) {
                *slot = c;
            }
            count += usize::from(self.d[c] != T::zero());
        }
        count
    }

    /// `x += t z` over the span of `z`, which marks those entries of `x` stale for `A x`.
    fn primal_move(&mut self, t: T) {
        let (lo, hi) = self.z_span;
        if let (Some(x), Some(z)) = (
            self.x.as_mut_slice().get_mut(lo..hi),
            self.z.as_slice().get(lo..hi),
        ) {
            axpy(x, t, z);
        }
        if lo < hi {
            self.stale = if self.stale.0 < self.stale.1 {
                (self.stale.0.min(lo), self.stale.1.max(hi))
            } else {
                (lo, hi)
            };
        }
    }

    /// `(‖d‖², ‖d₂‖²)` with `d₂` the entries `q..N`.
    fn d_norms(&self) -> (T, T) {
        let d = self.d.as_slice();
        let tail = d.get(self.q..).unwrap_or(&[]);
        let head = d.get(..self.q).unwrap_or(&[]);
        let t = dot(tail, tail);
        (dot(head, head) + t, t)
    }

    fn is_dependent(&self, settings: &ActiveSetSettings<T>) -> bool {
        self.is_dependent_with(settings, self.d_norms())
    }

    /// [`Self::is_dependent`] with the norms `(‖d‖², ‖d₂‖²)` of [`Self::d_norms`] given.
    fn is_dependent_with(&self, settings: &ActiveSetSettings<T>, (all, tail): (T, T)) -> bool {
        let tol = settings.dependence_tolerance;
        // NaN counts as dependent.
        let independent = tail > tol * tol * all;
        self.q >= N || !independent
    }

    /// Adds constraint `k` (whose `Jᵀ n` is in `d`) with multiplier `value`.
    fn add(&mut self, problem: &Problem<T, N, M>, k: usize, upper: bool, value: T) -> bool {
        let q = self.q;
        if q >= N {
            return false;
        }
        // The columns `q..N` of `J` are only an orthonormal basis of the null space of the
        // active normals: their order and any rotation among them are free. So only the
        // columns with `d_c ≠ 0` are rotated (pairwise, from the last one upwards), and the
        // one left is moved to position `q` by an exact swap; the columns with `d_c = 0`
        // (in the MPC, those of the other axes and those whose span misses the constraint)
        // are not touched at all.
        let mut last: Option<usize> = None;
        for c in (q..N).rev() {
            let dc = self.d[c];
            if dc == T::zero() {
                continue;
            }
            if let Some(l) = last {
                let (cs, sn, rr) = givens(dc, self.d[l]);
                self.rotate_j(c, l, cs, sn);
                self.d[c] = rr;
                self.d[l] = T::zero();
            }
            last = Some(c);
        }
        if let Some(l) = last
            && l != q
        {
            self.rotate_j(q, l, T::zero(), T::one());
            self.d[q] = self.d[l];
            self.d[l] = T::zero();
        }
        let rcol = col_mut(&mut self.r, q).iter_mut();
        for (dst, src) in rcol.zip(self.d.as_slice()).take(q + 1) {
            *dst = *src;
        }
        if let (Some(a), Some(u), Some(m)) = (
            self.active.get_mut(q),
            self.upper.get_mut(q),
            self.mult.get_mut(q),
        ) {
            *a = k;
            *u = upper;
            *m = value;
        }
        self.q = q + 1;
        self.update_gains(problem, q, -T::one());
        self.set_activity(
            k,
            if upper {
                Activity::Upper
            } else {
                Activity::Lower
            },
        );
        true
    }

    /// Drops the active slot `pos` and restores the triangle of `R`.
    fn drop_slot(&mut self, problem: &Problem<T, N, M>, pos: usize) {
        let q = self.q;
        if pos >= q {
            return;
        }
        self.set_activity(self.active[pos], Activity::Inactive);
        for c in pos..q - 1 {
            self.active[c] = self.active[c + 1];
            self.upper[c] = self.upper[c + 1];
            self.mult[c] = self.mult[c + 1];
            let src = (c + 1) * N;
            self.r.as_mut_slice().copy_within(src..src + c + 2, c * N);
        }
        for c in pos..q - 1 {
            let (cs, sn, rr) = givens(self.r[(c, c)], self.r[(c + 1, c)]);
            self.r[(c, c)] = rr;
            self.r[(c + 1, c)] = T::zero();
            if sn != T::zero() {
                for k in (c + 1)..(q - 1) {
                    let a = self.r[(c, k)];
                    let b = self.r[(c + 1, k)];
                    self.r[(c, k)] = cs * a + sn * b;
                    self.r[(c + 1, k)] = cs * b - sn * a;
                }
                self.rotate_j(c, c + 1, cs, sn);
                // Keep `d = Jᵀ n` of the constraint being added consistent with the new J.
                let (dc, dn) = (self.d[c], self.d[c + 1]);
                self.d[c] = cs * dc + sn * dn;
                self.d[c + 1] = cs * dn - sn * dc;
            }
        }
        self.q = q - 1;
        self.update_gains(problem, q - 1, T::one());
        self.mult[q - 1] = T::zero();
    }

    /// Activity of constraint `k` in a working set.
    fn activity_in(set: &WorkingSet<N, M>, k: usize) -> Activity {
        if k < N {
            set.bounds.get(k).copied().unwrap_or_default()
        } else {
            set.rows.get(k - N).copied().unwrap_or_default()
        }
    }

    /// Factor updates needed to turn the held set into `warm`: drops plus adds.
    fn edit_cost(&self, warm: &WorkingSet<N, M>) -> usize {
        let pairs = self.set.bounds.iter().zip(warm.bounds.iter());
        let rows = self.set.rows.iter().zip(warm.rows.iter());
        pairs
            .chain(rows)
            .map(|(held, wanted)| match (held, wanted) {
                (a, b) if a == b => 0,
                (Activity::Inactive, _) | (_, Activity::Inactive) => 1,
                _ => 2,
            })
            .sum()
    }

    /// Drops the held constraints that `warm` does not hold on the same side (last slot
    /// first, the cheapest order); returns the number of drops (at most `max_iterations`).
    fn drop_outside(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        warm: &WorkingSet<N, M>,
    ) -> usize {
        let mut updates = 0usize;
        for pos in (0..self.q).rev() {
            if updates >= settings.max_iterations {
                break;
            }
            let (k, upper) = (self.active[pos], self.upper[pos]);
            let side = if upper {
                Activity::Upper
            } else {
                Activity::Lower
            };
            if Self::activity_in(warm, k) != side {
                self.drop_slot(problem, pos);
                updates += 1;
            }
        }
        updates
    }

    /// Adds the constraints of a warm-start working set that the factors do not hold yet
    /// (no steps; linearly dependent ones are skipped); returns the number of factor updates
    /// made, stopping when `done + updates` reaches `max_iterations`.
    fn load(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        warm: &WorkingSet<N, M>,
        done: usize,
    ) -> usize {
        let mut updates = 0usize;
        let bounds = warm.bounds.iter().enumerate();
        let rows = warm.rows.iter().enumerate().map(|(j, a)| (N + j, a));
        for (k, activity) in bounds.chain(rows) {
            let upper = match activity {
                Activity::Inactive => continue,
                Activity::Lower => false,
                Activity::Upper => true,
            };
            if self.q >= N || done + updates >= settings.max_iterations {
                break;
            }
            if Self::activity_in(&self.set, k) == *activity {
                continue;
            }
            self.compute_d(problem, k, upper);
            if !self.is_dependent(settings) && self.add(problem, k, upper, T::zero()) {
                updates += 1;
            }
        }
        updates
    }

    /// The optimum with the active constraints as equalities, and its multipliers:
    /// `x = J₁ R⁻ᵀ b − J₂ J₂ᵀ f`, `u = R⁻¹ (R⁻ᵀ b + J₁ᵀ f)`.
    fn primal_from_factor(&mut self, f: &SVector<T, N>, bounds: &Bounds<T, N, M>) {
        let q = self.q;
        for a in 0..q {
            self.step[a] = Self::rhs(bounds, self.active[a], self.upper[a]);
        }
        // Rᵀ y = b (forward, column a of R holds row a of Rᵀ).
        for a in 0..q {
            let rc = col(&self.r, a);
            let s = dot(
                rc.get(..a).unwrap_or(&[]),
                self.step.as_slice().get(..a).unwrap_or(&[]),
            );
            let diag = rc.get(a).copied().unwrap_or_else(T::one);
            self.step[a] = (self.step[a] - s) / diag;
        }
        for c in 0..N {
            self.z[c] = self.jcol_dot(c, f.as_slice());
        }
        for a in 0..q {
            self.mult[a] = self.step[a] + self.z[a];
        }
        Self::back_solve_r(&self.r, &mut self.mult, q);
        let mut x = SVector::<T, N>::zeros();
        for c in 0..N {
            let w = if c < q { self.step[c] } else { -self.z[c] };
            self.jcol_axpy(c, w, &mut x);
        }
        self.x = x;
        self.stale = (0, N);
    }

    /// Solves `R v = rhs` in place in the leading `q` entries (column-oriented).
    fn back_solve_r(r: &SMatrix<T, N, N>, v: &mut SVector<T, N>, q: usize) {
        for c in (0..q).rev() {
            // An exact zero stays one (in the MPC: the slots of the other axes).
            if v[c] == T::zero() {
                continue;
            }
            let rc = col(r, c);
            let diag = rc.get(c).copied().unwrap_or_else(T::one);
            let vc = v[c] / diag;
            v[c] = vc;
            if let (Some(head), Some(rh)) = (v.as_mut_slice().get_mut(..c), rc.get(..c)) {
                axpy(head, -vc, rh);
            }
        }
    }

    /// The violated inactive constraint `(id, upper)` at `x` that the selection rule
    /// picks, if any.
    fn most_violated(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        bounds: &Bounds<T, N, M>,
    ) -> Option<(usize, bool)> {
        if M > 0 {
            let (lo, hi) = self.stale;
            problem.a_mul_rows_meeting(&self.x, &mut self.ax, lo, hi);
            self.stale = (N, 0);
        }
        if settings.selection == Selection::LargestDualGain {
            return self.best_dual_gain(problem, settings, bounds);
        }
        let tol = settings.primal_tolerance;
        let one = T::one();
        let mut best: Option<(usize, bool)> = None;
        let mut best_score = T::zero();
        // With `l ≤ u` (checked before the iterations) at most one of `l − v`, `v − u` is
        // positive, so the larger one is the candidate. `best_score ≥ 0` and the tolerance
        // tests are positive, so the comparison with `best_score` goes first: it rejects
        // nearly every constraint (satisfied or active) with one well-predicted branch,
        // where a test of the activity first would branch in no pattern a predictor learns.
        for i in 0..N {
            let (xi, l, u) = (self.x[i], bounds.lower[i], bounds.upper[i]);
            let (below, above) = (l - xi, xi - u);
            let upper = above > below;
            let (v, bound) = if upper { (above, u) } else { (below, l) };
            if v > best_score
                && self.set.bounds[i] == Activity::Inactive
                && v > tol * (one + bound.abs())
            {
                best_score = v;
                best = Some((i, upper));
            }
        }
        let distance = settings.selection == Selection::LargestDistance;
        for j in 0..M {
            // The test `(l − A_j x)/‖A_j‖ > tol (1 + |l|/‖A_j‖)` multiplied through by
            // ‖A_j‖: no bound is scaled, so a bound near the largest finite value cannot
            // overflow into a test that is never true. Only the score (for the choice among
            // violated constraints) is scaled, and only under `LargestDistance`.
            let (v, l, u) = (self.ax[j], bounds.row_lower[j], bounds.row_upper[j]);
            let (below, above) = (l - v, v - u);
            let upper = above > below;
            let (violation, bound) = if upper { (above, u) } else { (below, l) };
            let score = if distance {
                violation * problem.row_inv_norm[j]
            } else {
                violation
            };
            if score > best_score
                && self.set.rows[j] == Activity::Inactive
                && violation > tol * (problem.row_norm[j] + bound.abs())
            {
                best_score = score;
                best = Some((N + j, upper));
            }
        }
        best
    }

    /// [`Selection::LargestDualGain`]: the violated constraint with the largest
    /// `violation² / curvature`, compared as `violation² > best · curvature` (no division
    /// per constraint). A curvature that is zero or below (a constraint dependent on the
    /// active ones, or rounding) makes the first such constraint win; the dual-only step
    /// then handles it.
    #[inline(never)]
    fn best_dual_gain(
        &self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        bounds: &Bounds<T, N, M>,
    ) -> Option<(usize, bool)> {
        let tol = settings.primal_tolerance;
        let (zero, one) = (T::zero(), T::one());
        let mut choice = GainChoice {
            best: None,
            gain: zero,
            dependent: false,
        };
        for i in 0..N {
            let (xi, l, u) = (self.x[i], bounds.lower[i], bounds.upper[i]);
            let (below, above) = (l - xi, xi - u);
            let upper = above > below;
            let (v, bound) = if upper { (above, u) } else { (below, l) };
            if v > zero {
                choice.offer(i, upper, v, self.gain_bounds[i], || {
                    v > tol * (one + bound.abs()) && self.set.bounds[i] == Activity::Inactive
                });
            }
        }
        for j in 0..M {
            let (v, l, u) = (self.ax[j], bounds.row_lower[j], bounds.row_upper[j]);
            let (below, above) = (l - v, v - u);
            let upper = above > below;
            let (violation, bound) = if upper { (above, u) } else { (below, l) };
            if violation > zero {
                choice.offer(N + j, upper, violation, self.gain_rows[j], || {
                    violation > tol * (problem.row_norm[j] + bound.abs())
                        && self.set.rows[j] == Activity::Inactive
                });
            }
        }
        choice.best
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
        // Make the starting pair dual feasible (only a warm start can violate this).
        if !self.dual_feasible_from_factor(problem, settings, f, bounds, &mut iterations) {
            return self.finish(Status::MaxIterations, iterations);
        }
        let eps = T::default_epsilon();
        // `refined`: `x` and the multipliers were last computed from the factors, with no
        // step or drop since. Both verdicts (optimal, infeasible) are only given on such
        // an iterate, so that the drift of the step updates (large when the data is large
        // against the bounds) can neither hide a violation nor fake one.
        let mut refined = true;
        'outer: loop {
            let Some((k, upper)) = self.most_violated(problem, settings, bounds) else {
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
                let q = self.q;
                let norms = self.d_norms();
                let dependent = self.is_dependent_with(settings, norms);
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
                if dependent {
                    // n lies in the span of the active normals: step in the dual only.
                    let Some((pos, t1)) = blocking else {
                        if refined {
                            return self.finish(Status::PrimalInfeasible, iterations);
                        }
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
        loop {
            self.primal_from_factor(f, bounds);
            let mut worst = None;
            let mut worst_val = -settings.dual_tolerance;
            for a in 0..self.q {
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
        }
        for a in 0..self.q {
            self.mult[a] = self.mult[a].max(T::zero());
        }
        true
    }

    /// `u ← max(0, u − t r)` on the active slots.
    fn dual_step(&mut self, t: T) {
        for a in 0..self.q {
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

    fn fail(&mut self, iterations: usize) -> (Status, usize) {
        self.valid = false;
        (Status::NumericalError, iterations)
    }

    /// Writes `x`, the duals and the working set into `sol`.
    pub(crate) fn fill(&self, sol: &mut Solution<T, N, M>) {
        sol.x = self.x;
        sol.bound_duals.fill(T::zero());
        sol.row_duals.fill(T::zero());
        for a in 0..self.q {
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
mod tests {
    use super::*;

    /// A small xorshift stream in `[-1, 1)`.
    struct Draw(u64);

    impl Draw {
        fn next(&mut self) -> f64 {
            self.0 ^= self.0 << 13;
            self.0 ^= self.0 >> 7;
            self.0 ^= self.0 << 17;
            (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
        }
    }

    /// `‖J₂ᵀ e_i‖²` and `‖J₂ᵀ A_jᵀ‖²` formed afresh from the held `J`.
    fn recomputed<const N: usize, const M: usize>(
        core: &ActiveSetCore<f64, N, M>,
        problem: &Problem<f64, N, M>,
    ) -> ([f64; N], [f64; M]) {
        let mut bounds = [0.0; N];
        let mut rows = [0.0; M];
        for c in core.q..N {
            let column = col(&core.j, c);
            for (g, v) in bounds.iter_mut().zip(column) {
                *g += v * v;
            }
            for (j, g) in rows.iter_mut().enumerate() {
                let v = dot(col(&problem.at, j), column);
                *g += v * v;
            }
        }
        (bounds, rows)
    }

    /// Solves a drifting sequence (cold, warm from the previous answer, warm from an
    /// arbitrary set) and checks after every solve that the curvatures the solver keeps
    /// match the ones formed from its factors.
    fn curvatures_follow_the_factors<const N: usize, const M: usize>(
        h: &SMatrix<f64, N, N>,
        a: &SMatrix<f64, M, N>,
        seed: u64,
    ) {
        let mut solver = ActiveSetSolver::new(h, a, ActiveSetSettings::default()).unwrap();
        let mut draw = Draw(seed);
        let mut warm: Option<WorkingSet<N, M>> = None;
        let mut changed = 0;
        for tick in 0..40 {
            let f = SVector::<f64, N>::from_fn(|_, _| 6.0 * draw.next());
            let bounds = Bounds::new(
                SVector::repeat(-1.0),
                SVector::repeat(1.0),
                SVector::repeat(-0.3),
                SVector::repeat(0.3),
            );
            if tick % 7 == 3 {
                // An arbitrary guess: every other bound at its upper side.
                let mut guess = WorkingSet::empty();
                for i in (0..N).step_by(2) {
                    guess.bounds[i] = Activity::Upper;
                }
                warm = Some(guess);
            }
            // A few ticks under another rule (no curvatures kept), then back.
            let selection = if (20..25).contains(&tick) {
                Selection::LargestViolation
            } else {
                Selection::LargestDualGain
            };
            solver
                .set_settings(ActiveSetSettings {
                    selection,
                    ..ActiveSetSettings::default()
                })
                .unwrap();
            let sol = *solver.solve(&f, &bounds, warm.as_ref()).unwrap();
            assert_eq!(sol.certificate.status, Status::Optimal);
            changed += sol.certificate.iterations;
            warm = Some(sol.certificate.working_set);
            if selection != Selection::LargestDualGain {
                continue;
            }
            let (kb, kr) = (&solver.core.gain_bounds, &solver.core.gain_rows);
            let (eb, er) = recomputed(&solver.core, &solver.problem);
            let scale = solver
                .core
                .gain_bounds0
                .amax()
                .max(solver.core.gain_rows0.amax());
            for (k, e) in kb.iter().zip(eb).chain(kr.iter().zip(er)) {
                assert!(
                    (k - e).abs() <= 1e-12 * scale,
                    "tick {tick}: kept {k}, formed {e}"
                );
            }
        }
        assert!(
            changed > 40,
            "the sequence exercised the updates: {changed}"
        );
    }

    #[test]
    fn kept_curvatures_match_the_factors_with_banded_rows() {
        // Two blocks of six (as two axes of the MPC), rate rows within each block.
        let h = SMatrix::<f64, 12, 12>::from_fn(|r, c| {
            if r == c {
                3.0
            } else if r / 6 == c / 6 && r.abs_diff(c) == 1 {
                -1.0
            } else {
                0.0
            }
        });
        let a = SMatrix::<f64, 12, 12>::from_fn(|r, c| {
            if r == c {
                1.0
            } else if c + 1 == r && r % 6 != 0 {
                -1.0
            } else {
                0.0
            }
        });
        let problem = Problem::new(&h, &a).unwrap();
        assert!(problem.rows_banded);
        curvatures_follow_the_factors(&h, &a, 0x9e37_79b9_7f4a_7c15);
    }

    #[test]
    fn kept_curvatures_match_the_factors_with_dense_rows() {
        let mut draw = Draw(0x2545_f491_4f6c_dd1d);
        let g = SMatrix::<f64, 8, 8>::from_fn(|_, _| draw.next());
        let h = g * g.transpose() + SMatrix::<f64, 8, 8>::identity();
        // Spans (0, 4), (3, 8), (0, 8), ...: not banded, so every row is visited.
        let a = SMatrix::<f64, 5, 8>::from_fn(|r, c| match (r, c) {
            (0, 4..) | (1, ..3) => 0.0,
            _ => draw.next(),
        });
        let problem = Problem::new(&h, &a).unwrap();
        assert!(!problem.rows_banded);
        curvatures_follow_the_factors(&h, &a, 0x1234_5678_9abc_def1);
    }
}
