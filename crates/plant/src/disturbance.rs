//! Generalized-input disturbances of eq. (33) and Table II.

use heapless::Vec;
use nalgebra::{RealField, Vector3};

use crate::{GeneralizedInput, Parameter, PlantError, lit};

/// A channel of the generalized input `GF = [U_z τ_φ τ_θ τ_ψ]ᵀ` (eq. 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Channel {
    /// Hover-relative thrust `U_z`, N.
    Thrust,
    /// Roll torque `τ_φ`, N m.
    RollTorque,
    /// Pitch torque `τ_θ`, N m.
    PitchTorque,
    /// Yaw torque `τ_ψ`, N m.
    YawTorque,
}

impl Channel {
    /// A generalized input with `value` on this channel and zero elsewhere.
    pub fn input<T: RealField + Copy>(self, value: T) -> GeneralizedInput<T> {
        let z = T::zero();
        match self {
            Channel::Thrust => GeneralizedInput {
                thrust: value,
                torque: Vector3::zeros(),
            },
            Channel::RollTorque => GeneralizedInput {
                thrust: z,
                torque: Vector3::new(value, z, z),
            },
            Channel::PitchTorque => GeneralizedInput {
                thrust: z,
                torque: Vector3::new(z, value, z),
            },
            Channel::YawTorque => GeneralizedInput {
                thrust: z,
                torque: Vector3::new(z, z, value),
            },
        }
    }
}

/// A half-sine pulse on one channel of the generalized input (Section IV):
///
/// `d(t) = A sin(π (t − t₀) / T_d)` for `t₀ <= t <= t₀ + T_d`, zero otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HalfSinePulse<T> {
    /// Generalized-input channel the pulse acts on.
    pub channel: Channel,
    /// Onset time `t₀`, s.
    pub onset: T,
    /// Duration `T_d`, s (> 0).
    pub duration: T,
    /// Peak amplitude `A`, N for [`Channel::Thrust`], N m for the torque channels.
    pub amplitude: T,
}

impl<T: RealField + Copy> HalfSinePulse<T> {
    /// A validated pulse.
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] for a non-finite onset or amplitude or a
    /// duration that is not finite and > 0.
    pub fn new(channel: Channel, onset: T, duration: T, amplitude: T) -> Result<Self, PlantError> {
        let pulse = Self {
            channel,
            onset,
            duration,
            amplitude,
        };
        pulse.validate()?;
        Ok(pulse)
    }

    /// Checks the fields (see [`HalfSinePulse::new`]).
    ///
    /// # Errors
    /// [`PlantError::InvalidParameter`] naming the offending field.
    pub fn validate(&self) -> Result<(), PlantError> {
        let fail = |which| Err(PlantError::InvalidParameter { which });
        if !self.onset.is_finite() {
            return fail(Parameter::PulseOnset);
        }
        if !(self.duration.is_finite() && self.duration > T::zero()) {
            return fail(Parameter::PulseDuration);
        }
        if !self.amplitude.is_finite() {
            return fail(Parameter::PulseAmplitude);
        }
        Ok(())
    }

    /// Pulse value at time `t` (s); zero outside `[t₀, t₀ + T_d]` and for a NaN `t`.
    pub fn value_at(&self, t: T) -> T {
        let elapsed = t - self.onset;
        if elapsed >= T::zero() && elapsed <= self.duration {
            self.amplitude * (T::pi() * elapsed / self.duration).sin()
        } else {
            T::zero()
        }
    }

    /// The pulse at time `t` as a generalized-input disturbance `dGF` (eq. 33).
    pub fn input_at(&self, t: T) -> GeneralizedInput<T> {
        self.channel.input(self.value_at(t))
    }
}

/// Number of pulses in [`DisturbanceSchedule::table2`].
pub const TABLE2_PULSES: usize = 3;

/// A fixed-capacity set of at most `C` half-sine pulses; their sum is the
/// generalized-input disturbance `dGF(t)` of eq. (33).
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceSchedule<T, const C: usize> {
    pulses: Vec<HalfSinePulse<T>, C>,
}

