//! ADMM in the form of OSQP, for `C = [I; A]` and the box `[l; l_A] ≤ C x ≤ [u; u_A]`.
//!
//! Each iteration solves `(H + σ I + ρ CᵀC) x̃ = σ x − f + Cᵀ(ρ z − y)` with the Cholesky
//! factor of `K = H + (σ + ρ) I + ρ AᵀA` computed once at construction (ρ and σ are fixed,
//! so no refactorization is ever needed), then relaxes with `α`, projects `z` on the box,
//! and updates `y`. Cost per iteration: two triangular solves (`N²`) and two products with
//! `A` (`2 N M`). Termination uses OSQP's primal and dual residual tests and its primal
//! infeasibility certificate `δy`; the returned `x` is projected on `l ≤ x ≤ u`.

use nalgebra::{RealField, SMatrix, SVector};

use crate::active_set::validate_inputs;
use crate::error::first_failed;
use crate::linalg::{axpy, backward_solve_lower_t, cholesky_in_place, forward_solve_lower};
use crate::problem::{Problem, downgrade_uncertified};
use crate::types::{Activity, Bounds, QpSolver, Solution, SolverKind, Status, WorkingSet};
use crate::{QpError, QpSetting};

/// Settings of the ADMM solver.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
pub struct AdmmSettings<T> {
    /// Penalty ρ of the constraints `C x = z` (units of `H`). Fixed for the life of the
    /// solver because `K` is factorized with it. `None` picks `5 · trace(H) / N`, which
    /// balances the penalty against the curvature of the cost. Default: `None`.
    #[cfg_attr(feature = "serde", serde(skip_serializing_if = "Option::is_none"))]
    pub rho: Option<T>,
    /// Proximal regularization σ on `x` (units of `H`). Default: 1e-6.
    pub sigma: T,
    /// Relaxation α, in `(0, 2)`. Default: 1.6.
    pub alpha: T,
    /// Cap on ADMM iterations of one solve; each costs `O(N² + N·M)`. Default: 4000.
    pub max_iterations: usize,
    /// Residuals are checked every `check_interval` iterations (≥ 1). Default: 10.
    pub check_interval: usize,
    /// Absolute tolerance of the primal and dual residuals (units of `x` and of `f`).
    /// Default: `max(1e-6, 100 ε)` (1e-6 in f64, ≈ 1.2e-5 in f32).
    pub eps_abs: T,
    /// Relative tolerance of the residuals (dimensionless). Default: `max(1e-6, 100 ε)`.
    pub eps_rel: T,
    /// Tolerance of the primal infeasibility certificate (dimensionless). Default: 1e-6.
    pub eps_primal_infeasible: T,
}

impl<T: RealField + Copy> Default for AdmmSettings<T> {
    fn default() -> Self {
        let floor: T = nalgebra::convert(1e-6);
        let hundred: T = nalgebra::convert(100.0);
        let tol = floor.max(hundred * T::default_epsilon());
        Self {
            rho: None,
            sigma: nalgebra::convert(1e-6),
            alpha: nalgebra::convert(1.6),
            max_iterations: 4000,
            check_interval: 10,
            eps_abs: tol,
            eps_rel: tol,
            eps_primal_infeasible: nalgebra::convert(1e-6),
        }
    }
}

impl<T: RealField + Copy> AdmmSettings<T> {
    /// Checks: ρ (when given), σ finite and positive, `0 < α < 2`, `max_iterations ≥ 1`,
    /// `check_interval ≥ 1`, tolerances finite and positive.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`] naming the first offending field otherwise.
    pub fn validate(&self) -> Result<(), QpError> {
        let positive = |v: T| v.is_finite() && v > T::zero();
        let two: T = nalgebra::convert(2.0);
        let checks = [
            (self.rho.is_none_or(positive), QpSetting::Rho),
            (positive(self.sigma), QpSetting::Sigma),
            (positive(self.alpha) && self.alpha < two, QpSetting::Alpha),
            (self.max_iterations >= 1, QpSetting::AdmmMaxIterations),
            (self.check_interval >= 1, QpSetting::CheckInterval),
            (positive(self.eps_abs), QpSetting::EpsAbs),
            (positive(self.eps_rel), QpSetting::EpsRel),
            (
                positive(self.eps_primal_infeasible),
                QpSetting::EpsPrimalInfeasible,
            ),
        ];
        first_failed(&checks)
    }
}

