//! In-place rebuild: `reinit` against `new`, rejected data and failed factorizations.

use super::*;

// ---------------------------------------------------------------- in-place rebuild

/// Bit patterns of a solution, to compare answers exactly.
fn solution_bits(
    solver: &mut FallbackSolver<f64, 3, 2>,
    f: &SVector<f64, 3>,
    bounds: &Bounds<f64, 3, 2>,
) -> Result<Vec<u64>, QpError> {
    let sol = solver.solve(f, bounds, None)?;
    let mut bits: Vec<u64> = sol.x.iter().map(|v| v.to_bits()).collect();
    bits.extend(sol.bound_duals.iter().map(|v| v.to_bits()));
    bits.extend(sol.row_duals.iter().map(|v| v.to_bits()));
    bits.push(sol.certificate.objective.to_bits());
    Ok(bits)
}

#[test]
fn reinit_rebuilds_exactly_what_new_builds() {
    let (h, a, f, bounds) = small_problem();
    let mut fresh = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let expected = solution_bits(&mut fresh, &f, &bounds).unwrap();

    // From the placeholder.
    let mut solver = FallbackSolver::<f64, 3, 2>::unfactorized(FallbackSettings::default());
    assert_eq!(
        solution_bits(&mut solver, &f, &bounds),
        Err(QpError::NotFactorized)
    );
    solver.reinit(&h, &a, FallbackSettings::default()).unwrap();
    assert_eq!(solution_bits(&mut solver, &f, &bounds).unwrap(), expected);

    // From a solver built for other data (and warm-start state left from a solve).
    let other_h = H3::new(9.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 5.0);
    let other_a = A2::new(0.0, 1.0, 0.0, 2.0, 0.0, 1.0);
    let mut reused = FallbackSolver::new(&other_h, &other_a, FallbackSettings::default()).unwrap();
    reused.solve(&f, &bounds, None).unwrap();
    reused.reinit(&h, &a, FallbackSettings::default()).unwrap();
    assert_eq!(solution_bits(&mut reused, &f, &bounds).unwrap(), expected);
}

#[test]
fn reinit_with_rejected_data_keeps_the_previous_problem() {
    let (h, a, f, bounds) = small_problem();
    let mut solver = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let expected = solution_bits(&mut solver, &f, &bounds).unwrap();
    let mut asymmetric = h;
    asymmetric[(0, 1)] += 1.0;
    let mut non_finite = a;
    non_finite[(0, 0)] = f64::NAN;
    let bad_settings = FallbackSettings {
        admm: AdmmSettings {
            alpha: 3.0,
            ..AdmmSettings::default()
        },
        ..FallbackSettings::default()
    };
    assert_eq!(
        solver.reinit(&asymmetric, &a, FallbackSettings::default()),
        Err(QpError::HessianNotSymmetric)
    );
    assert_eq!(
        solver.reinit(&h, &non_finite, FallbackSettings::default()),
        Err(QpError::NonFiniteConstraintMatrix)
    );
    assert_eq!(
        solver.reinit(&h, &a, bad_settings),
        Err(QpError::InvalidSettings(QpSetting::Alpha))
    );
    assert_eq!(solution_bits(&mut solver, &f, &bounds).unwrap(), expected);
}

#[test]
fn reinit_with_a_failed_factorization_leaves_no_problem_until_the_next_success() {
    let (h, a, f, bounds) = small_problem();
    let mut solver = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let expected = solution_bits(&mut solver, &f, &bounds).unwrap();
    let indefinite = H3::new(1.0, 0.0, 0.0, 0.0, -1.0, 0.0, 0.0, 0.0, 1.0);
    assert_eq!(
        solver.reinit(&indefinite, &a, FallbackSettings::default()),
        Err(QpError::HessianNotPositiveDefinite)
    );
    assert_eq!(
        solution_bits(&mut solver, &f, &bounds),
        Err(QpError::NotFactorized)
    );
    solver.reinit(&h, &a, FallbackSettings::default()).unwrap();
    assert_eq!(solution_bits(&mut solver, &f, &bounds).unwrap(), expected);
}

#[test]
fn reinit_from_fn_equals_reinit_from_matrices() {
    let (h, a, f, bounds) = small_problem();
    let mut from_matrices = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let mut from_fn = FallbackSolver::<f64, 3, 2>::unfactorized(FallbackSettings::default());
    from_fn
        .reinit_from_fn(
            |r, c| h[(r, c)],
            |r, c| a[(r, c)],
            FallbackSettings::default(),
        )
        .unwrap();
    assert_eq!(
        solution_bits(&mut from_fn, &f, &bounds).unwrap(),
        solution_bits(&mut from_matrices, &f, &bounds).unwrap()
    );
}
