//! The rotor actuator model of the simulation: per-rotor thrust limits and first-order
//! motor lag behind the exact allocation of [`Mixer`] (layout and signs in its docs).

use nalgebra::{RealField, Vector4};

use crate::{
    GeneralizedInput, Mixer, Parameter, PlantError, ROTOR_COUNT, SaturationFlags, Vehicle, lit,
};

/// Settings of the rotor actuator model.
///
/// The default is the paper preset: the model is off and the generalized input reaches
/// the rigid body unchanged. The limit and lag values are assumptions for a QDrone2-size
/// vehicle, not values from the paper.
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
pub struct ActuatorSettings<T> {
    /// Model rotors at all; `false` passes the command through. Default `false`.
    pub enabled: bool,
    /// Minimum thrust of one rotor, N. Default 0 N.
    pub rotor_thrust_min: T,
    /// Maximum thrust of one rotor, N. Default 9 N (about 2.4 × the 3.69 N hover share).
    pub rotor_thrust_max: T,
    /// First-order motor time constant, s. Default 0.03 s.
    pub motor_time_constant: T,
}

impl<T: RealField + Copy> Default for ActuatorSettings<T> {
    fn default() -> Self {
        Self {
            enabled: false,
            rotor_thrust_min: T::zero(),
            rotor_thrust_max: lit(9.0),
            motor_time_constant: lit(0.03),
        }
    }
}

