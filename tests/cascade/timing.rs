//! Timing-aware ticks (`InnerLoop::tick_timed`, `OuterLoop::tick_timed`): with fresh
//! inputs at the nominal period they are the plain ticks bit for bit; a measured `dt` is the
//! adaptation's step; a stale measurement, a stale setpoint or a `dt` out of its bounds is
//! the stated fault with the stated safe command, and the next good tick recovers.

use crate::common::with_large_stack;
use kestrel::kestrel_asmc::AsmcError;
use kestrel::{
    CascadeSettings, ControllerKind, InnerTiming, InputFault, PaperFlightController, Reference,
    State,
};
use nalgebra::Vector3;

fn tilted() -> State<f64> {
    State {
        attitude: Vector3::new(0.05, -0.03, 0.1),
        body_rate: Vector3::new(0.2, -0.1, 0.05),
        ..State::hover_at(Vector3::new(0.0, 0.0, 1.0))
    }
}

fn pair() -> (
    Box<PaperFlightController<f64>>,
    Box<PaperFlightController<f64>>,
) {
    let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
    (
        Box::new(PaperFlightController::new(&settings).unwrap()),
        Box::new(PaperFlightController::new(&settings).unwrap()),
    )
}

#[test]
fn fresh_inputs_at_the_nominal_period_are_the_plain_ticks() {
    with_large_stack(|| {
        let (mut plain, mut timed) = pair();
        let dt = plain.inner_period();
        let reference = Reference::hold(Vector3::new(1.0, 0.5, 1.5), 0.2);
        let state = tilted();
        let (po, pi) = plain.split_mut();
        let (to, ti) = timed.split_mut();
        for k in 0..100 {
            if k % 20 == 0 {
                assert_eq!(
                    po.tick(&state, &reference),
                    to.tick_timed(&state, &reference, 0.0)
                );
            }
            let timing = InnerTiming {
                dt,
                measurement_age: 0.5 * dt,
                setpoint_age: 0.01,
            };
            let a = pi.tick(&state, po.setpoint());
            let b = ti.tick_timed(&state, to.setpoint(), &timing);
            assert_eq!(a, b, "tick {k}");
            assert!(b.faults.is_empty());
        }
    });
}

#[test]
fn a_measured_dt_is_the_adaptations_step() {
    with_large_stack(|| {
        let (mut nominal, mut measured) = pair();
        let dt = nominal.inner_period();
        let state = tilted();
        let reference = Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0);
        let (no, ni) = nominal.split_mut();
        let (mo, mi) = measured.split_mut();
        no.tick(&state, &reference);
        mo.tick(&state, &reference);
        let timing = |dt| InnerTiming {
            dt,
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };
        for _ in 0..10 {
            ni.tick_timed(&state, no.setpoint(), &timing(dt));
            let out = mi.tick_timed(&state, mo.setpoint(), &timing(1.5 * dt));
            assert!(out.faults.is_empty());
        }
        let (a, b) = (
            ni.attitude_controller().estimates().a0,
            mi.attitude_controller().estimates().a0,
        );
        // The estimates grow with the integrated time: 1.5 times the steps, 1.5 times
        // the growth (the law is linear in dt at fixed errors).
        assert!(a.amax() > 0.0);
        assert!((b - a * 1.5).amax() <= 1e-9 * b.amax(), "{a} vs {b}");
    });
}

