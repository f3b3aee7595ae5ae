//! Rejected constructor data and rejected per-solve data, one test each.

use super::*;

// ---------------------------------------------------------------- rejected constructor data

#[test]
fn rejects_non_finite_hessian() {
    let (mut h, a, _, _) = small_problem();
    h[(1, 1)] = f64::NAN;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::NonFiniteHessian));
    }
    h[(1, 1)] = f64::INFINITY;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::NonFiniteHessian));
    }
}

#[test]
fn rejects_non_finite_constraint_matrix() {
    let (h, mut a, _, _) = small_problem();
    a[(1, 2)] = f64::NEG_INFINITY;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::NonFiniteConstraintMatrix));
    }
}

#[test]
fn rejects_asymmetric_hessian() {
    let (mut h, a, _, _) = small_problem();
    h[(0, 1)] += 0.1;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::HessianNotSymmetric));
    }
}

/// The symmetry test is relative to the largest entry of `H`: the same relative asymmetry
/// (1e-10) passes at every scale, and the same absolute one (1e-6) fails once the entries
/// are small.
#[test]
fn the_symmetry_test_is_relative_to_the_size_of_h() {
    let (_, a, _, _) = small_problem();
    for scale in [1e-4, 1.0, 1e4] {
        let mut h = H3::identity() * scale;
        h[(0, 1)] += 1e-10 * scale;
        for r in all_constructors(&h, &a) {
            assert_eq!(r, Ok(()), "scale {scale}");
        }
    }
    let mut h = H3::identity() * 1e-4;
    h[(0, 1)] += 1e-6;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::HessianNotSymmetric));
    }
    let mut h = H3::identity() * 1e4;
    h[(0, 1)] += 1e-6;
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Ok(()));
    }
}

#[test]
fn rejects_indefinite_hessian() {
    let (_, a, _, _) = small_problem();
    let h = H3::from_diagonal(&SVector::from([1.0, -1.0, 1.0]));
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::HessianNotPositiveDefinite));
    }
}

#[test]
fn rejects_semidefinite_hessian() {
    let (_, a, _, _) = small_problem();
    let v = SVector::<f64, 3>::new(1.0, 2.0, 3.0);
    let h = v * v.transpose(); // rank one
    for r in all_constructors(&h, &a) {
        assert_eq!(r, Err(QpError::HessianNotPositiveDefinite));
    }
}

#[test]
fn rejects_invalid_active_set_settings() {
    let (h, a, _, _) = small_problem();
    let bad = [
        ActiveSetSettings {
            max_iterations: 0,
            ..ActiveSetSettings::default()
        },
        ActiveSetSettings {
            primal_tolerance: f64::NAN,
            ..ActiveSetSettings::default()
        },
        ActiveSetSettings {
            dual_tolerance: -1.0,
            ..ActiveSetSettings::default()
        },
        ActiveSetSettings {
            dependence_tolerance: 1.0,
            ..ActiveSetSettings::default()
        },
    ];
    let named = [
        QpSetting::ActiveSetMaxIterations,
        QpSetting::PrimalTolerance,
        QpSetting::DualTolerance,
        QpSetting::DependenceTolerance,
    ];
    for (s, which) in bad.into_iter().zip(named) {
        let err = Err(QpError::InvalidSettings(which));
        assert_eq!(s.validate(), err);
        assert_eq!(ActiveSetSolver::new(&h, &a, s).map(|_| ()), err);
        let composed = FallbackSettings {
            active_set: s,
            ..FallbackSettings::default()
        };
        assert_eq!(FallbackSolver::new(&h, &a, composed).map(|_| ()), err);
    }
    let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    assert_eq!(
        solver.set_settings(ActiveSetSettings {
            max_iterations: 0,
            ..ActiveSetSettings::default()
        }),
        Err(QpError::InvalidSettings(QpSetting::ActiveSetMaxIterations))
    );
    assert_eq!(solver.settings().max_iterations, 300);
}

