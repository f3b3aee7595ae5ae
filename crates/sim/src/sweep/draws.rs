//! The Monte Carlo draws: [`Perturbation`], how one draw changes the base scenario, drawn
//! from the ranges of [`DrawRanges`] on a random stream of its own, and applied to the
//! base scenario.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};

use super::INNER_RATES;
use crate::scenario::Scenario;

/// The ranges the Monte Carlo draws take their parameters from (the disturbance scale is
/// [`SweepSettings::max_scale`](super::SweepSettings::max_scale)). The defaults are the
/// sweep's historical ranges; a draw consumes its random stream the same way whatever the
/// ranges, so a draw's index keeps its other parameters when one range changes.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DrawRanges {
    /// Largest measurement latency, whole ms (drawn uniformly in 0..=max). Default 30.
    pub max_latency_ms: u32,
    /// Motor time constant range, s, `[lo, hi)`. Default [0.005, 0.05).
    pub motor_time_constant: [f64; 2],
    /// Longest pulse duration, s (drawn in [0.5, max)). Default 3.
    pub max_pulse_duration: f64,
    /// Largest shift of a pulse's onset, s (drawn in [−max, max)). Default 5.
    pub max_onset_shift: f64,
    /// The rotor model is on in every draw (`false`: in three draws of four). Default
    /// `false`.
    pub rotor_model_always: bool,
    /// Fly every draw at this inner rate, Hz (`None`: one of [`INNER_RATES`]). Default
    /// `None`.
    pub inner_rate: Option<f64>,
}

impl Default for DrawRanges {
    fn default() -> Self {
        Self {
            max_latency_ms: 30,
            motor_time_constant: [0.005, 0.05],
            max_pulse_duration: 3.0,
            max_onset_shift: 5.0,
            rotor_model_always: false,
            inner_rate: None,
        }
    }
}

/// One pulse's changes: sign, onset shift and duration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PulsePerturbation {
    /// +1 or −1, multiplies the amplitude.
    pub sign: f64,
    /// Added to the onset, s.
    pub onset_shift: f64,
    /// Pulse duration T_d, s (Table II: 1.5 s).
    pub duration: f64,
}

/// One Monte Carlo draw: how the base scenario is changed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Perturbation {
    /// Run index in the sweep.
    pub index: usize,
    /// Every disturbance amplitude is multiplied by this (and by its pulse's sign).
    pub scale: f64,
    /// Per pulse of the base scenario, in order.
    pub pulses: Vec<PulsePerturbation>,
    /// Plant mass / controller mass.
    pub mass_scale: f64,
    /// Plant inertia / controller inertia, per axis.
    pub inertia_scale: [f64; 3],
    /// Sensor-noise standard deviations as a multiple of the scenario's (0: no noise).
    pub noise_level: f64,
    /// Measurement latency, s.
    pub latency: f64,
    /// Whether the rotor model (limits and motor lag) is on.
    pub actuator: bool,
    /// Motor time constant, s.
    pub motor_time_constant: f64,
    /// Upper rotor-thrust limit, N.
    pub rotor_thrust_max: f64,
    /// Inner-loop rate, Hz.
    pub inner_rate: f64,
}

/// Uniform in [lo, hi).
fn uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    let u = (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64);
    lo + (hi - lo) * u
}

impl Perturbation {
    /// The unperturbed base scenario at disturbance `scale` (for the grid and the limits).
    pub fn nominal(base: &Scenario, scale: f64, actuator: bool) -> Self {
        Self {
            index: 0,
            scale,
            pulses: base
                .disturbances
                .iter()
                .map(|d| PulsePerturbation {
                    sign: 1.0,
                    onset_shift: 0.0,
                    duration: d.duration,
                })
                .collect(),
            mass_scale: base.plant.mass_scale,
            inertia_scale: base.plant.inertia_scale,
            noise_level: if base.sensor_noise.enabled { 1.0 } else { 0.0 },
            latency: base.sensor_noise.latency,
            actuator: actuator || base.actuator.enabled,
            motor_time_constant: base.actuator.motor_time_constant,
            rotor_thrust_max: base.actuator.rotor_thrust_max,
            inner_rate: base.rates.inner_rate,
        }
    }

    /// Draw `index` of a sweep seeded with `seed`, with the default [`DrawRanges`]: scale
    /// U[0, max_scale); each pulse's sign ±1, onset shift U[−5, 5) s, duration U[0.5, 3) s;
    /// mass and each inertia ×U[0.7, 1.3); noise ×U[0, 2); latency 0–30 ms in whole ms;
    /// rotor model on in three draws of four, with motor lag U[5, 50) ms and rotor limit
    /// U[6, 9) N; inner rate one of [`INNER_RATES`].
    pub fn sample(base: &Scenario, seed: u64, index: usize, max_scale: f64) -> Self {
        Self::sample_in(base, seed, index, max_scale, &DrawRanges::default())
    }

