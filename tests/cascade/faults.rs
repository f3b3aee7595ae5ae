//! Bad input and faults: the cascade fed NaN, infinities and huge values in each measured
//! field and in the reference, a NaN attitude with an overflowing gyroscopic term, and
//! arbitrary bit patterns.
//!
//! Every case checks the same contract (`kestrel::FlightController::step`): no panic, a
//! finite command on every tick, the fault reported in `Faults`, and recovery once the input
//! is good again (no faults, a sensible command, tracking resumes). The arbitrary-bit
//! properties at the end only check for a finite command.
//! One perturbed field of an otherwise valid input (`one_field_case`: at, just inside and
//! just outside each `InputBounds` limit, far beyond it, non-finite) is in
//! `tests/cascade/faults_bounds.rs`; QP iteration caps and contradictory settings are in
//! `tests/cascade/faults_settings.rs`. Recovery that needs dynamics (frozen and jumping
//! references, attitudes near the Euler singularity) is checked in closed loop against
//! `kestrel_plant::Quadrotor` in `tests/cascade/flight_faults.rs`; the MPC's and the QP
//! solvers' own cases are in their crates (`crates/mpc/tests/mpc/faults.rs`,
//! `crates/qp/tests/qp/faults.rs`).

use kestrel::kestrel_asmc::AsmcError;
use kestrel::kestrel_mpc::{FlatnessError, MpcError};
use kestrel::{
    CascadeSettings, ControllerKind, PaperFlightController, Reference, ReferencePreview, State,
};
use nalgebra::{RealField, Vector3};
use proptest::prelude::*;

use crate::common::faults::*;
use crate::common::*;

/// Feeds `value` in `field` for one outer period (20 inner ticks), starting on an outer
/// tick after one nominal outer period, and checks finiteness and the reported fault on
/// every corrupted tick; then checks recovery at rest.
fn non_finite_measurement_case(kind: ControllerKind, value: f64) {
    for field in Field::ALL {
        let mut c = controller::<f64>(kind);
        let good = State::hover_at(hover_point());
        let reference = Ref64::hold(hover_point(), 0.0);
        for _ in 0..TICKS_PER_OUTER {
            assert!(c.step(&good, &reference).faults.is_empty());
        }
        let mut bad = good;
        field.set(&mut bad, value);
        for k in 0..TICKS_PER_OUTER {
            let out = c.step(&bad, &reference);
            let what = format!("{kind:?} {field:?} = {value}, tick {k}");
            assert_finite(&out, &what);
            match field {
                Field::Position(_) | Field::Velocity(_) => {
                    // The outer loop sees the bad state on its tick and holds the fault for
                    // its period; the safe acceleration is hover.
                    assert_eq!(out.faults.mpc, Some(MpcError::NonFiniteState), "{what}");
                    assert_eq!(out.outer.acceleration, Vector3::zeros(), "{what}");
                    assert_eq!(out.command.thrust, 0.0, "{what}: hover thrust expected");
                    assert_eq!(out.faults.attitude, None, "{what}");
                }
                Field::Attitude(_) => {
                    assert_eq!(
                        out.faults.attitude,
                        Some(AsmcError::NonFiniteAttitude),
                        "{what}"
                    );
                    assert!(out.faults.mpc.is_none(), "{what}");
                    // τ = C(ω) = 0 at zero body rate.
                    assert_eq!(out.command.torque, Vector3::zeros(), "{what}");
                }
                Field::BodyRate(_) => {
                    assert_eq!(
                        out.faults.attitude,
                        Some(AsmcError::NonFiniteBodyRate),
                        "{what}"
                    );
                    assert!(out.faults.mpc.is_none(), "{what}");
                    assert_eq!(out.command.torque, Vector3::zeros(), "{what}");
                }
            }
        }
        assert_recovers_at_rest(
            &mut c,
            3 * TICKS_PER_OUTER,
            &format!("{kind:?} {field:?} = {value}"),
        );
    }
}

#[test]
fn nan_in_each_measured_field_is_reported_and_recovered() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            non_finite_measurement_case(kind, f64::NAN);
        }
    });
}

#[test]
fn positive_infinity_in_each_measured_field_is_reported_and_recovered() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            non_finite_measurement_case(kind, f64::INFINITY);
        }
    });
}

#[test]
fn negative_infinity_in_each_measured_field_is_reported_and_recovered() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            non_finite_measurement_case(kind, f64::NEG_INFINITY);
        }
    });
}

