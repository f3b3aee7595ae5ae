//! The solvers' guards, each reached by a problem built for it: overflow in the unconstrained
//! optimum, in a step and in ADMM's iterate (a reported `NumericalError`, never a
//! non-finite answer from the fallback), an `A` whose Gram matrix overflows, the settings'
//! open ends, a warm start cut by the iteration cap, ADMM's warm continuation, a zero row of
//! `A`, and rows that are not banded under a diagonal Hessian (partial products of `A x`).

use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, Activity, AdmmSettings, AdmmSolver, Bounds,
    FallbackSettings, FallbackSolver, QpError, QpSetting, QpSolver, SolverKind, Status, WorkingSet,
};
use nalgebra::{SMatrix, SVector};

fn boxed<const N: usize, const M: usize>(side: f64, row_side: f64) -> Bounds<f64, N, M> {
    Bounds::new(
        SVector::repeat(-side),
        SVector::repeat(side),
        SVector::repeat(-row_side),
        SVector::repeat(row_side),
    )
}

fn two_rows() -> SMatrix<f64, 2, 3> {
    SMatrix::<f64, 2, 3>::from_row_slice(&[1.0, 1.0, 1.0, 1.0, -1.0, 0.0])
}

fn inside<const N: usize, const M: usize>(x: &SVector<f64, N>, b: &Bounds<f64, N, M>) -> bool {
    x.iter()
        .zip(b.lower.iter().zip(b.upper.iter()))
        .all(|(v, (lo, hi))| v.is_finite() && lo <= v && v <= hi)
}

#[test]
fn an_overflowing_unconstrained_optimum_is_a_numerical_error_and_the_fallback_stays_in_the_box() {
    // H = 1e-200 I and f of size 1e200: the unconstrained optimum −H⁻¹f is ±inf, though
    // the box (±1e10) makes the problem well posed. The dual active set starts from that
    // optimum, so it must give up, reporting it; the fallback's ADMM, seeded with that
    // non-finite iterate, must start cold and answer inside the box.
    let h = SMatrix::<f64, 3, 3>::identity() * 1e-200;
    let a = two_rows();
    let f = SVector::<f64, 3>::from([1e200, -1e200, 5e199]);
    let bounds = boxed::<3, 2>(1e10, 1e10);
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = *active.solve(&f, &bounds, None).unwrap();
    assert_eq!(sol.certificate.status, Status::NumericalError);
    // A failed solve hands out no working set to warm-start from.
    assert_eq!(sol.certificate.working_set, WorkingSet::empty());

    let mut fallback = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let sol = *fallback.solve(&f, &bounds, None).unwrap();
    assert_eq!(fallback.primary_outcome().0, Status::NumericalError);
    assert_eq!(sol.certificate.solver, SolverKind::Admm);
    assert!(inside(&sol.x, &bounds), "{}", sol.x);
    // The box decides the answer: the cost pushes x₀ down, x₁ up and x₂ down.
    assert!(
        sol.x[0] < 0.0 && sol.x[1] > 0.0 && sol.x[2] < 0.0,
        "{}",
        sol.x
    );
}

#[test]
fn an_overflowing_step_is_a_numerical_error() {
    // H = 1e300 I: the step length to a bound at 1e20 is 1e20 / ‖J₂ᵀe₀‖² = 1e320, beyond
    // f64. The solver reports it instead of stepping to infinity.
    let h = SMatrix::<f64, 2, 2>::identity() * 1e300;
    let a = SMatrix::<f64, 1, 2>::from_row_slice(&[1.0, 1.0]);
    let mut bounds = boxed::<2, 1>(1e25, 1e25);
    bounds.lower[0] = 1e20;
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = *active.solve(&SVector::zeros(), &bounds, None).unwrap();
    assert_eq!(sol.certificate.status, Status::NumericalError);
    assert_eq!(sol.certificate.working_set, WorkingSet::empty());
}

