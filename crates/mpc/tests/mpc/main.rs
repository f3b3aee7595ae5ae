//! The integration tests of `kestrel-mpc`, one test binary (one build per change, not six):
//! each module is one subject.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

mod common;

mod budget;
mod faults;
mod messages;
mod receding;
mod values;
mod warm_restart;
