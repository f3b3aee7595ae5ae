//! Small dense kernels on column-major slices: dot products, axpy, Givens rotations,
//! in-place Cholesky and triangular solves. No allocation, no recursion, no temporaries
//! larger than a few scalars.

use nalgebra::{RealField, SMatrix};

/// Column `c` of a column-major `R × C` matrix (empty if `c` is out of range).
#[inline]
pub(crate) fn col<T, const R: usize, const C: usize>(m: &SMatrix<T, R, C>, c: usize) -> &[T] {
    m.as_slice().get(c * R..(c + 1) * R).unwrap_or(&[])
}

/// Mutable column `c` of a column-major `R × C` matrix (empty if `c` is out of range).
#[inline]
pub(crate) fn col_mut<T, const R: usize, const C: usize>(
    m: &mut SMatrix<T, R, C>,
    c: usize,
) -> &mut [T] {
    m.as_mut_slice()
        .get_mut(c * R..(c + 1) * R)
        .unwrap_or(&mut [])
}

/// Two distinct mutable columns `a < b`.
#[inline]
pub(crate) fn two_cols_mut<T, const R: usize, const C: usize>(
    m: &mut SMatrix<T, R, C>,
    a: usize,
    b: usize,
) -> (&mut [T], &mut [T]) {
    let s = m.as_mut_slice();
    match s.split_at_mut_checked(b * R) {
        Some((head, tail)) => (
            head.get_mut(a * R..(a + 1) * R).unwrap_or(&mut []),
            tail.get_mut(..R).unwrap_or(&mut []),
        ),
        None => (&mut [], &mut []),
    }
}

/// `aᵀ b` with four partial sums (the shorter slice decides the length): the dot product
/// every kernel of the solvers uses, exported for callers that form QP data each tick
/// (`kestrel-mpc`) so that they run the same loop. No allocation, no panic.
#[inline]
pub fn dot<T: RealField + Copy>(a: &[T], b: &[T]) -> T {
    let zero = T::zero();
    let n = a.len().min(b.len());
    let (a, b) = (a.get(..n).unwrap_or(&[]), b.get(..n).unwrap_or(&[]));
    let (mut s0, mut s1, mut s2, mut s3) = (zero, zero, zero, zero);
    let (ca, ra) = a.as_chunks::<4>();
    let (cb, rb) = b.as_chunks::<4>();
    for ([x0, x1, x2, x3], [y0, y1, y2, y3]) in ca.iter().zip(cb) {
        s0 += *x0 * *y0;
        s1 += *x1 * *y1;
        s2 += *x2 * *y2;
        s3 += *x3 * *y3;
    }
    for (x, y) in ra.iter().zip(rb) {
        s0 += *x * *y;
    }
    (s0 + s1) + (s2 + s3)
}

/// `y += alpha x`.
#[inline]
pub(crate) fn axpy<T: RealField + Copy>(y: &mut [T], alpha: T, x: &[T]) {
    for (yi, xi) in y.iter_mut().zip(x) {
        *yi += alpha * *xi;
    }
}

/// A Givens rotation `(c, s)` with `[c s; -s c] [a; b] = [r; 0]`, `|r| = √(a² + b²)`.
///
/// `b = 0` gives the identity and `a = 0` an exact swap (`c = 0`, `s = 1`, `r = b`): both
/// keep exact zeros (and the block structure of `J`) intact. Otherwise `√(a² + b²)` is
/// formed directly when `a² + b²` is a normal finite number (nothing overflowed, and what a
/// square may have lost to gradual underflow is below the rounding of the sum), and else
/// from the ratio of the smaller to the larger of `|a|`, `|b|`, which forms no square of
/// either: nothing overflows or underflows for finite input (`r` overflows only when
/// `√(a² + b²)` does). No `hypot`.
#[inline]
pub(crate) fn givens<T: RealField + Copy>(a: T, b: T) -> (T, T, T) {
    let zero = T::zero();
    let one = T::one();
    if b == zero {
        return (one, zero, a);
    }
    if a == zero {
        return (zero, one, b);
    }
    let f2 = a * a + b * b;
    // `8 / max` is just above the smallest normal number (about `2⁻¹²⁵` in f32 and
    // `2⁻¹⁰²¹` in f64); it folds to a constant. NaN fails both tests.
    if let Some(max) = T::max_value() {
        let eight: T = nalgebra::convert(8.0);
        if f2 >= eight / max && f2 <= max {
            let r = f2.sqrt();
            return (a / r, b / r, r);
        }
    }
    if a.abs() >= b.abs() {
        // |t| ≤ 1, 1 ≤ u ≤ √2; r = a u carries the sign of a.
        let t = b / a;
        let u = (one + t * t).sqrt();
        let c = one / u;
        (c, t * c, a * u)
    } else {
        let t = a / b;
        let u = (one + t * t).sqrt();
        let s = one / u;
        (t * s, s, b * u)
    }
}

