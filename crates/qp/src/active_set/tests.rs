//! Unit tests of the kept curvatures against the factors.

use super::*;
use crate::linalg::dot;
use crate::types::Activity;

/// A small xorshift stream in `[-1, 1)`.
struct Draw(u64);

impl Draw {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// `‖J₂ᵀ e_i‖²` and `‖J₂ᵀ A_jᵀ‖²` formed afresh from the held `J`.
fn recomputed<const N: usize, const M: usize>(
    core: &ActiveSetCore<f64, N, M>,
    problem: &Problem<f64, N, M>,
) -> ([f64; N], [f64; M]) {
    let mut bounds = [0.0; N];
    let mut rows = [0.0; M];
    for c in core.q..N {
        let column = col(&core.j, c);
        for (g, v) in bounds.iter_mut().zip(column) {
            *g += v * v;
        }
        for (j, g) in rows.iter_mut().enumerate() {
            let v = dot(col(&problem.at, j), column);
            *g += v * v;
        }
    }
    (bounds, rows)
}

/// Solves a drifting sequence (cold, warm from the previous answer, warm from an
/// arbitrary set) and checks after every solve that the curvatures the solver keeps
/// match the ones formed from its factors.
fn curvatures_follow_the_factors<const N: usize, const M: usize>(
    h: &SMatrix<f64, N, N>,
    a: &SMatrix<f64, M, N>,
    seed: u64,
) {
    let mut solver = ActiveSetSolver::new(h, a, ActiveSetSettings::default()).unwrap();
    let mut draw = Draw(seed);
    let mut warm: Option<WorkingSet<N, M>> = None;
    let mut changed = 0;
    for tick in 0..40 {
        let f = SVector::<f64, N>::from_fn(|_, _| 6.0 * draw.next());
        let bounds = Bounds::new(
            SVector::repeat(-1.0),
            SVector::repeat(1.0),
            SVector::repeat(-0.3),
            SVector::repeat(0.3),
        );
        if tick % 7 == 3 {
            // An arbitrary guess: every other bound at its upper side.
            let mut guess = WorkingSet::empty();
            for i in (0..N).step_by(2) {
                guess.bounds[i] = Activity::Upper;
            }
            warm = Some(guess);
        }
        // A few ticks under another rule (no curvatures kept), then back.
        let selection = if (20..25).contains(&tick) {
            Selection::LargestViolation
        } else {
            Selection::LargestDualGain
        };
        solver
            .set_settings(ActiveSetSettings {
                selection,
                ..ActiveSetSettings::default()
            })
            .unwrap();
        let sol = *solver.solve(&f, &bounds, warm.as_ref()).unwrap();
        assert_eq!(sol.certificate.status, Status::Optimal);
        changed += sol.certificate.iterations;
        warm = Some(sol.certificate.working_set);
        if selection != Selection::LargestDualGain {
            continue;
        }
        let (kb, kr) = (&solver.core.gain_bounds, &solver.core.gain_rows);
        let (eb, er) = recomputed(&solver.core, &solver.problem);
        let scale = solver
            .core
            .gain_bounds0
            .amax()
            .max(solver.core.gain_rows0.amax());
        for (k, e) in kb.iter().zip(eb).chain(kr.iter().zip(er)) {
            assert!(
                (k - e).abs() <= 1e-12 * scale,
                "tick {tick}: kept {k}, formed {e}"
            );
        }
    }
    assert!(
        changed > 40,
        "the sequence exercised the updates: {changed}"
    );
}

#[test]
fn kept_curvatures_match_the_factors_with_banded_rows() {
    // Two blocks of six (as two axes of the MPC), rate rows within each block.
    let h = SMatrix::<f64, 12, 12>::from_fn(|r, c| {
        if r == c {
            3.0
        } else if r / 6 == c / 6 && r.abs_diff(c) == 1 {
            -1.0
        } else {
            0.0
        }
    });
    let a = SMatrix::<f64, 12, 12>::from_fn(|r, c| {
        if r == c {
            1.0
        } else if c + 1 == r && r % 6 != 0 {
            -1.0
        } else {
            0.0
        }
    });
    let problem = Problem::new(&h, &a).unwrap();
    assert!(problem.rows_banded);
    curvatures_follow_the_factors(&h, &a, 0x9e37_79b9_7f4a_7c15);
}

#[test]
fn kept_curvatures_match_the_factors_with_dense_rows() {
    let mut draw = Draw(0x2545_f491_4f6c_dd1d);
    let g = SMatrix::<f64, 8, 8>::from_fn(|_, _| draw.next());
    let h = g * g.transpose() + SMatrix::<f64, 8, 8>::identity();
    // Spans (0, 4), (3, 8), (0, 8), ...: not banded, so every row is visited.
    let a = SMatrix::<f64, 5, 8>::from_fn(|r, c| match (r, c) {
        (0, 4..) | (1, ..3) => 0.0,
        _ => draw.next(),
    });
    let problem = Problem::new(&h, &a).unwrap();
    assert!(!problem.rows_banded);
    curvatures_follow_the_factors(&h, &a, 0x1234_5678_9abc_def1);
}

/// A solver of `min ½‖x‖² + 3·1ᵀx` on `[−1, 1]⁴` (rows free) after its solve: every lower
/// bound active, so the working set is full (`q = N`).
fn full_set() -> (ActiveSetSolver<f64, 4, 2>, Problem<f64, 4, 2>) {
    let h = SMatrix::<f64, 4, 4>::identity();
    let a = SMatrix::<f64, 2, 4>::from_row_slice(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 2.0, -1.0]);
    let bounds = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::repeat(-100.0),
        SVector::repeat(100.0),
    );
    let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default()).unwrap();
    let sol = *solver.solve(&SVector::repeat(3.0), &bounds, None).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(solver.core.q, 4);
    let problem = Problem::new(&h, &a).unwrap();
    (solver, problem)
}

