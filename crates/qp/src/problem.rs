//! The fixed problem data (`H`, `A`) shared by the solvers, its validation, and the KKT
//! residuals of a returned point.

use nalgebra::{RealField, SMatrix, SVector};

use crate::QpError;
use crate::linalg::{col, dot};
use crate::types::{Bounds, KktResiduals, Solution};

/// Validated `H` (symmetrized) and `Aᵀ` (stored transposed so that a row of `A` is a
/// contiguous column), plus the row norms used to scale row violations.
#[derive(Debug, Clone)]
pub(crate) struct Problem<T, const N: usize, const M: usize> {
    pub(crate) h: SMatrix<T, N, N>,
    pub(crate) at: SMatrix<T, N, M>,
    /// `1 / ‖A_j‖` (1 for a zero row).
    pub(crate) row_inv_norm: SVector<T, M>,
    /// `‖A_j‖` (1 for a zero row).
    pub(crate) row_norm: SVector<T, M>,
    /// [`acceptance_tolerance`] of `T`.
    pub(crate) acceptance: T,
    /// Column range `[start, end)` holding the non-zeros of row `j` (empty for a zero
    /// row). Banded rows such as the MPC's rate rows `x_i − x_{i−1}` then cost `O(width)`
    /// per product instead of `O(N)`.
    pub(crate) span: [(usize, usize); M],
    /// Every row has a non-empty span, and the starts and the ends of the spans never
    /// decrease from a row to the next (banded rows such as the MPC's): the rows that
    /// meet a column range are then one range of rows ([`Problem::rows_meeting`]).
    pub(crate) rows_banded: bool,
    /// For banded rows: `row_from[c]` is the first row whose span ends after column `c`,
    /// `row_to[c]` the number of rows whose span starts at or before column `c`.
    pub(crate) row_from: [u16; N],
    pub(crate) row_to: [u16; N],
    /// Row range `[start, end)` of the non-zeros of column `c` of `H` (block-diagonal
    /// Hessians then cost a fraction of `N²` per product).
    pub(crate) h_span: [(usize, usize); N],
}

impl<T: RealField + Copy, const N: usize, const M: usize> Problem<T, N, M> {
    pub(crate) fn new(h: &SMatrix<T, N, N>, a: &SMatrix<T, M, N>) -> Result<Self, QpError> {
        let mut problem = Self::zeroed();
        problem.reinit(|r, c| h[(r, c)], |r, c| a[(r, c)])?;
        Ok(problem)
    }

    /// All-zero data (no rows, zero Hessian): the storage [`Problem::reinit`] fills.
    pub(crate) fn zeroed() -> Self {
        Self::zeroed_with(T::zero())
    }
}

