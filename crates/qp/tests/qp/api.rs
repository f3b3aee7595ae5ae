//! Rejected inputs (one test each, in `api/rejected.rs`), warm starts, the fallback path,
//! bounded outcomes, the documented sizes, and the in-place rebuild (`api/reinit.rs`).

mod reinit;
mod rejected;

use crate::common::{Class, random_qp};
use kestrel_qp::{
    ActiveSetSettings, ActiveSetSolver, Activity, AdmmSettings, AdmmSolver, Bounds,
    FallbackSettings, FallbackSolver, QpError, QpSetting, QpSolver, SolverKind, Status, WorkingSet,
};
use nalgebra::{SMatrix, SVector};
use proptest::prelude::*;

type H3 = SMatrix<f64, 3, 3>;
type A2 = SMatrix<f64, 2, 3>;

fn small_problem() -> (H3, A2, SVector<f64, 3>, Bounds<f64, 3, 2>) {
    let h = H3::new(4.0, 1.0, 0.0, 1.0, 3.0, 0.5, 0.0, 0.5, 2.0);
    let a = A2::new(1.0, 1.0, 1.0, 1.0, -1.0, 0.0);
    let f = SVector::<f64, 3>::new(-8.0, -6.0, -4.0);
    let bounds = Bounds::new(
        SVector::from([-1.0, -1.0, -1.0]),
        SVector::from([1.0, 1.0, 1.0]),
        SVector::from([-2.0, -0.5]),
        SVector::from([1.5, 0.5]),
    );
    (h, a, f, bounds)
}

fn all_constructors(h: &H3, a: &A2) -> [Result<(), QpError>; 3] {
    [
        ActiveSetSolver::new(h, a, ActiveSetSettings::default()).map(|_| ()),
        AdmmSolver::new(h, a, AdmmSettings::default()).map(|_| ()),
        FallbackSolver::new(h, a, FallbackSettings::default()).map(|_| ()),
    ]
}

fn solvers() -> (
    ActiveSetSolver<f64, 3, 2>,
    AdmmSolver<f64, 3, 2>,
    FallbackSolver<f64, 3, 2>,
) {
    let (h, a, _, _) = small_problem();
    (
        ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap(),
        AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap(),
        FallbackSolver::new(&h, &a, FallbackSettings::default()).unwrap(),
    )
}

// ---------------------------------------------------------------- outcomes

#[test]
fn small_problem_is_solved_by_all() {
    let (_, _, f, bounds) = small_problem();
    let (mut s1, mut s2, mut s3) = solvers();
    let x1 = s1.solve(&f, &bounds, None).unwrap().x;
    let x2 = s2.solve(&f, &bounds, None).unwrap().x;
    let sol3 = s3.solve(&f, &bounds, None).unwrap();
    assert_eq!(sol3.certificate.status, Status::Optimal);
    assert_eq!(sol3.certificate.solver, SolverKind::ActiveSet);
    assert_eq!(sol3.x, x1);
    assert!((x1 - x2).amax() < 1e-4, "{x1} {x2}");
    // The row sum x0 + x1 + x2 ≤ 1.5 binds.
    let c = s1.solution().certificate;
    assert_eq!(c.working_set.rows[0], Activity::Upper);
    assert!(s1.solution().row_duals[0] > 0.0);
}

#[test]
fn equality_bounds_fix_the_variables() {
    let (_, _, f, mut bounds) = small_problem();
    bounds.lower = SVector::from([0.25, -0.5, 0.1]);
    bounds.upper = bounds.lower;
    bounds.row_lower = SVector::from([-10.0, -10.0]);
    bounds.row_upper = SVector::from([10.0, 10.0]);
    let (mut s1, mut s2, _) = solvers();
    let sol = s1.solve(&f, &bounds, None).unwrap();
    assert_eq!(sol.certificate.status, Status::Optimal);
    assert!((sol.x - bounds.lower).amax() < 1e-14);
    assert_eq!(sol.certificate.working_set.len(), 3);
    assert!(sol.certificate.residuals.stationarity < 1e-12);
    let sol = s2.solve(&f, &bounds, None).unwrap();
    assert_eq!(sol.x, bounds.lower, "ADMM projects on the bounds");
}