#[test]
fn rejects_invalid_admm_settings() {
    let (h, a, _, _) = small_problem();
    let bad = [
        AdmmSettings {
            rho: Some(0.0),
            ..AdmmSettings::default()
        },
        AdmmSettings {
            sigma: f64::INFINITY,
            ..AdmmSettings::default()
        },
        AdmmSettings {
            alpha: 2.0,
            ..AdmmSettings::default()
        },
        AdmmSettings {
            max_iterations: 0,
            ..AdmmSettings::default()
        },
        AdmmSettings {
            check_interval: 0,
            ..AdmmSettings::default()
        },
        AdmmSettings {
            eps_abs: 0.0,
            ..AdmmSettings::default()
        },
    ];
    let named = [
        QpSetting::Rho,
        QpSetting::Sigma,
        QpSetting::Alpha,
        QpSetting::AdmmMaxIterations,
        QpSetting::CheckInterval,
        QpSetting::EpsAbs,
    ];
    for (s, which) in bad.into_iter().zip(named) {
        let err = Err(QpError::InvalidSettings(which));
        assert_eq!(s.validate(), err);
        assert_eq!(AdmmSolver::new(&h, &a, s).map(|_| ()), err);
        assert!(
            QpError::InvalidSettings(which)
                .to_string()
                .contains(which.field())
        );
    }
}

// ---------------------------------------------------------------- rejected per-solve data

fn solve_all(f: &SVector<f64, 3>, bounds: &Bounds<f64, 3, 2>) -> [Result<Status, QpError>; 3] {
    let (mut s1, mut s2, mut s3) = solvers();
    [
        s1.solve(f, bounds, None).map(|s| s.certificate.status),
        s2.solve(f, bounds, None).map(|s| s.certificate.status),
        s3.solve(f, bounds, None).map(|s| s.certificate.status),
    ]
}

#[test]
fn rejects_non_finite_linear_cost() {
    let (_, _, mut f, bounds) = small_problem();
    f[2] = f64::NAN;
    for r in solve_all(&f, &bounds) {
        assert_eq!(r, Err(QpError::NonFiniteLinearCost));
    }
}

#[test]
fn rejects_non_finite_bounds() {
    let (_, _, f, bounds) = small_problem();
    let mut cases = [bounds; 4];
    cases[0].lower[0] = f64::NEG_INFINITY;
    cases[1].upper[1] = f64::INFINITY;
    cases[2].row_lower[0] = f64::NAN;
    cases[3].row_upper[1] = f64::INFINITY;
    for b in cases {
        assert_eq!(b.validate(), Err(QpError::NonFiniteBound));
        for r in solve_all(&f, &b) {
            assert_eq!(r, Err(QpError::NonFiniteBound));
        }
    }
}

#[test]
fn crossed_variable_bounds_are_infeasible() {
    let (_, _, f, mut bounds) = small_problem();
    bounds.lower[1] = 1.5; // > upper 1.0
    assert!(!bounds.is_consistent());
    for r in solve_all(&f, &bounds) {
        assert_eq!(r, Ok(Status::PrimalInfeasible));
    }
}

#[test]
fn crossed_row_bounds_are_infeasible() {
    let (_, _, f, mut bounds) = small_problem();
    bounds.row_lower[1] = 0.6; // > row_upper 0.5
    for r in solve_all(&f, &bounds) {
        assert_eq!(r, Ok(Status::PrimalInfeasible));
    }
}

#[test]
fn inconsistent_rows_are_infeasible() {
    // x0 + x1 + x2 ≥ 3.5 cannot hold in the unit box.
    let (_, _, f, mut bounds) = small_problem();
    bounds.row_lower[0] = 3.5;
    bounds.row_upper[0] = 4.0;
    for r in solve_all(&f, &bounds) {
        assert_eq!(r, Ok(Status::PrimalInfeasible));
    }
}
