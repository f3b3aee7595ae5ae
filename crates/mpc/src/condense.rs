//! Condensing of eq. (8)–(10) into a dense QP in the `3N` accelerations.
//!
//! # Prediction model, eq. (8)–(9)
//!
//! Each axis is a double integrator `[p, v]` driven by the acceleration `u`, discretized
//! exactly with a zero-order hold at `T_s`:
//!
//! ```text
//! A_d = [1 T_s; 0 1],   B_d = [T_s²/2; T_s]
//! ```
//!
//! so, for `i = 0 … N−1` (prediction `k+1+i`) and input `u_j = u_{k+j}`,
//!
//! ```text
//! p_{k+1+i} = p_k + (i+1) T_s v_k + Σ_{j≤i} T_s² (i − j + ½) u_j      (Γ_p)
//! v_{k+1+i} = v_k + Σ_{j≤i} T_s u_j                                  (Γ_v)
//! ```
//!
//! # Decision-variable ordering
//!
//! Per-axis blocks: `u = [a_x,0 … a_x,N−1, a_y,0 … a_y,N−1, a_z,0 … a_z,N−1]`, i.e. index
//! `axis · N + step` ([`variable_index`]). The 3N acceleration-rate rows use the same
//! ordering. With diagonal weights and per-axis bounds the Hessian and the rate matrix are
//! block diagonal with three `N × N` blocks, so the 60-variable QP separates into three
//! 20-variable QPs; [`Condensing`] exposes each block ([`Condensing::axis_hessian`],
//! [`Condensing::axis_rate_matrix`], [`Condensing::axis_linear_term`],
//! [`Condensing::axis_bounds`]).
//!
//! # Cost, eq. (10)
//!
//! Per axis, with the free-response errors `e_p,i = p_k + (i+1) T_s v_k − p^r_{k+1+i}` and
//! `e_v,i = v_k − v^r_{k+1+i}` and the increment matrix `D` (`(Du)_0 = u_0`,
//! `(Du)_j = u_j − u_{j−1}`):
//!
//! ```text
//! J = q_p ‖Γ_p u + e_p‖² + q_v ‖Γ_v u + e_v‖² + r ‖u‖² + r_Δ ‖D u − e_0 u_prev‖²
//!   = ½ uᵀ H u + fᵀ u + c
//! H = 2 (q_p Γ_pᵀΓ_p + q_v Γ_vᵀΓ_v + r I + r_Δ DᵀD)                      (constant)
//! f = 2 q_p Γ_pᵀ e_p + 2 q_v Γ_vᵀ e_v − 2 r_Δ u_prev e_0
//! c = q_p ‖e_p‖² + q_v ‖e_v‖² + r_Δ u_prev²
//! ```
//!
//! Written as `f = F_x x_k + F_r r + F_u u_prev`, `F_x = 2(q_p Γ_pᵀ Φ_p + q_v Γ_vᵀ Φ_v)`,
//! `F_r = −2[q_p Γ_pᵀ, q_v Γ_vᵀ]` and `F_u = −2 r_Δ e_0`; the code evaluates the same thing
//! in the factored form above: the free response (O(N)), then two transposed `N × N`
//! matrix–vector products per axis, which also yields `c` for the reported cost.

use nalgebra::{RealField, SMatrix, SVector, Vector3};

use crate::error::MpcSettingsError;
use crate::kernels::tr_mul;
use crate::reference::{ReferencePreview, TranslationalState};
use crate::settings::MpcSettings;

/// One translational axis of the inertial frame.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Axis {
    /// x, north/forward.
    X = 0,
    /// y.
    Y = 1,
    /// z, up.
    Z = 2,
}

impl Axis {
    /// All three axes in variable order.
    pub const ALL: [Axis; 3] = [Axis::X, Axis::Y, Axis::Z];
}

/// Index of acceleration `u_{k+step}` of `axis` in the decision vector (per-axis blocks).
pub const fn variable_index<const HORIZON: usize>(axis: Axis, step: usize) -> usize {
    axis as usize * HORIZON + step
}

/// Diagonal weights of one axis in eq. (10).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisWeights<T> {
    /// `Q_p` entry, 1/m².
    pub position: T,
    /// `Q_v` entry, s²/m².
    pub velocity: T,
    /// `R` entry, s⁴/m².
    pub acceleration: T,
    /// `R_Δ` entry, s⁴/m².
    pub increment: T,
}

