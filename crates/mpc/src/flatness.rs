//! Flatness mapping, eq. (11)–(13): acceleration command → thrust and attitude references.
//!
//! # Saturation (how the thrust direction is preserved where possible)
//!
//! The requested thrust acceleration `a_T = [a_x, a_y, g + a_z]` of eq. (11) is limited in
//! three ordered steps before eq. (12)–(13) are evaluated:
//!
//! 1. **Vertical floor.** `a_T,z ← max(a_T,z, a_z,min)` with
//!    [`FlatnessSettings::min_vertical_acceleration`] `> 0`. The vehicle never commands an
//!    inverted or horizontal thrust; this is the only step that changes the direction for a
//!    reason other than the tilt limit.
//! 2. **Tilt.** If `‖a_T,xy‖ > a_T,z tan(θ_max)`, the horizontal part is scaled down to
//!    `a_T,z tan(θ_max)`. The vertical component (altitude) has priority over the horizontal
//!    one, and the horizontal heading is kept.
//! 3. **Thrust range.** `‖a_T‖` is clamped to `[U_min, U_max] / m` by scaling the whole
//!    vector, so the direction (and therefore the tilt) of step 2 is kept exactly.
//!
//! When nothing saturates the mapping is exact: `(U_T/m) R(φ_d, θ_d, ψ_d) e₃ − g e₃ = a_c`
//! (tested). [`AttitudeReference::achieved_acceleration`] is the acceleration the saturated
//! thrust actually produces, `a_T,sat − g e₃`; feed it back to the MPC as the last applied
//! acceleration so its rate limit starts from what was really commanded.
//!
//! # Reference rates
//!
//! `φ̇_d, θ̇_d` come from the saturated `φ_d, θ_d` by a backward-Euler dirty derivative
//! `s / (τ s + 1)` at the sample time `T_s`:
//!
//! ```text
//! ẏ_k = α ẏ_{k−1} + (1 − α) (y_k − y_{k−1}) / T_s,   α = τ / (τ + T_s)
//! ```
//!
//! With `τ = 0` it is the plain backward difference. After construction or
//! [`Flatness::reset`] the first call returns zero rates (there is no previous sample).
//! `ψ_d, ψ̇_d` are passed through unchanged from the caller, as in the paper.

use core::fmt;

use kestrel_core::Vehicle;
use nalgebra::{RealField, Vector3};

use crate::error::FlatnessError;

/// Settings of the flatness mapping. Defaults: the QDrone2 of Table I and `T_s = 0.02 s`.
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
pub struct FlatnessSettings<T> {
    /// Vehicle mass `m`, kg. Default 1.504 (Table I).
    pub mass: T,
    /// Gravitational acceleration `g`, m/s². Default 9.81 (Table I).
    pub gravity: T,
    /// Maximum tilt of the thrust axis from vertical, rad, in (0, π/2). Default 0.6109
    /// (35°).
    pub max_tilt: T,
    /// Minimum total thrust `U_min`, N, ≥ 0. Default 1.4755 (0.1 m g).
    pub min_thrust: T,
    /// Maximum total thrust `U_max`, N, `> U_min`. Default 29.51 (2 m g).
    pub max_thrust: T,
    /// Floor `a_z,min` of the vertical thrust acceleration `g + a_z`, m/s², > 0.
    /// Default 1.962 (0.2 g).
    pub min_vertical_acceleration: T,
    /// Sample time `T_s` of the outer loop, s. Default 0.02.
    pub sample_time: T,
    /// Time constant `τ` of the rate filter, s, ≥ 0 (0: plain backward difference).
    /// Default 0.02.
    pub rate_filter_time_constant: T,
}

