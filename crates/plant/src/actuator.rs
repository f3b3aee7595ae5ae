//! Rotor mixer, per-rotor thrust limits and first-order motor lag.
//!
//! # Rotor layout and sign conventions
//!
//! Body frame x forward, y left, z up (thrust along +z). Four rotors in an X layout,
//! numbered clockwise seen from above, each at lateral distance `L_φ` from the body x
//! axis and longitudinal distance `L_θ` from the body y axis:
//!
//! ```text
//!            x (front)
//!            ^
//!   0 (CCW)  |  1 (CW)        rotor  position (x, y)   spin (seen from above)
//!       \    |    /           0 FL   (+L_θ, +L_φ)      counter-clockwise
//!        \   |   /            1 FR   (+L_θ, −L_φ)      clockwise
//!  y <-----  +                2 RR   (−L_θ, −L_φ)      counter-clockwise
//!        /       \            3 RL   (−L_θ, +L_φ)      clockwise
//!       /         \
//!   3 (CW)      2 (CCW)
//! ```
//!
//! With rotor thrusts `f_i` (N, along body +z) the generalized input is
//!
//! ```text
//! U_T = f0 + f1 + f2 + f3                 (U_z = U_T − m g, eq. 5)
//! τ_φ = L_φ (  f0 − f1 − f2 + f3)         left rotors up → positive roll (right side down)
//! τ_θ = L_θ (− f0 − f1 + f2 + f3)         rear rotors up → positive pitch (nose down)
//! τ_ψ = K_τ (− f0 + f1 − f2 + f3)         a rotor spinning counter-clockwise pushes the body clockwise
//! ```
//!
//! so a roll torque `τ_φ` needs a left–right thrust difference `τ_φ / L_φ`, as in
//! Section IV (1.30 N m / 0.254 m ≈ 5.1 N). The sign rows are orthogonal, so the
//! inverse (allocation) is exact: `f_i = U_T/4 ± τ_φ/(4 L_φ) ± τ_θ/(4 L_θ) ± τ_ψ/(4 K_τ)`.

use nalgebra::{RealField, Vector4};

use crate::{GeneralizedInput, Parameter, PlantError, Vehicle, lit};

/// Number of rotors.
pub const ROTOR_COUNT: usize = 4;

/// Sign of each rotor's thrust in `[U_T, τ_φ/L_φ, τ_θ/L_θ, τ_ψ/K_τ]`, rotor order 0..3.
const SIGNS: [[i8; ROTOR_COUNT]; 4] =
    [[1, 1, 1, 1], [1, -1, -1, 1], [-1, -1, 1, 1], [-1, 1, -1, 1]];

/// Exact map between the generalized input and the four rotor thrusts for the X layout
/// documented in this module.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mixer<T> {
    hover_thrust: T,
    /// Column scale: `[1, L_φ, L_θ, K_τ]`.
    scale: Vector4<T>,
}

impl<T: RealField + Copy> Mixer<T> {
    /// The mixer of `vehicle` (its hover thrust `m g`, arms `L_φ`, `L_θ` and ratio `K_τ`).
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] if `vehicle` fails [`Vehicle::validate`].
    pub fn new(vehicle: &Vehicle<T>) -> Result<Self, PlantError> {
        vehicle.validate()?;
        Ok(Self {
            hover_thrust: vehicle.hover_thrust(),
            scale: Vector4::new(
                T::one(),
                vehicle.roll_arm,
                vehicle.pitch_arm,
                vehicle.yaw_torque_ratio,
            ),
        })
    }

    /// Rotor thrusts `f_0..f_3` (N) that produce `input` exactly, without limits.
    pub fn rotor_thrusts(&self, input: &GeneralizedInput<T>) -> Vector4<T> {
        let quarter = lit::<T>(0.25);
        let total = [
            self.hover_thrust + input.thrust,
            input.torque.x,
            input.torque.y,
            input.torque.z,
        ];
        let mut thrusts = Vector4::zeros();
        for (rotor, thrust) in thrusts.iter_mut().enumerate() {
            let mut sum = T::zero();
            for ((row, value), scale) in SIGNS.iter().zip(total).zip(self.scale.iter()) {
                let contribution = value / *scale;
                sum += if row[rotor] > 0 {
                    contribution
                } else {
                    -contribution
                };
            }
            *thrust = sum * quarter;
        }
        thrusts
    }

    /// The generalized input (hover-relative `U_z`) produced by rotor thrusts `f_0..f_3` (N).
    pub fn generalized_input(&self, thrusts: &Vector4<T>) -> GeneralizedInput<T> {
        let mut total = [T::zero(); 4];
        for ((row, out), scale) in SIGNS.iter().zip(total.iter_mut()).zip(self.scale.iter()) {
            let mut sum = T::zero();
            for (sign, f) in row.iter().zip(thrusts.iter()) {
                sum += if *sign > 0 { *f } else { -*f };
            }
            *out = sum * *scale;
        }
        let [collective, roll, pitch, yaw] = total;
        GeneralizedInput::from_array([collective - self.hover_thrust, roll, pitch, yaw])
    }
}

/// Which rotors hit a thrust limit, as a bitmask: bit `i` = rotor `i` clamped at its
/// maximum, bit `4 + i` = rotor `i` clamped at its minimum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct SaturationFlags(u8);

impl SaturationFlags {
    /// No rotor saturated.
    pub const NONE: Self = Self(0);

    /// The raw bitmask (see the type docs).
    pub const fn bits(self) -> u8 {
        self.0
    }

    /// `true` when no rotor saturated.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }

    /// `true` when rotor `rotor` was clamped at its maximum (`false` for `rotor >= 4`).
    pub const fn at_max(self, rotor: usize) -> bool {
        rotor < ROTOR_COUNT && self.0 & (1 << rotor) != 0
    }

    /// `true` when rotor `rotor` was clamped at its minimum (`false` for `rotor >= 4`).
    pub const fn at_min(self, rotor: usize) -> bool {
        rotor < ROTOR_COUNT && self.0 & (1 << (rotor + ROTOR_COUNT)) != 0
    }

    /// `true` when rotor `rotor` was clamped at either limit.
    pub const fn saturated(self, rotor: usize) -> bool {
        self.at_max(rotor) || self.at_min(rotor)
    }

    /// Number of saturated rotors.
    pub const fn count(self) -> u32 {
        ((self.0 & 0x0f) | (self.0 >> 4)).count_ones()
    }
}

/// Settings of the rotor actuator model.
///
/// The default is the paper preset: the model is off and the generalized input reaches
/// the rigid body unchanged. The limit and lag values are assumptions for a QDrone2-size
/// vehicle, not values from the paper.
#[derive(Debug, Clone, Copy, PartialEq)]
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
        (out, SaturationFlags(flags))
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