/// Simple bounds and rate-row bounds of the condensed QP, in the variable ordering of the
/// module docs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QpBounds<T, const NV: usize> {
    /// Lower acceleration bounds `l`, m/s².
    pub lower: SVector<T, NV>,
    /// Upper acceleration bounds `u`, m/s².
    pub upper: SVector<T, NV>,
    /// Lower bounds of the rate rows `l_A` (row `axis·N + step`), m/s².
    pub row_lower: SVector<T, NV>,
    /// Upper bounds of the rate rows `u_A`, m/s².
    pub row_upper: SVector<T, NV>,
}

/// Simple bounds and rate-row bounds of one axis (the `N`-variable sub-QP).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBounds<T, const HORIZON: usize> {
    /// Lower acceleration bounds, m/s².
    pub lower: SVector<T, HORIZON>,
    /// Upper acceleration bounds, m/s².
    pub upper: SVector<T, HORIZON>,
    /// Lower bounds of the rate rows, m/s².
    pub row_lower: SVector<T, HORIZON>,
    /// Upper bounds of the rate rows, m/s².
    pub row_upper: SVector<T, HORIZON>,
}

/// Predicted positions and velocities at `k+1 … k+N`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction<T, const HORIZON: usize> {
    /// Predicted positions, m.
    pub position: [Vector3<T>; HORIZON],
    /// Predicted velocities, m/s.
    pub velocity: [Vector3<T>; HORIZON],
}

/// The constant part of the condensed problem: the response matrices `Γ_p, Γ_v`, the
/// weights, and the inverses of the per-axis Hessian blocks (for the unconstrained
/// solution). The Hessian blocks themselves are not stored: each axis QP holds its own
/// (the one copy the tick uses), and [`Condensing::axis_hessian`] forms one on demand.
#[derive(Debug, Clone)]
pub struct Condensing<T, const HORIZON: usize> {
    sample_time: T,
    position_response: SMatrix<T, HORIZON, HORIZON>,
    velocity_response: SMatrix<T, HORIZON, HORIZON>,
    weights: [AxisWeights<T>; 3],
    hessian_inverse: [SMatrix<T, HORIZON, HORIZON>; 3],
}

impl<T: Copy, const HORIZON: usize> Condensing<T, HORIZON> {
    /// All-zero blocks (no problem), with the scalar's zero given: the placeholder of
    /// [`crate::Mpc::zeroed_with`], usable in a `const` initializer.
    pub(crate) const fn zeroed_with(zero: T) -> Self {
        Self {
            sample_time: zero,
            position_response: kestrel_qp::const_zeros(zero),
            velocity_response: kestrel_qp::const_zeros(zero),
            weights: [AxisWeights {
                position: zero,
                velocity: zero,
                acceleration: zero,
                increment: zero,
            }; 3],
            hessian_inverse: [kestrel_qp::const_zeros(zero); 3],
        }
    }
}

impl<T: RealField + Copy, const HORIZON: usize> Condensing<T, HORIZON> {
    /// Condenses the problem for the weights and sample time of `settings` (validated).
    ///
    /// # Errors
    /// As [`Condensing::reinit`].
    pub fn new(settings: &MpcSettings<T>) -> Result<Self, MpcSettingsError> {
        let mut condensing = Self::zeroed_with(T::zero());
        condensing.reinit(settings)?;
        Ok(condensing)
    }

