//! Warm starts from a wrong working set restart cold; warm starts from the right one keep
//! their cost. Box- and rate-constrained problems of the MPC's sizes: 60 variables with the
//! three-axis block structure, and one 20-variable axis.
//!
//! The iteration counts are printed: `cargo test -p kestrel-qp --release --test
//! qp warm_restart -- --nocapture`.

use crate::common::{Class, RandomQp, random_qp};
use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, QpSolver, Selection, WorkingSet};
use nalgebra::SVector;

/// Seeds of the problems each test draws.
const SEEDS: std::ops::Range<u64> = 0..12;

fn settings(selection: Selection) -> ActiveSetSettings<f64> {
    ActiveSetSettings {
        selection,
        ..ActiveSetSettings::default()
    }
}

/// Total iterations over the seeds: cold, and warm from the working set of the same
/// problem with the linear term flipped, with that set's factors held by the solver (as
/// after the previous tick) and loaded into a fresh solver.
fn flipped<const N: usize>(class: Class, selection: Selection) -> (usize, usize, usize) {
    let (mut cold, mut held, mut loaded) = (0, 0, 0);
    for seed in SEEDS {
        let qp: RandomQp<N, N> = random_qp(seed, class);
        let mut solver = Box::new(ActiveSetSolver::new(&qp.h, &qp.a, settings(selection)).unwrap());
        let wrong = solver
            .solve(&-qp.f, &qp.bounds, None)
            .unwrap()
            .certificate
            .working_set;
        let warm = *solver.solve(&qp.f, &qp.bounds, Some(&wrong)).unwrap();
        let reference = *solver.solve(&qp.f, &qp.bounds, None).unwrap();
        let mut fresh = Box::new(ActiveSetSolver::new(&qp.h, &qp.a, settings(selection)).unwrap());
        let load = *fresh.solve(&qp.f, &qp.bounds, Some(&wrong)).unwrap();
        for s in [&warm, &reference, &load] {
            assert!(s.is_optimal(), "seed {seed}: {:?}", s.certificate.status);
            assert!((s.x - reference.x).amax() < 1e-9, "seed {seed}");
        }
        cold += reference.certificate.iterations;
        held += warm.certificate.iterations;
        loaded += load.certificate.iterations;
    }
    (cold, held, loaded)
}

#[test]
fn a_wrong_warm_set_costs_no_more_than_a_cold_start() {
    for selection in [Selection::LargestViolation, Selection::LargestDualGain] {
        for (size, (cold, held, loaded)) in [
            (60, flipped::<60>(Class::Blocks, selection)),
            (20, flipped::<20>(Class::RateLimited, selection)),
        ] {
            println!(
                "{selection:?}, {size} variables, {} problems: cold {cold}, warm from the \
                 flipped problem's set {held} (factors held), {loaded} (loaded)",
                SEEDS.end
            );
            // The restart costs nothing beyond the cold solve when the factors are held.
            assert!(held <= cold + cold / 20, "held {held}, cold {cold}");
            // Loading the set into fresh factors costs one iteration per constraint, then
            // the cold solve.
            assert!(
                loaded <= cold + size * SEEDS.end as usize,
                "loaded {loaded}, cold {cold}"
            );
        }
    }
}

/// Total iterations of a drifting sequence warm started from the previous working set, and
/// of the same problems warm started from the previous answer's set after a small change.
fn right<const N: usize>(class: Class, selection: Selection) -> (usize, usize) {
    let (mut sequence, mut nearby) = (0, 0);
    for seed in SEEDS {
        let qp: RandomQp<N, N> = random_qp(seed, class);
        let mut solver = Box::new(ActiveSetSolver::new(&qp.h, &qp.a, settings(selection)).unwrap());
        let mut cold = Box::new(ActiveSetSolver::new(&qp.h, &qp.a, settings(selection)).unwrap());
        let mut ws: Option<WorkingSet<N, N>> = None;
        for tick in 0..20 {
            let drift = SVector::<f64, N>::from_fn(|i, _| {
                3.0 * ((tick as f64) * 0.3 + i as f64 * 0.1).sin()
            });
            let f = qp.f + drift;
            let warm = *solver.solve(&f, &qp.bounds, ws.as_ref()).unwrap();
            let reference = *cold.solve(&f, &qp.bounds, None).unwrap();
            assert!(warm.is_optimal() && reference.is_optimal());
            assert!(
                (warm.x - reference.x).amax() < 1e-9,
                "seed {seed}, tick {tick}"
            );
            sequence += warm.certificate.iterations;
            ws = Some(warm.certificate.working_set);
            let near = *cold.solve(&(f * 1.02), &qp.bounds, ws.as_ref()).unwrap();
            assert!(near.is_optimal());
            nearby += near.certificate.iterations;
        }
    }
    (sequence, nearby)
}