#[test]
fn nan_measurement_in_f32_is_reported_and_recovered() {
    with_large_stack(|| {
        for field in Field::ALL {
            let mut c = controller::<f32>(ControllerKind::Asmc);
            let good = State::hover_at(hover_point::<f32>());
            let reference = Reference::<f32, { kestrel::PAPER_HORIZON }>::hold(hover_point(), 0.0);
            let mut bad = good;
            field.set(&mut bad, f32::NAN);
            for _ in 0..TICKS_PER_OUTER {
                let out = c.step(&bad, &reference);
                assert_finite(&out, &format!("f32 {field:?}"));
                assert!(!out.faults.is_empty(), "f32 {field:?}: no fault reported");
            }
            for _ in 0..2 * TICKS_PER_OUTER {
                let out = c.step(&good, &reference);
                assert!(out.faults.is_empty(), "f32 {field:?}: {:?}", out.faults);
                assert!(out.command.torque.norm() < 1e-3 && out.command.thrust.abs() < 1e-3);
            }
        }
    });
}

fn non_finite_reference_case(value: f64) {
    for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
        for field in RefField::ALL {
            let mut c = controller::<f64>(kind);
            let state = State::hover_at(hover_point());
            let mut bad = Ref64::hold(hover_point(), 0.0);
            field.set(&mut bad, value);
            for k in 0..TICKS_PER_OUTER {
                let out = c.step(&state, &bad);
                let what = format!("{kind:?} reference {field:?} = {value}, tick {k}");
                assert_finite(&out, &what);
                match field {
                    RefField::Position(..) | RefField::Velocity(..) => {
                        assert_eq!(out.faults.mpc, Some(MpcError::NonFiniteReference), "{what}");
                    }
                    RefField::Yaw | RefField::YawRate => {
                        assert_eq!(
                            out.faults.flatness,
                            Some(FlatnessError::NonFiniteInput),
                            "{what}"
                        );
                    }
                }
            }
            assert_recovers_at_rest(
                &mut c,
                3 * TICKS_PER_OUTER,
                &format!("{kind:?} reference {field:?} = {value}"),
            );
        }
    }
}

#[test]
fn nan_in_the_reference_is_reported_and_recovered() {
    with_large_stack(|| {
        non_finite_reference_case(f64::NAN);
    });
}

#[test]
fn infinite_reference_is_reported_and_recovered() {
    with_large_stack(|| {
        non_finite_reference_case(f64::INFINITY);
        non_finite_reference_case(f64::NEG_INFINITY);
    });
}

/// Huge but finite values in one measured field for one outer period.
///
/// The contract: a finite command and the field's `InputFault` on every tick, and at rest
/// on good input afterwards the controller is nominal again (no faults, hover command, gain
/// not wound up) after one outer period.
fn huge_measurement_case(settings: CascadeSettings<f64>, fields: &[Field], value: f64) {
    let kind = settings.kind();
    for &field in fields {
        let mut c = PaperFlightController::new(&settings).unwrap();
        let good = State::hover_at(hover_point());
        let reference = Ref64::hold(hover_point(), 0.0);
        let mut bad = good;
        field.set(&mut bad, value);
        for k in 0..TICKS_PER_OUTER {
            let out = c.step(&bad, &reference);
            let what = format!("{kind:?} {field:?} = {value}, tick {k}");
            assert_finite(&out, &what);
            let fault = Input::State(field).beyond_fault();
            assert_eq!(out.faults.input, Some(fault), "{what}: {:?}", out.faults);
        }
        // One outer period to settle the rate filter, then nominal.
        for _ in 0..TICKS_PER_OUTER {
            let out = c.step(&good, &reference);
            assert_finite(&out, &format!("{kind:?} {field:?} = {value}, settling"));
        }
        assert_recovers_at_rest(
            &mut c,
            2 * TICKS_PER_OUTER,
            &format!("{kind:?} {field:?} = {value}"),
        );
    }
}

