//! The factors `J` and `R` of the working set: products with `J`, the steps, and the
//! Givens updates that add and drop a constraint.

use nalgebra::{RealField, SMatrix, SVector};

use super::{ActiveSetCore, ActiveSetSettings};
use crate::linalg::{axpy, col, col_mut, dot, givens, rotate, swap_scaled, two_cols_mut};
use crate::problem::{Problem, span_dot};
use crate::types::{Activity, Bounds};

impl<T: RealField + Copy, const N: usize, const M: usize> ActiveSetCore<T, N, M> {
    /// `nᵀ v` for constraint `k` on side `upper` (normal `±e_k` or `±A_j`).
    #[inline]
    pub(super) fn normal_dot(
        problem: &Problem<T, N, M>,
        k: usize,
        upper: bool,
        v: &SVector<T, N>,
    ) -> T {
        let s = if k < N {
            v[k]
        } else {
            problem.row_dot(k - N, v.as_slice())
        };
        if upper { -s } else { s }
    }

    /// Right-hand side `b` of `nᵀ x ≥ b`.
    #[inline]
    pub(super) fn rhs(bounds: &Bounds<T, N, M>, k: usize, upper: bool) -> T {
        // `k < N + M` for every constraint id; out of range reads as 0 (no panic).
        let at = |v: &[T], i: usize| v.get(i).copied().unwrap_or_else(T::zero);
        match (k < N, upper) {
            (true, false) => at(bounds.lower.as_slice(), k),
            (true, true) => -at(bounds.upper.as_slice(), k),
            (false, false) => at(bounds.row_lower.as_slice(), k - N),
            (false, true) => -at(bounds.row_upper.as_slice(), k - N),
        }
    }

    pub(super) fn set_activity(&mut self, k: usize, activity: Activity) {
        if k < N {
            self.set.bounds[k] = activity;
        } else if let Some(slot) = self.set.rows.get_mut(k - N) {
            *slot = activity;
        }
    }

    /// The non-zero part of column `c` of `J` and its first row.
    #[inline]
    pub(super) fn jcol(&self, c: usize) -> (&[T], usize) {
        let (start, end) = self.jspan.get(c).copied().unwrap_or((0, N));
        (col(&self.j, c).get(start..end).unwrap_or(&[]), start)
    }

    /// `jcol(c)ᵀ v`.
    #[inline]
    pub(super) fn jcol_dot(&self, c: usize, v: &[T]) -> T {
        let (column, start) = self.jcol(c);
        dot(column, v.get(start..).unwrap_or(&[]))
    }

    /// `v += alpha · J[:, c]` over the span of the column.
    #[inline]
    pub(super) fn jcol_axpy(&self, c: usize, alpha: T, v: &mut SVector<T, N>) {
        let (column, start) = self.jcol(c);
        axpy(
            v.as_mut_slice().get_mut(start..).unwrap_or(&mut []),
            alpha,
            column,
        );
    }