impl<T: Copy, const N: usize, const M: usize> Problem<T, N, M> {
    /// [`Problem::zeroed`] with the scalar's zero given, for `const` initializers. Every
    /// field is zero (row norms and the acceptance tolerance included: [`Problem::reinit`]
    /// sets them).
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            h: crate::const_zeros(zero),
            at: crate::const_zeros(zero),
            row_inv_norm: crate::const_zeros(zero),
            row_norm: crate::const_zeros(zero),
            acceptance: zero,
            span: [(0, 0); M],
            rows_banded: false,
            row_from: [0; N],
            row_to: [0; N],
            h_span: [(0, 0); N],
        }
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> Problem<T, N, M> {
    /// Validates `h` and `a` (given entry by entry, `h(row, column)`, `a(row, column)`)
    /// and, only when they pass, writes them into `self` in place (no `N × N` temporary).
    /// On an error `self` is unchanged.
    pub(crate) fn reinit(
        &mut self,
        h: impl Fn(usize, usize) -> T,
        a: impl Fn(usize, usize) -> T,
    ) -> Result<(), QpError> {
        const { assert!(N > 0, "a QP needs at least one variable") };
        if !(0..N).all(|c| (0..N).all(|r| h(r, c).is_finite())) {
            return Err(QpError::NonFiniteHessian);
        }
        if !(0..N).all(|c| (0..M).all(|r| a(r, c).is_finite())) {
            return Err(QpError::NonFiniteConstraintMatrix);
        }
        let mut max_abs = T::zero();
        for c in 0..N {
            for r in 0..N {
                max_abs = max_abs.max(h(r, c).abs());
            }
        }
        let tol = T::default_epsilon().sqrt() * max_abs;
        for c in 0..N {
            for r in 0..N {
                if (h(r, c) - h(c, r)).abs() > tol {
                    return Err(QpError::HessianNotSymmetric);
                }
            }
        }
        let half: T = nalgebra::convert(0.5);
        for c in 0..N {
            for r in 0..N {
                self.h[(r, c)] = half * (h(r, c) + h(c, r));
            }
        }
        for j in 0..M {
            for i in 0..N {
                self.at[(i, j)] = a(j, i);
            }
        }
        for (c, slot) in self.h_span.iter_mut().enumerate() {
            let column = col(&self.h, c);
            let first = column.iter().position(|v| *v != T::zero());
            let last = column.iter().rposition(|v| *v != T::zero());
            *slot = match (first, last) {
                (Some(first), Some(last)) => (first, last + 1),
                _ => (0, 0),
            };
        }
        for (j, slot) in self.span.iter_mut().enumerate() {
            let column = col(&self.at, j);
            let first = column.iter().position(|v| *v != T::zero());
            let last = column.iter().rposition(|v| *v != T::zero());
            *slot = match (first, last) {
                (Some(first), Some(last)) => (first, last + 1),
                _ => (0, 0),
            };
        }
        self.rows_banded = self.span.iter().all(|&(start, end)| start < end)
            && self
                .span
                .windows(2)
                .all(|w| matches!(w, [a, b] if a.0 <= b.0 && a.1 <= b.1))
            && u16::try_from(M).is_ok();
        for c in 0..N {
            let from = self.span.partition_point(|&(_, end)| end <= c);
            let to = self.span.partition_point(|&(start, _)| start <= c);
            self.row_from[c] = u16::try_from(from).unwrap_or(u16::MAX);
            self.row_to[c] = u16::try_from(to).unwrap_or(u16::MAX);
        }
        for j in 0..M {
            let column = col(&self.at, j);
            let norm = dot(column, column).sqrt();
            if norm > T::zero() && norm.is_finite() {
                self.row_norm[j] = norm;
                self.row_inv_norm[j] = T::one() / norm;
            } else {
                self.row_norm[j] = T::one();
                self.row_inv_norm[j] = T::one();
            }
        }
        self.acceptance = acceptance_tolerance();
        Ok(())
    }

    /// The non-zero part of row `j` of `A` and its first column.
    #[inline]
    pub(crate) fn row(&self, j: usize) -> (&[T], usize) {
        let (start, end) = self.span.get(j).copied().unwrap_or((0, 0));
        (col(&self.at, j).get(start..end).unwrap_or(&[]), start)
    }

    /// `A_j v` over the non-zero span of row `j`.
    #[inline]
    pub(crate) fn row_dot(&self, j: usize, v: &[T]) -> T {
        let (row, start) = self.row(j);
        dot(row, v.get(start..).unwrap_or(&[]))
    }

    /// `H x` into `out`.
    pub(crate) fn h_mul(&self, x: &SVector<T, N>, out: &mut SVector<T, N>) {
        // H is symmetric: (H x)_i = column_i · x, contiguous.
        for i in 0..N {
            let (start, end) = self.h_span[i];
            let column = col(&self.h, i).get(start..end).unwrap_or(&[]);
            out[i] = dot(column, x.as_slice().get(start..).unwrap_or(&[]));
        }
    }

    /// `A x` into `out`.
    pub(crate) fn a_mul(&self, x: &SVector<T, N>, out: &mut SVector<T, M>) {
        let x = x.as_slice();
        let rows = self.at.as_slice().chunks_exact(N.max(1));
        let out = out
            .as_mut_slice()
            .iter_mut()
            .zip(rows)
            .zip(self.span.iter());
        for ((slot, column), &(start, end)) in out {
            let (row, xs) = (
                column.get(start..end).unwrap_or(&[]),
                x.get(start..end).unwrap_or(&[]),
            );
            *slot = span_dot(row, xs);
        }
    }

    /// A range of rows that holds every row whose span meets the columns `[lo, hi)`:
    /// exactly those rows for banded rows (two table lookups), all rows otherwise.
    #[inline]
    pub(crate) fn rows_meeting(&self, lo: usize, hi: usize) -> core::ops::Range<usize> {
        if self.rows_banded && lo < hi {
            let first = self.row_from.get(lo).map_or(M, |&r| usize::from(r));
            let last = self.row_to.get(hi - 1).map_or(M, |&r| usize::from(r));
            first..last.max(first)
        } else if lo >= hi {
            0..0
        } else {
            0..M
        }
    }

    /// `out_j = A_j x` for the rows whose span meets the columns `[lo, hi)`; the other
    /// entries of `out` are left as they are. With `A x` in `out` for an earlier `x` that
    /// differs only in `[lo, hi)`, the result is `A x` exactly (the same sums as
    /// [`Problem::a_mul`]). An empty range (`lo ≥ hi`) forms nothing.
    // Out of line: inlined into the violation scan it made the solve's code larger, and a
    // solve after many ticks without one (the first constrained tick of an axis) slower
    // on the host; on the Cortex-M4F it also saves flash and stack.
    #[inline(never)]
    pub(crate) fn a_mul_rows_meeting(
        &self,
        x: &SVector<T, N>,
        out: &mut SVector<T, M>,
        lo: usize,
        hi: usize,
    ) {
        if lo == 0 && hi >= N {
            // All of `x` moved: the whole product, without the range lookups.
            self.a_mul(x, out);
            return;
        }
        let x = x.as_slice();
        let range = self.rows_meeting(lo, hi);
        let (first, count) = (range.start, range.len());
        let out = out.as_mut_slice().get_mut(range.clone()).unwrap_or(&mut []);
        let spans = self.span.get(range).unwrap_or(&[]);
        let rows = self
            .at
            .as_slice()
            .chunks_exact(N.max(1))
            .skip(first)
            .take(count);
        for ((slot, column), &(start, end)) in out.iter_mut().zip(rows).zip(spans) {
            if start < hi && lo < end {
                let (row, xs) = (
                    column.get(start..end).unwrap_or(&[]),
                    x.get(start..end).unwrap_or(&[]),
                );
                *slot = span_dot(row, xs);
            }
        }
    }

    /// `out += Aᵀ y`.
    pub(crate) fn at_mul_add(&self, y: &SVector<T, M>, out: &mut SVector<T, N>) {
        for j in 0..M {
            let yj = y[j];
            if yj != T::zero() {
                let (row, start) = self.row(j);
                let tail = out.as_mut_slice().get_mut(start..).unwrap_or(&mut []);
                crate::linalg::axpy(tail, yj, row);
            }
        }
    }

    /// Fills the objective and KKT residuals of `sol` (its `x` and duals must be set) and
    /// returns the scales they are judged against. Uses `scratch_n` and `scratch_m` as
    /// workspace.
    pub(crate) fn certify(
        &self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        sol: &mut Solution<T, N, M>,
        scratch_n: &mut SVector<T, N>,
        scratch_m: &mut SVector<T, M>,
    ) -> ResidualScales<T> {
        let zero = T::zero();
        let one = T::one();
        let half: T = nalgebra::convert(0.5);
        self.h_mul(&sol.x, scratch_n);
        // One pass: the objective's two products, `H x + f + z`, and the dual scale.
        let (mut quadratic, mut linear) = (zero, zero);
        let mut dual_scale = one;
        for i in 0..N {
            let (hx, fi, xi) = (scratch_n[i], f[i], sol.x[i]);
            quadratic += xi * hx;
            linear += fi * xi;
            // Comparisons rather than `max`: `fmaxf` is a call on the MCU.
            if hx.abs() > dual_scale {
                dual_scale = hx.abs();
            }
            if fi.abs() > dual_scale {
                dual_scale = fi.abs();
            }
            scratch_n[i] = hx + fi + sol.bound_duals[i];
        }
        let objective = half * quadratic + linear;
        self.at_mul_add(&sol.row_duals, scratch_n);
        let stationarity = scratch_n.amax();
        self.a_mul(&sol.x, scratch_m);

        let mut primal = zero;
        let mut primal_scale = one;
        let mut complementarity = zero;
        let big: T = nalgebra::convert(crate::types::BOUND_INFINITY);
        // The distance to a free side (beyond ±BOUND_INFINITY) is not a slack: a dual there
        // counts with `1 + |value|`, so rounding noise in it is not blown up by 1e30.
        let slack = |distance: T, bound: T, value: T| {
            if bound.abs() >= big {
                one + value.abs()
            } else {
                distance.abs()
            }
        };
        let mut visit = |value: T, lower: T, upper: T, dual: T| {
            if value.abs() > primal_scale {
                primal_scale = value.abs();
            }
            primal = primal.max(lower - value).max(value - upper);
            if dual > zero {
                complementarity = complementarity.max(dual * slack(upper - value, upper, value));
            } else if dual < zero {
                complementarity = complementarity.max(-dual * slack(value - lower, lower, value));
            }
        };
        for i in 0..N {
            visit(
                sol.x[i],
                bounds.lower[i],
                bounds.upper[i],
                sol.bound_duals[i],
            );
        }
        for j in 0..M {
            visit(
                scratch_m[j],
                bounds.row_lower[j],
                bounds.row_upper[j],
                sol.row_duals[j],
            );
        }
        let cert = &mut sol.certificate;
        cert.objective = objective;
        cert.residuals = KktResiduals {
            stationarity,
            primal,
            complementarity,
        };
        ResidualScales {
            primal: primal_scale,
            dual: dual_scale,
        }
    }
}