    /// As [`Perturbation::sample`] with the ranges `ranges`.
    pub fn sample_in(
        base: &Scenario,
        seed: u64,
        index: usize,
        max_scale: f64,
        ranges: &DrawRanges,
    ) -> Self {
        // One stream per run: the draw does not depend on the order runs are executed in.
        let mut rng =
            ChaCha8Rng::seed_from_u64(seed ^ (index as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
        let scale = uniform(&mut rng, 0.0, max_scale);
        let pulses = base
            .disturbances
            .iter()
            .map(|_| PulsePerturbation {
                sign: if rng.next_u32() & 1 == 0 { 1.0 } else { -1.0 },
                onset_shift: uniform(&mut rng, -ranges.max_onset_shift, ranges.max_onset_shift),
                duration: uniform(&mut rng, 0.5, ranges.max_pulse_duration),
            })
            .collect();
        let mass_scale = uniform(&mut rng, 0.7, 1.3);
        let inertia_scale = [
            uniform(&mut rng, 0.7, 1.3),
            uniform(&mut rng, 0.7, 1.3),
            uniform(&mut rng, 0.7, 1.3),
        ];
        let noise_level = uniform(&mut rng, 0.0, 2.0);
        let latency = f64::from(rng.next_u32() % (ranges.max_latency_ms + 1)) * 1e-3;
        let actuator = rng.next_u32() % 4 != 0 || ranges.rotor_model_always;
        let [lag_lo, lag_hi] = ranges.motor_time_constant;
        let motor_time_constant = uniform(&mut rng, lag_lo, lag_hi);
        let rotor_thrust_max = uniform(&mut rng, 6.0, 9.0);
        let drawn_rate = INNER_RATES[(rng.next_u32() % INNER_RATES.len() as u32) as usize];
        let inner_rate = ranges.inner_rate.unwrap_or(drawn_rate);
        Self {
            index,
            scale,
            pulses,
            mass_scale,
            inertia_scale,
            noise_level,
            latency,
            actuator,
            motor_time_constant,
            rotor_thrust_max,
            inner_rate,
        }
    }

    /// This draw with factor `factor` of [`ABLATION_FACTORS`](super::ABLATION_FACTORS) set
    /// back to the base scenario's value (disturbances at Table II scale 1 with their
    /// signs).
    pub fn without(&self, base: &Scenario, factor: usize) -> Self {
        let nominal = Self::nominal(base, 1.0, false);
        let mut p = self.clone();
        match factor {
            0 => {
                p.scale = 1.0;
                for q in &mut p.pulses {
                    q.sign = 1.0;
                }
            }
            1 => {
                for (q, n) in p.pulses.iter_mut().zip(&nominal.pulses) {
                    q.onset_shift = n.onset_shift;
                    q.duration = n.duration;
                }
            }
            2 => p.mass_scale = nominal.mass_scale,
            3 => p.inertia_scale = nominal.inertia_scale,
            4 => p.noise_level = nominal.noise_level,
            5 => p.latency = nominal.latency,
            6 => {
                p.actuator = nominal.actuator;
                p.motor_time_constant = nominal.motor_time_constant;
                p.rotor_thrust_max = nominal.rotor_thrust_max;
            }
            _ => p.inner_rate = nominal.inner_rate,
        }
        p
    }

    /// The base scenario with this perturbation applied. The run's noise seed is the
    /// base seed plus the run index.
    pub fn apply(&self, base: &Scenario) -> Scenario {
        let mut s = base.clone();
        s.seed = base.seed.wrapping_add(self.index as u64);
        for (d, p) in s.disturbances.iter_mut().zip(&self.pulses) {
            d.amplitude *= self.scale * p.sign;
            d.onset = (d.onset + p.onset_shift).max(0.0);
            d.duration = p.duration;
        }
        s.plant.mass_scale = self.mass_scale;
        s.plant.inertia_scale = self.inertia_scale;
        let n = &mut s.sensor_noise;
        n.enabled = self.noise_level > 0.0;
        if n.enabled {
            n.position_std *= self.noise_level;
            n.velocity_std *= self.noise_level;
            n.attitude_std_deg *= self.noise_level;
            n.rate_std_deg *= self.noise_level;
        }
        n.latency = self.latency;
        s.actuator.enabled = self.actuator;
        s.actuator.motor_time_constant = self.motor_time_constant;
        s.actuator.rotor_thrust_max = self.rotor_thrust_max;
        s.rates.inner_rate = self.inner_rate;
        s
    }
}
