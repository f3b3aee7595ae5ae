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
