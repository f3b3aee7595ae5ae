//! What the cascade reads each tick and what it says about it: the [`Reference`], the
//! plausibility [`InputBounds`] on measurements and references, and the [`Faults`] of a
//! tick.

use core::fmt;

use kestrel_asmc::AsmcError;
use kestrel_mpc::{FlatnessError, MpcError, ReferencePreview};
use nalgebra::{RealField, Vector3};

use crate::{CascadeError, State};

/// The reference for one tick: the MPC preview and the yaw command.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reference<T, const HORIZON: usize> {
    /// Reference positions and velocities at `k+1 … k+N` (outer-loop samples), eq. (10).
    pub preview: ReferencePreview<T, HORIZON>,
    /// Desired yaw `ψ_d`, rad.
    pub yaw: T,
    /// Desired yaw rate `ψ̇_d`, rad/s.
    pub yaw_rate: T,
}

impl<T: RealField + Copy, const HORIZON: usize> Reference<T, HORIZON> {
    /// Hold `position` at `yaw`: zero velocities and yaw rate.
    pub fn hold(position: Vector3<T>, yaw: T) -> Self {
        Self {
            preview: ReferencePreview::hold(position),
            yaw,
            yaw_rate: T::zero(),
        }
    }
}

/// Plausibility bounds on the cascade's input: a finite value beyond them is no measurement
/// of a flying vehicle (a glitched sensor, a corrupted estimator), and acting on it would
/// only feed absurd numbers into the MPC and the adaptation law.
///
/// Non-finite values are not this check's business: each stage rejects them itself with
/// its own typed error. These bounds are deliberately loose (orders of magnitude beyond any
/// flight); tighten them to the sensor ranges of a real vehicle with
/// [`FlightController::set_input_bounds`](crate::FlightController::set_input_bounds).
#[derive(Clone, Copy, Debug, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct InputBounds<T> {
    /// Largest |position| component, measured or referenced, m. Default 1e4.
    pub position: T,
    /// Largest |velocity| component, measured or referenced, m/s. Default 100.
    pub velocity: T,
    /// Largest |roll| and |pitch| (φ, θ), rad. Default 1e3 (angles are wrapped downstream).
    pub angle: T,
    /// Largest |yaw|, measured ψ and reference ψ_d, rad. Default 1e4: yaw is wrapped
    /// downstream (the attitude error of eq. 15 to (−π, π], the thrust direction through
    /// sin and cos), so an unwrapped yaw that has turned many times flies as it is; the
    /// bound is where a yaw stops carrying its fraction of a turn (in `f32` a value near
    /// 1e4 rad resolves 1e-3 rad; near 1e5, 8e-3 rad). Wrap it in the estimator to stay
    /// far below.
    pub yaw: T,
    /// Largest |body rate| component and |ψ̇_d|, rad/s. Default 100 (about 5700 °/s, beyond
    /// common gyro full scales).
    pub rate: T,
}

impl<T: RealField + Copy> Default for InputBounds<T> {
    fn default() -> Self {
        Self {
            position: nalgebra::convert(1.0e4),
            velocity: nalgebra::convert(100.0),
            angle: nalgebra::convert(1.0e3),
            yaw: nalgebra::convert(1.0e4),
            rate: nalgebra::convert(100.0),
        }
    }
}

impl<T: Copy> InputBounds<T> {
    /// Every bound `zero` (not valid bounds): the placeholder of a controller that is not
    /// configured yet; its first [`FlightController::reinit`](crate::FlightController::reinit)
    /// installs [`InputBounds::default`].
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            position: zero,
            velocity: zero,
            angle: zero,
            yaw: zero,
            rate: zero,
        }
    }
}

impl<T: RealField + Copy> InputBounds<T> {
    /// Each bound must be finite and positive.
    ///
    /// # Errors
    /// [`CascadeError::InvalidInputBounds`] naming the first offending bound.
    pub fn validate(&self) -> Result<(), CascadeError> {
        let ok = |x: T| x.is_finite() && x > T::zero();
        let bounds = [
            (self.position, InputBound::Position),
            (self.velocity, InputBound::Velocity),
            (self.angle, InputBound::Angle),
            (self.yaw, InputBound::Yaw),
            (self.rate, InputBound::Rate),
        ];
        match bounds.iter().find(|(x, _)| !ok(*x)) {
            Some(&(_, which)) => Err(CascadeError::InvalidInputBounds(which)),
            None => Ok(()),
        }
    }

