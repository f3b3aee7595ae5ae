//! clarabel as a kept solver: built once for the constant `H` and `A`, then updated with
//! `update_q` / `update_b` for each instance (clarabel 0.11's `DefaultSolver` API), which
//! is its fastest honest mode on a sequence of QPs that share their matrices.
//!
//! The QP `min ½ xᵀHx + fᵀx  s.t. l ≤ x ≤ u, l_A ≤ A x ≤ u_A` is given to clarabel in its
//! conic form `A_c x + s = b, s ≥ 0` with `A_c = [I; −I; A; −A]` and
//! `b = [u; −l; u_A; −l_A]`, so only `q = f` and `b` change between instances. Presolve is
//! off (it may drop rows, after which data updates are refused).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSolver, IPSolver, SolverStatus, SupportedConeT};
use kestrel_qp::Bounds;
use nalgebra::{SMatrix, SVector};

use crate::error::BenchError;

/// One clarabel answer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ClarabelAnswer<const N: usize> {
    /// The primal point.
    pub x: SVector<f64, N>,
    /// clarabel's objective value.
    pub objective: f64,
    /// clarabel's status.
    pub status: SolverStatus,
    /// Interior-point iterations.
    pub iterations: u32,
}

impl<const N: usize> ClarabelAnswer<N> {
    /// `Solved` or `AlmostSolved`.
    pub fn is_solved(&self) -> bool {
        matches!(
            self.status,
            SolverStatus::Solved | SolverStatus::AlmostSolved
        )
    }
}

/// A kept clarabel solver for QPs with fixed `H` (`N × N`) and `A` (`M × N`).
pub struct ClarabelQp<const N: usize, const M: usize> {
    solver: DefaultSolver<f64>,
    q: Vec<f64>,
    b: Vec<f64>,
}

impl<const N: usize, const M: usize> std::fmt::Debug for ClarabelQp<N, M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ClarabelQp")
            .field("n", &N)
            .field("m", &M)
            .finish_non_exhaustive()
    }
}

/// clarabel's default settings (tolerances 1e-8) with presolve and printing off: the
/// configuration that is timed.
pub fn timing_settings() -> DefaultSettings<f64> {
    DefaultSettings {
        verbose: false,
        presolve_enable: false,
        ..DefaultSettings::default()
    }
}

/// Tight tolerances (1e-12 gap and feasibility) for the accuracy reference; not timed.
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

impl<const N: usize, const M: usize> ClarabelQp<N, M> {
    /// Builds the solver once from `H` (its upper triangle) and `A`, with the given settings
    /// (see [`timing_settings`], [`reference_settings`]).
    ///
    /// # Errors
    /// [`BenchError::Clarabel`] when clarabel rejects the data or the settings.
    pub fn new(
        h: &SMatrix<f64, N, N>,
        a: &SMatrix<f64, M, N>,
        settings: DefaultSettings<f64>,
    ) -> Result<Self, BenchError> {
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
        let p = CscMatrix::new(N, N, colptr, rowval, nzval);

        // A_c = [I; −I; A; −A], column by column.
        let rows = 2 * (N + M);
        let mut colptr = vec![0usize];
        let mut rowval = Vec::new();
        let mut nzval = Vec::new();
        for c in 0..N {
            rowval.push(c);
            nzval.push(1.0);
            rowval.push(N + c);
            nzval.push(-1.0);
            for r in 0..M {
                let v = a[(r, c)];
                if v != 0.0 {
                    rowval.push(2 * N + r);
                    nzval.push(v);
                }
            }
            for r in 0..M {
                let v = a[(r, c)];
                if v != 0.0 {
                    rowval.push(2 * N + M + r);
                    nzval.push(-v);
                }
            }
            colptr.push(rowval.len());
        }
        let a_c = CscMatrix::new(rows, N, colptr, rowval, nzval);
        let q = vec![0.0; N];
        let b = vec![1.0; rows];
        let cones = [SupportedConeT::NonnegativeConeT(rows)];
        let solver = DefaultSolver::new(&p, &q, &a_c, &b, &cones, settings)
            .map_err(|e| BenchError::Clarabel(e.to_string()))?;
        if !solver.is_data_update_allowed() {
            return Err(BenchError::Clarabel(
                "data updates are not allowed for this problem".into(),
            ));
        }
        Ok(Self { solver, q, b })
    }

    /// Updates `q` and `b` in place and solves.
    ///
    /// # Errors
    /// [`BenchError::Clarabel`] when an update is refused.
    pub fn solve(
        &mut self,
        f: &SVector<f64, N>,
        bounds: &Bounds<f64, N, M>,
    ) -> Result<ClarabelAnswer<N>, BenchError> {
        self.q.copy_from_slice(f.as_slice());
        let (upper, lower) = self.b.split_at_mut(N);
        upper.copy_from_slice(bounds.upper.as_slice());
        let (lower, rows) = lower.split_at_mut(N);
        for (dst, src) in lower.iter_mut().zip(bounds.lower.iter()) {
            *dst = -src;
        }
        let (row_upper, row_lower) = rows.split_at_mut(M);
        row_upper.copy_from_slice(bounds.row_upper.as_slice());
        for (dst, src) in row_lower.iter_mut().zip(bounds.row_lower.iter()) {
            *dst = -src;
        }
        let err = |e: clarabel::solver::DataUpdateError| BenchError::Clarabel(e.to_string());
        self.solver.update_q(&self.q).map_err(err)?;
        self.solver.update_b(&self.b).map_err(err)?;
        self.solver.solve();
        let sol = &self.solver.solution;
        let mut x = SVector::<f64, N>::zeros();
        for (dst, src) in x.iter_mut().zip(sol.x.iter()) {
            *dst = *src;
        }
        Ok(ClarabelAnswer {
            x,
            objective: sol.obj_val,
            status: sol.status,
            iterations: sol.iterations,
        })
    }
}