/// The factors and the set, which a refused update must leave as they were.
type Factors<const N: usize, const M: usize> = (
    SMatrix<f64, N, N>,
    [(usize, usize); N],
    SMatrix<f64, N, N>,
    usize,
    WorkingSet<N, M>,
);

fn factors<const N: usize, const M: usize>(core: &ActiveSetCore<f64, N, M>) -> Factors<N, M> {
    (core.j, core.jspan, core.r, core.q, core.set)
}

#[test]
fn a_full_working_set_refuses_an_addition_and_a_skip() {
    let (mut solver, problem) = full_set();
    let core = &mut solver.core;
    let before = factors(core);
    // Row 0 is not in the set; there is no room for it.
    core.compute_d(&problem, 4, false);
    assert!(!core.add(&problem, 4, false, 0.0));
    assert!(!core.skip(4, false));
    assert_eq!(core.skipped, 0);
    assert_eq!(factors(core), before);
}

#[test]
fn out_of_range_ids_and_slots_change_nothing() {
    let (mut solver, problem) = full_set();
    let core = &mut solver.core;
    let before = factors(core);
    // A constraint id past the rows, a column past `N`, a rotation by the identity, a slot
    // past the active ones: each a no-op, not a panic.
    core.set_activity(4 + 2, Activity::Upper);
    core.rotate_j(0, 4, 0.6, 0.8);
    core.rotate_j(4, 1, 0.6, 0.8);
    core.rotate_j(0, 1, 1.0, 0.0);
    core.drop_slot(&problem, 4);
    assert_eq!(factors(core), before);
    // Every slot set aside already: nothing is left to skip into.
    core.q = 0;
    core.skipped = 4;
    assert!(!core.skip(0, true));
    assert_eq!(core.skipped, 4);
}

#[test]
fn fill_writes_no_dual_for_an_id_past_the_rows() {
    let (mut solver, _) = full_set();
    let mut sol = Solution::<f64, 4, 2>::zeroed();
    solver.core.fill(&mut sol);
    assert!(
        sol.bound_duals.iter().all(|&u| u < 0.0),
        "{}",
        sol.bound_duals
    );
    let kept = sol.bound_duals;
    // Slot 0 now names a constraint that does not exist: its dual goes nowhere.
    let k0 = solver.core.active[0];
    solver.core.active[0] = 4 + 2 + 7;
    solver.core.fill(&mut sol);
    for (i, (&now, &was)) in sol.bound_duals.iter().zip(kept.iter()).enumerate() {
        assert_eq!(now, if i == k0 { 0.0 } else { was }, "bound {i}");
    }
    assert_eq!(sol.row_duals, SVector::<f64, 2>::zeros());
}

#[test]
fn a_set_aside_constraint_is_known_by_its_id_and_side() {
    let (mut solver, _) = full_set();
    let core = &mut solver.core;
    // Room for one: three of four slots active.
    core.q = 3;
    assert!(core.skip(5, true));
    assert!(core.is_skipped(5, true));
    // The same id on the other side, or another id on the same side, is not set aside.
    assert!(!core.is_skipped(5, false));
    assert!(!core.is_skipped(4, true));
    assert!(!core.is_skipped(0, true));
    // Nothing is set aside any more once the count is cleared.
    core.skipped = 0;
    assert!(!core.is_skipped(5, true));
}

#[test]
fn the_normal_of_a_row_has_the_row_norm_and_of_a_bound_one() {
    let (_, problem) = full_set();
    // Rows (1, 1, 0, 0) and (0, 0, 2, −1), of norms √2 and √5.
    for k in 0..4 {
        assert_eq!(ActiveSetCore::normal_norm(&problem, k), 1.0, "bound {k}");
    }
    for (j, expected) in [2.0_f64.sqrt(), 5.0_f64.sqrt()].into_iter().enumerate() {
        let norm = ActiveSetCore::normal_norm(&problem, 4 + j);
        assert_eq!(norm, expected, "row {j}");
        assert_eq!(norm, problem.row_norm[j]);
    }
}