    /// Condenses the problem for `settings` in place. The largest temporaries are one
    /// Hessian block and its Cholesky factor and inverse (`N × N` each), whatever the
    /// size of `self`.
    ///
    /// # Errors
    /// A setting out of range ([`MpcSettings::validate`]) or an axis whose weights are all
    /// zero ([`MpcSettingsError::HessianNotPositiveDefinite`]): found before anything is written,
    /// `self` is unchanged. A block whose factorization fails in spite of a positive
    /// weight (weights so small that the factor underflows) is reported the same way
    /// after the blocks were written: `self` then holds a partly condensed problem that
    /// its caller must not use (the MPC marks itself unfactorized).
    // Out of line: keeps the block temporaries out of the caller's frame.
    #[inline(never)]
    pub fn reinit(&mut self, settings: &MpcSettings<T>) -> Result<(), MpcSettingsError> {
        const { assert!(HORIZON > 0, "the MPC horizon must be at least one sample") };
        let weights = Self::checked_weights(settings)?;
        let ts = settings.sample_time;
        let half: T = nalgebra::convert(0.5);
        for j in 0..HORIZON {
            for i in 0..HORIZON {
                let (p, v) = if j <= i {
                    (
                        ts * ts * (nalgebra::convert::<f64, T>((i - j) as f64) + half),
                        ts,
                    )
                } else {
                    (T::zero(), T::zero())
                };
                self.position_response[(i, j)] = p;
                self.velocity_response[(i, j)] = v;
            }
        }
        self.sample_time = ts;
        self.weights = weights;
        for axis in Axis::ALL {
            self.invert_block(axis)?;
        }
        Ok(())
    }

    /// The checks of [`Condensing::reinit`] that come before anything is written: the
    /// settings, and a positive weight on every axis (without one the block is zero).
    ///
    /// # Errors
    /// As [`MpcSettings::validate`]; [`MpcSettingsError::HessianNotPositiveDefinite`].
    pub fn checked_weights(
        settings: &MpcSettings<T>,
    ) -> Result<[AxisWeights<T>; 3], MpcSettingsError> {
        settings.validate()?;
        // Zipped, not indexed by axis: no bounds check.
        let mut weights = [AxisWeights {
            position: T::zero(),
            velocity: T::zero(),
            acceleration: T::zero(),
            increment: T::zero(),
        }; 3];
        for ((((w, &position), &velocity), &acceleration), &increment) in weights
            .iter_mut()
            .zip(&settings.position_weight)
            .zip(&settings.velocity_weight)
            .zip(&settings.acceleration_weight)
            .zip(&settings.acceleration_increment_weight)
        {
            *w = AxisWeights {
                position,
                velocity,
                acceleration,
                increment,
            };
        }
        let positive = |w: &AxisWeights<T>| {
            [w.position, w.velocity, w.acceleration, w.increment]
                .iter()
                .any(|v| *v > T::zero())
        };
        if weights.iter().all(positive) {
            Ok(weights)
        } else {
            Err(MpcSettingsError::HessianNotPositiveDefinite)
        }
    }

    /// Sample time `T_s`, s.
    pub fn sample_time(&self) -> T {
        self.sample_time
    }

    /// Weights of `axis`.
    pub fn axis_weights(&self, axis: Axis) -> &AxisWeights<T> {
        &self.weights[axis as usize]
    }

    /// `Γ_p`: row `i` maps the inputs to `p_{k+1+i}` (without the free response).
    pub fn position_response(&self) -> &SMatrix<T, HORIZON, HORIZON> {
        &self.position_response
    }

    /// `Γ_v`: row `i` maps the inputs to `v_{k+1+i}` (without the free response).
    pub fn velocity_response(&self) -> &SMatrix<T, HORIZON, HORIZON> {
        &self.velocity_response
    }

    /// Hessian block `H_axis` (`N × N`) of `axis`,
    /// `2 (Γ_pᵀΓ_p q_p + Γ_vᵀΓ_v q_v + I r + DᵀD r_Δ)`, formed from the response matrices
    /// (not stored; the axis QP keeps the copy a tick uses).
    pub fn axis_hessian(&self, axis: Axis) -> SMatrix<T, HORIZON, HORIZON> {
        SMatrix::<T, HORIZON, HORIZON>::from_fn(|r, c| self.axis_hessian_entry(axis, r, c))
    }

    /// The inverse of the Hessian block of `axis`, formed and inverted in its own slot
    /// ([`kestrel_qp::invert_spd_in_place`]): no `N × N` temporary.
    fn invert_block(&mut self, axis: Axis) -> Result<(), MpcSettingsError> {
        for c in 0..HORIZON {
            for r in 0..HORIZON {
                let entry = self.axis_hessian_entry(axis, r, c);
                self.hessian_inverse[axis as usize][(r, c)] = entry;
            }
        }
        if kestrel_qp::invert_spd_in_place(&mut self.hessian_inverse[axis as usize]) {
            Ok(())
        } else {
            Err(MpcSettingsError::HessianNotPositiveDefinite)
        }
    }

