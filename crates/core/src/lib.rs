//! The vocabulary every Kestrel controller crate speaks: the rigid-body [`State`], the
//! generalized input `GF` of eq. (1)/(7), the [`Vehicle`] parameters of Table I, the
//! Euler kinematics of eq. (2)–(3), and the rotor allocation ([`Mixer`]) of the QDrone2's
//! X layout.
//!
//! The simulation model (dynamics, RK4, disturbances, motor lag) lives apart, in
//! `kestrel-plant`, which only the simulator and the tests link: a controller crate
//! depends on this crate alone.
//!
//! | paper | item |
//! |---|---|
//! | eq. (1), (7) `GF = [U_z τ_φ τ_θ τ_ψ]ᵀ` | [`GeneralizedInput`] |
//! | eq. (2) `R(η)`, Z-Y-X Euler | [`rotation`], [`thrust_direction`] (`R(η) e₃`) |
//! | eq. (3) `η̇ = T(η) ω` | [`euler_rate_map`], [`check_attitude`], [`EULER_SINGULARITY_COS`]; [`euler_rate_map_fast`] with the polynomial sine and cosine of [`trig`] (no libm call, for the inner tick) |
//! | eq. (5) `U_T = m g + U_z` | [`Vehicle::total_thrust`], [`Vehicle::hover_thrust`] |
//! | Table I | [`Vehicle::qdrone2`] |
//! | rotor thrusts ↔ `GF` (beyond the paper) | [`Mixer`], [`SaturationFlags`] |
//!
//! Frames: inertial z up (gravity `−g e₃`), body x forward, y left, z up along the
//! thrust; positive pitch tilts the nose down and the thrust towards +x.
//!
//! # Real-time safety
//!
//! No heap, no `std` on the target, no panics: every function either is total or returns
//! a [`PlantError`] (small and `Copy`); loops have fixed trip counts (three axes, four
//! rotors).
//!
//! # Example
//!
//! ```
//! use kestrel_core::{GeneralizedInput, Mixer, Vehicle};
//!
//! let vehicle = Vehicle::<f64>::qdrone2();
//! let mixer = Mixer::new(&vehicle)?;
//! // Hover plus a roll torque: the left rotors push harder than the right ones.
//! let input = GeneralizedInput::from_array([0.0, 0.2, 0.0, 0.0]);
//! let thrusts = mixer.rotor_thrusts(&input);
//! assert!(thrusts[0] > thrusts[1] && thrusts[3] > thrusts[2]);
//! assert!((mixer.generalized_input(&thrusts).torque.x - 0.2).abs() < 1e-12);
//! # Ok::<(), kestrel_core::PlantError>(())
//! ```
//!
//! # Features
//!
//! - `std` (default): nalgebra's `std` feature (platform float math instead of `libm`)
//!   for host builds. Build with `--no-default-features` for `thumbv7em-none-eabihf`.
//!
//! Generic over the scalar `T: nalgebra::RealField + Copy` (`f32` on the MCU, `f64` on
//! the host). MSRV: Rust 1.95.
#![cfg_attr(not(any(feature = "std", test)), no_std)]
#![deny(missing_docs)]

mod error;
mod input;
mod kinematics;
mod mixer;
mod state;
pub mod trig;
mod vehicle;

pub use error::{Parameter, PlantError};
pub use input::GeneralizedInput;
pub use kinematics::{
    EULER_SINGULARITY_COS, check_attitude, euler_from_quaternion, euler_rate_map,
    euler_rate_map_fast, rotation, thrust_direction,
};
pub use mixer::{Allocation, AllocationLimits, Mixer, ROTOR_COUNT, SaturationFlags};
pub use state::State;
pub use vehicle::Vehicle;

/// Converts an `f64` literal to the scalar type.
#[inline]
pub(crate) fn lit<T: nalgebra::RealField + Copy>(x: f64) -> T {
    nalgebra::convert(x)
}
