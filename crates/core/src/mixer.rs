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
        // The rows of `SIGNS`, written out (summed left to right, as a loop over them
        // would): a few instructions on the inner tick instead of a loop of sign tests.
        let (f0, f1, f2, f3) = (thrusts.x, thrusts.y, thrusts.z, thrusts.w);
        let collective = (((f0 + f1) + f2) + f3) * self.scale.x;
        let roll = (((f0 - f1) - f2) + f3) * self.scale.y;
        let pitch = (((-f0 - f1) + f2) + f3) * self.scale.z;
        let yaw = (((-f0 + f1) - f2) + f3) * self.scale.w;
        GeneralizedInput::from_array([collective - self.hover_thrust, roll, pitch, yaw])
    }

    /// Rotor thrusts within `[min, max]` (N) for `input`, giving things up in a fixed
    /// priority order, as flight stacks do: roll and pitch torque first, then the
    /// collective thrust, yaw torque last.
    ///
    /// 1. The roll–pitch thrust differences are kept if their spread fits `max − min`;
    ///    otherwise both torques are scaled by the same factor until it fits (the torque
    ///    direction is kept).
    /// 2. The collective (each rotor's share of `U_T`) is moved the least needed to bring
    ///    every rotor within the limits with that roll–pitch part.
    /// 3. The yaw differences are added scaled by the largest factor in `[0, 1]` that keeps
    ///    every rotor within the limits.
    ///
    /// Unsaturated inputs come back unchanged (to rounding). A non-finite input, or
    /// `min > max`, gives every rotor the collective clamped into the limits (hover if
    /// possible) with every flag set; nothing panics.
    pub fn allocate(&self, input: &GeneralizedInput<T>, min: T, max: T) -> Allocation<T> {
        let zero = T::zero();
        let quarter = lit::<T>(0.25);
        let every = AllocationLimits {
            roll_pitch: true,
            thrust: true,
            yaw: true,
        };
        if !(input.is_finite() && min.is_finite() && max.is_finite() && min <= max) {
            let hover = (self.hover_thrust * quarter).clamp(min.min(max), max.max(min));
            let thrusts = Vector4::repeat(if hover.is_finite() { hover } else { zero });
            return Allocation {
                thrusts,
                achieved: self.generalized_input(&thrusts),
                limits: every,
            };
        }
        // Per-rotor parts: collective share, roll–pitch differences, yaw differences.
        let collective = (self.hover_thrust + input.thrust) * quarter;
        // Rows 1–3 of `SIGNS`, written out.
        let four: T = lit(4.0);
        let roll = input.torque.x / (self.scale.y * four);
        let pitch = input.torque.y / (self.scale.z * four);
        let yaw_share = input.torque.z / (self.scale.w * four);
        let mut roll_pitch = Vector4::new(roll - pitch, -roll - pitch, -roll + pitch, roll + pitch);
        let yaw = Vector4::new(-yaw_share, yaw_share, -yaw_share, yaw_share);
        let mut limits = AllocationLimits::default();

        let range = max - min;
        let spread = roll_pitch.max() - roll_pitch.min();
        if spread > range {
            roll_pitch *= if spread > zero { range / spread } else { zero };
            limits.roll_pitch = true;
        }
        let (low, high) = (min - roll_pitch.min(), max - roll_pitch.max());
        let shifted = if low <= high {
            collective.clamp(low, high)
        } else {
            // Only rounding can get here: centre the band.
            (low + high) * lit(0.5)
        };
        if shifted != collective {
            limits.thrust = true;
        }
        let base = roll_pitch.add_scalar(shifted);
        let mut scale = T::one();
        for i in 0..ROTOR_COUNT {
            let y = yaw[i];
            let room = if y > zero {
                (max - base[i]) / y
            } else if y < zero {
                (min - base[i]) / y
            } else {
                continue;
            };
            scale = scale.min(room.max(zero));
        }
        if scale < T::one() {
            limits.yaw = true;
        }
        let thrusts = (base + yaw * scale).map(|f| f.clamp(min, max));
        Allocation {
            thrusts,
            achieved: self.generalized_input(&thrusts),
            limits,
        }
    }
}

/// Which parts of a requested generalized input a prioritized allocation
/// ([`Mixer::allocate`]) had to give up.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct AllocationLimits {
    /// Roll and pitch torque were scaled down together (their thrust differences alone
    /// exceed the rotors' range).
    pub roll_pitch: bool,
    /// The collective thrust was moved to make room for roll and pitch.
    pub thrust: bool,
    /// The yaw torque was scaled down (it comes last).
    pub yaw: bool,
}

impl AllocationLimits {
    /// `true` when anything was given up.
    pub const fn any(&self) -> bool {
        self.roll_pitch || self.thrust || self.yaw
    }
}

/// The result of [`Mixer::allocate`]: rotor thrusts inside the limits and what they
/// produce.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Allocation<T> {
    /// Rotor thrusts `f_0..f_3`, N, each within `[min, max]`.
    pub thrusts: Vector4<T>,
    /// The generalized input these thrusts produce (hover-relative `U_z`): what the
    /// vehicle really gets.
    pub achieved: GeneralizedInput<T>,
    /// What was given up.
    pub limits: AllocationLimits,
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

