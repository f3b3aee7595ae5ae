//! The working set ADMM reports is read from the signs of its duals: on a box problem whose
//! solution is known, the lower, upper and inactive sides come out as they are.
#![allow(clippy::unwrap_used, clippy::panic)]

use kestrel_qp::{Activity, AdmmSettings, AdmmSolver, Bounds, QpSolver};
use nalgebra::{SMatrix, SVector};

#[test]
fn admm_reports_the_active_sides_of_its_solution() {
    // min ½‖x‖² + fᵀx on [−1, 1]³ with one slack row: x = clamp(−f) = (−1, 1, 0.5).
    let h = SMatrix::<f64, 3, 3>::identity();
    let a = SMatrix::<f64, 1, 3>::from_row_slice(&[1.0, 1.0, 1.0]);
    let bounds = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::repeat(-10.0),
        SVector::repeat(10.0),
    );
    let f = SVector::<f64, 3>::from([2.0, -2.0, -0.5]);
    let mut admm = Box::new(AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap());
    let sol = *admm.solve(&f, &bounds, None).unwrap();
    assert!(sol.is_optimal(), "{:?}", sol.certificate.status);
    assert!(
        (sol.x - SVector::from([-1.0, 1.0, 0.5])).amax() < 1e-4,
        "{}",
        sol.x
    );
    let set = sol.certificate.working_set;
    assert_eq!(
        set.bounds,
        [Activity::Lower, Activity::Upper, Activity::Inactive]
    );
    assert_eq!(set.rows, [Activity::Inactive]);
    // The duals carry the sides' signs: negative on a lower bound, positive on an upper.
    assert!(sol.bound_duals[0] < 0.0 && sol.bound_duals[1] > 0.0);
}
