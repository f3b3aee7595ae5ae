//! KKT residuals of a primal-dual point of the QP, recomputed in f64 from the data, `x`
//! and the duals (never from a solver's own certificate).
//!
//! Duals follow `kestrel_qp::Solution`: one per bound (`z`) and per row (`y`), negative on
//! an active lower side, positive on an active upper side, so that at an optimum
//! `H x + f + z + Aᵀ y = 0`.

use kestrel_qp::{BOUND_INFINITY, Bounds};
use nalgebra::{SMatrix, SVector};

/// The residuals of one point, infinity norms, and the scales they are judged against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kkt {
    /// `‖H x + f + z + Aᵀ y‖∞`.
    pub stationarity: f64,
    /// Largest violation of `l ≤ x ≤ u` and `l_A ≤ A x ≤ u_A` (0 when all hold).
    pub primal: f64,
    /// Largest `|dual| · distance to the side of its sign`; a dual on a free side
    /// (beyond `±1e30`) counts as `|dual| · (1 + |value|)`.
    pub complementarity: f64,
    /// `max(1, ‖H x‖∞, ‖f‖∞)`.
    pub dual_scale: f64,
    /// `max(1, ‖x‖∞, ‖A x‖∞)`.
    pub primal_scale: f64,
}

impl Kkt {
    /// Every residual within `tol` relative to its scale: stationarity against
    /// `dual_scale`, primal against `primal_scale`, complementarity against both.
    pub fn within(&self, tol: f64) -> bool {
        self.stationarity <= tol * self.dual_scale
            && self.primal <= tol * self.primal_scale
            && self.complementarity <= tol * self.dual_scale * self.primal_scale
    }

    /// The largest of the three residuals, each divided by its scale.
    pub fn relative(&self) -> f64 {
        (self.stationarity / self.dual_scale)
            .max(self.primal / self.primal_scale)
            .max(self.complementarity / (self.dual_scale * self.primal_scale))
    }
}

/// `|dual| ·` the distance from `value` to the side the dual's sign points at.
fn complementarity(value: f64, lower: f64, upper: f64, dual: f64) -> f64 {
    let side = if dual > 0.0 {
        upper
    } else if dual < 0.0 {
        lower
    } else {
        return 0.0;
    };
    let distance = if side.abs() >= BOUND_INFINITY {
        1.0 + value.abs()
    } else {
        (side - value).abs()
    };
    dual.abs() * distance
}

/// The residuals of `(x, z, y)` on the QP.
pub fn kkt<const N: usize, const M: usize>(
    h: &SMatrix<f64, N, N>,
    a: &SMatrix<f64, M, N>,
    f: &SVector<f64, N>,
    bounds: &Bounds<f64, N, M>,
    x: &SVector<f64, N>,
    bound_duals: &SVector<f64, N>,
    row_duals: &SVector<f64, M>,
) -> Kkt {
    let hx = h * x;
    let ax = a * x;
    let gradient = hx + f + bound_duals + a.transpose() * row_duals;
    let mut primal = 0.0f64;
    let mut comp = 0.0f64;
    for i in 0..N {
        let (l, u) = (bounds.lower[i], bounds.upper[i]);
        primal = primal.max(l - x[i]).max(x[i] - u);
        comp = comp.max(complementarity(x[i], l, u, bound_duals[i]));
    }
    for j in 0..M {
        let (l, u) = (bounds.row_lower[j], bounds.row_upper[j]);
        primal = primal.max(l - ax[j]).max(ax[j] - u);
        comp = comp.max(complementarity(ax[j], l, u, row_duals[j]));
    }
    let norm = |v: &[f64]| v.iter().fold(0.0f64, |m, e| m.max(e.abs()));
    Kkt {
        stationarity: norm(gradient.as_slice()),
        primal,
        complementarity: comp,
        dual_scale: 1f64.max(norm(hx.as_slice())).max(norm(f.as_slice())),
        primal_scale: 1f64.max(norm(x.as_slice())).max(norm(ax.as_slice())),
    }
}

/// How far two sets of duals are apart: elementwise (`‖z₁ − z₂‖∞` and `‖y₁ − y₂‖∞`
/// together) and in the force they exert on `x` (`‖(z₁ − z₂) + Aᵀ(y₁ − y₂)‖∞`, which is
/// small whenever both meet stationarity at the same `x`, even where the duals are not
/// unique), both divided by `max(1, ‖z₂‖∞, ‖y₂‖∞)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DualGap {
    /// Relative elementwise distance.
    pub elementwise: f64,
    /// Relative distance of the forces.
    pub force: f64,
}

/// The distance of the duals `(z, y)` from the reference duals `(z_ref, y_ref)`.
pub fn dual_gap<const N: usize, const M: usize>(
    a: &SMatrix<f64, M, N>,
    (z, y): (&SVector<f64, N>, &SVector<f64, M>),
    (z_ref, y_ref): (&SVector<f64, N>, &SVector<f64, M>),
) -> DualGap {
    let dz = z - z_ref;
    let dy = y - y_ref;
    let scale = 1f64.max(z_ref.amax()).max(y_ref.amax());
    DualGap {
        elementwise: dz.amax().max(dy.amax()) / scale,
        force: (dz + a.transpose() * dy).amax() / scale,
    }
}
