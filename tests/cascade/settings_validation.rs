//! Each condition of the cascade's own settings checks (`TorqueObserver`, `Delays`,
//! `RotorAllocation`) broken alone: the settings are rejected with the setting's error, at
//! construction of the whole controller as well as by the check itself, and the limits
//! themselves are accepted.

use crate::common::with_large_stack;
use kestrel::{
    CascadeError, CascadeSettings, ControllerKind, Delays, PaperFlightController, RotorAllocation,
    TorqueObserver,
};

fn flight() -> CascadeSettings<f64> {
    CascadeSettings::flight(ControllerKind::Asmc)
}

fn rejected_at_construction(settings: CascadeSettings<f64>, error: CascadeError) {
    with_large_stack(move || {
        assert_eq!(PaperFlightController::new(&settings).err(), Some(error));
    });
}

#[test]
fn torque_observer_conditions() {
    let period = flight().inner_period();
    let good = flight().torque_observer;
    let nyquist = 0.5 / period;
    for (bandwidth, limit) in [
        (f64::NAN, good.limit),
        (-1.0, good.limit),
        (nyquist * 1.001, good.limit),
        (good.bandwidth, f64::INFINITY),
        (good.bandwidth, 0.0),
        (good.bandwidth, -1.0),
    ] {
        let observer = TorqueObserver { bandwidth, limit };
        assert_eq!(
            observer.validate(period),
            Err(CascadeError::InvalidTorqueObserver),
            "{observer:?}"
        );
        let mut s = flight();
        s.torque_observer = observer;
        rejected_at_construction(s, CascadeError::InvalidTorqueObserver);
    }
    for bandwidth in [0.0, nyquist] {
        let observer = TorqueObserver {
            bandwidth,
            limit: good.limit,
        };
        assert_eq!(observer.validate(period), Ok(()), "{observer:?}");
        // A zero bandwidth turns the observer off.
        assert_eq!(observer.is_enabled(), bandwidth > 0.0, "{observer:?}");
    }
}

#[test]
fn delay_conditions() {
    let ts = flight().mpc.sample_time;
    for (latency, motor_time_constant) in [
        (f64::NAN, 0.03),
        (-1e-6, 0.03),
        (ts * 1.001, 0.03),
        (0.01, f64::INFINITY),
        (0.01, -1e-6),
    ] {
        let delays = Delays {
            latency,
            motor_time_constant,
        };
        assert_eq!(
            delays.validate(ts),
            Err(CascadeError::InvalidDelays),
            "{delays:?}"
        );
        let mut s = flight();
        s.delays = delays;
        rejected_at_construction(s, CascadeError::InvalidDelays);
    }
    for (latency, motor_time_constant) in [(0.0, 0.0), (ts, 0.0), (0.0, 0.5)] {
        let delays = Delays {
            latency,
            motor_time_constant,
        };
        assert_eq!(delays.validate(ts), Ok(()), "{delays:?}");
        assert_eq!(
            delays.is_none(),
            latency == 0.0 && motor_time_constant == 0.0
        );
    }
}

#[test]
fn rotor_limit_conditions() {
    let s = flight();
    let hover = s.vehicle.mass * s.vehicle.gravity;
    for (thrust_min, thrust_max) in [
        (f64::NAN, 9.0),
        (0.0, f64::INFINITY),
        (-0.1, 9.0),
        (2.0, 2.0),
        (hover / 4.0 * 1.01, 9.0),
        (0.0, hover / 4.0 * 0.99),
    ] {
        let rotors = RotorAllocation {
            enabled: true,
            thrust_min,
            thrust_max,
        };
        assert_eq!(
            rotors.validate(hover),
            Err(CascadeError::InvalidRotorLimits),
            "{rotors:?}"
        );
        let mut bad = flight();
        bad.rotors = rotors;
        rejected_at_construction(bad, CascadeError::InvalidRotorLimits);
    }
    // Hover exactly at either end of the range is still flyable.
    for (thrust_min, thrust_max) in [(hover / 4.0, 9.0), (0.0, hover / 4.0)] {
        let rotors = RotorAllocation {
            enabled: true,
            thrust_min,
            thrust_max,
        };
        assert_eq!(rotors.validate(hover), Ok(()), "{rotors:?}");
    }
}

/// A thrust range that does not hold hover contradicts the MPC's box (which holds zero
/// acceleration): rejected as inconsistent, from either end.
#[test]
fn a_thrust_range_without_hover_is_inconsistent() {
    let s = flight();
    let hover = s.vehicle.mass * s.vehicle.gravity;
    for (min_thrust, max_thrust) in [(1.05 * hover, 2.0 * hover), (0.1 * hover, 0.95 * hover)] {
        let mut bad = flight();
        bad.flatness.min_thrust = min_thrust;
        bad.flatness.max_thrust = max_thrust;
        rejected_at_construction(bad, CascadeError::InconsistentLimits);
    }
    // Hover exactly at either end of the range is consistent.
    let mut top = flight();
    top.flatness.max_thrust = hover;
    let mut bottom = flight();
    bottom.flatness.min_thrust = hover;
    with_large_stack(move || {
        for edge in [top, bottom] {
            assert!(
                PaperFlightController::new(&edge).is_ok(),
                "{:?}",
                edge.flatness
            );
        }
    });
}

/// Each plausibility bound that is not finite and positive is rejected by name, at
/// construction and when changed in flight (which then leaves the bounds as they were).
#[test]
fn input_bound_conditions() {
    use kestrel::{InputBound, InputBounds};
    let good = InputBounds::<f64>::default();
    assert_eq!(good.validate(), Ok(()));
    for (bound, bad) in [f64::NAN, 0.0, -1.0, f64::INFINITY]
        .into_iter()
        .flat_map(|x| {
            [
                (
                    InputBound::Position,
                    InputBounds {
                        position: x,
                        ..good
                    },
                ),
                (
                    InputBound::Velocity,
                    InputBounds {
                        velocity: x,
                        ..good
                    },
                ),
                (InputBound::Angle, InputBounds { angle: x, ..good }),
                (InputBound::Yaw, InputBounds { yaw: x, ..good }),
                (InputBound::Rate, InputBounds { rate: x, ..good }),
            ]
        })
    {
        assert_eq!(
            bad.validate(),
            Err(CascadeError::InvalidInputBounds(bound)),
            "{bad:?}"
        );
    }
    with_large_stack(move || {
        let mut c = Box::new(PaperFlightController::new(&flight()).unwrap());
        let bad = InputBounds {
            rate: f64::NAN,
            ..good
        };
        assert_eq!(
            c.set_input_bounds(bad),
            Err(CascadeError::InvalidInputBounds(InputBound::Rate))
        );
        assert_eq!(*c.input_bounds(), good);
        let tighter = InputBounds { rate: 10.0, ..good };
        c.set_input_bounds(tighter).unwrap();
        assert_eq!(*c.input_bounds(), tighter);
    });
}
