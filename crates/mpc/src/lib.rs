//! Translational model predictive control of eq. (8)–(10) and the flatness mapping of
//! eq. (11)–(13), for the outer loop of the cascaded MPC–ASMC quadrotor controller.
//!
//! Work in progress: the condensed problem and the flatness mapping are in place; the
//! receding-horizon controller on top of `kestrel-qp` follows.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

pub mod condense;
pub mod controller;
pub mod error;
pub mod flatness;
pub mod reference;
pub mod settings;

pub use condense::{Axis, AxisWeights, Condensing, Prediction, QpBounds, variable_index};
pub use controller::{
    CondensedQp, Mpc, MpcDiagnostics, MpcOutput, PAPER_HORIZON, PaperMpc, shifted_working_set,
};
pub use error::{FlatnessError, MpcError, MpcFault};
pub use flatness::{
    AttitudeReference, Flatness, FlatnessFault, FlatnessSettings, Saturation,
    saturated_thrust_acceleration,
};
pub use reference::{ReferencePreview, TranslationalState};
pub use settings::MpcSettings;

/// Solver types that appear in the diagnostics and settings, re-exported.
pub use kestrel_qp::{FallbackSettings, KktResiduals, SolverKind, Status, WorkingSet};
