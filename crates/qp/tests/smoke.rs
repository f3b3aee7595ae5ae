use kestrel_qp::*;
use nalgebra::{SMatrix, SVector};

#[test]
fn small_box_and_row() {
    // min ½‖x‖² - [3,3]ᵀx  s.t. 0 ≤ x ≤ 2, x0 + x1 ≤ 3 → x = (1.5, 1.5)
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 1, 2>::new(1.0, 1.0);
    let mut s = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let f = SVector::<f64, 2>::new(-3.0, -3.0);
    let b = Bounds::new(
        SVector::from([0.0, 0.0]),
        SVector::from([2.0, 2.0]),
        SVector::from([-10.0]),
        SVector::from([3.0]),
    );
    let sol = *s.solve(&f, &b, None).unwrap();
    println!("{sol:?}");
    assert_eq!(sol.certificate.status, Status::Optimal);
    assert!((sol.x[0] - 1.5).abs() < 1e-12 && (sol.x[1] - 1.5).abs() < 1e-12);
    assert!(sol.certificate.residuals.stationarity < 1e-12);
    let ws = sol.certificate.working_set;
    let sol2 = s.solve(&f, &b, Some(&ws)).unwrap();
    assert_eq!(sol2.certificate.iterations, 0);
    // box only active
    let f = SVector::<f64, 2>::new(-3.0, 1.0);
    let sol = s.solve(&f, &b, Some(&ws)).unwrap();
    println!("{sol:?}");
    assert!((sol.x[0] - 2.0).abs() < 1e-12 && sol.x[1].abs() < 1e-12);
}