#[test]
fn warm_start_takes_fewer_iterations_than_cold() {
    // A fixed 60-variable problem with many active constraints, then a 1 % perturbation of
    // f and of the bounds, as between two MPC ticks.
    let qp = random_qp::<60, 60>(7, Class::RateLimited);
    let mut solver =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let first = *solver.solve(&qp.f, &qp.bounds, None).unwrap();
    assert_eq!(first.certificate.status, Status::Optimal);
    let active = first.certificate.working_set.len();
    assert!(active >= 30, "{active} active");
    let mut f = qp.f * 1.01;
    f[0] += 0.05;
    let mut bounds = qp.bounds;
    bounds.upper *= 1.01;
    bounds.row_upper *= 1.01;
    let ws = first.certificate.working_set;

    let warm = *solver.solve(&f, &bounds, Some(&ws)).unwrap();
    let cold = *solver.solve(&f, &bounds, None).unwrap();
    // A fresh solver has no factors of `ws`: it loads them, then iterates.
    let mut fresh =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let loaded = *fresh.solve(&f, &bounds, Some(&ws)).unwrap();
    for s in [&warm, &cold, &loaded] {
        assert_eq!(s.certificate.status, Status::Optimal);
    }
    println!(
        "active {active}; iterations: cold {}, warm (factors reused) {}, warm (loaded) {}",
        cold.certificate.iterations, warm.certificate.iterations, loaded.certificate.iterations
    );
    assert!(warm.certificate.iterations < cold.certificate.iterations);
    assert!(loaded.certificate.iterations < cold.certificate.iterations);
    assert!((warm.x - cold.x).amax() < 1e-9);
    assert!((loaded.x - cold.x).amax() < 1e-9);
    assert!((warm.certificate.objective - cold.certificate.objective).abs() < 1e-9);
}

#[test]
fn warm_started_sequence_matches_cold_solves() {
    // A receding-horizon-like sequence on the MPC's block structure: f drifts every tick,
    // each solve is warm started from the previous working set.
    let qp = random_qp::<60, 60>(21, Class::Blocks);
    let mut warm_solver =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let mut cold_solver =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let mut ws: Option<WorkingSet<60, 60>> = None;
    let (mut warm_total, mut cold_total) = (0, 0);
    for tick in 0..20 {
        let mut f = qp.f;
        for (i, v) in f.iter_mut().enumerate() {
            *v += 0.3 * ((tick as f64) * 0.2 + i as f64 * 0.1).sin();
        }
        let warm = *warm_solver.solve(&f, &qp.bounds, ws.as_ref()).unwrap();
        let cold = *cold_solver.solve(&f, &qp.bounds, None).unwrap();
        assert_eq!(warm.certificate.status, Status::Optimal);
        assert_eq!(cold.certificate.status, Status::Optimal);
        assert!((warm.x - cold.x).amax() < 1e-9, "tick {tick}");
        assert!(warm.certificate.residuals.stationarity < 1e-9);
        warm_total += warm.certificate.iterations;
        cold_total += cold.certificate.iterations;
        ws = Some(warm.certificate.working_set);
    }
    println!("20 ticks: warm {warm_total} iterations, cold {cold_total}");
    assert!(
        warm_total * 2 < cold_total,
        "warm {warm_total}, cold {cold_total}"
    );
}

#[test]
fn a_nearby_working_set_edits_the_held_factors() {
    // The previous working set with three constraints taken out, as a controller may pass
    // it after its own edits; the solver drops them from the held factors instead of
    // rebuilding the factors of the whole set.
    let qp = random_qp::<60, 60>(33, Class::Blocks);
    let mut solver =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let ws = solver
        .solve(&qp.f, &qp.bounds, None)
        .unwrap()
        .certificate
        .working_set;
    let mut shifted = ws;
    let mut removed = 0;
    for i in (0..60).step_by(7) {
        if removed < 3 && shifted.rows[i] != Activity::Inactive {
            shifted.rows[i] = Activity::Inactive;
            removed += 1;
        } else if removed < 3 && shifted.bounds[i] != Activity::Inactive {
            shifted.bounds[i] = Activity::Inactive;
            removed += 1;
        }
    }
    assert_eq!(removed, 3);
    let f = qp.f * 1.02;
    let edited = *solver.solve(&f, &qp.bounds, Some(&shifted)).unwrap();
    let mut fresh =
        Box::new(ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap());
    let loaded = *fresh.solve(&f, &qp.bounds, Some(&shifted)).unwrap();
    let cold = *fresh.solve(&f, &qp.bounds, None).unwrap();
    for s in [&edited, &loaded, &cold] {
        assert_eq!(s.certificate.status, Status::Optimal);
        assert!((s.x - cold.x).amax() < 1e-9);
    }
    println!(
        "active {}: edited {}, loaded {}, cold {} iterations",
        ws.len(),
        edited.certificate.iterations,
        loaded.certificate.iterations,
        cold.certificate.iterations
    );
    assert!(edited.certificate.iterations < loaded.certificate.iterations);
}