#[cfg(test)]
mod allocation_tests {
    use super::*;
    use nalgebra::Vector3;

    fn mixer() -> Mixer<f64> {
        Mixer::new(&Vehicle::qdrone2()).unwrap()
    }

    fn gf(thrust: f64, torque: [f64; 3]) -> GeneralizedInput<f64> {
        GeneralizedInput {
            thrust,
            torque: Vector3::from(torque),
        }
    }

    /// `generalized_input` and the unsaturated shares of `allocate` are the rows of `SIGNS`
    /// written out: bit for bit what a loop over the table gives.
    #[test]
    fn the_written_out_rows_are_the_sign_table() {
        let m = mixer();
        let table_gf = |f: &Vector4<f64>| -> [f64; 4] {
            let mut out = [0.0; 4];
            for (r, row) in SIGNS.iter().enumerate() {
                let mut sum = 0.0;
                for (sign, x) in row.iter().zip(f.iter()) {
                    sum += if *sign > 0 { *x } else { -*x };
                }
                out[r] = sum * m.scale[r];
            }
            out[0] -= m.hover_thrust;
            out
        };
        let mut x = 0.37_f64;
        for _ in 0..200 {
            let mut next = || {
                x = (x * 3.9 * (1.0 - x)).clamp(1e-6, 1.0 - 1e-6);
                x
            };
            let f = Vector4::new(9.0 * next(), 9.0 * next(), 9.0 * next(), 9.0 * next());
            assert_eq!(m.generalized_input(&f).to_array(), table_gf(&f), "{f:?}");
            // Inside the rotor range nothing is limited: the thrusts are the table's shares.
            let input = gf(next() - 0.5, [0.2 * next() - 0.1, 0.2 * next() - 0.1, 0.01]);
            let a = m.allocate(&input, 0.0, 9.0);
            assert!(!a.limits.any());
            let mut expected = Vector4::repeat((m.hover_thrust + input.thrust) * 0.25);
            let mut rp = Vector4::zeros();
            let mut yaw = Vector4::zeros();
            for i in 0..4 {
                let share = |r: usize, v: f64| {
                    let s = v / (m.scale[r] * 4.0);
                    if SIGNS[r][i] > 0 { s } else { -s }
                };
                rp[i] = share(1, input.torque.x) + share(2, input.torque.y);
                yaw[i] = share(3, input.torque.z);
            }
            expected = rp + expected + yaw;
            assert_eq!(a.thrusts, expected, "{input:?}");
        }
    }

    #[test]
    fn an_input_within_the_limits_is_kept() {
        let m = mixer();
        let input = gf(1.0, [0.2, -0.1, 0.02]);
        let a = m.allocate(&input, 0.0, 9.0);
        assert!(!a.limits.any());
        assert!((a.achieved.to_array()[1] - 0.2).abs() < 1e-12);
        assert!((a.achieved.thrust - 1.0).abs() < 1e-12);
    }

    #[test]
    fn roll_pitch_beyond_the_range_keeps_its_direction_and_every_rotor_stays_inside() {
        let m = mixer();
        let input = gf(0.0, [3.0, 1.5, 0.1]);
        let a = m.allocate(&input, 0.0, 9.0);
        assert!(a.limits.roll_pitch && a.limits.yaw);
        assert!(a.thrusts.iter().all(|f| (0.0..=9.0).contains(f)));
        let ratio = a.achieved.torque.x / a.achieved.torque.y;
        assert!((ratio - 2.0).abs() < 1e-9, "{ratio}");
    }

    #[test]
    fn thrust_gives_way_to_attitude_and_yaw_goes_last() {
        let m = mixer();
        // A roll pulse the rotors can make only by lowering the collective near the top.
        let hover = Vehicle::<f64>::qdrone2().hover_thrust();
        let input = gf(36.0 - hover - 1.0, [1.3, 0.0, 0.2]);
        let a = m.allocate(&input, 0.0, 9.0);
        assert!(a.limits.thrust);
        assert!((a.achieved.torque.x - 1.3).abs() < 1e-9);
        assert!(a.achieved.torque.z.abs() <= 0.2 + 1e-12);
        assert!(a.thrusts.iter().all(|f| (0.0..=9.0 + 1e-12).contains(f)));
    }

    #[test]
    fn bad_input_gives_a_defined_allocation() {
        let m = mixer();
        let a = m.allocate(&gf(f64::NAN, [0.0; 3]), 0.0, 9.0);
        assert!(a.limits.roll_pitch && a.limits.thrust && a.limits.yaw);
        assert!(a.thrusts.iter().all(|f| f.is_finite()));
        let b = m.allocate(&gf(0.0, [0.0; 3]), 9.0, 0.0);
        assert!(b.thrusts.iter().all(|f| f.is_finite()));
    }
}