    /// The first of attitude and body rate that is finite but beyond the bounds.
    pub(crate) fn check_rotational(&self, state: &State<T>) -> Option<InputFault> {
        let a = &state.attitude;
        if beyond_scalar(a.x, self.angle)
            || beyond_scalar(a.y, self.angle)
            || beyond_scalar(a.z, self.yaw)
        {
            Some(InputFault::Attitude)
        } else if beyond(&state.body_rate, self.rate) {
            Some(InputFault::BodyRate)
        } else {
            None
        }
    }

    /// The first of position and velocity that is finite but beyond the bounds.
    pub(crate) fn check_translational(&self, state: &State<T>) -> Option<InputFault> {
        if beyond(&state.position, self.position) {
            Some(InputFault::Position)
        } else if beyond(&state.velocity, self.velocity) {
            Some(InputFault::Velocity)
        } else {
            None
        }
    }

    /// What the outer loop rejects: the first of position and velocity beyond the bounds,
    /// else the reference if any part of it is.
    pub(crate) fn check_outer<const HORIZON: usize>(
        &self,
        state: &State<T>,
        reference: &Reference<T, HORIZON>,
    ) -> Option<InputFault> {
        self.check_translational(state).or_else(|| {
            self.reference_beyond(reference)
                .then_some(InputFault::Reference)
        })
    }

    /// Whether any part of the reference is finite but beyond the bounds.
    fn reference_beyond<const HORIZON: usize>(&self, reference: &Reference<T, HORIZON>) -> bool {
        let preview = &reference.preview;
        preview.position.iter().any(|p| beyond(p, self.position))
            || preview.velocity.iter().any(|v| beyond(v, self.velocity))
            || beyond_scalar(reference.yaw, self.yaw)
            || beyond_scalar(reference.yaw_rate, self.rate)
    }
}

/// A field of [`InputBounds`], named by [`CascadeError::InvalidInputBounds`].
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum InputBound {
    /// [`InputBounds::position`].
    Position,
    /// [`InputBounds::velocity`].
    Velocity,
    /// [`InputBounds::angle`].
    Angle,
    /// [`InputBounds::yaw`].
    Yaw,
    /// [`InputBounds::rate`].
    Rate,
}

impl InputBound {
    /// The field's name in [`InputBounds`], as in a settings file.
    pub const fn field(self) -> &'static str {
        match self {
            Self::Position => "position",
            Self::Velocity => "velocity",
            Self::Angle => "angle",
            Self::Yaw => "yaw",
            Self::Rate => "rate",
        }
    }
}

fn beyond_scalar<T: RealField + Copy>(x: T, bound: T) -> bool {
    x.is_finite() && x.abs() > bound
}

fn beyond<T: RealField + Copy>(v: &Vector3<T>, bound: T) -> bool {
    v.iter().any(|&x| beyond_scalar(x, bound))
}

/// Which input was finite but beyond [`InputBounds`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[non_exhaustive]
pub enum InputFault {
    /// Measured position: the outer loop applied the MPC's safe acceleration.
    Position = 1,
    /// Measured velocity: the outer loop applied the MPC's safe acceleration.
    Velocity,
    /// Measured Euler attitude: zero torque, adaptation frozen.
    Attitude,
    /// Measured body rate: zero torque, adaptation frozen.
    BodyRate,
    /// Reference preview, yaw or yaw rate: the outer loop applied the MPC's safe
    /// acceleration at the previous yaw reference.
    Reference,
    /// The measurement is older than its limit (or its age is not a finite, non-negative
    /// number), see [`InnerTiming`](crate::InnerTiming): in the inner loop zero torque with
    /// adaptation frozen, in the outer loop the MPC's safe acceleration at the previous
    /// yaw reference.
    StaleMeasurement,
    /// The setpoint handed from the outer loop is older than its limit: the inner loop
    /// tracks a level attitude at the setpoint's yaw, no rates, hover thrust.
    StaleSetpoint,
    /// The measured time since the previous inner tick is outside its bounds: the nominal
    /// period was used, adaptation frozen.
    TimeStep,
}