#[test]
fn a_wrong_warm_start_still_reaches_the_optimum() {
    let qp = random_qp::<20, 20>(3, Class::Dense);
    let mut solver = ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap();
    let cold = *solver.solve(&qp.f, &qp.bounds, None).unwrap();
    for guess in [Activity::Lower, Activity::Upper] {
        let ws = WorkingSet {
            bounds: [guess; 20],
            rows: [guess; 20],
        };
        let sol = solver.solve(&qp.f, &qp.bounds, Some(&ws)).unwrap();
        assert_eq!(sol.certificate.status, Status::Optimal);
        assert!((sol.x - cold.x).amax() < 1e-9);
    }
}

#[test]
fn iteration_cap_hands_over_to_admm() {
    let qp = random_qp::<20, 20>(11, Class::Dense);
    let settings = FallbackSettings {
        active_set: ActiveSetSettings {
            max_iterations: 3,
            ..ActiveSetSettings::default()
        },
        ..FallbackSettings::default()
    };
    let mut solver = FallbackSolver::new(&qp.h, &qp.a, settings).unwrap();
    let sol = *solver.solve(&qp.f, &qp.bounds, None).unwrap();
    assert_eq!(solver.primary_outcome(), (Status::MaxIterations, 3));
    assert_eq!(sol.certificate.solver, SolverKind::Admm);
    assert_eq!(sol.certificate.status, Status::Optimal);
    for i in 0..20 {
        assert!(sol.x[i] >= qp.bounds.lower[i] && sol.x[i] <= qp.bounds.upper[i]);
    }
    let mut exact = ActiveSetSolver::new(&qp.h, &qp.a, ActiveSetSettings::default()).unwrap();
    let reference = exact
        .solve(&qp.f, &qp.bounds, None)
        .unwrap()
        .certificate
        .objective;
    let err = (sol.certificate.objective - reference).abs() / reference.abs().max(1.0);
    assert!(err < 1e-4, "{err:e}");
}

#[test]
fn active_set_cap_is_reported() {
    let qp = random_qp::<20, 20>(11, Class::Dense);
    let settings = ActiveSetSettings {
        max_iterations: 5,
        ..ActiveSetSettings::default()
    };
    let mut solver = ActiveSetSolver::new(&qp.h, &qp.a, settings).unwrap();
    let c = solver.solve(&qp.f, &qp.bounds, None).unwrap().certificate;
    assert_eq!(c.status, Status::MaxIterations);
    assert_eq!(c.iterations, 5);
}

#[test]
fn admm_answer_satisfies_the_box_even_when_capped() {
    let qp = random_qp::<20, 20>(5, Class::Dense);
    let settings = AdmmSettings {
        max_iterations: 7,
        ..AdmmSettings::default()
    };
    let mut solver = AdmmSolver::new(&qp.h, &qp.a, settings).unwrap();
    let sol = solver.solve(&qp.f, &qp.bounds, None).unwrap();
    assert_eq!(sol.certificate.status, Status::MaxIterations);
    assert_eq!(sol.certificate.iterations, 7);
    for i in 0..20 {
        assert!(sol.x[i] >= qp.bounds.lower[i] && sol.x[i] <= qp.bounds.upper[i]);
    }
}

#[test]
fn solvers_share_one_interface() {
    fn run<S: QpSolver<f64, 3, 2>>(s: &mut S) -> f64 {
        let (_, _, f, bounds) = small_problem();
        s.solve(&f, &bounds, None).unwrap().certificate.objective
    }
    let (mut s1, mut s2, mut s3) = solvers();
    let (o1, o2, o3) = (run(&mut s1), run(&mut s2), run(&mut s3));
    assert_eq!(o1, o3);
    assert!((o1 - o2).abs() < 1e-5);
}

#[test]
fn f32_solver_matches_f64() {
    let (h, a, f, bounds) = small_problem();
    let mut s64 = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let x64 = s64.solve(&f, &bounds, None).unwrap().x;
    let b32 = Bounds::new(
        bounds.lower.cast::<f32>(),
        bounds.upper.cast::<f32>(),
        bounds.row_lower.cast::<f32>(),
        bounds.row_upper.cast::<f32>(),
    );
    let mut s32 = FallbackSolver::new(
        &h.cast::<f32>(),
        &a.cast::<f32>(),
        FallbackSettings::default(),
    )
    .unwrap();
    let sol = s32.solve(&f.cast::<f32>(), &b32, None).unwrap();
    assert_eq!(sol.certificate.status, Status::Optimal);
    assert!((sol.x.cast::<f64>() - x64).amax() < 1e-5);
}

