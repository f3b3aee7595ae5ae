//! Bad input and faults: the cascade fed NaN, infinities, huge values, frozen and jumping
//! references, attitudes near the Euler singularity, and QPs that cannot be solved.
//!
//! Every case checks the same contract (`kestrel::FlightController::step`): no panic, a
//! finite command on every tick, the fault reported in `Faults`, and recovery once the input
//! is good again (no faults, a sensible command, tracking resumes). `one_field_case` states
//! it exactly for one perturbed field of an otherwise valid input (at, just inside and just
//! outside each `InputBounds` limit, far beyond it, non-finite); the arbitrary-bit
//! properties at the end only check for a finite command. Recovery that needs
//! dynamics is checked in closed loop against `kestrel_plant::Quadrotor`.
//! Closed-loop recovery is in `tests/flight_faults.rs`; the MPC's and the QP solvers' own
//! cases are in their crates (`crates/mpc/tests/faults.rs`, `crates/qp/tests/faults.rs`).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

use kestrel::kestrel_asmc::{Adaptation, AsmcError, Setting};
use kestrel::kestrel_mpc::{FlatnessError, MpcError, MpcSettingsError, Weight};
use kestrel::kestrel_qp::Status;
use kestrel::{
    CascadeError, CascadeSettings, ControllerKind, PaperFlightController, Reference,
    ReferencePreview, State,
};
use nalgebra::{RealField, Vector3};
use proptest::prelude::*;

mod common;

use common::*;

/// One corrupted field of the measured state.
#[derive(Clone, Copy, Debug)]
enum Field {
    Position(usize),
    Velocity(usize),
    Attitude(usize),
    BodyRate(usize),
}

impl Field {
    const ALL: [Field; 12] = [
        Field::Position(0),
        Field::Position(1),
        Field::Position(2),
        Field::Velocity(0),
        Field::Velocity(1),
        Field::Velocity(2),
        Field::Attitude(0),
        Field::Attitude(1),
        Field::Attitude(2),
        Field::BodyRate(0),
        Field::BodyRate(1),
        Field::BodyRate(2),
    ];

    fn set<T: Copy>(self, state: &mut State<T>, value: T) {
        match self {
            Field::Position(i) => state.position[i] = value,
            Field::Velocity(i) => state.velocity[i] = value,
            Field::Attitude(i) => state.attitude[i] = value,
            Field::BodyRate(i) => state.body_rate[i] = value,
        }
    }
}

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

/// Where a corrupted reference value goes.
#[derive(Clone, Copy, Debug)]
enum RefField {
    /// `preview.position[i][axis]`.
    Position(usize, usize),
    /// `preview.velocity[i][axis]`.
    Velocity(usize, usize),
    Yaw,
    YawRate,
}

impl RefField {
    const ALL: [RefField; 8] = [
        RefField::Position(0, 0),
        RefField::Position(19, 2),
        RefField::Velocity(0, 1),
        RefField::Velocity(10, 0),
        RefField::Position(5, 1),
        RefField::Velocity(19, 2),
        RefField::Yaw,
        RefField::YawRate,
    ];

