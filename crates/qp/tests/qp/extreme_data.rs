//! The bound convention (`±BOUND_INFINITY` and beyond is a free side, an unreachable side
//! is infeasible), overflow-safe violation tests, and huge linear costs.

use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, AdmmSettings, AdmmSolver, BOUND_INFINITY, Bounds,
    FallbackSettings, FallbackSolver, QpSolver, Solution, Status,
};
use nalgebra::{RealField, SMatrix, SVector};

type H3<T> = SMatrix<T, 3, 3>;
type A2<T> = SMatrix<T, 2, 3>;

fn data<T: RealField + Copy>() -> (H3<T>, A2<T>, SVector<T, 3>) {
    let c = |v: f64| -> T { nalgebra::convert(v) };
    let h = H3::<f64>::new(4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0).map(c);
    let a = A2::<f64>::new(1.0, 1.0, 1.0, 1.0, -1.0, 0.0).map(c);
    let f = SVector::<f64, 3>::new(-8.0, -6.0, -4.0).map(c);
    (h, a, f)
}

/// Lower bounds −1 on x, an upper row bound 1.5 on x₀ + x₁ + x₂ (active at the optimum),
/// every other side at `free`.
fn bounds<T: RealField + Copy>(free: T) -> Bounds<T, 3, 2> {
    let c = |v: f64| -> T { nalgebra::convert(v) };
    Bounds::new(
        SVector::repeat(c(-1.0)),
        SVector::repeat(free),
        SVector::from([-free, -free]),
        SVector::from([c(1.5), free]),
    )
}

fn solve_all<T: RealField + Copy>(
    h: &H3<T>,
    a: &A2<T>,
    f: &SVector<T, 3>,
    b: &Bounds<T, 3, 2>,
) -> [Solution<T, 3, 2>; 3] {
    let mut active = ActiveSetSolver::new(h, a, ActiveSetSettings::default()).unwrap();
    let mut admm = AdmmSolver::new(h, a, AdmmSettings::default()).unwrap();
    let mut fallback = FallbackSolver::new(h, a, FallbackSettings::default()).unwrap();
    [
        *active.solve(f, b, None).unwrap(),
        *admm.solve(f, b, None).unwrap(),
        *fallback.solve(f, b, None).unwrap(),
    ]
}

fn free_sides_match_moderate_bounds<T: RealField + Copy>(frees: &[f64], max: T, tol: f64) {
    let (h, a, f) = data::<T>();
    let reference = solve_all(&h, &a, &f, &bounds(nalgebra::convert(1e3)));
    let mut sides: Vec<T> = frees.iter().map(|v| nalgebra::convert(*v)).collect();
    sides.push(max);
    for free in sides {
        let answers = solve_all(&h, &a, &f, &bounds(free));
        for (sol, want) in answers.iter().zip(reference.iter()) {
            assert_eq!(sol.certificate.status, Status::Optimal, "free side {free}");
            assert_eq!(want.certificate.status, Status::Optimal);
            let gap = (sol.x - want.x).amax();
            assert!(
                gap <= nalgebra::convert(tol),
                "free side {free}: {} vs {}",
                sol.x,
                want.x
            );
            assert!(sol.certificate.residuals.primal <= nalgebra::convert(tol));
        }
    }
}

#[test]
fn free_sides_by_convention_give_the_answer_of_moderate_bounds_f64() {
    free_sides_match_moderate_bounds::<f64>(&[BOUND_INFINITY, 1e100], f64::MAX, 1e-5);
}

#[test]
fn free_sides_by_convention_give_the_answer_of_moderate_bounds_f32() {
    free_sides_match_moderate_bounds::<f32>(&[BOUND_INFINITY, 1e35], f32::MAX, 2e-2);
}

