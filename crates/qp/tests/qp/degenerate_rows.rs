//! A general row with all coefficients zero (`l_A ≤ 0 ≤ u_A`) constrains nothing: both
//! solvers give the answer of the problem without it, and a finite certificate.
#![allow(clippy::unwrap_used, clippy::panic)]

use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, Bounds, QpSolver};
use nalgebra::{SMatrix, SVector};

#[test]
fn a_zero_row_constrains_nothing() {
    let h = SMatrix::<f64, 3, 3>::new(2.0, 0.5, 0.0, 0.5, 1.0, 0.2, 0.0, 0.2, 1.5);
    let f = SVector::<f64, 3>::from([1.0, -3.0, 0.5]);
    let box_lower = SVector::repeat(-1.0);
    let box_upper = SVector::repeat(1.0);
    // Rows: x0 + x1 ≤ 0.5, and a zero row.
    let a = SMatrix::<f64, 2, 3>::from_row_slice(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0]);
    let bounds = Bounds::new(
        box_lower,
        box_upper,
        SVector::from([-10.0, -1.0]),
        SVector::from([0.5, 1.0]),
    );
    let a1 = SMatrix::<f64, 1, 3>::from_row_slice(&[1.0, 1.0, 0.0]);
    let bounds1 = Bounds::new(
        box_lower,
        box_upper,
        SVector::from([-10.0]),
        SVector::from([0.5]),
    );
    let mut with = Box::new(ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap());
    let mut without =
        Box::new(ActiveSetSolver::new(&h, &a1, ActiveSetSettings::default()).unwrap());
    let s = *with.solve(&f, &bounds, None).unwrap();
    let r = *without.solve(&f, &bounds1, None).unwrap();
    assert!(s.is_optimal() && r.is_optimal());
    assert!((s.x - r.x).amax() < 1e-12, "{} vs {}", s.x, r.x);
    assert!(s.certificate.residuals.stationarity.is_finite());
    assert!(
        s.x[0] + s.x[1] <= 0.5 + 1e-12,
        "the real row binds: {}",
        s.x
    );
    let mut admm = Box::new(AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap());
    let z = *admm.solve(&f, &bounds, None).unwrap();
    assert!(z.is_optimal(), "{:?}", z.certificate.status);
    assert!((z.x - r.x).amax() < 1e-3, "{} vs {}", z.x, r.x);
}

/// A zero row whose bounds exclude 0 cannot be met: the problem is infeasible, and both
/// solvers say so.
#[test]
fn a_zero_row_that_excludes_zero_is_infeasible() {
    use kestrel_qp::Status;
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 1, 2>::zeros();
    let bounds = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::from([0.5]),
        SVector::from([1.0]),
    );
    let f = SVector::<f64, 2>::from([0.3, -0.2]);
    let mut active = Box::new(ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap());
    let s = active.solve(&f, &bounds, None).unwrap();
    assert_eq!(
        s.certificate.status,
        Status::PrimalInfeasible,
        "{:?}",
        s.certificate
    );
    assert!(s.x.iter().all(|x| x.is_finite()));
    let mut admm = Box::new(AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap());
    let z = admm.solve(&f, &bounds, None).unwrap();
    assert_eq!(
        z.certificate.status,
        Status::PrimalInfeasible,
        "{:?}",
        z.certificate
    );
}
