//! QDrone2 rigid-body plant model (work in progress).
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod actuator;
mod disturbance;
mod dynamics;
mod error;
mod input;
mod kinematics;
mod state;
mod vehicle;

pub use actuator::{
    ActuatorOutput, ActuatorSettings, Actuators, Mixer, ROTOR_COUNT, SaturationFlags,
};
pub use disturbance::{Channel, DisturbanceSchedule, HalfSinePulse, TABLE2_PULSES};
pub use dynamics::{Disturbance, Quadrotor};
pub use error::{Parameter, PlantError};
pub use input::GeneralizedInput;
pub use kinematics::{
    EULER_SINGULARITY_COS, check_attitude, euler_rate_map, rotation, thrust_direction,
};
pub use state::{State, StateDerivative};
pub use vehicle::Vehicle;

/// Converts an `f64` literal to the scalar type.
#[inline]
pub(crate) fn lit<T: nalgebra::RealField + Copy>(x: f64) -> T {
    nalgebra::convert(x)
}