/// The exact swap `[0 s; -s 0]` (`s = ±1`) of the pairs `(x_k, y_k)`: `x ← s y`, `y ← −s x`.
#[inline]
pub(crate) fn swap_scaled<T: RealField + Copy>(x: &mut [T], y: &mut [T], s: T) {
    for (xi, yi) in x.iter_mut().zip(y.iter_mut()) {
        let a = *xi;
        *xi = s * *yi;
        *yi = -(s * a);
    }
}

/// Applies `[c s; -s c]` to the pairs `(x_k, y_k)`.
#[inline]
pub(crate) fn rotate<T: RealField + Copy>(x: &mut [T], y: &mut [T], c: T, s: T) {
    for (xi, yi) in x.iter_mut().zip(y.iter_mut()) {
        let a = *xi;
        let b = *yi;
        *xi = c * a + s * b;
        *yi = c * b - s * a;
    }
}

/// In-place inverse of a symmetric positive definite matrix (its lower triangle is read):
/// Cholesky `M = L Lᵀ` in place, then `L⁻¹` over `L`, then
/// `M⁻¹ = L⁻ᵀ L⁻¹` over `L⁻¹`, all in the matrix itself (the LAPACK `potrf`/`potri`
/// order; no `N × N` temporary, so the stack it needs does not grow with `N`).
///
/// Returns `false` (matrix overwritten) when the factorization fails or the inverse is not
/// finite.
pub fn invert_spd_in_place<T: RealField + Copy, const N: usize>(m: &mut SMatrix<T, N, N>) -> bool {
    if !cholesky_in_place(m) {
        return false;
    }
    // L⁻¹, column by column: entry (i, j) needs row i of L (columns j..=i, not yet
    // overwritten) and column j of L⁻¹ above row i (already computed).
    for j in 0..N {
        m[(j, j)] = T::one() / m[(j, j)];
        for i in (j + 1)..N {
            let mut s = T::zero();
            for k in j..i {
                s += m[(i, k)] * m[(k, j)];
            }
            m[(i, j)] = -s / m[(i, i)];
        }
    }
    // M⁻¹ = L⁻ᵀ L⁻¹, lower triangle column by column: entry (r, c) needs rows k ≥ r of
    // columns r and c of L⁻¹, which are overwritten only after it is formed.
    for c in 0..N {
        for r in c..N {
            let mut s = T::zero();
            for k in r..N {
                s += m[(k, r)] * m[(k, c)];
            }
            m[(r, c)] = s;
        }
    }
    for c in 1..N {
        for r in 0..c {
            m[(r, c)] = m[(c, r)];
        }
    }
    m.iter().all(|v| v.is_finite())
}

/// In-place Cholesky `K = L Lᵀ` of a symmetric matrix of which the lower triangle is read;
/// on success the lower triangle holds `L` and the strict upper triangle is zeroed.
///
/// Returns `false` (matrix partly overwritten) when a pivot is not positive or not finite,
/// or falls below `ε · n ·` the largest original diagonal (numerically not definite).
pub(crate) fn cholesky_in_place<T: RealField + Copy, const N: usize>(
    k: &mut SMatrix<T, N, N>,
) -> bool {
    let mut max_diag = T::zero();
    for i in 0..N {
        max_diag = max_diag.max(k[(i, i)].abs());
    }
    let n_t: T = nalgebra::convert(N as f64);
    let floor = T::default_epsilon() * n_t * max_diag;
    for j in 0..N {
        let mut d = k[(j, j)];
        for p in 0..j {
            let v = k[(j, p)];
            d -= v * v;
        }
        // `floor ≥ 0` (or +inf), so a pivot above it is positive.
        if !(d.is_finite() && d > floor) {
            return false;
        }
        let ljj = d.sqrt();
        k[(j, j)] = ljj;
        for i in (j + 1)..N {
            let mut s = k[(i, j)];
            for p in 0..j {
                s -= k[(i, p)] * k[(j, p)];
            }
            k[(i, j)] = s / ljj;
        }
    }
    for c in 1..N {
        for r in 0..c {
            k[(r, c)] = T::zero();
        }
    }
    true
}

/// Solves `L y = b` in place (`L` lower triangular, column-oriented). A `b` shorter than
/// `N` is solved against the leading block of `L` (the entries past it do not exist).
pub(crate) fn forward_solve_lower<T: RealField + Copy, const N: usize>(
    l: &SMatrix<T, N, N>,
    b: &mut [T],
) {
    for j in 0..N {
        let column = col(l, j);
        let (Some((&ljj, ltail)), Some((bj, tail))) = (
            column.get(j..).and_then(<[T]>::split_first),
            b.get_mut(j..).and_then(<[T]>::split_first_mut),
        ) else {
            return;
        };
        let yj = *bj / ljj;
        *bj = yj;
        axpy(tail, -yj, ltail);
    }
}

