//! The errors a user reads: every message is distinct, and a rejected setting names its
//! field as a settings file spells it, with what the field must satisfy.

use kestrel_asmc::{AsmcError, Setting};

const SETTINGS: [Setting; 13] = [
    Setting::Lambda,
    Setting::K1,
    Setting::K2,
    Setting::BoundaryLayer,
    Setting::Rho0,
    Setting::Rho1,
    Setting::Rho2,
    Setting::InitialEstimates,
    Setting::UpperBound,
    Setting::Leakage,
    Setting::DeadZone,
    Setting::TorqueLimit,
    Setting::SingularityMargin,
];

fn assert_distinct(messages: &[String]) {
    for (i, a) in messages.iter().enumerate() {
        assert!(!a.trim().is_empty(), "empty message");
        for b in &messages[i + 1..] {
            assert_ne!(a, b, "two errors read the same");
        }
    }
}

#[test]
fn every_setting_error_names_its_field_and_requirement() {
    let mut messages = Vec::new();
    for s in SETTINGS {
        let text = AsmcError::InvalidSetting(s).to_string();
        assert!(
            text.contains(s.field()),
            "{text} does not name {}",
            s.field()
        );
        assert!(text.contains(s.requirement()), "{text}");
        messages.push(text);
    }
    assert_distinct(&messages);
    // Strict and non-strict bounds read differently: k1 must be positive, k2 may be zero.
    assert_eq!(Setting::K1.requirement(), "must be finite and > 0");
    assert_eq!(Setting::K2.requirement(), "must be finite and >= 0");
    assert_eq!(Setting::Rho2.requirement(), "must be finite and >= 0");
    assert_eq!(
        Setting::Leakage.field(),
        "adaptation.safeguard.leakage.sigma"
    );
    assert!(Setting::DeadZone.requirement().contains("boundary_layer"));
    assert!(
        Setting::InitialEstimates
            .requirement()
            .contains("upper_bound")
    );
    assert!(Setting::SingularityMargin.requirement().contains("pi/2"));
}

#[test]
fn every_fault_reads_differently() {
    let faults = [
        AsmcError::InvalidSetting(Setting::K1),
        AsmcError::InvalidInertia,
        AsmcError::NonFiniteAttitude,
        AsmcError::NonFiniteBodyRate,
        AsmcError::NonFiniteReference,
        AsmcError::NonFiniteTorque,
        AsmcError::InvalidTimeStep,
        AsmcError::NearSingularity,
        AsmcError::RejectedInput,
        AsmcError::NotConfigured,
    ];
    let messages: Vec<String> = faults.iter().map(ToString::to_string).collect();
    assert_distinct(&messages);
    assert!(messages[1].contains("inertia"));
    assert!(messages[2].contains("attitude"));
    assert!(messages[3].contains("body rate"));
    assert!(messages[7].contains("singularity"));
    assert!(messages[8].contains("zero torque") && messages[9].contains("zero torque"));
}
