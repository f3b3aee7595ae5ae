//! The closed-loop engine: plant, actuators, disturbances and sensor model behind one
//! [`Engine::step`]. Every closed loop of the simulator (a scenario run, the sweeps, the
//! long flight) and the benchmark corpus drive this engine; what they record from it is
//! their own business ([`run`](crate::run) turns its records into logged samples and a
//! summary).
//!
//! One plant step `dt` at `t = k dt`:
//!
//! 1. on an inner tick (every `dt_inner / dt` plant steps) the control law is called with
//!    the measured state ([`Sensor`]: the true state plus optional seeded noise, optionally
//!    delayed by whole inner ticks) and the reference preview `p^r, v^r` at
//!    `t + Ts, …, t + N Ts`, refreshed on outer ticks; its generalized input `GF_ctrl` is
//!    then held (zero-order hold) until the next inner tick;
//! 2. the actuator model turns `GF_ctrl` into what the rotors produce (a pass-through when
//!    it is off);
//! 3. the Table II pulses are added at the plant input, eq. (33):
//!    `GF_plant = GF_ctrl + dGF(t)`;
//! 4. the `[[wind]]` forces of the scenario at `t` give the inertial force `d_p` of
//!    eq. (4) (zero without wind);
//! 5. the plant advances by one RK4 step with `GF_plant` and `d_p` held over the step (not
//!    after the last step of the run).
//!
//! The law is any `FnMut(&ControlInput) -> GeneralizedInput<f64>`: the simulator passes the
//! flight controller, tests pass simple laws.

use std::collections::VecDeque;

use kestrel_plant::{
    Actuators, Disturbance, DisturbanceSchedule, GeneralizedInput, Quadrotor, SaturationFlags,
    State,
};
use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use crate::bezier::{BezierTrajectory, ReferenceSample};
use crate::run::SimError;
use crate::scenario::{ConstantForce, MAX_PULSES, RatesConfig, Scenario, SensorNoiseConfig};

/// Samples of the reference preview the engine hands to the control law (the paper's
/// horizon N).
pub const PREVIEW_LEN: usize = kestrel::PAPER_HORIZON;

/// Where the reference comes from: the scenario's Bezier trajectory, or anything else a
/// study flies (the long flight's back-and-forth).
pub trait ReferenceSource {
    /// The reference at time `t`, s.
    fn sample(&self, t: f64) -> ReferenceSample;

    /// `sample(t).position` (sources may compute it faster alone).
    fn position(&self, t: f64) -> [f64; 3] {
        self.sample(t).position
    }

    /// `out[k] = sample(t0 + (k + 1) dt)`: the preview of an outer tick at `t0`.
    fn preview_into(&self, t0: f64, dt: f64, out: &mut [ReferenceSample]) {
        for (k, slot) in out.iter_mut().enumerate() {
            *slot = self.sample(t0 + (k + 1) as f64 * dt);
        }
    }

    /// The time at which the scenario's disturbance schedule is read at time `t`
    /// (`t` itself unless the reference repeats and the pulses recur with it).
    fn disturbance_time(&self, t: f64) -> f64 {
        t
    }
}

impl ReferenceSource for BezierTrajectory {
    fn sample(&self, t: f64) -> ReferenceSample {
        BezierTrajectory::sample(self, t)
    }

    fn position(&self, t: f64) -> [f64; 3] {
        BezierTrajectory::position(self, t)
    }

    fn preview_into(&self, t0: f64, dt: f64, out: &mut [ReferenceSample]) {
        BezierTrajectory::preview_into(self, t0, dt, out);
    }
}

/// What the control law is given on one inner tick.
#[derive(Debug, Clone, Copy)]
pub struct ControlInput<'a> {
    /// Time of the tick, s.
    pub time: f64,
    /// The tick is also an outer tick (the preview was refreshed for it).
    pub outer: bool,
    /// Measured state (the true state through the [`Sensor`]).
    pub measured: &'a State<f64>,
    /// Reference at `t + k Ts`, k = 1..=N, with `t` the last outer tick.
    pub preview: &'a [ReferenceSample],
}