    fn set(self, reference: &mut Ref64, value: f64) {
        match self {
            RefField::Position(i, a) => reference.preview.position[i][a] = value,
            RefField::Velocity(i, a) => reference.preview.velocity[i][a] = value,
            RefField::Yaw => reference.yaw = value,
            RefField::YawRate => reference.yaw_rate = value,
        }
    }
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

/// The paper preset of `kind`.
fn paper(kind: ControllerKind) -> CascadeSettings<f64> {
    CascadeSettings::paper(kind)
}

/// MPC–ASMC with the flight safeguards of the adaptation (leakage and projection bound).
fn flight_asmc() -> CascadeSettings<f64> {
    let mut s = CascadeSettings::paper(ControllerKind::Asmc);
    s.attitude.adaptation = Adaptation::flight();
    s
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

#[test]
fn qp_iteration_caps_of_the_cascade_settings_bound_the_solve() {
    with_large_stack(|| {
        // A 2 m step needs 26 active-set iterations on the x axis; cap them at 3 per axis
        // and the ADMM fallback at 20: the tick stops at the caps and applies a command in
        // the box (the fallback's answer, reported), instead of iterating on.
        let mut settings = paper(ControllerKind::Asmc);
        settings.qp.active_set.max_iterations = 3;
        settings.qp.admm.max_iterations = 20;
        let mut c = PaperFlightController::<f64>::new(&settings).unwrap();
        let hover = hover_point::<f64>();
        let out = c.step(
            &State::hover_at(hover),
            &Ref64::hold(hover + Vector3::new(2.0, 0.0, 0.0), 0.0),
        );
        let mpc = out
            .outer
            .mpc
            .expect("the capped solve is an answer, not a fault");
        assert_eq!(mpc.active_set_outcome.0, Status::MaxIterations);
        assert!(mpc.active_set_outcome.1 <= 3 * 3, "{mpc:?}");
        assert_eq!(mpc.solver, kestrel::kestrel_qp::SolverKind::Admm);
        assert!(mpc.iterations <= 3 * 20, "{mpc:?}");
        assert!(out.outer.acceleration.x > 0.0 && out.outer.acceleration.amax() <= 4.0 + 1e-9);
        assert!(out.faults.is_empty(), "{:?}", out.faults);

        // A cap of zero is rejected when the cascade is built.
        let mut zero = paper(ControllerKind::Asmc);
        zero.qp.active_set.max_iterations = 0;
        assert!(matches!(
            PaperFlightController::<f64>::new(&zero),
            Err(CascadeError::Mpc(MpcSettingsError::Solver(_)))
        ));
    });
}

#[test]
fn contradictory_cascade_settings_are_rejected_at_construction() {
    with_large_stack(|| {
        let base = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        let build = |edit: &dyn Fn(&mut CascadeSettings<f64>)| {
            let mut s = base;
            edit(&mut s);
            PaperFlightController::<f64>::new(&s).err()
        };
        assert_eq!(
            build(&|s| s.inner_ticks_per_outer = 0),
            Some(CascadeError::ZeroInnerTicks)
        );
        assert_eq!(
            build(&|s| s.mpc.acceleration_min = [5.0, -4.0, -4.0]),
            Some(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(
            build(&|s| s.mpc.acceleration_max[2] = f64::NAN),
            Some(CascadeError::Mpc(
                MpcSettingsError::InvalidAccelerationLimits
            ))
        );
        assert_eq!(
            build(&|s| s.mpc.jerk_max = [0.0; 3]),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidRateLimit))
        );
        assert_eq!(
            build(&|s| s.mpc.sample_time = -0.02),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidSampleTime))
        );
        assert_eq!(
            build(&|s| s.mpc.position_weight[1] = -1.0),
            Some(CascadeError::Mpc(MpcSettingsError::InvalidWeight(
                Weight::Position
            )))
        );
        assert_eq!(
            build(&|s| {
                s.mpc.position_weight[0] = 0.0;
                s.mpc.velocity_weight[0] = 0.0;
                s.mpc.acceleration_weight[0] = 0.0;
                s.mpc.acceleration_increment_weight[0] = 0.0;
            }),
            Some(CascadeError::Mpc(
                MpcSettingsError::HessianNotPositiveDefinite
            ))
        );
        assert_eq!(
            build(&|s| {
                s.flatness.min_thrust = 20.0;
                s.flatness.max_thrust = 10.0;
            }),
            Some(CascadeError::Flatness(FlatnessError::InvalidThrustLimits))
        );
        assert_eq!(
            build(&|s| s.flatness.max_tilt = 2.0),
            Some(CascadeError::Flatness(FlatnessError::InvalidTiltLimit))
        );
        assert_eq!(
            build(&|s| s.vehicle.mass = -1.0),
            Some(CascadeError::Flatness(FlatnessError::InvalidMass))
        );
        assert_eq!(
            build(&|s| s.vehicle.inertia.y = 0.0),
            Some(CascadeError::Attitude(AsmcError::InvalidInertia))
        );
        assert_eq!(
            build(&|s| s.attitude.boundary_layer.x = 0.0),
            Some(CascadeError::Attitude(AsmcError::InvalidSetting(
                Setting::BoundaryLayer
            )))
        );
        assert_eq!(
            build(&|s| s.attitude.singularity_margin = 2.0),
            Some(CascadeError::Attitude(AsmcError::InvalidSetting(
                Setting::SingularityMargin
            )))
        );
        // Each error names its stage.
        let text = build(&|s| s.inner_ticks_per_outer = 0).unwrap().to_string();
        assert!(text.contains("inner_ticks_per_outer"), "{text}");
    });
}

