//! clarabel on the dense QP of the Kestrel solvers.
//!
//! The QP goes to clarabel in its conic form `A_c x + s = b, s ∈ K`. [`solve_with`] puts a
//! constraint with `l == u` into the zero cone and every other one into two rows of the
//! non-negative cone (`c x ≤ u`, `−c x ≤ −l`). [`ClarabelQp`] keeps one structure for every
//! instance, `A_c = [I; −I; A; −A]`, `b = [u; −l; u_A; −l_A]`, so only `q = f` and `b`
//! change between instances; presolve is off in its settings (it may drop rows, after which
//! data updates are refused).
//!
//! clarabel's duals `z ∈ K*` satisfy `P x + q + A_cᵀ z = 0`; the dual of constraint `k` in
//! the convention of `kestrel_qp::Solution` is `z(c x ≤ u) − z(−c x ≤ −l)` (or `z` of its
//! zero-cone row), so that `H x + f + z_bounds + Aᵀ y_rows = 0`.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use kestrel_qp::Bounds;
use nalgebra::{SMatrix, SVector};
use std::fmt;

/// clarabel rejected the data, the settings or an update.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct OracleError(pub String);

impl fmt::Display for OracleError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for OracleError {}

/// clarabel's verdict, coarsened.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// `Solved` or `AlmostSolved`.
    Solved,
    /// `PrimalInfeasible` or `AlmostPrimalInfeasible`.
    Infeasible,
    /// Anything else (iteration cap, numerical trouble, dual infeasibility).
    Other,
}

impl Verdict {
    fn of(status: SolverStatus) -> Self {
        match status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => Self::Solved,
            SolverStatus::PrimalInfeasible | SolverStatus::AlmostPrimalInfeasible => {
                Self::Infeasible
            }
            _ => Self::Other,
        }
    }
}

/// One clarabel answer, duals in the convention of `kestrel_qp::Solution`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Answer<const N: usize, const M: usize> {
    /// The coarse verdict.
    pub verdict: Verdict,
    /// clarabel's own status.
    pub status: SolverStatus,
    /// The primal point.
    pub x: SVector<f64, N>,
    /// Duals of the simple bounds (positive on an active upper bound).
    pub bound_duals: SVector<f64, N>,
    /// Duals of the rows (positive on an active upper side).
    pub row_duals: SVector<f64, M>,
    /// clarabel's objective value.
    pub objective: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

impl<const N: usize, const M: usize> Answer<N, M> {
    /// `Solved` or `AlmostSolved`.
    pub fn is_solved(&self) -> bool {
        self.verdict == Verdict::Solved
    }
}

/// clarabel's default settings (tolerances 1e-8) with presolve and printing off: the
/// configuration that the benchmark times.
pub fn timing_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        ..DefaultSettings::default()
    }
}

/// Tight tolerances (1e-12 gap and feasibility), presolve off: the accuracy reference of
/// the benchmark corpus and of the MPC tests.
pub fn reference_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        max_iter: 400,
        tol_gap_abs: 1e-12,
        tol_gap_rel: 1e-12,
        tol_feas: 1e-12,
        tol_ktratio: 1e-10,
        ..DefaultSettings::default()
    }
}

/// Tighter still (1e-13 gap and feasibility, 1e-10 infeasibility), presolve on: the
/// reference of the random QPs of the solver tests, whose free sides presolve drops.
pub fn strict_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        max_iter: 400,
        tol_gap_abs: 1e-13,
        tol_gap_rel: 1e-13,
        tol_feas: 1e-13,
        tol_infeas_abs: 1e-10,
        tol_infeas_rel: 1e-10,
        tol_ktratio: 1e-10,
        ..DefaultSettings::default()
    }
}

/// One conic row: the constraint it comes from (`k < N` a bound, else row `k − N`) and the
/// sign of its normal.
#[derive(Debug, Clone, Copy)]
struct RowOrigin {
    constraint: usize,
    sign: f64,
}