/// Factor and iterates of ADMM.
#[derive(Debug, Clone)]
pub(crate) struct AdmmCore<T, const N: usize, const M: usize> {
    /// Lower Cholesky factor of `H + (σ + ρ) I + ρ AᵀA`.
    kfac: SMatrix<T, N, N>,
    /// ρ and σ the factor was built with.
    rho: T,
    sigma: T,
    x: SVector<T, N>,
    zx: SVector<T, N>,
    yx: SVector<T, N>,
    dyx: SVector<T, N>,
    za: SVector<T, M>,
    ya: SVector<T, M>,
    dya: SVector<T, M>,
    xt: SVector<T, N>,
    axt: SVector<T, M>,
    has_iterate: bool,
}

impl<T: RealField + Copy, const N: usize, const M: usize> AdmmCore<T, N, M> {
    pub(crate) fn new(
        problem: &Problem<T, N, M>,
        settings: &AdmmSettings<T>,
    ) -> Result<Self, QpError> {
        let mut core = Self::zeroed();
        core.reinit(problem, settings)?;
        Ok(core)
    }

    /// Zero factor and iterates: the storage [`AdmmCore::reinit`] fills.
    pub(crate) fn zeroed() -> Self {
        Self::zeroed_with(T::zero())
    }
}

impl<T: Copy, const N: usize, const M: usize> AdmmCore<T, N, M> {
    /// [`AdmmCore::zeroed`] with the scalar's zero given, for `const` initializers (ρ and
    /// σ zero too: [`AdmmCore::reinit`] sets them).
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            kfac: crate::const_zeros(zero),
            rho: zero,
            sigma: zero,
            x: crate::const_zeros(zero),
            zx: crate::const_zeros(zero),
            yx: crate::const_zeros(zero),
            dyx: crate::const_zeros(zero),
            za: crate::const_zeros(zero),
            ya: crate::const_zeros(zero),
            dya: crate::const_zeros(zero),
            xt: crate::const_zeros(zero),
            axt: crate::const_zeros(zero),
            has_iterate: false,
        }
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> AdmmCore<T, N, M> {
    /// Forms and factorizes `K = H + (σ + ρ) I + ρ AᵀA` in place and clears the iterates,
    /// leaving `self` as [`AdmmCore::new`] builds it. On an error the factor is partly
    /// overwritten.
    pub(crate) fn reinit(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &AdmmSettings<T>,
    ) -> Result<(), QpError> {
        let sigma = settings.sigma;
        let n_t: T = nalgebra::convert(N as f64);
        let five: T = nalgebra::convert(5.0);
        let rho = settings
            .rho
            .unwrap_or_else(|| five * problem.h.trace() / n_t);
        self.kfac.copy_from(&problem.h);
        for c in 0..N {
            for r in c..N {
                let mut s = T::zero();
                for j in 0..M {
                    s += problem.at[(r, j)] * problem.at[(c, j)];
                }
                self.kfac[(r, c)] += rho * s;
            }
            self.kfac[(c, c)] += sigma + rho;
        }
        self.rho = rho;
        self.sigma = sigma;
        for v in [
            &mut self.x,
            &mut self.zx,
            &mut self.yx,
            &mut self.dyx,
            &mut self.xt,
        ] {
            v.fill(T::zero());
        }
        for v in [&mut self.za, &mut self.ya, &mut self.dya, &mut self.axt] {
            v.fill(T::zero());
        }
        self.has_iterate = false;
        if !cholesky_in_place(&mut self.kfac) {
            return Err(QpError::AdmmFactorizationFailed);
        }
        Ok(())
    }

    /// Starts from `x` with duals `(bound_duals, row_duals)` (e.g. an unfinished active-set
    /// iterate); `z` is `C x` projected on the box.
    pub(crate) fn seed(
        &mut self,
        problem: &Problem<T, N, M>,
        bounds: &Bounds<T, N, M>,
        sol: &Solution<T, N, M>,
    ) {
        let finite = sol.x.iter().all(|v| v.is_finite())
            && sol.bound_duals.iter().all(|v| v.is_finite())
            && sol.row_duals.iter().all(|v| v.is_finite());
        if !finite {
            self.has_iterate = false;
            return;
        }
        self.x = sol.x;
        self.yx = sol.bound_duals;
        self.ya = sol.row_duals;
        for i in 0..N {
            self.zx[i] = clamp(self.x[i], bounds.lower[i], bounds.upper[i]);
        }
        problem.a_mul(&self.x, &mut self.za);
        for j in 0..M {
            self.za[j] = clamp(self.za[j], bounds.row_lower[j], bounds.row_upper[j]);
        }
        self.has_iterate = true;
    }

    fn cold(&mut self, bounds: &Bounds<T, N, M>) {
        self.x.fill(T::zero());
        self.yx.fill(T::zero());
        self.ya.fill(T::zero());
        for i in 0..N {
            self.zx[i] = clamp(T::zero(), bounds.lower[i], bounds.upper[i]);
        }
        for j in 0..M {
            self.za[j] = clamp(T::zero(), bounds.row_lower[j], bounds.row_upper[j]);
        }
    }

    /// Runs ADMM from the kept iterate (`warm`) or from zero; returns outcome and iterations.
    /// `scratch_n` / `scratch_m` are workspace.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn run(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &AdmmSettings<T>,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm: bool,
        scratch_n: &mut SVector<T, N>,
        scratch_m: &mut SVector<T, M>,
    ) -> (Status, usize) {
        if !bounds.is_consistent() {
            return (Status::PrimalInfeasible, 0);
        }
        if !(warm && self.has_iterate) {
            self.cold(bounds);
        }
        self.has_iterate = true;
        let (rho, sigma, alpha) = (self.rho, self.sigma, settings.alpha);
        let one_minus_alpha = T::one() - alpha;
        let inv_rho = T::one() / rho;
        let zero = T::zero();
        let mut iterations = 0usize;
        while iterations < settings.max_iterations {
            iterations += 1;
            // x̃ = K⁻¹ (σ x − f + ρ z_x − y_x + Aᵀ(ρ z_a − y_a)).
            for i in 0..N {
                self.xt[i] = sigma * self.x[i] - f[i] + rho * self.zx[i] - self.yx[i];
            }
            for j in 0..M {
                let w = rho * self.za[j] - self.ya[j];
                let (row, start) = problem.row(j);
                axpy(
                    self.xt.as_mut_slice().get_mut(start..).unwrap_or(&mut []),
                    w,
                    row,
                );
            }
            forward_solve_lower(&self.kfac, self.xt.as_mut_slice());
            backward_solve_lower_t(&self.kfac, self.xt.as_mut_slice());
            problem.a_mul(&self.xt, &mut self.axt);
            for i in 0..N {
                let v = alpha * self.xt[i] + one_minus_alpha * self.zx[i];
                self.x[i] = alpha * self.xt[i] + one_minus_alpha * self.x[i];
                let z_new = clamp(v + self.yx[i] * inv_rho, bounds.lower[i], bounds.upper[i]);
                let dy = rho * (v - z_new);
                self.yx[i] += dy;
                self.dyx[i] = dy;
                self.zx[i] = z_new;
            }
            for j in 0..M {
                let v = alpha * self.axt[j] + one_minus_alpha * self.za[j];
                let z_new = clamp(
                    v + self.ya[j] * inv_rho,
                    bounds.row_lower[j],
                    bounds.row_upper[j],
                );
                let dy = rho * (v - z_new);
                self.ya[j] += dy;
                self.dya[j] = dy;
                self.za[j] = z_new;
            }
            if !iterations.is_multiple_of(settings.check_interval)
                && iterations < settings.max_iterations
            {
                continue;
            }
            if !self.x.iter().all(|v| v.is_finite()) || !self.yx.iter().all(|v| v.is_finite()) {
                self.has_iterate = false;
                return (Status::NumericalError, iterations);
            }
            // Primal residual ‖C x − z‖∞.
            problem.a_mul(&self.x, scratch_m);
            let mut prim = zero;
            let mut prim_scale = zero;
            for i in 0..N {
                prim = prim.max((self.x[i] - self.zx[i]).abs());
                prim_scale = prim_scale.max(self.x[i].abs()).max(self.zx[i].abs());
            }
            for j in 0..M {
                prim = prim.max((scratch_m[j] - self.za[j]).abs());
                prim_scale = prim_scale.max(scratch_m[j].abs()).max(self.za[j].abs());
            }
            // Dual residual ‖H x + f + Cᵀ y‖∞.
            problem.h_mul(&self.x, scratch_n);
            let hx_norm = scratch_n.amax();
            self.xt.copy_from(&self.yx);
            problem.at_mul_add(&self.ya, &mut self.xt);
            let cty_norm = self.xt.amax();
            let mut dual = zero;
            for i in 0..N {
                dual = dual.max((scratch_n[i] + f[i] + self.xt[i]).abs());
            }
            let dual_scale = hx_norm.max(cty_norm).max(f.amax());
            if prim <= settings.eps_abs + settings.eps_rel * prim_scale
                && dual <= settings.eps_abs + settings.eps_rel * dual_scale
            {
                return (Status::Optimal, iterations);
            }
            if self.primal_infeasible(problem, settings, bounds) {
                return (Status::PrimalInfeasible, iterations);
            }
        }
        (Status::MaxIterations, iterations)
    }

    /// OSQP's certificate: `‖Cᵀ δy‖∞ ≤ ε ‖δy‖∞` and `uᵀ δy₊ + lᵀ δy₋ < −ε ‖δy‖∞`.
    fn primal_infeasible(
        &mut self,
        problem: &Problem<T, N, M>,
        settings: &AdmmSettings<T>,
        bounds: &Bounds<T, N, M>,
    ) -> bool {
        let zero = T::zero();
        let norm = self.dyx.amax().max(self.dya.amax());
        if norm <= zero {
            return false;
        }
        let eps = settings.eps_primal_infeasible * norm;
        self.xt.copy_from(&self.dyx);
        problem.at_mul_add(&self.dya, &mut self.xt);
        if self.xt.amax() > eps {
            return false;
        }
        // A free side (beyond ±BOUND_INFINITY, up to the largest finite value) counts as
        // ±BOUND_INFINITY, as in OSQP: a δy pointing at it rules the certificate out
        // without overflowing the sum.
        let big: T = nalgebra::convert(crate::types::BOUND_INFINITY);
        let term = |d: T, lower: T, upper: T| {
            if d > zero {
                upper.min(big) * d
            } else if d < zero {
                lower.max(-big) * d
            } else {
                zero
            }
        };
        let mut support = zero;
        for i in 0..N {
            support += term(self.dyx[i], bounds.lower[i], bounds.upper[i]);
        }
        for j in 0..M {
            support += term(self.dya[j], bounds.row_lower[j], bounds.row_upper[j]);
        }
        support < -eps
    }

    /// Writes the projected `x`, the duals and the dual-derived working set into `sol`.
    pub(crate) fn fill(&self, bounds: &Bounds<T, N, M>, sol: &mut Solution<T, N, M>) {
        let zero = T::zero();
        let side = |y: T| {
            if y > zero {
                Activity::Upper
            } else if y < zero {
                Activity::Lower
            } else {
                Activity::Inactive
            }
        };
        for i in 0..N {
            let xi = self.x[i];
            sol.x[i] = if xi.is_finite() {
                clamp(xi, bounds.lower[i], bounds.upper[i])
            } else {
                clamp(zero, bounds.lower[i], bounds.upper[i])
            };
            sol.bound_duals[i] = self.yx[i];
            sol.certificate.working_set.bounds[i] = side(self.yx[i]);
        }
        for j in 0..M {
            sol.row_duals[j] = self.ya[j];
            sol.certificate.working_set.rows[j] = side(self.ya[j]);
        }
    }
}

