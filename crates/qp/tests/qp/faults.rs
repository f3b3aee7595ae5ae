//! QPs that cannot be solved as posed: infeasible bounds and rows for every solver, and
//! non-finite data, which is an error, never a panic.
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, Bounds, FallbackSettings,
    FallbackSolver, QpSolver, Status,
};
use nalgebra::{SMatrix, SVector};

use crate::common::with_large_stack;

fn box_and_rows<const N: usize>(
    lower: f64,
    upper: f64,
    row_lower: f64,
    row_upper: f64,
) -> Bounds<f64, N, N> {
    Bounds::new(
        SVector::repeat(lower),
        SVector::repeat(upper),
        SVector::repeat(row_lower),
        SVector::repeat(row_upper),
    )
}

/// `H = I + 0.1·(ones)`, `A` = first differences (the MPC's rate rows).
fn difference_problem<const N: usize>() -> (SMatrix<f64, N, N>, SMatrix<f64, N, N>) {
    let h = SMatrix::<f64, N, N>::identity() + SMatrix::repeat(0.1);
    let mut a = SMatrix::<f64, N, N>::identity();
    for i in 1..N {
        a[(i, i - 1)] = -1.0;
    }
    (h, a)
}

#[test]
fn infeasible_qps_are_reported_by_every_solver() {
    with_large_stack(|| {
        const N: usize = 8;
        let (h, a) = difference_problem::<N>();
        let f = SVector::<f64, N>::repeat(1.0);
        let cases = [
            // Crossed box.
            box_and_rows::<N>(1.0, -1.0, -10.0, 10.0),
            // Crossed rows.
            box_and_rows::<N>(-1.0, 1.0, 1.0, 0.5),
            // Each bound consistent, but no common point: x₀ ∈ [0, 1] and x₀ ≥ 5 via row 0.
            box_and_rows::<N>(0.0, 1.0, 5.0, 6.0),
        ];
        for (n, bounds) in cases.iter().enumerate() {
            let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
            let sol = active.solve(&f, bounds, None).unwrap();
            assert_eq!(
                sol.certificate.status,
                Status::PrimalInfeasible,
                "active set, case {n}"
            );
            assert!(sol.x.iter().all(|x| x.is_finite()), "active set, case {n}");

            let settings = AdmmSettings::default();
            let mut admm = AdmmSolver::new(&h, &a, settings).unwrap();
            let sol = admm.solve(&f, bounds, None).unwrap();
            assert!(
                matches!(
                    sol.certificate.status,
                    Status::PrimalInfeasible | Status::MaxIterations
                ),
                "ADMM, case {n}: {:?}",
                sol.certificate.status
            );
            assert!(sol.certificate.iterations <= settings.max_iterations);
            assert!(sol.x.iter().all(|x| x.is_finite()), "ADMM, case {n}");

            let mut composed = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
            let sol = composed.solve(&f, bounds, None).unwrap();
            assert_ne!(
                sol.certificate.status,
                Status::Optimal,
                "composed, case {n}"
            );
            assert!(sol.x.iter().all(|x| x.is_finite()), "composed, case {n}");

            // The same solvers then solve a feasible problem normally.
            let good = box_and_rows::<N>(-1.0, 1.0, -1.0, 1.0);
            assert!(active.solve(&f, &good, None).unwrap().is_optimal());
            assert!(composed.solve(&f, &good, None).unwrap().is_optimal());
            assert!(admm.solve(&f, &good, None).unwrap().is_optimal());
        }
    });
}

#[test]
fn qp_non_finite_data_is_an_error_not_a_panic() {
    with_large_stack(|| {
        const N: usize = 4;
        let (h, a) = difference_problem::<N>();
        let mut solver = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
        let bounds = box_and_rows::<N>(-1.0, 1.0, -1.0, 1.0);
        let mut f = SVector::<f64, N>::zeros();
        f[2] = f64::NAN;
        assert!(solver.solve(&f, &bounds, None).is_err());
        let mut inf_bounds = bounds;
        inf_bounds.upper[1] = f64::INFINITY;
        assert!(solver.solve(&SVector::zeros(), &inf_bounds, None).is_err());
        let mut bad_h = h;
        bad_h[(0, 0)] = f64::NAN;
        assert!(FallbackSolver::new(&bad_h, &a, FallbackSettings::default()).is_err());
        let mut indefinite = h;
        indefinite[(3, 3)] = -1.0;
        assert!(ActiveSetSolver::new(&indefinite, &a, ActiveSetSettings::default()).is_err());
        assert!(
            solver
                .solve(&SVector::zeros(), &bounds, None)
                .unwrap()
                .is_optimal()
        );
    });
}