/// The upper triangle of `H` in CSC.
fn upper_triangle<const N: usize>(h: &SMatrix<f64, N, N>) -> CscMatrix<f64> {
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..N {
        for r in 0..=c {
            let v = h[(r, c)];
            if v != 0.0 {
                rowval.push(r);
                nzval.push(v);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(N, N, colptr, rowval, nzval)
}

/// The normal of constraint `k`: `e_k` for a bound, row `k − N` of `A`.
fn normal<const N: usize, const M: usize>(a: &SMatrix<f64, M, N>, k: usize) -> SVector<f64, N> {
    if k < N {
        let mut e = SVector::<f64, N>::zeros();
        e[k] = 1.0;
        e
    } else {
        a.row(k - N).transpose()
    }
}

/// `A_c` in CSC from its rows (each `sign · normal of constraint`).
fn conic_matrix<const N: usize, const M: usize>(
    a: &SMatrix<f64, M, N>,
    rows: &[RowOrigin],
) -> CscMatrix<f64> {
    let normals: Vec<SVector<f64, N>> = rows
        .iter()
        .map(|r| normal(a, r.constraint) * r.sign)
        .collect();
    let mut colptr = vec![0usize];
    let mut rowval = Vec::new();
    let mut nzval = Vec::new();
    for c in 0..N {
        for (r, normal) in normals.iter().enumerate() {
            if normal[c] != 0.0 {
                rowval.push(r);
                nzval.push(normal[c]);
            }
        }
        colptr.push(rowval.len());
    }
    CscMatrix::new(rows.len(), N, colptr, rowval, nzval)
}

/// The sides `(l, u)` of constraint `k`.
fn sides<const N: usize, const M: usize>(bounds: &Bounds<f64, N, M>, k: usize) -> (f64, f64) {
    if k < N {
        (bounds.lower[k], bounds.upper[k])
    } else {
        (bounds.row_lower[k - N], bounds.row_upper[k - N])
    }
}

/// The right-hand side of each conic row.
fn rhs<const N: usize, const M: usize>(
    bounds: &Bounds<f64, N, M>,
    rows: &[RowOrigin],
    b: &mut [f64],
) {
    for (dst, r) in b.iter_mut().zip(rows) {
        let (lo, hi) = sides(bounds, r.constraint);
        *dst = if r.sign > 0.0 { hi } else { -lo };
    }
}

/// clarabel's solution mapped back to the QP's primal point and signed duals.
fn answer<const N: usize, const M: usize>(
    solver: &DefaultSolver<f64>,
    rows: &[RowOrigin],
) -> Answer<N, M> {
    let sol = &solver.solution;
    let x = SVector::<f64, N>::from_fn(|i, _| sol.x.get(i).copied().unwrap_or(f64::NAN));
    let mut duals = vec![0.0; N + M];
    for (r, origin) in rows.iter().enumerate() {
        duals[origin.constraint] += origin.sign * sol.z.get(r).copied().unwrap_or(f64::NAN);
    }
    Answer {
        verdict: Verdict::of(sol.status),
        status: sol.status,
        x,
        bound_duals: SVector::from_fn(|i, _| duals[i]),
        row_duals: SVector::from_fn(|j, _| duals[N + j]),
        objective: sol.obj_val,
        iterations: sol.iterations,
    }
}

/// Solves the QP once with [`strict_settings`].
///
/// # Errors
/// When clarabel rejects the data.
pub fn solve<const N: usize, const M: usize>(
    h: &SMatrix<f64, N, N>,
    a: &SMatrix<f64, M, N>,
    f: &SVector<f64, N>,
    bounds: &Bounds<f64, N, M>,
) -> Result<Answer<N, M>, OracleError> {
    solve_with(h, a, f, bounds, strict_settings())
}

/// Solves the QP once with the given settings: constraints with `l == u` in the zero cone,
/// the others as two non-negative rows.
///
/// # Errors
/// When clarabel rejects the data or the settings.
pub fn solve_with<const N: usize, const M: usize>(
    h: &SMatrix<f64, N, N>,
    a: &SMatrix<f64, M, N>,
    f: &SVector<f64, N>,
    bounds: &Bounds<f64, N, M>,
    settings: DefaultSettings<f64>,
) -> Result<Answer<N, M>, OracleError> {
    let mut equalities = Vec::new();
    let mut inequalities = Vec::new();
    for k in 0..N + M {
        let (lo, hi) = sides(bounds, k);
        if lo == hi {
            equalities.push(RowOrigin {
                constraint: k,
                sign: 1.0,
            });
        } else {
            for sign in [1.0, -1.0] {
                inequalities.push(RowOrigin {
                    constraint: k,
                    sign,
                });
            }
        }
    }
    let mut cones = Vec::new();
    if !equalities.is_empty() {
        cones.push(SupportedConeT::ZeroConeT(equalities.len()));
    }
    if !inequalities.is_empty() {
        cones.push(SupportedConeT::NonnegativeConeT(inequalities.len()));
    }
    let rows: Vec<RowOrigin> = equalities.into_iter().chain(inequalities).collect();
    let a_c = conic_matrix(a, &rows);
    let mut b = vec![0.0; rows.len()];
    rhs(bounds, &rows, &mut b);
    let q: Vec<f64> = f.iter().copied().collect();
    let mut solver = DefaultSolver::new(&upper_triangle(h), &q, &a_c, &b, &cones, settings)
        .map_err(|e| OracleError(e.to_string()))?;
    solver.solve();
    Ok(answer(&solver, &rows))
}

/// A kept clarabel solver for QPs with fixed `H` (`N × N`) and `A` (`M × N`).
pub struct ClarabelQp<const N: usize, const M: usize> {
    solver: DefaultSolver<f64>,
    rows: Vec<RowOrigin>,
    q: Vec<f64>,
    b: Vec<f64>,
}

impl<const N: usize, const M: usize> fmt::Debug for ClarabelQp<N, M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("n", &N)
            .field("m", &M)
            .finish_non_exhaustive()
    }
}

impl<const N: usize, const M: usize> ClarabelQp<N, M> {
    /// Builds the solver once from `H` (its upper triangle) and `A`, with the given settings
    /// (see [`timing_settings`], [`reference_settings`]; presolve must be off for the data
    /// updates).
    ///
    /// # Errors
    /// When clarabel rejects the data or the settings, or refuses data updates.
    pub fn new(
        h: &SMatrix<f64, N, N>,
        a: &SMatrix<f64, M, N>,
        settings: DefaultSettings<f64>,
    ) -> Result<Self, OracleError> {
        // A_c = [I; −I; A; −A].
        let rows: Vec<RowOrigin> = (0..N)
            .map(|k| (k, 1.0))
            .chain((0..N).map(|k| (k, -1.0)))
            .chain((N..N + M).map(|k| (k, 1.0)))
            .chain((N..N + M).map(|k| (k, -1.0)))
            .map(|(constraint, sign)| RowOrigin { constraint, sign })
            .collect();
        let a_c = conic_matrix(a, &rows);
        let q = vec![0.0; N];
        let b = vec![1.0; rows.len()];
        let cones = [SupportedConeT::NonnegativeConeT(rows.len())];
        let solver = DefaultSolver::new(&upper_triangle(h), &q, &a_c, &b, &cones, settings)
            .map_err(|e| OracleError(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(OracleError(
                "data updates are not allowed for this problem".into(),
            ));
        }
        Ok(Self { solver, rows, q, b })
    }

    /// Updates `q` and `b` in place and solves.
    ///
    /// # Errors
    /// When clarabel refuses an update.
    pub fn solve(
        &mut self,
        f: &SVector<f64, N>,
        bounds: &Bounds<f64, N, M>,
    ) -> Result<Answer<N, M>, OracleError> {
        self.q.copy_from_slice(f.as_slice());
        rhs(bounds, &self.rows, &mut self.b);
        let err = |e: clarabel::solver::DataUpdateError| OracleError(e.to_string());
        self.solver.update_q(&self.q).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.solve();
        Ok(answer(&self.solver, &self.rows))
    }
}