#[test]
fn a_side_beyond_the_range_is_infeasible() {
    let (h, a, f) = data::<f64>();
    let base = bounds(BOUND_INFINITY);
    let mut cases = [base; 4];
    cases[0].lower[0] = BOUND_INFINITY;
    cases[1].upper[1] = -f64::MAX;
    cases[2].row_lower[1] = f64::MAX;
    cases[3].row_upper[0] = -BOUND_INFINITY;
    for (n, b) in cases.iter().enumerate() {
        assert!(!b.is_consistent(), "case {n}");
        for sol in solve_all(&h, &a, &f, b) {
            assert_eq!(sol.certificate.status, Status::PrimalInfeasible, "case {n}");
        }
    }
    // Just inside the range the side is an ordinary (if absurd) bound.
    let mut b = base;
    b.lower[0] = 0.99 * BOUND_INFINITY;
    assert!(b.is_consistent());
}

#[test]
fn a_row_bound_that_overflows_when_scaled_is_still_checked() {
    // ‖A₀‖ = 1e-290 and l_A,0 = 1e20 < BOUND_INFINITY: the scaled bound 1e310 overflows,
    // and A₀ x ≥ 1e20 needs x₀ ≥ 1e310, beyond f64. It must not be called optimal.
    let (h, _, f) = data::<f64>();
    let a = A2::<f64>::new(1e-290, 0.0, 0.0, 1.0, -1.0, 0.0);
    let mut b = bounds(BOUND_INFINITY);
    b.row_lower[0] = 1e20;
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = active.solve(&f, &b, None).unwrap();
    assert_ne!(
        sol.certificate.status,
        Status::Optimal,
        "{:?}",
        sol.certificate
    );
    let mut fallback = FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap();
    let sol = fallback.solve(&f, &b, None).unwrap();
    assert_ne!(
        sol.certificate.status,
        Status::Optimal,
        "{:?}",
        sol.certificate
    );
}

#[test]
fn a_violation_at_a_large_finite_row_bound_is_found() {
    // A₀ x ≥ 1e25 with ‖A₀‖ = 1e-5 (scaled bound 1e30): met at x₀ = 1e30, still in range,
    // so the answer puts x₀ there; the unscaled test must see the violation at x₀ ≈ 2.
    let (h, _, f) = data::<f64>();
    let a = A2::<f64>::new(1e-5, 0.0, 0.0, 1.0, -1.0, 0.0);
    let mut b = bounds(BOUND_INFINITY);
    b.row_lower[0] = 1e25;
    b.row_upper[0] = BOUND_INFINITY;
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = active.solve(&f, &b, None).unwrap();
    let c = &sol.certificate;
    assert_eq!(c.status, Status::Optimal, "{c:?}");
    assert!((sol.x[0] - 1e30).abs() <= 1e-9 * 1e30, "{}", sol.x);
    assert!(c.residuals.primal <= 1e-9 * 1e25, "{c:?}");
}

#[test]
fn huge_linear_costs_against_unit_bounds_are_certified() {
    // x pinned to the box by costs of ±1e30: the multipliers are ±1e30 and the answer is
    // exact; the certificate is judged relative to |f|.
    let h = H3::<f64>::new(4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0);
    let a = A2::<f64>::new(1.0, 1.0, 1.0, 1.0, -1.0, 0.0);
    let b = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::repeat(-BOUND_INFINITY),
        SVector::repeat(BOUND_INFINITY),
    );
    let f = SVector::<f64, 3>::new(-1e30, 1e30, 1.0);
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = active.solve(&f, &b, None).unwrap();
    let c = &sol.certificate;
    assert_eq!(c.status, Status::Optimal, "{c:?}");
    assert!(
        (sol.x[0] - 1.0).abs() < 1e-12 && (sol.x[1] + 1.0).abs() < 1e-12,
        "{}",
        sol.x
    );
    // x₂ minimizes 2 x₂² / 2 + (0.5 · x₁ + 1) x₂ with x₁ = −1: x₂ = −0.25.
    assert!((sol.x[2] + 0.25).abs() < 1e-12, "{}", sol.x);
    assert!(c.residuals.stationarity <= 1e-12 * 1e30, "{c:?}");
}
