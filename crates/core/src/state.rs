//! Rigid-body state and its time derivative.

use nalgebra::{RealField, Vector3};

/// Rigid-body state `(p, v, η, ω)` of eq. (4).
///
/// The inertial frame has its z axis up (gravity is `-g e₃`); the body frame is
/// x forward, y left, z up (along the thrust).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct State<T> {
    /// Inertial position `p = [x y z]ᵀ`, m.
    pub position: Vector3<T>,
    /// Inertial velocity `v = ṗ`, m/s.
    pub velocity: Vector3<T>,
    /// Z-Y-X Euler attitude `η = [φ θ ψ]ᵀ` (roll, pitch, yaw), rad.
    pub attitude: Vector3<T>,
    /// Body angular velocity `ω = [p q r]ᵀ`, rad/s.
    pub body_rate: Vector3<T>,
}

impl<T: RealField + Copy> State<T> {
    /// At rest at `position`: zero velocity, level attitude (`η = 0`), zero body rate.
    pub fn hover_at(position: Vector3<T>) -> Self {
        Self {
            position,
            velocity: Vector3::zeros(),
            attitude: Vector3::zeros(),
            body_rate: Vector3::zeros(),
        }
    }

    /// The state of a vehicle whose attitude an estimator gives as a unit quaternion
    /// (scalar first, body to inertial, in these frames; see
    /// [`euler_from_quaternion`](crate::euler_from_quaternion) for converting from NED/FRD).
    ///
    /// # Errors
    /// As [`euler_from_quaternion`](crate::euler_from_quaternion).
    pub fn from_quaternion(
        position: Vector3<T>,
        velocity: Vector3<T>,
        quaternion: [T; 4],
        body_rate: Vector3<T>,
    ) -> Result<Self, crate::PlantError> {
        Ok(Self {
            position,
            velocity,
            attitude: crate::euler_from_quaternion(quaternion)?,
            body_rate,
        })
    }

    /// `true` when no component is NaN or infinite.
    pub fn is_finite(&self) -> bool {
        [
            &self.position,
            &self.velocity,
            &self.attitude,
            &self.body_rate,
        ]
        .iter()
        .all(|v| v.iter().all(|x| x.is_finite()))
    }
}

impl<T: RealField + Copy> Default for State<T> {
    /// At rest at the origin.
    fn default() -> Self {
        Self::hover_at(Vector3::zeros())
    }
}
