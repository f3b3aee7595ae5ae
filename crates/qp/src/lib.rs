//! Work in progress.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod active_set;
mod admm;
mod error;
mod fallback;
mod linalg;
mod problem;
mod types;

pub use active_set::{ActiveSetSettings, ActiveSetSolver};
pub use admm::{AdmmSettings, AdmmSolver};
pub use error::QpError;
pub use fallback::{FallbackSettings, FallbackSolver};
pub use types::{
    Activity, Bounds, Certificate, KktResiduals, QpSolver, Solution, SolverKind, Status, WorkingSet,
};
