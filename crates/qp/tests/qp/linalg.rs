//! The public dense kernels against their definitions: `invert_spd_in_place` gives
//! `M M⁻¹ = I` on full (not diagonal) SPD matrices and refuses the others; `dot` is the
//! sum of products over the shorter slice; a working set counts its active sides.
#![allow(clippy::unwrap_used, clippy::panic)]

use kestrel_qp::{Activity, WorkingSet, dot, invert_spd_in_place};
use nalgebra::SMatrix;

/// `B Bᵀ + n I` for a deterministic, fully populated `B`: symmetric positive definite.
fn spd<const N: usize>(seed: u64) -> SMatrix<f64, N, N> {
    let mut state = seed;
    let b = SMatrix::<f64, N, N>::from_fn(|_, _| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1);
        ((state >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
    });
    b * b.transpose() + SMatrix::identity() * N as f64
}

fn check_inverse<const N: usize>(seed: u64) {
    let m = spd::<N>(seed);
    let mut inv = m;
    assert!(invert_spd_in_place(&mut inv));
    let residual = (m * inv - SMatrix::<f64, N, N>::identity()).amax();
    assert!(residual < 1e-12, "N = {N}: |M M⁻¹ − I| = {residual:e}");
    assert!(
        (inv - inv.transpose()).amax() < 1e-14,
        "the inverse is symmetric"
    );
    // The upper triangle is not read.
    let mut lower_only = m;
    for r in 0..N {
        for c in (r + 1)..N {
            lower_only[(r, c)] = f64::NAN;
        }
    }
    assert!(invert_spd_in_place(&mut lower_only));
    assert!((lower_only - inv).amax() < 1e-12);
}

#[test]
fn spd_inverses_are_inverses() {
    check_inverse::<1>(1);
    check_inverse::<2>(2);
    check_inverse::<3>(3);
    check_inverse::<7>(4);
    check_inverse::<20>(5);
    // f32: to its precision.
    let m = spd::<6>(6).cast::<f32>();
    let mut inv = m;
    assert!(invert_spd_in_place(&mut inv));
    assert!((m * inv - SMatrix::<f32, 6, 6>::identity()).amax() < 1e-5);
}

#[test]
fn non_spd_or_non_finite_matrices_are_refused() {
    let mut indefinite = SMatrix::<f64, 2, 2>::new(1.0, 2.0, 2.0, 1.0);
    assert!(!invert_spd_in_place(&mut indefinite));
    let mut singular = SMatrix::<f64, 2, 2>::new(1.0, 1.0, 1.0, 1.0);
    assert!(!invert_spd_in_place(&mut singular));
    let mut nan = spd::<3>(7);
    nan[(2, 1)] = f64::NAN;
    assert!(!invert_spd_in_place(&mut nan));
    // An inverse that overflows is refused too.
    let mut tiny = SMatrix::<f64, 2, 2>::identity() * 1e-310;
    assert!(!invert_spd_in_place(&mut tiny));
}

#[test]
fn dot_sums_over_the_shorter_slice() {
    assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]), 32.0);
    assert_eq!(dot(&[1.0, 2.0, 3.0], &[4.0, 5.0]), 14.0);
    assert_eq!(dot::<f64>(&[], &[1.0]), 0.0);
    assert_eq!(dot(&[-1.5_f32, 2.0], &[2.0, 0.25]), -2.5);
}

#[test]
fn working_sets_count_their_active_sides() {
    let mut set = WorkingSet::<3, 2>::default();
    assert!(set.is_empty());
    assert_eq!(set.len(), 0);
    set.bounds[1] = Activity::Upper;
    assert!(!set.is_empty());
    assert_eq!(set.len(), 1);
    set.rows[0] = Activity::Lower;
    set.rows[1] = Activity::Upper;
    assert_eq!(set.len(), 3);
    assert!(!set.is_empty());
}