#[test]
fn an_admm_iterate_that_overflows_is_a_numerical_error_with_an_answer_in_the_box() {
    // Free sides. With H = I and f of size 1e300 the iterate stays finite, at the edge of
    // the range, and its certificate fails; with H = 1e-10 I, ρ = 1e-6 and f of size 1e305
    // the first solve with `H + (σ + ρ) I` already leaves the range, and the lost entries are
    // answered by the box's projection of zero. Never ±inf or NaN.
    let a = two_rows();
    let f = SVector::<f64, 3>::from([1e300, -1e300, 5e299]);
    let bounds = boxed::<3, 2>(1e300, 1e300);
    for (scale, rho) in [(1.0, None), (1e-10, Some(1e-6))] {
        // ‖f‖ / (σ + ρ) = 5e305 stays finite: scale f up to overflow the second case.
        let f = if rho.is_some() { f * 1e5 } else { f };
        let h = SMatrix::<f64, 3, 3>::identity() * scale;
        let settings = AdmmSettings {
            rho,
            ..AdmmSettings::default()
        };
        let mut admm = AdmmSolver::new(&h, &a, settings).unwrap();
        let sol = *admm.solve(&f, &bounds, None).unwrap();
        assert_eq!(
            sol.certificate.status,
            Status::NumericalError,
            "H = {scale} I"
        );
        assert!(inside(&sol.x, &bounds), "{}", sol.x);
    }
}

#[test]
fn a_gram_matrix_that_overflows_is_refused_at_construction() {
    // ρ AᵀA with entries of A at 1e160 leaves the f64 range: ADMM's matrix cannot be
    // factorized, and both solvers that need it say so (the active set alone does not).
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 1, 2>::from_row_slice(&[1e160, 1e160]);
    assert!(matches!(
        AdmmSolver::new(&h, &a, AdmmSettings::default()),
        Err(QpError::AdmmFactorizationFailed)
    ));
    assert!(matches!(
        FallbackSolver::new(&h, &a, FallbackSettings::default()),
        Err(QpError::AdmmFactorizationFailed)
    ));
    assert!(ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).is_ok());
}

#[test]
fn the_open_ends_of_the_settings_are_refused() {
    for tolerance in [1.0, 2.0, 0.0, -1.0, f64::NAN] {
        let settings = ActiveSetSettings {
            dependence_tolerance: tolerance,
            ..ActiveSetSettings::default()
        };
        assert_eq!(
            settings.validate(),
            Err(QpError::InvalidSettings(QpSetting::DependenceTolerance)),
            "dependence_tolerance = {tolerance}"
        );
    }
    for rho in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        let settings = AdmmSettings {
            rho: Some(rho),
            ..AdmmSettings::default()
        };
        assert_eq!(
            settings.validate(),
            Err(QpError::InvalidSettings(QpSetting::Rho)),
            "rho = {rho}"
        );
    }
    for alpha in [0.0, -1.0, f64::NAN, 2.0, 3.0] {
        let settings = AdmmSettings {
            alpha,
            ..AdmmSettings::default()
        };
        assert_eq!(
            settings.validate(),
            Err(QpError::InvalidSettings(QpSetting::Alpha)),
            "alpha = {alpha}"
        );
    }
    // Just inside both ends is accepted.
    let inside_active = ActiveSetSettings {
        dependence_tolerance: 1.0 - 1e-12,
        ..ActiveSetSettings::default()
    };
    assert_eq!(inside_active.validate(), Ok(()));
    let inside_admm = AdmmSettings {
        alpha: 2.0 - 1e-12,
        ..AdmmSettings::default()
    };
    assert_eq!(inside_admm.validate(), Ok(()));
}

/// min ½‖x‖² + fᵀx on [−1, 1]⁵ (rows free) with f = 3: every lower bound active.
fn five_lower() -> (
    ActiveSetSolver<f64, 5, 1>,
    SVector<f64, 5>,
    Bounds<f64, 5, 1>,
) {
    let h = SMatrix::<f64, 5, 5>::identity();
    let a = SMatrix::<f64, 1, 5>::repeat(1.0);
    let solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    (solver, SVector::repeat(3.0), boxed::<5, 1>(1.0, 100.0))
}