#[test]
fn huge_translational_measurement_gives_the_safe_hover_command() {
    with_large_stack(|| {
        for kind in [ControllerKind::Asmc, ControllerKind::Smc] {
            for value in [1e30, -1e30] {
                for field in [
                    Field::Position(0),
                    Field::Position(2),
                    Field::Velocity(1),
                    Field::Velocity(2),
                ] {
                    let mut c = controller::<f64>(kind);
                    let mut bad = State::hover_at(hover_point());
                    field.set(&mut bad, value);
                    let out = c.step(&bad, &Ref64::hold(hover_point(), 0.0));
                    assert_finite(&out, &format!("{field:?} = {value}"));
                    // Beyond the plausibility bound: the input fault, and the MPC's safe
                    // (hover) acceleration instead of a QP on the absurd state.
                    let fault = Input::State(field).beyond_fault();
                    assert_eq!(out.faults.input, Some(fault), "{field:?} = {value}");
                    assert_eq!(out.outer.mpc, None, "{field:?} = {value}: the QP ran");
                    assert_eq!(
                        out.outer.acceleration,
                        Vector3::zeros(),
                        "{field:?} = {value}"
                    );
                    // The thrust stays within the flatness range [0.1, 2] m g.
                    let m_g = 1.504 * 9.81;
                    assert!(
                        out.command.thrust >= -0.9 * m_g - 1e-9 && out.command.thrust <= m_g + 1e-9,
                        "{field:?} = {value}: U_z = {}",
                        out.command.thrust
                    );
                }
            }
        }
    });
}

#[test]
fn huge_measurement_smc_recovers() {
    with_large_stack(|| {
        let smc = paper(ControllerKind::Smc);
        huge_measurement_case(smc, &Field::ALL, 1e30);
        huge_measurement_case(smc, &Field::ALL, -1e30);
    });
}

#[test]
fn huge_position_velocity_attitude_asmc_recovers() {
    with_large_stack(|| {
        let fields: Vec<Field> = Field::ALL
            .into_iter()
            .filter(|f| !matches!(f, Field::BodyRate(_)))
            .collect();
        let asmc = paper(ControllerKind::Asmc);
        huge_measurement_case(asmc, &fields, 1e30);
        huge_measurement_case(asmc, &fields, -1e30);
    });
}

#[test]
fn huge_measurement_asmc_with_flight_safeguards_recovers() {
    with_large_stack(|| {
        // Leakage and the projection bound of `Adaptation::flight` cap the estimates, so
        // even an absurd body rate cannot wind the gain up for good.
        huge_measurement_case(flight_asmc(), &Field::ALL, 1e30);
        huge_measurement_case(flight_asmc(), &Field::ALL, -1e30);
    });
}

/// The paper's adaptation has no leakage, so an absurd body rate fed to it would wind its
/// gain up for good; the plausibility bound rejects the rate first and the gain stays.
#[test]
fn huge_body_rate_is_rejected_before_it_winds_up_the_paper_adaptation() {
    with_large_stack(|| {
        huge_measurement_case(paper(ControllerKind::Asmc), &[Field::BodyRate(0)], 1e30);
    });
}

#[test]
fn huge_measurement_is_reported() {
    with_large_stack(|| {
        // A body rate of 1e30 rad/s or an attitude of 1e30 rad is no measurement of a
        // flying vehicle; the cascade should say so rather than act on it silently.
        for field in Field::ALL {
            let mut c = controller::<f64>(ControllerKind::Asmc);
            let mut bad = State::hover_at(hover_point());
            field.set(&mut bad, 1e30);
            let out = c.step(&bad, &Ref64::hold(hover_point(), 0.0));
            assert_eq!(
                out.faults.input,
                Some(Input::State(field).beyond_fault()),
                "{field:?} = 1e30: {:?}",
                out.faults
            );
        }
    });
}

fn huge_reference_case(settings: CascadeSettings<f64>, fields: &[RefField], value: f64) {
    let kind = settings.kind();
    for &field in fields {
        let mut c = PaperFlightController::new(&settings).unwrap();
        let state = State::hover_at(hover_point());
        let mut bad = Ref64::hold(hover_point(), 0.0);
        field.set(&mut bad, value);
        for k in 0..TICKS_PER_OUTER {
            let out = c.step(&state, &bad);
            let what = format!("{kind:?} reference {field:?} = {value}, tick {k}");
            assert_finite(&out, &what);
            let fault = Some(kestrel::InputFault::Reference);
            assert_eq!(out.faults.input, fault, "{what}: {:?}", out.faults);
            // The outer loop's safe acceleration.
            assert_eq!(out.outer.acceleration, Vector3::zeros(), "{what}");
        }
        for _ in 0..TICKS_PER_OUTER {
            let out = c.step(&state, &Ref64::hold(hover_point(), 0.0));
            assert_finite(&out, "settling");
        }
        assert_recovers_at_rest(
            &mut c,
            2 * TICKS_PER_OUTER,
            &format!("{kind:?} reference {field:?} = {value}"),
        );
    }
}