impl<T: RealField + Copy> Default for FlatnessSettings<T> {
    fn default() -> Self {
        let mass: T = nalgebra::convert(1.504);
        let gravity: T = nalgebra::convert(9.81);
        Self {
            mass,
            gravity,
            max_tilt: nalgebra::convert(35.0_f64.to_radians()),
            min_thrust: nalgebra::convert::<f64, T>(0.1) * mass * gravity,
            max_thrust: nalgebra::convert::<f64, T>(2.0) * mass * gravity,
            min_vertical_acceleration: nalgebra::convert::<f64, T>(0.2) * gravity,
            sample_time: nalgebra::convert(0.02),
            rate_filter_time_constant: nalgebra::convert(0.02),
        }
    }
}

impl<T: RealField + Copy> FlatnessSettings<T> {
    /// Default limits for `vehicle` (its mass and gravity); the thrust range and the
    /// vertical floor scale with `m g` and `g` as in [`Default`].
    pub fn from_vehicle(vehicle: &Vehicle<T>) -> Self {
        let (mass, gravity) = (vehicle.mass, vehicle.gravity);
        Self {
            mass,
            gravity,
            min_thrust: nalgebra::convert::<f64, T>(0.1) * mass * gravity,
            max_thrust: nalgebra::convert::<f64, T>(2.0) * mass * gravity,
            min_vertical_acceleration: nalgebra::convert::<f64, T>(0.2) * gravity,
            ..Self::default()
        }
    }

    /// Checks every field; see [`FlatnessError`] for the rules.
    pub fn validate(&self) -> Result<(), FlatnessError> {
        let positive = |x: T| x.is_finite() && x > T::zero();
        if !positive(self.mass) {
            return Err(FlatnessError::InvalidMass);
        }
        if !positive(self.gravity) {
            return Err(FlatnessError::InvalidGravity);
        }
        if !(positive(self.max_tilt) && self.max_tilt < T::frac_pi_2()) {
            return Err(FlatnessError::InvalidTiltLimit);
        }
        if !positive(self.min_vertical_acceleration) {
            return Err(FlatnessError::InvalidVerticalFloor);
        }
        let thrust_ok = self.min_thrust.is_finite()
            && self.max_thrust.is_finite()
            && self.min_thrust >= T::zero()
            && self.min_thrust < self.max_thrust
            && self.max_thrust > self.mass * self.min_vertical_acceleration;
        if !thrust_ok {
            return Err(FlatnessError::InvalidThrustLimits);
        }
        if !positive(self.sample_time) {
            return Err(FlatnessError::InvalidSampleTime);
        }
        let tau = self.rate_filter_time_constant;
        if !(tau.is_finite() && tau >= T::zero()) {
            return Err(FlatnessError::InvalidFilterTimeConstant);
        }
        Ok(())
    }
}

/// Which saturation steps changed the requested thrust vector.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Saturation {
    /// Step 1: the vertical component was raised to the floor.
    pub vertical_floor: bool,
    /// Step 2: the horizontal component was scaled to the tilt limit.
    pub tilt: bool,
    /// Step 3: the thrust magnitude was reduced to `max_thrust`.
    pub max_thrust: bool,
    /// Step 3: the thrust magnitude was raised to `min_thrust`.
    pub min_thrust: bool,
}

impl Saturation {
    /// True when any limit was applied.
    pub fn any(&self) -> bool {
        self.vertical_floor || self.tilt || self.max_thrust || self.min_thrust
    }
}

/// Output of the flatness mapping: `U_z` of eq. (12) and the attitude reference `u_c` of
/// eq. (6).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AttitudeReference<T> {
    /// Hover-relative thrust command `U_z = U_T − m g`, N (eq. 12).
    pub hover_relative_thrust: T,
    /// Total thrust `U_T = m ‖a_T‖`, N (eq. 12), after saturation.
    pub total_thrust: T,
    /// Roll reference `φ_d`, rad (eq. 13).
    pub roll: T,
    /// Pitch reference `θ_d`, rad (eq. 13).
    pub pitch: T,
    /// Yaw reference `ψ_d`, rad (from the caller).
    pub yaw: T,
    /// Roll-rate reference `φ̇_d`, rad/s (filtered, see the module docs).
    pub roll_rate: T,
    /// Pitch-rate reference `θ̇_d`, rad/s (filtered, see the module docs).
    pub pitch_rate: T,
    /// Yaw-rate reference `ψ̇_d`, rad/s (from the caller).
    pub yaw_rate: T,
    /// Acceleration the saturated thrust produces, `a_T,sat − g e₃`, m/s².
    pub achieved_acceleration: Vector3<T>,
    /// Which limits were applied.
    pub saturation: Saturation,
}