impl<T: RealField + Copy, const C: usize> DisturbanceSchedule<T, C> {
    /// An empty schedule (no disturbance).
    pub const fn new() -> Self {
        Self { pulses: Vec::new() }
    }

    /// Table II of the paper: half-sine pulses of duration `T_d = 1.5 s` on `U_z`
    /// (onset 25 s, 3.25 N), `τ_φ` (30 s, 1.30 N m) and `τ_θ` (40 s, 1.30 N m).
    ///
    /// `C >= TABLE2_PULSES` is checked at compile time.
    pub fn table2() -> Self {
        const {
            assert!(
                C >= TABLE2_PULSES,
                "Table II needs a capacity of at least 3"
            )
        };
        let duration = lit(1.5);
        let pulse = |channel, onset: f64, amplitude: f64| HalfSinePulse {
            channel,
            onset: lit(onset),
            duration,
            amplitude: lit(amplitude),
        };
        let mut schedule = Self::new();
        for p in [
            pulse(Channel::Thrust, 25.0, 3.25),
            pulse(Channel::RollTorque, 30.0, 1.30),
            pulse(Channel::PitchTorque, 40.0, 1.30),
        ] {
            // Cannot fail: the capacity is checked above at compile time.
            let _ = schedule.pulses.push(p);
        }
        schedule
    }

    /// Adds a pulse.
    ///
    /// # Errors
    /// [`PlantError::CapacityExceeded`] when `C` pulses are already scheduled;
    /// [`PlantError::InvalidParameter`] if the pulse fails [`HalfSinePulse::validate`].
    /// The schedule is unchanged on error.
    pub fn push(&mut self, pulse: HalfSinePulse<T>) -> Result<(), PlantError> {
        pulse.validate()?;
        self.pulses
            .push(pulse)
            .map_err(|_| PlantError::CapacityExceeded { capacity: C })
    }

    /// The scheduled pulses.
    pub fn pulses(&self) -> &[HalfSinePulse<T>] {
        &self.pulses
    }

    /// Number of scheduled pulses.
    pub fn len(&self) -> usize {
        self.pulses.len()
    }

    /// `true` when no pulse is scheduled.
    pub fn is_empty(&self) -> bool {
        self.pulses.is_empty()
    }

    /// Removes every pulse.
    pub fn clear(&mut self) {
        self.pulses.clear();
    }

    /// The disturbance `dGF(t)` of eq. (33) at time `t` (s): the sum of all pulses.
    pub fn at(&self, t: T) -> GeneralizedInput<T> {
        self.pulses
            .iter()
            .fold(GeneralizedInput::zero(), |acc, p| acc + p.input_at(t))
    }
}