    /// Entry `(r, c)` of [`Condensing::axis_hessian`], entry by entry: the Gram products
    /// are the column dot products a matrix product `Γᵀ Γ` would form, so the block is
    /// the same to the last bit whichever way it is built.
    pub(crate) fn axis_hessian_entry(&self, axis: Axis, r: usize, c: usize) -> T {
        // Every caller stays inside the block; the guard lets the compiler drop the
        // column views' bounds checks (and their panics).
        if r >= HORIZON || c >= HORIZON {
            return T::zero();
        }
        let w = &self.weights[axis as usize];
        let (pr, vr) = (&self.position_response, &self.velocity_response);
        let position_gram = pr.column(r).dot(&pr.column(c));
        let velocity_gram = vr.column(r).dot(&vr.column(c));
        // `DᵀD` of the first-difference matrix: 2 on the diagonal (1 in the last entry),
        // −1 beside it; exact in any floating-point type.
        let increment_gram = if r == c {
            if r + 1 < HORIZON {
                T::one() + T::one()
            } else {
                T::one()
            }
        } else if r + 1 == c || c + 1 == r {
            -T::one()
        } else {
            T::zero()
        };
        let identity = if r == c { T::one() } else { T::zero() };
        let two: T = nalgebra::convert(2.0);
        (position_gram * w.position
            + velocity_gram * w.velocity
            + identity * w.acceleration
            + increment_gram * w.increment)
            * two
    }

    /// Inverse of the Hessian block of `axis` (precomputed at construction).
    pub fn axis_hessian_inverse(&self, axis: Axis) -> &SMatrix<T, HORIZON, HORIZON> {
        &self.hessian_inverse[axis as usize]
    }

    /// The rate-row block `D` of one axis: row 0 is `u_0`, row `j ≥ 1` is `u_j − u_{j−1}`.
    pub fn axis_rate_matrix(&self) -> SMatrix<T, HORIZON, HORIZON> {
        increment_matrix::<T, HORIZON>()
    }

    /// The full block-diagonal Hessian `H` (`3N × 3N`).
    pub fn hessian<const NV: usize>(&self) -> SMatrix<T, NV, NV> {
        SMatrix::<T, NV, NV>::from_fn(|i, j| self.hessian_entry::<NV>(i, j))
    }

    /// Entry `(i, j)` of [`Condensing::hessian`] without forming the matrix (zero out of
    /// range).
    pub fn hessian_entry<const NV: usize>(&self, i: usize, j: usize) -> T {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let (block_row, block_col) = (i / HORIZON, j / HORIZON);
        match Axis::ALL.get(block_row) {
            Some(&axis) if block_row == block_col => {
                self.axis_hessian_entry(axis, i % HORIZON, j % HORIZON)
            }
            _ => T::zero(),
        }
    }

    /// The full block-diagonal rate-row matrix `A` (`3N × 3N`).
    pub fn rate_matrix<const NV: usize>(&self) -> SMatrix<T, NV, NV> {
        SMatrix::<T, NV, NV>::from_fn(|i, j| self.rate_matrix_entry::<NV>(i, j))
    }

    /// Entry `(i, j)` of [`Condensing::rate_matrix`] without forming the matrix (zero out
    /// of range): `1` on the diagonal, `−1` on the first subdiagonal within an axis block.
    pub fn rate_matrix_entry<const NV: usize>(&self, i: usize, j: usize) -> T {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        if i >= NV || j >= NV || i / HORIZON != j / HORIZON {
            T::zero()
        } else if i == j {
            T::one()
        } else if i == j + 1 {
            -T::one()
        } else {
            T::zero()
        }
    }