#[test]
fn a_right_warm_set_keeps_its_cost() {
    // The totals the solver took before it restarted from wrong warm sets: a warm start
    // from the previous tick's set must not cost more than they.
    let before = [
        (Selection::LargestViolation, [(3113, 50), (1060, 12)]),
        (Selection::LargestDualGain, [(3091, 50), (1078, 12)]),
    ];
    for (selection, [big, small]) in before {
        for (size, (sequence, nearby), (was_sequence, was_nearby)) in [
            (60, right::<60>(Class::Blocks, selection), big),
            (20, right::<20>(Class::RateLimited, selection), small),
        ] {
            println!(
                "{selection:?}, {size} variables: drifting sequence {sequence}, nearby {nearby}"
            );
            assert!(sequence <= was_sequence, "{sequence} > {was_sequence}");
            assert!(nearby <= was_nearby, "{nearby} > {was_nearby}");
        }
    }
}

/// `min ½‖x‖² + fᵀx` on the box `[−1, 1]⁵` with one general row that never binds, solved
/// cold for `f = (2, 2, 2, 0, 0)`: the solver, the bounds and the set it holds (bounds 0–2
/// at their lower side).
#[allow(clippy::type_complexity)]
fn box_with_three_held() -> (
    Box<ActiveSetSolver<f64, 5, 1>>,
    kestrel_qp::Bounds<f64, 5, 1>,
    WorkingSet<5, 1>,
) {
    let h = nalgebra::SMatrix::<f64, 5, 5>::identity();
    let a = nalgebra::SMatrix::<f64, 1, 5>::from_row_slice(&[1.0, 1.0, 1.0, 1.0, 1.0]);
    let bounds = kestrel_qp::Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::repeat(-100.0),
        SVector::repeat(100.0),
    );
    let mut solver =
        Box::new(ActiveSetSolver::new(&h, &a, settings(Selection::LargestViolation)).unwrap());
    let first = SVector::<f64, 5>::from([2.0, 2.0, 2.0, 0.0, 0.0]);
    let held = solver
        .solve(&first, &bounds, None)
        .unwrap()
        .certificate
        .working_set;
    (solver, bounds, held)
}

/// A warm set one drop and one add away from the held factors is edited in place, and the
/// certificate counts both updates: `min ½‖x‖² + fᵀx` on the box `[−1, 1]⁵` (with one
/// general row that never binds), whose active set is `{i : |f_i| > 1}` at its lower side.
#[test]
fn an_edited_warm_set_counts_its_drops_and_adds() {
    use kestrel_qp::Activity;
    let (mut solver, bounds, held) = box_with_three_held();
    let lower = |on: [bool; 5]| {
        on.map(|a| {
            if a {
                Activity::Lower
            } else {
                Activity::Inactive
            }
        })
    };
    assert_eq!(held.bounds, lower([true, true, true, false, false]));

    // The next problem's set: drop bound 2, add bound 3 (edit cost 2 < 3 constraints).
    let second = SVector::<f64, 5>::from([2.0, 2.0, 0.0, 2.0, 0.0]);
    let warm = WorkingSet::<5, 1> {
        bounds: lower([true, true, false, true, false]),
        ..WorkingSet::default()
    };
    let sol = *solver.solve(&second, &bounds, Some(&warm)).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.x, SVector::<f64, 5>::from([-1.0, -1.0, 0.0, -1.0, 0.0]));
    assert_eq!(sol.certificate.working_set, warm);
    assert_eq!(
        sol.certificate.iterations, 2,
        "one drop and one add, no further iteration"
    );

    // Then a set one add away (no drop): one update.
    let third = SVector::<f64, 5>::from([2.0, 2.0, 0.0, 2.0, 2.0]);
    let grown = WorkingSet::<5, 1> {
        bounds: lower([true, true, false, true, true]),
        ..WorkingSet::default()
    };
    let sol = *solver.solve(&third, &bounds, Some(&grown)).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.certificate.working_set, grown);
    assert_eq!(sol.certificate.iterations, 1, "one add, no drop");
}