    /// Applies the Givens rotation `(cs, sn)` to columns `a < b` of `J`, keeping the spans.
    pub(super) fn rotate_j(&mut self, a: usize, b: usize, cs: T, sn: T) {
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
    pub(super) fn compute_d(&mut self, problem: &Problem<T, N, M>, k: usize, upper: bool) {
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
    pub(super) fn primal_step(&mut self) {
        // The columns with `d_c ≠ 0` are listed first.
        let mut nonzero = [0usize; N];
        let count = self.list_nonzero_tail(&mut nonzero);
        let z = self.z.as_mut_slice();
        z.fill(T::zero());
        let (mut z_lo, mut z_hi) = (N, 0);
        for &c in nonzero.get(..count).unwrap_or(&[]) {
            let Some(&dc) = self.d.as_slice().get(c) else {
                continue;
            };
            let (lo, hi) = self.jspan.get(c).copied().unwrap_or((0, N));
            let column = col(&self.j, c).get(lo..hi).unwrap_or(&[]);
            axpy(z.get_mut(lo..).unwrap_or(&mut []), dc, column);
            (z_lo, z_hi) = (z_lo.min(lo), z_hi.max(hi));
        }
        self.z_span = (z_lo, z_hi);
    }

    /// Lists the columns `c ≥ q` with `d_c ≠ 0` in increasing order; returns how many.
    /// Without a branch per column: in the MPC they are scattered among the others in no
    /// pattern a predictor learns.
    #[inline]
    pub(super) fn list_nonzero_tail(&self, list: &mut [usize; N]) -> usize {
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
    pub(super) fn primal_move(&mut self, t: T) {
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
    pub(super) fn d_norms(&self) -> (T, T) {
        let d = self.d.as_slice();
        let tail = d.get(self.q..).unwrap_or(&[]);
        let head = d.get(..self.q).unwrap_or(&[]);
        let t = dot(tail, tail);
        (dot(head, head) + t, t)
    }

    pub(super) fn is_dependent(&self, settings: &ActiveSetSettings<T>) -> bool {
        self.is_dependent_with(settings, self.d_norms())
    }

    /// [`Self::is_dependent`] with the norms `(‖d‖², ‖d₂‖²)` of [`Self::d_norms`] given.
    pub(super) fn is_dependent_with(
        &self,
        settings: &ActiveSetSettings<T>,
        (all, tail): (T, T),
    ) -> bool {
        let tol = settings.dependence_tolerance;
        // NaN counts as dependent.
        let independent = tail > tol * tol * all;
        self.q >= N || !independent
    }

    /// Adds constraint `k` (whose `Jᵀ n` is in `d`) with multiplier `value`.
    pub(super) fn add(
        &mut self,
        problem: &Problem<T, N, M>,
        k: usize,
        upper: bool,
        value: T,
    ) -> bool {
        let q = self.active_count();
        if q >= N {
            return false;
        }
        self.skipped = 0;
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
            if let Some(l) = last.filter(|&l| l < N) {
                let (cs, sn, rr) = givens(dc, self.d[l]);
                self.rotate_j(c, l, cs, sn);
                self.d[c] = rr;
                self.d[l] = T::zero();
            }
            last = Some(c);
        }
        if let Some(l) = last
            && l != q
            && l < N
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
    pub(super) fn drop_slot(&mut self, problem: &Problem<T, N, M>, pos: usize) {
        let q = self.active_count();
        if pos >= q {
            return;
        }
        self.skipped = 0;
        self.set_activity(self.active[pos], Activity::Inactive);
        for c in pos..q - 1 {
            self.active[c] = self.active[c + 1];
            self.upper[c] = self.upper[c + 1];
            self.mult[c] = self.mult[c + 1];
            // The leading `c + 2` entries of column `c + 1` of `R` move to column `c`
            // (`c + 2 ≤ N`: the two ranges do not overlap).
            let moved = self
                .r
                .as_mut_slice()
                .get_mut(c * N..(c + 1) * N + c + 2)
                .and_then(|block| block.split_at_mut_checked(N));
            if let Some((to, from)) = moved
                && let (Some(to), Some(from)) = (to.get_mut(..c + 2), from.get(..c + 2))
            {
                to.copy_from_slice(from);
            }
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

    /// The optimum with the active constraints as equalities, and its multipliers:
    /// `x = J₁ R⁻ᵀ b − J₂ J₂ᵀ f`, `u = R⁻¹ (R⁻ᵀ b + J₁ᵀ f)`.
    pub(super) fn primal_from_factor(&mut self, f: &SVector<T, N>, bounds: &Bounds<T, N, M>) {
        let q = self.active_count();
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
    pub(super) fn back_solve_r(r: &SMatrix<T, N, N>, v: &mut SVector<T, N>, q: usize) {
        for c in (0..q.min(N)).rev() {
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
}