    /// Linear term `f_axis` (length `N`) and constant `c_axis` of one axis.
    pub fn axis_linear_term(
        &self,
        axis: Axis,
        state: &TranslationalState<T>,
        preview: &ReferencePreview<T, HORIZON>,
        last_acceleration: &Vector3<T>,
    ) -> (SVector<T, HORIZON>, T) {
        let a = axis as usize;
        let w = &self.weights[a];
        let p0 = state.position[a];
        let v0 = state.velocity[a];
        let ts = self.sample_time;
        let mut position_error = SVector::<T, HORIZON>::zeros();
        let mut velocity_error = SVector::<T, HORIZON>::zeros();
        let mut steps_ahead = T::zero();
        for ((ep, ev), (pr, vr)) in position_error
            .iter_mut()
            .zip(velocity_error.iter_mut())
            .zip(preview.position.iter().zip(&preview.velocity))
        {
            steps_ahead += T::one();
            *ep = p0 + steps_ahead * ts * v0 - pr[a];
            *ev = v0 - vr[a];
        }
        let two: T = nalgebra::convert(2.0);
        let u_prev = last_acceleration[a];
        let mut linear = tr_mul(&self.position_response, &position_error) * (two * w.position)
            + tr_mul(&self.velocity_response, &velocity_error) * (two * w.velocity);
        linear[0] -= two * w.increment * u_prev;
        let constant = w.position * position_error.norm_squared()
            + w.velocity * velocity_error.norm_squared()
            + w.increment * u_prev * u_prev;
        (linear, constant)
    }

    /// Linear term `f` of the full QP and the constant `c` such that eq. (10) equals
    /// `½ uᵀ H u + fᵀ u + c`.
    pub fn linear_term<const NV: usize>(
        &self,
        state: &TranslationalState<T>,
        preview: &ReferencePreview<T, HORIZON>,
        last_acceleration: &Vector3<T>,
    ) -> (SVector<T, NV>, T) {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let mut linear = SVector::<T, NV>::zeros();
        let mut constant = T::zero();
        for axis in Axis::ALL {
            let (f_axis, c_axis) = self.axis_linear_term(axis, state, preview, last_acceleration);
            linear
                .fixed_rows_mut::<HORIZON>(axis as usize * HORIZON)
                .copy_from(&f_axis);
            constant += c_axis;
        }
        (linear, constant)
    }