impl fmt::Display for InputFault {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Position => "measured position beyond its plausibility bound",
            Self::Velocity => "measured velocity beyond its plausibility bound",
            Self::Attitude => "measured attitude beyond its plausibility bound",
            Self::BodyRate => "measured body rate beyond its plausibility bound",
            Self::Reference => "reference beyond its plausibility bounds",
            Self::StaleMeasurement => "measurement older than its limit",
            Self::StaleSetpoint => "setpoint older than its limit: level hover attitude",
            Self::TimeStep => "time since the previous inner tick outside its bounds",
        })
    }
}

/// Faults seen on one tick. Empty when everything was nominal.
///
/// Each field is the error of one stage; the stage still produced its defined output.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Faults {
    /// A finite measurement or reference beyond [`InputBounds`]: see
    /// [`FlightController::step`](crate::FlightController::step) for what was applied instead.
    pub input: Option<InputFault>,
    /// The outer loop could not use the measurement or reference, or its QP failed: the
    /// MPC's safe acceleration was used (and the warm start dropped). Two values are not
    /// failures: [`MpcError::BudgetExhausted`] (the tick's work budget ran out; the
    /// unfinished plan's first input, inside the box and the first rate row, was applied)
    /// and [`MpcError::NotConfigured`] (a placeholder before its first `reinit`: zero
    /// command).
    pub mpc: Option<MpcError>,
    /// The flatness mapping got a non-finite input: the hover reference was used.
    pub flatness: Option<FlatnessError>,
    /// The attitude loop got bad input (non-finite, or near the Euler singularity).
    pub attitude: Option<AsmcError>,
}

impl Faults {
    /// No fault (the `const` of [`Faults::default`]).
    pub const NONE: Self = Self {
        input: None,
        mpc: None,
        flatness: None,
        attitude: None,
    };

    /// No fault on this tick.
    pub fn is_empty(&self) -> bool {
        self.input.is_none()
            && self.mpc.is_none()
            && self.flatness.is_none()
            && self.attitude.is_none()
    }

    /// The stages that reported a fault, joined by `+` in the order input, mpc, flatness,
    /// attitude (`"input+mpc"`), or `"none"`: a fixed label for logs.
    pub fn label(&self) -> &'static str {
        const LABELS: [&str; 16] = [
            "none",
            "input",
            "mpc",
            "input+mpc",
            "flatness",
            "input+flatness",
            "mpc+flatness",
            "input+mpc+flatness",
            "attitude",
            "input+attitude",
            "mpc+attitude",
            "input+mpc+attitude",
            "flatness+attitude",
            "input+flatness+attitude",
            "mpc+flatness+attitude",
            "input+mpc+flatness+attitude",
        ];
        let index = usize::from(self.input.is_some())
            | usize::from(self.mpc.is_some()) << 1
            | usize::from(self.flatness.is_some()) << 2
            | usize::from(self.attitude.is_some()) << 3;
        LABELS.get(index).copied().unwrap_or("none")
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;

    #[test]
    fn every_fault_combination_has_its_label() {
        let mut seen = std::collections::BTreeSet::new();
        for bits in 0..16u8 {
            let faults = Faults {
                input: (bits & 1 != 0).then_some(InputFault::Reference),
                mpc: (bits & 2 != 0).then_some(MpcError::SolverFailure),
                flatness: (bits & 4 != 0).then_some(FlatnessError::NonFiniteInput),
                attitude: (bits & 8 != 0).then_some(AsmcError::NonFiniteAttitude),
            };
            let label = faults.label();
            assert_eq!(label == "none", faults.is_empty(), "{bits}");
            for (bit, stage) in [(1, "input"), (2, "mpc"), (4, "flatness"), (8, "attitude")] {
                assert_eq!(
                    label.split('+').any(|s| s == stage),
                    bits & bit != 0,
                    "{label}"
                );
            }
            assert!(seen.insert(label), "{label} twice");
        }
    }
}