impl<T: RealField + Copy, const C: usize> Default for DisturbanceSchedule<T, C> {
    fn default() -> Self {
        Self::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn half_sine_shape() {
        let p = HalfSinePulse::new(Channel::RollTorque, 30.0f64, 1.5, 1.3).unwrap();
        assert_eq!(p.value_at(29.999), 0.0);
        assert!(close(p.value_at(30.0), 0.0));
        assert!(close(p.value_at(30.75), 1.3), "peak at mid-pulse");
        assert!(close(
            p.value_at(30.375),
            1.3 * (core::f64::consts::FRAC_PI_4).sin()
        ));
        assert!(p.value_at(31.5).abs() < 1e-12);
        assert_eq!(p.value_at(31.501), 0.0);
        assert_eq!(p.value_at(f64::NAN), 0.0);
        assert_eq!(p.input_at(30.75).torque.y, 0.0);
        assert!(close(p.input_at(30.75).torque.x, 1.3));
    }

    #[test]
    fn table2_preset() {
        let s = DisturbanceSchedule::<f64, 3>::table2();
        assert_eq!(s.len(), TABLE2_PULSES);
        let expected = [
            (Channel::Thrust, 25.0, 3.25),
            (Channel::RollTorque, 30.0, 1.30),
            (Channel::PitchTorque, 40.0, 1.30),
        ];
        for (p, (channel, onset, amplitude)) in s.pulses().iter().zip(expected) {
            assert_eq!(
                (p.channel, p.onset, p.duration, p.amplitude),
                (channel, onset, 1.5, amplitude)
            );
        }
        assert_eq!(s.at(20.0), GeneralizedInput::zero());
        let thrust_peak = s.at(25.75);
        assert!(close(thrust_peak.thrust, 3.25) && thrust_peak.torque == Vector3::zeros());
        let roll_peak = s.at(30.75);
        assert!(close(roll_peak.torque.x, 1.30) && roll_peak.thrust == 0.0);
        let pitch_peak = s.at(40.75);
        assert!(close(pitch_peak.torque.y, 1.30) && pitch_peak.torque.x == 0.0);
        assert_eq!(s.at(45.0), GeneralizedInput::zero());
        // A larger capacity keeps room for more pulses (f32 as on the MCU).
        let mut bigger = DisturbanceSchedule::<f32, 5>::table2();
        assert!(
            bigger
                .push(HalfSinePulse::new(Channel::YawTorque, 50.0, 1.0, 0.2).unwrap())
                .is_ok()
        );
        assert!((bigger.at(50.5).torque.z - 0.2).abs() < 1e-6);
    }

    #[test]
    fn overlapping_pulses_add() {
        let mut s = DisturbanceSchedule::<f64, 4>::new();
        assert!(s.is_empty());
        s.push(HalfSinePulse::new(Channel::Thrust, 0.0, 2.0, 1.0).unwrap())
            .unwrap();
        s.push(HalfSinePulse::new(Channel::Thrust, 0.0, 2.0, -0.25).unwrap())
            .unwrap();
        s.push(HalfSinePulse::new(Channel::YawTorque, 0.5, 1.0, 0.1).unwrap())
            .unwrap();
        let d = s.at(1.0);
        assert!(close(d.thrust, 0.75));
        assert!(close(d.torque.z, 0.1));
        s.clear();
        assert_eq!(s.at(1.0), GeneralizedInput::zero());
    }

    #[test]
    fn push_into_full_schedule_is_a_typed_error() {
        let mut s = DisturbanceSchedule::<f64, 3>::table2();
        let extra = HalfSinePulse::new(Channel::YawTorque, 1.0, 1.0, 0.1).unwrap();
        assert_eq!(
            s.push(extra),
            Err(PlantError::CapacityExceeded { capacity: 3 })
        );
        assert_eq!(s, DisturbanceSchedule::table2(), "unchanged on error");
        let mut none = DisturbanceSchedule::<f32, 0>::new();
        assert_eq!(
            none.push(HalfSinePulse::new(Channel::Thrust, 0.0, 1.0, 1.0).unwrap()),
            Err(PlantError::CapacityExceeded { capacity: 0 })
        );
    }

    #[test]
    fn rejects_bad_pulses() {
        let bad = |which| Err(PlantError::InvalidParameter { which });
        assert_eq!(
            HalfSinePulse::new(Channel::Thrust, f64::NAN, 1.0, 1.0),
            bad(Parameter::PulseOnset)
        );
        assert_eq!(
            HalfSinePulse::new(Channel::Thrust, 0.0, 0.0, 1.0),
            bad(Parameter::PulseDuration)
        );
        assert_eq!(
            HalfSinePulse::new(Channel::Thrust, 0.0, -1.0, 1.0),
            bad(Parameter::PulseDuration)
        );
        assert_eq!(
            HalfSinePulse::new(Channel::Thrust, 0.0, 1.0, f64::INFINITY),
            bad(Parameter::PulseAmplitude)
        );
        // A hand-built invalid pulse is rejected by push, too.
        let mut s = DisturbanceSchedule::<f64, 2>::new();
        let hand_built = HalfSinePulse {
            channel: Channel::Thrust,
            onset: 0.0,
            duration: 0.0,
            amplitude: 1.0,
        };
        assert_eq!(
            s.push(hand_built),
            bad(Parameter::PulseDuration).map(|_: HalfSinePulse<f64>| ())
        );
        assert!(s.is_empty());
    }
}
