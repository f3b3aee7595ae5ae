//! The generalized input of eq. (1).

use core::ops::{Add, AddAssign, Neg, Sub};

use nalgebra::{RealField, Vector3, Vector4};

/// Generalized input `GF = [U_z τ_φ τ_θ τ_ψ]ᵀ` of eq. (1)/(7), applied at the plant input.
///
/// Disturbances of eq. (33) add to it: `GF_plant = GF_ctrl + dGF`, written
/// `control + disturbance` with the [`Add`] impl.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GeneralizedInput<T> {
    /// Hover-relative collective thrust `U_z`, N: the total thrust is `U_T = m g + U_z`
    /// (eq. 5), along the body z axis.
    pub thrust: T,
    /// Body torque `τ = [τ_φ τ_θ τ_ψ]ᵀ`, N m, about the body x, y, z axes.
    pub torque: Vector3<T>,
}

impl<T: RealField + Copy> GeneralizedInput<T> {
    /// `U_z = 0`, `τ = 0`: hover thrust and no torque.
    pub fn zero() -> Self {
        Self {
            thrust: T::zero(),
            torque: Vector3::zeros(),
        }
    }

    /// From `[U_z, τ_φ, τ_θ, τ_ψ]` (N, N m, N m, N m).
    pub fn from_array(values: [T; 4]) -> Self {
        let [thrust, roll, pitch, yaw] = values;
        Self {
            thrust,
            torque: Vector3::new(roll, pitch, yaw),
        }
    }

    /// As `[U_z, τ_φ, τ_θ, τ_ψ]` (N, N m, N m, N m).
    pub fn to_array(&self) -> [T; 4] {
        [self.thrust, self.torque.x, self.torque.y, self.torque.z]
    }

    /// As the column vector `GF` of eq. (1).
    pub fn to_vector(&self) -> Vector4<T> {
        Vector4::new(self.thrust, self.torque.x, self.torque.y, self.torque.z)
    }

    /// From the column vector `GF` of eq. (1).
    pub fn from_vector(gf: &Vector4<T>) -> Self {
        Self::from_array([gf.x, gf.y, gf.z, gf.w])
    }

    /// `true` when no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        self.thrust.is_finite() && self.torque.iter().all(|x| x.is_finite())
    }
}

impl<T: RealField + Copy> Default for GeneralizedInput<T> {
    fn default() -> Self {
        Self::zero()
    }
}

impl<T: RealField + Copy> Add for GeneralizedInput<T> {
    type Output = Self;
    /// Eq. (33): `GF_plant = GF_ctrl + dGF`.
    fn add(self, rhs: Self) -> Self {
        Self {
            thrust: self.thrust + rhs.thrust,
            torque: self.torque + rhs.torque,
        }
    }
}

impl<T: RealField + Copy> AddAssign for GeneralizedInput<T> {
    fn add_assign(&mut self, rhs: Self) {
        *self = *self + rhs;
    }
}

impl<T: RealField + Copy> Sub for GeneralizedInput<T> {
    type Output = Self;
    fn sub(self, rhs: Self) -> Self {
        Self {
            thrust: self.thrust - rhs.thrust,
            torque: self.torque - rhs.torque,
        }
    }
}

impl<T: RealField + Copy> Neg for GeneralizedInput<T> {
    type Output = Self;
    fn neg(self) -> Self {
        Self {
            thrust: -self.thrust,
            torque: -self.torque,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn array_and_vector_round_trip() {
        let gf = GeneralizedInput::from_array([1.0f32, 2.0, 3.0, 4.0]);
        assert_eq!(gf.thrust, 1.0);
        assert_eq!(gf.torque, Vector3::new(2.0, 3.0, 4.0));
        assert_eq!(gf.to_array(), [1.0, 2.0, 3.0, 4.0]);
        assert_eq!(GeneralizedInput::from_vector(&gf.to_vector()), gf);
        assert_eq!(GeneralizedInput::<f64>::default(), GeneralizedInput::zero());
    }

    #[test]
    fn eq33_adds_the_disturbance_to_the_control() {
        let control = GeneralizedInput::from_array([0.5f64, 0.125, -0.25, 0.0625]);
        let disturbance = GeneralizedInput::from_array([3.25, 0.0, 1.5, 0.0]);
        let plant = control + disturbance;
        assert_eq!(plant.to_array(), [3.75, 0.125, 1.25, 0.0625]);
        assert_eq!(plant - disturbance, control);
        let mut acc = control;
        acc += -control;
        assert_eq!(acc, GeneralizedInput::zero());
    }

    #[test]
    fn detects_non_finite_components() {
        assert!(GeneralizedInput::<f64>::zero().is_finite());
        assert!(!GeneralizedInput::from_array([0.0, 0.0, 0.0, f64::NAN]).is_finite());
        assert!(!GeneralizedInput::from_array([f64::INFINITY, 0.0, 0.0, 0.0]).is_finite());
    }
}