// ---------------------------------------------------------------- sizes

/// The sizes documented in the crate docs (64-bit host; `usize` fields are 4 bytes on
/// thumbv7em, so the target sizes are a few hundred bytes smaller).
#[test]
fn documented_sizes_for_60_variables_and_60_rows() {
    use core::mem::size_of;
    let sizes = [
        (
            "ActiveSetSolver<f32>",
            size_of::<ActiveSetSolver<f32, 60, 60>>(),
            81_048,
        ),
        (
            "ActiveSetSolver<f64>",
            size_of::<ActiveSetSolver<f64, 60, 60>>(),
            157_168,
        ),
        (
            "AdmmSolver<f32>",
            size_of::<AdmmSolver<f32, 60, 60>>(),
            49_424,
        ),
        (
            "AdmmSolver<f64>",
            size_of::<AdmmSolver<f64, 60, 60>>(),
            96_520,
        ),
        (
            "FallbackSolver<f32>",
            size_of::<FallbackSolver<f32, 60, 60>>(),
            97_688,
        ),
        (
            "FallbackSolver<f64>",
            size_of::<FallbackSolver<f64, 60, 60>>(),
            190_408,
        ),
        (
            "Solution<f64>",
            size_of::<kestrel_qp::Solution<f64, 60, 60>>(),
            1_608,
        ),
        ("WorkingSet", size_of::<WorkingSet<60, 60>>(), 120),
    ];
    for (name, actual, documented) in sizes {
        println!("size_of::<{name}, 60, 60> = {actual}");
        assert_eq!(actual, documented, "{name}");
    }
}

// ---------------------------------------------------------------- robustness

proptest! {
    #![proptest_config(kestrel_oracle::seeded::config(64))]

    /// Arbitrary finite data of wild magnitudes and arbitrary warm starts: no panic, the
    /// caps hold, and the outcome is one of the four statuses.
    #[test]
    fn wild_inputs_never_panic(
        seed in any::<u64>(),
        scale in prop::sample::select(vec![1e-150, 1e-8, 1.0, 1e8, 1e150]),
        flat in prop::bool::ANY,
        guess in prop::sample::select(vec![Activity::Inactive, Activity::Lower, Activity::Upper]),
    ) {
        let qp = random_qp::<5, 5>(seed, Class::Degenerate);
        let mut bounds = qp.bounds;
        bounds.lower *= scale;
        bounds.upper *= scale;
        if flat {
            bounds.row_lower = bounds.row_upper;
        }
        let f = qp.f * scale;
        let ws = WorkingSet { bounds: [guess; 5], rows: [guess; 5] };
        let mut s = FallbackSolver::new(&qp.h, &qp.a, FallbackSettings::default()).unwrap();
        let c = s.solve(&f, &bounds, Some(&ws)).unwrap().certificate;
        prop_assert!(c.iterations <= 4000);
        // The active set on `H` scaled too. Its Cholesky factor of `1e±150 H` under- or
        // overflows, which construction must reject as not positive definite; every other
        // scale builds.
        let built = ActiveSetSolver::new(&(qp.h * scale), &qp.a, ActiveSetSettings::default());
        let mut s = match built {
            Ok(s) => s,
            Err(e) => {
                prop_assert!(
                    scale == 1e-150 || scale == 1e150,
                    "scale {scale:e}: construction failed, {e:?}"
                );
                prop_assert_eq!(e, QpError::HessianNotPositiveDefinite, "scale {:e}", scale);
                return Ok(());
            }
        };
        {
            let c = s.solve(&f, &bounds, Some(&ws)).unwrap().certificate;
            prop_assert!(c.iterations <= 300);
            // A second solve from an edited copy of the returned set (the edit path).
            let mut edited = c.working_set;
            edited.bounds[(seed % 5) as usize] = guess;
            edited.rows[(seed / 5 % 5) as usize] = Activity::Inactive;
            let c2 = s.solve(&f, &bounds, Some(&edited)).unwrap().certificate;
            prop_assert!(c2.iterations <= 300);
            if c.status == Status::Optimal && c2.status == Status::Optimal {
                let tol = 1e-6 * c.objective.abs().max(1e-300);
                prop_assert!((c.objective - c2.objective).abs() <= tol, "{c:?} {c2:?}");
            }
        }
    }
}

