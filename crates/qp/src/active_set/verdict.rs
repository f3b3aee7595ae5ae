//! The guard in front of an infeasibility verdict, the set of constraints it sets aside,
//! and the scale of the violation test.
//!
//! A violated constraint whose normal lies (to the dependence tolerance) in the span of the
//! active normals, with no active multiplier to drop, is the method's only way to conclude
//! infeasibility. The conclusion is checked before it is given:
//!
//! 1. **Certificate.** With `n = Σ r_a n_a` (the dual step `r = R⁻¹ J₁ᵀ n`, all
//!    `r_a ≤ 0`), every point that meets the active constraints has `nᵀx = Σ r_a b_a`,
//!    and every feasible point has `nᵀx ≤ Σ r_a b_a`. So the problem is infeasible exactly
//!    when the margin `b_k − Σ r_a b_a` is positive. The margin is formed from the bounds
//!    alone: neither `f` nor the iterate enters it, so a cost that is huge against the
//!    bounds (whose rounding shows up in `x`) cannot fake it. A margin within the
//!    violation tolerance means the constraint is implied by the active ones and its
//!    violation at `x` is rounding: the constraint is set aside until the working set
//!    changes.
//! 2. **Near dependence.** A normal whose component outside the active span, `‖J₂ᵀ n‖`,
//!    is below the dependence tolerance but above rounding (`N ε ‖Jᵀ n‖`) belongs to a
//!    nearly parallel constraint. If meeting it takes a primal move of moderate length
//!    (at most `(1 + ‖x‖∞) / √ε`), the constraint is added as an independent one
//!    instead; only a longer move is taken as the infeasibility.

use nalgebra::RealField;

use super::{ActiveSetCore, ActiveSetSettings};
use crate::problem::Problem;
use crate::types::{BOUND_INFINITY, Bounds};

/// What the guard concludes about a dependent, violated constraint with no multiplier to
/// drop.
pub(super) enum Guard {
    /// The certificate holds: the problem is infeasible.
    Infeasible,
    /// The constraint is implied by the active ones (its violation is rounding).
    Implied,
    /// The constraint is only nearly dependent and can be met by a moderate primal step:
    /// add it as an independent one.
    NearlyIndependent,
}

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    /// The scale of the violation test, `s` in `violation > τ (s ‖n‖ + |bound|)`: `1`,
    /// unless every finite bound (rows measured as `|bound| / ‖A_j‖`) is smaller in
    /// magnitude than one, in which case it is the largest of them. Bounds of order one or
    /// more keep the test unchanged; data scaled far below one gets a test relative to its
    /// own size instead of an absolute floor of `τ`.
    pub(super) fn primal_floor(problem: &Problem<T, N, M>, bounds: &Bounds<T, N, M>) -> T {
        let one = T::one();
        let big: T = nalgebra::convert(BOUND_INFINITY);
        let mut largest = T::zero();
        let mut visit = |v: T, scale: T| {
            let a = v.abs();
            if a < big {
                let a = a * scale;
                if a > largest {
                    largest = a;
                }
            }
        };
        for i in 0..N {
            visit(bounds.lower[i], one);
            visit(bounds.upper[i], one);
        }
        for j in 0..M {
            let inv = problem.row_inv_norm[j];
            visit(bounds.row_lower[j], inv);
            visit(bounds.row_upper[j], inv);
        }
        // `largest < 1` is false for NaN (not reachable: the data is validated finite).
        if largest > T::zero() && largest < one {
            largest
        } else {
            one
        }
    }

    /// Checks an infeasibility verdict on constraint `k` (`d = Jᵀ n` and the dual step
    /// `r` in `step` are those of `k`); `floor` is [`Self::primal_floor`]. Computes the
    /// primal step `z` when the constraint is nearly dependent.
    #[allow(clippy::too_many_arguments)]
    pub(super) fn guard_infeasibility(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &ActiveSetSettings<T>,
        bounds: &Bounds<T, N, M>,
        k: usize,
        upper: bool,
        (all, tail): (T, T),
        floor: T,
    ) -> Guard {
        let b = Self::rhs(bounds, k, upper);
        let mut combined = T::zero();
        let mut scale = b.abs() + floor * Self::normal_norm(problem, k);
        for a in 0..self.active_count() {
            let term = self.step[a] * Self::rhs(bounds, self.active[a], self.upper[a]);
            combined += term;
            scale += term.abs();
        }
        let margin = b - combined;
        // NaN counts as implied: it never certifies infeasibility.
        let certified = margin > settings.primal_tolerance * scale;
        if !certified {
            return Guard::Implied;
        }
        let eps = T::default_epsilon();
        let rounding = eps * nalgebra::convert::<f64, T>(N as f64);
        if self.q < N && tail > rounding * rounding * all {
            self.primal_step();
            let slack = Self::normal_dot(problem, k, upper, &self.x) - b;
            let t2 = (-slack).max(T::zero()) / tail;
            let mut reach = T::zero();
            let mut size = T::zero();
            for i in 0..N {
                reach = reach.max(self.z[i].abs());
                size = size.max(self.x[i].abs());
            }
            let length = t2 * reach;
            let limit = (T::one() + size) / eps.sqrt();
            if length.is_finite() && length <= limit {
                return Guard::NearlyIndependent;
            }
        }
        Guard::Infeasible
    }

    /// `‖n‖` of constraint `k`: one for a bound, `‖A_j‖` for a row.
    pub(super) fn normal_norm(problem: &Problem<T, N, M>, k: usize) -> T {
        if k < N {
            T::one()
        } else {
            problem.row_norm.get(k - N).copied().unwrap_or_else(T::one)
        }
    }

    /// Sets constraint `k` (side `upper`) aside until the working set changes: it is kept
    /// in the free slots `active[N − skipped..N]`, above the active ones. `false` when there
    /// is no free slot left.
    pub(super) fn skip(&mut self, k: usize, upper: bool) -> bool {
        let used = usize::from(self.skipped);
        let Some(slot) = N.checked_sub(used + 1) else {
            return false;
        };
        if slot < self.q || self.skipped == u8::MAX {
            return false;
        }
        self.active[slot] = k;
        self.upper[slot] = upper;
        self.skipped += 1;
        true
    }

    /// `true` when constraint `k` on side `upper` was set aside by [`Self::skip`].
    #[inline]
    pub(super) fn is_skipped(&self, k: usize, upper: bool) -> bool {
        if self.skipped == 0 {
            return false;
        }
        let from = N.saturating_sub(usize::from(self.skipped));
        let ids = self.active.get(from..).unwrap_or(&[]);
        let sides = self.upper.get(from..).unwrap_or(&[]);
        ids.iter()
            .zip(sides)
            .any(|(&id, &side)| id == k && side == upper)
    }
}