/// What one plant step did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepRecord {
    /// Time at the start of the step, s.
    pub time: f64,
    /// True plant state at `time` (before the step).
    pub state: State<f64>,
    /// The control law ran at `time` (an inner tick).
    pub inner_tick: bool,
    /// Generalized-input disturbance dGF of eq. (33) over the step.
    pub disturbance: GeneralizedInput<f64>,
    /// GF reaching the plant, actuator output plus dGF, with U_z relative to the
    /// controller's hover thrust (like the command).
    pub applied: GeneralizedInput<f64>,
    /// Rotor saturation of the actuator model over the step (empty when it is off).
    pub saturation: SaturationFlags,
    /// Inertial force `d_p` of the `[[wind]]` forces over the step, N (zero without wind).
    pub wind: Vector3<f64>,
}

/// How the step ended the run, if it did.
#[derive(Debug, Clone, PartialEq)]
pub enum End {
    /// The step was the last of the run.
    Completed,
    /// The plant integration failed on this step (the record is still valid).
    Failed(String),
}

/// One plant step: its record, and whether the run ended with it.
#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    /// What the step did.
    pub record: StepRecord,
    /// `Some` when the run ended with this step.
    pub end: Option<End>,
}

/// The step could not be taken at all (no record): the actuator model rejected the
/// command.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFailure {
    /// Time of the step, s.
    pub time: f64,
    /// What failed.
    pub reason: String,
}

/// Seeded zero-mean Gaussian measurement noise and whole-inner-tick latency.
#[derive(Debug)]
pub struct Sensor {
    config: SensorNoiseConfig,
    rng: ChaCha8Rng,
    latency_ticks: usize,
    delayed: VecDeque<State<f64>>,
}

impl Sensor {
    /// The sensor of `config`, seeded with `seed`, at the inner rate `inner_rate` (Hz).
    pub fn new(config: SensorNoiseConfig, seed: u64, inner_rate: f64) -> Self {
        // Measurement latency in whole inner ticks: the controller gets the oldest of the
        // last `latency_ticks + 1` measurements (the first one until the buffer has filled).
        let latency_ticks = (config.latency * inner_rate).round() as usize;
        Self {
            config,
            rng: ChaCha8Rng::seed_from_u64(seed),
            latency_ticks,
            delayed: VecDeque::with_capacity(latency_ticks + 1),
        }
    }