#[test]
fn huge_reference_smc_recovers() {
    with_large_stack(|| {
        let smc = paper(ControllerKind::Smc);
        huge_reference_case(smc, &RefField::ALL, 1e30);
        huge_reference_case(smc, &RefField::ALL, -1e30);
    });
}

#[test]
fn huge_reference_asmc_recovers() {
    with_large_stack(|| {
        let fields: Vec<RefField> = RefField::ALL
            .into_iter()
            .filter(|f| !matches!(f, RefField::YawRate))
            .collect();
        let asmc = paper(ControllerKind::Asmc);
        huge_reference_case(asmc, &fields, 1e30);
        huge_reference_case(asmc, &fields, -1e30);
        huge_reference_case(flight_asmc(), &RefField::ALL, 1e30);
        huge_reference_case(flight_asmc(), &RefField::ALL, -1e30);
    });
}

/// As for the body rate: an absurd yaw-rate reference is rejected before the paper's
/// adaptation sees it.
#[test]
fn huge_yaw_rate_reference_is_rejected_before_it_winds_up_the_paper_adaptation() {
    with_large_stack(|| {
        huge_reference_case(paper(ControllerKind::Asmc), &[RefField::YawRate], 1e30);
    });
}

/// ω × Jω of the QDrone2 overflows for this body rate (the attitude loop's gyroscopic
/// term, eq. (17)).
fn gyroscopic_term_overflows<T: RealField + Copy>(body_rate: &Vector3<T>) -> bool {
    let inertia = kestrel::Vehicle::<T>::qdrone2().inertia;
    let c = body_rate.cross(&inertia.component_mul(body_rate));
    body_rate.iter().all(|x| x.is_finite()) && !c.iter().all(|x| x.is_finite())
}

#[test]
fn nan_attitude_with_huge_body_rate_gives_a_finite_torque() {
    with_large_stack(|| {
        let mut c = controller::<f64>(ControllerKind::Smc);
        let mut bad = State::hover_at(hover_point());
        bad.attitude.x = f64::NAN;
        bad.body_rate = Vector3::repeat(1e200);
        assert!(gyroscopic_term_overflows(&bad.body_rate));
        let out = c.step(&bad, &Ref64::hold(hover_point(), 0.0));
        // The cascade rejects the implausible body rate before the attitude law runs.
        assert_eq!(out.faults.input, Some(kestrel::InputFault::BodyRate));
        assert_eq!(out.faults.attitude, Some(AsmcError::RejectedInput));
        assert_finite(&out, "η = NaN, ω = 1e200");
    });
}

#[test]
fn implausible_attitude_does_not_mask_an_implausible_position() {
    with_large_stack(|| {
        let mut c = controller::<f64>(ControllerKind::Asmc);
        let mut bad = State::hover_at(hover_point());
        bad.attitude.x = 1e4; // beyond the default 1e3 rad
        bad.position.x = 1e6; // beyond the default 1e4 m
        let out = c.step(&bad, &Ref64::hold(hover_point(), 0.0));
        assert!(out.outer_ran);
        // Both checks apply: the attitude loop gives zero torque, and the outer loop does
        // not run the QP on the implausible position (its safe acceleration instead).
        assert_eq!(out.faults.input, Some(kestrel::InputFault::Attitude));
        assert_eq!(out.outer.mpc, None);
        assert_eq!(out.outer.acceleration, Vector3::zeros());
        assert_eq!(out.command.torque, Vector3::zeros());
        // The outer loop used alone reports its own fault.
        let (outer, _) = c.split_mut();
        let alone = outer.tick(&bad, &Ref64::hold(hover_point(), 0.0));
        assert_eq!(alone.faults.input, Some(kestrel::InputFault::Position));
        assert_eq!(alone.decision.mpc, None);
    });
}

// ---------------------------------------------------------------------------------------
// Arbitrary bit patterns.

fn any_f64() -> impl Strategy<Value = f64> {
    any::<u64>().prop_map(f64::from_bits)
}

fn any_f32() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

