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
