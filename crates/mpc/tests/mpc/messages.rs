//! The errors a user reads: every message is distinct, a rejected setting names its field
//! as a settings file spells it, and a tick's fault says what was applied instead.

use kestrel_mpc::{AttitudeReference, Saturation};
use kestrel_mpc::{
    EstimatorError, EstimatorField, FlatnessError, FlatnessFault, MpcError, MpcFault,
    MpcSettingsError, Weight,
};
use kestrel_qp::QpError;
use nalgebra::Vector3;

fn assert_distinct(messages: &[String]) {
    for (i, a) in messages.iter().enumerate() {
        assert!(!a.trim().is_empty(), "empty message");
        for b in &messages[i + 1..] {
            assert_ne!(a, b, "two errors read the same");
        }
    }
}

#[test]
fn settings_errors_name_their_field() {
    let errors = [
        MpcSettingsError::InvalidSampleTime,
        MpcSettingsError::InvalidWeight(Weight::Position),
        MpcSettingsError::InvalidWeight(Weight::Velocity),
        MpcSettingsError::InvalidWeight(Weight::Acceleration),
        MpcSettingsError::InvalidWeight(Weight::AccelerationIncrement),
        MpcSettingsError::InvalidAccelerationLimits,
        MpcSettingsError::InvalidRateLimit,
        MpcSettingsError::InvalidIterationBudget,
        MpcSettingsError::HessianNotPositiveDefinite,
        MpcSettingsError::Solver(QpError::NotFactorized),
    ];
    let mut messages = Vec::new();
    for e in errors {
        let text = e.to_string();
        match e.field() {
            Some(field) => assert!(text.contains(field), "{text} does not name {field}"),
            None => assert!(
                matches!(
                    e,
                    MpcSettingsError::HessianNotPositiveDefinite | MpcSettingsError::Solver(_)
                ),
                "{e:?} names no field"
            ),
        }
        messages.push(text);
    }
    assert_distinct(&messages);
    assert_eq!(
        MpcSettingsError::InvalidWeight(Weight::AccelerationIncrement).field(),
        Some("acceleration_increment_weight")
    );
    // The solver's own message is carried through.
    assert!(messages[9].ends_with(&QpError::NotFactorized.to_string()));
}

#[test]
fn tick_faults_read_differently_and_say_what_was_applied() {
    let errors = [
        MpcError::NonFiniteState,
        MpcError::NonFiniteReference,
        MpcError::NonFiniteLastAcceleration,
        MpcError::InputOverflow,
        MpcError::SolverFailure,
        MpcError::BudgetExhausted,
        MpcError::NotConfigured,
    ];
    let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
    assert_distinct(&messages);
    assert!(messages[5].contains("budget"));
    assert!(messages[6].contains("zero command"));
    let fault = MpcFault {
        error: MpcError::SolverFailure,
        safe_acceleration: Vector3::<f64>::zeros(),
    };
    let text = fault.to_string();
    assert!(
        text.contains(&messages[4]) && text.contains("hover command"),
        "{text}"
    );
}

#[test]
fn flatness_errors_name_their_field() {
    let errors = [
        FlatnessError::InvalidMass,
        FlatnessError::InvalidGravity,
        FlatnessError::InvalidTiltLimit,
        FlatnessError::InvalidThrustLimits,
        FlatnessError::InvalidVerticalFloor,
        FlatnessError::InvalidSampleTime,
        FlatnessError::InvalidFilterTimeConstant,
        FlatnessError::NonFiniteInput,
    ];
    let mut messages = Vec::new();
    for e in errors {
        let text = e.to_string();
        if let Some(field) = e.field() {
            assert!(text.contains(field), "{text} does not name {field}");
        } else {
            assert_eq!(e, FlatnessError::NonFiniteInput);
        }
        messages.push(text);
    }
    assert_distinct(&messages);
    let fault = FlatnessFault {
        error: FlatnessError::NonFiniteInput,
        safe_reference: AttitudeReference::<f32> {
            hover_relative_thrust: 0.0,
            total_thrust: 1.0,
            roll: 0.0,
            pitch: 0.0,
            yaw: 0.0,
            roll_rate: 0.0,
            pitch_rate: 0.0,
            yaw_rate: 0.0,
            achieved_acceleration: Vector3::zeros(),
            saturation: Saturation::default(),
        },
    };
    let text = fault.to_string();
    assert!(
        text.contains(&messages[7]) && text.contains("hover reference"),
        "{text}"
    );
}

#[test]
fn estimator_errors_name_their_field() {
    let fields = [
        EstimatorField::PositionStd,
        EstimatorField::VelocityStd,
        EstimatorField::AccelerationStd,
        EstimatorField::DisturbanceRateStd,
        EstimatorField::DisturbanceLimit,
    ];
    let mut messages: Vec<String> = fields
        .iter()
        .map(|&f| {
            let text = EstimatorError::InvalidSetting(f).to_string();
            assert!(text.contains(f.name()), "{text} does not name {}", f.name());
            text
        })
        .collect();
    messages.push(EstimatorError::InvalidSampleTime.to_string());
    messages.push(EstimatorError::Gain.to_string());
    assert_distinct(&messages);
}