/// `rowᵀ x` over the span of a row: rows of one or two entries (the MPC's rate rows) are
/// written out, with the same sums as [`dot`] (whose first partial sum takes the terms in
/// this order).
#[inline]
pub(crate) fn span_dot<T: RealField + Copy>(row: &[T], x: &[T]) -> T {
    match (row, x) {
        ([a0, a1], [x0, x1]) => *a0 * *x0 + *a1 * *x1,
        ([a0], [x0]) => *a0 * *x0,
        _ => dot(row, x),
    }
}

/// The magnitudes the residuals of a returned point are judged against:
/// `primal = max(1, ‖x‖∞, ‖A x‖∞)` and `dual = max(1, ‖H x‖∞, ‖f‖∞)`.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ResidualScales<T> {
    pub(crate) primal: T,
    pub(crate) dual: T,
}

/// `ε^0.4` (≈ 5.5e-7 in f64, ≈ 1.7e-3 in f32): the relative accuracy below which the
/// active set's answer is not certified optimal (see [`Status::Optimal`](crate::Status)).
/// Computed once per solver (it is a `powf`), kept in [`Problem::acceptance`].
pub(crate) fn acceptance_tolerance<T: RealField + Copy>() -> T {
    T::default_epsilon().powf(nalgebra::convert(0.4))
}

