//! The errors a user reads: every message is distinct, and a rejected setting names its
//! field as a settings file spells it, with what the field must satisfy.

use kestrel_qp::{QpError, QpSetting};

const SETTINGS: [QpSetting; 12] = [
    QpSetting::ActiveSetMaxIterations,
    QpSetting::PrimalTolerance,
    QpSetting::DualTolerance,
    QpSetting::DependenceTolerance,
    QpSetting::Rho,
    QpSetting::Sigma,
    QpSetting::Alpha,
    QpSetting::AdmmMaxIterations,
    QpSetting::CheckInterval,
    QpSetting::EpsAbs,
    QpSetting::EpsRel,
    QpSetting::EpsPrimalInfeasible,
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
        let text = QpError::InvalidSettings(s).to_string();
        let field = s.field();
        assert!(
            field.starts_with("active_set.") || field.starts_with("admm."),
            "{field}"
        );
        assert!(text.contains(field), "{text} does not name {field}");
        assert!(text.contains(s.requirement()), "{text}");
        assert!(text.starts_with("invalid QP solver setting: "), "{text}");
        messages.push(text);
    }
    assert_distinct(&messages);
    assert_eq!(QpSetting::Alpha.requirement(), "must be in (0, 2)");
    assert_eq!(
        QpSetting::DependenceTolerance.requirement(),
        "must be finite, in (0, 1)"
    );
    assert_eq!(QpSetting::CheckInterval.requirement(), "must be at least 1");
    assert_eq!(QpSetting::EpsRel.requirement(), "must be finite and > 0");
}

#[test]
fn every_data_error_reads_differently() {
    let errors = [
        QpError::NonFiniteHessian,
        QpError::NonFiniteConstraintMatrix,
        QpError::HessianNotSymmetric,
        QpError::HessianNotPositiveDefinite,
        QpError::AdmmFactorizationFailed,
        QpError::NonFiniteLinearCost,
        QpError::NonFiniteBound,
        QpError::NotFactorized,
        QpError::InvalidSettings(QpSetting::Rho),
    ];
    let messages: Vec<String> = errors.iter().map(ToString::to_string).collect();
    assert_distinct(&messages);
    assert!(messages[0].contains("Hessian") && messages[0].contains("not finite"));
    assert!(messages[1].contains("constraint matrix"));
    assert!(messages[5].contains("linear cost"));
    assert!(messages[7].contains("no factorized problem"));
    let source: &dyn core::error::Error = &errors[0];
    assert!(source.source().is_none());
}
