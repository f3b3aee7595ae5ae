//! The errors a user of the cascade reads: every message is distinct, a rejected setting
//! names its field, and a wrapped error carries the inner one's message.

use kestrel::kestrel_asmc::{AsmcError, Setting};
use kestrel::kestrel_mpc::{EstimatorError, FlatnessError, MpcSettingsError};
use kestrel::{CascadeError, ControllerKind, InputBound, InputFault};

fn assert_distinct(messages: &[String]) {
    for (i, a) in messages.iter().enumerate() {
        assert!(!a.trim().is_empty(), "empty message");
        for b in &messages[i + 1..] {
            assert_ne!(a, b, "two errors read the same");
        }
    }
}

#[test]
fn cascade_errors_read_differently_and_carry_the_inner_message() {
    let inner_mpc = MpcSettingsError::InvalidRateLimit;
    let inner_flatness = FlatnessError::InvalidTiltLimit;
    let inner_attitude = AsmcError::InvalidSetting(Setting::K1);
    let inner_estimator = EstimatorError::InvalidSampleTime;
    let errors = [
        CascadeError::Mpc(inner_mpc),
        CascadeError::Flatness(inner_flatness),
        CascadeError::Attitude(inner_attitude),
        CascadeError::ZeroInnerTicks,
        CascadeError::InconsistentLimits,
        CascadeError::InvalidInputBounds(InputBound::Position),
        CascadeError::InvalidInputBounds(InputBound::Velocity),
        CascadeError::InvalidInputBounds(InputBound::Angle),
        CascadeError::InvalidInputBounds(InputBound::Yaw),
        CascadeError::InvalidInputBounds(InputBound::Rate),
        CascadeError::Estimator(inner_estimator),
        CascadeError::InvalidRotorLimits,
        CascadeError::InvalidDelays,
        CascadeError::InvalidTorqueObserver,
        CascadeError::NotConfigured,
    ];
    let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
    assert_distinct(&messages);
    assert!(messages[0].starts_with("MPC: ") && messages[0].ends_with(&inner_mpc.to_string()));
    assert!(messages[1].ends_with(&inner_flatness.to_string()));
    assert!(messages[2].ends_with(&inner_attitude.to_string()) && messages[2].contains("k1"));
    assert!(messages[3].contains("inner_ticks_per_outer"));
    for (text, bound) in messages[5..10].iter().zip([
        InputBound::Position,
        InputBound::Velocity,
        InputBound::Angle,
        InputBound::Yaw,
        InputBound::Rate,
    ]) {
        assert!(
            text.contains(bound.field()),
            "{text} does not name {}",
            bound.field()
        );
    }
    assert_eq!(messages[10], inner_estimator.to_string());
    assert!(messages[11].contains("rotors.thrust_min") && messages[11].contains("thrust_max"));
    assert!(messages[12].contains("delays.latency"));
    assert!(messages[13].contains("torque_observer.bandwidth"));
    assert!(messages[14].contains("reinit"));
}

#[test]
fn input_faults_read_differently() {
    let faults = [
        InputFault::Position,
        InputFault::Velocity,
        InputFault::Attitude,
        InputFault::BodyRate,
        InputFault::Reference,
        InputFault::StaleMeasurement,
        InputFault::StaleSetpoint,
        InputFault::TimeStep,
    ];
    let messages: Vec<String> = faults.iter().map(ToString::to_string).collect();
    assert_distinct(&messages);
    assert!(messages[0].contains("position") && messages[3].contains("body rate"));
}

#[test]
fn controller_kinds_print_the_papers_labels() {
    assert_eq!(ControllerKind::Asmc.to_string(), "MPC–ASMC");
    assert_eq!(ControllerKind::Smc.to_string(), "MPC–SMC");
}