impl<T: RealField + Copy> ActuatorSettings<T> {
    /// Checks the fields (also when `enabled` is `false`).
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`]: `RotorThrustLimits` unless
    /// `0 <= rotor_thrust_min < rotor_thrust_max` (finite); `MotorTimeConstant` unless it
    /// is finite and > 0.
    pub fn validate(&self) -> Result<(), PlantError> {
        let (lo, hi) = (self.rotor_thrust_min, self.rotor_thrust_max);
        if !(lo.is_finite() && hi.is_finite() && lo >= T::zero() && lo < hi) {
            return Err(PlantError::InvalidParameter {
                which: Parameter::RotorThrustLimits,
            });
        }
        let tau = self.motor_time_constant;
        if !(tau.is_finite() && tau > T::zero()) {
            return Err(PlantError::InvalidParameter {
                which: Parameter::MotorTimeConstant,
            });
        }
        Ok(())
    }
}

/// Result of one actuator step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorOutput<T> {
    /// Generalized input the rotors actually produce, to pass to the rigid body.
    pub applied: GeneralizedInput<T>,
    /// Rotors whose commanded thrust was clamped this step.
    pub saturation: SaturationFlags,
}

/// Rotor actuators: allocation through the [`Mixer`], per-rotor clamping, and a
/// first-order lag `ḟ = (f_cmd − f) / τ_m` per rotor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Actuators<T> {
    mixer: Mixer<T>,
    settings: ActuatorSettings<T>,
    thrusts: Vector4<T>,
}

impl<T: RealField + Copy> Actuators<T> {
    /// Actuators of `vehicle`, with every rotor at its hover share `m g / 4`.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] if `vehicle` or `settings` fail validation.
    pub fn new(vehicle: &Vehicle<T>, settings: ActuatorSettings<T>) -> Result<Self, PlantError> {
        settings.validate()?;
        let mixer = Mixer::new(vehicle)?;
        let thrusts = mixer.rotor_thrusts(&GeneralizedInput::zero());
        Ok(Self {
            mixer,
            settings,
            thrusts,
        })
    }

    /// The mixer.
    pub fn mixer(&self) -> &Mixer<T> {
        &self.mixer
    }

    /// The settings.
    pub fn settings(&self) -> &ActuatorSettings<T> {
        &self.settings
    }

    /// Current rotor thrusts `f_0..f_3`, N.
    pub fn rotor_thrusts(&self) -> &Vector4<T> {
        &self.thrusts
    }

    /// Clamps `thrusts` to the rotor limits and reports which rotors were clamped.
    pub fn saturate(&self, thrusts: &Vector4<T>) -> (Vector4<T>, SaturationFlags) {
        let (lo, hi) = (
            self.settings.rotor_thrust_min,
            self.settings.rotor_thrust_max,
        );
        let mut flags = 0u8;
        let mut out = *thrusts;
        for (rotor, f) in out.iter_mut().enumerate() {
            if *f > hi {
                *f = hi;
                flags |= 1 << rotor;
            } else if *f < lo {
                *f = lo;
                flags |= 1 << (rotor + ROTOR_COUNT);
            }
        }
        (out, SaturationFlags::from_bits(flags))
    }

    /// Sets the rotors, without lag, to the clamped thrusts that produce `input`.
    ///
    /// # Errors
    /// [`PlantError::NonFiniteInput`] for a non-finite `input`.
    pub fn reset_to(&mut self, input: &GeneralizedInput<T>) -> Result<SaturationFlags, PlantError> {
        if !input.is_finite() {
            return Err(PlantError::NonFiniteInput);
        }
        let (thrusts, flags) = self.saturate(&self.mixer.rotor_thrusts(input));
        self.thrusts = thrusts;
        Ok(flags)
    }

    /// Advances the rotors by `dt` (s) towards `command`, held constant over the step.
    ///
    /// Disabled (the paper preset): returns `command` unchanged and no saturation.
    /// Enabled: the commanded rotor thrusts are clamped to the limits, then each rotor
    /// follows the exact solution of the first-order lag over `dt`,
    /// `f ← f + (f_cmd − f)(1 − e^{−dt/τ_m})`, which keeps it inside the limits.
    ///
    /// # Errors
    /// [`PlantError::NonFiniteInput`] for a non-finite `command`;
    /// [`PlantError::InvalidParameter`] (`TimeStep`) unless `dt` is finite and > 0.
    /// The rotor state is unchanged on error.
    pub fn step(
        &mut self,
        command: &GeneralizedInput<T>,
        dt: T,
    ) -> Result<ActuatorOutput<T>, PlantError> {
        if !command.is_finite() {
            return Err(PlantError::NonFiniteInput);
        }
        if !(dt.is_finite() && dt > T::zero()) {
            return Err(PlantError::InvalidParameter {
                which: Parameter::TimeStep,
            });
        }
        if !self.settings.enabled {
            return Ok(ActuatorOutput {
                applied: *command,
                saturation: SaturationFlags::NONE,
            });
        }
        let (target, saturation) = self.saturate(&self.mixer.rotor_thrusts(command));
        let blend = T::one() - (-dt / self.settings.motor_time_constant).exp();
        self.thrusts += (target - self.thrusts) * blend;
        Ok(ActuatorOutput {
            applied: self.mixer.generalized_input(&self.thrusts),
            saturation,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;
    use proptest::prelude::*;

    fn qdrone2_mixer<T: RealField + Copy>() -> Mixer<T> {
        Mixer::new(&Vehicle::qdrone2()).unwrap()
    }

    /// The generalized input computed from first principles (r × F plus rotor drag),
    /// independently of the mixer's sign table.
    fn physics(thrusts: &Vector4<f64>) -> GeneralizedInput<f64> {
        let v = Vehicle::<f64>::qdrone2();
        let (a, b) = (v.pitch_arm, v.roll_arm);
        let positions = [
            Vector3::new(a, b, 0.0),
            Vector3::new(a, -b, 0.0),
            Vector3::new(-a, -b, 0.0),
            Vector3::new(-a, b, 0.0),
        ];
        let counter_clockwise = [true, false, true, false];
        let mut torque = Vector3::zeros();
        for ((r, f), ccw) in positions.iter().zip(thrusts.iter()).zip(counter_clockwise) {
            torque += r.cross(&Vector3::new(0.0, 0.0, *f));
            let reaction = v.yaw_torque_ratio * f;
            torque.z += if ccw { -reaction } else { reaction };
        }
        GeneralizedInput {
            thrust: thrusts.sum() - v.hover_thrust(),
            torque,
        }
    }

    fn gf_strategy() -> impl Strategy<Value = [f64; 4]> {
        (-5.0f64..5.0, -1.5f64..1.5, -1.5f64..1.5, -0.1f64..0.1)
            .prop_map(|(a, b, c, d)| [a, b, c, d])
    }

    /// Inputs that keep every QDrone2 rotor inside [0, 9] N (hover share 3.69 N).
    fn unsaturated_gf_strategy() -> impl Strategy<Value = [f64; 4]> {
        (-3.0f64..3.0, -1.0f64..1.0, -1.0f64..1.0, -0.03f64..0.03)
            .prop_map(|(a, b, c, d)| [a, b, c, d])
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn mixer_round_trip_f64(gf in gf_strategy()) {
            let mixer = qdrone2_mixer::<f64>();
            let input = GeneralizedInput::from_array(gf);
            let back = mixer.generalized_input(&mixer.rotor_thrusts(&input));
            prop_assert!((back.to_vector() - input.to_vector()).norm() < 1e-13, "{back:?} vs {input:?}");
        }

        #[test]
        fn mixer_round_trip_f32(gf in gf_strategy()) {
            let mixer = qdrone2_mixer::<f32>();
            let input = GeneralizedInput::from_array(gf.map(|x| x as f32));
            let back = mixer.generalized_input(&mixer.rotor_thrusts(&input));
            prop_assert!((back.to_vector() - input.to_vector()).norm() < 1e-5, "{back:?} vs {input:?}");
        }

        #[test]
        fn rotor_round_trip_and_physics(f in prop::array::uniform4(0.0f64..9.0)) {
            let mixer = qdrone2_mixer::<f64>();
            let thrusts = Vector4::from(f);
            let gf = mixer.generalized_input(&thrusts);
            prop_assert!((mixer.rotor_thrusts(&gf) - thrusts).norm() < 1e-12);
            prop_assert!((gf.to_vector() - physics(&thrusts).to_vector()).norm() < 1e-12);
        }

        /// Unsaturated commands pass the actuator model without change once the lag settles.
        #[test]
        fn unsaturated_steady_state_is_exact(gf in unsaturated_gf_strategy()) {
            let settings = ActuatorSettings { enabled: true, ..ActuatorSettings::default() };
            let mut actuators = Actuators::new(&Vehicle::<f64>::qdrone2(), settings).unwrap();
            let command = GeneralizedInput::from_array(gf);
            let mut out = actuators.step(&command, 1e-3).unwrap();
            for _ in 0..2000 {
                out = actuators.step(&command, 1e-3).unwrap();
            }
            prop_assert!(out.saturation.is_empty());
            prop_assert!((out.applied.to_vector() - command.to_vector()).norm() < 1e-9);
        }
    }

    #[test]
    fn hover_splits_evenly() {
        let mixer = qdrone2_mixer::<f64>();
        let f = mixer.rotor_thrusts(&GeneralizedInput::zero());
        for fi in f.iter() {
            assert!((fi - 1.504 * 9.81 / 4.0).abs() < 1e-12);
        }
    }

    #[test]
    fn section_iv_differential_thrust() {
        // τ_φ = 1.30 N m needs left − right ≈ 5.1 N; τ_θ = 1.30 N m needs rear − front ≈ 6.4 N.
        let mixer = qdrone2_mixer::<f64>();
        let f = mixer.rotor_thrusts(&GeneralizedInput::from_array([0.0, 1.30, 0.0, 0.0]));
        let left_minus_right = (f[0] + f[3]) - (f[1] + f[2]);
        assert!((left_minus_right - 1.30 / 0.254).abs() < 1e-12);
        assert!((left_minus_right - 5.1).abs() < 0.05);
        let f = mixer.rotor_thrusts(&GeneralizedInput::from_array([0.0, 0.0, 1.30, 0.0]));
        let rear_minus_front = (f[2] + f[3]) - (f[0] + f[1]);
        assert!((rear_minus_front - 6.4).abs() < 0.05);
    }

    fn enabled() -> ActuatorSettings<f64> {
        ActuatorSettings {
            enabled: true,
            ..ActuatorSettings::default()
        }
    }

    #[test]
    fn reports_saturation_at_max_and_min() {
        let mut actuators = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        // Full roll: left rotors at 3.69 + 5.91 N > 9 N, right rotors below 0 N.
        let out = actuators
            .step(&GeneralizedInput::from_array([0.0, 6.0, 0.0, 0.0]), 1e-3)
            .unwrap();
        let s = out.saturation;
        assert!(s.at_max(0) && s.at_max(3) && s.at_min(1) && s.at_min(2));
        assert!(!s.at_min(0) && !s.at_max(1));
        assert_eq!(s.count(), 4);
        assert_eq!(s.bits(), 0b0110_1001);
        assert!(
            !s.saturated(7),
            "out-of-range rotor index is never saturated"
        );
        // Collective only, above the limit: all four at max.
        let out = actuators
            .step(&GeneralizedInput::from_array([30.0, 0.0, 0.0, 0.0]), 1e-3)
            .unwrap();
        assert_eq!(out.saturation.bits(), 0x0f);
        let (clamped, _) = actuators.saturate(&Vector4::new(10.0, -1.0, 4.0, 9.0));
        assert_eq!(clamped, Vector4::new(9.0, 0.0, 4.0, 9.0));
    }

    #[test]
    fn saturated_rotors_stay_within_limits() {
        let mut actuators = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        for _ in 0..500 {
            let out = actuators
                .step(&GeneralizedInput::from_array([0.0, 6.0, 0.0, 0.0]), 1e-3)
                .unwrap();
            assert!(!out.saturation.is_empty());
        }
        let f = actuators.rotor_thrusts();
        assert!(f.iter().all(|x| (0.0..=9.0).contains(x)));
        assert!((f[0] - 9.0).abs() < 1e-6 && f[1].abs() < 1e-6);
    }

    #[test]
    fn motor_lag_is_first_order() {
        let mut actuators = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        let hover = actuators.rotor_thrusts()[0];
        let command = GeneralizedInput::from_array([2.0, 0.0, 0.0, 0.0]);
        let target = hover + 0.5;
        // One time constant (0.03 s) in 30 steps of 1 ms: 1 − e^{−1} of the step.
        let mut out = actuators.step(&command, 1e-3).unwrap();
        for _ in 1..30 {
            out = actuators.step(&command, 1e-3).unwrap();
        }
        let expected = hover + 0.5 * (1.0 - (-1.0f64).exp());
        for f in actuators.rotor_thrusts().iter() {
            assert!((f - expected).abs() < 1e-12, "{f} vs {expected}");
        }
        assert!((out.applied.thrust - 4.0 * (expected - hover)).abs() < 1e-11);
        assert!(target > expected);
        // The same time in one 30 ms step gives the same exact solution.
        let mut coarse = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        coarse.step(&command, 0.03).unwrap();
        assert!((coarse.rotor_thrusts() - actuators.rotor_thrusts()).norm() < 1e-12);
    }

    #[test]
    fn disabled_model_passes_the_command_through() {
        let mut actuators =
            Actuators::new(&Vehicle::<f32>::qdrone2(), ActuatorSettings::default()).unwrap();
        assert!(!actuators.settings().enabled);
        let command = GeneralizedInput::from_array([40.0, 5.0, -5.0, 1.0]);
        let out = actuators.step(&command, 1e-3).unwrap();
        assert_eq!(out.applied, command);
        assert_eq!(out.saturation, SaturationFlags::NONE);
    }

    #[test]
    fn reset_sets_rotors_without_lag() {
        let mut actuators = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        let gf = GeneralizedInput::from_array([1.0, 0.1, -0.1, 0.01]);
        assert_eq!(actuators.reset_to(&gf), Ok(SaturationFlags::NONE));
        assert!((actuators.rotor_thrusts() - actuators.mixer().rotor_thrusts(&gf)).norm() < 1e-15);
        assert_eq!(
            actuators.reset_to(&GeneralizedInput::from_array([f64::NAN, 0.0, 0.0, 0.0])),
            Err(PlantError::NonFiniteInput)
        );
    }

    #[test]
    fn rejects_non_finite_command_and_bad_step() {
        let mut actuators = Actuators::new(&Vehicle::qdrone2(), enabled()).unwrap();
        let before = *actuators.rotor_thrusts();
        assert_eq!(
            actuators.step(
                &GeneralizedInput::from_array([0.0, f64::NAN, 0.0, 0.0]),
                1e-3
            ),
            Err(PlantError::NonFiniteInput)
        );
        assert_eq!(
            actuators.step(&GeneralizedInput::zero(), 0.0),
            Err(PlantError::InvalidParameter {
                which: Parameter::TimeStep
            })
        );
        assert_eq!(*actuators.rotor_thrusts(), before);
    }

    #[test]
    fn rejects_bad_settings() {
        let v = Vehicle::<f64>::qdrone2();
        let limits = Err(PlantError::InvalidParameter {
            which: Parameter::RotorThrustLimits,
        });
        for (lo, hi) in [
            (-1.0, 9.0),
            (5.0, 5.0),
            (6.0, 5.0),
            (0.0, f64::INFINITY),
            (f64::NAN, 9.0),
        ] {
            let s = ActuatorSettings {
                rotor_thrust_min: lo,
                rotor_thrust_max: hi,
                ..enabled()
            };
            assert_eq!(s.validate(), limits);
            assert_eq!(Actuators::new(&v, s).map(|_| ()), limits);
        }
        for tau in [0.0, -0.01, f64::NAN] {
            let s = ActuatorSettings {
                motor_time_constant: tau,
                ..enabled()
            };
            assert_eq!(
                s.validate(),
                Err(PlantError::InvalidParameter {
                    which: Parameter::MotorTimeConstant
                })
            );
        }
        assert!(ActuatorSettings::<f64>::default().validate().is_ok());
    }

    #[test]
    fn rejects_bad_vehicle() {
        let mut v = Vehicle::<f64>::qdrone2();
        v.yaw_torque_ratio = 0.0;
        assert_eq!(
            Mixer::new(&v),
            Err(PlantError::InvalidParameter {
                which: Parameter::YawTorqueRatio
            })
        );
    }
}
