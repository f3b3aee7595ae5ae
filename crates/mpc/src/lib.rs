//! Translational model predictive control, eq. (8)–(10), and the flatness mapping,
//! eq. (11)–(13): the outer loop of the cascaded MPC–ASMC quadrotor controller.
//!
//! # What it implements
//!
//! - **Prediction model**, eq. (8)–(9): per axis a double integrator `[p, v]` driven by the
//!   acceleration, discretized exactly (zero-order hold) at `T_s` (0.02 s by default):
//!   `A_d = [1 T_s; 0 1]`, `B_d = [T_s²/2; T_s]`.
//! - **Cost**, eq. (10), with diagonal `Q_p, Q_v, R, R_Δ` and `Δu_0` taken against the last
//!   applied acceleration, **condensed** into a dense QP in the `3N` accelerations
//!   ([`condense`]): `H` is built once; each tick forms `f` with two `N × N` transposed
//!   matrix–vector products per axis.
//! - **Constraints**: an acceleration box per axis (simple bounds) and an acceleration-rate
//!   limit `|u_k − u_{k−1}| ≤ Δ_max T_s` (`Δ_max` in m/s³) as `3N` general rows, the first
//!   one against the last applied acceleration. If that acceleration lies outside the box
//!   the box wins ([`Condensing::axis_bounds`]), so the QP is always feasible.
//! - **Receding horizon** ([`Mpc`], [`PaperMpc`] for `N = 20`, 60 variables): the
//!   60-variable QP separates exactly into three per-axis 20-variable QPs ([`AxisQp`],
//!   [`axis`]), each solved by `kestrel-qp`'s dual active set with the ADMM fallback behind
//!   an unconstrained check, warm started from the previous tick's working set
//!   ([`WarmStart`]: as is, by default, or shifted by one sample); each tick returns `a_c`
//!   and [`MpcDiagnostics`] (status, iterations, which solver answered, cost). The dense
//!   60-variable formulation ([`dense`]) is the reference the per-axis solve is tested and
//!   benchmarked against.
//! - **Offset-free estimation** ([`DisturbanceEstimator`], beyond the paper; off in its
//!   design): a per-axis Kalman filter on `[p, v, d]` with a steady-state gain computed at
//!   construction, so that a steady force or a mass error leaves no steady error
//!   ([`estimator`]).
//! - **Flatness mapping** ([`Flatness`]), eq. (11)–(13): `U_z`, `φ_d`, `θ_d` from `a_c` and
//!   `ψ_d`, with ordered vertical-floor / tilt / thrust-range saturation that keeps the thrust
//!   direction where possible, and a dirty-derivative filter for `φ̇_d, θ̇_d`.
//!
//! The decision vector is ordered in per-axis blocks, `[a_x,0 … a_x,N−1, a_y,0 …, a_z,0 …]`
//! ([`variable_index`]); `H` and the rate rows are block diagonal, and [`Condensing`]
//! exposes each axis' `N`-variable sub-problem.
//!
//! # Why it is real-time safe
//!
//! - No heap and no `alloc`: every buffer is a fixed-size `nalgebra` matrix; the horizon is
//!   a const generic.
//! - Bounded time: forming the QP is a fixed number of operations (`O(N²)` per axis); the QP
//!   iterations of a tick are capped by the work budget ([`MpcSettings::iteration_budget`],
//!   across the three axes) and by the solvers' own caps (`FallbackSettings`); the flatness
//!   map is straight-line code.
//! - Construction in place: [`Mpc::zeroed_with`] is a `const` placeholder (all zero bytes)
//!   and [`Mpc::reinit`] condenses and factorizes into it with one `N × N` block at a time.
//! - No panics on the control path: non-finite inputs return a typed [`MpcFault`] /
//!   [`FlatnessFault`] carrying a defined safe output (hover), and the applied command is
//!   always projected onto the feasible set of the first input.
//!
//! # Example
//!
//! ```
//! use kestrel_mpc::{
//!     Flatness, FlatnessSettings, MpcSettings, PaperMpc, ReferencePreview, SolverKind,
//!     TranslationalState,
//! };
//! use nalgebra::Vector3;
//!
//! let mut mpc = PaperMpc::<f64>::new(MpcSettings::default())?;
//! let mut flatness = Flatness::new(FlatnessSettings::default())?;
//!
//! // Hovering 1 m below and 0.5 m west of a fixed set point.
//! let state = TranslationalState::new(Vector3::new(0.0, -0.5, -1.0), Vector3::zeros());
//! let preview = ReferencePreview::hold(Vector3::zeros());
//! let last_acceleration = Vector3::zeros();
//!
//! let out = mpc.step(&state, &last_acceleration, &preview).map_err(|f| f.error)?;
//! assert_eq!(out.diagnostics.solver, SolverKind::ActiveSet);
//! assert!(out.acceleration.z > 0.0 && out.acceleration.y > 0.0);
//!
//! let reference = flatness
//!     .map(&out.acceleration, 0.0, 0.0)
//!     .map_err(|f| f.error)?;
//! assert!(reference.hover_relative_thrust > 0.0); // climb: more than hover thrust
//! assert!(reference.roll < 0.0); // +y with ψ = 0 needs a negative roll, eq. (13)
//! // Feed back what the saturated thrust really produces as the next last acceleration.
//! let _next_last = reference.achieved_acceleration;
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
//!
//! # Features
//!
//! - `std` (default): forwards `std` to `kestrel-plant` and `kestrel-qp`. This crate's own
//!   code is the same with or without it; build with `--no-default-features` for
//!   `thumbv7em-none-eabihf`.
//! - `serde` (off): `Serialize`/`Deserialize` on [`MpcSettings`] and [`FlatnessSettings`]
//!   (absent fields take their default, unknown ones are rejected), and the same in the
//!   plant and QP crates; `no_std`.
//!
//! MSRV: Rust 1.95 (workspace `rust-version`).
#![cfg_attr(not(feature = "std"), no_std)]
// Test modules are left out of `cargo xtask coverage --branch` (nightly only).
#![cfg_attr(coverage_nightly, feature(coverage_attribute))]
#![deny(missing_docs)]

pub mod axis;
pub mod condense;
pub mod controller;
pub mod dense;
pub mod error;
pub mod estimator;
pub mod flatness;
mod kernels;
pub mod reference;
pub mod settings;

pub use axis::AxisQp;
pub use condense::{
    Axis, AxisBounds, AxisWeights, Condensing, Prediction, QpBounds, variable_index,
};
pub use controller::{
    Mpc, MpcDiagnostics, MpcOutput, PAPER_HORIZON, PaperMpc, WarmStart, default_qp_settings,
    shifted_working_set,
};
pub use dense::{CondensedQp, DenseQp};
pub use error::{FlatnessError, MpcError, MpcFault, MpcSettingsError, Weight};
pub use estimator::{
    DisturbanceEstimator, EstimatorError, EstimatorField, EstimatorSettings, thrust_effectiveness,
};
pub use flatness::{
    AttitudeReference, Flatness, FlatnessFault, FlatnessSettings, Saturation,
    saturated_thrust_acceleration,
};
pub use reference::{ReferencePreview, TranslationalState};
pub use settings::MpcSettings;

/// Solver types that appear in the diagnostics and settings, re-exported.
pub use kestrel_qp::{FallbackSettings, KktResiduals, SolverKind, Status, WorkingSet};
