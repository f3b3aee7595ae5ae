//! Helpers of the cascade's bad-input tests (the modules `faults`, `faults_bounds` and
//! `faults_settings`): the fields of the input that a case corrupts, the limit and
//! the fault of each, and the presets it runs on.

use kestrel::kestrel_asmc::Adaptation;
use kestrel::{CascadeSettings, ControllerKind, State};

use super::Ref64;

/// One corrupted field of the measured state.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Field {
    Position(usize),
    Velocity(usize),
    Attitude(usize),
    BodyRate(usize),
}

impl Field {
    pub(crate) const ALL: [Field; 12] = [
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

    pub(crate) fn set<T: Copy>(self, state: &mut State<T>, value: T) {
        match self {
            Field::Position(i) => state.position[i] = value,
            Field::Velocity(i) => state.velocity[i] = value,
            Field::Attitude(i) => state.attitude[i] = value,
            Field::BodyRate(i) => state.body_rate[i] = value,
        }
    }
}

/// Where a corrupted reference value goes.
#[derive(Clone, Copy, Debug)]
pub(crate) enum RefField {
    /// `preview.position[i][axis]`.
    Position(usize, usize),
    /// `preview.velocity[i][axis]`.
    Velocity(usize, usize),
    Yaw,
    YawRate,
}

impl RefField {
    pub(crate) const ALL: [RefField; 8] = [
        RefField::Position(0, 0),
        RefField::Position(19, 2),
        RefField::Velocity(0, 1),
        RefField::Velocity(10, 0),
        RefField::Position(5, 1),
        RefField::Velocity(19, 2),
        RefField::Yaw,
        RefField::YawRate,
    ];

    pub(crate) fn set(self, reference: &mut Ref64, value: f64) {
        match self {
            RefField::Position(i, a) => reference.preview.position[i][a] = value,
            RefField::Velocity(i, a) => reference.preview.velocity[i][a] = value,
            RefField::Yaw => reference.yaw = value,
            RefField::YawRate => reference.yaw_rate = value,
        }
    }
}

/// Any one field of the cascade's input: a measured state component or a reference value.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Input {
    State(Field),
    Reference(RefField),
}

impl Input {
    /// The `InputBounds` limit of this field (the paper preset uses the defaults).
    pub(crate) fn limit(self) -> f64 {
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
    pub(crate) fn beyond_fault(self) -> kestrel::InputFault {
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
    pub(crate) fn is_translational(self) -> bool {
        !matches!(self, Input::State(Field::Attitude(_) | Field::BodyRate(_)))
    }

    pub(crate) fn set(self, state: &mut State<f64>, reference: &mut Ref64, value: f64) {
        match self {
            Input::State(f) => f.set(state, value),
            Input::Reference(f) => f.set(reference, value),
        }
    }
}

/// The paper preset of `kind`.
pub(crate) fn paper(kind: ControllerKind) -> CascadeSettings<f64> {
    CascadeSettings::paper(kind)
}

/// MPC–ASMC with the flight safeguards of the adaptation (leakage and projection bound).
pub(crate) fn flight_asmc() -> CascadeSettings<f64> {
    let mut s = CascadeSettings::paper(ControllerKind::Asmc);
    s.attitude.adaptation = Adaptation::flight();
    s
}