impl<T: RealField + Copy> AttitudeReference<T> {
    /// The attitude reference vector `u_c = [φ_d θ_d ψ_d φ̇_d θ̇_d ψ̇_d]` of eq. (6).
    pub fn command_vector(&self) -> [T; 6] {
        [
            self.roll,
            self.pitch,
            self.yaw,
            self.roll_rate,
            self.pitch_rate,
            self.yaw_rate,
        ]
    }
}

/// A failed flatness evaluation: the reason and the defined safe output (hover thrust,
/// level attitude at the last finite yaw, zero rates).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlatnessFault<T> {
    /// What went wrong.
    pub error: FlatnessError,
    /// The reference to apply this tick instead.
    pub safe_reference: AttitudeReference<T>,
}

impl<T> fmt::Display for FlatnessFault<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "flatness mapping failed ({}); hover reference applied",
            self.error
        )
    }
}

impl<T: fmt::Debug> core::error::Error for FlatnessFault<T> {}

/// Thrust acceleration vector of eq. (11) after the three saturation steps (see the module
/// docs), and the steps that were applied.
///
/// Pure function of the command; `settings` are assumed valid
/// ([`FlatnessSettings::validate`]).
pub fn saturated_thrust_acceleration<T: RealField + Copy>(
    settings: &FlatnessSettings<T>,
    acceleration: &Vector3<T>,
) -> (Vector3<T>, Saturation) {
    let mut saturation = Saturation::default();
    // eq. (11)
    let mut horizontal_x = acceleration.x;
    let mut horizontal_y = acceleration.y;
    let mut vertical = settings.gravity + acceleration.z;

    // Step 1: vertical floor.
    if vertical < settings.min_vertical_acceleration {
        vertical = settings.min_vertical_acceleration;
        saturation.vertical_floor = true;
    }

    // Step 2: tilt, by scaling the horizontal part.
    let horizontal = (horizontal_x * horizontal_x + horizontal_y * horizontal_y).sqrt();
    let horizontal_max = vertical * settings.max_tilt.tan();
    if horizontal > horizontal_max {
        let scale = horizontal_max / horizontal;
        horizontal_x *= scale;
        horizontal_y *= scale;
        saturation.tilt = true;
    }

    // Step 3: thrust range, by scaling the whole vector (direction kept).
    let mut thrust_acceleration = Vector3::new(horizontal_x, horizontal_y, vertical);
    let magnitude = thrust_acceleration.norm();
    let max_magnitude = settings.max_thrust / settings.mass;
    let min_magnitude = settings.min_thrust / settings.mass;
    if magnitude > max_magnitude {
        thrust_acceleration *= max_magnitude / magnitude;
        saturation.max_thrust = true;
    } else if magnitude < min_magnitude {
        // magnitude >= min_vertical_acceleration > 0, so the division is safe.
        thrust_acceleration *= min_magnitude / magnitude;
        saturation.min_thrust = true;
    }
    (thrust_acceleration, saturation)
}

/// The flatness mapping of eq. (11)–(13) with saturation and the reference-rate filter.
///
/// Holds only the filter state (previous roll/pitch and their filtered rates); every call is
/// a fixed number of floating-point operations.
#[derive(Debug, Clone, Copy)]
pub struct Flatness<T> {
    settings: FlatnessSettings<T>,
    /// Previous saturated (roll, pitch), rad; `None` after construction or reset.
    previous: Option<(T, T)>,
    roll_rate: T,
    pitch_rate: T,
    last_yaw: T,
}