#[test]
fn an_edited_warm_start_stops_at_the_iteration_cap() {
    let (mut solver, f, bounds) = five_lower();
    let held = solver
        .solve(&f, &bounds, None)
        .unwrap()
        .certificate
        .working_set;
    assert_eq!(held.bounds, [Activity::Lower; 5]);
    // The wanted set drops two of the held constraints: an edit (2 updates < 3 held), cut
    // by a cap of one iteration after the first drop.
    let mut wanted = held;
    wanted.bounds[3] = Activity::Inactive;
    wanted.bounds[4] = Activity::Inactive;
    solver
        .set_settings(ActiveSetSettings {
            max_iterations: 1,
            ..ActiveSetSettings::default()
        })
        .unwrap();
    let sol = *solver.solve(&f, &bounds, Some(&wanted)).unwrap();
    assert_eq!(sol.certificate.status, Status::MaxIterations);
    assert_eq!(sol.certificate.iterations, 1);
    // With the cap lifted the same warm start finishes at the held optimum.
    solver.set_settings(ActiveSetSettings::default()).unwrap();
    let sol = *solver.solve(&f, &bounds, Some(&wanted)).unwrap();
    assert!(sol.is_optimal());
    assert!((sol.x - SVector::repeat(-1.0)).amax() < 1e-12, "{}", sol.x);
}

#[test]
fn a_warm_set_larger_than_the_cap_is_loaded_up_to_the_cap() {
    let (mut solver, f, bounds) = five_lower();
    let mut wanted = WorkingSet::<5, 1>::empty();
    wanted.bounds = [Activity::Lower; 5];
    solver
        .set_settings(ActiveSetSettings {
            max_iterations: 3,
            ..ActiveSetSettings::default()
        })
        .unwrap();
    let sol = *solver.solve(&f, &bounds, Some(&wanted)).unwrap();
    assert_eq!(sol.certificate.status, Status::MaxIterations);
    assert_eq!(sol.certificate.iterations, 3);
}

#[test]
fn admm_continues_from_its_iterate_only_when_it_has_one() {
    let h = SMatrix::<f64, 3, 3>::new(4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0);
    let a = two_rows();
    let f = SVector::<f64, 3>::from([-8.0, -6.0, -4.0]);
    let bounds = boxed::<3, 2>(1.0, 1.5);
    let warm = WorkingSet::<3, 2>::empty();
    let mut cold = AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap();
    let reference = *cold.solve(&f, &bounds, None).unwrap();
    assert!(reference.is_optimal());
    // Asked to continue before any solve: there is nothing to continue from, so the solve
    // is the cold one, to the bit.
    let mut fresh = AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap();
    let first = *fresh.solve(&f, &bounds, Some(&warm)).unwrap();
    assert_eq!(first.x, reference.x);
    assert_eq!(
        first.certificate.iterations,
        reference.certificate.iterations
    );
    // Continuing from a converged iterate on the same problem takes one check interval.
    let again = *fresh.solve(&f, &bounds, Some(&warm)).unwrap();
    assert!(again.is_optimal());
    assert_eq!(
        again.certificate.iterations,
        AdmmSettings::<f64>::default().check_interval
    );
    assert!(again.certificate.iterations < reference.certificate.iterations);
}

#[test]
fn a_zero_row_of_a_constrains_nothing_or_is_infeasible() {
    // Row 1 of A is zero: 0 ≤ 0·x ≤ 1 holds everywhere, 0.5 ≤ 0·x never.
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 2, 2>::from_row_slice(&[1.0, 1.0, 0.0, 0.0]);
    let f = SVector::<f64, 2>::from([-2.0, -2.0]);
    let mut bounds = boxed::<2, 2>(5.0, 1.0);
    bounds.row_lower[1] = 0.0;
    let without = SMatrix::<f64, 1, 2>::from_row_slice(&[1.0, 1.0]);
    let bounds_without = boxed::<2, 1>(5.0, 1.0);
    let mut with_zero = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let mut reference = FallbackSolver::new(&h, &without, FallbackSettings::default()).unwrap();
    let sol = *with_zero.solve(&f, &bounds, None).unwrap();
    let expected = *reference.solve(&f, &bounds_without, None).unwrap();
    assert!(sol.is_optimal() && expected.is_optimal());
    assert!(
        (sol.x - expected.x).amax() < 1e-12,
        "{} vs {}",
        sol.x,
        expected.x
    );
    assert!((sol.x - SVector::repeat(0.5)).amax() < 1e-12, "{}", sol.x);
    assert_eq!(sol.row_duals[1], 0.0);

    bounds.row_lower[1] = 0.5;
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = active.solve(&f, &bounds, None).unwrap();
    assert_eq!(sol.certificate.status, Status::PrimalInfeasible);
}