    /// Unconstrained minimizer `u* = −H⁻¹ f`, axis by axis.
    pub fn unconstrained_solution<const NV: usize>(
        &self,
        linear: &SVector<T, NV>,
    ) -> SVector<T, NV> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let mut solution = SVector::<T, NV>::zeros();
        for axis in Axis::ALL {
            let offset = axis as usize * HORIZON;
            let f_axis = linear.fixed_rows::<HORIZON>(offset);
            let u_axis = -(self.hessian_inverse[axis as usize] * f_axis);
            solution
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&u_axis);
        }
        solution
    }

    /// QP objective `½ uᵀ H u + fᵀ u`, axis by axis (block-diagonal `H`).
    pub fn objective<const NV: usize>(
        &self,
        inputs: &SVector<T, NV>,
        linear: &SVector<T, NV>,
    ) -> T {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let half: T = nalgebra::convert(0.5);
        let mut value = linear.dot(inputs);
        for axis in Axis::ALL {
            let offset = axis as usize * HORIZON;
            let u_axis = inputs.fixed_rows::<HORIZON>(offset);
            value += half * u_axis.dot(&(self.axis_hessian(axis) * u_axis));
        }
        value
    }

    /// Simple bounds and rate-row bounds of one axis for one tick:
    /// `(lower, upper, row_lower, row_upper)`, each of length `N`.
    ///
    /// Priority rule when `last_acceleration` lies outside `[min, max]`: **the box wins**.
    /// The last acceleration is first clamped into the box, then the first rate row is
    /// formed around the clamped value, `u_0 ∈ [clamp(u_prev) − δ, clamp(u_prev) + δ]`. The
    /// feasible set is therefore never empty (`u_j = clamp(u_prev)` for all `j` is
    /// feasible); the first increment may exceed `δ` by exactly the distance of `u_prev`
    /// from the box. The cost term `r_Δ (u_0 − u_prev)²` still uses the true `u_prev`.
    pub fn axis_bounds(
        &self,
        min: T,
        max: T,
        increment_limit: T,
        last_acceleration: T,
    ) -> AxisBounds<T, HORIZON> {
        let mut bounds = AxisBounds {
            lower: SVector::<T, HORIZON>::repeat(min),
            upper: SVector::<T, HORIZON>::repeat(max),
            row_lower: SVector::<T, HORIZON>::repeat(-increment_limit),
            row_upper: SVector::<T, HORIZON>::repeat(increment_limit),
        };
        let anchor = last_acceleration.clamp(min, max);
        bounds.row_lower[0] = anchor - increment_limit;
        bounds.row_upper[0] = anchor + increment_limit;
        bounds
    }

    /// Simple bounds and rate-row bounds of the full QP for one tick, per axis as in
    /// [`Condensing::axis_bounds`] (which states the priority rule for a last acceleration
    /// outside the box).
    pub fn bounds<const NV: usize>(
        &self,
        acceleration_min: &Vector3<T>,
        acceleration_max: &Vector3<T>,
        increment_limit: &Vector3<T>,
        last_acceleration: &Vector3<T>,
    ) -> QpBounds<T, NV> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let mut bounds = QpBounds {
            lower: SVector::<T, NV>::zeros(),
            upper: SVector::<T, NV>::zeros(),
            row_lower: SVector::<T, NV>::zeros(),
            row_upper: SVector::<T, NV>::zeros(),
        };
        for axis in Axis::ALL {
            let a = axis as usize;
            let offset = a * HORIZON;
            let axis_bounds = self.axis_bounds(
                acceleration_min[a],
                acceleration_max[a],
                increment_limit[a],
                last_acceleration[a],
            );
            bounds
                .lower
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&axis_bounds.lower);
            bounds
                .upper
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&axis_bounds.upper);
            bounds
                .row_lower
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&axis_bounds.row_lower);
            bounds
                .row_upper
                .fixed_rows_mut::<HORIZON>(offset)
                .copy_from(&axis_bounds.row_upper);
        }
        bounds
    }

    /// Simulates the prediction model, eq. (9), from `state` under `inputs`.
    pub fn predict<const NV: usize>(
        &self,
        state: &TranslationalState<T>,
        inputs: &SVector<T, NV>,
    ) -> Prediction<T, HORIZON> {
        const { assert!(NV == 3 * HORIZON, "NV must equal 3 * HORIZON") };
        let mut prediction = Prediction {
            position: [Vector3::zeros(); HORIZON],
            velocity: [Vector3::zeros(); HORIZON],
        };
        let ts = self.sample_time;
        for axis in Axis::ALL {
            let a = axis as usize;
            let u_axis = inputs.fixed_rows::<HORIZON>(a * HORIZON);
            let positions = self.position_response * u_axis;
            let velocities = self.velocity_response * u_axis;
            let mut steps_ahead = T::zero();
            for (i, (p, v)) in prediction
                .position
                .iter_mut()
                .zip(prediction.velocity.iter_mut())
                .enumerate()
            {
                steps_ahead += T::one();
                p[a] = state.position[a] + steps_ahead * ts * state.velocity[a] + positions[i];
                v[a] = state.velocity[a] + velocities[i];
            }
        }
        prediction
    }
}

/// `D`: identity minus the first subdiagonal.
fn increment_matrix<T: RealField + Copy, const HORIZON: usize>() -> SMatrix<T, HORIZON, HORIZON> {
    SMatrix::<T, HORIZON, HORIZON>::from_fn(increment_entry)
}

