//! Rigid-body dynamics, eq. (4)–(5), and the fixed-step RK4 integrator.

use nalgebra::{RealField, Vector3};

use crate::{
    GeneralizedInput, Parameter, PlantError, State, StateDerivative, Vehicle, euler_rate_map, lit,
    thrust_direction,
};

/// External force and torque disturbances `d_p`, `d_τ` of eq. (4).
///
/// These act on the rigid body directly, unlike the generalized-input disturbances of
/// eq. (33), which the caller adds to the [`GeneralizedInput`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Disturbance<T> {
    /// Force `d_p` in the inertial frame, N.
    pub force: Vector3<T>,
    /// Torque `d_τ` in the body frame, N m.
    pub torque: Vector3<T>,
}

impl<T: RealField + Copy> Disturbance<T> {
    /// No disturbance.
    pub fn zero() -> Self {
        Self {
            force: Vector3::zeros(),
            torque: Vector3::zeros(),
        }
    }

    /// `true` when no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.force
            .iter()
            .chain(self.torque.iter())
            .all(|x| x.is_finite())
    }
}

impl<T: RealField + Copy> Default for Disturbance<T> {
    fn default() -> Self {
        Self::zero()
    }
}

/// The QDrone2 rigid body of eq. (4) with a validated [`Vehicle`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Quadrotor<T> {
    vehicle: Vehicle<T>,
    inverse_inertia: Vector3<T>,
}

impl<T: RealField + Copy> Quadrotor<T> {
    /// A rigid body with the parameters of `vehicle`.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] if `vehicle` fails [`Vehicle::validate`].
    pub fn new(vehicle: Vehicle<T>) -> Result<Self, PlantError> {
        vehicle.validate()?;
        Ok(Self {
            vehicle,
            inverse_inertia: vehicle.inertia.map(|j| T::one() / j),
        })
    }

    /// The QDrone2 of Table I.
    pub fn qdrone2() -> Self {
        let vehicle = Vehicle::qdrone2();
        Self {
            vehicle,
            inverse_inertia: vehicle.inertia.map(|j| T::one() / j),
        }
    }

    /// The vehicle parameters.
    pub fn vehicle(&self) -> &Vehicle<T> {
        &self.vehicle
    }

    /// Body angular acceleration `ω̇ = J⁻¹(τ − ω × Jω + d_τ)`, last line of eq. (4).
    pub fn angular_acceleration(&self, body_rate: &Vector3<T>, torque: &Vector3<T>) -> Vector3<T> {
        let momentum = self.vehicle.inertia.component_mul(body_rate);
        (torque - body_rate.cross(&momentum)).component_mul(&self.inverse_inertia)
    }

    /// Right-hand side of eq. (4) with the hover-relative thrust of eq. (5).
    ///
    /// `input` is the generalized input `GF` actually reaching the plant (the controller
    /// output plus any eq. (33) disturbance); `disturbance` holds `d_p` and `d_τ`.
    /// The translational line is evaluated as `v̇ = (g + U_z/m) R(η) e₃ − g e₃ + d_p/m`,
    /// algebraically equal to eq. (4) with `U_T = m g + U_z`, so that hover (`U_z = 0`,
    /// level) gives exactly zero acceleration in floating point.
    ///
    /// # Errors
    /// [`PlantError::NonFiniteState`], [`PlantError::NonFiniteInput`] for NaN/∞ data,
    /// [`PlantError::EulerSingularity`] near `|θ| = 90°`.
    pub fn derivative(
        &self,
        state: &State<T>,
        input: &GeneralizedInput<T>,
        disturbance: &Disturbance<T>,
    ) -> Result<StateDerivative<T>, PlantError> {
        if !state.is_finite() {
            return Err(PlantError::NonFiniteState);
        }
        if !input.is_finite() || !disturbance.is_finite() {
            return Err(PlantError::NonFiniteInput);
        }
        let euler_map = euler_rate_map(&state.attitude)?;
        let v = &self.vehicle;
        let specific_thrust = v.gravity + input.thrust / v.mass;
        let gravity = Vector3::new(T::zero(), T::zero(), v.gravity);
        let acceleration = thrust_direction(&state.attitude) * specific_thrust - gravity
            + disturbance.force / v.mass;
        let derivative = StateDerivative {
            velocity: state.velocity,
            acceleration,
            attitude_rate: euler_map * state.body_rate,
            angular_acceleration: self
                .angular_acceleration(&state.body_rate, &(input.torque + disturbance.torque)),
        };
        Ok(derivative)
    }

    /// Advances `state` by one classical fourth-order Runge–Kutta step of length `dt`
    /// (s) with `input` held constant over the step (zero-order hold) and no `d_p`, `d_τ`.
    ///
    /// # Errors
    /// As [`Quadrotor::step_with`]; on error `state` is left unchanged.
    pub fn step(
        &self,
        state: &mut State<T>,
        input: &GeneralizedInput<T>,
        dt: T,
    ) -> Result<(), PlantError> {
        self.step_with(state, input, &Disturbance::zero(), dt)
    }

    /// RK4 step as [`Quadrotor::step`], with force/torque disturbances `d_p`, `d_τ`
    /// also held constant over the step.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] (`TimeStep`) unless `dt` is finite and > 0; the
    /// errors of [`Quadrotor::derivative`] at any stage; [`PlantError::NonFiniteState`]
    /// if the result overflows. On error `state` is left unchanged.
    pub fn step_with(
        &self,
        state: &mut State<T>,
        input: &GeneralizedInput<T>,
        disturbance: &Disturbance<T>,
        dt: T,
    ) -> Result<(), PlantError> {
        if !(dt.is_finite() && dt > T::zero()) {
            return Err(PlantError::InvalidParameter {
                which: Parameter::TimeStep,
            });
        }
        let half = dt * lit(0.5);
        let k1 = self.derivative(state, input, disturbance)?;
        let k2 = self.derivative(&state.advanced(&k1, half), input, disturbance)?;
        let k3 = self.derivative(&state.advanced(&k2, half), input, disturbance)?;
        let k4 = self.derivative(&state.advanced(&k3, dt), input, disturbance)?;
        let sixth = dt / lit(6.0);
        let third = dt / lit(3.0);
        let increment =
            StateDerivative::combine4([(&k1, sixth), (&k2, third), (&k3, third), (&k4, sixth)]);
        let next = state.advanced(&increment, T::one());
        if !next.is_finite() {
            return Err(PlantError::NonFiniteState);
        }
        *state = next;
        Ok(())
    }
}
