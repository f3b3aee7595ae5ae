//! The cascade's two loops used apart (`FlightController::split_mut`, as firmware that runs
//! the MPC at a lower priority than the attitude loop does) against `FlightController::step`,
//! and the default per-axis QP path against the dense 60-variable reference, both in closed
//! loop with the QDrone2 plant of eq. (1)–(5), a 1.5 m step and a Table II-sized roll pulse
//! (eq. 33).

use crate::common::with_large_stack;
use kestrel::kestrel_mpc::dense::dense_solver;
use kestrel::kestrel_mpc::{TranslationalState, default_qp_settings};
use kestrel::kestrel_qp::{Bounds, QpSolver};
use kestrel::{
    CascadeSettings, ControllerKind, GeneralizedInput, PAPER_HORIZON, PaperFlightController,
    Reference, State, TickOutput,
};
use kestrel_plant::{Channel, HalfSinePulse, Quadrotor};
use nalgebra::Vector3;

const NV: usize = 3 * PAPER_HORIZON;
/// 3 s at 1 kHz.
const TICKS: usize = 3000;

fn reference(t: f64) -> Reference<f64, PAPER_HORIZON> {
    let goal = if t >= 0.2 {
        Vector3::new(1.5, -0.5, 1.5)
    } else {
        Vector3::new(0.0, 0.0, 1.0)
    };
    Reference::hold(goal, 0.0)
}

/// Closes the loop: `control` maps (tick, measured state, reference) to the command; the
/// plant is stepped by RK4 at 1 kHz with a 1.3 N m roll pulse at 1 s.
fn fly(
    mut control: impl FnMut(usize, &State<f64>, &Reference<f64, PAPER_HORIZON>) -> GeneralizedInput<f64>,
) -> Vec<GeneralizedInput<f64>> {
    let plant = Quadrotor::<f64>::qdrone2();
    let pulse = HalfSinePulse::new(Channel::RollTorque, 1.0, 1.5, 1.3).unwrap();
    let dt = 1e-3;
    let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
    let mut commands = Vec::with_capacity(TICKS);
    for k in 0..TICKS {
        let t = k as f64 * dt;
        let command = control(k, &state, &reference(t));
        let applied = command + pulse.input_at(t);
        plant.step(&mut state, &applied, dt).unwrap();
        commands.push(command);
    }
    commands
}

#[test]
fn split_loops_give_the_commands_of_step_bit_for_bit() {
    for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
        with_large_stack(move || {
            let settings = CascadeSettings::<f64>::paper(kind);
            let per_outer = settings.inner_ticks_per_outer as usize;

            let mut whole = Box::new(PaperFlightController::<f64>::new(&settings).unwrap());
            let mut outputs: Vec<TickOutput<f64>> = Vec::new();
            let expected = fly(|_, state, reference| {
                let out = whole.step(state, reference);
                outputs.push(out);
                out.command
            });
            // The run exercises the QP: constraints were active on some outer ticks.
            let active = outputs
                .iter()
                .filter_map(|o| o.outer.mpc)
                .map(|d| d.active_constraints)
                .max()
                .unwrap();
            assert!(active > 0, "{kind:?}: no constraint active");
            assert!(outputs.iter().all(|o| o.faults.is_empty()), "{kind:?}");

            let mut split = Box::new(PaperFlightController::<f64>::new(&settings).unwrap());
            let (outer, inner) = split.split_mut();
            let mut setpoint = *outer.setpoint();
            let mut outer_ticks = 0;
            let got = fly(|k, state, reference| {
                if k % per_outer == 0 {
                    let out = outer.tick(state, reference);
                    assert!(out.faults.is_empty());
                    setpoint = out.decision.reference;
                    outer_ticks += 1;
                }
                let out = inner.tick(state, &setpoint);
                assert!(out.faults.is_empty());
                out.command
            });
            assert_eq!(outer_ticks, TICKS / per_outer);
            assert_eq!(got, expected, "{kind:?}");
        });
    }
}

/// In closed loop, every outer tick's per-axis answer is the dense 60-variable
/// reference's (solved cold on the same inputs) to 1e-9.
#[test]
fn per_axis_mpc_flies_like_the_dense_reference() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let mut controller = Box::new(PaperFlightController::<f64>::new(&settings).unwrap());
        let mut dense = Box::new(
            dense_solver::<f64, PAPER_HORIZON, NV>(
                controller.mpc().condensing(),
                default_qp_settings(),
            )
            .unwrap(),
        );
        let mut iterations = 0;
        let mut compared = 0;
        let mut worst = 0.0_f64;
        fly(|_, state, reference| {
            let last = controller.outer_loop().last_acceleration();
            let due = controller.outer_due();
            let out = controller.step(state, reference);
            if due {
                let translational = TranslationalState::new(state.position, state.velocity);
                let qp = controller
                    .mpc()
                    .condensed_qp::<NV>(&translational, &last, &reference.preview)
                    .unwrap();
                let b = qp.bounds;
                let bounds = Bounds::new(b.lower, b.upper, b.row_lower, b.row_upper);
                let answer = *dense.solve(&qp.linear, &bounds, None).unwrap();
                assert!(answer.is_optimal());
                let diagnostics = out.outer.mpc.unwrap();
                iterations += diagnostics.iterations;
                assert_eq!(
                    diagnostics.active_constraints,
                    answer.certificate.working_set.len()
                );
                for axis in 0..3 {
                    let i = axis * PAPER_HORIZON;
                    let lo = bounds.lower[i].max(bounds.row_lower[i]);
                    let hi = bounds.upper[i].min(bounds.row_upper[i]);
                    let d = (out.outer.acceleration[axis] - answer.x[i].clamp(lo, hi)).abs();
                    worst = worst.max(d);
                    assert!(d <= 1e-9, "axis {axis}: acceleration differs by {d}");
                }
                let cost = answer.certificate.objective + qp.constant;
                assert!((diagnostics.cost - cost).abs() <= 1e-9 * (1.0 + cost.abs()));
                compared += 1;
            }
            out.command
        });
        assert_eq!(compared, TICKS / settings.inner_ticks_per_outer as usize);
        assert!(iterations > 0, "the QP never iterated");
        println!("largest acceleration difference {worst:e}, {iterations} per-axis iterations");
    });
}