#[test]
fn rows_that_are_not_banded_under_a_diagonal_hessian_match_clarabel() {
    // A diagonal H keeps every column of J to one entry, so a step moves a single entry
    // of x and `A x` is updated over the rows meeting it; these rows are not banded (a
    // later row ends before an earlier one), so some rows of the range miss the move.
    const N: usize = 6;
    const M: usize = 3;
    let h = SMatrix::<f64, N, N>::from_diagonal(&SVector::from([1.0, 2.0, 3.0, 1.5, 2.5, 0.5]));
    let a = SMatrix::<f64, M, N>::from_row_slice(&[
        1.0, 0.0, 0.0, 0.0, 0.0, 1.0, //
        0.0, 1.0, 1.0, 0.0, 0.0, 0.0, //
        0.0, 0.0, 0.0, 1.0, -1.0, 0.0,
    ]);
    let bounds = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::from([-0.5, -0.4, -0.3]),
        SVector::from([0.5, 0.4, 0.3]),
    );
    let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let mut seed = 0x9e37_79b9_7f4a_7c15_u64;
    let mut next = || {
        seed ^= seed << 13;
        seed ^= seed >> 7;
        seed ^= seed << 17;
        (seed >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    };
    let mut constrained = 0;
    for _ in 0..50 {
        let f = SVector::<f64, N>::from_fn(|_, _| 4.0 * next());
        let sol = *solver.solve(&f, &bounds, None).unwrap();
        assert!(sol.is_optimal(), "{:?}", sol.certificate.status);
        let oracle = kestrel_oracle::solve(&h, &a, &f, &bounds).unwrap();
        assert!(oracle.is_solved());
        assert!(
            (sol.x - oracle.x).amax() < 1e-7,
            "{} vs {}",
            sol.x,
            oracle.x
        );
        let kkt = kestrel_oracle::kkt(
            &h,
            &a,
            &f,
            &bounds,
            &sol.x,
            &sol.bound_duals,
            &sol.row_duals,
        );
        assert!(kkt.within(1e-9), "{kkt:?}");
        constrained += usize::from(
            sol.certificate
                .working_set
                .rows
                .iter()
                .any(|r| *r != Activity::Inactive),
        );
    }
    // The rows are active in a good share of the draws (else the test would not reach them).
    assert!(constrained >= 10, "{constrained}");
}

/// `(1, 1)·x ≤ 0` and `(1, 1 + δ)·x ≥ 1` in the box `±10`: infeasible for every δ below
/// 1/10, the second normal within δ of the first.
fn contradicting_rows(delta: f64) -> (SMatrix<f64, 2, 2>, Bounds<f64, 2, 2>) {
    let a = SMatrix::<f64, 2, 2>::from_row_slice(&[1.0, 1.0, 1.0, 1.0 + delta]);
    let bounds = Bounds::new(
        SVector::repeat(-10.0),
        SVector::repeat(10.0),
        SVector::from([-100.0, 1.0]),
        SVector::from([0.0, 100.0]),
    );
    (a, bounds)
}

