//! The rules that pick the constraint to add, and the curvatures the dual-gain rule keeps.

use nalgebra::RealField;

use super::{ActiveSetCore, ActiveSetSettings, Selection};
use crate::linalg::col;
use crate::problem::Problem;
use crate::types::{Activity, Bounds};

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
    /// `gain += sign · (Jᵀ n)_c²` for every constraint `n` that meets column `c` of `J`
    /// (the column joins `J₂` with `sign = 1`, leaves it with `sign = −1`).
    #[inline]
    pub(super) fn update_gains(&mut self, problem: &Problem<T, N, M>, c: usize, sign: T) {
        if self.track_gains {
            self.update_tracked_gains(problem, c, sign);
        }
    }

    /// [`Self::update_gains`] when the curvatures are kept. Out of line, as
    /// [`Self::best_dual_gain`]: the other rules' code around it stays compact.
    #[inline(never)]
    pub(super) fn update_tracked_gains(&mut self, problem: &Problem<T, N, M>, c: usize, sign: T) {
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

    /// The violated inactive constraint `(id, upper)` at `x` that the selection rule
    /// picks, if any.
    pub(super) fn most_violated(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        bounds: &Bounds<T, N, M>,
        floor: T,
        by_violation: bool,
    ) -> Option<(usize, bool)> {
        if M > 0 {
            let (lo, hi) = self.stale;
            problem.a_mul_rows_meeting(&self.x, &mut self.ax, lo, hi);
            self.stale = (N, 0);
        }
        // With a full working set every kept curvature is zero up to rounding, so the
        // dual-gain rule would choose by rounding noise: select by violation instead.
        // The same once the infeasibility guard has met rounding (`by_violation`).
        if settings.selection == Selection::LargestDualGain && self.q < N && !by_violation {
            return self.best_dual_gain(problem, settings, bounds, floor);
        }
        let tol = settings.primal_tolerance;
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
                && v > tol * (floor + bound.abs())
                && !self.is_skipped(i, upper)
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
                && violation > tol * (floor * problem.row_norm[j] + bound.abs())
                && !self.is_skipped(N + j, upper)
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
    pub(super) fn best_dual_gain(
        &self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        bounds: &Bounds<T, N, M>,
        floor: T,
    ) -> Option<(usize, bool)> {
        let tol = settings.primal_tolerance;
        let zero = T::zero();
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
                    v > tol * (floor + bound.abs())
                        && self.set.bounds[i] == Activity::Inactive
                        && !self.is_skipped(i, upper)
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
                    violation > tol * (floor * problem.row_norm[j] + bound.abs())
                        && self.set.rows[j] == Activity::Inactive
                        && !self.is_skipped(N + j, upper)
                });
            }
        }
        choice.best
    }
}