/// Solves `Lᵀ x = y` in place (`L` lower triangular). A `b` shorter than `N` is solved
/// against the leading block of `L`.
pub(crate) fn backward_solve_lower_t<T: RealField + Copy, const N: usize>(
    l: &SMatrix<T, N, N>,
    b: &mut [T],
) {
    for j in (0..N).rev() {
        let column = col(l, j);
        if let (Some((&ljj, lt)), Some((slot, bt))) = (
            column.get(j..).and_then(<[T]>::split_first),
            b.get_mut(j..).and_then(<[T]>::split_first_mut),
        ) {
            *slot = (*slot - dot(lt, bt)) / ljj;
        }
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::{backward_solve_lower_t, cholesky_in_place, forward_solve_lower, givens};
    use nalgebra::{SMatrix, SVector};

    /// `(c, s, r)` rotates `(a, b)` onto `(r, 0)`: `c² + s² = 1`, `c a + s b = r`,
    /// `−s a + c b = 0`, checked in units of `|r|` (the scale may be near overflow).
    fn assert_rotates<T: nalgebra::RealField + Copy + core::fmt::Debug>(a: T, b: T, tol: f64) {
        let (c, s, r) = givens(a, b);
        let tol: T = nalgebra::convert(tol);
        let one = T::one();
        assert!(r.is_finite() && r != T::zero(), "{a:?}, {b:?}: r = {r:?}");
        assert!((c * c + s * s - one).abs() <= tol, "{c:?}, {s:?}");
        assert!(
            (c * (a / r) + s * (b / r) - one).abs() <= tol,
            "{a:?}, {b:?}"
        );
        assert!((c * (b / r) - s * (a / r)).abs() <= tol, "{a:?}, {b:?}");
    }

    #[test]
    fn rotations_are_exact_at_every_scale() {
        for &(a, b) in &[
            (3.0_f64, 4.0),
            (-3.0, 4.0),
            // a² + b² overflows: the ratio path, |a| ≥ |b| and |a| < |b|.
            (1e200, 3e199),
            (-3e199, 1e200),
            (1e300, -1e300),
            // a² + b² underflows below the normal numbers.
            (1e-200, 2e-201),
            (-2e-201, 1e-200),
            (f64::MIN_POSITIVE, f64::MIN_POSITIVE),
        ] {
            assert_rotates(a, b, 4.0 * f64::EPSILON);
        }
        for &(a, b) in &[(1e30_f32, 2e30), (-2e-30, 1e-30), (3.0, -4.0)] {
            assert_rotates(a, b, 4.0 * f64::from(f32::EPSILON));
        }
    }

    #[test]
    fn the_ratio_path_gives_the_sign_of_the_larger_entry() {
        // r = a u carries the sign of a when |a| ≥ |b|, r = b u that of b otherwise.
        let (_, _, r) = givens(-1e200_f64, 1e199);
        assert!(r < 0.0 && (r / -1e200 - (1.0_f64 + 0.01).sqrt()).abs() < 1e-15);
        let (_, _, r) = givens(1e199_f64, -1e200);
        assert!(r < 0.0 && (r / -1e200 - (1.0_f64 + 0.01).sqrt()).abs() < 1e-15);
        // The direct path is exact on a Pythagorean triple.
        assert_eq!(givens(3.0_f64, 4.0), (0.6, 0.8, 5.0));
        // The exact cases keep zeros.
        assert_eq!(givens(2.0_f64, 0.0), (1.0, 0.0, 2.0));
        assert_eq!(givens(0.0_f64, -2.0), (0.0, 1.0, -2.0));
    }

    #[test]
    fn a_short_right_hand_side_is_solved_against_the_leading_block() {
        let g = SMatrix::<f64, 4, 4>::from_fn(|r, c| 1.0 / (1.0 + r as f64 + 2.0 * c as f64));
        let mut l = g * g.transpose() + SMatrix::<f64, 4, 4>::identity();
        assert!(cholesky_in_place(&mut l));
        let lead: SMatrix<f64, 2, 2> = l.fixed_view::<2, 2>(0, 0).into_owned();
        let rhs = SVector::<f64, 2>::new(0.7, -1.3);
        // The full solves on the 2 × 2 block, with nalgebra's triangular solvers.
        let y = lead.solve_lower_triangular(&rhs).unwrap();
        let x = lead.transpose().solve_upper_triangular(&rhs).unwrap();
        let mut forward = [0.7, -1.3];
        forward_solve_lower(&l, &mut forward);
        let mut backward = [0.7, -1.3];
        backward_solve_lower_t(&l, &mut backward);
        for (got, want) in forward
            .iter()
            .zip(y.iter())
            .chain(backward.iter().zip(x.iter()))
        {
            assert!((got - want).abs() < 1e-15, "{got} vs {want}");
        }
        // And at full length they agree with nalgebra too.
        let b = SVector::<f64, 4>::new(0.7, -1.3, 2.1, 0.4);
        let mut full = b;
        forward_solve_lower(&l, full.as_mut_slice());
        backward_solve_lower_t(&l, full.as_mut_slice());
        let expected = (l * l.transpose()).lu().solve(&b).unwrap();
        assert!((full - expected).amax() < 1e-13, "{full} vs {expected}");
    }
}
