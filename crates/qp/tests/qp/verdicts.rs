//! Verdicts on data where rounding used to decide them: costs huge against the bounds, a
//! full working set under the dual-gain rule, nearly parallel rows, and bounds far below
//! one in `f32`. Every case is seeded.

use crate::common::{Class, RandomQp, random_qp, with_large_stack};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, Bounds, FallbackSettings, FallbackSolver, QpSolver,
    Selection, Solution, Status,
};
use nalgebra::{RealField, SMatrix, SVector};

const RULES: [Selection; 3] = [
    Selection::LargestViolation,
    Selection::LargestDistance,
    Selection::LargestDualGain,
];

fn cast<T: RealField + Copy, const R: usize, const C: usize>(
    m: &SMatrix<f64, R, C>,
) -> SMatrix<T, R, C> {
    m.map(|v| nalgebra::convert(v))
}

fn cast_bounds<T: RealField + Copy, const N: usize, const M: usize>(
    b: &Bounds<f64, N, M>,
) -> Bounds<T, N, M> {
    Bounds::new(
        cast(&b.lower),
        cast(&b.upper),
        cast(&b.row_lower),
        cast(&b.row_upper),
    )
}

fn solve<T: RealField + Copy, const N: usize, const M: usize>(
    h: &SMatrix<T, N, N>,
    a: &SMatrix<T, M, N>,
    f: &SVector<T, N>,
    b: &Bounds<T, N, M>,
    selection: Selection,
) -> Solution<T, N, M> {
    let settings = ActiveSetSettings {
        selection,
        ..ActiveSetSettings::default()
    };
    let mut solver = Box::new(ActiveSetSolver::new(h, a, settings).unwrap());
    *solver.solve(f, b, None).unwrap()
}

/// Largest violation of the bounds at `x`, in f64.
fn violation<const N: usize, const M: usize>(qp: &RandomQp<N, M>, x: &SVector<f64, N>) -> f64 {
    let ax = qp.a * x;
    let mut v = 0.0f64;
    for i in 0..N {
        v = v
            .max(qp.bounds.lower[i] - x[i])
            .max(x[i] - qp.bounds.upper[i]);
    }
    for j in 0..M {
        v = v
            .max(qp.bounds.row_lower[j] - ax[j])
            .max(ax[j] - qp.bounds.row_upper[j]);
    }
    v
}

/// Feasible MPC-like problems (rate-limited and three-axis blocks, feasible by
/// construction) with `f` scaled by `10^k`: no rule calls them infeasible, in `T`.
fn no_false_infeasibility<T: RealField + Copy>(exponents: &[i32]) {
    let mut failures = Vec::new();
    for class in [Class::RateLimited, Class::Blocks] {
        for seed in 0..4u64 {
            let qp = random_qp::<60, 60>(seed, class);
            let (h, a, b) = (
                cast::<T, 60, 60>(&qp.h),
                cast(&qp.a),
                cast_bounds(&qp.bounds),
            );
            for &k in exponents {
                let f = cast(&(qp.f * 10f64.powi(k)));
                for rule in RULES {
                    let sol = solve(&h, &a, &f, &b, rule);
                    if sol.certificate.status == Status::PrimalInfeasible {
                        failures.push(format!("{class:?} seed {seed} |f| 1e{k} {rule:?}"));
                    }
                }
                // The composed solver with the MPC's settings, too.
                let mut fallback =
                    Box::new(FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap());
                let sol = fallback.solve(&f, &b, None).unwrap();
                if sol.certificate.status == Status::PrimalInfeasible {
                    failures.push(format!("{class:?} seed {seed} |f| 1e{k} composed"));
                }
            }
        }
    }
    assert!(failures.is_empty(), "false infeasibility: {failures:#?}");
}

const SWEEP: [i32; 13] = [6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18];

#[test]
fn huge_costs_never_fake_an_infeasibility_f64() {
    with_large_stack(|| {
        no_false_infeasibility::<f64>(&SWEEP);
    });
}

#[test]
fn huge_costs_never_fake_an_infeasibility_f32() {
    with_large_stack(|| {
        no_false_infeasibility::<f32>(&SWEEP);
    });
}

