//! QDrone2 rigid-body plant model: the Newton–Euler dynamics of Section II of the paper,
//! a fixed-step RK4 integrator, the generalized-input disturbances of Section IV and an
//! optional rotor actuator model. This is the simulation side; the vocabulary it shares
//! with the controller crates (state, generalized input, vehicle, kinematics, rotor
//! allocation) is `kestrel-core`, re-exported here.
//!
//! # What it implements
//!
//! | paper | item |
//! |---|---|
//! | eq. (1), (7) `GF = [U_z τ_φ τ_θ τ_ψ]ᵀ` | [`GeneralizedInput`] |
//! | eq. (2) `R(η)`, Z-Y-X Euler | [`rotation`], [`thrust_direction`] (`R(η) e₃`) |
//! | eq. (3) `η̇ = T(η) ω` | [`euler_rate_map`], [`check_attitude`], [`EULER_SINGULARITY_COS`] |
//! | eq. (4) Newton–Euler dynamics with `d_p`, `d_τ` | [`Quadrotor::derivative`], [`Quadrotor::angular_acceleration`], [`Disturbance`] |
//! | eq. (5) `U_T = m g + U_z` | [`Vehicle::total_thrust`], [`Vehicle::hover_thrust`] |
//! | Table I | [`Vehicle::qdrone2`] |
//! | eq. (33) `GF_plant = GF_ctrl + dGF` | `impl Add for GeneralizedInput`, [`DisturbanceSchedule::at`] |
//! | Section IV half-sine pulses, Table II | [`HalfSinePulse`], [`DisturbanceSchedule::table2`] |
//!
//! Integration is classical fourth-order Runge–Kutta with a caller-chosen step and the
//! input held constant over the step ([`Quadrotor::step`], [`Quadrotor::step_with`]).
//! The rotor model ([`Actuators`] behind the [`Mixer`]; layout and signs in `kestrel-core`) is
//! off in the paper preset ([`ActuatorSettings::default`]).
//!
//! Frames: inertial z up (gravity `−g e₃`), body x forward, y left, z up along the
//! thrust; positive pitch tilts the nose down and the thrust towards +x.
//!
//! # Real-time safety
//!
//! No heap, no `std` on the target, no panics: every function either is total or returns
//! a [`PlantError`] (small and `Copy`). Loops have fixed trip counts (four RK4 stages,
//! four rotors, at most `C` scheduled pulses), so the cost of a step is bounded.
//! Non-finite data and attitudes at the Euler singularity are reported, never turned
//! into a silent NaN, and a failed step leaves the state untouched.
//!
//! # Example
//!
//! ```
//! use kestrel_plant::{DisturbanceSchedule, GeneralizedInput, PlantError, Quadrotor, State};
//! use nalgebra::Vector3;
//!
//! # fn main() -> Result<(), PlantError> {
//! let plant = Quadrotor::<f64>::qdrone2();
//! let disturbances = DisturbanceSchedule::<f64, 3>::table2();
//! let mut state = State::hover_at(Vector3::new(0.0, 0.0, 1.0));
//! let dt = 1.0e-3; // 1 kHz
//! // Hover-relative thrust U_z = 0 holds the vehicle; Table II pushes it at t = 25 s.
//! for k in 0..27_000 {
//!     let t = k as f64 * dt;
//!     let control = GeneralizedInput::zero();
//!     plant.step(&mut state, &(control + disturbances.at(t)), dt)?; // eq. (33)
//! }
//! // The 3.25 N, 1.5 s thrust pulse has lifted it: Δv = 3.25 · 1.5 · 2/π / m.
//! let dv = 3.25 * 1.5 * 2.0 / core::f64::consts::PI / plant.vehicle().mass;
//! assert!((state.velocity.z - dv).abs() < 1e-6);
//! # Ok(())
//! # }
//! ```
//!
//! # Features
//!
//! - `std` (default): links `std` and enables nalgebra's `std` feature (platform float
//!   math instead of `libm`) for host builds. Build with `--no-default-features` for
//!   `no_std` targets such as `thumbv7em-none-eabihf`; the model needs only `core`.
//! - `serde` (off): `Serialize`/`Deserialize` on the settings [`Vehicle`] and
//!   [`ActuatorSettings`] (absent fields take their default, unknown ones are rejected);
//!   `no_std`.
//!
//! Generic over the scalar `T: nalgebra::RealField + Copy` (`f32` on the MCU, `f64` on
//! the host). MSRV: Rust 1.95.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(missing_docs)]

mod actuator;
mod derivative;
mod disturbance;
mod dynamics;

pub use actuator::{ActuatorOutput, ActuatorSettings, Actuators};
pub use derivative::StateDerivative;
pub(crate) use derivative::advanced;
pub use disturbance::{Channel, DisturbanceSchedule, HalfSinePulse, TABLE2_PULSES};
pub use dynamics::{Disturbance, Quadrotor};
/// The vocabulary shared with the controller crates, re-exported (the same types).
pub use kestrel_core::{
    EULER_SINGULARITY_COS, GeneralizedInput, Mixer, Parameter, PlantError, ROTOR_COUNT,
    SaturationFlags, State, Vehicle, check_attitude, euler_rate_map, rotation, thrust_direction,
};

/// Converts an `f64` literal to the scalar type.
#[inline]
pub(crate) fn lit<T: nalgebra::RealField + Copy>(x: f64) -> T {
    nalgebra::convert(x)
}