/// The held set with one wrong constraint (a negative multiplier, one of three): the drop
/// is one iteration, the add that follows another. A set far from the held one is loaded
/// afresh instead of edited.
#[test]
fn a_drop_counts_as_an_iteration_and_a_far_set_is_loaded_afresh() {
    use kestrel_qp::Activity;
    let (mut solver, bounds, held) = box_with_three_held();
    // Bound 2 now pulls the other way: its lower side has a negative multiplier, and the
    // optimum sits at its upper side.
    let second = SVector::<f64, 5>::from([2.0, 2.0, -2.0, 0.0, 0.0]);
    let sol = *solver.solve(&second, &bounds, Some(&held)).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.x, SVector::<f64, 5>::from([-1.0, -1.0, 1.0, 0.0, 0.0]));
    let mut expected = held;
    expected.bounds[2] = Activity::Upper;
    assert_eq!(sol.certificate.working_set, expected);
    assert_eq!(sol.certificate.iterations, 2, "one drop and one add");

    // A warm set far from the held one (three drops and two adds against two loads) is
    // loaded afresh: one update per constraint.
    let third = SVector::<f64, 5>::from([0.0, 0.0, 0.0, 2.0, 2.0]);
    let far = WorkingSet::<5, 1> {
        bounds: [
            Activity::Inactive,
            Activity::Inactive,
            Activity::Inactive,
            Activity::Lower,
            Activity::Lower,
        ],
        ..WorkingSet::default()
    };
    let sol = *solver.solve(&third, &bounds, Some(&far)).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.x, SVector::<f64, 5>::from([0.0, 0.0, 0.0, -1.0, -1.0]));
    assert_eq!(sol.certificate.working_set, far);
    assert_eq!(sol.certificate.iterations, 2, "two loads, not five edits");
}

/// The same with an active general row kept across the edit: only the bounds that change
/// are dropped and added; the row (index 0 of two) stays in the factors.
#[test]
fn an_edit_keeps_the_active_rows_it_shares() {
    use kestrel_qp::{Activity, Bounds};
    use nalgebra::SMatrix;
    let h = SMatrix::<f64, 5, 5>::identity();
    // Row 0: x3 + x4 ≥ 0.5 (active: the cost pulls both below 0); row 1 never binds.
    let a = SMatrix::<f64, 2, 5>::from_row_slice(&[
        0.0, 0.0, 0.0, 1.0, 1.0, //
        1.0, 1.0, 1.0, 1.0, 1.0,
    ]);
    let bounds = Bounds::new(
        SVector::repeat(-1.0),
        SVector::repeat(1.0),
        SVector::from([0.5, -100.0]),
        SVector::from([100.0, 100.0]),
    );
    let mut solver =
        Box::new(ActiveSetSolver::new(&h, &a, settings(Selection::LargestViolation)).unwrap());
    let first = SVector::<f64, 5>::from([2.0, 2.0, 0.0, 0.2, 0.2]);
    let held = solver
        .solve(&first, &bounds, None)
        .unwrap()
        .certificate
        .working_set;
    let i = Activity::Inactive;
    let l = Activity::Lower;
    assert_eq!(held.bounds, [l, l, i, i, i]);
    assert_eq!(held.rows, [l, i]);
    // Drop bound 1, add bound 2; row 0 stays.
    let second = SVector::<f64, 5>::from([2.0, 0.0, 2.0, 0.2, 0.2]);
    let warm = WorkingSet::<5, 2> {
        bounds: [l, i, l, i, i],
        rows: [l, i],
    };
    let sol = *solver.solve(&second, &bounds, Some(&warm)).unwrap();
    assert!(sol.is_optimal());
    assert_eq!(sol.certificate.working_set, warm);
    assert!((sol.x - SVector::from([-1.0, 0.0, -1.0, 0.25, 0.25])).amax() < 1e-12);
    assert_eq!(
        sol.certificate.iterations, 2,
        "one drop and one add; the row kept"
    );
}
