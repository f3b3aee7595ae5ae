//! Independent reference computations for the MPC tests: the prediction model simulated
//! step by step in the paper's state ordering `x_m = [X Ẋ Y Ẏ Z Ż]` (eq. 8–9), the cost of
//! eq. (10) evaluated on that simulation, and the unconstrained optimum assembled from
//! simulated input responses (no use of the crate's condensing).
#![allow(dead_code)]

use kestrel_mpc::{Axis, MpcSettings, ReferencePreview, TranslationalState, variable_index};
use nalgebra::{SMatrix, SVector, Vector3};

pub(crate) type Matrix6 = SMatrix<f64, 6, 6>;
pub(crate) type Matrix63 = SMatrix<f64, 6, 3>;

/// Exact ZOH discretization of the three double integrators, eq. (9).
pub(crate) fn discrete_model(ts: f64) -> (Matrix6, Matrix63) {
    let mut a = Matrix6::identity();
    let mut b = Matrix63::zeros();
    for axis in 0..3 {
        a[(2 * axis, 2 * axis + 1)] = ts;
        b[(2 * axis, axis)] = ts * ts / 2.0;
        b[(2 * axis + 1, axis)] = ts;
    }
    (a, b)
}

pub(crate) fn stack(state: &TranslationalState<f64>) -> SVector<f64, 6> {
    let (p, v) = (state.position, state.velocity);
    SVector::<f64, 6>::from_column_slice(&[p.x, v.x, p.y, v.y, p.z, v.z])
}

/// Input of sample `k` (all three axes) from a decision vector in the crate's ordering.
pub(crate) fn input_at<const N: usize, const NV: usize>(
    u: &SVector<f64, NV>,
    k: usize,
) -> Vector3<f64> {
    Vector3::new(
        u[variable_index::<N>(Axis::X, k)],
        u[variable_index::<N>(Axis::Y, k)],
        u[variable_index::<N>(Axis::Z, k)],
    )
}

/// Positions and velocities at k+1 … k+N by stepping eq. (9).
pub(crate) fn simulate<const N: usize, const NV: usize>(
    ts: f64,
    state: &TranslationalState<f64>,
    u: &SVector<f64, NV>,
) -> ([Vector3<f64>; N], [Vector3<f64>; N]) {
    let (a, b) = discrete_model(ts);
    let mut x = stack(state);
    let mut p = [Vector3::zeros(); N];
    let mut v = [Vector3::zeros(); N];
    for k in 0..N {
        x = a * x + b * input_at::<N, NV>(u, k);
        p[k] = Vector3::new(x[0], x[2], x[4]);
        v[k] = Vector3::new(x[1], x[3], x[5]);
    }
    (p, v)
}

/// Eq. (10) evaluated on the simulated prediction, Δu₀ against `last`.
pub(crate) fn eq10_cost<const N: usize, const NV: usize>(
    s: &MpcSettings<f64>,
    state: &TranslationalState<f64>,
    preview: &ReferencePreview<f64, N>,
    last: &Vector3<f64>,
    u: &SVector<f64, NV>,
) -> f64 {
    let (p, v) = simulate::<N, NV>(s.sample_time, state, u);
    let mut cost = 0.0;
    for k in 0..N {
        let uk = input_at::<N, NV>(u, k);
        let previous = if k == 0 {
            *last
        } else {
            input_at::<N, NV>(u, k - 1)
        };
        for axis in 0..3 {
            let ep = p[k][axis] - preview.position[k][axis];
            let ev = v[k][axis] - preview.velocity[k][axis];
            let du = uk[axis] - previous[axis];
            cost += s.position_weight[axis] * ep * ep
                + s.velocity_weight[axis] * ev * ev
                + s.acceleration_weight[axis] * uk[axis] * uk[axis]
                + s.acceleration_increment_weight[axis] * du * du;
        }
    }
    cost
}

/// The unconstrained minimizer of eq. (10), from the normal equations assembled with
/// simulated unit-input responses.
pub(crate) fn unconstrained_optimum<const N: usize, const NV: usize>(
    s: &MpcSettings<f64>,
    state: &TranslationalState<f64>,
    preview: &ReferencePreview<f64, N>,
    last: &Vector3<f64>,
) -> SVector<f64, NV> {
    let zero_state = TranslationalState::new(Vector3::zeros(), Vector3::zeros());
    // Responses of (p, v) at every step to a unit impulse on each decision variable.
    let mut responses = Vec::with_capacity(NV);
    for j in 0..NV {
        let mut e = SVector::<f64, NV>::zeros();
        e[j] = 1.0;
        responses.push(simulate::<N, NV>(s.sample_time, &zero_state, &e));
    }
    let (free_p, free_v) = simulate::<N, NV>(s.sample_time, state, &SVector::zeros());
    let axis_of = |j: usize| j / N;
    let step_of = |j: usize| j % N;
    let mut h = SMatrix::<f64, NV, NV>::zeros();
    let mut g = SVector::<f64, NV>::zeros();
    for a in 0..NV {
        for b in 0..NV {
            let mut value = 0.0;
            for k in 0..N {
                for axis in 0..3 {
                    value +=
                        s.position_weight[axis] * responses[a].0[k][axis] * responses[b].0[k][axis]
                            + s.velocity_weight[axis]
                                * responses[a].1[k][axis]
                                * responses[b].1[k][axis];
                }
            }
            if a == b {
                value +=
                    s.acceleration_weight[axis_of(a)] + s.acceleration_increment_weight[axis_of(a)];
                if step_of(a) + 1 < N {
                    // u_a also appears in the next increment.
                    value += s.acceleration_increment_weight[axis_of(a)];
                }
            } else if axis_of(a) == axis_of(b) && step_of(a).abs_diff(step_of(b)) == 1 {
                value -= s.acceleration_increment_weight[axis_of(a)];
            }
            h[(a, b)] = 2.0 * value;
        }
        let mut grad = 0.0;
        for k in 0..N {
            for axis in 0..3 {
                grad += s.position_weight[axis]
                    * responses[a].0[k][axis]
                    * (free_p[k][axis] - preview.position[k][axis])
                    + s.velocity_weight[axis]
                        * responses[a].1[k][axis]
                        * (free_v[k][axis] - preview.velocity[k][axis]);
            }
        }
        if step_of(a) == 0 {
            grad -= s.acceleration_increment_weight[axis_of(a)] * last[axis_of(a)];
        }
        g[a] = 2.0 * grad;
    }
    -h.cholesky()
        .expect("reference Hessian is positive definite")
        .solve(&g)
}

/// Runs `body` on a thread with a large stack: a 60-variable `f64` MPC is about 200 kB and
/// unoptimized test builds keep several copies of it on the stack while constructing it.
pub(crate) fn with_large_stack(body: impl FnOnce() + Send + 'static) {
    std::thread::Builder::new()
        .stack_size(64 << 20)
        .spawn(body)
        .expect("spawn test thread")
        .join()
        .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
}