impl<T: Copy> Flatness<T> {
    /// A mapping that holds no settings, every number `zero`: a `const` placeholder for
    /// storage that a validated mapping then replaces. Not for use: its limits are all
    /// zero (the cascade does not run it before it is configured).
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            settings: FlatnessSettings {
                mass: zero,
                gravity: zero,
                max_tilt: zero,
                min_thrust: zero,
                max_thrust: zero,
                min_vertical_acceleration: zero,
                sample_time: zero,
                rate_filter_time_constant: zero,
            },
            previous: None,
            roll_rate: zero,
            pitch_rate: zero,
            last_yaw: zero,
        }
    }
}

impl<T: Copy> AttitudeReference<T> {
    /// Every number `zero`, no saturation: the held setpoint of a cascade that is not
    /// configured yet (zero thrust relative to hover, level, no rates), usable in a
    /// `const` initializer.
    pub const fn zeroed_with(zero: T) -> Self {
        Self {
            hover_relative_thrust: zero,
            total_thrust: zero,
            roll: zero,
            pitch: zero,
            yaw: zero,
            roll_rate: zero,
            pitch_rate: zero,
            yaw_rate: zero,
            achieved_acceleration: kestrel_qp::const_zeros(zero),
            saturation: Saturation {
                vertical_floor: false,
                tilt: false,
                max_thrust: false,
                min_thrust: false,
            },
        }
    }
}

impl<T: RealField + Copy> Flatness<T> {
    /// Builds the mapping after validating `settings`.
    pub fn new(settings: FlatnessSettings<T>) -> Result<Self, FlatnessError> {
        settings.validate()?;
        Ok(Self {
            settings,
            previous: None,
            roll_rate: T::zero(),
            pitch_rate: T::zero(),
            last_yaw: T::zero(),
        })
    }

    /// The settings in use.
    pub fn settings(&self) -> &FlatnessSettings<T> {
        &self.settings
    }

    /// Forgets the rate-filter state; the next call returns zero roll/pitch rates.
    pub fn reset(&mut self) {
        self.previous = None;
        self.roll_rate = T::zero();
        self.pitch_rate = T::zero();
    }

    /// The hover reference: thrust `m g` (`U_z = 0`), level attitude at `yaw`, zero rates.
    pub fn hover(&self, yaw: T) -> AttitudeReference<T> {
        let s = &self.settings;
        AttitudeReference {
            hover_relative_thrust: T::zero(),
            total_thrust: s.mass * s.gravity,
            roll: T::zero(),
            pitch: T::zero(),
            yaw,
            roll_rate: T::zero(),
            pitch_rate: T::zero(),
            yaw_rate: T::zero(),
            achieved_acceleration: Vector3::zeros(),
            saturation: Saturation::default(),
        }
    }