/// An `Optimal` answer is kept only when its certificate backs it: the objective and the
/// residuals are finite and, relative to the scales of the problem,
/// `stationarity ≤ tol · dual`, `primal ≤ tol · primal` and
/// `complementarity ≤ tol · dual · primal`. Otherwise (data scaled far beyond what `T`
/// resolves, or a broken-down iteration) it becomes `NumericalError`, which the composed
/// solver hands over to ADMM.
pub(crate) fn downgrade_uncertified<T: RealField + Copy, const N: usize, const M: usize>(
    sol: &mut Solution<T, N, M>,
    scales: ResidualScales<T>,
    tol: T,
) {
    let c = &mut sol.certificate;
    let r = c.residuals;
    // Written so that NaN fails every test.
    let certified = c.objective.is_finite()
        && r.stationarity <= tol * scales.dual
        && r.primal <= tol * scales.primal
        && r.complementarity <= tol * scales.dual * scales.primal;
    if c.status == crate::Status::Optimal && !certified {
        c.status = crate::Status::NumericalError;
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use crate::Status;

    fn optimal_with(residuals: KktResiduals<f64>) -> Solution<f64, 2, 1> {
        let mut sol = Solution::zeroed();
        sol.certificate.status = Status::Optimal;
        sol.certificate.residuals = residuals;
        sol
    }

    #[test]
    fn an_optimal_answer_is_kept_only_when_its_certificate_backs_it() {
        let scales = ResidualScales {
            primal: 2.0,
            dual: 1e30,
        };
        let tol = acceptance_tolerance::<f64>();
        let small = KktResiduals {
            stationarity: 1e14,
            primal: 1e-12,
            complementarity: 0.0,
        };
        let cases = [
            (small, Status::Optimal),
            // Stationarity of the order of |f|: a multiplier is missing.
            (
                KktResiduals {
                    stationarity: 1e30,
                    ..small
                },
                Status::NumericalError,
            ),
            (
                KktResiduals {
                    primal: 1e-3,
                    ..small
                },
                Status::NumericalError,
            ),
            (
                KktResiduals {
                    complementarity: 1e30,
                    ..small
                },
                Status::NumericalError,
            ),
            (
                KktResiduals {
                    primal: f64::NAN,
                    ..small
                },
                Status::NumericalError,
            ),
        ];
        for (residuals, expected) in cases {
            let mut sol = optimal_with(residuals);
            downgrade_uncertified(&mut sol, scales, tol);
            assert_eq!(sol.certificate.status, expected, "{residuals:?}");
        }
        // Other outcomes are left alone.
        let mut sol = optimal_with(cases[1].0);
        sol.certificate.status = Status::MaxIterations;
        downgrade_uncertified(&mut sol, scales, tol);
        assert_eq!(sol.certificate.status, Status::MaxIterations);
    }

    #[test]
    fn rows_meeting_a_column_range_are_one_range_for_banded_rows() {
        // Rate rows x_i − x_{i−1} in two blocks of five, and a first row per block.
        let h = SMatrix::<f64, 10, 10>::identity();
        let a = SMatrix::<f64, 10, 10>::from_fn(|r, c| {
            if r == c {
                1.0
            } else if c + 1 == r && r % 5 != 0 {
                -1.0
            } else {
                0.0
            }
        });
        let p = Problem::new(&h, &a).unwrap();
        assert!(p.rows_banded);
        for lo in 0..10 {
            for hi in lo + 1..=10 {
                let meeting: Vec<usize> = (0..10)
                    .filter(|&j| p.span[j].0 < hi && lo < p.span[j].1)
                    .collect();
                let range: Vec<usize> = p.rows_meeting(lo, hi).collect();
                assert_eq!(range, meeting, "columns {lo}..{hi}");
            }
        }
        assert_eq!(p.rows_meeting(4, 4), 0..0);
        // A zero row is not banded: every row is visited.
        let mut a0 = a;
        a0.row_mut(3).fill(0.0);
        let p0 = Problem::new(&h, &a0).unwrap();
        assert!(!p0.rows_banded);
        assert_eq!(p0.rows_meeting(0, 2), 0..10);
    }

    #[test]
    fn a_dual_on_a_free_side_counts_with_one_plus_the_value() {
        // x = (5, −3) with f = −H x − z: stationary exactly. The duals sit on free sides
        // (bounds at ±BOUND_INFINITY): z₀ = 2 on the upper side of x₀ = 5, z₁ = −0.5 on
        // the lower side of x₁ = −3. Their slacks are not distances (1e30) but
        // `1 + |x|`: complementarity max(2 · 6, 0.5 · 4) = 12.
        let h = SMatrix::<f64, 2, 2>::new(2.0, 0.5, 0.5, 1.0);
        let a = SMatrix::<f64, 1, 2>::from_row_slice(&[1.0, 1.0]);
        let problem = Problem::new(&h, &a).unwrap();
        let big = crate::types::BOUND_INFINITY;
        let bounds = Bounds::new(
            SVector::repeat(-big),
            SVector::repeat(big),
            SVector::repeat(-10.0),
            SVector::repeat(10.0),
        );
        let mut sol = Solution::<f64, 2, 1>::zeroed();
        sol.x = SVector::from([5.0, -3.0]);
        sol.bound_duals = SVector::from([2.0, -0.5]);
        let f = -(h * sol.x) - sol.bound_duals;
        let (mut sn, mut sm) = (SVector::zeros(), SVector::zeros());
        let scales = problem.certify(&f, &bounds, &mut sol, &mut sn, &mut sm);
        let r = sol.certificate.residuals;
        assert_eq!(r.stationarity, 0.0);
        assert_eq!(r.primal, 0.0);
        assert_eq!(r.complementarity, 12.0);
        assert_eq!(scales.primal, 5.0);
    }
}
