//! Vehicle parameters, Table I.

use nalgebra::{RealField, Vector3};

use crate::{Parameter, PlantError, lit};

/// Rigid-body and geometry parameters of a quadrotor (Table I for the QDrone2).
///
/// The fields are public for reading; build values through [`Vehicle::new`] or
/// [`Vehicle::qdrone2`], and call [`Vehicle::validate`] after editing fields by hand.
/// [`crate::Quadrotor::new`] validates again.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Vehicle<T> {
    /// Mass `m`, kg.
    pub mass: T,
    /// Diagonal of the inertia matrix `J = diag(J_x, J_y, J_z)`, kg m².
    pub inertia: Vector3<T>,
    /// Roll arm `L_φ`, m: lever arm of the rotor thrusts about the body x axis.
    pub roll_arm: T,
    /// Pitch arm `L_θ`, m: lever arm of the rotor thrusts about the body y axis.
    pub pitch_arm: T,
    /// Yaw torque ratio `K_τ` (reaction torque per unit rotor thrust, N m / N = m).
    pub yaw_torque_ratio: T,
    /// Gravity acceleration `g`, m/s².
    pub gravity: T,
}

impl<T: RealField + Copy> Vehicle<T> {
    /// The Quanser QDrone2 of Table I: m = 1.504 kg, J = diag(0.0177209, 0.0169101,
    /// 0.029448) kg m², L_φ = 0.254 m, L_θ = 0.2032 m, K_τ = 0.01454, g = 9.81 m/s².
    pub fn qdrone2() -> Self {
        Self {
            mass: lit(1.504),
            inertia: Vector3::new(lit(0.017_720_9), lit(0.016_910_1), lit(0.029_448)),
            roll_arm: lit(0.254),
            pitch_arm: lit(0.2032),
            yaw_torque_ratio: lit(0.014_54),
            gravity: lit(9.81),
        }
    }

    /// A validated vehicle.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] naming the first offending value: mass, inertia
    /// entries, arms and yaw ratio must be finite and positive, gravity finite and >= 0.
    pub fn new(
        mass: T,
        inertia: Vector3<T>,
        roll_arm: T,
        pitch_arm: T,
        yaw_torque_ratio: T,
        gravity: T,
    ) -> Result<Self, PlantError> {
        let vehicle = Self {
            mass,
            inertia,
            roll_arm,
            pitch_arm,
            yaw_torque_ratio,
            gravity,
        };
        vehicle.validate()?;
        Ok(vehicle)
    }

    /// Checks every field (see [`Vehicle::new`]).
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] naming the first offending value.
    pub fn validate(&self) -> Result<(), PlantError> {
        let positive = |x: T| x.is_finite() && x > T::zero();
        let fail = |which| Err(PlantError::InvalidParameter { which });
        if !positive(self.mass) {
            return fail(Parameter::Mass);
        }
        if !self.inertia.iter().all(|&j| positive(j)) {
            return fail(Parameter::Inertia);
        }
        if !positive(self.roll_arm) {
            return fail(Parameter::RollArm);
        }
        if !positive(self.pitch_arm) {
            return fail(Parameter::PitchArm);
        }
        if !positive(self.yaw_torque_ratio) {
            return fail(Parameter::YawTorqueRatio);
        }
        if !(self.gravity.is_finite() && self.gravity >= T::zero()) {
            return fail(Parameter::Gravity);
        }
        Ok(())
    }

    /// Hover thrust `m g`, N: the total thrust `U_T` when `U_z = 0` in eq. (5).
    pub fn hover_thrust(&self) -> T {
        self.mass * self.gravity
    }

    /// Total collective thrust `U_T = m g + U_z`, N (eq. 5), from the hover-relative
    /// thrust `U_z`.
    pub fn total_thrust(&self, hover_relative_thrust: T) -> T {
        self.hover_thrust() + hover_relative_thrust
    }
}

impl<T: RealField + Copy> Default for Vehicle<T> {
    /// The QDrone2 of Table I.
    fn default() -> Self {
        Self::qdrone2()
    }
}
