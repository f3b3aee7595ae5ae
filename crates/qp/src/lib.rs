//! Work in progress.
#![cfg_attr(not(feature = "std"), no_std)]
#![deny(missing_docs)]

mod active_set;
mod error;
mod linalg;
mod problem;
mod types;

pub use active_set::{ActiveSetSettings, ActiveSetSolver};
pub use error::QpError;
pub use types::{
    Activity, Bounds, Certificate, KktResiduals, QpSolver, Solution, SolverKind, Status, WorkingSet,
};
