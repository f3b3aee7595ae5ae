//! Work in progress.
#![deny(missing_docs)]

pub mod bezier;
pub mod metrics;
pub mod scenario;