#[test]
fn stale_inputs_and_bad_steps_give_their_fault_and_safe_command() {
    with_large_stack(|| {
        let (mut controller, _) = pair();
        let dt = controller.inner_period();
        let state = tilted();
        let reference = Reference::hold(Vector3::new(2.0, 0.0, 1.0), 0.3);
        let (outer, inner) = controller.split_mut();
        outer.tick(&state, &reference);
        // Rates and a thrust off hover on every field the level setpoint replaces.
        let setpoint = kestrel::Setpoint {
            hover_relative_thrust: 0.4,
            roll_rate: 0.3,
            pitch_rate: -0.2,
            yaw_rate: 0.1,
            ..*outer.setpoint()
        };
        assert!(
            setpoint.roll.abs() > 1e-3 && setpoint.pitch.abs() > 1e-3,
            "a tilted setpoint: {setpoint:?}"
        );
        let fresh = InnerTiming {
            dt,
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };

        // A stale measurement: zero torque, adaptation frozen.
        let before = inner.attitude_controller().estimates();
        for age in [3.0 * dt, -1.0, f64::NAN] {
            let out = inner.tick_timed(
                &state,
                &setpoint,
                &InnerTiming {
                    measurement_age: age,
                    ..fresh
                },
            );
            assert_eq!(
                out.faults.input,
                Some(InputFault::StaleMeasurement),
                "{age}"
            );
            assert_eq!(out.command.torque, Vector3::zeros());
        }
        assert_eq!(inner.attitude_controller().estimates(), before);

        // A stale setpoint: the same torque as for a level setpoint at its yaw.
        let level = kestrel::Setpoint {
            hover_relative_thrust: 0.0,
            total_thrust: setpoint.total_thrust - setpoint.hover_relative_thrust,
            roll: 0.0,
            pitch: 0.0,
            roll_rate: 0.0,
            pitch_rate: 0.0,
            yaw_rate: 0.0,
            achieved_acceleration: Vector3::zeros(),
            ..setpoint
        };
        let (mut twin, _) = pair();
        let (twin_outer, twin_inner) = twin.split_mut();
        twin_outer.tick(&state, &reference);
        // Same adaptive state as `inner` (which froze through the stale ticks above).
        let expected = twin_inner.tick(&state, &level);
        let out = inner.tick_timed(
            &state,
            &setpoint,
            &InnerTiming {
                setpoint_age: 0.05,
                ..fresh
            },
        );
        assert_eq!(out.faults.input, Some(InputFault::StaleSetpoint));
        assert_eq!(out.command, expected.command);
        assert_eq!(out.command.thrust, 0.0);

        // A step out of its bounds: adaptation frozen, the attitude law says why.
        let before = inner.attitude_controller().estimates();
        for bad in [0.2 * dt, 3.0 * dt, f64::INFINITY] {
            let out = inner.tick_timed(&state, &setpoint, &InnerTiming { dt: bad, ..fresh });
            assert_eq!(out.faults.input, Some(InputFault::TimeStep), "{bad}");
            assert_eq!(out.faults.attitude, Some(AsmcError::InvalidTimeStep));
            assert!(out.command.torque.iter().all(|t| t.is_finite()));
        }
        assert_eq!(inner.attitude_controller().estimates(), before);

        // The next good tick recovers.
        let out = inner.tick_timed(&state, &setpoint, &fresh);
        assert!(out.faults.is_empty());
        assert_ne!(inner.attitude_controller().estimates(), before);

        // The outer loop: a measurement older than T_s is not used.
        let out = outer.tick_timed(&state, &reference, 0.03);
        assert_eq!(out.faults.input, Some(InputFault::StaleMeasurement));
        assert_eq!(out.decision.mpc, None);
        let out = outer.tick_timed(&state, &reference, 0.001);
        assert!(out.faults.is_empty());
    });
}

#[test]
fn an_unwrapped_yaw_that_has_turned_many_times_flies_as_its_wrapped_value() {
    with_large_stack(|| {
        let settings = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let turns = 795.0 * core::f64::consts::TAU; // about 5 000 rad, beyond the roll/pitch bound
        let fly = |offset: f64| {
            let mut controller = Box::new(PaperFlightController::new(&settings).unwrap());
            let state = State {
                attitude: Vector3::new(0.02, -0.01, offset + 0.4),
                ..tilted()
            };
            let reference = Reference::hold(Vector3::new(0.5, 0.0, 1.0), offset + 0.1);
            (0..40)
                .map(|_| controller.step(&state, &reference))
                .collect::<Vec<_>>()
        };
        let (wrapped, unwrapped) = (fly(0.0), fly(turns));
        for (a, b) in wrapped.iter().zip(&unwrapped) {
            assert!(b.faults.is_empty(), "{:?}", b.faults);
            let scale = 1.0 + a.command.torque.amax();
            assert!((a.command.torque - b.command.torque).amax() <= 1e-9 * scale);
            assert!(
                (a.command.thrust - b.command.thrust).abs()
                    <= 1e-9 * (1.0 + a.command.thrust.abs())
            );
        }
        // Beyond the yaw bound the measurement is rejected.
        let mut controller = Box::new(PaperFlightController::new(&settings).unwrap());
        let state = State {
            attitude: Vector3::new(0.0, 0.0, 2.0e4),
            ..tilted()
        };
        let out = controller.step(&state, &Reference::hold(Vector3::new(0.0, 0.0, 1.0), 0.0));
        assert_eq!(out.faults.input, Some(InputFault::Attitude));
    });
}
