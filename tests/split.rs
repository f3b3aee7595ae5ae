//! The cascade's two loops used apart (`FlightController::split_mut`, as firmware that runs
//! the MPC at a lower priority than the attitude loop does) against `FlightController::step`,
//! and the default per-axis QP path against the dense 60-variable reference, both in closed
//! loop with the QDrone2 plant of eq. (1)–(5), a 1.5 m step and a Table II-sized roll pulse
//! (eq. 33).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kestrel::kestrel_mpc::DenseQp;
use kestrel::kestrel_plant::{Channel, HalfSinePulse, Quadrotor};
use kestrel::{
    CascadeSettings, ControllerKind, FlightController, GeneralizedInput, PAPER_HORIZON,
    PaperFlightController, Reference, State, TickOutput,
};
use nalgebra::Vector3;

const NV: usize = 3 * PAPER_HORIZON;
/// 3 s at 1 kHz.
const TICKS: usize = 3000;

/// Runs `f` on a thread with a stack large enough for several `f64` controllers by value
/// in an unoptimized build.
fn with_large_stack(f: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(f)
        .unwrap()
        .join()
        .unwrap();
}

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

#[test]
fn structured_default_flies_like_the_dense_reference() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let mut structured = Box::new(PaperFlightController::<f64>::new(&settings).unwrap());
        let mut dense = Box::new(
            FlightController::<f64, PAPER_HORIZON, NV, DenseQp<f64, NV>>::new(&settings).unwrap(),
        );
        let mut iterations = 0;
        let mut worst = 0.0_f64;
        // Both controllers see the same states (the structured one closes the loop).
        fly(|_, state, reference| {
            let a = structured.step(state, reference);
            let b = dense.step(state, reference);
            if let (Some(x), Some(y)) = (a.outer.mpc, b.outer.mpc) {
                iterations += x.iterations;
                assert_eq!(x.active_constraints, y.active_constraints);
            }
            let da = (a.outer.acceleration - b.outer.acceleration).amax();
            worst = worst.max(da);
            assert!(da <= 1e-9, "acceleration differs by {da}");
            let dt = (a.command.to_array().iter().zip(b.command.to_array()))
                .map(|(x, y)| (x - y).abs())
                .fold(0.0, f64::max);
            assert!(dt <= 1e-7, "command differs by {dt}");
            a.command
        });
        assert!(iterations > 0, "the QP never iterated");
        println!("largest acceleration difference {worst:e}, {iterations} structured iterations");
    });
}
