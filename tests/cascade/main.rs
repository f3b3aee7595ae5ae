//! The cascade's integration tests, in one test binary (`cargo test -p kestrel --test
//! cascade`): each former `tests/*.rs` file is a module, so a test is named by its module
//! (`cargo test -p kestrel --test cascade closed_loop::f32_cascade`). One binary
//! monomorphizes the cascade once instead of once per file, which is what makes a rebuild
//! of the tests (every mutant of `cargo xtask mutants`) affordable.
//!
//! `tests/libm_math.rs` stays a binary of its own: `cargo xtask test` builds and runs it
//! alone with the `libm-math` feature, which switches nalgebra's float functions for the
//! whole build.

// Helpers outside #[test] functions unwrap too (clippy's test allowance covers only those).
#![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

mod common;

mod closed_loop;
mod faults;
mod faults_bounds;
mod faults_settings;
mod flight_faults;
mod flight_parts;
mod flight_preset_faults;
mod fuzz_regressions;
mod in_flight;
mod messages;
mod offset_free;
mod settings_validation;
mod split;
mod timing;
mod torque_observer;