/// Mostly ordinary values, some special: so that a case mixes good and bad fields.
fn mixed_f64() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => -10.0..10.0_f64,
        1 => any_f64(),
        1 => prop::sample::select(vec![
            f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1e30, -1e30, f64::MAX, f64::MIN,
            f64::MIN_POSITIVE, -0.0, 1e-300,
        ]),
    ]
}

fn state_from(values: &[f64]) -> State<f64> {
    let v = |i: usize| Vector3::new(values[i], values[i + 1], values[i + 2]);
    State {
        position: v(0),
        velocity: v(3),
        attitude: v(6),
        body_rate: v(9),
    }
}

fn reference_from(values: &[f64]) -> Ref64 {
    // 2 + 2·3·N values: yaw, yaw rate, then the preview.
    let n = kestrel::PAPER_HORIZON;
    Ref64 {
        preview: ReferencePreview::from_fn(|i| {
            let p = 2 + 6 * i;
            let _ = n;
            (
                Vector3::new(values[p], values[p + 1], values[p + 2]),
                Vector3::new(values[p + 3], values[p + 4], values[p + 5]),
            )
        }),
        yaw: values[0],
        yaw_rate: values[1],
    }
}

const REFERENCE_VALUES: usize = 2 + 6 * kestrel::PAPER_HORIZON;

proptest! {
    #![proptest_config(kestrel_oracle::seeded::config(64))]

    /// Raw bit patterns in every measured and reference field, for a few ticks including an
    /// outer one, then good input: the command is finite on every tick.
    #[test]
    fn arbitrary_bits_give_a_finite_command(
        state in prop::collection::vec(any_f64(), 12),
        reference in prop::collection::vec(any_f64(), REFERENCE_VALUES),
        asmc in any::<bool>(),
    ) {
        with_large_stack(move || {
            let kind = if asmc { ControllerKind::Asmc } else { ControllerKind::Smc };
            let mut c = controller::<f64>(kind);
            let state = state_from(&state);
            let reference = reference_from(&reference);
            for _ in 0..3 {
                let out = c.step(&state, &reference);
                assert!(finite(&out), "{:?}", out.command);
            }
            let good = State::hover_at(hover_point());
            let hold = Ref64::hold(hover_point(), 0.0);
            for _ in 0..2 * TICKS_PER_OUTER {
                let out = c.step(&good, &hold);
                assert!(finite(&out), "{:?}", out.command);
            }
        });
    }

    /// A mix of ordinary and extreme values, changing every tick, over two outer periods.
    #[test]
    fn mixed_values_every_tick_give_a_finite_command(
        ticks in prop::collection::vec(
            (
                prop::collection::vec(mixed_f64(), 12),
                prop::collection::vec(mixed_f64(), REFERENCE_VALUES),
            ),
            2 * TICKS_PER_OUTER,
        ),
        asmc in any::<bool>(),
    ) {
        with_large_stack(move || {
            let kind = if asmc { ControllerKind::Asmc } else { ControllerKind::Smc };
            let mut c = controller::<f64>(kind);
            for (state, reference) in &ticks {
                let state = state_from(state);
                let out = c.step(&state, &reference_from(reference));
                assert!(finite(&out), "{:?}", out.command);
            }
        });
    }

    /// The f32 build that flies, fed raw f32 bit patterns.
    #[test]
    fn arbitrary_bits_give_a_finite_command_in_f32(
        state in prop::collection::vec(any_f32(), 12),
        reference in prop::collection::vec(any_f32(), REFERENCE_VALUES),
    ) {
        with_large_stack(move || {
            let mut c = controller::<f32>(ControllerKind::Asmc);
            let v = |i: usize| Vector3::new(state[i], state[i + 1], state[i + 2]);
            let measured = State {
                position: v(0),
                velocity: v(3),
                attitude: v(6),
                body_rate: v(9),
            };
            let r = Reference::<f32, { kestrel::PAPER_HORIZON }> {
                preview: ReferencePreview::from_fn(|i| {
                    let p = 2 + 6 * i;
                    (
                        Vector3::new(reference[p], reference[p + 1], reference[p + 2]),
                        Vector3::new(reference[p + 3], reference[p + 4], reference[p + 5]),
                    )
                }),
                yaw: reference[0],
                yaw_rate: reference[1],
            };
            for _ in 0..3 {
                let out = c.step(&measured, &r);
                assert!(finite(&out), "{:?}", out.command);
            }
        });
    }
}
