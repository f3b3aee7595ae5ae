//! The oracle on a QP with a known answer: clarabel's point and duals, one-shot and kept,
//! and a KKT check that fails on each kind of wrong answer.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use kestrel_oracle::{
    ClarabelQp, Verdict, dual_gap, kkt, reference_settings, seeded, solve, timing_settings,
};
use kestrel_qp::Bounds;
use nalgebra::{SMatrix, SVector};

/// min ½‖x‖² − 3 x₀ − 3 x₁  s.t.  0 ≤ x ≤ 2,  x₀ + x₁ ≤ 3: x = (1.5, 1.5), the row's dual
/// 1.5 (H x + f = −1.5 per component), the bounds' duals 0.
fn example() -> (
    SMatrix<f64, 2, 2>,
    SMatrix<f64, 1, 2>,
    SVector<f64, 2>,
    Bounds<f64, 2, 1>,
) {
    (
        SMatrix::identity(),
        SMatrix::<f64, 1, 2>::new(1.0, 1.0),
        SVector::from([-3.0, -3.0]),
        Bounds::new(
            SVector::from([0.0, 0.0]),
            SVector::from([2.0, 2.0]),
            SVector::from([-10.0]),
            SVector::from([3.0]),
        ),
    )
}

#[test]
fn clarabel_finds_the_known_point_and_duals() {
    let (h, a, f, b) = example();
    let one_shot = solve(&h, &a, &f, &b).unwrap();
    let mut kept = ClarabelQp::<2, 1>::new(&h, &a, reference_settings()).unwrap();
    let kept = kept.solve(&f, &b).unwrap();
    for answer in [one_shot, kept] {
        assert_eq!(answer.verdict, Verdict::Solved, "{answer:?}");
        assert!(
            (answer.x - SVector::from([1.5, 1.5])).amax() < 1e-9,
            "{answer:?}"
        );
        assert!((answer.row_duals[0] - 1.5).abs() < 1e-9, "{answer:?}");
        assert!(answer.bound_duals.amax() < 1e-9, "{answer:?}");
        assert!((answer.objective - (-6.75)).abs() < 1e-9, "{answer:?}");
    }
}

#[test]
fn equalities_go_to_the_zero_cone_and_keep_their_dual_sign() {
    // The same QP with x₀ + x₁ = 2 (binding below the unconstrained optimum): x = (1, 1),
    // H x + f = −2 per component, so the row's dual is +2.
    let (h, a, f, mut b) = example();
    b.row_lower[0] = 2.0;
    b.row_upper[0] = 2.0;
    let answer = solve(&h, &a, &f, &b).unwrap();
    assert_eq!(answer.verdict, Verdict::Solved);
    assert!(
        (answer.x - SVector::from([1.0, 1.0])).amax() < 1e-9,
        "{answer:?}"
    );
    assert!((answer.row_duals[0] - 2.0).abs() < 1e-9, "{answer:?}");
}

#[test]
fn crossed_rows_are_infeasible() {
    let (h, a, f, mut b) = example();
    b.row_lower[0] = 5.0; // x₀ + x₁ ≥ 5 but x ≤ 2
    b.row_upper[0] = 6.0;
    let mut kept = ClarabelQp::<2, 1>::new(&h, &a, timing_settings()).unwrap();
    assert_eq!(kept.solve(&f, &b).unwrap().verdict, Verdict::Infeasible);
    assert_eq!(solve(&h, &a, &f, &b).unwrap().verdict, Verdict::Infeasible);
}

#[test]
fn the_kkt_check_passes_the_optimum_and_fails_each_kind_of_wrong_answer() {
    let (h, a, f, b) = example();
    let x = SVector::from([1.5, 1.5]);
    let z = SVector::<f64, 2>::zeros();
    let y = SVector::from([1.5]);
    let exact = kkt(&h, &a, &f, &b, &x, &z, &y);
    assert!(exact.within(1e-15), "{exact:?}");
    assert_eq!(exact.primal_scale, 3.0);

    // A point outside the row: primal.
    let off = kkt(&h, &a, &f, &b, &SVector::from([1.6, 1.5]), &z, &y);
    assert!((off.primal - 0.1).abs() < 1e-12, "{off:?}");
    assert!(!off.within(1e-3));
    // A wrong dual: stationarity.
    let wrong = kkt(&h, &a, &f, &b, &x, &z, &SVector::from([1.0]));
    assert!((wrong.stationarity - 0.5).abs() < 1e-12, "{wrong:?}");
    // A dual on a side that is not active (the lower side of the row, 13 away), with a
    // bound dual cancelling it in stationarity: complementarity.
    let sign = kkt(
        &h,
        &a,
        &f,
        &b,
        &x,
        &SVector::from([1.5 + 1.0, 1.5 + 1.0]),
        &SVector::from([-1.0]),
    );
    assert!(sign.stationarity < 1e-12, "{sign:?}");
    assert!(sign.complementarity >= 13.0 - 1e-12, "{sign:?}");
    assert!(!sign.within(1e-3));
    // A dual on a free side counts as |dual| · (1 + |value|).
    let mut free = b;
    free.row_upper[0] = 1e30;
    let on_free = kkt(&h, &a, &f, &free, &x, &z, &y);
    assert!(
        (on_free.complementarity - 1.5 * 4.0).abs() < 1e-12,
        "{on_free:?}"
    );

    // Duals against duals: elementwise and as forces.
    let gap = dual_gap(&a, (&z, &SVector::from([1.0])), (&z, &y));
    assert!((gap.elementwise - 0.5 / 1.5).abs() < 1e-12, "{gap:?}");
    assert!((gap.force - 0.5 / 1.5).abs() < 1e-12, "{gap:?}");
}

#[test]
fn the_proptest_configuration_is_seeded_persistent_and_bounded() {
    let config = seeded::config(64);
    assert_eq!(config.cases, 64);
    assert_eq!(config.max_global_rejects, 8);
    assert!(config.failure_persistence.is_some());
    let expected = std::env::var("PROPTEST_RNG_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(seeded::DEFAULT_SEED);
    assert_eq!(
        config.rng_seed,
        proptest::test_runner::RngSeed::Fixed(expected)
    );
    assert_eq!(seeded::max_discards(4), 1);
    // `cargo xtask test` passes the same seed to the whole workspace (xtask/src/main.rs).
    let xtask = include_str!("../../../xtask/src/main.rs");
    let line = format!("const PROPTEST_SEED: &str = \"{}\";", seeded::DEFAULT_SEED);
    assert!(xtask.contains(&line), "xtask's PROPTEST_SEED is not {line}");
}
