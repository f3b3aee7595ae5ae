//! One bad field in an otherwise valid input, and the `InputBounds` limits.
//!
//! `one_field_case` states the contract of `kestrel::FlightController::step` exactly for one
//! perturbed field of an otherwise valid input: at, just inside and just outside each
//! `InputBounds` limit, far beyond it, non-finite; on each of three presets (paper MPC–ASMC
//! and MPC–SMC, MPC–ASMC with the flight safeguards). The other bad-input cases are in
//! `tests/cascade/faults.rs`.

use kestrel::kestrel_asmc::AsmcError;
use kestrel::kestrel_mpc::{FlatnessError, MpcError};
use kestrel::kestrel_qp::Status;
use kestrel::{CascadeSettings, ControllerKind, PaperFlightController, ReferencePreview, State};
use nalgebra::Vector3;
use proptest::prelude::*;

use crate::common::faults::*;
use crate::common::*;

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
