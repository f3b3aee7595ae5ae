//! Benchmark support for Kestrel's MPC QP solvers: a seeded corpus of the condensed
//! 60-variable QP of eq. (10), a kept clarabel solver as the reference, a per-instance
//! timing harness, and the report that `cargo xtask bench-report` writes to
//! `docs/benchmarks.md`.
//!
//! Host only (std); nothing here is linked into firmware.
//!
//! # The corpus
//! Every QP is the MPC's own condensed problem (`kestrel_mpc::Mpc::condensed_qp`): the
//! paper's horizon `N = 20`, 60 accelerations, the acceleration box and the 60
//! acceleration-rate rows (eq. (8)–(10)). Two weightings: soft (`q_p = 10`, the default)
//! and stiff (`q_p = 100`, nearly bang-bang); the other weights are the defaults. Classes
//! ([`Class`]):
//!
//! - **a** hover: on the reference up to 2 cm / 2 cm/s, nothing active;
//! - **b** a 0.5 m step from rest, rate limits active;
//! - **c** hard: 2–5 m steps with velocity error, 30–55 constraints active;
//! - **d** 1000 random states, last inputs and (ramp/parabola) references;
//! - **e** every QP of one closed-loop run of the paper's Section IV scenario, in order
//!   (see [`closed_loop`]).
//!
//! Generation is deterministic for a seed ([`CorpusConfig::seed`]).
//!
//! # Example
//! ```no_run
//! use kestrel_bench::{Class, Corpus, CorpusConfig, Weighting};
//! let corpus = Corpus::generate(Weighting::Soft, &CorpusConfig::default())?;
//! assert_eq!(corpus.class(Class::Random).len(), 1000);
//! # Ok::<(), kestrel_bench::BenchError>(())
//! ```
#![deny(missing_docs)]

pub mod closed_loop;
pub mod corpus;
pub mod error;
pub mod export;
pub mod harness;
pub mod oracle;
pub mod report;
pub mod split;
pub mod worst;

pub use corpus::{Class, Corpus, CorpusConfig, HORIZON, Instance, NV, Weighting};
pub use error::BenchError;
pub use oracle::{ClarabelAnswer, ClarabelQp};
