//! The integration tests of `kestrel-qp`, one test binary (one build per change, not
//! eleven): each module is one subject.
#![allow(clippy::expect_used, clippy::unwrap_used, clippy::panic)]

mod common;

mod admm_sets;
mod against_clarabel;
mod api;
mod degenerate_rows;
mod extreme_data;
mod faults;
mod guards;
mod linalg;
mod messages;
mod verdicts;
mod warm_restart;
