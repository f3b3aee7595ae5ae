//! Vehicle parameters, Table I.

use nalgebra::{RealField, Vector3};

use crate::{Parameter, PlantError, lit};

/// Rigid-body and geometry parameters of a quadrotor (Table I for the QDrone2).
///
/// The fields are public for reading; build values through [`Vehicle::new`] or
/// [`Vehicle::qdrone2`], and call [`Vehicle::validate`] after editing fields by hand.
/// The simulation model (`kestrel_plant::Quadrotor::new`) validates again.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
#[cfg_attr(
    feature = "serde",
    serde(
        deny_unknown_fields,
        default,
        bound(
            serialize = "T: nalgebra::Scalar + serde::Serialize",
            deserialize = "T: nalgebra::RealField + Copy + serde::Deserialize<'de>"
        )
    )
)]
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

#[cfg(test)]
mod tests {
    use super::*;

    fn with<T: RealField + Copy>(edit: impl Fn(&mut Vehicle<T>)) -> Result<Vehicle<T>, PlantError> {
        let mut v = Vehicle::<T>::qdrone2();
        edit(&mut v);
        Vehicle::new(
            v.mass,
            v.inertia,
            v.roll_arm,
            v.pitch_arm,
            v.yaw_torque_ratio,
            v.gravity,
        )
    }

    fn invalid(which: Parameter) -> Result<Vehicle<f64>, PlantError> {
        Err(PlantError::InvalidParameter { which })
    }

    #[test]
    fn qdrone2_matches_table1() {
        let v = Vehicle::<f64>::qdrone2();
        assert_eq!(v.mass, 1.504);
        assert_eq!(v.inertia, Vector3::new(0.0177209, 0.0169101, 0.029448));
        assert_eq!((v.roll_arm, v.pitch_arm), (0.254, 0.2032));
        assert_eq!((v.yaw_torque_ratio, v.gravity), (0.01454, 9.81));
        assert!(v.validate().is_ok());
        assert_eq!(with::<f64>(|_| {}), Ok(v));
        // Section IV: m g ≈ 14.75 N.
        assert!((v.hover_thrust() - 14.754_24).abs() < 1e-9);
        assert!((v.total_thrust(3.25) - 18.004_24).abs() < 1e-9);
        assert!(Vehicle::<f32>::qdrone2().validate().is_ok());
    }

    #[test]
    fn rejects_bad_mass() {
        assert_eq!(with(|v| v.mass = 0.0), invalid(Parameter::Mass));
        assert_eq!(with(|v| v.mass = -1.0), invalid(Parameter::Mass));
        assert_eq!(with(|v| v.mass = f64::NAN), invalid(Parameter::Mass));
    }

    #[test]
    fn rejects_bad_inertia() {
        assert_eq!(with(|v| v.inertia.y = 0.0), invalid(Parameter::Inertia));
        assert_eq!(with(|v| v.inertia.z = -0.01), invalid(Parameter::Inertia));
        assert_eq!(
            with(|v| v.inertia.x = f64::INFINITY),
            invalid(Parameter::Inertia)
        );
    }

    #[test]
    fn rejects_bad_arms_and_yaw_ratio() {
        assert_eq!(with(|v| v.roll_arm = 0.0), invalid(Parameter::RollArm));
        assert_eq!(
            with(|v| v.pitch_arm = f64::NAN),
            invalid(Parameter::PitchArm)
        );
        assert_eq!(
            with(|v| v.yaw_torque_ratio = -0.01),
            invalid(Parameter::YawTorqueRatio)
        );
    }

    #[test]
    fn rejects_bad_gravity_but_allows_zero() {
        assert_eq!(with(|v| v.gravity = -9.81), invalid(Parameter::Gravity));
        assert_eq!(with(|v| v.gravity = f64::NAN), invalid(Parameter::Gravity));
        assert!(with::<f64>(|v| v.gravity = 0.0).is_ok());
    }

    #[test]
    fn error_display_names_the_parameter() {
        let text = format!(
            "{}",
            PlantError::InvalidParameter {
                which: Parameter::Mass
            }
        );
        assert!(text.contains("mass"), "{text}");
    }
}
