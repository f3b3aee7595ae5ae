//! The MPC's per-axis solve ([`kestrel_mpc::AxisQp`], three of them) behind the
//! full-problem [`QpSolver`] interface, so the harness times it on the same 60-variable
//! instances as the dense solvers.
//!
//! Each solve cuts `f`, the bounds and the warm start into their axis blocks, solves the
//! axes in order x, y, z exactly as `kestrel_mpc::Mpc::step` does, and puts the answers
//! side by side. The combined certificate: `status` is the worst axis status
//! (`PrimalInfeasible`, then `NumericalError`, then `MaxIterations`, else `Optimal`);
//! `solver` is [`SolverKind::ActiveSet`] only when no axis was answered by ADMM;
//! `iterations` and `objective` are the sums over the axes; the residuals the largest axis
//! residuals; the working set the three axis sets side by side.

use kestrel_mpc::axis::{larger, worse};
use kestrel_mpc::dense::{axis_vector, axis_working_set};
use kestrel_mpc::{Axis, AxisQp, Condensing};
use kestrel_qp::{
    Bounds, FallbackSettings, KktResiduals, QpError, QpSolver, Solution, SolverKind, Status,
    WorkingSet,
};
use nalgebra::SVector;

use crate::corpus::{HORIZON, NV};

/// Three axis QPs of the MPC on the full corpus problem; see the [module docs](self).
#[derive(Debug, Clone)]
pub struct SplitQp {
    condensing: Box<Condensing<f64, HORIZON>>,
    axes: [AxisQp<f64, HORIZON>; 3],
    solution: Solution<f64, NV, NV>,
}

impl SplitQp {
    /// The three axis QPs of `condensing`, factorized with `settings`.
    ///
    /// # Errors
    /// As [`AxisQp::new`].
    pub fn new(
        condensing: &Condensing<f64, HORIZON>,
        settings: FallbackSettings<f64>,
    ) -> Result<Self, QpError> {
        let [x, y, z] = Axis::ALL.map(|axis| AxisQp::new(condensing, axis, settings));
        Ok(Self {
            condensing: Box::new(condensing.clone()),
            axes: [x?, y?, z?],
            solution: Solution::zeroed(),
        })
    }

    /// The QP of one axis (its last answer and outcome).
    pub fn axis(&self, axis: Axis) -> &AxisQp<f64, HORIZON> {
        &self.axes[axis as usize]
    }
}

impl QpSolver<f64, NV, NV> for SplitQp {
    fn solve(
        &mut self,
        f: &SVector<f64, NV>,
        bounds: &Bounds<f64, NV, NV>,
        warm_start: Option<&WorkingSet<NV, NV>>,
    ) -> Result<&Solution<f64, NV, NV>, QpError> {
        if !f.iter().all(|v| v.is_finite()) {
            return Err(QpError::NonFiniteLinearCost);
        }
        bounds.validate()?;
        let out = &mut self.solution;
        let mut status = Status::Optimal;
        let mut all_active_set = true;
        let mut iterations = 0usize;
        let mut objective = 0.0;
        let mut residuals = KktResiduals {
            stationarity: 0.0,
            primal: 0.0,
            complementarity: 0.0,
        };
        for (axis, qp) in Axis::ALL.into_iter().zip(self.axes.iter_mut()) {
            let offset = axis as usize * HORIZON;
            let axis_f = axis_vector::<f64, HORIZON, NV>(f, axis);
            let axis_bounds = Bounds::new(
                axis_vector::<f64, HORIZON, NV>(&bounds.lower, axis),
                axis_vector::<f64, HORIZON, NV>(&bounds.upper, axis),
                axis_vector::<f64, HORIZON, NV>(&bounds.row_lower, axis),
                axis_vector::<f64, HORIZON, NV>(&bounds.row_upper, axis),
            );
            let axis_warm = warm_start.map(|w| axis_working_set::<HORIZON, NV>(w, axis));
            let sol = qp.solve(
                &self.condensing,
                axis,
                &axis_f,
                &axis_bounds,
                axis_warm.as_ref(),
            )?;
            out.x.fixed_rows_mut::<HORIZON>(offset).copy_from(&sol.x);
            out.bound_duals
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&sol.bound_duals);
            out.row_duals
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&sol.row_duals);
            let cert = &sol.certificate;
            let full = &mut out.certificate.working_set;
            full.bounds[offset..offset + HORIZON].copy_from_slice(&cert.working_set.bounds);
            full.rows[offset..offset + HORIZON].copy_from_slice(&cert.working_set.rows);
            status = worse(status, cert.status);
            all_active_set &= cert.solver != SolverKind::Admm;
            iterations += cert.iterations;
            objective += cert.objective;
            residuals.stationarity = larger(residuals.stationarity, cert.residuals.stationarity);
            residuals.primal = larger(residuals.primal, cert.residuals.primal);
            residuals.complementarity =
                larger(residuals.complementarity, cert.residuals.complementarity);
        }
        let cert = &mut out.certificate;
        cert.status = status;
        cert.solver = if all_active_set {
            SolverKind::ActiveSet
        } else {
            SolverKind::Admm
        };
        cert.iterations = iterations;
        cert.objective = objective;
        cert.residuals = residuals;
        Ok(&self.solution)
    }
}
