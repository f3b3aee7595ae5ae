//! The per-tick matrix–vector products of the outer loop, written out on columns.
//!
//! nalgebra's generic products are fine when the optimizer inlines them, but in a
//! size-optimized firmware build they become out-of-line calls with a `dot` per entry
//! (measured: the largest single cost of a paper outer tick with `opt-level = "s"`). These
//! loops are the same arithmetic on contiguous columns with four partial sums, which costs
//! about the same at every optimization level (the dot product is `kestrel-qp`'s). No
//! allocation, no indexing that can panic.

use kestrel_qp::dot;
use nalgebra::{RealField, SMatrix, SVector};

/// `Mᵀ x` (one column dot product per entry); equal to `M x` for a symmetric `M`.
#[inline]
pub(crate) fn tr_mul<T: RealField + Copy, const N: usize>(
    m: &SMatrix<T, N, N>,
    x: &SVector<T, N>,
) -> SVector<T, N> {
    let mut out = SVector::<T, N>::zeros();
    for (o, column) in out.iter_mut().zip(m.as_slice().chunks_exact(N)) {
        *o = dot(column, x.as_slice());
    }
    out
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use nalgebra::{SMatrix, SVector};

    #[test]
    fn products_match_nalgebra() {
        let m = SMatrix::<f64, 7, 7>::from_fn(|i, j| (i as f64 + 1.0) * 0.3 - (j as f64) * 0.7);
        let x = SVector::<f64, 7>::from_fn(|i, _| 1.0 / (i as f64 + 2.0));
        let expected = m.tr_mul(&x);
        let got = tr_mul(&m, &x);
        for i in 0..7 {
            assert!((got[i] - expected[i]).abs() <= 1e-14, "{i}");
        }
        assert!(
            (dot(&[1.0, 2.0, 3.0, 4.0, 5.0], &[5.0, 4.0, 3.0, 2.0, 1.0]) - 35.0_f64).abs() < 1e-15
        );
    }
}
