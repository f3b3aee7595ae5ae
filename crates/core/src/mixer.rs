//! Rotor allocation: the exact map between the generalized input and the four rotor
//! thrusts of the QDrone2's X layout, and the saturation flags of a limited allocation.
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

use crate::{GeneralizedInput, PlantError, Vehicle, lit};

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
        let total = [
            self.hover_thrust + input.thrust,
            input.torque.x,
            input.torque.y,
            input.torque.z,
        ];
        let mut thrusts = Vector4::zeros();
        for ((row, value), scale) in SIGNS.iter().zip(total).zip(self.scale.iter()) {
            // The sign rows are orthogonal with squared norm 4: the inverse is Sᵀ / 4.
            let share = value / (*scale * lit(4.0));
            for (thrust, sign) in thrusts.iter_mut().zip(row) {
                *thrust += if *sign > 0 { share } else { -share };
            }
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

    /// The flags of a raw bitmask (see the type docs).
    pub const fn from_bits(bits: u8) -> Self {
        Self(bits)
    }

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
