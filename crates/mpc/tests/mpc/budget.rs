//! The outer tick's work budget (`MpcSettings::iteration_budget`): a tick never spends
//! more QP iterations than the budget, the command it applies satisfies the acceleration
//! box and the first rate row, the spent budget is reported, and the receding horizon then
//! reaches the unbounded solution over a few ticks.

use crate::common::with_large_stack;
use kestrel_mpc::{MpcSettings, MpcSettingsError, PaperMpc, ReferencePreview, TranslationalState};
use nalgebra::Vector3;

const N: usize = 20;

/// Ticks of a reference step of `size` m in x from hover at the origin; returns the applied
/// acceleration, the diagnostics' iterations and whether the budget ran out, per tick.
fn step_ticks(budget: Option<usize>, size: f64, ticks: usize) -> Vec<(Vector3<f64>, usize, bool)> {
    let settings = MpcSettings {
        iteration_budget: budget,
        ..MpcSettings::default()
    };
    let mut mpc = Box::new(PaperMpc::<f64>::new(settings).unwrap());
    let ts = settings.sample_time;
    let preview =
        ReferencePreview::<f64, N>::from_fn(|_| (Vector3::new(size, 0.0, 0.0), Vector3::zeros()));
    // The double integrator of eq. (9), driven by the applied command.
    let (mut p, mut v, mut last) = (Vector3::zeros(), Vector3::<f64>::zeros(), Vector3::zeros());
    let mut out = Vec::new();
    for _ in 0..ticks {
        let state = TranslationalState::new(p, v);
        let tick = mpc.step(&state, &last, &preview).unwrap();
        let a = tick.acceleration;
        let limit = settings.increment_limit();
        for axis in 0..3 {
            assert!(a[axis] >= settings.acceleration_min[axis] - 1e-12, "{a}");
            assert!(a[axis] <= settings.acceleration_max[axis] + 1e-12, "{a}");
            assert!(
                (a[axis] - last[axis]).abs() <= limit[axis] + 1e-12,
                "{a} after {last}"
            );
        }
        out.push((
            a,
            tick.diagnostics.iterations,
            tick.diagnostics.budget_exhausted,
        ));
        p += v * ts + a * (0.5 * ts * ts);
        v += a * ts;
        last = a;
    }
    out
}

#[test]
fn a_budgeted_tick_never_spends_more_than_its_budget_and_stays_feasible() {
    with_large_stack(|| {
        for budget in [1, 2, 4] {
            let ticks = step_ticks(Some(budget), 2.0, 60);
            assert!(ticks.iter().all(|&(_, iterations, _)| iterations <= budget));
            let spent = ticks.iter().filter(|t| t.2).count();
            assert!(spent > 0, "budget {budget} never ran out on a 2 m step");
            // Reported only when the budget was all used.
            assert!(ticks.iter().all(|&(_, it, spent)| !spent || it == budget));
        }
    });
}

#[test]
fn the_budgeted_receding_horizon_catches_up_with_the_unbounded_one() {
    with_large_stack(|| {
        let unbounded = step_ticks(None, 2.0, 150);
        assert!(
            unbounded.iter().any(|t| t.1 > 4),
            "the step needs more than 4 iterations"
        );
        assert!(unbounded.iter().all(|t| !t.2));
        let budgeted = step_ticks(Some(4), 2.0, 150);
        // Once the budget no longer runs out, the commands converge to the unbounded ones
        // (the same optimal plans from nearly the same states): at the end of the run both
        // have settled at the goal with zero acceleration.
        let last_spent = budgeted.iter().rposition(|t| t.2).unwrap();
        assert!(
            last_spent < 100,
            "the budget still ran out at tick {last_spent}"
        );
        let (a_b, a_u) = (budgeted[149].0, unbounded[149].0);
        assert!((a_b - a_u).amax() < 1e-3, "{a_b} vs {a_u}");
    });
}

#[test]
fn a_zero_budget_is_rejected_with_the_field_named() {
    let settings = MpcSettings::<f64> {
        iteration_budget: Some(0),
        ..MpcSettings::default()
    };
    let error = settings.validate().unwrap_err();
    assert_eq!(error, MpcSettingsError::InvalidIterationBudget);
    assert_eq!(error.field(), Some("iteration_budget"));
}

/// The first tick of a `size` m step on every axis from hover, with `budget`: the MPC,
/// its output.
fn first_tick(
    budget: Option<usize>,
    size: f64,
) -> (Box<PaperMpc<f64>>, kestrel_mpc::MpcOutput<f64>) {
    let settings = MpcSettings {
        iteration_budget: budget,
        ..MpcSettings::default()
    };
    let mut mpc = Box::new(PaperMpc::<f64>::new(settings).unwrap());
    let goal = Vector3::new(size, -size, 0.5 * size);
    let preview = ReferencePreview::<f64, N>::from_fn(|_| (goal, Vector3::zeros()));
    let state = TranslationalState::new(Vector3::zeros(), Vector3::zeros());
    let out = mpc.step(&state, &Vector3::zeros(), &preview).unwrap();
    (mpc, out)
}

/// A budget of exactly the iterations the tick needs is not exhausted: the answer is the
/// unbounded one. One iteration fewer is.
#[test]
fn a_budget_of_exactly_the_needed_iterations_is_enough() {
    with_large_stack(|| {
        let (_, unbounded) = first_tick(None, 2.0);
        let needed = unbounded.diagnostics.iterations;
        assert!(needed > 3, "{needed}");
        let (_, exact) = first_tick(Some(needed), 2.0);
        assert!(!exact.diagnostics.budget_exhausted);
        assert_eq!(exact.diagnostics.iterations, needed);
        assert_eq!(exact.acceleration, unbounded.acceleration);
        let (_, short) = first_tick(Some(needed - 1), 2.0);
        assert!(short.diagnostics.budget_exhausted);
        assert!(short.diagnostics.iterations < needed);
    });
}

/// With one iteration for three axes, the axes left with none keep their previous plan
/// moved on by one sample (the last input held): on the first tick, the zero plan; their
/// command is zero, inside the box and the rate row.
#[test]
fn an_axis_left_without_budget_moves_its_previous_plan_on() {
    with_large_stack(|| {
        let (mpc, first) = first_tick(Some(1), 2.0);
        assert!(first.diagnostics.budget_exhausted);
        assert!(first.diagnostics.iterations <= 1);
        let plans = *mpc.planned_inputs();
        // The x axis got the iteration; y and z had none and kept the (zero) plan.
        assert!(plans[0].amax() > 0.0);
        assert_eq!(plans[1], nalgebra::SVector::<f64, N>::zeros());
        assert_eq!(plans[2], nalgebra::SVector::<f64, N>::zeros());
        assert_eq!((first.acceleration.y, first.acceleration.z), (0.0, 0.0));
    });
}