/// `min(max(v, lo), hi)` (`lo` wins when `lo > hi`).
#[inline]
fn clamp<T: RealField + Copy>(v: T, lo: T, hi: T) -> T {
    v.min(hi).max(lo)
}

/// Runs ADMM into `solution` (shared with the composed solver).
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_admm<T: RealField + Copy, const N: usize, const M: usize>(
    problem: &Problem<T, N, M>,
    core: &mut AdmmCore<T, N, M>,
    settings: &AdmmSettings<T>,
    f: &SVector<T, N>,
    bounds: &Bounds<T, N, M>,
    warm: bool,
    solution: &mut Solution<T, N, M>,
    scratch_n: &mut SVector<T, N>,
    scratch_m: &mut SVector<T, M>,
) {
    let (status, iterations) = core.run(problem, settings, f, bounds, warm, scratch_n, scratch_m);
    core.fill(bounds, solution);
    solution.certificate.status = status;
    solution.certificate.solver = SolverKind::Admm;
    solution.certificate.iterations = iterations;
    let scales = problem.certify(f, bounds, solution, scratch_n, scratch_m);
    // ADMM's own test is on its unprojected iterate; the certificate of the projected point
    // is accepted within a factor 100 of the termination tolerances.
    let hundred: T = nalgebra::convert(100.0);
    downgrade_uncertified(
        solution,
        scales,
        hundred * (settings.eps_abs + settings.eps_rel),
    );
}

