//! The latency prediction and the torque observer against the formulas they implement,
//! with a different value on every axis (a swapped axis or operator shows).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use super::Predictor;
use kestrel_core::{State, euler_rate_map};
use nalgebra::Vector3;

const INERTIA: [f64; 3] = [0.011, 0.013, 0.021];

fn predictor(latency: f64, bandwidth: f64) -> Predictor<f64> {
    let delays = crate::Delays {
        latency,
        motor_time_constant: 0.0,
    };
    let observer = crate::TorqueObserver {
        bandwidth,
        limit: 50.0,
    };
    Predictor::new(&delays, &observer, 0.001, &Vector3::from(INERTIA))
}

#[test]
fn the_prediction_is_the_rate_and_attitude_moved_over_the_latency() {
    let latency = 0.004;
    let mut p = predictor(latency, 0.0);
    let torque = Vector3::new(0.02, -0.03, 0.015);
    // No motor lag: the modelled torque is the command.
    p.advance(&torque);
    let measured = State {
        attitude: Vector3::new(0.1, -0.2, 0.3),
        body_rate: Vector3::new(0.5, -0.4, 0.25),
        ..State::hover_at(Vector3::new(1.0, 2.0, 3.0))
    };
    let got = p.predict(&measured);
    let inertia = Vector3::from(INERTIA);
    let rate = measured.body_rate + torque.component_div(&inertia) * latency;
    let mean = (measured.body_rate + rate) / 2.0;
    let attitude = measured.attitude + euler_rate_map(&measured.attitude).unwrap() * mean * latency;
    assert!(
        (got.body_rate - rate).amax() < 1e-15,
        "{} vs {rate}",
        got.body_rate
    );
    assert!(
        (got.attitude - attitude).amax() < 1e-15,
        "{} vs {attitude}",
        got.attitude
    );
    assert_eq!(got.position, measured.position);
    // The step is not trivially small: every axis moved by more than rounding.
    assert!(
        (got.body_rate - measured.body_rate)
            .iter()
            .all(|d| d.abs() > 1e-3)
    );
    assert!(
        (got.attitude - measured.attitude)
            .iter()
            .all(|d| d.abs() > 1e-4)
    );
}

#[test]
fn an_observer_step_is_the_luenberger_update() {
    let (dt, l) = (0.001, 40.0);
    let mut p = predictor(0.0, l);
    let torque = Vector3::new(0.02, -0.03, 0.015);
    p.advance(&torque);
    let inertia = Vector3::from(INERTIA);
    let w0 = Vector3::new(0.5, -0.4, 0.25);
    // The first measurement starts the estimate at the rate itself.
    let first = p.observe(&w0, dt);
    let gyro = |w: &Vector3<f64>| {
        let jw = w.component_mul(&inertia);
        w.cross(&jw)
    };
    let model = |w: &Vector3<f64>| (torque - gyro(w)).component_div(&inertia);
    let estimate = w0 + model(&w0) * dt;
    assert!(
        (p.rate_estimate - estimate).amax() < 1e-15,
        "{}",
        p.rate_estimate
    );
    assert_eq!(first, Vector3::zeros());
    // The next two: the error between the measured rate and the estimate drives both, and
    // from the third on the estimate also carries the disturbance of the step before.
    let (mut estimate, mut d) = (estimate, Vector3::zeros());
    for w in [
        Vector3::new(0.52, -0.37, 0.2),
        Vector3::new(0.49, -0.41, 0.27),
    ] {
        let correction = p.observe(&w, dt);
        let error = w - estimate;
        estimate += (model(&w) + d + error * 2.0 * l) * dt;
        d += error * l * l * dt;
        assert!(
            (p.rate_estimate - estimate).amax() < 1e-14,
            "{} vs {estimate}",
            p.rate_estimate
        );
        assert!(
            (p.disturbance - d).amax() < 1e-14,
            "{} vs {d}",
            p.disturbance
        );
        assert!((correction + d.component_mul(&inertia)).amax() < 1e-16);
        assert!(d.iter().all(|v| v.abs() > 1e-3), "{d}");
    }
    // A rate or a step that is not finite leaves the observer as it was and corrects
    // nothing.
    let (rate, disturbance) = (p.rate_estimate, p.disturbance);
    let nan = Vector3::new(f64::NAN, -0.4, 0.2);
    assert_eq!(p.observe(&nan, dt), Vector3::zeros());
    assert_eq!(
        p.observe(&Vector3::new(0.49, -0.41, 0.27), f64::INFINITY),
        Vector3::zeros()
    );
    assert_eq!((p.rate_estimate, p.disturbance), (rate, disturbance));
}

#[test]
fn the_observers_disturbance_is_held_within_its_limit() {
    let (dt, l) = (0.001, 400.0);
    let mut p = predictor(0.0, l);
    p.observer_limit = 0.5;
    p.advance(&Vector3::new(0.02, -0.03, 0.015));
    p.observe(&Vector3::zeros(), dt);
    // Rates far from the estimate: the raw update would be ±(400² · 10⁻³ · 5) = ±800.
    for _ in 0..3 {
        p.observe(&Vector3::new(5.0, -5.0, 5.0), dt);
    }
    assert_eq!(p.disturbance, Vector3::new(0.5, -0.5, 0.5));
}