    /// Maps the acceleration command `a_c` (m/s², inertial, z up) and the yaw command
    /// `ψ_d` (rad), `ψ̇_d` (rad/s) to the thrust and attitude references, eq. (11)–(13),
    /// and advances the rate filter by one sample.
    ///
    /// A non-finite input returns a [`FlatnessFault`] holding the hover reference at the
    /// last finite yaw; the rate filter is reset, so the next valid call starts cleanly.
    pub fn map(
        &mut self,
        acceleration: &Vector3<T>,
        yaw: T,
        yaw_rate: T,
    ) -> Result<AttitudeReference<T>, FlatnessFault<T>> {
        let finite =
            acceleration.iter().all(|a| a.is_finite()) && yaw.is_finite() && yaw_rate.is_finite();
        if !finite {
            self.reset();
            return Err(FlatnessFault {
                error: FlatnessError::NonFiniteInput,
                safe_reference: self.hover(self.last_yaw),
            });
        }
        self.last_yaw = yaw;
        let s = self.settings;
        let (thrust_acceleration, saturation) = saturated_thrust_acceleration(&s, acceleration);
        let magnitude = thrust_acceleration.norm();
        // eq. (12)
        let total_thrust = s.mass * magnitude;
        let hover_relative_thrust = total_thrust - s.mass * s.gravity;
        // eq. (13), on the saturated components.
        let (sin_yaw, cos_yaw) = yaw.sin_cos();
        let pitch = (thrust_acceleration.x * cos_yaw + thrust_acceleration.y * sin_yaw)
            .atan2(thrust_acceleration.z);
        let sin_roll =
            (thrust_acceleration.x * sin_yaw - thrust_acceleration.y * cos_yaw) / magnitude;
        // |sin_roll| <= 1 up to rounding; clamp so asin never sees 1 + ε.
        let roll = sin_roll.clamp(-T::one(), T::one()).asin();

        // Dirty derivative of the saturated references.
        match self.previous {
            Some((previous_roll, previous_pitch)) => {
                let tau = s.rate_filter_time_constant;
                let alpha = tau / (tau + s.sample_time);
                let gain = (T::one() - alpha) / s.sample_time;
                self.roll_rate = alpha * self.roll_rate + gain * (roll - previous_roll);
                self.pitch_rate = alpha * self.pitch_rate + gain * (pitch - previous_pitch);
            }
            None => {
                self.roll_rate = T::zero();
                self.pitch_rate = T::zero();
            }
        }
        self.previous = Some((roll, pitch));

        let mut achieved_acceleration = thrust_acceleration;
        achieved_acceleration.z -= s.gravity;
        Ok(AttitudeReference {
            hover_relative_thrust,
            total_thrust,
            roll,
            pitch,
            yaw,
            roll_rate: self.roll_rate,
            pitch_rate: self.pitch_rate,
            yaw_rate,
            achieved_acceleration,
            saturation,
        })
    }
}

#[cfg(test)]
#[cfg_attr(coverage_nightly, coverage(off))]
mod tests {
    use super::*;
    use nalgebra::Matrix3;
    use proptest::prelude::*;

    /// Body-to-inertial rotation of eq. (2), from the plant crate.
    fn rotation(roll: f64, pitch: f64, yaw: f64) -> Matrix3<f64> {
        kestrel_core::rotation(&Vector3::new(roll, pitch, yaw))
    }

    fn reconstructed_acceleration(
        s: &FlatnessSettings<f64>,
        r: &AttitudeReference<f64>,
    ) -> Vector3<f64> {
        rotation(r.roll, r.pitch, r.yaw) * Vector3::z() * (r.total_thrust / s.mass)
            - Vector3::z() * s.gravity
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]

        /// Inside the limits the mapping inverts the thrust model: (U_T/m) R e₃ − g e₃ = a_c.
        #[test]
        fn unsaturated_mapping_is_exact(
            ax in -3.0..3.0_f64, ay in -3.0..3.0_f64, az in -3.0..3.0_f64,
            yaw in -3.2..3.2_f64,
        ) {
            // |a_xy| <= 4.25 and g + a_z >= 6.81: tilt <= 32° < 35°; |a_T| <= 13.5 < 2 g.
            let settings = FlatnessSettings::<f64>::default();
            let mut flatness = Flatness::new(settings).unwrap();
            let a_c = Vector3::new(ax, ay, az);
            let r = flatness.map(&a_c, yaw, 0.0).unwrap();
            prop_assert!(!r.saturation.any());
            let back = reconstructed_acceleration(&settings, &r);
            prop_assert!((back - a_c).norm() < 1e-12, "{back} vs {a_c}");
            prop_assert!((r.achieved_acceleration - a_c).norm() < 1e-12);
            prop_assert!((r.hover_relative_thrust - (r.total_thrust - settings.mass * settings.gravity)).abs() < 1e-12);

            // f32: the same identity at single precision.
            let s32 = FlatnessSettings::<f32>::default();
            let r32 = Flatness::new(s32).unwrap().map(&a_c.cast::<f32>(), yaw as f32, 0.0).unwrap();
            prop_assert!(!r32.saturation.any());
            let back32 = kestrel_core::rotation(&Vector3::new(r32.roll, r32.pitch, r32.yaw))
                * Vector3::z() * (r32.total_thrust / s32.mass) - Vector3::z() * s32.gravity;
            prop_assert!((back32 - a_c.cast::<f32>()).amax() < 2e-5, "{back32} vs {a_c}");
        }

