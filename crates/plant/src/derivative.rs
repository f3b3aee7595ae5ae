//! The right-hand side of eq. (4) as a value, and the increments of the RK4 stages.

use nalgebra::{RealField, Vector3};

use crate::State;

/// Time derivative of a [`State`], the right-hand side of eq. (4).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StateDerivative<T> {
    /// `ṗ = v`, m/s.
    pub velocity: Vector3<T>,
    /// `v̇`, m/s².
    pub acceleration: Vector3<T>,
    /// `η̇ = T(η) ω`, rad/s (eq. 3).
    pub attitude_rate: Vector3<T>,
    /// `ω̇`, rad/s².
    pub angular_acceleration: Vector3<T>,
}

impl<T: RealField + Copy> StateDerivative<T> {
    /// Weighted sum `a·w_a + b·w_b + c·w_c + d·w_d` (the RK4 combination).
    pub(crate) fn combine4(terms: [(&Self, T); 4]) -> Self {
        let mut out = Self {
            velocity: Vector3::zeros(),
            acceleration: Vector3::zeros(),
            attitude_rate: Vector3::zeros(),
            angular_acceleration: Vector3::zeros(),
        };
        for (k, w) in terms {
            out.velocity += k.velocity * w;
            out.acceleration += k.acceleration * w;
            out.attitude_rate += k.attitude_rate * w;
            out.angular_acceleration += k.angular_acceleration * w;
        }
        out
    }
}

/// `state + h · rate`: one explicit Euler increment (used by the RK4 stages).
pub(crate) fn advanced<T: RealField + Copy>(
    state: &State<T>,
    rate: &StateDerivative<T>,
    h: T,
) -> State<T> {
    State {
        position: state.position + rate.velocity * h,
        velocity: state.velocity + rate.acceleration * h,
        attitude: state.attitude + rate.attitude_rate * h,
        body_rate: state.body_rate + rate.angular_acceleration * h,
    }
}
