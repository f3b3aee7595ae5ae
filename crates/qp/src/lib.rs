//! Fixed-size dense convex QP solvers for the Kestrel MPC: a dual active-set method
//! (Goldfarb–Idnani) as the primary solver and an OSQP-style ADMM as its fallback, both
//! `no_std`, allocation-free and bounded in time.
//!
//! # Problem
//!
//! ```text
//! minimize    ½ xᵀ H x + fᵀ x
//! subject to  l   ≤ x   ≤ u        (N simple bounds)
//!             l_A ≤ A x ≤ u_A      (M general rows)
//! ```
//!
//! with `N` variables and `M` rows as const generics (`M` may be 0), scalar `T` (`f32` on the
//! flight controller, `f64` on the host), `H` symmetric positive definite. In the
//! translational MPC of the paper, eq. (10) over the prediction model (8)–(9) is condensed
//! into exactly this form: `x` holds the `3 × 20 = 60` predicted accelerations, the simple
//! bounds are the acceleration limits and the rows are the acceleration-rate (Δu) limits.
//! `H` and `A` depend only on the model and the weights, so they are fixed when a solver is
//! built; `f` and all four bound vectors may change on every solve.
//!
//! # Solvers
//!
//! - [`ActiveSetSolver`]: the dual active-set method of Goldfarb and Idnani (the method of
//!   quadprog). `H = L Lᵀ` is factorized once and `L⁻ᵀ` stored; the method keeps
//!   `J = L⁻ᵀ Q` and a triangular `R` for the active constraints and updates them with
//!   Givens rotations when a constraint is added or dropped (`O(N²)` each, never a
//!   refactorization). It starts from the unconstrained minimum `−H⁻¹ f`, repeatedly adds
//!   a violated constraint, chosen by [`ActiveSetSettings::selection`] (default: the one
//!   whose full step gains the dual objective most, [`Selection`]; a partial step may first
//!   drop a constraint whose multiplier would turn negative), and stops when nothing is
//!   violated: the point is then
//!   optimal to rounding, and the certificate says so with KKT residuals. It detects
//!   infeasibility when a violated constraint is linearly dependent on the active ones and
//!   no multiplier limits the dual step. Simple bounds are unit rows: their `Jᵀ n` is a row
//!   of `J` and their violation is one comparison, so box constraints cost `O(N)` where a
//!   general row costs `O(N²)`.
//! - [`AdmmSolver`]: ADMM in the form of OSQP (relaxation α, fixed ρ and σ, so the factor
//!   of `H + (σ + ρ) I + ρ AᵀA` is computed once), with OSQP's residual-based termination
//!   and primal-infeasibility certificate. Its returned `x` is always projected onto
//!   `l ≤ x ≤ u`, so the simple bounds hold exactly even at its iteration cap.
//! - [`FallbackSolver`]: the active set, answered by ADMM (seeded with the unfinished
//!   active-set iterate) when the active set reports [`Status::MaxIterations`] or
//!   [`Status::NumericalError`]. [`Certificate::solver`] says which one answered.
//!
//! All three implement [`QpSolver`]. Every solve returns a [`Solution`]: the point, the
//! duals, and a [`Certificate`] with the [`Status`] (`Optimal`, `MaxIterations`,
//! `PrimalInfeasible`, `NumericalError`), the iteration count, the objective, the
//! [`KktResiduals`] (stationarity, primal feasibility, complementarity) of the returned
//! point and the active [`WorkingSet`]. Non-finite data is an [`Err`](QpError); a solve
//! that does not converge is a status, never an error.
//!
//! # Free sides, extreme data and what `Optimal` certifies
//!
//! - A side without a bound is written as `∓`[`BOUND_INFINITY`] (`1e30`, OSQP's
//!   convention) or any larger finite magnitude up to `T::MAX`: a lower bound
//!   `≤ −1e30` or an upper bound `≥ 1e30` is free, and no test of the solvers overflows
//!   on it (row violations are compared unscaled, `l − A_j x > τ (‖A_j‖ + |l|)`, rather
//!   than after scaling the bound by `1/‖A_j‖`). A lower side `≥ 1e30` or an upper side
//!   `≤ −1e30` asks for a value beyond the solvers' range: [`Status::PrimalInfeasible`].
//! - NaN and `±∞` anywhere in `f` or the bounds are rejected ([`QpError::NonFiniteLinearCost`],
//!   [`QpError::NonFiniteBound`]); callers such as the MPC map these to an input fault.
//! - The active set gives both verdicts, optimal and infeasible, only on an iterate
//!   recomputed from the factors (not on the drifted step updates), so a cost of `1e30`
//!   against bounds of order one neither fakes an infeasibility nor hides a violation.
//! - [`Status::Optimal`] is never returned unless the certificate's residuals meet the
//!   tolerances relative to the scale of the problem (see [`Status::Optimal`]); an answer
//!   that fails the check is [`Status::NumericalError`], which [`FallbackSolver`] hands to
//!   ADMM. Data is not rescaled internally: beyond what `T` resolves the outcome is this
//!   status, never a wrong `Optimal`.
//!
//! # Which inputs get which verdict (active set)
//!
//! With `τ` = [`ActiveSetSettings::primal_tolerance`], `n` the normal of a constraint
//! (`±e_i` or `±A_j`), `b` its bound and `s` the *violation floor* — `1`, unless every
//! finite bound (rows as `|b| / ‖A_j‖`) is below one in magnitude, in which case it is the
//! largest of them — a constraint counts as violated when it is off by more than
//! `τ (s ‖n‖ + |b|)`. Then:
//!
//! | input | verdict |
//! |---|---|
//! | NaN or `±∞` in `f` or a bound | `Err` ([`QpError::NonFiniteLinearCost`], [`QpError::NonFiniteBound`]) |
//! | `l > u` on a bound or row, a lower side `≥ 1e30` or an upper side `≤ −1e30` | [`Status::PrimalInfeasible`], before any iteration |
//! | a violated constraint dependent on the active ones (see below) with no multiplier to drop, whose **bound-only certificate** holds | [`Status::PrimalInfeasible`] |
//! | nothing violated at an iterate recomputed from the factors, residuals within the acceptance tolerance | [`Status::Optimal`] |
//! | the same, residuals outside it; a non-finite iterate; a lost factorization | [`Status::NumericalError`] |
//! | [`ActiveSetSettings::max_iterations`] reached | [`Status::MaxIterations`] |
//!
//! The certificate of infeasibility: with the dual step `r` (`n = Σ r_a n_a` over the
//! active constraints, every `r_a ≤ 0`), the margin `b − Σ r_a b_a` must exceed
//! `τ (s ‖n‖ + |b| + Σ |r_a b_a|)`. It is formed from the bounds alone, so `f` — however
//! large against the bounds — never enters an infeasibility verdict; a constraint whose
//! margin is within that tolerance is implied by the active ones (its violation at `x` is
//! rounding) and is set aside until the working set changes, and under
//! [`Selection::LargestDualGain`] the rest of that solve then selects by violation.
//! "Dependent" means `‖J₂ᵀ n‖ ≤ dependence_tolerance · ‖Jᵀ n‖`; a constraint that is
//! dependent only in that sense, not to rounding (`‖J₂ᵀ n‖ > N ε ‖Jᵀ n‖`), is added as an
//! independent one when meeting it takes a primal move of at most `(1 + ‖x‖∞) / √ε`
//! (nearly parallel rows of a feasible problem), and is an infeasibility only beyond that.
//!
//! The floor `s` makes the violation test relative for data far below one (in `f32` the
//! absolute floor `τ ≈ 1.4e-5` would otherwise accept violations larger than bounds of
//! `1e-5`); with any bound of magnitude one or more it is `1` and the test is the plain
//! `τ (‖n‖ + |b|)`. The active set reports `Optimal` only after this test passes on an
//! iterate recomputed from the factors; the residual check of [`Status::Optimal`] is
//! relative to `max(1, ‖x‖∞, ‖A x‖∞)` and does not tighten for tiny data, so for such data
//! it is the violation test that bounds the violation. Data is not rescaled internally.
//!
//! # Why a dual active-set method
//!
//! The MPC's hard cases are the ones where many constraints bind at once (a large step in
//! the reference saturates accelerations and rates over most of the horizon, 30–55 of the
//! 120 constraints). A dual method needs no feasible starting point (no phase one: the
//! unconstrained minimum is one product with the stored factors), each iteration costs
//! `O(N²)` with factor updates, and the iteration count is close to the number of
//! constraints that end up active, so its worst case is predictable. Interior-point methods
//! need a fresh `O(N³)` factorization in every one of their 10–30 iterations whatever the
//! active set, and ADMM needs hundreds of iterations for moderate accuracy. Between MPC
//! ticks the active set changes little: passing the previous [`WorkingSet`] back makes the
//! solve reuse the factors it already holds (`H` and `A` never change, so they are still
//! exact) and usually finish in a handful of iterations; a working set that differs in a
//! few constraints is reached by editing the held factors. A warm set that is mostly wrong
//! (more than half of its constraints get negative multipliers at the first solve on it,
//! as after a large jump of the reference) is abandoned for a cold start, so it costs no
//! more iterations than a cold start, plus the loading when its factors were not held.
//!
//! # Real-time properties
//!
//! - No heap, no recursion, no panics on the solve path; all data lives in the solver
//!   (problem data, factors and workspace are preallocated, sized by `N` and `M`).
//! - Every loop is bounded: the active set by [`ActiveSetSettings::max_iterations`]
//!   (each iteration `O(N² + N·M)`; a warm start that loads a working set into fresh factors
//!   counts one iteration per loaded constraint; a recomputation of the iterate from the
//!   factors, `O(N²)`, happens at most once per iteration before a verdict), ADMM by
//!   [`AdmmSettings::max_iterations`] (each `O(N² + N·M)`). A solve of the composed solver
//!   is therefore bounded by both caps together.
//! - No `N × N` temporary is formed during a solve; the stack use of a solve is a few
//!   scalars, loop state and an index list of `N` entries (the columns a step touches;
//!   the firmware measures the stack of a whole tick, `docs/firmware.md`). The solvers
//!   themselves are large and belong in static or long-lived storage. Sizes for
//!   `N = M = 60` on a 64-bit host (the test `documented_sizes_for_60_variables_and_60_rows`
//!   in `tests/qp/api.rs` asserts them):
//!
//! | type (`N = M = 60`)       | `f32`     | `f64`      |
//! |---------------------------|-----------|------------|
//! | [`ActiveSetSolver`]       | 81 048 B  | 157 168 B  |
//! | [`AdmmSolver`]            | 49 424 B  | 96 520 B   |
//! | [`FallbackSolver`]        | 97 688 B  | 190 408 B  |
//! | [`WorkingSet`]            | 120 B     | 120 B      |
//!
//! - Measured iteration counts (`cargo test -p kestrel-qp --test qp api::warm_start --
//!   --nocapture`): on a fixed 60-variable, 60-row rate-limited problem with 59 active
//!   constraints, a cold solve takes 113 iterations, a warm start from the previous working
//!   set with the factors still held takes 0, and the same warm start into a fresh solver
//!   takes 59 (one per loaded constraint). Over 20 ticks of a drifting linear cost on a
//!   block-structured (three-axis) 60-variable problem, warm starts take 94 iterations in
//!   total against 1 805 cold (`cargo test -p kestrel-qp --test qp
//!   api::warm_started_sequence -- --nocapture`). A warm start from the working set of
//!   the same problem with `f` negated, over 40 ticks of the dense 60-variable MPC
//!   problem, takes 2 939 iterations with the set's factors held, as many as cold (5 246
//!   before the cold restart), and 1 026 on the 20-variable axis problem (cold 1 026,
//!   before 1 771) (`cargo test -p kestrel-mpc --release --test mpc warm_restart --
//!   --nocapture`).
//!
//! # Example
//!
//! ```
//! use kestrel_qp::{ActiveSetSettings, ActiveSetSolver, Bounds, QpSolver, Status};
//! use nalgebra::{SMatrix, SVector};
//!
//! // min ½‖x‖² − 3 x₀ − 3 x₁  s.t.  0 ≤ x ≤ 2,  x₀ + x₁ ≤ 3.
//! let h = SMatrix::<f64, 2, 2>::identity();
//! let a = SMatrix::<f64, 1, 2>::new(1.0, 1.0);
//! let mut solver = ActiveSetSolver::new(&h, &a, ActiveSetSettings::default())?;
//! let bounds = Bounds::new(
//!     SVector::from([0.0, 0.0]),
//!     SVector::from([2.0, 2.0]),
//!     SVector::from([-10.0]),
//!     SVector::from([3.0]),
//! );
//! let f = SVector::from([-3.0, -3.0]);
//! let solution = solver.solve(&f, &bounds, None)?;
//! assert_eq!(solution.certificate.status, Status::Optimal);
//! assert!((solution.x[0] - 1.5).abs() < 1e-12 && (solution.x[1] - 1.5).abs() < 1e-12);
//! assert!(solution.certificate.residuals.stationarity < 1e-12);
//!
//! // Next tick: warm start from the previous working set (the factors are reused).
//! let working_set = solution.certificate.working_set;
//! let f = SVector::from([-3.1, -2.9]);
//! let solution = solver.solve(&f, &bounds, Some(&working_set))?;
//! assert_eq!(solution.certificate.status, Status::Optimal);
//! assert_eq!(solution.certificate.iterations, 0);
//! # Ok::<(), kestrel_qp::QpError>(())
//! ```
//!
//! # Features
//!
//! - `std` (default): lets nalgebra use the platform's float functions instead of `libm`.
//!   The solvers are identical with and without it; the crate builds for
//!   `thumbv7em-none-eabihf` with `--no-default-features`.
//! - `serde` (off): `Serialize`/`Deserialize` on the settings ([`ActiveSetSettings`],
//!   [`Selection`], [`AdmmSettings`], [`FallbackSettings`]): absent fields take their
//!   default, unknown ones are rejected; `no_std`.
//!
//! MSRV: Rust 1.95.
#![cfg_attr(not(feature = "std"), no_std)]
// Test modules are left out of `cargo xtask coverage --branch` (nightly only).
#![cfg_attr(coverage_nightly, feature(coverage_attribute))]
#![deny(missing_docs)]

mod active_set;
mod admm;
mod error;
mod fallback;
mod linalg;
mod problem;
mod types;

pub use active_set::{ActiveSetSettings, ActiveSetSolver, Selection};
pub use admm::{AdmmSettings, AdmmSolver};
pub use error::{QpError, QpSetting};
pub use fallback::{FallbackSettings, FallbackSolver};
pub use linalg::{dot, invert_spd_in_place};

/// A matrix of `zero`s built in a `const` context (`SMatrix::zeros` is not `const`): the
/// building block of the `zeroed_with` placeholders that let a controller live in a
/// `static` with a `const` initializer.
pub const fn const_zeros<T: Copy, const R: usize, const C: usize>(
    zero: T,
) -> nalgebra::SMatrix<T, R, C> {
    nalgebra::SMatrix::from_array_storage(nalgebra::ArrayStorage([[zero; R]; C]))
}
pub use types::{
    Activity, BOUND_INFINITY, Bounds, Certificate, KktResiduals, QpSolver, Solution, SolverKind,
    Status, WorkingSet,
};