/// Entry `(i, j)` of `D` (the rate rows of one axis): `1` on the diagonal, `−1` on the
/// first subdiagonal.
pub(crate) fn increment_entry<T: RealField + Copy>(i: usize, j: usize) -> T {
    if i == j {
        T::one()
    } else if i == j + 1 {
        -T::one()
    } else {
        T::zero()
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const N: usize = 20;
    const NV: usize = 60;

    /// Steps eq. (9) for one axis: returns (p_{k+1..k+N}, v_{k+1..k+N}).
    fn simulate_axis(ts: f64, p0: f64, v0: f64, u: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let (mut p, mut v) = (p0, v0);
        let mut out = (Vec::new(), Vec::new());
        for &a in u {
            // x_{k+1} = A_d x_k + B_d u_k, A_d = [1 Ts; 0 1], B_d = [Ts²/2; Ts].
            p += ts * v + ts * ts / 2.0 * a;
            v += ts * a;
            out.0.push(p);
            out.1.push(v);
        }
        out
    }

    /// (p, v, last acceleration, reference positions, reference velocities, inputs,
    /// weights of the x axis).
    type RandomProblem = (
        [f64; 3],
        [f64; 3],
        [f64; 3],
        Vec<f64>,
        Vec<f64>,
        Vec<f64>,
        [f64; 4],
    );

    fn arbitrary_problem() -> impl Strategy<Value = RandomProblem> {
        (
            prop::array::uniform3(-5.0..5.0_f64),
            prop::array::uniform3(-3.0..3.0_f64),
            prop::array::uniform3(-4.0..4.0_f64),
            prop::collection::vec(-5.0..5.0_f64, NV),
            prop::collection::vec(-3.0..3.0_f64, NV),
            prop::collection::vec(-6.0..6.0_f64, NV),
            prop::array::uniform4(0.0..50.0_f64),
        )
    }

    fn preview_from(positions: &[f64], velocities: &[f64]) -> ReferencePreview<f64, N> {
        ReferencePreview::from_fn(|i| {
            (
                Vector3::new(positions[3 * i], positions[3 * i + 1], positions[3 * i + 2]),
                Vector3::new(
                    velocities[3 * i],
                    velocities[3 * i + 1],
                    velocities[3 * i + 2],
                ),
            )
        })
    }

    #[test]
    fn response_matrices_match_step_by_step_simulation() {
        let settings = MpcSettings::<f64>::default();
        let c = Condensing::<f64, N>::new(&settings).unwrap();
        for j in 0..N {
            let mut u = [0.0; N];
            u[j] = 1.0;
            let (p, v) = simulate_axis(settings.sample_time, 0.0, 0.0, &u);
            for i in 0..N {
                assert!((c.position_response()[(i, j)] - p[i]).abs() < 1e-15);
                assert!((c.velocity_response()[(i, j)] - v[i]).abs() < 1e-15);
            }
        }
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// For any input sequence, ½uᵀHu + fᵀu + c equals eq. (10) evaluated by stepping the
        /// prediction model (per axis, Δu₀ against the last acceleration).
        #[test]
        fn objective_plus_constant_is_eq10_by_simulation(
            (p0, v0, last, ref_p, ref_v, u, w) in arbitrary_problem()
        ) {
            let settings = MpcSettings::<f64> {
                position_weight: [w[0], 10.0, 0.5],
                velocity_weight: [w[1], 1.0, 0.0],
                acceleration_weight: [w[2] + 1e-3, 0.0, 0.01],
                acceleration_increment_weight: [w[3], 0.02, 0.0],
                ..Default::default()
            };
            let c = Condensing::<f64, N>::new(&settings).unwrap();
            let state = TranslationalState::new(Vector3::from(p0), Vector3::from(v0));
            let preview = preview_from(&ref_p, &ref_v);
            let last = Vector3::from(last);
            let inputs = SVector::<f64, NV>::from_column_slice(&u);
            let (f, constant) = c.linear_term::<NV>(&state, &preview, &last);
            let condensed = c.objective(&inputs, &f) + constant;

            let mut simulated = 0.0;
            for a in 0..3 {
                let ua: Vec<f64> = (0..N).map(|k| inputs[variable_index::<N>(Axis::ALL[a], k)]).collect();
                let (p, v) = simulate_axis(settings.sample_time, p0[a], v0[a], &ua);
                for k in 0..N {
                    let previous = if k == 0 { last[a] } else { ua[k - 1] };
                    simulated += settings.position_weight[a] * (p[k] - preview.position[k][a]).powi(2)
                        + settings.velocity_weight[a] * (v[k] - preview.velocity[k][a]).powi(2)
                        + settings.acceleration_weight[a] * ua[k].powi(2)
                        + settings.acceleration_increment_weight[a] * (ua[k] - previous).powi(2);
                }
            }
            prop_assert!((condensed - simulated).abs() <= 1e-9 * (1.0 + simulated.abs()),
                "{condensed} vs {simulated}");

            // The dense block-diagonal H gives the same objective.
            let h = c.hessian::<NV>();
            let dense = 0.5 * inputs.dot(&(h * inputs)) + f.dot(&inputs) + constant;
            prop_assert!((dense - simulated).abs() <= 1e-9 * (1.0 + simulated.abs()));

            // The unconstrained solution zeroes the gradient H u + f.
            let u_star = c.unconstrained_solution(&f);
            prop_assert!((h * u_star + f).amax() <= 1e-9 * (1.0 + f.amax()));
        }
    }

    #[test]
    fn f32_condensing_agrees_with_f64() {
        let c64 = Condensing::<f64, N>::new(&MpcSettings::default()).unwrap();
        let c32 = Condensing::<f32, N>::new(&MpcSettings::default()).unwrap();
        let state =
            TranslationalState::new(Vector3::new(1.0, -2.0, 0.5), Vector3::new(0.3, 0.0, -1.0));
        let preview = ReferencePreview::hold(Vector3::new(0.0, 0.5, 1.0));
        let last = Vector3::new(0.5, -0.5, 1.0);
        let (f64_f, f64_c) = c64.linear_term::<NV>(&state, &preview, &last);
        let (f32_f, f32_c) = c32.linear_term::<NV>(
            &TranslationalState::new(state.position.cast(), state.velocity.cast()),
            &ReferencePreview::hold(Vector3::new(0.0, 0.5, 1.0)),
            &last.cast(),
        );
        assert!((f64_f - f32_f.cast::<f64>()).amax() < 1e-4 * f64_f.amax());
        assert!((f64_c - f32_c as f64).abs() < 1e-4 * f64_c);
        let u64 = c64.unconstrained_solution(&f64_f);
        let u32 = c32.unconstrained_solution(&f32_f);
        assert!((u64 - u32.cast::<f64>()).amax() < 1e-3 * (1.0 + u64.amax()));
    }

    fn assert_close(actual: f64, expected: f64) {
        assert!((actual - expected).abs() < 1e-14, "{actual} vs {expected}");
    }

    #[test]
    fn first_rate_row_is_anchored_at_the_clamped_last_acceleration() {
        let c = Condensing::<f64, N>::new(&MpcSettings::default()).unwrap();
        // Inside the box: plain shift by u_prev.
        let b = c.axis_bounds(-4.0, 4.0, 0.8, 1.0);
        assert_close(b.row_lower[0], 0.2);
        assert_close(b.row_upper[0], 1.8);
        assert!(b.row_lower.iter().skip(1).all(|&l| l == -0.8));
        assert!(b.row_upper.iter().skip(1).all(|&u| u == 0.8));
        assert!(b.lower.iter().all(|&l| l == -4.0) && b.upper.iter().all(|&u| u == 4.0));
        // Above the box: the box wins, the row is formed around 4, and box ∩ row ≠ ∅.
        let b = c.axis_bounds(-4.0, 4.0, 0.8, 9.0);
        assert_close(b.row_lower[0], 3.2);
        assert_close(b.row_upper[0], 4.8);
        assert!(b.lower[0].max(b.row_lower[0]) <= b.upper[0].min(b.row_upper[0]));
        // Below the box.
        let b = c.axis_bounds(-1.0, 2.0, 0.5, -3.0);
        assert_close(b.row_lower[0], -1.5);
        assert_close(b.row_upper[0], -0.5);
        // Full bounds use the per-axis ones at variable_index.
        let full = c.bounds::<NV>(
            &Vector3::new(-1.0, -2.0, -3.0),
            &Vector3::new(1.0, 2.0, 3.0),
            &Vector3::new(0.1, 0.2, 0.3),
            &Vector3::new(5.0, 0.0, -5.0),
        );
        assert_close(full.row_upper[variable_index::<N>(Axis::X, 0)], 1.1);
        assert_close(full.row_lower[variable_index::<N>(Axis::Z, 0)], -3.3);
        assert_close(full.upper[variable_index::<N>(Axis::Y, 7)], 2.0);
        assert_close(full.row_lower[variable_index::<N>(Axis::Y, 3)], -0.2);
    }

    #[test]
    fn an_axis_block_entry_outside_the_block_is_zero() {
        let condensing = Condensing::<f64, N>::new(&MpcSettings::default()).unwrap();
        for axis in Axis::ALL {
            assert!(condensing.axis_hessian_entry(axis, N - 1, N - 1) > 0.0);
            for (r, c) in [(N, 0), (0, N), (N, N)] {
                assert_eq!(
                    condensing.axis_hessian_entry(axis, r, c),
                    0.0,
                    "{axis:?} ({r}, {c})"
                );
            }
        }
    }
}