/// Two equality rows `a₁ᵀx = b₁`, `a₂ᵀx = b₂` at an angle `θ`, met at a known point.
fn parallel_rows<T: RealField + Copy>(angle: f64) -> RandomQp<3, 2> {
    let h = SMatrix::<f64, 3, 3>::new(2.0, 0.3, 0.0, 0.3, 1.0, 0.1, 0.0, 0.1, 1.5);
    let a = SMatrix::<f64, 2, 3>::new(1.0, 0.0, 0.0, angle.cos(), angle.sin(), 0.0);
    // The point, in T, so that the bounds are consistent in T.
    let xs = SVector::<T, 3>::new(
        nalgebra::convert(0.5),
        nalgebra::convert(0.7),
        nalgebra::convert(-0.2),
    );
    let ax: SVector<f64, 2> = (cast::<T, 2, 3>(&a) * xs).map(|v| nalgebra::try_convert(v).unwrap());
    RandomQp {
        h,
        a,
        f: SVector::<f64, 3>::new(1.0, -2.0, 0.5),
        bounds: Bounds::new(SVector::repeat(-10.0), SVector::repeat(10.0), ax, ax),
    }
}

fn nearly_parallel_rows_are_feasible<T: RealField + Copy>(angles: &[f64], tol: f64) {
    let mut failures = Vec::new();
    for &angle in angles {
        let qp = parallel_rows::<T>(angle);
        let (h, a, b) = (cast::<T, 3, 3>(&qp.h), cast(&qp.a), cast_bounds(&qp.bounds));
        let f = cast(&qp.f);
        for rule in RULES {
            let sol = solve(&h, &a, &f, &b, rule);
            let x: SVector<f64, 3> = sol.x.map(|v| nalgebra::try_convert(v).unwrap());
            let v = violation(&qp, &x);
            if sol.certificate.status != Status::Optimal || v > tol {
                failures.push(format!(
                    "angle {angle:e} {rule:?}: {:?}, violation {v:e}",
                    sol.certificate.status
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

#[test]
fn nearly_parallel_equality_rows_are_feasible_f64() {
    with_large_stack(|| {
        let angles: Vec<f64> = (0..=24)
            .map(|i| 2e-11 * 30f64.powf(f64::from(i) / 24.0))
            .collect();
        nearly_parallel_rows_are_feasible::<f64>(&angles, 1e-9);
    });
}

#[test]
fn nearly_parallel_equality_rows_are_feasible_f32() {
    with_large_stack(|| {
        let angles: Vec<f64> = (0..=24)
            .map(|i| 2e-5 * 30f64.powf(f64::from(i) / 24.0))
            .collect();
        nearly_parallel_rows_are_feasible::<f32>(&angles, 1e-4);
    });
}

/// MPC-like problems (rate-limited, 20 variables) with bounds and cost scaled by `s`, in
/// f32: an answer called optimal violates no bound by more than a thousandth of `s`.
#[test]
fn f32_bounds_far_below_one_are_met_relative_to_their_size() {
    with_large_stack(|| {
        let mut failures = Vec::new();
        for &s in &[1e-3, 1e-5, 4e-6, 2e-6, 1e-7] {
            for seed in 0..6u64 {
                let mut qp = random_qp::<20, 20>(seed, Class::RateLimited);
                qp.f *= s;
                let b = &mut qp.bounds;
                (b.lower, b.upper) = (b.lower * s, b.upper * s);
                (b.row_lower, b.row_upper) = (b.row_lower * s, b.row_upper * s);
                // The scaled data as f32 sees it, so the check is not blurred by the cast.
                let h = cast::<f32, 20, 20>(&qp.h);
                let a = cast::<f32, 20, 20>(&qp.a);
                let f = cast::<f32, 20, 1>(&qp.f);
                let b32 = cast_bounds::<f32, 20, 20>(&qp.bounds);
                qp.bounds = cast_bounds::<f64, 20, 20>(&Bounds::new(
                    b32.lower.map(f64::from),
                    b32.upper.map(f64::from),
                    b32.row_lower.map(f64::from),
                    b32.row_upper.map(f64::from),
                ));
                qp.a = a.map(f64::from);
                let mut answers: Vec<(String, Solution<f32, 20, 20>)> = RULES
                    .iter()
                    .map(|&rule| (format!("{rule:?}"), solve(&h, &a, &f, &b32, rule)))
                    .collect();
                let mut fallback =
                    Box::new(FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap());
                answers.push(("composed".into(), *fallback.solve(&f, &b32, None).unwrap()));
                for (name, sol) in answers {
                    let v = violation(&qp, &sol.x.map(f64::from));
                    if sol.certificate.status == Status::Optimal && v > 1e-3 * s {
                        failures.push(format!("s {s:e} seed {seed} {name}: violation {v:e}"));
                    }
                }
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    });
}

/// Random dense QPs (20 variables, 40 rows) with a cost that drives the working set full:
/// the dual-gain rule, which then has only rounding to go by, selects as the violation
/// rule does and needs no more than a quarter more iterations than it (it needed about
/// twice as many).
#[test]
fn the_dual_gain_rule_holds_at_a_full_working_set() {
    with_large_stack(|| {
        let mut failures = Vec::new();
        for seed in 0..4u64 {
            let mut qp = random_qp::<20, 40>(seed, Class::Dense);
            qp.f *= 200.0;
            let gain = solve(&qp.h, &qp.a, &qp.f, &qp.bounds, Selection::LargestDualGain);
            let viol = solve(&qp.h, &qp.a, &qp.f, &qp.bounds, Selection::LargestViolation);
            assert_eq!(gain.certificate.status, Status::Optimal, "seed {seed}");
            assert_eq!(viol.certificate.status, Status::Optimal, "seed {seed}");
            let (g, v) = (gain.certificate.iterations, viol.certificate.iterations);
            println!("seed {seed}: dual gain {g}, violation {v} iterations");
            if 4 * g > 5 * v {
                failures.push(format!("seed {seed}: dual gain {g}, violation {v}"));
            }
        }
        assert!(failures.is_empty(), "{failures:#?}");
    });
}

/// Solves `min ½‖x‖² − cᵀx` (unconstrained optimum `x = c`) under every rule.
fn accepted_sides<const M: usize>(
    a: &SMatrix<f64, M, 2>,
    bounds: &Bounds<f64, 2, M>,
    c: SVector<f64, 2>,
) -> Vec<Solution<f64, 2, M>> {
    let h = SMatrix::<f64, 2, 2>::identity();
    RULES
        .iter()
        .map(|&selection| {
            let settings = ActiveSetSettings {
                selection,
                ..ActiveSetSettings::default()
            };
            let mut solver = ActiveSetSolver::new(&h, a, settings).unwrap();
            *solver.solve(&(-c), bounds, None).unwrap()
        })
        .collect()
}

#[test]
fn a_violation_counts_against_the_tolerance_scaled_by_the_bound() {
    // A side at b = 1e6 or 1 with s = 1 (bounds of order one and more): a violation counts
    // above τ (1 + |b|) for a bound and above τ (‖A_j‖ + |b|) for a row (τ the primal
    // tolerance, rows measured unscaled). Three quarters of the threshold are accepted: the
    // answer is the unconstrained optimum, nothing active. Twice (a bound) or 1.5 times (a
    // row) the threshold is not: the side becomes active and the answer lies on it.
    let tol = ActiveSetSettings::<f64>::default().primal_tolerance;
    // Row 3 x₀ ≤ 3b, ‖A_j‖ = 3. At b = 1 the two terms of each threshold are comparable
    // (s against |b|, s ‖A_j‖ against |b|), so a threshold that dropped or multiplied one
    // of them would show.
    let a = SMatrix::<f64, 1, 2>::from_row_slice(&[3.0, 0.0]);
    for bound in [1e6, 1.0] {
        let bound_threshold = tol * (1.0 + bound);
        let row_threshold = tol * (3.0 + 3.0 * bound);
        let free = Bounds::new(
            SVector::repeat(-1e7),
            SVector::repeat(1e7),
            SVector::from([-1e8]),
            SVector::from([1e8]),
        );
        let mut on_bound = free;
        on_bound.upper[0] = bound;
        let mut on_row = free;
        on_row.row_upper[0] = 3.0 * bound;
        for (bounds, excess, counts, label) in [
            (on_bound, 0.75 * bound_threshold, false, "bound, 0.75 τ"),
            (on_bound, 2.0 * bound_threshold, true, "bound, 2 τ"),
            (on_row, 0.75 * row_threshold, false, "row, 0.75 τ"),
            (on_row, 1.5 * row_threshold, true, "row, 1.5 τ"),
        ] {
            // x₀ = c₀ is off the side by `excess` (3 excess for the row's 3 x₀).
            let row = label.starts_with("row");
            let c0 = bound + if row { excess / 3.0 } else { excess };
            let c = SVector::from([c0, 0.3]);
            for (rule, sol) in RULES.iter().zip(accepted_sides(&a, &bounds, c)) {
                assert!(sol.is_optimal(), "{label}, {rule:?}");
                let active = sol.certificate.working_set.len();
                if counts {
                    assert_eq!(active, 1, "{label}, {rule:?}");
                    assert!(
                        (sol.x[0] - bound).abs() <= 1e-9,
                        "{label}, {rule:?}: {}",
                        sol.x
                    );
                } else {
                    assert_eq!(active, 0, "{label}, {rule:?}");
                    assert_eq!(sol.x[0], c0, "{label}, {rule:?}");
                }
                assert!((sol.x[1] - 0.3).abs() < 1e-15, "{label}, {rule:?}");
            }
        }
    }
}

#[test]
fn a_contradiction_within_rounding_is_not_called_infeasible() {
    // x fixed at (s, s) by its box and a row x₀ + x₁ ≥ 2s + e: infeasible by e. A
    // contradiction of the size of the violation tolerance (e = 2τs) is rounding as far
    // as the guard can tell: the active set does not call it infeasible (with every
    // bound active there is no slot to set the row aside in, so it reports a numerical
    // error, and the composed solver's ADMM answers at the box). From 2.5 times that on,
    // it is infeasible. τ is the primal tolerance; s = 1 and 1e6.
    let tol = ActiveSetSettings::<f64>::default().primal_tolerance;
    let h = SMatrix::<f64, 2, 2>::identity();
    let a = SMatrix::<f64, 1, 2>::from_row_slice(&[1.0, 1.0]);
    let f = SVector::<f64, 2>::from([-1.0, -2.0]);
    for s in [1.0, 1e6] {
        let at = |k: f64| {
            Bounds::new(
                SVector::repeat(s),
                SVector::repeat(s),
                SVector::from([2.0 * s + k * 2.0 * tol * s]),
                SVector::from([10.0 * s]),
            )
        };
        for rule in RULES {
            let settings = ActiveSetSettings {
                selection: rule,
                ..ActiveSetSettings::default()
            };
            let mut solver = ActiveSetSolver::new(&h, &a, settings).unwrap();
            let within = *solver.solve(&f, &at(0.5), None).unwrap();
            assert!(within.is_optimal(), "s {s}, {rule:?}");
            // At s = 1 the normal's own size (s ‖n‖ = √2) counts against a bound of 2, so
            // the guard's scale is relatively larger and 2.4 times is still rounding.
            let edge = if s == 1.0 { 2.4 } else { 2.0 };
            for k in [2.0, edge] {
                let rounding = *solver.solve(&f, &at(k), None).unwrap();
                assert_eq!(
                    rounding.certificate.status,
                    Status::NumericalError,
                    "s {s}, k {k}, {rule:?}"
                );
            }
            for k in [2.5, 4.0, 100.0] {
                let sol = solver.solve(&f, &at(k), None).unwrap();
                assert_eq!(
                    sol.certificate.status,
                    Status::PrimalInfeasible,
                    "s {s}, k {k}, {rule:?}"
                );
            }
            let fallback = FallbackSettings {
                active_set: settings,
                ..FallbackSettings::default()
            };
            let mut composed = FallbackSolver::new(&h, &a, fallback).unwrap();
            let sol = composed.solve(&f, &at(2.0), None).unwrap();
            assert!(
                (sol.x - SVector::repeat(s)).amax() <= 1e-9 * s,
                "s {s}: {}",
                sol.x
            );
        }
    }
}

#[test]
fn equal_violations_go_to_the_first_constraint() {
    // x* = (2, 2) violates x₀ ≤ 1 and x₁ ≤ 1 by the same amount. With this coupling,
    // meeting x₀ = 1 moves x₁ to 0.5, inside its bound: the optimum has only x₀ active.
    // Taking x₀ first (the lower index) reaches it in one iteration; taking x₁ first would
    // add x₁, then x₀, then drop x₁. The same for two rows (A = I, the box loose), and
    // under the dual-gain rule, where x₀'s gain is the larger one.
    let h = SMatrix::<f64, 2, 2>::new(4.0, -1.5, -1.5, 1.0);
    let f = -(h * SVector::<f64, 2>::new(2.0, 2.0));
    let a = SMatrix::<f64, 2, 2>::identity();
    let expected = SVector::<f64, 2>::new(1.0, 0.5);
    let as_bounds = Bounds::new(
        SVector::repeat(-10.0),
        SVector::repeat(1.0),
        SVector::repeat(-100.0),
        SVector::repeat(100.0),
    );
    let as_rows = Bounds::new(
        SVector::repeat(-10.0),
        SVector::repeat(10.0),
        SVector::repeat(-100.0),
        SVector::repeat(1.0),
    );
    for selection in RULES {
        let settings = ActiveSetSettings {
            selection,
            ..ActiveSetSettings::default()
        };
        let mut solver = ActiveSetSolver::new(&h, &a, settings).unwrap();
        for (bounds, first_row) in [(&as_bounds, false), (&as_rows, true)] {
            let sol = *solver.solve(&f, bounds, None).unwrap();
            let c = &sol.certificate;
            assert_eq!(c.status, Status::Optimal, "{selection:?}");
            assert!(
                (sol.x - expected).amax() < 1e-12,
                "{selection:?}: {}",
                sol.x
            );
            assert_eq!(c.iterations, 1, "{selection:?}, rows {first_row}");
            let set = if first_row {
                &c.working_set.rows
            } else {
                &c.working_set.bounds
            };
            assert_eq!(set[0], kestrel_qp::Activity::Upper, "{selection:?}");
            assert_eq!(c.working_set.len(), 1, "{selection:?}");
        }
    }
}
