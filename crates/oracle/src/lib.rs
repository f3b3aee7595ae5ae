//! Test oracle of the Kestrel QP solvers (host only, never linked into firmware).
//!
//! - [`solve`] / [`solve_with`]: clarabel on the dense QP
//!   `min ½ xᵀHx + fᵀx  s.t. l ≤ x ≤ u, l_A ≤ A x ≤ u_A`, one solve per call, with the
//!   duals mapped back to the convention of `kestrel_qp::Solution` (one signed dual per
//!   bound and per row, positive on an active upper side).
//! - [`ClarabelQp`]: the same solver kept for a sequence of QPs that share `H` and `A`
//!   (only `f` and the bounds change, through clarabel's data updates); the benchmark
//!   times it.
//! - [`mod@kkt`]: the KKT residuals of any primal-dual point recomputed in f64 from the data,
//!   `x` and the duals, independently of a solver's own certificate, and the distance
//!   between two sets of duals.
//! - [`seeded`]: the proptest configuration of the controller crates' property tests:
//!   a fixed seed unless `PROPTEST_RNG_SEED` says otherwise (printed when a test fails),
//!   failures persisted next to the test file and read back, and a bound on discards.
#![deny(missing_docs)]

mod clarabel_qp;
pub mod kkt;
pub mod seeded;

pub use clarabel_qp::{
    Answer, ClarabelQp, OracleError, Verdict, reference_settings, solve, solve_with,
    strict_settings, timing_settings,
};
pub use kkt::{DualGap, Kkt, dual_gap, kkt};