/// OSQP-style ADMM QP solver for fixed `H` and `A` (the fallback of
/// [`FallbackSolver`](crate::FallbackSolver)).
///
/// A `warm_start` of `Some(_)` continues from the previous solve's iterate (the working
/// set itself is not used: ADMM has none); `None` starts from zero.
#[derive(Debug, Clone)]
pub struct AdmmSolver<T, const N: usize, const M: usize> {
    problem: Problem<T, N, M>,
    core: AdmmCore<T, N, M>,
    settings: AdmmSettings<T>,
    solution: Solution<T, N, M>,
    scratch_n: SVector<T, N>,
    scratch_m: SVector<T, M>,
}

impl<T: RealField + Copy, const N: usize, const M: usize> AdmmSolver<T, N, M> {
    /// Validates `H` and `A` (as [`ActiveSetSolver::new`](crate::ActiveSetSolver::new)) and
    /// factorizes `H + (σ + ρ) I + ρ AᵀA`.
    ///
    /// # Errors
    /// [`QpError::InvalidSettings`], the data errors of `H` and `A`, and
    /// [`QpError::AdmmFactorizationFailed`]. `H` only needs to be symmetric positive
    /// semidefinite here, but it must be positive definite to be accepted (the other solvers
    /// need it, and the crate's problem class is strictly convex).
    pub fn new(
        h: &SMatrix<T, N, N>,
        a: &SMatrix<T, M, N>,
        settings: AdmmSettings<T>,
    ) -> Result<Self, QpError> {
        settings.validate()?;
        let problem = Problem::new(h, a)?;
        let mut check = problem.h;
        if !cholesky_in_place(&mut check) {
            return Err(QpError::HessianNotPositiveDefinite);
        }
        let core = AdmmCore::new(&problem, &settings)?;
        Ok(Self {
            problem,
            core,
            settings,
            solution: Solution::zeroed(),
            scratch_n: SVector::zeros(),
            scratch_m: SVector::zeros(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &AdmmSettings<T> {
        &self.settings
    }

    /// The answer of the last solve (before the first solve: zeros with status
    /// [`Status::NumericalError`]).
    pub fn solution(&self) -> &Solution<T, N, M> {
        &self.solution
    }
}

impl<T: RealField + Copy, const N: usize, const M: usize> QpSolver<T, N, M>
    for AdmmSolver<T, N, M>
{
    fn solve(
        &mut self,
        f: &SVector<T, N>,
        bounds: &Bounds<T, N, M>,
        warm_start: Option<&WorkingSet<N, M>>,
    ) -> Result<&Solution<T, N, M>, QpError> {
        validate_inputs(f, bounds)?;
        solve_admm(
            &self.problem,
            &mut self.core,
            &self.settings,
            f,
            bounds,
            warm_start.is_some(),
            &mut self.solution,
            &mut self.scratch_n,
            &mut self.scratch_m,
        );
        Ok(&self.solution)
    }
}
