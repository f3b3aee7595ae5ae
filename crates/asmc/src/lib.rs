//! Adaptive sliding-mode attitude control (ASMC) for the quadrotor inner loop, and the
//! fixed-gain SMC baseline, as in Section III-B of the paper.
//!
//! # What it implements
//!
//! | paper | here |
//! |---|---|
//! | eq. (6) attitude command u_c | [`AttitudeReference`] |
//! | eq. (14) desired body rate ω_d from η_d, η̇_d | [`desired_body_rate`] |
//! | eq. (15) errors e_η = η − η_d (wrapped to [−π, π]), e_ω = ω − ω_d | [`AsmcDiagnostics`] |
//! | eq. (16) sliding surface s = e_ω + Λ e_η | [`AsmcSettings::lambda`] |
//! | eq. (17) gyroscopic term C(ω) = ω × Jω | [`gyroscopic_torque`] |
//! | eq. (18) τ = C(ω) + J[−Λ e_ω − K₁ s − K_a sat_φ(s)] | [`AttitudeController::step`] |
//! | eq. (19) K_a = diag(K₂,i + γ̂_i) | [`AsmcDiagnostics::effective_gain`] |
//! | eq. (20) γ̂_i = â₀,i + â₁,i \|e_η,i\| + â₂,i \|e_ω,i\| | [`AdaptiveEstimates::gamma`] |
//! | eq. (21) adaptation laws, the paper's ρ as defaults | [`Adaptation`] |
//! | beyond the paper: projection, leakage, dead-zone | [`Adaptation::upper_bound`], [`Safeguard`] |
//! | the MPC–SMC baseline of Section IV | [`AsmcSettings::smc`] (adaptation off) |
//!
//! The adaptation is integrated with explicit Euler at the `dt` of each
//! [`step`](AttitudeController::step) (the inner-loop period): the torque of a tick uses the
//! estimates from before that tick's update.
//!
//! # Real-time safety
//!
//! [`AttitudeController::step`] does a fixed amount of work: no allocation, no loop that
//! depends on data, no panic path (no `unwrap`, indices only the constants 0..3 of a
//! `Vector3`), no division on the normal path (1/φ is precomputed). It calls **no libm
//! trigonometric function**: the sines and cosines of φ_d and θ_d needed by eq. (14) come
//! from a short polynomial kernel (`kestrel_core::trig`; 2 sine–cosine pairs per tick, about 25 floating-point
//! operations in `f32`; one `floor` pair only for a reference angle beyond ±π/4). Angle
//! errors within [−π, π] are used as they are; only an out-of-range one costs a `floor`
//! and a division. Non-finite inputs give a typed fault and a defined,
//! finite torque with adaptation frozen (see [`AsmcError`]).
//!
//! # Example
//!
//! ```
//! use kestrel_asmc::{AsmcSettings, AttitudeController, AttitudeReference};
//! use nalgebra::Vector3;
//!
//! // QDrone2 inertia of Table I (kg·m²).
//! let inertia = Vector3::new(0.0177209_f32, 0.0169101, 0.029448);
//! let mut asmc = AttitudeController::new(AsmcSettings::asmc(), inertia)?;
//! let reference = AttitudeReference::hold(Vector3::new(0.0, 0.1, 0.0));
//! let out = asmc.step(Vector3::zeros(), Vector3::zeros(), &reference, 1e-3);
//! assert!(out.fault.is_none());
//! assert!(out.torque.y > 0.0); // pitch up towards θ_d = 0.1 rad
//! // The fixed-gain baseline: same type, adaptation off.
//! let mut smc = AttitudeController::new(AsmcSettings::smc(), inertia)?;
//! let _ = smc.step(Vector3::zeros(), Vector3::zeros(), &reference, 1e-3);
//! # Ok::<(), kestrel_asmc::AsmcError>(())
//! ```
//!
//! # Features
//!
//! - `std` (default): forwards `std` to `kestrel-plant`; the controller itself never needs
//!   it. Build for firmware with `--no-default-features`.
//! - `serde` (off): `Serialize`/`Deserialize` on the settings ([`AsmcSettings`],
//!   [`Adaptation`], [`Safeguard`], [`AdaptiveEstimates`]): absent fields take their
//!   default, unknown ones are rejected. `no_std` like the rest (serde without `std`).
//!
//! Scalar: any `T: nalgebra::RealField + Copy`; `f32` on the MCU, `f64` on the host (both
//! tested). MSRV: Rust 1.95.
#![cfg_attr(not(feature = "std"), no_std)]
// Test modules are left out of `cargo xtask coverage --branch` (nightly only).
#![cfg_attr(coverage_nightly, feature(coverage_attribute))]
#![deny(missing_docs)]

mod controller;
mod error;
mod law;
mod settings;

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests;

pub use controller::{AsmcDiagnostics, AttitudeController, AttitudeOutput, AttitudeReference};
pub use error::{AsmcError, Setting};
pub use law::{desired_body_rate, gyroscopic_torque};
pub use settings::{Adaptation, AdaptiveEstimates, AsmcSettings, Safeguard};