        /// Whatever is requested, the saturated output respects tilt and thrust limits, and
        /// the produced acceleration is what the attitude and thrust really give.
        #[test]
        fn saturated_outputs_respect_limits(
            ax in -60.0..60.0_f64, ay in -60.0..60.0_f64, az in -60.0..60.0_f64,
            yaw in -3.2..3.2_f64,
        ) {
            let settings = FlatnessSettings::<f64>::default();
            let mut flatness = Flatness::new(settings).unwrap();
            let r = flatness.map(&Vector3::new(ax, ay, az), yaw, 0.0).unwrap();
            let tol = 1e-9;
            prop_assert!(r.total_thrust <= settings.max_thrust + tol);
            prop_assert!(r.total_thrust >= settings.min_thrust - tol);
            // Tilt of the thrust axis R e₃ from vertical: cos(tilt) = cos φ cos θ.
            let tilt = (r.roll.cos() * r.pitch.cos()).clamp(-1.0, 1.0).acos();
            prop_assert!(tilt <= settings.max_tilt + tol, "tilt {tilt}");
            let back = reconstructed_acceleration(&settings, &r);
            prop_assert!((back - r.achieved_acceleration).norm() < 1e-9);
            prop_assert!(r.achieved_acceleration.z + settings.gravity > 0.0);
        }