#[test]
fn mpc_box_that_the_thrust_range_cannot_fly_is_rejected() {
    with_large_stack(|| {
        // A vertical acceleration box entirely above what the thrust range can produce
        // (a_z ≥ 12 m/s² needs U_T ≥ m (g + 12) = 32.8 N > U_max = 2 m g = 29.5 N): every
        // command the MPC may give is then saturated by the flatness mapping, and the MPC's
        // rate limits and predictions are fiction. The two stages' settings contradict.
        let mut s = CascadeSettings::<f64>::paper(ControllerKind::Asmc);
        s.mpc.acceleration_min = [-4.0, -4.0, 12.0];
        s.mpc.acceleration_max = [4.0, 4.0, 14.0];
        assert!(
            PaperFlightController::<f64>::new(&s).is_err(),
            "an MPC box beyond the thrust range is accepted"
        );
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

// ---------------------------------------------------------------------------------------
// One bad field in an otherwise valid input, and the `InputBounds` limits.

/// Any one field of the cascade's input: a measured state component or a reference value.
#[derive(Clone, Copy, Debug)]
enum Input {
    State(Field),
    Reference(RefField),
}

impl Input {
    /// The `InputBounds` limit of this field (the paper preset uses the defaults).
    fn limit(self) -> f64 {
        let b = kestrel::InputBounds::<f64>::default();
        match self {
            Input::State(Field::Position(_)) | Input::Reference(RefField::Position(..)) => {
                b.position
            }
            Input::State(Field::Velocity(_)) | Input::Reference(RefField::Velocity(..)) => {
                b.velocity
            }
            Input::State(Field::Attitude(2)) | Input::Reference(RefField::Yaw) => b.yaw,
            Input::State(Field::Attitude(_)) => b.angle,
            Input::State(Field::BodyRate(_)) | Input::Reference(RefField::YawRate) => b.rate,
        }
    }

    /// The input fault a finite value beyond the limit must raise.
    fn beyond_fault(self) -> kestrel::InputFault {
        match self {
            Input::State(Field::Position(_)) => kestrel::InputFault::Position,
            Input::State(Field::Velocity(_)) => kestrel::InputFault::Velocity,
            Input::State(Field::Attitude(_)) => kestrel::InputFault::Attitude,
            Input::State(Field::BodyRate(_)) => kestrel::InputFault::BodyRate,
            Input::Reference(_) => kestrel::InputFault::Reference,
        }
    }

    /// Whether a fault of this field stops the outer loop (the safe acceleration, zero) or
    /// the attitude loop (zero torque).
    fn is_translational(self) -> bool {
        !matches!(self, Input::State(Field::Attitude(_) | Field::BodyRate(_)))
    }

    fn set(self, state: &mut State<f64>, reference: &mut Ref64, value: f64) {
        match self {
            Input::State(f) => f.set(state, value),
            Input::Reference(f) => f.set(reference, value),
        }
    }
}

/// What a perturbation does to the field.
#[derive(Clone, Copy, Debug)]
enum Perturbation {
    /// Exactly at the limit (allowed).
    At(f64),
    /// The next value towards zero (allowed).
    JustInside(f64),
    /// The next value away from zero (an input fault).
    JustOutside(f64),
    /// A finite value further beyond, up to `f64::MAX` (an input fault).
    Beyond(f64),
    /// NaN or an infinity (the stage's own non-finite fault).
    NonFinite(f64),
}

impl Perturbation {
    /// The value for a field with limit `limit`, with the sign of `sign`.
    fn value(self, limit: f64) -> f64 {
        match self {
            Perturbation::At(sign) => sign * limit,
            Perturbation::JustInside(sign) => sign * limit.next_down(),
            Perturbation::JustOutside(sign) => sign * limit.next_up(),
            Perturbation::Beyond(factor) => (factor * limit).clamp(-f64::MAX, f64::MAX),
            Perturbation::NonFinite(v) => v,
        }
    }
}

/// The contract of one outer period with `field` perturbed in an otherwise valid input, then
/// recovery at rest:
/// - every tick: a finite command, the thrust inside the flatness range, the acceleration
///   inside the MPC box;
/// - an allowed value (at or inside the limit): no input fault, and the core ran on it
///   (the MPC's diagnostics are there, the flatness mapping and the attitude law saw it);
/// - a finite value beyond the limit: exactly that field's `InputFault`, and the stage it
///   feeds gives its safe output (zero acceleration or zero torque);
/// - a non-finite value: exactly the typed fault of the stage that reads the field;
/// - then, on good input at rest, nominal again after three outer periods
///   (`assert_recovers_at_rest`).
fn one_field_case(
    settings: &CascadeSettings<f64>,
    state: State<f64>,
    reference: Ref64,
    field: Input,
    perturbation: Perturbation,
) {
    let mut c = PaperFlightController::new(settings).unwrap();
    let value = perturbation.value(field.limit());
    let (mut bad_state, mut bad_reference) = (state, reference);
    field.set(&mut bad_state, &mut bad_reference, value);
    let what = format!(
        "{:?} {field:?} = {value:e} ({perturbation:?})",
        settings.kind()
    );
    let box_max = settings.mpc.acceleration_max;
    let box_min = settings.mpc.acceleration_min;
    let m_g = settings.vehicle.mass * 9.81;
    let thrust_range = (
        settings.flatness.min_thrust - m_g,
        settings.flatness.max_thrust - m_g,
    );
    for k in 0..TICKS_PER_OUTER {
        let out = c.step(&bad_state, &bad_reference);
        let what = format!("{what}, tick {k}");
        assert_finite(&out, &what);
        let a = out.outer.acceleration;
        assert!(
            (0..3).all(|i| a[i] >= box_min[i] - 1e-9 && a[i] <= box_max[i] + 1e-9),
            "{what}: a_c = {a}"
        );
        let u = out.command.thrust;
        assert!(
            u >= thrust_range.0 - 1e-9 && u <= thrust_range.1 + 1e-9,
            "{what}: U_z = {u}"
        );
        let f = out.faults;
        match perturbation {
            Perturbation::At(_) | Perturbation::JustInside(_) => {
                assert_eq!(f.input, None, "{what}: {f:?}");
                assert_eq!(f.mpc, None, "{what}: {f:?}");
                assert_eq!(f.flatness, None, "{what}: {f:?}");
                let mpc = out.outer.mpc.expect("the MPC ran on the allowed value");
                assert_eq!(mpc.status, Status::Optimal, "{what}: {mpc:?}");
            }
            Perturbation::JustOutside(_) | Perturbation::Beyond(_) => {
                assert_eq!(f.input, Some(field.beyond_fault()), "{what}: {f:?}");
                if field.is_translational() {
                    assert_eq!(out.outer.mpc, None, "{what}: the QP ran");
                    assert_eq!(a, Vector3::zeros(), "{what}");
                    assert_eq!(f.attitude, None, "{what}: {f:?}");
                } else {
                    assert_eq!(f.attitude, Some(AsmcError::RejectedInput), "{what}: {f:?}");
                    assert_eq!(out.command.torque, Vector3::zeros(), "{what}");
                    assert_eq!(f.mpc, None, "{what}: {f:?}");
                }
            }
            Perturbation::NonFinite(_) => {
                assert_eq!(f.input, None, "{what}: {f:?}");
                match field {
                    Input::State(Field::Position(_) | Field::Velocity(_)) => {
                        assert_eq!(f.mpc, Some(MpcError::NonFiniteState), "{what}: {f:?}");
                        assert_eq!(a, Vector3::zeros(), "{what}");
                    }
                    Input::State(Field::Attitude(_)) => {
                        let e = Some(AsmcError::NonFiniteAttitude);
                        assert_eq!(f.attitude, e, "{what}: {f:?}");
                    }
                    Input::State(Field::BodyRate(_)) => {
                        let e = Some(AsmcError::NonFiniteBodyRate);
                        assert_eq!(f.attitude, e, "{what}: {f:?}");
                    }
                    Input::Reference(RefField::Position(..) | RefField::Velocity(..)) => {
                        let e = Some(MpcError::NonFiniteReference);
                        assert_eq!(f.mpc, e, "{what}: {f:?}");
                    }
                    Input::Reference(RefField::Yaw | RefField::YawRate) => {
                        let e = Some(FlatnessError::NonFiniteInput);
                        assert_eq!(f.flatness, e, "{what}: {f:?}");
                    }
                }
            }
        }
    }
    // Three outer periods to settle (the rate-limited MPC brings a saturated acceleration
    // back, and a paper ASMC whose gain rose on a body rate at the 100 rad/s limit needs
    // two: measured at most 40 ticks over the default seed's cases), then nominal at rest.
    let rest = State::hover_at(hover_point());
    let hold = Ref64::hold(hover_point(), 0.0);
    for _ in 0..3 * TICKS_PER_OUTER {
        assert_finite(&c.step(&rest, &hold), &format!("{what}, settling"));
    }
    assert_recovers_at_rest(&mut c, 2 * TICKS_PER_OUTER, &what);
}

/// Fields at the edge of each limit: the four `InputBounds` fields, measured and referenced.
const BOUNDARY_FIELDS: [Input; 10] = [
    Input::State(Field::Position(0)),
    Input::State(Field::Position(2)),
    Input::State(Field::Velocity(1)),
    Input::State(Field::Attitude(2)),
    Input::State(Field::BodyRate(0)),
    Input::Reference(RefField::Position(19, 2)),
    Input::Reference(RefField::Velocity(0, 1)),
    Input::Reference(RefField::Velocity(10, 0)),
    Input::Reference(RefField::Yaw),
    Input::Reference(RefField::YawRate),
];

#[test]
fn values_at_just_inside_and_just_outside_each_input_bound() {
    with_large_stack(|| {
        let state = State::hover_at(hover_point());
        let reference = Ref64::hold(hover_point(), 0.0);
        let presets = [
            paper(ControllerKind::Asmc),
            paper(ControllerKind::Smc),
            flight_asmc(),
        ];
        for settings in &presets {
            for field in BOUNDARY_FIELDS {
                for sign in [1.0, -1.0] {
                    for perturbation in [
                        Perturbation::At(sign),
                        Perturbation::JustInside(sign),
                        Perturbation::JustOutside(sign),
                    ] {
                        one_field_case(settings, state, reference, field, perturbation);
                    }
                }
            }
        }
    });
}

/// A valid input near hover: every field well inside its limit.
fn valid_input() -> impl Strategy<Value = (State<f64>, Ref64)> {
    let v3 = |r: f64| prop::array::uniform3(-r..r).prop_map(Vector3::from);
    (
        (v3(2.0), v3(1.0), v3(0.2), v3(0.5)),
        (v3(2.0), v3(1.0), -3.0..3.0_f64, -0.5..0.5_f64),
    )
        .prop_map(|((p, v, att, rate), (rp, rv, yaw, yaw_rate))| {
            let hover = hover_point::<f64>();
            let state = State {
                position: hover + p,
                velocity: v,
                attitude: att,
                body_rate: rate,
            };
            let ts = 0.02;
            let reference = Ref64 {
                preview: ReferencePreview::from_fn(|i| {
                    (hover + rp + rv * (ts * (i + 1) as f64), rv)
                }),
                yaw,
                yaw_rate,
            };
            (state, reference)
        })
}

/// Any one of the 12 measured and 122 reference fields.
fn any_field() -> impl Strategy<Value = Input> {
    let n = kestrel::PAPER_HORIZON;
    prop_oneof![
        (0..12usize).prop_map(|i| Input::State(Field::ALL[i])),
        (0..n, 0..3usize).prop_map(|(i, a)| Input::Reference(RefField::Position(i, a))),
        (0..n, 0..3usize).prop_map(|(i, a)| Input::Reference(RefField::Velocity(i, a))),
        Just(Input::Reference(RefField::Yaw)),
        Just(Input::Reference(RefField::YawRate)),
    ]
}

fn any_perturbation() -> impl Strategy<Value = Perturbation> {
    let sign = prop::sample::select(vec![1.0, -1.0]);
    prop_oneof![
        sign.clone().prop_map(Perturbation::At),
        sign.clone().prop_map(Perturbation::JustInside),
        sign.clone().prop_map(Perturbation::JustOutside),
        (sign, 0.0..300.0_f64).prop_map(|(s, e)| Perturbation::Beyond(
            s * (1.0 + 1e-9) * 10f64.powf(e).min(f64::MAX)
        )),
        prop::sample::select(vec![f64::NAN, f64::INFINITY, f64::NEG_INFINITY])
            .prop_map(Perturbation::NonFinite),
    ]
}

proptest! {
    #![proptest_config(kestrel_oracle::seeded::config(48))]

    /// A valid input with one field perturbed (at, just inside, just outside or far beyond
    /// its limit, or non-finite): the contract of `one_field_case`.
    #[test]
    fn one_bad_field_in_a_valid_input_gives_its_exact_fault_and_recovers(
        (state, reference) in valid_input(),
        field in any_field(),
        perturbation in any_perturbation(),
        preset in 0..3usize,
    ) {
        with_large_stack(move || {
            let settings = match preset {
                0 => paper(ControllerKind::Asmc),
                1 => paper(ControllerKind::Smc),
                _ => flight_asmc(),
            };
            one_field_case(&settings, state, reference, field, perturbation);
        });
    }
}