    /// Uniform in (0, 1].
    fn uniform(&mut self) -> f64 {
        ((self.rng.next_u64() >> 11) as f64 + 1.0) * (1.0 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller).
    fn normal(&mut self) -> f64 {
        let (u1, u2) = (self.uniform(), self.uniform());
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    fn vector(&mut self, std: f64) -> Vector3<f64> {
        Vector3::new(self.normal(), self.normal(), self.normal()) * std
    }

    fn noisy(&mut self, truth: &State<f64>) -> State<f64> {
        if !self.config.enabled {
            return *truth;
        }
        let c = self.config;
        State {
            position: truth.position + self.vector(c.position_std),
            velocity: truth.velocity + self.vector(c.velocity_std),
            attitude: truth.attitude + self.vector(c.attitude_std_deg.to_radians()),
            body_rate: truth.body_rate + self.vector(c.rate_std_deg.to_radians()),
        }
    }

    /// The measurement handed to the controller on an inner tick whose true state is
    /// `truth`.
    pub fn measure(&mut self, truth: &State<f64>) -> State<f64> {
        let fresh = self.noisy(truth);
        self.delayed.push_back(fresh);
        if self.delayed.len() > self.latency_ticks {
            self.delayed.pop_front().unwrap_or(fresh)
        } else {
            self.delayed.front().copied().unwrap_or(fresh)
        }
    }
}

/// The closed loop around a control law: the plant and everything between it and the
/// controller.
#[derive(Debug)]
pub struct Engine<R: ReferenceSource = BezierTrajectory> {
    reference: R,
    plant: Quadrotor<f64>,
    actuators: Actuators<f64>,
    schedule: DisturbanceSchedule<f64, MAX_PULSES>,
    wind: Vec<ConstantForce>,
    sensor: Sensor,
    hover_offset: GeneralizedInput<f64>,
    rates: RatesConfig,
    per_inner: usize,
    per_outer: usize,
    steps: usize,
    k: usize,
    state: State<f64>,
    command: GeneralizedInput<f64>,
    preview: Vec<ReferenceSample>,
}

impl Engine<BezierTrajectory> {
    /// The engine of `scenario` over its duration, flying its Bezier reference.
    ///
    /// # Errors
    /// An invalid scenario, reference, plant or actuator model.
    pub fn for_scenario(scenario: &Scenario) -> Result<Self, SimError> {
        scenario.validate()?;
        let trajectory = scenario.reference.trajectory()?;
        Self::new(scenario, trajectory, scenario.plant_steps())
    }
}

impl<R: ReferenceSource> Engine<R> {
    /// The engine of `scenario` (plant, actuators, pulses, sensor, rates) flying
    /// `reference` for `steps` plant steps, from hover at the reference's start.
    ///
    /// # Errors
    /// The plant, the actuator model or the disturbance schedule reject the scenario's
    /// parameters.
    pub fn new(scenario: &Scenario, reference: R, steps: usize) -> Result<Self, SimError> {
        let plant = Quadrotor::new(scenario.plant_vehicle()).map_err(SimError::Plant)?;
        let actuators =
            Actuators::new(plant.vehicle(), scenario.actuator).map_err(SimError::Plant)?;
        let mut schedule = DisturbanceSchedule::<f64, MAX_PULSES>::new();
        for pulse in &scenario.disturbances {
            schedule.push(pulse.to_plant()).map_err(SimError::Plant)?;
        }
        // GF's thrust is relative to hover, U_T = m g + U_z (eq. 5), and the controller's m
        // may differ from the plant's (`plant.mass_scale`). The physical total thrust is
        // what carries over, so U_z is re-referenced to the plant's hover at the plant
        // boundary; everything recorded stays relative to the controller's hover.
        let hover_offset = GeneralizedInput::from_array([
            (scenario.vehicle.mass - plant.vehicle().mass) * scenario.vehicle.gravity,
            0.0,
            0.0,
            0.0,
        ]);
        let rates = scenario.rates;
        let start = reference.sample(0.0);
        Ok(Self {
            sensor: Sensor::new(scenario.sensor_noise, scenario.seed, rates.inner_rate),
            per_inner: rates.plant_steps_per_inner(),
            per_outer: rates.inner_ticks_per_outer(),
            state: State::hover_at(Vector3::from(start.position)),
            reference,
            plant,
            actuators,
            schedule,
            wind: scenario.wind.clone(),
            hover_offset,
            rates,
            steps,
            k: 0,
            command: GeneralizedInput::zero(),
            preview: vec![ReferenceSample::default(); PREVIEW_LEN],
        })
    }

    /// The reference the engine flies.
    pub fn reference(&self) -> &R {
        &self.reference
    }

    /// The true plant state now.
    pub fn state(&self) -> &State<f64> {
        &self.state
    }

    /// Plant steps of the whole run.
    pub fn steps(&self) -> usize {
        self.steps
    }

    /// The sum of the `[[wind]]` forces at time `t`, N, inertial frame.
    pub fn wind_at(&self, t: f64) -> Vector3<f64> {
        self.wind
            .iter()
            .fold(Vector3::zeros(), |sum, w| sum + Vector3::from(w.at(t)))
    }

    /// The plant's translational acceleration `p̈` at the start of the step `record`
    /// describes (eq. (4) with what reached the plant: `applied` and `wind`), m/s²; `None`
    /// when the plant cannot evaluate it (non-finite data, Euler singularity).
    pub fn acceleration(&self, record: &StepRecord) -> Option<Vector3<f64>> {
        let input = record.applied + self.hover_offset;
        let disturbance = Disturbance {
            force: record.wind,
            torque: Vector3::zeros(),
        };
        self.plant
            .derivative(&record.state, &input, &disturbance)
            .ok()
            .map(|d| d.acceleration)
    }

    /// The run has ended (its last step was taken).
    pub fn finished(&self) -> bool {
        self.k > self.steps
    }

    /// Takes one plant step, calling `control` first when the step starts an inner tick.
    ///
    /// # Errors
    /// [`StepFailure`] when the actuator model rejects the held command (non-finite); the
    /// run cannot go on.
    pub fn step<F>(&mut self, control: F) -> Result<Step, StepFailure>
    where
        F: FnOnce(&ControlInput<'_>) -> GeneralizedInput<f64>,
    {
        let k = self.k;
        let dt = self.rates.plant_step;
        let t = k as f64 * dt;
        let inner_tick = k.is_multiple_of(self.per_inner);
        if inner_tick {
            let outer = (k / self.per_inner).is_multiple_of(self.per_outer);
            if outer {
                self.reference
                    .preview_into(t, self.rates.outer_period, &mut self.preview);
            }
            let measured = self.sensor.measure(&self.state);
            self.command = control(&ControlInput {
                time: t,
                outer,
                measured: &measured,
                preview: &self.preview,
            });
        }
        let disturbance = self.schedule.at(self.reference.disturbance_time(t));
        let command = self.command + self.hover_offset;
        let actuated = self.actuators.step(&command, dt).map_err(|e| StepFailure {
            time: t,
            reason: format!("actuators at t = {t:.3} s: {e}"),
        })?;
        let applied = actuated.applied + disturbance;
        let wind = self.wind_at(t);
        let record = StepRecord {
            time: t,
            state: self.state,
            inner_tick,
            disturbance,
            applied: applied - self.hover_offset,
            saturation: actuated.saturation,
            wind,
        };
        self.k += 1;
        let end = if k >= self.steps {
            Some(End::Completed)
        } else {
            let force = Disturbance {
                force: wind,
                torque: Vector3::zeros(),
            };
            self.plant
                .step_with(&mut self.state, &applied, &force, dt)
                .err()
                .map(|e| End::Failed(format!("plant at t = {t:.3} s: {e}")))
        };
        if end.is_some() {
            // No step after the end of the run.
            self.k = self.steps + 1;
        }
        Ok(Step { record, end })
    }
}

/// Tilt of the body z axis from vertical for Z-Y-X Euler angles: acos(cos φ cos θ), deg.
pub fn tilt_deg(attitude: &Vector3<f64>) -> f64 {
    (attitude.x.cos() * attitude.y.cos())
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_scenario() -> Scenario {
        Scenario {
            duration: 0.05,
            disturbances: Vec::new(),
            ..Scenario::default()
        }
    }

    #[test]
    fn the_law_runs_on_inner_ticks_and_the_preview_refreshes_on_outer_ticks() {
        let mut s = hover_scenario();
        s.rates.inner_rate = 500.0;
        let mut engine = Engine::for_scenario(&s).unwrap();
        let (mut calls, mut outer) = (Vec::new(), Vec::new());
        let mut steps = 0;
        while !engine.finished() {
            let step = engine
                .step(|input| {
                    calls.push(input.time);
                    if input.outer {
                        outer.push(input.time);
                    }
                    GeneralizedInput::zero()
                })
                .unwrap();
            steps += 1;
            assert_eq!(step.end.is_some(), engine.finished());
        }
        // 0.05 s at 1 ms: 51 steps (t = 0 … 0.05), the law every 2 ms, the preview every 20 ms.
        assert_eq!(steps, 51);
        assert_eq!(calls.len(), 26);
        assert_eq!(outer.len(), 3);
        assert!((outer[1] - 0.02).abs() < 1e-12);
    }

    #[test]
    fn a_non_finite_command_is_a_step_failure_not_a_panic() {
        let mut engine = Engine::for_scenario(&hover_scenario()).unwrap();
        let err = engine
            .step(|_| GeneralizedInput::from_array([f64::NAN, 0.0, 0.0, 0.0]))
            .unwrap_err();
        assert!(err.reason.contains("actuators"), "{}", err.reason);
    }

    #[test]
    fn latency_delays_the_measurement_by_whole_inner_ticks() {
        let config = SensorNoiseConfig {
            enabled: false,
            latency: 0.002,
            ..SensorNoiseConfig::default()
        };
        let mut sensor = Sensor::new(config, 1, 1000.0);
        let at = |x: f64| State::hover_at(Vector3::new(x, 0.0, 0.0));
        let seen: Vec<f64> = (0..5)
            .map(|i| sensor.measure(&at(i as f64)).position.x)
            .collect();
        assert_eq!(seen, [0.0, 0.0, 0.0, 1.0, 2.0]);
    }

    #[test]
    fn noise_is_zero_mean_with_the_given_spread() {
        let config = SensorNoiseConfig {
            enabled: true,
            position_std: 0.5,
            ..SensorNoiseConfig::default()
        };
        let mut n = Sensor::new(config, 7, 1000.0);
        let truth = State::hover_at(Vector3::new(1.0, 2.0, 3.0));
        let count = 20_000;
        let (mut sum, mut sq) = (0.0, 0.0);
        for _ in 0..count {
            let e = n.measure(&truth).position.x - 1.0;
            sum += e;
            sq += e * e;
        }
        let mean = sum / count as f64;
        let std = (sq / count as f64 - mean * mean).sqrt();
        assert!(mean.abs() < 0.02, "{mean}");
        assert!((std - 0.5).abs() < 0.02, "{std}");
    }
}