        /// The thrust-range step keeps the direction: a vector only scaled by step 3 is
        /// parallel to the request.
        #[test]
        fn thrust_clamp_keeps_direction(
            scale in 2.5..6.0_f64, ax in -0.3..0.3_f64, ay in -0.3..0.3_f64,
        ) {
            let settings = FlatnessSettings::<f64>::default();
            let g = settings.gravity;
            // Requested a_T = scale·g·[ax, ay, 1] exceeds 2 g without tilting past 35°.
            let a_c = Vector3::new(scale * g * ax, scale * g * ay, scale * g - g);
            let (a_t, sat) = saturated_thrust_acceleration(&settings, &a_c);
            prop_assert!(sat.max_thrust && !sat.tilt && !sat.vertical_floor);
            let requested = Vector3::new(a_c.x, a_c.y, a_c.z + g);
            prop_assert!(a_t.normalize().cross(&requested.normalize()).norm() < 1e-12);
        }
    }

    #[test]
    fn tilt_limit_scales_horizontal_and_keeps_vertical() {
        let settings = FlatnessSettings::<f64>::default();
        let a_c = Vector3::new(30.0, -40.0, 0.0);
        let (a_t, sat) = saturated_thrust_acceleration(&settings, &a_c);
        assert!(sat.tilt && !sat.max_thrust && !sat.vertical_floor);
        assert!((a_t.z - settings.gravity).abs() < 1e-12);
        // Heading of the horizontal part kept.
        assert!((a_t.x * a_c.y - a_t.y * a_c.x).abs() < 1e-12 && a_t.x > 0.0);
        let horizontal = a_t.xy().norm();
        assert!((horizontal - settings.gravity * settings.max_tilt.tan()).abs() < 1e-12);
    }

    #[test]
    fn free_fall_request_hits_vertical_floor_and_min_thrust() {
        let settings = FlatnessSettings::<f64>::default();
        let (a_t, sat) = saturated_thrust_acceleration(&settings, &Vector3::new(0.0, 0.0, -30.0));
        assert!(sat.vertical_floor);
        assert!(
            !sat.min_thrust,
            "floor 0.2 g is above the 0.1 m g minimum thrust"
        );
        assert!((a_t - Vector3::new(0.0, 0.0, settings.min_vertical_acceleration)).norm() < 1e-12);

        let high_floor = FlatnessSettings {
            min_thrust: 0.5 * 1.504 * 9.81,
            ..settings
        };
        let (a_t, sat) = saturated_thrust_acceleration(&high_floor, &Vector3::new(0.0, 0.0, -30.0));
        assert!(sat.vertical_floor && sat.min_thrust);
        assert!((a_t.norm() * high_floor.mass - high_floor.min_thrust).abs() < 1e-12);
    }

    #[test]
    fn hover_maps_to_zero_relative_thrust_and_level_attitude() {
        let mut flatness = Flatness::new(FlatnessSettings::<f64>::default()).unwrap();
        let r = flatness.map(&Vector3::zeros(), 0.7, 0.1).unwrap();
        assert!(r.hover_relative_thrust.abs() < 1e-12);
        assert!(r.roll.abs() < 1e-15 && r.pitch.abs() < 1e-15);
        assert_eq!((r.yaw, r.yaw_rate), (0.7, 0.1));
    }

    #[test]
    fn rate_filter_is_the_documented_dirty_derivative() {
        let settings = FlatnessSettings::<f64> {
            rate_filter_time_constant: 0.03,
            ..Default::default()
        };
        let (ts, tau) = (settings.sample_time, settings.rate_filter_time_constant);
        let alpha = tau / (tau + ts);
        let mut flatness = Flatness::new(settings).unwrap();
        let mut expected_rate = 0.0;
        let mut previous: Option<f64> = None;
        for k in 0..50 {
            let a_c = Vector3::new(0.0, 2.0 * (0.3 * k as f64).sin(), 0.0);
            let r = flatness.map(&a_c, 0.0, 0.0).unwrap();
            if let Some(prev) = previous {
                expected_rate = alpha * expected_rate + (1.0 - alpha) * (r.roll - prev) / ts;
            } else {
                assert_eq!(r.roll_rate, 0.0);
            }
            assert!((r.roll_rate - expected_rate).abs() < 1e-12);
            assert!(r.pitch_rate.abs() < 1e-15);
            previous = Some(r.roll);
        }
        // A ramp in roll converges to its slope.
        let mut flatness = Flatness::new(settings).unwrap();
        let g = settings.gravity;
        let mut last = None;
        for k in 0..200 {
            let roll: f64 = 0.001 * k as f64; // rad per sample
            // a_y = −g tan φ (ψ = 0, θ = 0) gives φ_d = roll.
            let r = flatness
                .map(&Vector3::new(0.0, -g * roll.tan(), 0.0), 0.0, 0.0)
                .unwrap();
            last = Some(r);
        }
        let r = last.unwrap();
        assert!((r.roll_rate - 0.001 / ts).abs() < 1e-6, "{}", r.roll_rate);
    }

    #[test]
    fn non_finite_input_gives_hover_at_last_yaw_and_resets_filter() {
        let mut flatness = Flatness::new(FlatnessSettings::<f64>::default()).unwrap();
        flatness
            .map(&Vector3::new(1.0, 0.0, 0.0), 0.4, 0.0)
            .unwrap();
        let fault = flatness
            .map(&Vector3::new(f64::NAN, 0.0, 0.0), 0.5, 0.0)
            .unwrap_err();
        assert_eq!(fault.error, FlatnessError::NonFiniteInput);
        assert_eq!(fault.safe_reference, flatness.hover(0.4));
        let fault = flatness
            .map(&Vector3::zeros(), f64::INFINITY, 0.0)
            .unwrap_err();
        assert_eq!(fault.safe_reference.yaw, 0.4);
        let r = flatness
            .map(&Vector3::new(2.0, 0.0, 0.0), 0.0, 0.0)
            .unwrap();
        assert_eq!(r.pitch_rate, 0.0, "filter restarted after the fault");
    }

    #[test]
    fn f32_mapping_matches_f64() {
        let mut f64_map = Flatness::new(FlatnessSettings::<f64>::default()).unwrap();
        let mut f32_map = Flatness::new(FlatnessSettings::<f32>::default()).unwrap();
        for k in 0..40 {
            let t = k as f64 * 0.1;
            let a = Vector3::new(2.0 * t.sin(), 1.5 * t.cos(), 0.5 * (2.0 * t).sin());
            let yaw = 0.3 * t;
            let r64 = f64_map.map(&a, yaw, 0.0).unwrap();
            let r32 = f32_map.map(&a.cast::<f32>(), yaw as f32, 0.0).unwrap();
            assert!((r64.roll - r32.roll as f64).abs() < 1e-5);
            assert!((r64.pitch - r32.pitch as f64).abs() < 1e-5);
            assert!((r64.total_thrust - r32.total_thrust as f64).abs() < 1e-4);
            assert!((r64.roll_rate - r32.roll_rate as f64).abs() < 1e-2);
        }
        // f32 saturation respects the limits too.
        let s = FlatnessSettings::<f32>::default();
        let r = f32_map
            .map(&Vector3::new(50.0, 50.0, 50.0), 1.0, 0.0)
            .unwrap();
        assert!(r.total_thrust <= s.max_thrust * (1.0 + 1e-6));
        assert!((r.roll.cos() * r.pitch.cos()).acos() <= s.max_tilt + 1e-5);
    }

    #[test]
    fn settings_from_vehicle_use_its_mass_and_gravity() {
        let vehicle = Vehicle::<f64>::qdrone2();
        let s = FlatnessSettings::from_vehicle(&vehicle);
        assert_eq!((s.mass, s.gravity), (vehicle.mass, vehicle.gravity));
        assert!((s.max_thrust - 2.0 * vehicle.mass * vehicle.gravity).abs() < 1e-12);
        assert!(s.validate().is_ok());
    }

    #[test]
    fn rejects_each_invalid_setting() {
        let ok = FlatnessSettings::<f64>::default();
        let cases = [
            (
                FlatnessSettings { mass: 0.0, ..ok },
                FlatnessError::InvalidMass,
            ),
            (
                FlatnessSettings {
                    mass: f64::NAN,
                    ..ok
                },
                FlatnessError::InvalidMass,
            ),
            (
                FlatnessSettings {
                    gravity: -9.81,
                    ..ok
                },
                FlatnessError::InvalidGravity,
            ),
            (
                FlatnessSettings {
                    max_tilt: 0.0,
                    ..ok
                },
                FlatnessError::InvalidTiltLimit,
            ),
            (
                FlatnessSettings {
                    max_tilt: 1.6,
                    ..ok
                },
                FlatnessError::InvalidTiltLimit,
            ),
            (
                FlatnessSettings {
                    min_vertical_acceleration: 0.0,
                    ..ok
                },
                FlatnessError::InvalidVerticalFloor,
            ),
            (
                FlatnessSettings {
                    min_thrust: -1.0,
                    ..ok
                },
                FlatnessError::InvalidThrustLimits,
            ),
            (
                FlatnessSettings {
                    min_thrust: 30.0,
                    ..ok
                },
                FlatnessError::InvalidThrustLimits,
            ),
            (
                FlatnessSettings {
                    max_thrust: 1.0,
                    ..ok
                },
                FlatnessError::InvalidThrustLimits,
            ),
            (
                FlatnessSettings {
                    sample_time: 0.0,
                    ..ok
                },
                FlatnessError::InvalidSampleTime,
            ),
            (
                FlatnessSettings {
                    rate_filter_time_constant: -0.1,
                    ..ok
                },
                FlatnessError::InvalidFilterTimeConstant,
            ),
        ];
        for (settings, error) in cases {
            assert_eq!(Flatness::new(settings).unwrap_err(), error);
        }
        assert!(ok.validate().is_ok());
    }
}
