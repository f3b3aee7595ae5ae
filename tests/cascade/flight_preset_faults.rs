//! Bad input and an exhausted work budget with the flight preset
//! (`CascadeSettings::flight`: the estimator, the latency prediction, the torque observer
//! and the rotor allocation in the path): each fault is reported, the command stays
//! defined and bounded, and the estimator does not learn from a rejected measurement.

use crate::common::with_large_stack;
use kestrel::kestrel_mpc::MpcError;
use kestrel::{
    CascadeSettings, ControllerKind, InnerTiming, InputFault, PAPER_HORIZON, PaperFlightController,
    Reference, State,
};
use nalgebra::Vector3;

type Ref = Reference<f64, PAPER_HORIZON>;

fn displaced() -> State<f64> {
    let mut s = State::hover_at(Vector3::new(0.4, -0.3, 0.8));
    s.velocity = Vector3::new(0.2, 0.1, -0.1);
    s.attitude = Vector3::new(0.05, -0.04, 0.1);
    s.body_rate = Vector3::new(0.2, -0.1, 0.05);
    s
}

fn goal() -> Ref {
    Reference::hold(Vector3::new(1.0, 0.5, 1.5), 0.0)
}

fn flight(kind: ControllerKind) -> Box<PaperFlightController<f64>> {
    Box::new(PaperFlightController::new(&CascadeSettings::flight(kind)).unwrap())
}

#[test]
fn a_rejected_position_leaves_the_estimate_alone() {
    for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
        with_large_stack(move || {
            let mut c = flight(kind);
            for _ in 0..200 {
                let out = c.step(&displaced(), &goal());
                assert!(matches!(
                    out.faults.mpc,
                    None | Some(MpcError::BudgetExhausted)
                ));
                assert_eq!(out.faults.input, None);
            }
            let learnt = c.outer_loop().estimator().unwrap().disturbance();
            let mut bad = displaced();
            bad.position.x = 2.0e4; // beyond InputBounds::position (1e4 m)
            let out = c.step(&bad, &goal());
            assert!(out.outer_ran);
            assert_eq!(out.faults.input, Some(InputFault::Position));
            assert_eq!(out.outer.acceleration, c.mpc().safe_acceleration());
            assert_eq!(
                c.outer_loop().estimator().unwrap().disturbance(),
                learnt,
                "{kind:?}: the estimator ran on a rejected measurement"
            );
            let rotors = out.rotors.unwrap();
            let max = CascadeSettings::<f64>::flight(kind).rotors.thrust_max;
            assert!(rotors.thrusts.iter().all(|f| (0.0..=max).contains(f)));
            // The outer loop's faults are held with its decision for the rest of the period.
            for _ in 0..19 {
                let rest = c.step(&displaced(), &goal());
                assert_eq!(rest.faults.input, Some(InputFault::Position));
            }
            // Good input again: no input fault from the next outer tick on; the MPC's only
            // report is the preset's four-iteration budget running out (a warning: this
            // frozen measurement keeps the QP far from its last answer), as before the bad
            // sample.
            for k in 0..200 {
                let next = c.step(&displaced(), &goal());
                assert_eq!(next.faults.input, None, "{kind:?} tick {k}");
                assert!(
                    matches!(next.faults.mpc, None | Some(MpcError::BudgetExhausted))
                        && next.faults.flatness.is_none()
                        && next.faults.attitude.is_none(),
                    "{kind:?} tick {k}: {:?}",
                    next.faults
                );
            }
        });
    }
}

#[test]
fn an_exhausted_budget_is_a_warning_with_a_bounded_command() {
    with_large_stack(|| {
        let mut settings = CascadeSettings::<f64>::flight(ControllerKind::Asmc);
        settings.mpc.iteration_budget = Some(1);
        let mut c = Box::new(PaperFlightController::new(&settings).unwrap());
        let mut far = displaced();
        far.position = Vector3::new(-4.0, 4.0, 0.2);
        far.velocity = Vector3::new(2.0, -2.0, 1.0);
        let out = c.step(&far, &goal());
        assert_eq!(out.faults.mpc, Some(MpcError::BudgetExhausted));
        let a = out.outer.acceleration;
        let (lo, hi) = (settings.mpc.acceleration_min, settings.mpc.acceleration_max);
        for axis in 0..3 {
            assert!(
                a[axis] >= lo[axis] - 1e-12 && a[axis] <= hi[axis] + 1e-12,
                "{a:?}"
            );
        }
        assert!(out.command.to_vector().iter().all(|x| x.is_finite()));
        assert_eq!(
            out.faults.input, None,
            "a warning of the MPC, not an input fault"
        );
    });
}

#[test]
fn an_implausible_body_rate_in_a_timed_tick_gets_zero_torque() {
    with_large_stack(|| {
        let mut c = flight(ControllerKind::Asmc);
        let timing = InnerTiming {
            dt: c.inner_period(),
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };
        let (outer, inner) = c.split_mut();
        let setpoint = outer.tick(&displaced(), &goal()).decision.reference;
        let mut bad = displaced();
        bad.body_rate.y = 250.0; // beyond InputBounds::rate (100 rad/s)
        let out = inner.tick_timed(&bad, &setpoint, &timing);
        assert_eq!(out.faults.input, Some(InputFault::BodyRate));
        assert_eq!(out.command.torque, Vector3::zeros());
        let good = inner.tick_timed(&displaced(), &setpoint, &timing);
        assert!(good.faults.is_empty(), "{:?}", good.faults);
    });
}

#[test]
fn the_latency_prediction_passes_a_singular_attitude_through() {
    with_large_stack(|| {
        let mut c = flight(ControllerKind::Asmc);
        let mut s = displaced();
        s.attitude.y = core::f64::consts::FRAC_PI_2; // the Euler-rate map of eq. (3) is singular
        let out = c.step(&s, &goal());
        assert!(out.command.to_vector().iter().all(|x| x.is_finite()));
        assert!(out.faults.attitude.is_some(), "{:?}", out.faults);
    });
}

#[test]
fn a_non_finite_rate_or_age_is_a_fault_and_the_observer_stays_finite() {
    with_large_stack(|| {
        let mut c = flight(ControllerKind::Asmc);
        let timing = InnerTiming {
            dt: c.inner_period(),
            measurement_age: 0.0,
            setpoint_age: 0.0,
        };
        let (outer, inner) = c.split_mut();
        for age in [f64::NAN, -1e-3, 1.0] {
            let out = outer.tick_timed(&displaced(), &goal(), age);
            assert_eq!(
                out.faults.input,
                Some(InputFault::StaleMeasurement),
                "age {age}"
            );
        }
        let setpoint = outer
            .tick_timed(&displaced(), &goal(), 0.0)
            .decision
            .reference;
        for _ in 0..50 {
            inner.tick_timed(&displaced(), &setpoint, &timing);
        }
        let mut bad = displaced();
        bad.body_rate.x = f64::NAN;
        let out = inner.tick_timed(&bad, &setpoint, &timing);
        assert!(
            out.faults.attitude.is_some() || out.faults.input.is_some(),
            "{:?}",
            out.faults
        );
        assert!(out.command.to_vector().iter().all(|x| x.is_finite()));
        for k in 0..50 {
            let out = inner.tick_timed(&displaced(), &setpoint, &timing);
            assert!(out.faults.is_empty(), "tick {k}: {:?}", out.faults);
            assert!(out.command.to_vector().iter().all(|x| x.is_finite()));
        }
    });
}