#[test]
fn nearly_parallel_rows_that_contradict_each_other_are_infeasible() {
    // (1, 1)·x ≤ 0 and (1, 1 + δ)·x ≥ 1 need x₁ ≥ 1/δ, beyond the box ±10: infeasible,
    // though the second normal lies within δ of the first.
    let h = SMatrix::<f64, 2, 2>::identity();
    for delta in [1e-4, 1e-6, 1e-7, 1e-8] {
        let (a, bounds) = contradicting_rows(delta);
        let oracle = kestrel_oracle::solve(&h, &a, &SVector::zeros(), &bounds).unwrap();
        assert!(!oracle.is_solved(), "δ = {delta}: clarabel solved it");
        let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
        let sol = active.solve(&SVector::zeros(), &bounds, None).unwrap();
        assert_eq!(
            sol.certificate.status,
            Status::PrimalInfeasible,
            "δ = {delta}"
        );
        // Feasible again once the box allows x₁ = 1/δ.
        let wide = Bounds::new(
            SVector::repeat(-1e9),
            SVector::repeat(1e9),
            bounds.row_lower,
            bounds.row_upper,
        );
        let sol = active.solve(&SVector::zeros(), &wide, None).unwrap();
        assert_eq!(
            sol.certificate.status,
            Status::Optimal,
            "δ = {delta} (wide)"
        );
    }
}

#[test]
fn admm_certifies_an_infeasibility_at_every_scale_of_the_data() {
    // x₀ ≥ (0.5 + gap) s, x₁ ≥ 0.5 s and x₀ + x₁ ≤ s: infeasible by gap · s. The
    // certificate's tolerance scales with ‖δy‖∞, which scales with the data, so the same
    // verdict comes at s = 1e-3, 1 and 1e3 (at s = 1e-3 only while gap · s stays above
    // ADMM's absolute tolerance: below it the problem is feasible to that tolerance).
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 1, 2>::from_row_slice(&[1.0, 1.0]);
    for gap in [1e-1, 1e-2, 1e-3, 1e-5] {
        for s in [1e-3, 1.0, 1e3] {
            if s * gap < 1e-5 {
                continue;
            }
            let bounds = Bounds::new(
                SVector::from([(0.5 + gap) * s, 0.5 * s]),
                SVector::repeat(10.0 * s),
                SVector::from([-10.0 * s]),
                SVector::from([s]),
            );
            let mut admm = AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap();
            let sol = admm.solve(&SVector::zeros(), &bounds, None).unwrap();
            assert_eq!(
                sol.certificate.status,
                Status::PrimalInfeasible,
                "gap {gap}, scale {s}"
            );
        }
    }
}

#[test]
fn a_zero_row_leaves_the_violation_scale_of_small_data_alone() {
    // Every bound below one in magnitude: the violation test is relative to the largest,
    // s = 1e-3, with rows measured as |b| / ‖A_j‖. A zero row has no norm to divide by; it
    // is measured as if ‖A_j‖ = 1, so its bound 1e-3 keeps s = 1e-3. Then x₀ off its upper
    // bound 1e-3 by half the primal tolerance τ is a violation (> τ (s + 1e-3)), and the
    // answer lies on the bound. (A zero row read as of infinite size would make s = 1,
    // and the same excess would pass as within τ (1 + 1e-3).)
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 2, 2>::from_row_slice(&[0.0, 0.0, 0.0, 1.0]);
    let tol = ActiveSetSettings::<f64>::default().primal_tolerance;
    let bounds = boxed::<2, 2>(1e-3, 1e-3);
    let c0 = 1e-3 + 0.5 * tol;
    let f = SVector::<f64, 2>::from([-c0, 0.0]);
    let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = solver.solve(&f, &bounds, None).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.certificate.working_set.bounds[0], Activity::Upper);
    assert_eq!(sol.x[0], 1e-3);
}

#[test]
fn a_nearly_parallel_row_out_of_reach_is_the_infeasibility_itself() {
    // As above with δ ≤ 1e-10: meeting the second row needs a move of about 1/δ, longer
    // than (1 + ‖x‖∞)/√ε ≈ 7e7, so the guard takes it as the infeasibility without adding
    // it: the verdict comes with only the first row active.
    let h = SMatrix::<f64, 2, 2>::identity();
    for delta in [1e-10, 1e-11, 1e-12, 1e-13] {
        let (a, bounds) = contradicting_rows(delta);
        let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
        let c = active
            .solve(&SVector::zeros(), &bounds, None)
            .unwrap()
            .certificate;
        assert_eq!(c.status, Status::PrimalInfeasible, "δ = {delta}");
        assert_eq!(
            c.working_set.rows,
            [Activity::Inactive, Activity::Lower],
            "δ = {delta}"
        );
    }
}