/// Columns of a matrix as nalgebra prints them (`{:?}` lists column by column).
fn from_columns<const R: usize, const C: usize>(cols: [[f64; R]; C]) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|r, c| cols[c][r])
}

#[test]
fn near_antiparallel_rows_give_huge_duals_and_the_active_set_keeps_the_exact_optimum() {
    // From the `qp_fallback` fuzz target: rows 1 and 3 are nearly antiparallel, so
    // `0 ≤ A₁x` and `0 ≤ A₃x` leave a thin wedge and the optimum x = 0 has duals of order
    // 1e5. ADMM stops 1e-6 outside the wedge (within its tolerance), which lowers its
    // objective by up to ‖y‖₁ times that violation (0.06 here), so its objective is below
    // the true optimum; the active set's answer is the exact KKT point.
    let h = from_columns::<6, 6>([
        [
            1.3234475914876822,
            1.0,
            0.5390554665445945,
            1.0,
            1.0,
            0.7081254291599908,
        ],
        [
            1.0,
            2.323447591487682,
            1.5390554665445944,
            2.0,
            0.0,
            1.7003433279926756,
        ],
        [
            0.5390554665445945,
            1.5390554665445944,
            2.614028387499293,
            2.5390554665445944,
            -1.445349813076982,
            2.3661546812533,
        ],
        [
            1.0,
            2.0,
            2.5390554665445944,
            4.323447591487682,
            0.013122758831158876,
            3.6923781185626003,
        ],
        [
            1.0,
            0.0,
            -1.445349813076982,
            0.013122758831158876,
            5.271999332130598,
            -0.4230197920992904,
        ],
        [
            0.7081254291599908,
            1.7003433279926756,
            2.3661546812533,
            3.6923781185626003,
            -0.4230197920992904,
            3.884155790087269,
        ],
    ]);
    let a = from_columns::<4, 6>([
        [
            0.15672541390096906,
            -0.9921873807888915,
            0.1607843137254903,
            0.16041809719996958,
        ],
        [
            -0.9958190280003052,
            -1.0,
            0.1574273289082171,
            0.1607843137254903,
        ],
        [-0.9954833295185779, -1.0, -1.0, 0.1607843137254903],
        [-1.0, -1.0, -1.0, 0.1607843137254903],
        [-1.0, -1.0, 0.06666666666666665, 0.1607843137254903],
        [-1.0, -1.0, 0.06666666666666665, 0.1607843137254903],
    ]);
    let f = SVector::<f64, 6>::from_column_slice(&[
        16.07843137254903,
        -100.0,
        -100.0,
        -100.0,
        -100.0,
        -100.0,
    ]);
    let bounds = Bounds::new(
        SVector::from_column_slice(&[
            -1e20,
            -1e20,
            -5.44609750514992,
            -15.78332188906691,
            -4.196078431372548,
            0.0,
        ]),
        SVector::from_column_slice(&[1e20, 1e20, 1e20, 4.155031662470437, 7.411764705882355, 20.0]),
        SVector::repeat(0.0),
        SVector::repeat(20.0),
    );
    let mut active = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let exact = *active.solve(&f, &bounds, None).unwrap();
    let c = &exact.certificate;
    assert_eq!(c.status, Status::Optimal);
    assert!(exact.x.amax() < 1e-10, "{}", exact.x);
    // Residuals at the rounding level that duals of order 1e5 set (ε ‖y‖₁ ≈ 2e-11).
    assert!(
        c.residuals.stationarity < 1e-9 && c.residuals.primal < 1e-11,
        "{c:?}"
    );
    let y_l1: f64 = exact.row_duals.iter().map(|y| y.abs()).sum();
    assert!(y_l1 > 1e4, "the duals are huge: {}", exact.row_duals);

    let mut admm = AdmmSolver::new(&h, &a, AdmmSettings::default()).unwrap();
    let approx = admm.solve(&f, &bounds, None).unwrap();
    assert_eq!(approx.certificate.status, Status::Optimal);
    // Convexity: J(x) ≥ J* − ‖y*‖₁ · (violation of the rows y* holds).
    let gap = exact.certificate.objective - approx.certificate.objective;
    assert!(
        gap > 1e-3,
        "ADMM's objective is visibly below the optimum: {gap:e}"
    );
    assert!(
        gap <= y_l1 * approx.certificate.residuals.primal + 1e-9,
        "gap {gap:e}, ‖y‖₁ {y_l1:e}, primal {:e}",
        approx.certificate.residuals.primal
    );
}
